//! `dovetail run PIPELINE`: the whole chain over every tape of a pipeline file, idempotent and
//! resumable (see docs/operations.md); or, with `--tape-list LIST --index N`, one tape of a job
//! array; or, with `--summary-only`, the batch summary from what the tasks left.
//! Must not: print per-tape detail on stdout beyond the closing table (logs go to stderr).

use std::path::PathBuf;

use anyhow::Result;

use crate::pipeline::batch::{self, BatchOptions, Status};
use crate::pipeline::config::Pipeline;
use crate::pipeline::slurm::{index_from_env, read_tape_list};

#[derive(Debug, clap::Args)]
#[command(after_help = "Exit codes: 0 every tape done (or up to date), 1 the pipeline could not run (bad file, \
locked output folder) or, with --index, the tape failed, 3 finished but some tapes failed or lost data (see \
summary.json; with --index: the tape lost data).")]
pub struct RunArgs {
    /// Pipeline file (TOML); see docs/operations.md.
    pub pipeline: PathBuf,
    /// Redo every tape, even those whose manifest says they are up to date.
    #[arg(long)]
    pub force: bool,
    /// Re-hash the outputs of tapes found up to date (default: their presence and sizes are
    /// checked; the inputs are always re-hashed).
    #[arg(long)]
    pub verify: bool,
    /// Take the tapes from this list (one path per line, relative to the list) instead of the
    /// pipeline's `inputs.tapes`.
    #[arg(long, value_name = "LIST")]
    pub tape_list: Option<PathBuf>,
    /// Process only tape N of the list (0-based); defaults to $SLURM_ARRAY_TASK_ID or
    /// $JOB_COMPLETION_INDEX when one is set and --tape-list is given.
    #[arg(long, value_name = "N")]
    pub index: Option<usize>,
    /// Only build summary.json and index.html from the tapes' manifests (a job array's last job).
    #[arg(long)]
    pub summary_only: bool,
    /// No progress bar, even on a terminal.
    #[arg(long)]
    pub no_progress: bool,
}

pub fn run(a: &RunArgs) -> Result<i32> {
    let mut p = Pipeline::load(&a.pipeline)?;
    let mut index = a.index;
    if let Some(list) = &a.tape_list {
        p.tapes = read_tape_list(list)?;
        if !a.summary_only {
            index = index_from_env(a.index).map_err(anyhow::Error::msg)?;
        }
    }
    let result = if a.summary_only {
        batch::summarize(&p)?
    } else {
        batch::run(&p, &BatchOptions { force: a.force, index, progress: !a.no_progress, verify: a.verify })?
    };
    for t in &result.tapes {
        let status = match t.status {
            Status::Processed => "processed",
            Status::Skipped => "up to date",
            Status::Failed => "FAILED",
        };
        let extra = match (&t.reason, t.data_loss.is_empty()) {
            (Some(r), _) if t.status == Status::Failed => format!(": {r}"),
            (_, false) => format!(" (data loss: {})", t.data_loss.join("; ")),
            _ => String::new(),
        };
        println!("{:<24} {status}{extra}", t.id);
    }
    // One tape of a job array: a failed tape fails the task (exit 1); data loss alone is exit 3,
    // which the array script records and ends COMPLETED.
    if index.is_some() && !a.summary_only && result.tapes.iter().any(|t| t.status == Status::Failed) {
        return Ok(crate::exit::ERROR);
    }
    Ok(result.exit_code())
}
