//! The study's outputs: the two tables (position, tilt) as Markdown, CSV and JSON, and per
//! case the sawtooth plots of position and tilt 1σ versus time (PNG), every file written
//! atomically.
//!
//! Table layout follows the briefing: rows are navaids, columns the fix intervals; the
//! position table holds the largest steady-state sawtooth peak (radial, m), the tilt table the
//! largest level-tilt 1σ over the mission (arcmin, mrad). Extra rows give no fixes, GPS and
//! DGPS. Must not: compute covariances.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde_json::json;

use crate::export::atomic::write_atomic;
use crate::export::plot::{write_png, LinePlot, Series};

use super::run::{CaseResult, Navaid, StudyResults};
use super::StudyError;

const RAD_TO_ARCMIN: f64 = 180.0 / std::f64::consts::PI * 60.0;

/// The briefing's position table, m (retroreflector and VOR/DME rows), for comparison.
pub const BRIEFING_POSITION_M: [(Navaid, [f64; 6]); 3] = [
    (Navaid::VorDme, [26.0, 36.0, 54.0, 88.0, 93.0, 106.0]),
    (Navaid::Retroreflector, [2.5, 3.2, 6.0, 12.0, 17.0, 22.0]),
    (Navaid::VorDmeAndRetroreflector, [2.5, 3.2, 6.0, 12.0, 17.0, 22.0]),
];
/// The briefing's tilt table, arcmin.
pub const BRIEFING_TILT_ARCMIN: [(Navaid, [f64; 6]); 3] = [
    (Navaid::VorDme, [5.0, 5.3, 5.3, 5.3, 5.1, 6.0]),
    (Navaid::Retroreflector, [1.46, 1.5, 1.94, 3.6, 4.2, 4.8]),
    (Navaid::VorDmeAndRetroreflector, [1.46, 1.5, 1.94, 3.6, 4.2, 4.8]),
];
/// The briefing's no-fix tilt (its footnote 12), arcmin.
pub const BRIEFING_NO_FIX_TILT_ARCMIN: f64 = 2.8;

fn interval_label(t: u32) -> String {
    if t.is_multiple_of(60) {
        format!("{} min", t / 60)
    } else {
        format!("{t} s")
    }
}

/// A rendered table: header and rows of cells.
pub struct Table {
    pub title: String,
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl Table {
    pub fn markdown(&self) -> String {
        let mut s =
            format!("### {}\n\n| {} |\n|{}\n", self.title, self.header.join(" | "), "---|".repeat(self.header.len()));
        for r in &self.rows {
            let _ = writeln!(s, "| {} |", r.join(" | "));
        }
        s
    }

    pub fn csv(&self) -> Result<String, csv::Error> {
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(&self.header)?;
        for r in &self.rows {
            w.write_record(r)?;
        }
        let bytes = w.into_inner().map_err(|e| e.into_error())?;
        Ok(String::from_utf8_lossy(&bytes).into_owned())
    }
}

/// Builds the position and tilt tables of one variant.
pub fn tables(results: &StudyResults, variant: &str, intervals_s: &[u32]) -> (Table, Table) {
    let cases: Vec<&CaseResult> = results.cases.iter().filter(|c| c.variant == variant).collect();
    let mut header = vec!["LASERNAV II with".to_string()];
    header.extend(intervals_s.iter().map(|&t| format!("every {}", interval_label(t))));
    let mut pos = Table {
        title: format!("Maximum steady-state 1-sigma position error, m ({variant})"),
        header: header.clone(),
        rows: vec![],
    };
    let mut tilt = Table {
        title: format!("Maximum 1-sigma level tilt over 4 h, arcmin (mrad) ({variant})"),
        header,
        rows: vec![],
    };
    for navaid in [Navaid::VorDme, Navaid::Retroreflector, Navaid::VorDmeAndRetroreflector] {
        let mut prow = vec![navaid.label().to_string()];
        let mut trow = prow.clone();
        for &t in intervals_s {
            match cases.iter().find(|c| c.navaid == navaid && c.interval_s == Some(t)) {
                Some(c) => {
                    let s = &c.summary;
                    prow.push(format!(
                        "{:.1}{}",
                        s.position_max_steady_m,
                        if s.position_increasing { " (increasing)" } else { "" }
                    ));
                    trow.push(format!("{:.2} ({:.2})", s.tilt_max_rad * RAD_TO_ARCMIN, s.tilt_max_rad * 1e3));
                }
                None => {
                    prow.push("-".into());
                    trow.push("-".into());
                }
            }
        }
        pos.rows.push(prow);
        tilt.rows.push(trow);
    }
    for c in cases
        .iter()
        .filter(|c| matches!(c.navaid, Navaid::None | Navaid::Gps | Navaid::DgpsRealtime | Navaid::DgpsPostprocessed))
    {
        let s = &c.summary;
        let when = c.interval_s.map_or("none".to_string(), |t| format!("every {}", interval_label(t)));
        let mut prow = vec![format!("{} ({when})", c.navaid.label())];
        let mut trow = prow.clone();
        prow.push(format!(
            "{:.3}{}",
            s.position_max_steady_m,
            if s.position_increasing { " (increasing)" } else { "" }
        ));
        trow.push(format!("{:.2} ({:.2})", s.tilt_max_rad * RAD_TO_ARCMIN, s.tilt_max_rad * 1e3));
        prow.resize(pos.header.len(), String::new());
        trow.resize(pos.header.len(), String::new());
        pos.rows.push(prow);
        tilt.rows.push(trow);
    }
    (pos, tilt)
}

/// Per-case summaries as JSON (with the briefing's figures beside ours).
pub fn summary_json(results: &StudyResults) -> serde_json::Value {
    let cases: Vec<serde_json::Value> = results
        .cases
        .iter()
        .map(|c| {
            let s = &c.summary;
            let idx = |table: &[(Navaid, [f64; 6])]| {
                let col = c.interval_s.and_then(|t| [14, 35, 180, 900, 1800, 2700].iter().position(|&x| x == t));
                table.iter().find(|(n, _)| *n == c.navaid).and_then(|(_, v)| col.map(|i| v[i]))
            };
            json!({
                "case": c.slug(), "variant": c.variant, "navaid": c.navaid, "interval_s": c.interval_s,
                "position_max_steady_m": s.position_max_steady_m, "position_last_peak_m": s.position_last_peak_m,
                "position_increasing": s.position_increasing,
                "tilt_max_arcmin": s.tilt_max_rad * RAD_TO_ARCMIN, "tilt_end_arcmin": s.tilt_end_rad * RAD_TO_ARCMIN,
                "azimuth_max_arcmin": s.azimuth_max_rad * RAD_TO_ARCMIN, "azimuth_end_arcmin": s.azimuth_end_rad * RAD_TO_ARCMIN,
                "fixes": s.fixes, "fixes_skipped": s.fixes_skipped,
                "briefing_position_m": idx(&BRIEFING_POSITION_M), "briefing_tilt_arcmin": idx(&BRIEFING_TILT_ARCMIN),
            })
        })
        .collect();
    json!({
        "steps": results.steps, "step_s": results.step_s, "rows": results.rows,
        "retro_fix_sigma_m": results.retro_sigma_m, "p0_sigma": results.p0_sigma,
        "elapsed_s": results.elapsed_s, "cases": cases,
    })
}

fn write(path: &Path, text: &str) -> Result<(), StudyError> {
    write_atomic(path, text.as_bytes())
        .map_err(|e| StudyError::Output { file: path.display().to_string(), message: e.to_string() })
}

/// The two sawtooth plots of a case: each fix draws the drop from predicted to updated.
pub fn case_plots(c: &CaseResult, step_s: f64) -> (LinePlot, LinePlot) {
    let thin = if c.fixes.len() > 2000 { 60 } else { 1 };
    let series = |values: &[f64], scale: f64, pred: fn(&super::run::FixEvent) -> (f64, f64)| {
        let mut pts = Vec::with_capacity(values.len() / 5 + 2 * c.fixes.len());
        let mut fixes = c.fixes.iter().peekable();
        for (k, v) in values.iter().enumerate() {
            let t = (k + 1) as f64 * step_s;
            let t_h = t / 3600.0;
            if let Some(f) = fixes.peek() {
                if f.time_s == t {
                    let (before, after) = pred(f);
                    if k % thin == 0 {
                        pts.push((t_h, before * scale));
                        pts.push((t_h, after * scale));
                    }
                    fixes.next();
                    continue;
                }
            }
            if k % (5 * thin) == 0 || k + 1 == values.len() {
                pts.push((t_h, v * scale));
            }
        }
        pts
    };
    let name = c.slug();
    let pos = LinePlot {
        title: format!("Position error 1-sigma vs time ({name})"),
        x_label: "time since take-off, h".into(),
        y_label: "radial position 1-sigma, m".into(),
        series: vec![Series {
            label: "predicted / updated".into(),
            points: series(&c.position_m, 1.0, |f| (f.position_predicted_m, f.position_updated_m)),
        }],
        log_y: false,
    };
    let tilt = LinePlot {
        title: format!("Level tilt 1-sigma vs time ({name})"),
        x_label: "time since take-off, h".into(),
        y_label: "level tilt 1-sigma, arcmin".into(),
        series: vec![Series {
            label: "predicted / updated".into(),
            points: series(&c.tilt_rad, RAD_TO_ARCMIN, |f| (f.tilt_predicted_rad, f.tilt_updated_rad)),
        }],
        log_y: false,
    };
    (pos, tilt)
}

/// Writes tables (md, csv, json) and plots into `dir`; returns the files written.
pub fn write_all(
    results: &StudyResults,
    variants: &[String],
    intervals_s: &[u32],
    dir: &Path,
    size: (u32, u32),
) -> Result<Vec<PathBuf>, StudyError> {
    let mut written = Vec::new();
    let mut md = String::from("# dovetail study: LASERNAV II covariance trade study\n\n");
    for v in variants {
        let (pos, tilt) = tables(results, v, intervals_s);
        let _ = writeln!(md, "{}\n{}", pos.markdown(), tilt.markdown());
        for (t, stem) in [(&pos, "position"), (&tilt, "tilt")] {
            let csv =
                t.csv().map_err(|e| StudyError::Output { file: format!("{stem}-{v}.csv"), message: e.to_string() })?;
            let p = dir.join(format!("{stem}-{v}.csv"));
            write(&p, &csv)?;
            written.push(p);
        }
    }
    let p = dir.join("tables.md");
    write(&p, &md)?;
    written.push(p);
    let p = dir.join("study.json");
    write(&p, &serde_json::to_string_pretty(&summary_json(results)).unwrap_or_default())?;
    written.push(p);
    let plots: Result<Vec<Vec<PathBuf>>, StudyError> = {
        use rayon::prelude::*;
        results
            .cases
            .par_iter()
            .map(|c| {
                let (pos, tilt) = case_plots(c, results.step_s);
                let mut files = Vec::new();
                for (plot, stem) in [(pos, "position"), (tilt, "tilt")] {
                    let p = dir.join("plots").join(format!("{}-{stem}.png", c.slug()));
                    write_png(&p, &plot, size.0, size.1)
                        .map_err(|e| StudyError::Output { file: p.display().to_string(), message: e.message })?;
                    files.push(p);
                }
                Ok(files)
            })
            .collect()
    };
    written.extend(plots?.into_iter().flatten());
    Ok(written)
}
