//! The per-tape chain: ingest → smooth → georef (retro, strips, mosaic) → report. Each stage
//! reads what the previous ones left in the tape's work folder and writes its own files there:
//! `ingest.json`; the trajectory files, `report.json`/`report.html` and plots of
//! `smooth::process`; `strips/`, `mosaic.tif`, `mosaic.vrt`, `retro.csv` and `georef.json` of
//! `strips::georeference_tape` (skipped for a tape without scanner lines); then the report
//! stage merges `georef.json` into `report.json` and `report.html`. The manifest records
//! which stages ran.
//! Must not: write outside the work folder, or put anything non-reproducible (times, pids,
//! absolute paths) into an output file — two runs must give the same bytes.

use std::path::Path;

use serde_json::{json, Value};

use super::config::Pipeline;
use super::{write_json, PipelineError};
use crate::export::atomic::write_atomic;
use crate::georef::retro::read_survey;
use crate::georef::terrain::tape_terrain;
use crate::georef::TrajectoryTable;
use crate::ins::params::LasernavParams;
use crate::smooth::{process, ProcessConfig, ProcessOptions};
use crate::strips::{georeference_tape, GeorefOptions};
use crate::tape::inspect::{inspect, Report};
use crate::tape::{ReadOptions, Stream, Tape};

/// Names of the stages this build runs, in order.
pub const STAGES: &[&str] = &["ingest", "smooth", "georef", "report"];

/// What a stage reports back: reasons the tape lost data (empty when none).
#[derive(Debug, Clone, Default)]
pub struct StageOutcome {
    pub data_loss: Vec<String>,
}

/// Runs the chain for `tape` into `work`.
pub fn run_chain(p: &Pipeline, tape: &Path, work: &Path) -> Result<Vec<(&'static str, StageOutcome)>, PipelineError> {
    let mut out = Vec::new();
    let (ingested, report) = ingest(p, tape, work)?;
    out.push(("ingest", ingested));
    out.push(("smooth", smooth(p, tape, work)?));
    let lines = report.streams.iter().filter(|s| s.stream == Stream::ScannerLine).map(|s| s.count).sum::<u64>();
    let wants_imagery = p.config.outputs.strips || p.config.outputs.mosaic;
    let georef = if lines > 0 && wants_imagery { Some(georef(p, tape, work)?) } else { None };
    out.push(("georef", georef.as_ref().map(|g| g.0.clone()).unwrap_or_default()));
    out.push(("report", merge_report(p, tape, work, georef.as_ref().map(|g| &g.1))?));
    Ok(out)
}

fn stage_err<'a>(tape: &'a Path, stage: &'static str) -> impl Fn(String) -> PipelineError + 'a {
    move |message| PipelineError::Stage { tape: tape.into(), stage, message }
}

/// The smoother's configuration from the pipeline's `[model]` and `[aiding]`.
fn process_config(p: &Pipeline, tape: &Path) -> Result<ProcessConfig, PipelineError> {
    let mut config = ProcessConfig::default();
    if let Some(params) = &p.config.model.params {
        config.lasernav =
            LasernavParams::load(&p.resolve(params)).map_err(|e| stage_err(tape, "smooth")(e.to_string()))?;
    }
    p.config.model.apply(&mut config);
    config.use_gnss = p.config.aiding.gnss;
    config.use_retro = p.config.aiding.retro;
    config.gate_probability = 1.0 - p.config.aiding.gate_probability;
    Ok(config)
}

/// `smooth::process` into the work folder, byte-reproducibly; the truth table beside the tape
/// (`inputs.truth`) when there is one.
fn smooth(p: &Pipeline, tape: &Path, work: &Path) -> Result<StageOutcome, PipelineError> {
    let err = stage_err(tape, "smooth");
    let truth = p.config.inputs.truth.as_ref().map(|n| tape.parent().unwrap_or(Path::new(".")).join(n));
    let options = ProcessOptions {
        tape: tape.into(),
        out: work.into(),
        truth: truth.filter(|t| t.is_file()),
        csv: p.config.outputs.trajectory_csv,
        config: process_config(p, tape)?,
        survey: p.config.inputs.survey.as_ref().map(|s| p.resolve(s)),
        dem: p.config.inputs.dem.as_ref().map(|d| p.resolve(d)),
        reproducible: true,
        lever_arm_flu_m: p.config.tape.lever_arm_m,
    };
    let outcome = process(&options).map_err(|e| err(e.to_string()))?;
    if !p.config.outputs.sbet {
        for name in ["trajectory.sbet", "trajectory.smrmsg", "trajectory.sbet.json"] {
            let path = work.join(name);
            std::fs::remove_file(&path).map_err(PipelineError::io(&path))?;
        }
    }
    let data_loss = if outcome.data_loss { outcome.warnings } else { Vec::new() };
    Ok(StageOutcome { data_loss })
}

/// `strips::georeference_tape` with the smoothed trajectory: strips, mosaic, retro.csv, and
/// `georef.json` (the summary without its timing).
fn georef(p: &Pipeline, tape: &Path, work: &Path) -> Result<(StageOutcome, Value), PipelineError> {
    let err = stage_err(tape, "georef");
    let poses = TrajectoryTable::read(&work.join("trajectory.parquet")).map_err(|e| err(e.to_string()))?;
    let t = Tape::open(tape, &ReadOptions { required: vec![], ..ReadOptions::default() })
        .map_err(|e| err(e.to_string()))?;
    let dem = p.config.inputs.dem.as_ref().map(|d| p.resolve(d));
    let terrain = tape_terrain(&t, dem.as_deref()).map_err(|e| err(e.to_string()))?;
    let survey = match &p.config.inputs.survey {
        Some(s) => read_survey(&p.resolve(s)).map_err(|e| err(e.to_string()))?,
        None => Vec::new(),
    };
    let resampling = p.config.grid.resampling_kernel().unwrap_or_default(); // checked when the pipeline was loaded
    let opts = GeorefOptions { pixel_m: p.config.grid.pixel_size_m, resampling, ..GeorefOptions::default() };
    let summary =
        georeference_tape(tape, &poses, terrain.as_ref(), &survey, work, &opts).map_err(|e| err(e.to_string()))?;
    if !p.config.outputs.mosaic {
        for name in ["mosaic.tif", "mosaic.vrt"] {
            let path = work.join(name);
            if path.is_file() {
                std::fs::remove_file(&path).map_err(PipelineError::io(&path))?;
            }
        }
    }
    if !p.config.outputs.strips {
        let path = work.join("strips");
        std::fs::remove_dir_all(&path).map_err(PipelineError::io(&path))?;
    }
    let mut v = serde_json::to_value(&summary).map_err(|e| err(e.to_string()))?;
    if let Some(o) = v.as_object_mut() {
        o.remove("seconds");
    }
    write_json(&work.join("georef.json"), &v)?;
    let holes: u64 = summary.rows.iter().map(|r| r.hole_cells).sum();
    let mut data_loss = Vec::new();
    if holes > 0 {
        data_loss.push(format!("{holes} grid cells inside row footprints have no sample (left nodata)"));
    }
    Ok((StageOutcome { data_loss }, v))
}

/// Adds the georeferencing summary to `report.json` (key `georef`) and a table to
/// `report.html`.
fn merge_report(p: &Pipeline, tape: &Path, work: &Path, georef: Option<&Value>) -> Result<StageOutcome, PipelineError> {
    let err = stage_err(tape, "report");
    let json_path = work.join("report.json");
    let html_path = work.join("report.html");
    if !p.config.outputs.report {
        for path in [&json_path, &html_path] {
            std::fs::remove_file(path).map_err(PipelineError::io(path))?;
        }
        return Ok(StageOutcome::default());
    }
    let Some(g) = georef else { return Ok(StageOutcome::default()) };
    let text = std::fs::read_to_string(&json_path).map_err(PipelineError::io(&json_path))?;
    let mut report: Value = serde_json::from_str(&text).map_err(|e| err(format!("{}: {e}", json_path.display())))?;
    report["georef"] = g.clone();
    write_json(&json_path, &report)?;
    let html = std::fs::read_to_string(&html_path).map_err(PipelineError::io(&html_path))?;
    let mut table = String::from(
        "<h2>Strips and retroreflectors</h2>\n<table><tr><th>row</th><th>lines</th><th>cells with data</th>\
         <th>holes</th><th>samples off the ground</th><th>overlap shift to the rows before (median, px)</th></tr>\n",
    );
    for r in g["rows"].as_array().into_iter().flatten() {
        let lines =
            r["row"]["end_line"].as_u64().unwrap_or(0).saturating_sub(r["row"]["first_line"].as_u64().unwrap_or(0));
        let c = &r["overlap_correlation"];
        let shift = match (c["median_dx_px"].as_f64(), c["median_dy_px"].as_f64()) {
            (Some(dx), Some(dy)) => format!("{dx:+.2} / {dy:+.2} ({} tiles)", c["windows"]),
            _ => "–".to_string(),
        };
        table.push_str(&format!(
            "<tr><td>{}</td><td>{lines}</td><td>{}</td><td>{}</td><td>{}</td><td>{shift}</td></tr>\n",
            r["row"]["number"], r["defined_cells"], r["hole_cells"], r["missed_samples"]
        ));
    }
    table.push_str(&format!(
        "</table>\n<p>EPSG:{}, {} m pixels; {} retroreflector sightings, horizontal residual RMS {} m, \
         normalized range residual RMS {} (retro.csv).</p>\n",
        g["epsg"], g["pixel_m"], g["retro_count"], g["retro_rms_horizontal_m"], g["retro_normalized_range_rms"]
    ));
    let a = &g["alignment"];
    table.push_str(&format!(
        "<p>Alignment: misregistration at {} tie points {} px RMS before, {} px after ({} anchors).</p>\n\
         <table><tr><th>rows</th><th>overlap min / mean / max, m</th><th>gap area, m²</th></tr>\n",
        a["ties"].as_array().map_or(0, |t| t.len()),
        a["tie_rms_before_px"],
        a["tie_rms_after_px"],
        a["anchors"]
    ));
    let c = &g["calibration"];
    if let Some(k) = c.get("calibration") {
        let mrad = |key: &str| k[key].as_f64().map_or("–".to_string(), |v| format!("{:.3}", 1e3 * v));
        let taken = if c["chosen"] == true {
            let m = &c["remeasured"];
            format!(
                "taken instead of the per-row corrections; measured again with it: tie points {:.3} px RMS, anchors {:.3} m RMS ({} beyond the outlier limit)",
                m["tie_rms_px"].as_f64().unwrap_or(f64::NAN),
                m["anchor_rms_m"].as_f64().unwrap_or(f64::NAN),
                m["rejected"]
            )
        } else {
            "not taken (not significant, or the per-row corrections fit better)".to_string()
        };
        table.push_str(&format!(
            "<p>Global calibration: boresight roll {} / pitch {} / yaw {} mrad, line stamp delay {} ms (information criterion {:.1} global, {:.1} per row): {taken}.</p>\n",
            mrad("roll_rad"),
            mrad("pitch_rad"),
            mrad("yaw_rad"),
            mrad("stamp_delay_s"),
            c["bic_global"].as_f64().unwrap_or(f64::NAN),
            c["bic_rows"].as_f64().unwrap_or(f64::NAN)
        ));
    }
    for c in g["coverage"].as_array().into_iter().flatten() {
        let f = |k: &str| c[k].as_f64().map_or("–".to_string(), |v| format!("{v:.1}"));
        table.push_str(&format!(
            "<tr><td>{}</td><td>{} / {} / {}</td><td>{}</td></tr>\n",
            c["rows"],
            f("min_width_m"),
            f("mean_width_m"),
            f("max_width_m"),
            f("gap_area_m2")
        ));
    }
    table.push_str("</table>\n<p>Footprints, overlaps and gaps: coverage.geojson.</p>\n");
    let merged = match html.rfind("</body>") {
        Some(i) => format!("{}{table}{}", &html[..i], &html[i..]),
        None => html + &table,
    };
    write_atomic(&html_path, merged.as_bytes()).map_err(PipelineError::io(&html_path))?;
    Ok(StageOutcome::default())
}

/// Reads the whole tape once, checking every message, and writes `ingest.json`: streams,
/// counts, rates, span, gaps and every problem with its message index.
fn ingest(_p: &Pipeline, tape: &Path, work: &Path) -> Result<(StageOutcome, Report), PipelineError> {
    let options = ReadOptions { required: vec![], ..ReadOptions::default() };
    let report = inspect(tape, &options).map_err(|e| PipelineError::Stage {
        tape: tape.into(),
        stage: "ingest",
        message: e.to_string(),
    })?;
    write_json(&work.join("ingest.json"), &ingest_json(&report))?;
    let mut data_loss: Vec<String> = report.problem_counts.iter().map(|(kind, n)| format!("{n} × {kind}")).collect();
    for s in &report.streams {
        if s.count == 0 && s.stream.name() == "gnss_fix" {
            data_loss.push("no GNSS fixes on the tape".into());
        }
    }
    Ok((StageOutcome { data_loss }, report))
}

fn ingest_json(r: &Report) -> Value {
    let streams: Vec<Value> = r
        .streams
        .iter()
        .map(|s| {
            json!({
                "stream": s.stream.name(),
                "topic": s.topic,
                "count": s.count,
                "first_s": s.first.map(|t| t.as_secs_f64()),
                "last_s": s.last.map(|t| t.as_secs_f64()),
                "mean_rate_hz": s.mean_rate_hz(),
                "gap_count": s.gap_count,
                "gap_total_s": s.gap_total_s,
            })
        })
        .collect();
    let problems: Vec<Value> = r
        .problems
        .iter()
        .take(1000)
        .map(|p| json!({"kind": p.kind(), "index": p.index(), "message": p.to_string()}))
        .collect();
    json!({
        "tape": r.path.file_name().map(|n| n.to_string_lossy().into_owned()),
        "file_bytes": r.file_bytes,
        "has_summary": r.has_summary,
        "messages_seen": r.messages_seen,
        "streams": streams,
        "problem_counts": r.problem_counts,
        "problems": problems,
        "notes": r.notes,
    })
}
