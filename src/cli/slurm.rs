//! `dovetail slurm PIPELINE --tapes LIST`: writes (and with `--submit` submits) a Slurm job
//! array over the tapes of LIST plus the dependent summary job, into `<out>/.slurm/`; the
//! resources each task asks for come from the options below over the pipeline's `[slurm]` table;
//! see docs/operations.md.
//! Must not: submit without `--submit`.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};

use crate::exit;
use crate::pipeline::config::Pipeline;
use crate::pipeline::slurm::{check_mem, check_name, check_time, read_tape_list, scripts, write_scripts, SCRIPTS_DIR};

fn parse_with(check: fn(&str) -> Result<(), String>) -> impl Fn(&str) -> Result<String, String> + Clone {
    move |v| check(v).map(|()| v.to_string())
}

#[derive(Debug, clap::Args)]
pub struct SlurmArgs {
    /// Pipeline file (TOML).
    pub pipeline: PathBuf,
    /// Tape list: one tape path per line, relative to the list file.
    #[arg(long, value_name = "LIST")]
    pub tapes: PathBuf,
    /// Array tasks running at once (the `%K` of `--array=0-N%K`).
    #[arg(long, default_value_t = 4, value_name = "K")]
    pub max_parallel: usize,
    /// Folder for the scripts and job logs (default: <out>/.slurm, a name no tape's outputs take).
    #[arg(long, value_name = "DIR")]
    pub dir: Option<PathBuf>,
    /// Slurm partition(s) of every job (overrides `[slurm] partition`; default: the cluster's).
    #[arg(long, value_name = "NAME", value_parser = parse_with(check_name))]
    pub partition: Option<String>,
    /// Time limit of every job: minutes, HH:MM:SS or D-HH:MM:SS (overrides `[slurm] time`).
    #[arg(long, value_name = "TIME", value_parser = parse_with(check_time))]
    pub time: Option<String>,
    /// Account charged for every job (overrides `[slurm] account`).
    #[arg(long, value_name = "NAME", value_parser = parse_with(check_name))]
    pub account: Option<String>,
    /// CPUs of each array task, at least 1 (overrides `[slurm] cpus_per_task`; default 2).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    pub cpus_per_task: Option<u32>,
    /// Memory of each array task, e.g. 2G or 512M (overrides `[slurm] mem`; default 2G).
    #[arg(long, value_name = "SIZE", value_parser = parse_with(check_mem))]
    pub mem: Option<String>,
    /// Submit with sbatch after writing.
    #[arg(long)]
    pub submit: bool,
}

pub fn run(a: &SlurmArgs) -> Result<i32> {
    let mut p = Pipeline::load(&a.pipeline)?;
    let tapes = read_tape_list(&a.tapes)?;
    // The ids the tasks will use: refused now (two tapes sharing a folder, a hidden id) rather
    // than in every task.
    p.tapes = tapes.clone();
    p.tape_ids()?;
    let mut res = p.config.slurm.resources();
    res.partition = a.partition.clone().or(res.partition);
    res.time = a.time.clone().or(res.time);
    res.account = a.account.clone().or(res.account);
    res.cpus_per_task = a.cpus_per_task.unwrap_or(res.cpus_per_task);
    res.mem = a.mem.clone().unwrap_or(res.mem);
    let dir = a.dir.clone().unwrap_or_else(|| p.out_dir.join(SCRIPTS_DIR));
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let abs = |p: &PathBuf| std::fs::canonicalize(p).with_context(|| format!("cannot resolve {}", p.display()));
    let exe = std::env::current_exe().context("cannot find the dovetail binary")?;
    let dir = abs(&dir)?;
    let s = scripts(
        &exe,
        &abs(&a.pipeline)?,
        &abs(&a.tapes)?,
        tapes.len(),
        a.max_parallel,
        &p.config.pipeline.name,
        &dir,
        &res,
    );
    write_scripts(&dir, &s)?;
    println!(
        "wrote {}/array.sbatch ({} tapes, at most {} at once, {} CPUs and {} each{}{}{}), summary.sbatch and submit.sh",
        dir.display(),
        tapes.len(),
        a.max_parallel,
        res.cpus_per_task,
        res.mem,
        res.partition.as_ref().map(|v| format!(", partition {v}")).unwrap_or_default(),
        res.account.as_ref().map(|v| format!(", account {v}")).unwrap_or_default(),
        res.time.as_ref().map(|v| format!(", time limit {v}")).unwrap_or_default(),
    );
    if a.submit {
        let out = std::process::Command::new("bash")
            .arg(dir.join("submit.sh"))
            .output()
            .context("cannot run sbatch (is Slurm installed?)")?;
        if !out.status.success() {
            bail!("sbatch failed: {}", String::from_utf8_lossy(&out.stderr).trim());
        }
        print!("{}", String::from_utf8_lossy(&out.stdout));
    }
    Ok(exit::SUCCESS)
}
