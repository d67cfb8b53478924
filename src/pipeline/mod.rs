//! Pipelines: a TOML file under `pipelines/` says which tapes to process, with which models and
//! options, and which outputs to write; `dovetail run` runs the chain per tape, tapes in
//! parallel, idempotently and resumably, and `dovetail slurm` spreads it over a cluster.
//!
//! `config` reads and checks pipeline files; `manifest` hashes inputs, parameters and outputs
//! and decides what is up to date; `lock` keeps two runs off one output folder; `stages` is the
//! per-tape chain; `batch` runs many tapes and writes the summary, `index` its index.html and
//! `history` the log of runs the index compares against; `slurm` writes job arrays.
//! Must not: leave a half-written output visible (a tape's outputs appear all at once, by
//! renaming its finished folder into place).

pub mod batch;
pub mod config;
pub mod history;
pub(crate) mod index;
pub mod lock;
pub(crate) mod manifest;
pub mod slurm;
pub(crate) mod stages;

use std::path::PathBuf;

/// Errors of the pipeline layer, each naming the file and what to do.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error(transparent)]
    File(#[from] crate::FileError),
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("output folder {dir} is locked by another dovetail run ({holder}); wait for it to finish, or remove {lock} if no run is alive")]
    Locked { dir: PathBuf, lock: PathBuf, holder: String },
    #[error("tape list {file}: {what}")]
    TapeList { file: PathBuf, what: String },
    /// (The message repeats the stage's error, and it stays the `source`: a reader of the
    /// chain sees where it came from; `cli` prints a source its parent already shows once.)
    #[error("tape {tape}: stage `{stage}`: {source}")]
    Stage { tape: PathBuf, stage: &'static str, source: StageError },
}

/// The error of a stage of the per-tape chain, as that stage reported it.
#[derive(Debug, thiserror::Error)]
pub enum StageError {
    #[error(transparent)]
    Tape(#[from] crate::tape::TapeError),
    #[error(transparent)]
    Params(#[from] crate::ins::InsError),
    #[error(transparent)]
    Smooth(#[from] crate::smooth::SmoothError),
    #[error(transparent)]
    Georef(#[from] crate::georef::GeorefError),
    #[error(transparent)]
    Strips(#[from] crate::strips::StripsError),
    #[error(transparent)]
    Report(#[from] crate::export::report::ReportError),
    /// The batch's worker pool could not start.
    #[error(transparent)]
    Pool(#[from] rayon::ThreadPoolBuildError),
}

/// Writes `v` as pretty JSON with a final newline, atomically (temporary name, then rename).
pub(crate) fn write_json(path: &std::path::Path, v: &impl serde::Serialize) -> Result<(), PipelineError> {
    let mut text = serde_json::to_string_pretty(v)
        .map_err(|e| PipelineError::Io { path: path.into(), source: std::io::Error::other(e.to_string()) })?;
    text.push('\n');
    crate::export::atomic::write_atomic(path, text.as_bytes()).map_err(PipelineError::io(path))
}

/// The kind of file in the pipeline's [`crate::FileError`]s.
pub(crate) const KIND: &str = "pipeline file";

impl PipelineError {
    /// A value of the pipeline file `file` at `key` that cannot be used.
    pub(crate) fn invalid(file: &std::path::Path, key: &str, what: impl std::fmt::Display) -> PipelineError {
        crate::FileError::invalid(KIND, file, format!("`{key}`: {what}")).into()
    }

    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> PipelineError {
        let path = path.into();
        move |source| PipelineError::Io { path, source }
    }
}
