//! `dovetail study STUDY.toml [--out DIR] [--json]`: runs the covariance trade study and
//! writes its tables and sawtooth plots.
//!
//! Prints the tables (or, with `--json`, the per-case summary) on stdout. Must not: compute
//! anything itself — `dovetail::study` does.

use std::path::PathBuf;

use anyhow::Context;

use crate::ins::LasernavParams;
use crate::study::{report, run_study, StudyConfig};

#[derive(Debug, clap::Args)]
pub struct StudyArgs {
    /// The study file (e.g. pipelines/lasernav-study.toml).
    pub study: PathBuf,
    /// Folder for tables (Markdown, CSV, JSON) and plots (PNG); nothing is written without it.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the per-case summary as JSON instead of the tables.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: &StudyArgs) -> anyhow::Result<i32> {
    let config = StudyConfig::load(&a.study)?;
    let params = match &config.ins.parameters {
        Some(p) => LasernavParams::load(&config.base_dir.join(p))?,
        None => LasernavParams::builtin(),
    };
    let results = run_study(&config, &params).with_context(|| format!("study {}", a.study.display()))?;
    let variants: Vec<String> = config.ins.variants.iter().map(|v| v.name.clone()).collect();
    let intervals: Vec<u32> = config.cases.intervals_s.iter().map(|&t| t as u32).collect();
    if let Some(dir) = &a.out {
        let files = report::write_all(
            &results,
            &variants,
            &intervals,
            dir,
            (config.report.plot_width_px, config.report.plot_height_px),
        )?;
        tracing::info!("wrote {} files to {}", files.len(), dir.display());
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report::summary_json(&results))?);
    } else {
        for v in &variants {
            let (pos, tilt) = report::tables(&results, v, &intervals);
            println!("{}\n{}", pos.markdown(), tilt.markdown());
        }
        println!(
            "{} cases, {} steps of {} s each, computed in {:.3} s",
            results.cases.len(),
            results.steps,
            results.step_s,
            results.elapsed_s
        );
    }
    Ok(crate::exit::SUCCESS)
}
