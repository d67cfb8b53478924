//! The per-tape chain: ingest → smooth → georef (retro, strips, mosaic) → report. Each stage
//! reads what the previous ones left in the tape's work folder and writes its own files there:
//! `ingest.json`; the trajectory files of `smooth::process`; `strips/`, `mosaic.tif`, `mosaic.vrt`, `retro.csv` and `georef.json` of
//! `strips::georeference_tape` (skipped for a tape without scanner lines); then the report
//! stage writes `report.json`, `report.html` and the plots once, from the smoother's report and
//! the georeferencing summary the stages returned (`export::report`). The manifest records
//! which stages ran.
//! Must not: write outside the work folder, or put anything non-reproducible (times, pids,
//! absolute paths) into an output file — two runs must give the same bytes.

use std::path::Path;

use serde_json::{json, Value};

use super::config::Pipeline;
use super::{write_json, PipelineError, StageError};
use crate::export;
use crate::export::report::TapeReport;
use crate::georef::retro::read_survey;
use crate::georef::terrain::tape_terrain;
use crate::georef::TrajectoryTable;
use crate::ins::params::LasernavParams;
use crate::smooth::{process, Outcome, ProcessConfig, ProcessOptions, TrajectoryOutputs};
use crate::strips::{georeference_tape, GeorefOptions, GeorefSummary};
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
    let (smoothed, trajectory) = smooth(p, tape, work)?;
    out.push(("smooth", smoothed));
    let lines = report.streams.iter().filter(|s| s.stream == Stream::ScannerLine).map(|s| s.count).sum::<u64>();
    let wants_imagery = p.config.outputs.strips || p.config.outputs.mosaic;
    let georef = if lines > 0 && wants_imagery { Some(georef(p, tape, work)?) } else { None };
    out.push(("georef", georef.as_ref().map(|g| g.0.clone()).unwrap_or_default()));
    out.push(("report", write_report(p, tape, work, &trajectory, georef.as_ref().map(|g| &g.1))?));
    Ok(out)
}

fn stage_err<'a, E: Into<StageError>>(tape: &'a Path, stage: &'static str) -> impl Fn(E) -> PipelineError + 'a {
    move |e| PipelineError::Stage { tape: tape.into(), stage, source: e.into() }
}

/// The smoother's configuration from the pipeline's `[model]` and `[aiding]`.
fn process_config(p: &Pipeline, tape: &Path) -> Result<ProcessConfig, PipelineError> {
    let mut config = ProcessConfig::default();
    if let Some(params) = &p.config.model.params {
        config.lasernav = LasernavParams::load(&p.resolve(params)).map_err(stage_err(tape, "smooth"))?;
    }
    p.config.model.apply(&mut config);
    config.use_gnss = p.config.aiding.gnss;
    config.use_retro = p.config.aiding.retro;
    config.gate_tail_probability = p.config.aiding.gate_probability;
    config.ins = p.config.processing.ins;
    config.raw_alignment = p.config.processing.align;
    if p.config.processing.estimate_lever_arm {
        config.lever_arm_sigma_m = Some(config.lever_arm_sigma_m.unwrap_or(crate::smooth::DEFAULT_LEVER_ARM_SIGMA_M));
    }
    config.raw_imu = p.config.processing.imu;
    Ok(config)
}

/// `smooth::process` into the work folder, byte-reproducibly, writing the trajectory files the
/// pipeline selects; the truth table beside the tape (`inputs.truth`) when there is one. The
/// report comes back, to be written once by the report stage.
fn smooth(p: &Pipeline, tape: &Path, work: &Path) -> Result<(StageOutcome, Outcome), PipelineError> {
    let truth = p.config.inputs.truth.as_ref().map(|n| tape.parent().unwrap_or(Path::new(".")).join(n));
    let options = ProcessOptions {
        tape: tape.into(),
        out: work.into(),
        truth: truth.filter(|t| t.is_file()),
        outputs: TrajectoryOutputs { csv: p.config.outputs.trajectory_csv, sbet: p.config.outputs.sbet },
        config: process_config(p, tape)?,
        survey: p.config.inputs.survey.as_ref().map(|s| p.resolve(s)),
        dem: p.config.inputs.dem.as_ref().map(|d| p.resolve(d)),
        reproducible: true,
        lever_arm_flu_m: p.config.tape.lever_arm_m,
        topics: p.config.topics.names(),
    };
    let outcome = process(&options).map_err(stage_err(tape, "smooth"))?;
    let data_loss = if outcome.data_loss { outcome.warnings.clone() } else { Vec::new() };
    Ok((StageOutcome { data_loss }, outcome))
}

/// `strips::georeference_tape` with the smoothed trajectory: strips, mosaic, retro.csv, and
/// `georef.json` (the summary without its timing).
fn georef(p: &Pipeline, tape: &Path, work: &Path) -> Result<(StageOutcome, GeorefSummary), PipelineError> {
    let poses = TrajectoryTable::read(&work.join("trajectory.parquet")).map_err(stage_err(tape, "georef"))?;
    let read = ReadOptions { topics: p.config.topics.names(), required: vec![], ..ReadOptions::default() };
    let t = Tape::open(tape, &read).map_err(stage_err(tape, "georef"))?;
    let dem = p.config.inputs.dem.as_ref().map(|d| p.resolve(d));
    let terrain = tape_terrain(&t, dem.as_deref()).map_err(stage_err(tape, "georef"))?;
    let survey = match &p.config.inputs.survey {
        Some(s) => read_survey(&p.resolve(s)).map_err(stage_err(tape, "georef"))?,
        None => Vec::new(),
    };
    let resampling = p.config.grid.resampling_kernel().unwrap_or_default(); // checked when the pipeline was loaded
    let opts = GeorefOptions {
        pixel_m: p.config.grid.pixel_size_m,
        resampling,
        write_strips: p.config.outputs.strips,
        write_mosaic: p.config.outputs.mosaic,
        topics: p.config.topics.names(),
        ..GeorefOptions::default()
    };
    let mut summary =
        georeference_tape(tape, &poses, terrain.as_ref(), &survey, work, &opts).map_err(stage_err(tape, "georef"))?;
    summary.seconds = None;
    // Keys in alphabetical order, as in report.json.
    let sorted = serde_json::to_value(&summary).map_err(|e| PipelineError::io(work)(std::io::Error::other(e)))?;
    write_json(&work.join("georef.json"), &sorted)?;
    let holes: u64 = summary.rows.iter().map(|r| r.hole_cells).sum();
    let mut data_loss = Vec::new();
    if holes > 0 {
        data_loss.push(format!("{holes} grid cells inside row footprints have no sample (left nodata)"));
    }
    Ok((StageOutcome { data_loss }, summary))
}

/// Writes the tape's report once: the plots, and (unless `outputs.report = false`)
/// `report.json` and `report.html` with the georeferencing summary beside the trajectory's.
fn write_report(
    p: &Pipeline,
    tape: &Path,
    work: &Path,
    trajectory: &Outcome,
    georef: Option<&GeorefSummary>,
) -> Result<StageOutcome, PipelineError> {
    export::report::write_figures(work, &trajectory.figures).map_err(stage_err(tape, "report"))?;
    if p.config.outputs.report {
        let report = TapeReport { trajectory: &trajectory.report, georef };
        export::report::write(work, &report, &trajectory.figures).map_err(stage_err(tape, "report"))?;
    }
    Ok(StageOutcome::default())
}

/// Reads the whole tape once, checking every message, and writes `ingest.json`: streams,
/// counts, rates, span, gaps and every problem with its message index.
fn ingest(p: &Pipeline, tape: &Path, work: &Path) -> Result<(StageOutcome, Report), PipelineError> {
    let options = ReadOptions { topics: p.config.topics.names(), required: vec![], ..ReadOptions::default() };
    let report = inspect(tape, &options).map_err(stage_err(tape, "ingest"))?;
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
