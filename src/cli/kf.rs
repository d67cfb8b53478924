//! `dovetail kf …`: the Kalman filter toolkit's commands, per `shared/contracts/kf.md`.
//!
//! Each command loads a model file, runs one toolkit function in real or complex arithmetic,
//! and prints either a readable summary in the briefing's scientific notation or, with
//! `--json`, the contract's JSON (to stdout, or to `--out FILE`, written atomically).
//! Must not: compute anything the library does not already provide.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use serde_json::{json, Value};

use crate::exit;
use crate::export::atomic::write_atomic;
use crate::export::text::{json_matrix, json_vector, sci, sci_matrix};
use crate::kf::expm::Method;
use crate::kf::model::Model;
use crate::kf::scalar::{Scalar, C64};

mod measurements;
mod psd;
mod run;
mod simulate;
mod validate;

#[derive(Debug, Subcommand)]
pub enum KfCommand {
    /// Transition matrix Φ = e^(FΔ) and process noise Qd (Van Loan) of a continuous model.
    Discretize(DiscretizeArgs),
    /// Steady-state mean and covariance (Lyapunov equation) of a stable model.
    SteadyState(ModelArgs),
    /// Eigenvalues, stability, controllability/observability ranks, definiteness of P0, Qd, R.
    Check(ModelArgs),
    /// Forward Kalman filter (Joseph form) over measurements, optionally the RTS smoother.
    Run(run::RunArgs),
    /// Covariance analysis without data: the sawtooth of predicted and updated variances.
    Covariance(run::CovarianceArgs),
    /// Seeded Monte Carlo sample functions of x and z (CSV), classified stationary or not.
    Simulate(simulate::SimulateArgs),
    /// Welch power spectral density of sample functions, beside the model's spectrum.
    Psd(psd::PsdArgs),
    /// Run the briefing's four test cases and print its testability coverage matrix.
    Validate(validate::ValidateArgs),
}

/// Options every model command shares.
#[derive(Debug, Args)]
pub struct ModelArgs {
    /// Model file (TOML or JSON, by extension); see docs/kf.md.
    pub model: PathBuf,
    /// Print the contract's JSON instead of the readable summary.
    #[arg(long)]
    pub json: bool,
    /// Write the JSON to this file (atomically) instead of stdout; implies --json.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Run a real model in complex arithmetic (the results are identical, bit for bit).
    #[arg(long)]
    pub complex: bool,
    /// How Φ (and Qd) are computed from F.
    #[arg(long, default_value = "pade", value_parser = super::choice::<Method>())]
    pub method: Method,
}

#[derive(Debug, Args)]
pub struct DiscretizeArgs {
    #[command(flatten)]
    pub common: ModelArgs,
}

impl ModelArgs {
    pub fn load(&self) -> Result<Model> {
        Ok(Model::load(&self.model)?)
    }

    /// True when the model runs in complex arithmetic (complex entries or `--complex`).
    pub fn complex_for(&self, m: &Model) -> bool {
        m.complex || self.complex
    }

    /// Emits `value` as JSON (stdout or --out) when asked; returns whether it did.
    pub fn emit_json(&self, value: &Value) -> Result<bool> {
        emit_json(self.json, self.out.as_deref(), value)
    }

    /// [`Self::emit_json`] for a value serialized as it is written (streamed, nothing built).
    pub fn emit_json_stream(&self, value: &impl serde::Serialize) -> Result<bool> {
        use std::io::Write;
        if let Some(path) = self.out.as_deref() {
            crate::export::atomic::with_temp(path, |tmp| -> Result<()> {
                let mut w = std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(tmp)?);
                serde_json::to_writer_pretty(&mut w, value)?;
                w.write_all(b"\n")?;
                w.into_inner().map_err(|e| e.into_error())?.sync_all()?;
                Ok(())
            })
            .with_context(|| format!("cannot write {}", path.display()))?;
            return Ok(true);
        }
        if self.json {
            let mut w = std::io::BufWriter::with_capacity(1 << 20, std::io::stdout().lock());
            serde_json::to_writer(&mut w, value)?;
            w.write_all(b"\n")?;
            w.flush()?;
            return Ok(true);
        }
        Ok(false)
    }
}

/// Writes JSON to `out` (atomically) or stdout when `json` or `out` is set.
pub fn emit_json(json: bool, out: Option<&Path>, value: &Value) -> Result<bool> {
    if let Some(path) = out {
        let mut text = serde_json::to_string_pretty(value)?;
        text.push('\n');
        write_atomic(path, text.as_bytes()).with_context(|| format!("cannot write {}", path.display()))?;
        return Ok(true);
    }
    if json {
        println!("{}", serde_json::to_string(value)?);
        return Ok(true);
    }
    Ok(false)
}

pub fn run(c: &KfCommand) -> Result<i32> {
    match c {
        KfCommand::Discretize(a) => discretize(&a.common),
        KfCommand::SteadyState(a) => steady_state(a),
        KfCommand::Check(a) => check(a),
        KfCommand::Run(a) => run::run(a),
        KfCommand::Covariance(a) => run::covariance(a),
        KfCommand::Simulate(a) => simulate::run(a),
        KfCommand::Psd(a) => psd::run(a),
        KfCommand::Validate(a) => validate::run(a),
    }
}

/// Dispatches on the scalar type the model needs.
macro_rules! with_scalar {
    ($args:expr, $model:expr, $f:ident) => {
        if $args.complex_for(&$model) {
            $f::<C64>($args, &$model)
        } else {
            $f::<f64>($args, &$model)
        }
    };
}

fn discretize(a: &ModelArgs) -> Result<i32> {
    let m = a.load()?;
    if !m.is_continuous() {
        bail!("{}: the model gives `phi` directly; there is nothing to discretize (give `F`)", m.file.display());
    }
    with_scalar!(a, m, discretize_t)
}

fn discretize_t<T: Scalar>(a: &ModelArgs, m: &Model) -> Result<i32> {
    let s = m.system::<T>()?;
    let (phi, qd) = s.discretized(a.method)?;
    let v = json!({"phi": json_matrix(&phi), "qd": json_matrix(&qd), "method": a.method.name()});
    if !a.emit_json(&v)? {
        println!("model {}  (n = {}, Δ = {} s, method {})", m.file.display(), m.n(), sci(s.dt_s), a.method.name());
        println!("transition matrix Φ = e^(FΔ):\n{}", sci_matrix(&phi, "  "));
        println!("discrete process noise Qd (Van Loan):\n{}", sci_matrix(&qd, "  "));
    }
    Ok(exit::SUCCESS)
}

fn steady_state(a: &ModelArgs) -> Result<i32> {
    let m = a.load()?;
    with_scalar!(a, m, steady_state_t)
}

fn steady_state_t<T: Scalar>(a: &ModelArgs, m: &Model) -> Result<i32> {
    use crate::kf::lyapunov::{steady_state_continuous, steady_state_discrete};
    use crate::kf::model::Dynamics;
    let s = m.system::<T>()?;
    let ss = match (&s.dynamics, &s.qc) {
        (Dynamics::Continuous(f), Some(qc)) if s.qd.is_none() => steady_state_continuous(f, &s.g, qc)?,
        _ => {
            let (phi, qd) = s.discretized(a.method)?;
            steady_state_discrete(&phi, &qd)?
        }
    };
    let v = json!({"mean": json_vector(&ss.mean), "P": json_matrix(&ss.p)});
    if !a.emit_json(&v)? {
        println!("model {}: steady state", m.file.display());
        println!(
            "mean:\n{}",
            sci_matrix(&nalgebra::DMatrix::from_column_slice(ss.mean.len(), 1, ss.mean.as_slice()), "  ")
        );
        println!("covariance P (Lyapunov solution):\n{}", sci_matrix(&ss.p, "  "));
    }
    Ok(exit::SUCCESS)
}

fn check(a: &ModelArgs) -> Result<i32> {
    let m = a.load()?;
    with_scalar!(a, m, check_t)
}

fn check_t<T: Scalar>(a: &ModelArgs, m: &Model) -> Result<i32> {
    use crate::kf::definite::definiteness;
    use crate::kf::model::Dynamics;
    use crate::kf::rank::{controllability, observability};
    use crate::kf::spectrum::{continuous_stability, discrete_stability, eigenvalues};
    let s = m.system::<T>()?;
    let (a_mat, continuous) = match &s.dynamics {
        Dynamics::Continuous(f) => (f.clone(), true),
        Dynamics::Discrete(p) => (p.clone(), false),
    };
    let eigs = eigenvalues(&a_mat);
    let st = if continuous { continuous_stability(&eigs) } else { discrete_stability(&eigs) };
    let ctrb = controllability(&a_mat, &s.g);
    let obsv = s.h.as_ref().map(|h| observability(&a_mat, h));
    let qd = s.discretized(a.method).ok().map(|(_, qd)| qd);
    let pd = |x: Option<&nalgebra::DMatrix<T>>| x.map(|x| definiteness(x));
    let (p0, qd_d, r) = (pd(s.p0.as_ref()), pd(qd.as_ref()), pd(s.r.as_ref()));
    let v = json!({
        "eigenvalues": eigs.iter().map(|l| json!([l.re, l.im])).collect::<Vec<_>>(),
        "stable": st.stable,
        "controllability_rank": ctrb.rank,
        "observability_rank": obsv.as_ref().map(|o| o.rank),
        "positive_definite": {"P0": p0.as_ref().map(|d| d.positive_definite), "Qd": qd_d.as_ref().map(|d| d.positive_definite), "R": r.as_ref().map(|d| d.positive_definite)},
        "details": {"stability_margin": st.margin, "controllability": ctrb, "observability": obsv, "P0": p0, "Qd": qd_d, "R": r, "continuous": continuous},
    });
    if !a.emit_json(&v)? {
        let n = a_mat.nrows();
        println!("model {}  (n = {n}, {})", m.file.display(), if continuous { "continuous F" } else { "discrete Φ" });
        println!("eigenvalues of {}:", if continuous { "F" } else { "Φ" });
        for l in &eigs {
            println!("  {}  {}j", sci(l.re), sci(l.im));
        }
        println!(
            "stable: {} ({} {})",
            st.stable,
            if continuous { "max Re λ =" } else { "spectral radius =" },
            sci(st.margin)
        );
        println!("controllability rank: {} of {n} ({} Krylov blocks)", ctrb.rank, ctrb.blocks);
        match &obsv {
            Some(o) => println!("observability rank:   {} of {n}", o.rank),
            None => println!("observability rank:   (no H)"),
        }
        for (name, d) in [("P0", &p0), ("Qd", &qd_d), ("R", &r)] {
            match d {
                Some(d) => println!(
                    "{name:<3} positive definite: {:<5} ({} test, λmin {}, tolerance {})",
                    d.positive_definite,
                    d.method,
                    sci(d.min_eigenvalue),
                    sci(d.tolerance)
                ),
                None => println!("{name:<3} (not given)"),
            }
        }
    }
    Ok(exit::SUCCESS)
}
