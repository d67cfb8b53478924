//! The per-tape chain: ingest → smooth → retro → strips → alignment → mosaic → report. Each
//! stage reads what the previous ones left in the tape's work folder and writes its own files
//! there; the chain runs only the stages that exist in this build (today: `ingest`), and the
//! manifest records which ran.
//! Must not: write outside the work folder, or put anything non-reproducible (times, pids,
//! absolute paths) into an output file — two runs must give the same bytes.

use std::path::Path;

use serde_json::{json, Value};

use super::config::Pipeline;
use super::PipelineError;
use crate::export::atomic::write_atomic;
use crate::tape::inspect::{inspect, Report};
use crate::tape::ReadOptions;

/// Names of the stages this build runs, in order.
pub const STAGES: &[&str] = &["ingest"];

/// What a stage reports back: reasons the tape lost data (empty when none).
#[derive(Debug, Clone, Default)]
pub struct StageOutcome {
    pub data_loss: Vec<String>,
}

/// Runs the chain for `tape` into `work`.
pub fn run_chain(p: &Pipeline, tape: &Path, work: &Path) -> Result<Vec<(&'static str, StageOutcome)>, PipelineError> {
    let mut out = Vec::new();
    out.push(("ingest", ingest(p, tape, work)?));
    Ok(out)
}

/// Reads the whole tape once, checking every message, and writes `ingest.json`: streams,
/// counts, rates, span, gaps and every problem with its message index.
fn ingest(_p: &Pipeline, tape: &Path, work: &Path) -> Result<StageOutcome, PipelineError> {
    let options = ReadOptions { required: vec![], ..ReadOptions::default() };
    let report = inspect(tape, &options).map_err(|e| PipelineError::Stage {
        tape: tape.into(),
        stage: "ingest",
        message: e.to_string(),
    })?;
    let v = ingest_json(&report);
    let mut text = serde_json::to_string_pretty(&v).map_err(|e| PipelineError::Stage {
        tape: tape.into(),
        stage: "ingest",
        message: e.to_string(),
    })?;
    text.push('\n');
    let path = work.join("ingest.json");
    write_atomic(&path, text.as_bytes()).map_err(PipelineError::io(&path))?;
    let mut data_loss: Vec<String> = report.problem_counts.iter().map(|(kind, n)| format!("{n} × {kind}")).collect();
    for s in &report.streams {
        if s.count == 0 && s.stream.name() == "gnss_fix" {
            data_loss.push("no GNSS fixes on the tape".into());
        }
    }
    Ok(StageOutcome { data_loss })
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
