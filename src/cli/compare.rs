//! `dovetail compare TRAJECTORY TRUTH [--json]`: RMS and maximum errors of a trajectory table
//! against a truth table per component (east, north, up m; roll, pitch, heading deg).
//! Must not: compute anything itself (`dovetail::smooth::truth` does) or print errors.

use std::path::PathBuf;

use crate::exit;
use crate::smooth::truth::{compare, read, COMPONENTS};

#[derive(Debug, clap::Args)]
#[command(after_help = "Both tables are trajectory tables (parquet, or CSV by extension) with the \
columns of shared/contracts/outputs.md; rows are matched by time_s within 1 ms.\n\nExit codes: 0 done; \
1 a table cannot be read or has no matching rows.")]
pub struct CompareArgs {
    /// The trajectory (trajectory.parquet or .csv).
    pub trajectory: PathBuf,
    /// The truth (truth.parquet or .csv).
    pub truth: PathBuf,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: &CompareArgs) -> anyhow::Result<i32> {
    let traj = read(&a.trajectory)?;
    let truth = read(&a.truth)?;
    let c = compare(&traj, &truth);
    if c.matched == 0 {
        anyhow::bail!("no row of {} matches a row of {} by time_s", a.trajectory.display(), a.truth.display());
    }
    if a.json {
        let mut v = serde_json::json!({"matched": c.matched, "unmatched": c.unmatched,
            "horizontal_rms_m": c.horizontal_rms_m});
        for (k, name) in COMPONENTS.iter().enumerate() {
            v[*name] = serde_json::json!({"rms": c.rms[k], "max_abs": c.max_abs[k]});
        }
        if let (Some(r), Some(m)) = (c.velocity_rms_mps, c.velocity_max_abs_mps) {
            for (k, name) in ["vel_e_mps", "vel_n_mps", "vel_u_mps"].iter().enumerate() {
                v[*name] = serde_json::json!({"rms": r[k], "max_abs": m[k]});
            }
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("{} rows matched, {} unmatched", c.matched, c.unmatched);
        println!("{:<12} {:>14} {:>14}", "component", "rms", "max |error|");
        for (k, name) in COMPONENTS.iter().enumerate() {
            println!("{:<12} {:>14.6e} {:>14.6e}", name, c.rms[k], c.max_abs[k]);
        }
        if let (Some(r), Some(m)) = (c.velocity_rms_mps, c.velocity_max_abs_mps) {
            for (k, name) in ["vel_e_mps", "vel_n_mps", "vel_u_mps"].iter().enumerate() {
                println!("{:<12} {:>14.6e} {:>14.6e}", name, r[k], m[k]);
            }
        }
        println!("horizontal rms {:.6e} m", c.horizontal_rms_m);
    }
    Ok(exit::SUCCESS)
}
