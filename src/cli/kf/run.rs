//! `kf run` (filter and smoother over a measurement file) and `kf covariance` (the same
//! recursion on covariances alone, the briefing's covariance analysis), both able to write the
//! sawtooth CSV and PNG.
//! Must not: print per-step tables to a terminal (they go to --json or files).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use nalgebra::DVector;
use serde_json::{json, Value};

use super::{measurements, ModelArgs};
use crate::exit;
use crate::export::sawtooth::Sawtooth;
use crate::export::text::{json_matrix, json_vector, sci};
use crate::kf::filter::{forward, smooth, Estimate};
use crate::kf::model::Model;
use crate::kf::scalar::{Scalar, C64};

#[derive(Debug, Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub common: ModelArgs,
    /// Measurement CSV: header row, one row per step k = 1..K, m columns; empty cells are
    /// missing components (a fully empty row only predicts).
    #[arg(long, value_name = "Z.csv")]
    pub measurements: PathBuf,
    /// Also run the fixed-interval Rauch–Tung–Striebel smoother.
    #[arg(long)]
    pub smooth: bool,
    /// Write sawtooth.csv and sawtooth.png (predicted and updated variances) into this folder.
    #[arg(long, value_name = "DIR")]
    pub sawtooth: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct CovarianceArgs {
    #[command(flatten)]
    pub common: ModelArgs,
    /// Number of steps K.
    #[arg(long)]
    pub steps: usize,
    /// Apply a measurement update every N steps (0: never).
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub update_every: usize,
    /// Write sawtooth.csv and sawtooth.png into this folder.
    #[arg(long, value_name = "DIR")]
    pub sawtooth: Option<PathBuf>,
}

fn estimates_json<T: Scalar>(e: &[Estimate<T>]) -> Value {
    json!({"x": e.iter().map(|e| json_vector(&e.x)).collect::<Vec<_>>(), "P": e.iter().map(|e| json_matrix(&e.p)).collect::<Vec<_>>()})
}

/// Writes sawtooth.csv and sawtooth.png of a run's predicted and filtered covariances.
fn write_sawtooth<T: Scalar>(
    dir: &Path,
    dt_s: f64,
    predicted: &[Estimate<T>],
    filtered: &[Estimate<T>],
    title: &str,
) -> Result<()> {
    let n = filtered.first().map_or(0, |e| e.x.len());
    let st = Sawtooth {
        dt_s,
        predicted: predicted.iter().map(|e| &e.p).collect(),
        updated: filtered.iter().map(|e| &e.p).collect(),
        names: (1..=n).map(|i| format!("x{i}")).collect(),
    };
    Ok(st.write(dir, title)?)
}

pub fn run(a: &RunArgs) -> Result<i32> {
    let m = a.common.load()?;
    if a.common.complex_for(&m) {
        run_t::<C64>(a, &m)
    } else {
        run_t::<f64>(a, &m)
    }
}

fn run_t<T: Scalar>(a: &RunArgs, m: &Model) -> Result<i32> {
    let s = m.system::<T>()?;
    let d = s.discrete(a.common.method)?;
    let table = measurements::read::<T>(&a.measurements, Some(d.h.nrows()))?;
    if table.rows.is_empty() {
        bail!("{}: no measurement rows (one row per step k = 1..K)", a.measurements.display());
    }
    let run =
        forward(&d, &s.x0, s.p0()?, &table.rows).with_context(|| format!("filtering {}", a.measurements.display()))?;
    let smoothed = if a.smooth { Some(smooth(&d, &run)?) } else { None };
    let (predicted, filtered) = (run.predicted(), run.filtered());
    if let Some(dir) = &a.sawtooth {
        write_sawtooth(dir, d.dt_s, &predicted, &filtered, &format!("Sawtooth covariance: {}", m.file.display()))?;
    }
    let mut v = json!({
        "filtered": estimates_json(&filtered),
        "predicted": estimates_json(&predicted),
        "nis": run.nis.iter().map(|n| n.map(|(v, _)| v)).collect::<Vec<_>>(),
    });
    if let Some(sm) = &smoothed {
        v["smoothed"] = estimates_json(sm);
    }
    if !a.common.emit_json(&v)? {
        let k = filtered.len();
        let updates = run.nis.iter().filter(|n| n.is_some()).count();
        let (nis_sum, dof) = run.nis.iter().flatten().fold((0.0, 0usize), |acc, (v, m)| (acc.0 + v, acc.1 + m));
        println!("model {}: {k} steps, {updates} measurement updates", m.file.display());
        if dof > 0 {
            println!(
                "mean normalized innovation squared per component: {} (1 for a consistent filter)",
                sci(nis_sum / dof as f64)
            );
        }
        let last = &filtered[k - 1];
        print_estimate("filtered x(K|K)", last);
        if let Some(sm) = &smoothed {
            print_estimate("smoothed x(1|K)", &sm[0]);
        }
        println!("(per-step values: --json or --out FILE)");
    }
    Ok(exit::SUCCESS)
}

fn print_estimate<T: Scalar>(what: &str, e: &Estimate<T>) {
    println!("{what}:");
    for i in 0..e.x.len() {
        println!("  x{} = {}  σ = {}", i + 1, crate::export::text::sci_scalar(e.x[i]), sci(e.p[(i, i)].real().sqrt()));
    }
}

pub fn covariance(a: &CovarianceArgs) -> Result<i32> {
    let m = a.common.load()?;
    if a.common.complex_for(&m) {
        covariance_t::<C64>(a, &m)
    } else {
        covariance_t::<f64>(a, &m)
    }
}

fn covariance_t<T: Scalar>(a: &CovarianceArgs, m: &Model) -> Result<i32> {
    let s = m.system::<T>()?;
    let d = s.discrete(a.common.method)?;
    let mdim = d.h.nrows();
    // Only covariances matter: a zero measurement where an update is due, none elsewhere.
    let z: Vec<Vec<Option<T>>> = (1..=a.steps)
        .map(|k| {
            let due = a.update_every > 0 && k % a.update_every == 0;
            vec![due.then_some(T::zero()); mdim]
        })
        .collect();
    let run = forward(&d, &DVector::zeros(s.x0.len()), s.p0()?, &z)?;
    let (predicted, filtered) = (run.predicted(), run.filtered());
    if let Some(dir) = &a.sawtooth {
        let title = format!("Sawtooth covariance: {} (update every {} steps)", m.file.display(), a.update_every);
        write_sawtooth(dir, d.dt_s, &predicted, &filtered, &title)?;
    }
    let v = json!({
        "predicted": {"P": predicted.iter().map(|e| json_matrix(&e.p)).collect::<Vec<_>>()},
        "filtered": {"P": filtered.iter().map(|e| json_matrix(&e.p)).collect::<Vec<_>>()},
    });
    if !a.common.emit_json(&v)? {
        let last = &filtered[filtered.len() - 1];
        println!("model {}: {} steps, update every {} steps", m.file.display(), a.steps, a.update_every);
        for i in 0..last.p.nrows() {
            let peak = predicted.iter().map(|e| e.p[(i, i)].real()).fold(0.0, f64::max).sqrt();
            println!("  x{}: final σ {}  largest predicted σ {}", i + 1, sci(last.p[(i, i)].real().sqrt()), sci(peak));
        }
    }
    Ok(exit::SUCCESS)
}
