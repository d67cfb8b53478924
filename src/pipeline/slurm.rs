//! Scale-out on Slurm: a job array with one task per tape (`--array=0-N%K`), each task running
//! `dovetail run PIPELINE --tape-list LIST --index $SLURM_ARRAY_TASK_ID`, and a dependent job
//! that builds the batch summary once every task has ended (`afterany`). The same `--index`
//! reads `JOB_COMPLETION_INDEX` when a Kubernetes indexed job runs the tasks instead.
//! Must not: submit anything unless asked (`--submit`); the scripts are written either way.

use std::path::{Path, PathBuf};

use super::PipelineError;
use crate::export::atomic::write_atomic;

/// Reads a tape list: one path per line, relative to the list's folder; blank lines and `#`
/// comments skipped.
pub fn read_tape_list(list: &Path) -> Result<Vec<PathBuf>, PipelineError> {
    let text = std::fs::read_to_string(list)
        .map_err(|e| PipelineError::TapeList { file: list.into(), what: e.to_string() })?;
    let dir = list.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let tapes: Vec<PathBuf> =
        text.lines().map(str::trim).filter(|l| !l.is_empty() && !l.starts_with('#')).map(|l| dir.join(l)).collect();
    if tapes.is_empty() {
        return Err(PipelineError::TapeList { file: list.into(), what: "lists no tape".into() });
    }
    for (i, t) in tapes.iter().enumerate() {
        if !t.is_file() {
            return Err(PipelineError::TapeList {
                file: list.into(),
                what: format!("entry {i}: {} does not exist", t.display()),
            });
        }
    }
    Ok(tapes)
}

/// The two batch scripts for `tapes` tapes, at most `max_parallel` at once.
pub struct SlurmScripts {
    pub array: String,
    pub summary: String,
    pub submit: String,
}

/// Builds the scripts. `exe` is the dovetail binary the nodes run.
pub fn scripts(
    exe: &Path,
    pipeline: &Path,
    list: &Path,
    tapes: usize,
    max_parallel: usize,
    name: &str,
    log_dir: &Path,
) -> SlurmScripts {
    let q = |p: &Path| shell_quote(&p.display().to_string());
    // A job name is one word for sbatch.
    let name: String =
        name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '-' }).collect();
    let array = format!(
        "#!/bin/bash\n\
         #SBATCH --job-name={name}\n\
         #SBATCH --array=0-{last}%{k}\n\
         #SBATCH --cpus-per-task=2\n\
         #SBATCH --mem=2G\n\
         #SBATCH --output={logs}/tape-%a.out\n\
         # One flight tape per array task (dovetail run --index).\n\
         exec {exe} run {pipeline} --tape-list {list} --index \"$SLURM_ARRAY_TASK_ID\" --log-format json\n",
        last = tapes.saturating_sub(1),
        k = max_parallel.max(1),
        logs = q(log_dir),
        exe = q(exe),
        pipeline = q(pipeline),
        list = q(list),
    );
    let summary = format!(
        "#!/bin/bash\n\
         #SBATCH --job-name={name}-summary\n\
         #SBATCH --output={logs}/summary.out\n\
         # Runs after every array task has ended, whatever their outcome (afterany).\n\
         exec {exe} run {pipeline} --tape-list {list} --summary-only --log-format json\n",
        logs = q(log_dir),
        exe = q(exe),
        pipeline = q(pipeline),
        list = q(list),
    );
    let submit = "#!/bin/bash\n\
                  # Submits the array, then the summary job that depends on it.\n\
                  set -euo pipefail\n\
                  cd \"$(dirname \"$0\")\"\n\
                  array=$(sbatch --parsable array.sbatch)\n\
                  summary=$(sbatch --parsable --dependency=afterany:\"${array%%;*}\" summary.sbatch)\n\
                  echo \"array ${array%%;*} summary ${summary%%;*}\"\n"
        .to_string();
    SlurmScripts { array, summary, submit }
}

/// Writes the scripts into `dir` (atomically, executable).
pub fn write_scripts(dir: &Path, s: &SlurmScripts) -> Result<(), PipelineError> {
    use std::os::unix::fs::PermissionsExt;
    for (name, text) in [("array.sbatch", &s.array), ("summary.sbatch", &s.summary), ("submit.sh", &s.submit)] {
        let path = dir.join(name);
        write_atomic(&path, text.as_bytes()).map_err(PipelineError::io(&path))?;
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).map_err(PipelineError::io(&path))?;
    }
    Ok(())
}

fn shell_quote(s: &str) -> String {
    if s.chars().all(|c| c.is_ascii_alphanumeric() || "/._-+=:,".contains(c)) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// The array index from `--index`, else `SLURM_ARRAY_TASK_ID`, else `JOB_COMPLETION_INDEX`.
pub fn index_from_env(explicit: Option<usize>) -> Result<Option<usize>, String> {
    if explicit.is_some() {
        return Ok(explicit);
    }
    for var in ["SLURM_ARRAY_TASK_ID", "JOB_COMPLETION_INDEX"] {
        if let Ok(v) = std::env::var(var) {
            return v.trim().parse().map(Some).map_err(|_| format!("{var}={v:?} is not an index"));
        }
    }
    Ok(None)
}
