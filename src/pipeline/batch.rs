//! Running a pipeline over its tapes: per tape, decide from the manifest whether it is up to
//! date, else run the chain in a hidden work folder and rename the finished folder into place;
//! tapes in parallel (rayon) within the memory budget; then the batch summary
//! (`summary.json`, `index.html`, the run appended to `.history.jsonl`). A run killed at any moment leaves only hidden work folders,
//! which the next run removes before it resumes.
//! Must not: let one tape's failure stop the others, or report success when a tape failed.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::Serialize;
use serde_json::json;

use super::config::Pipeline;
use super::history::{self, RunRecord};
use super::index::{self, TapeFigures};
use super::lock::{acquire, OutputLock};
use super::manifest::{bytes_sha256, file_sha256, output_hashes, Manifest};
use super::stages::{run_chain, STAGES};
use super::{write_json, PipelineError};
use crate::export::atomic::write_atomic;

/// Memory one tape in flight is budgeted (a one-hour tape through the whole chain), GB.
pub const GB_PER_TAPE: f64 = 1.5;

/// How a tape came out of the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    Processed,
    Skipped,
    Failed,
}

/// One tape's result.
#[derive(Debug, Clone, Serialize)]
pub struct TapeResult {
    pub id: String,
    pub tape: String,
    pub status: Status,
    /// Why it failed, or why it is up to date.
    pub reason: Option<String>,
    pub data_loss: Vec<String>,
}

/// Options of one run.
#[derive(Debug, Clone, Default)]
pub struct BatchOptions {
    /// Redo tapes whose manifest matches.
    pub force: bool,
    /// Only this tape (an index into the pipeline's tape list; job-array mode, no summary).
    pub index: Option<usize>,
    /// Show a progress bar (when stderr is a terminal).
    pub progress: bool,
    /// Re-hash the outputs of an up-to-date tape instead of checking their sizes.
    pub verify: bool,
}

/// The whole run.
#[derive(Debug, Clone, Serialize)]
pub struct BatchResult {
    pub pipeline: String,
    pub stages: Vec<&'static str>,
    pub tapes: Vec<TapeResult>,
}

impl BatchResult {
    /// Exit code: 3 when any tape failed or lost data, else 0.
    pub fn exit_code(&self) -> i32 {
        if self.tapes.iter().any(|t| t.status == Status::Failed || !t.data_loss.is_empty()) {
            crate::exit::DATA_LOSS
        } else {
            crate::exit::SUCCESS
        }
    }
}

/// The candidate manifest of a tape: inputs and parameters as they are now.
fn manifest_for(p: &Pipeline, tape: &Path) -> Result<Manifest, PipelineError> {
    let mut inputs = std::collections::BTreeMap::new();
    inputs.insert("tape".to_string(), file_sha256(tape)?);
    for (name, path) in
        [("survey", &p.config.inputs.survey), ("dem", &p.config.inputs.dem), ("model.params", &p.config.model.params)]
    {
        if let Some(path) = path {
            inputs.insert(name.to_string(), file_sha256(&p.resolve(path))?);
        }
    }
    if let Some(name) = &p.config.inputs.truth {
        let truth = tape.parent().unwrap_or(Path::new(".")).join(name);
        if truth.is_file() {
            inputs.insert("truth".to_string(), file_sha256(&truth)?);
        }
    }
    let c = &p.config;
    let mut params =
        json!({"topics": c.topics, "aiding": c.aiding, "grid": c.grid, "outputs": c.outputs, "stages": STAGES});
    // The smoother's settings change the results too; added only where they differ from the
    // defaults, so that the manifests of pipelines without them stay valid (the model's
    // parameter file is hashed by content, among the inputs, not by its path).
    let model = crate::smooth::tune::ModelOverrides { params: None, ..c.model.clone() };
    if model != crate::smooth::tune::ModelOverrides::default() {
        params["model"] = json!(model);
    }
    if c.processing != super::config::Processing::default() {
        params["processing"] = json!(c.processing);
    }
    Ok(Manifest {
        dovetail_version: env!("CARGO_PKG_VERSION").to_string(),
        params_sha256: bytes_sha256(params.to_string().as_bytes()),
        inputs,
        outputs: Default::default(),
        output_bytes: Default::default(),
    })
}

/// Removes the temporary files (`.<name>.tmp-<pid>…`) a killed run left at the top of the
/// output folder; called only by the holder of the folder's lock.
fn clean_stale_files(out: &Path) -> Result<(), PipelineError> {
    let Ok(entries) = std::fs::read_dir(out) else { return Ok(()) };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') && name.contains(".tmp-") && e.path().is_file() {
            let path = e.path();
            std::fs::remove_file(&path).map_err(PipelineError::io(&path))?;
        }
    }
    Ok(())
}

/// Removes hidden work folders a killed run left for tape `id`.
fn clean_stale(out: &Path, id: &str) -> Result<(), PipelineError> {
    let Ok(entries) = std::fs::read_dir(out) else { return Ok(()) };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with(&format!(".{id}.partial-")) || name.starts_with(&format!(".{id}.old-")) {
            let path = e.path();
            std::fs::remove_dir_all(&path).map_err(PipelineError::io(&path))?;
        }
    }
    Ok(())
}

fn process_tape(p: &Pipeline, tape: &Path, id: &str, force: bool, verify: bool) -> TapeResult {
    let result = |status, reason: Option<String>, data_loss| TapeResult {
        id: id.into(),
        tape: tape.display().to_string(),
        status,
        reason,
        data_loss,
    };
    match process_tape_inner(p, tape, id, force, verify) {
        Ok((status, reason, data_loss)) => result(status, reason, data_loss),
        Err(e) => {
            tracing::error!(tape = %tape.display(), "{e}");
            result(Status::Failed, Some(e.to_string()), vec![])
        }
    }
}

fn process_tape_inner(
    p: &Pipeline,
    tape: &Path,
    id: &str,
    force: bool,
    verify: bool,
) -> Result<(Status, Option<String>, Vec<String>), PipelineError> {
    let out = &p.out_dir;
    clean_stale(out, id)?;
    let final_dir = out.join(id);
    let mut manifest = manifest_for(p, tape)?;
    if !force {
        if let Some(old) = Manifest::read(&final_dir) {
            if old.same_inputs(&manifest) && old.outputs_intact(&final_dir, verify) {
                let loss = std::fs::read_to_string(final_dir.join("data-loss.json"))
                    .ok()
                    .and_then(|t| serde_json::from_str(&t).ok())
                    .unwrap_or_default();
                return Ok((
                    Status::Skipped,
                    Some("manifest matches: inputs, parameters and version unchanged".into()),
                    loss,
                ));
            }
        }
    }
    let work = out.join(format!(".{id}.partial-{}", std::process::id()));
    std::fs::create_dir_all(&work).map_err(PipelineError::io(&work))?;
    let outcome = (|| -> Result<Vec<String>, PipelineError> {
        let stages = run_chain(p, tape, &work)?;
        let loss: Vec<String> =
            stages.iter().flat_map(|(name, o)| o.data_loss.iter().map(move |d| format!("{name}: {d}"))).collect();
        if !loss.is_empty() {
            write_json(&work.join("data-loss.json"), &loss)?;
        }
        (manifest.outputs, manifest.output_bytes) = output_hashes(&work)?;
        write_json(&work.join("manifest.json"), &manifest)?;
        Ok(loss)
    })();
    let loss = match outcome {
        Ok(l) => l,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&work);
            return Err(e);
        }
    };
    // Swap the finished folder into place: old aside, new in, old gone.
    let old = out.join(format!(".{id}.old-{}", std::process::id()));
    if final_dir.exists() {
        std::fs::rename(&final_dir, &old).map_err(PipelineError::io(&final_dir))?;
    }
    std::fs::rename(&work, &final_dir).map_err(PipelineError::io(&work))?;
    if old.exists() {
        std::fs::remove_dir_all(&old).map_err(PipelineError::io(&old))?;
    }
    Ok((Status::Processed, None, loss))
}

/// Runs the pipeline (all tapes, or one with `options.index`).
pub fn run(p: &Pipeline, options: &BatchOptions) -> Result<BatchResult, PipelineError> {
    let ids = p.tape_ids()?;
    let selected: Vec<usize> = match options.index {
        Some(i) if i < p.tapes.len() => vec![i],
        Some(i) => {
            return Err(PipelineError::invalid(
                &p.file,
                "--index",
                format!("{i} is past the last of {} tapes", p.tapes.len()),
            ));
        }
        None => (0..p.tapes.len()).collect(),
    };
    // Batch mode holds the folder's lock; a job-array task holds its tape's lock only.
    let _lock: OutputLock = match options.index {
        None => acquire(&p.out_dir, ".dovetail.lock")?,
        Some(i) => acquire(&p.out_dir, &format!(".{}.lock", ids[i]))?,
    };
    if options.index.is_none() {
        clean_stale_files(&p.out_dir)?;
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let wanted = if p.config.run.parallel_tapes == 0 {
        rayon::current_num_threads().min(cores)
    } else {
        p.config.run.parallel_tapes
    };
    let by_memory = ((p.config.run.memory_budget_gb / GB_PER_TAPE).floor() as usize).max(1);
    let threads = wanted.min(by_memory).max(1);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| PipelineError::Stage {
        tape: PathBuf::new(),
        stage: "batch",
        source: e.into(),
    })?;
    let bar = (options.progress && std::io::stderr().is_terminal()).then(|| {
        let b = indicatif::ProgressBar::new(selected.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} {msg} [{bar:30}] {pos}/{len} tapes, {elapsed} (eta {eta})",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b.set_message(p.config.pipeline.name.clone());
        b
    });
    tracing::info!(pipeline = %p.config.pipeline.name, tapes = selected.len(), threads, "run starts");
    let results: Vec<TapeResult> = pool.install(|| {
        selected
            .par_iter()
            .map(|&i| {
                let t0 = std::time::Instant::now();
                let r = process_tape(p, &p.tapes[i], &ids[i], options.force, options.verify);
                tracing::info!(tape = %r.id, status = ?r.status, seconds = t0.elapsed().as_secs_f64(), data_loss = r.data_loss.len(), "tape done");
                if let Some(b) = &bar {
                    b.inc(1);
                }
                r
            })
            .collect()
    });
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let batch = BatchResult { pipeline: p.config.pipeline.name.clone(), stages: STAGES.to_vec(), tapes: results };
    if options.index.is_none() {
        write_summary(p, &batch)?;
    }
    Ok(batch)
}

/// Builds the summary from the manifests already on disk (the job-array's closing job).
pub fn summarize(p: &Pipeline) -> Result<BatchResult, PipelineError> {
    let _lock = acquire(&p.out_dir, ".dovetail.lock")?;
    clean_stale_files(&p.out_dir)?;
    let ids = p.tape_ids()?;
    let tapes = p
        .tapes
        .iter()
        .zip(&ids)
        .map(|(tape, id)| {
            let dir = p.out_dir.join(id);
            let current = manifest_for(p, tape);
            let (status, reason) = match (Manifest::read(&dir), current) {
                (Some(m), Ok(c)) if m.same_inputs(&c) && m.outputs_intact(&dir, false) => (Status::Processed, None),
                (Some(_), Ok(_)) => (Status::Failed, Some("outputs are out of date or damaged; rerun".to_string())),
                (None, _) => (Status::Failed, Some("no outputs: the tape's job failed or did not run".to_string())),
                (_, Err(e)) => (Status::Failed, Some(e.to_string())),
            };
            let loss = std::fs::read_to_string(dir.join("data-loss.json"))
                .ok()
                .and_then(|t| serde_json::from_str(&t).ok())
                .unwrap_or_default();
            TapeResult { id: id.clone(), tape: tape.display().to_string(), status, reason, data_loss: loss }
        })
        .collect();
    let batch = BatchResult { pipeline: p.config.pipeline.name.clone(), stages: STAGES.to_vec(), tapes };
    write_summary(p, &batch)?;
    Ok(batch)
}

/// `summary.json` and `index.html`, each written only when its bytes change, and the run
/// appended to the folder's log (`pipeline::history`). A skipped tape counts as processed in
/// the summary (its outputs are current), so a rerun's summary is byte-identical to the first
/// run's; its figures are read back from the tape's folder either way.
fn write_summary(p: &Pipeline, b: &BatchResult) -> Result<(), PipelineError> {
    let figures: Vec<TapeFigures> = b
        .tapes
        .iter()
        .map(|t| {
            if t.status == Status::Failed {
                TapeFigures::default()
            } else {
                TapeFigures::read(&p.out_dir.join(&t.id))
            }
        })
        .collect();
    let tapes: Vec<serde_json::Value> = b
        .tapes
        .iter()
        .zip(&figures)
        .map(|(t, f)| {
            let ok = t.status != Status::Failed;
            let reason = if ok { None } else { t.reason.clone() };
            json!({"id": t.id, "tape": Path::new(&t.tape).file_name().map(|n| n.to_string_lossy().into_owned()), "ok": ok, "reason": reason, "data_loss": t.data_loss, "folder": if ok { Some(&t.id) } else { None },
                "sigma_horizontal_rms_m": f.sigma_horizontal_rms_m, "fixes_rejected": f.fixes_rejected, "verdicts": f.verdicts})
        })
        .collect();
    let failed = b.tapes.iter().filter(|t| t.status == Status::Failed).count();
    let with_loss = b.tapes.iter().filter(|t| !t.data_loss.is_empty()).count();
    let median = history::median(figures.iter().filter_map(|f| f.sigma_horizontal_rms_m));
    let v = json!({"pipeline": b.pipeline, "stages": b.stages, "dovetail_version": env!("CARGO_PKG_VERSION"), "tapes": tapes, "failed": failed, "with_data_loss": with_loss, "median_sigma_horizontal_rms_m": median});
    let mut summary = serde_json::to_string_pretty(&v)
        .map_err(|e| PipelineError::io(&p.out_dir.join("summary.json"))(std::io::Error::other(e)))?;
    summary.push('\n');
    write_if_changed(&p.out_dir.join("summary.json"), summary.as_bytes())?;
    let current = RunRecord {
        finished_utc: crate::time::UtcNs::now().to_rfc3339(),
        pipeline: b.pipeline.clone(),
        dovetail_version: env!("CARGO_PKG_VERSION").to_string(),
        summary_sha256: bytes_sha256(summary.as_bytes()),
        tapes: b.tapes.len(),
        failed,
        with_data_loss: with_loss,
        median_sigma_horizontal_rms_m: median,
    };
    let trend = history::trend(&history::read(&p.out_dir), &current.summary_sha256);
    let report = if p.config.outputs.report { "report.html" } else { "ingest.json" };
    let html = index::page(b, &figures, &current, &trend, report);
    write_if_changed(&p.out_dir.join("index.html"), html.as_bytes())?;
    history::append(&p.out_dir, &current)
}

/// Writes `bytes` to `path` (atomically) unless the file already holds exactly them: a rerun
/// that changes nothing leaves the file untouched.
fn write_if_changed(path: &Path, bytes: &[u8]) -> Result<(), PipelineError> {
    if std::fs::read(path).is_ok_and(|old| old == bytes) {
        return Ok(());
    }
    write_atomic(path, bytes).map_err(PipelineError::io(path))
}
