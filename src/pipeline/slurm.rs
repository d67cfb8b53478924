//! Scale-out on Slurm: a job array with one task per tape (`--array=0-N%K`), each task running
//! `dovetail run PIPELINE --tape-list LIST --index $SLURM_ARRAY_TASK_ID`, and a dependent job
//! that builds the batch summary once every task has ended (`afterany`). The same `--index`
//! reads `JOB_COMPLETION_INDEX` when a Kubernetes indexed job runs the tasks instead. The
//! scripts and logs go to `<out>/.slurm/`, a name no tape's output folder can take; the resources
//! come from `dovetail slurm`'s options over the pipeline's `[slurm]` table.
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

/// The folder under the output folder that holds the scripts and job logs. A tape's outputs go
/// under its id (the file stem), and ids starting with `.` are refused
/// ([`super::config::Pipeline::tape_ids`]), so no tape can write here.
pub const SCRIPTS_DIR: &str = ".slurm";

/// What each array task asks Slurm for (`--partition`, `--time`, `--account`,
/// `--cpus-per-task`, `--mem`); the summary job gets the partition, account and time limit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Resources {
    pub partition: Option<String>,
    pub time: Option<String>,
    pub account: Option<String>,
    pub cpus_per_task: u32,
    pub mem: String,
}

impl Default for Resources {
    /// One tape through the whole chain: 2 CPUs and 2 GB, the cluster's default partition,
    /// account and time limit.
    fn default() -> Self {
        Resources { partition: None, time: None, account: None, cpus_per_task: 2, mem: "2G".into() }
    }
}

/// Checks a memory request: a positive whole number with an optional unit K, M, G or T
/// (Slurm's default unit is M), e.g. `2G`, `512M`, `4096`.
pub fn check_mem(v: &str) -> Result<(), String> {
    let digits = v.strip_suffix(['K', 'M', 'G', 'T', 'k', 'm', 'g', 't']).unwrap_or(v);
    match digits.parse::<u64>() {
        Ok(n) if n > 0 && digits.bytes().all(|b| b.is_ascii_digit()) => Ok(()),
        _ => Err(format!(
            "{v:?} is not a memory size; give a positive whole number with K, M, G or T, e.g. \"2G\" or \"512M\""
        )),
    }
}

/// Checks a time limit in one of Slurm's forms: `MM`, `MM:SS`, `HH:MM:SS`, `D-HH`, `D-HH:MM`,
/// `D-HH:MM:SS` (minutes and seconds after the first field below 60), not zero.
pub fn check_time(v: &str) -> Result<(), String> {
    let bad = || {
        format!(
            "{v:?} is not a time limit; give minutes (\"90\"), HH:MM:SS (\"02:00:00\") or D-HH:MM:SS (\"1-12:00:00\")"
        )
    };
    let num = |f: &str| -> Option<u64> {
        (!f.is_empty() && f.len() <= 6 && f.bytes().all(|b| b.is_ascii_digit())).then(|| f.parse().ok()).flatten()
    };
    let (days, rest) = match v.split_once('-') {
        Some((d, r)) => (Some(num(d).ok_or_else(bad)?), r),
        None => (None, v),
    };
    let fields: Vec<u64> = rest.split(':').map(num).collect::<Option<_>>().ok_or_else(bad)?;
    // Without days: MM, MM:SS, HH:MM:SS; with days: HH, HH:MM, HH:MM:SS.
    let ok = match (days, fields.as_slice()) {
        (None, [_]) => true,
        (None, [_, s]) => *s < 60,
        (None, [_, m, s]) | (Some(_), [_, m, s]) => *m < 60 && *s < 60,
        (Some(_), [h]) => *h < 24,
        (Some(_), [h, m]) => *h < 24 && *m < 60,
        _ => false,
    };
    let hours_ok = days.is_none() || fields[0] < 24;
    if !(ok && hours_ok) {
        return Err(bad());
    }
    if days.unwrap_or(0) == 0 && fields.iter().all(|&f| f == 0) {
        return Err(format!("{v:?} is a zero time limit"));
    }
    Ok(())
}

/// Checks a partition or account name: letters, digits, `_`, `-`, `.` (and `,` between
/// partitions), not empty.
pub fn check_name(v: &str) -> Result<(), String> {
    if !v.is_empty() && v.chars().all(|c| c.is_ascii_alphanumeric() || "_-.,".contains(c)) {
        Ok(())
    } else {
        Err(format!("{v:?} is not a Slurm name; use letters, digits, '_', '-' and '.'"))
    }
}

/// Checks a CPU count: at least 1.
pub fn check_cpus(v: i64) -> Result<u32, String> {
    u32::try_from(v).ok().filter(|&n| n >= 1).ok_or_else(|| format!("is {v}; give at least 1 CPU"))
}

/// The batch scripts for `tapes` tapes, at most `max_parallel` at once.
pub struct SlurmScripts {
    pub array: String,
    pub summary: String,
    pub submit: String,
}

/// Builds the scripts. `exe` is the dovetail binary the nodes run. An array task that ends with
/// exit 3 (the tape finished with data loss) ends COMPLETED: the task writes dovetail's line
/// for the tape to `<log_dir>/tape-<N>.data-loss`, and the summary job prints these files after
/// the summary (which lists the data loss per tape). Any other non-zero exit fails the task.
// Every argument is one line of the sbatch header or one path the scripts name; a struct
// would only rename them (the tests call it with each varied).
#[allow(clippy::too_many_arguments)]
pub fn scripts(
    exe: &Path,
    pipeline: &Path,
    list: &Path,
    tapes: usize,
    max_parallel: usize,
    name: &str,
    log_dir: &Path,
    res: &Resources,
) -> SlurmScripts {
    let q = |p: &Path| shell_quote(&p.display().to_string());
    // A job name is one word for sbatch.
    let name: String =
        name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '-' }).collect();
    let mut common = String::new();
    for (opt, v) in [("partition", &res.partition), ("account", &res.account), ("time", &res.time)] {
        if let Some(v) = v {
            common.push_str(&format!("#SBATCH --{opt}={}\n", shell_quote(v)));
        }
    }
    let array = format!(
        "#!/bin/bash\n\
         #SBATCH --job-name={name}\n\
         #SBATCH --array=0-{last}%{k}\n\
         {common}\
         #SBATCH --cpus-per-task={cpus}\n\
         #SBATCH --mem={mem}\n\
         #SBATCH --output={logs}/tape-%a.out\n\
         # One flight tape per array task (dovetail run --index). Exit 3 (finished with data loss)\n\
         # ends the task COMPLETED and is recorded in tape-<N>.data-loss for the summary job;\n\
         # exit 1 (or any other code) fails it.\n\
         task=\"$SLURM_ARRAY_TASK_ID\"\n\
         loss={logs}/tape-\"$task\".data-loss\n\
         rm -f \"$loss\"\n\
         out=$({exe} run {pipeline} --tape-list {list} --index \"$task\" --log-format json)\n\
         rc=$?\n\
         [ -n \"$out\" ] && printf '%s\\n' \"$out\"\n\
         if [ \"$rc\" -eq 3 ]; then\n\
         \x20 printf 'task %s: %s\\n' \"$task\" \"$out\" > \"$loss\"\n\
         \x20 echo \"dovetail: tape $task finished with data loss (exit 3); recorded in $loss\" >&2\n\
         \x20 exit 0\n\
         fi\n\
         exit \"$rc\"\n",
        last = tapes.saturating_sub(1),
        k = max_parallel.max(1),
        cpus = res.cpus_per_task.max(1),
        mem = shell_quote(&res.mem),
        logs = q(log_dir),
        exe = q(exe),
        pipeline = q(pipeline),
        list = q(list),
    );
    let summary = format!(
        "#!/bin/bash\n\
         #SBATCH --job-name={name}-summary\n\
         {common}\
         #SBATCH --output={logs}/summary.out\n\
         # Runs after every array task has ended, whatever their outcome (afterany). Exit 3 (some\n\
         # tape failed or lost data) is reported in summary.json and index.html and ends the job\n\
         # COMPLETED; exit 1 (no summary could be built) fails it.\n\
         {exe} run {pipeline} --tape-list {list} --summary-only --log-format json\n\
         rc=$?\n\
         for f in {logs}/tape-*.data-loss; do\n\
         \x20 [ -e \"$f\" ] && echo \"data loss: $(cat \"$f\")\"\n\
         done\n\
         [ \"$rc\" -eq 3 ] && exit 0\n\
         exit \"$rc\"\n",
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
