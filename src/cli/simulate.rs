//! `dovetail simulate SCENARIO.toml|PLAN.toml --seed S --out DIR`: simulates a survey flight
//! with known truth and reports what it wrote.
//! Must not: simulate anything itself (`dovetail::sim` does) or print errors (the CLI's
//! `main` does, once).

use std::path::PathBuf;

use anyhow::Context;

use crate::exit;
use crate::sim::{simulate, Scenario};

#[derive(Debug, clap::Args)]
#[command(after_help = "Flies a plan (or the part of it a scenario file selects; every key, unit and \
default is described in docs/simulator.md) and writes into DIR: tape.mcap (INS at the INS rate, \
GNSS fixes at 1 Hz, scanner lines along the rows; metadata records first), truth.parquet and \
truth.csv (the true trajectory of the IMU reference point, one row per INS epoch, the trajectory \
table's columns), retro.csv (the retroreflector survey), plan.toml (the plan flown) and \
flight.json (segments, line ranges, GNSS outliers). The same scenario and seed give byte-identical \
files, whatever the number of threads.\n\nExit codes: 0 done; 1 the scenario or plan is invalid \
(the message names the key and the file) or an output could not be written.")]
pub struct SimulateArgs {
    /// The scenario file (TOML), or a plan file to fly with every default.
    pub scenario: PathBuf,
    /// Seed of every random number of the simulation.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder (created if missing; files are replaced atomically).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: &SimulateArgs) -> anyhow::Result<i32> {
    let scenario = Scenario::load(&a.scenario)?;
    let report = simulate(&scenario, a.seed, &a.out)
        .with_context(|| format!("simulating {} into {}", a.scenario.display(), a.out.display()))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "simulated {:.1} s ({} rows): {} INS epochs, {} GNSS fixes ({} no-fix, {} outliers), {} scan lines in {:.1} s",
            report.duration_s,
            report.rows_flown,
            report.ins_epochs,
            report.gnss_fixes,
            report.gnss_no_fix,
            report.gnss_outliers,
            report.scan_lines,
            report.elapsed_s
        );
        for f in &report.files {
            println!("  {}", f.display());
        }
    }
    Ok(exit::SUCCESS)
}
