//! `kf simulate`: seeded sample functions of a model, written as CSV (x.csv with k = 0..K,
//! z.csv with k = 1..K in the `kf run` measurement layout), with the stationarity verdict.
//! Must not: draw from anything but the seed.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use serde_json::json;

use super::measurements::cell;
use crate::exit;
use crate::export::atomic::write_atomic;
use crate::export::text::json_vector;
use crate::kf::model::Model;
use crate::kf::scalar::{Scalar, C64};
use crate::kf::simulate::{sample_function, stationarity, NoiseFactors};

#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Model file (TOML or JSON).
    pub model: PathBuf,
    /// Number of steps K.
    #[arg(long)]
    pub steps: usize,
    /// Seed of the PCG-64 generator; the same seed gives bit-identical output.
    #[arg(long)]
    pub seed: u64,
    /// Write x.csv, z.csv and stationarity.json into this folder (else x and z go to stdout).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print JSON (x, z, stationarity) instead of CSV.
    #[arg(long)]
    pub json: bool,
    /// Run a real model in complex arithmetic.
    #[arg(long)]
    pub complex: bool,
    /// Sample functions in the ensemble that classifies the process as stationary or not.
    #[arg(long, default_value_t = 200)]
    pub ensemble: usize,
    /// How Φ and Qd are computed from F.
    #[arg(long, default_value = "pade", value_parser = crate::cli::choice::<crate::kf::expm::Method>())]
    pub method: crate::kf::expm::Method,
}

pub fn run(a: &SimulateArgs) -> Result<i32> {
    let m = Model::load(&a.model)?;
    if m.complex || a.complex {
        run_t::<C64>(a, &m)
    } else {
        run_t::<f64>(a, &m)
    }
}

fn run_t<T: Scalar>(a: &SimulateArgs, m: &Model) -> Result<i32> {
    let s = m.system::<T>()?;
    let d = s.discrete(a.method)?;
    let factors = NoiseFactors::new(&d, s.p0()?)?;
    let sf = sample_function(&d, &s.x0, &factors, a.steps, a.seed);
    let st = stationarity(&d, &s.x0, &factors, a.steps.max(8), a.ensemble.max(1), a.seed);
    let n = s.x0.len();
    let mdim = d.h.nrows();
    let mut x_csv = String::from("k,t_s");
    for i in 1..=n {
        let _ = write!(x_csv, ",x{i}");
    }
    x_csv.push('\n');
    for (k, x) in sf.x.iter().enumerate() {
        let _ = write!(x_csv, "{k},{:e}", k as f64 * d.dt_s);
        for v in x.iter() {
            let _ = write!(x_csv, ",{}", cell(*v));
        }
        x_csv.push('\n');
    }
    let mut z_csv = (1..=mdim).map(|i| format!("z{i}")).collect::<Vec<_>>().join(",");
    z_csv.push('\n');
    for z in &sf.z {
        z_csv.push_str(&z.iter().map(|v| cell(*v)).collect::<Vec<_>>().join(","));
        z_csv.push('\n');
    }
    let verdict = json!({"stationarity": st, "seed": a.seed, "steps": a.steps, "dt_s": d.dt_s});
    if let Some(dir) = &a.out {
        write_atomic(&dir.join("x.csv"), x_csv.as_bytes())?;
        write_atomic(&dir.join("z.csv"), z_csv.as_bytes())?;
        write_atomic(
            &dir.join("stationarity.json"),
            format!("{}\n", serde_json::to_string_pretty(&verdict)?).as_bytes(),
        )?;
    }
    if a.json {
        let v = json!({
            "x": sf.x.iter().map(json_vector).collect::<Vec<_>>(),
            "z": sf.z.iter().map(json_vector).collect::<Vec<_>>(),
            "stationarity": st,
            "seed": a.seed,
        });
        println!("{}", serde_json::to_string(&v)?);
    } else if a.out.is_none() {
        print!("{x_csv}");
    } else {
        println!(
            "{} steps (seed {}) → {}: {} (spectral radius of Φ {:.4}; ensemble second-moment ratio {:.3e})",
            a.steps,
            a.seed,
            a.out.as_ref().map(|d| d.display().to_string()).unwrap_or_default(),
            if st.stationary { "stationary" } else { "non-stationary" },
            st.spectral_radius,
            st.second_moment_ratio
        );
    }
    Ok(exit::SUCCESS)
}
