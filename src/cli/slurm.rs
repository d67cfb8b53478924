//! `dovetail slurm PIPELINE --tapes LIST`: writes (and with `--submit` submits) a Slurm job
//! array over the tapes of LIST plus the dependent summary job; see docs/operations.md.
//! Must not: submit without `--submit`.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};

use crate::exit;
use crate::pipeline::config::Pipeline;
use crate::pipeline::slurm::{read_tape_list, scripts, write_scripts};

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
    /// Folder for the scripts and job logs (default: <out>/slurm).
    #[arg(long, value_name = "DIR")]
    pub dir: Option<PathBuf>,
    /// Submit with sbatch after writing.
    #[arg(long)]
    pub submit: bool,
}

pub fn run(a: &SlurmArgs) -> Result<i32> {
    let p = Pipeline::load(&a.pipeline)?;
    let tapes = read_tape_list(&a.tapes)?;
    let dir = a.dir.clone().unwrap_or_else(|| p.out_dir.join("slurm"));
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let abs = |p: &PathBuf| std::fs::canonicalize(p).with_context(|| format!("cannot resolve {}", p.display()));
    let exe = std::env::current_exe().context("cannot find the dovetail binary")?;
    let dir = abs(&dir)?;
    let s =
        scripts(&exe, &abs(&a.pipeline)?, &abs(&a.tapes)?, tapes.len(), a.max_parallel, &p.config.pipeline.name, &dir);
    write_scripts(&dir, &s)?;
    println!(
        "wrote {}/array.sbatch ({} tapes, at most {} at once), summary.sbatch and submit.sh",
        dir.display(),
        tapes.len(),
        a.max_parallel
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
