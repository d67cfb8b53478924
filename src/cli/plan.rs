//! `dovetail plan PLAN.toml`: plans a survey mission and prints its summary (or the whole plan
//! as JSON), optionally writing the output folder.
//! Must not: compute any part of the plan (`dovetail::plan` does) or print errors (the CLI's
//! `main` does, once).

use std::path::PathBuf;

use anyhow::Context;
use clap::ValueEnum;

use crate::exit;
use crate::plan::{output, Compat, Plan};

/// `--compat` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CompatArg {
    /// The planner's own rules: rows rounded up to cover the patch, rows − 1 turns.
    None,
    /// The briefing's figures: rows rounded to the nearest whole row (may under-cover the
    /// patch), turns as the plan's `[briefing] turns` key says.
    Briefing,
}

#[derive(Debug, clap::Args)]
#[command(after_help = "Plans a survey mission from a plan file (TOML; every key, unit and default is \
described in docs/plan.md): rows that dovetail across the patch with alternating direction, the INS \
waypoints grouped into LASERNAV II flight plans (255 waypoints in at most 20 plans of 2-20 \
waypoints, the rest in the supplementary GPS receiver), fiducial retroreflectors every 1 km on the \
row borders, end-of-row markers with alternating balloon colours, the retroreflector survey, the \
time budget (rows, turns, transit, total) and a verdict against the limits.\n\n\
Exit codes: 0 the plan was made (feasible, or infeasible without --strict: the verdict says which \
limit is exceeded and what would fix it); 1 the plan file is invalid (the message names the key \
and the file), an output could not be written, or --strict and the plan is infeasible.")]
pub struct PlanArgs {
    /// The plan file (TOML), e.g. pipelines/plan-approx-10x10-gps.toml.
    pub plan: PathBuf,
    /// Write plan.json, waypoints.csv, markers.csv, retro.csv (the retroreflector survey),
    /// plan.geojson and plan.kml into this folder (created if missing; files are replaced
    /// atomically).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the whole plan as JSON on stdout instead of the human summary.
    #[arg(long)]
    pub json: bool,
    /// Rounding and counting rules; overrides the plan file's `compat` key (default: the file's,
    /// else `none`).
    #[arg(long, value_enum, value_name = "MODE")]
    pub compat: Option<CompatArg>,
    /// Exit with status 1 when the plan is infeasible (it is still printed and written).
    #[arg(long)]
    pub strict: bool,
}

/// Runs `dovetail plan`; returns the exit code.
pub fn run(args: &PlanArgs) -> anyhow::Result<i32> {
    let compat = args.compat.map(|c| match c {
        CompatArg::None => Compat::None,
        CompatArg::Briefing => Compat::Briefing,
    });
    let plan = Plan::from_file(&args.plan, compat)?;
    if let Some(dir) = &args.out {
        let written =
            output::write_outputs(&plan, dir).with_context(|| format!("writing the plan to {}", dir.display()))?;
        for path in &written {
            tracing::info!("wrote {}", path.display());
        }
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&output::to_json(&plan))?);
    } else {
        print!("{}", output::summary(&plan));
    }
    if args.strict && !plan.verdict.feasible {
        anyhow::bail!("plan {} is infeasible (--strict)", args.plan.display());
    }
    Ok(exit::SUCCESS)
}
