//! `dovetail evaluate EVALUATION.toml --out DIR`: the briefing's seven questions answered by
//! measurement — evaluation.json, evaluation.md and evaluation.html in DIR — with a progress
//! bar on stderr and each answer on stdout.
//! Must not: compute anything itself (`dovetail::evaluate` does) or print errors (`main` does).

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::Context;

use crate::evaluate::{evaluate, write_all, EvaluationConfig, STEPS};
use crate::exit;

#[derive(Debug, clap::Args)]
#[command(after_help = "Answers the seven questions of the briefing's GOALS slide (type of navaids, rate of \
fixes, the LASERNAV II model, the navaid models, geodetic position on the tape, INS tilts for motion \
compensation, waypoints for mission planning) from one run of the covariance study, the planner, short \
simulated flights, the smoother and the georeferencing, all seeded (docs/evaluate.md describes the file and \
every figure). Writes into DIR: evaluation.json, evaluation.md, evaluation.html (self-contained, plots \
inlined), plots/*.svg, and under DIR/work/ the scenario files, tapes, trajectories and georeferencing runs \
the report's commands name. The same file gives the same bytes, whatever the number of threads.\n\n\
Exit codes: 0 done; 1 the evaluation file is invalid (the message names the file and the key), a stage \
failed, or an output could not be written.")]
pub struct EvaluateArgs {
    /// The evaluation file (TOML), e.g. pipelines/evaluation.toml.
    pub config: PathBuf,
    /// Output folder (created if missing; files are replaced atomically).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

pub fn run(a: &EvaluateArgs) -> anyhow::Result<i32> {
    let config = EvaluationConfig::load(&a.config)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let bar = if std::io::stderr().is_terminal() {
        let b = indicatif::ProgressBar::new(STEPS);
        b.set_style(
            indicatif::ProgressStyle::with_template("{spinner} [{bar:30}] {pos}/{len} {msg}, {elapsed}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let shown = a.config.display().to_string();
    let evaluation = evaluate(&config, &a.out, &shown, &bar).with_context(|| format!("evaluating {shown}"))?;
    bar.finish_and_clear();
    let files =
        write_all(&evaluation, &a.out).with_context(|| format!("writing the evaluation to {}", a.out.display()))?;
    println!("{}", evaluation.name);
    for s in evaluation.sections.iter().chain([&evaluation.recommendation, &evaluation.disagreements]) {
        println!("\n{}. {} [{}]\n  {}", s.number, s.title, s.verdict.name(), s.answer);
    }
    println!();
    for f in files.iter().filter(|f| f.parent() == Some(a.out.as_path())) {
        println!("wrote {}", f.display());
    }
    Ok(exit::SUCCESS)
}
