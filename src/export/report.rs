//! The report of one tape, written once: `report.json` (the smoother's [`ProcessReport`], and
//! under `georef` the georeferencing summary when that stage ran), its PNG plots, and
//! `report.html` rendered from the same typed values.
//!
//! JSON objects are written with their keys in alphabetical order (serde_json's map), the
//! order report.json has always had.
//! Must not: compute results; it lays out what the stages returned.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::export::atomic::write_atomic;
use crate::export::plot::{write_png, Figure};
use crate::smooth::report::ProcessReport;
use crate::strips::GeorefSummary;

/// A report file could not be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {path}: {detail}")]
pub struct ReportError {
    pub path: PathBuf,
    pub detail: String,
}

/// What one tape's report holds: the trajectory stage's report, and the georeferencing
/// summary beside it (key `georef`) when the pipeline ran that stage.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TapeReport<'a> {
    #[serde(flatten)]
    pub trajectory: &'a ProcessReport,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub georef: Option<&'a GeorefSummary>,
}

/// `x` as pretty JSON with its objects' keys in alphabetical order.
pub fn sorted_pretty(x: &impl Serialize) -> Result<String, serde_json::Error> {
    serde_json::to_string_pretty(&serde_json::to_value(x)?)
}

/// `x` as compact JSON (how a figure is shown in the HTML tables), `null` if it cannot be.
fn js(x: &impl Serialize) -> String {
    serde_json::to_string(x).unwrap_or_else(|_| "null".into())
}

/// Writes the figures as PNG into `dir`.
pub fn write_figures(dir: &Path, figures: &[Figure]) -> Result<(), ReportError> {
    for f in figures {
        let path = dir.join(f.file);
        write_png(&path, &f.plot, 1100, 480).map_err(|e| ReportError { path: path.clone(), detail: e.to_string() })?;
    }
    Ok(())
}

/// Writes `report.json` and `report.html` into `dir` (the figures' PNGs beside them are
/// [`write_figures`]'s).
pub fn write(dir: &Path, report: &TapeReport, figures: &[Figure]) -> Result<(), ReportError> {
    let json_path = dir.join("report.json");
    let fail = |path: &Path, detail: String| ReportError { path: path.to_path_buf(), detail };
    let mut text = sorted_pretty(report).map_err(|e| fail(&json_path, e.to_string()))?;
    if report.georef.is_some() {
        text.push('\n'); // the pipeline's JSON files end with a newline
    }
    write_atomic(&json_path, text.as_bytes()).map_err(|e| fail(&json_path, e.to_string()))?;
    let html_path = dir.join("report.html");
    let page = html(report, figures).map_err(|e| fail(&html_path, e.to_string()))?;
    write_atomic(&html_path, page.as_bytes()).map_err(|e| fail(&html_path, e.to_string()))
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

fn section(out: &mut String, title: &str, v: Option<&impl Serialize>) -> Result<(), serde_json::Error> {
    if let Some(v) = v {
        out.push_str(&format!("<h2>{}</h2><pre>{}</pre>\n", esc(title), esc(&sorted_pretty(v)?)));
    }
    Ok(())
}

fn html(report: &TapeReport, figures: &[Figure]) -> Result<String, serde_json::Error> {
    let r = report.trajectory;
    let mut out = String::from(
        "<!doctype html>\n<html><head><meta charset=\"utf-8\"><title>dovetail trajectory report</title>\
         <style>body{font-family:sans-serif;max-width:1160px;margin:auto}td,th{padding:2px 8px;text-align:left}\
         pre{background:#f4f4f4;padding:8px;overflow:auto}</style></head><body>\n<h1>Trajectory report</h1>\n",
    );
    if !r.warnings.is_empty() {
        out.push_str("<h2>Warnings</h2><ul>");
        for x in &r.warnings {
            out.push_str(&format!("<li>{}</li>", esc(x)));
        }
        out.push_str("</ul>\n");
    }
    section(&mut out, "Against truth", r.truth.as_ref())?;
    section(&mut out, "Consistency", Some(&r.consistency))?;
    section(&mut out, "Innovations", Some(&r.innovations))?;
    for f in figures {
        out.push_str(&format!("<h3>{}</h3><img src=\"{}\" width=\"1100\">\n", esc(&f.caption), f.file));
    }
    section(&mut out, "Counts", Some(&r.counts))?;
    section(&mut out, "GNSS gaps", Some(&r.gaps))?;
    section(&mut out, "Gating", Some(&r.gating))?;
    section(&mut out, "Inputs", Some(&r.inputs))?;
    section(&mut out, "Timings", r.timings_s.as_ref())?;
    if let Some(g) = report.georef {
        out.push_str(&georef_html(g));
    }
    out.push_str("</body></html>\n");
    Ok(out)
}

/// `{:.1}` of a finite figure, else a dash.
fn f1(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.1}")
    } else {
        "–".to_string()
    }
}

/// The georeferencing section: rows, retroreflectors, alignment, calibration, coverage.
fn georef_html(g: &GeorefSummary) -> String {
    let mut table = String::from(
        "<h2>Strips and retroreflectors</h2>\n<table><tr><th>row</th><th>lines</th><th>cells with data</th>\
         <th>holes</th><th>samples off the ground</th><th>overlap shift to the rows before (median, px)</th></tr>\n",
    );
    for r in &g.rows {
        let lines = r.row.end_line.saturating_sub(r.row.first_line);
        let shift = match &r.overlap_correlation {
            Some(c) if c.median_dx_px.is_finite() && c.median_dy_px.is_finite() => {
                format!("{:+.2} / {:+.2} ({} tiles)", c.median_dx_px, c.median_dy_px, c.windows)
            }
            _ => "–".to_string(),
        };
        table.push_str(&format!(
            "<tr><td>{}</td><td>{lines}</td><td>{}</td><td>{}</td><td>{}</td><td>{shift}</td></tr>\n",
            r.row.number, r.defined_cells, r.hole_cells, r.missed_samples
        ));
    }
    table.push_str(&format!(
        "</table>\n<p>EPSG:{}, {} m pixels; {} retroreflector sightings, horizontal residual RMS {} m, \
         normalized range residual RMS {} (retro.csv).</p>\n",
        g.epsg,
        js(&g.pixel_m),
        g.retro_count,
        js(&g.retro_rms_horizontal_m),
        js(&g.retro_normalized_range_rms)
    ));
    let a = g.alignment.as_ref();
    table.push_str(&format!(
        "<p>Alignment: misregistration at {} tie points {} px RMS before, {} px after ({} anchors).</p>\n\
         <table><tr><th>rows</th><th>overlap min / mean / max, m</th><th>gap area, m²</th></tr>\n",
        a.map_or(0, |a| a.ties.len()),
        js(&a.map(|a| a.tie_rms_before_px)),
        js(&a.map(|a| a.tie_rms_after_px)),
        js(&a.map(|a| a.anchors))
    ));
    if let Some(c) = &g.calibration {
        let k = &c.calibration;
        // A figure that JSON cannot hold (not finite) read as NaN, as the table always showed it.
        let fin = |v: f64| if v.is_finite() { v } else { f64::NAN };
        let mrad = |v: f64| if v.is_finite() { format!("{:.3}", 1e3 * v) } else { "–".to_string() };
        let taken = if c.chosen {
            let m = c.remeasured.as_ref();
            format!(
                "taken instead of the per-row corrections; measured again with it: tie points {:.3} px RMS, anchors {:.3} m RMS ({} beyond the outlier limit)",
                fin(m.and_then(|m| m.tie_rms_px).unwrap_or(f64::NAN)),
                fin(m.and_then(|m| m.anchor_rms_m).unwrap_or(f64::NAN)),
                js(&m.map(|m| m.rejected))
            )
        } else {
            "not taken (not significant, or the per-row corrections fit better)".to_string()
        };
        table.push_str(&format!(
            "<p>Global calibration: boresight roll {} / pitch {} / yaw {} mrad, line stamp delay {} ms (information criterion {:.1} global, {:.1} per row): {taken}.</p>\n",
            mrad(k.roll_rad),
            mrad(k.pitch_rad),
            mrad(k.yaw_rad),
            mrad(k.stamp_delay_s),
            fin(c.bic_global),
            fin(c.bic_rows)
        ));
    }
    for c in &g.coverage {
        table.push_str(&format!(
            "<tr><td>{}</td><td>{} / {} / {}</td><td>{}</td></tr>\n",
            js(&c.rows),
            f1(c.min_width_m),
            f1(c.mean_width_m),
            f1(c.max_width_m),
            f1(c.gap_area_m2)
        ));
    }
    table.push_str("</table>\n<p>Footprints, overlaps and gaps: coverage.geojson.</p>\n");
    table
}
