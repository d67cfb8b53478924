//! Rows of the coverage matrix that exercise everything together: the at-a-glance check of
//! case 3, identical results in complex arithmetic, and the smoother-below-filter extension.
//! Must not: compare floating-point results with a tolerance where bit identity is promised.

use nalgebra::{DMatrix, DVector};
use serde_json::json;

use super::numerics::real;
use super::sampling::SEED;
use super::{case_model, cell, Row};
use crate::kf::definite::definiteness;
use crate::kf::expm::Method;
use crate::kf::filter::{forward, predict, smooth, Estimate, FilterRun};
use crate::kf::lyapunov::{steady_state_continuous, steady_state_discrete};
use crate::kf::model::{Dynamics, Model};
use crate::kf::scalar::{Scalar, C64};
use crate::kf::simulate::{sample_function, NoiseFactors};
use crate::kf::KfError;

/// Every number a model produces through the toolkit, in a fixed order, as (re, im) pairs.
fn fingerprint<T: Scalar>(model: &Model) -> Result<Vec<(f64, f64)>, KfError> {
    let s = model.system::<T>()?;
    let mut out: Vec<(f64, f64)> = Vec::new();
    let mut put = |m: &DMatrix<T>| out.extend(m.iter().map(|v| v.parts()));
    for method in [Method::Pade, Method::Taylor] {
        let (phi, qd) = s.discretized(method)?;
        put(&phi);
        put(&qd);
    }
    if let (Dynamics::Continuous(f), Some(qc)) = (&s.dynamics, &s.qc) {
        if let Ok(ss) = steady_state_continuous(f, &s.g, qc) {
            put(&ss.p);
        }
        let (phi, qd) = s.discretized(Method::Pade)?;
        if let Ok(ss) = steady_state_discrete(&phi, &qd) {
            put(&ss.p);
        }
    }
    let d = s.discrete(Method::Pade)?;
    let factors = NoiseFactors::new(&d, s.p0()?)?;
    let sf = sample_function(&d, &s.x0, &factors, 100, SEED);
    let z: Vec<Vec<Option<T>>> = sf.z.iter().map(|z| z.iter().map(|v| Some(*v)).collect()).collect();
    let run = forward(&d, &s.x0, s.p0()?, &z)?;
    let sm = smooth(&d, &run)?;
    for e in run.predicted().iter().chain(&run.filtered()).chain(&sm) {
        put(&DMatrix::from_column_slice(e.x.len(), 1, e.x.as_slice()));
        put(&e.p);
    }
    for x in &sf.x {
        put(&DMatrix::from_column_slice(x.len(), 1, x.as_slice()));
    }
    Ok(out)
}

pub fn complex_identical() -> Row {
    let cells = (1..=3)
        .map(|k| {
            cell(k, (|| {
                let m = case_model(k);
                let real = fingerprint::<f64>(&m)?;
                let cplx = fingerprint::<C64>(&m)?;
                let same_len = real.len() == cplx.len();
                let mismatches = real.iter().zip(&cplx).filter(|(r, c)| r.0.to_bits() != c.0.to_bits() || c.1 != 0.0).count();
                Ok((
                    same_len && mismatches == 0,
                    format!("{} numbers (Φ, Qd by both methods, steady state, sample function, filter, smoother): {mismatches} differ in any bit", real.len()),
                    json!({"numbers": real.len(), "mismatches": mismatches}),
                ))
            })())
        })
        .collect();
    Row { function: "Confirmation of Identical Results When Complex Version of Software Enabled", cells }
}

/// Largest |estimate − truth| in units of the reported σ, over every step and state.
fn worst_sigma(est: &[Estimate<f64>], truth: &[DVector<f64>]) -> f64 {
    est.iter()
        .zip(truth)
        .flat_map(|(e, t)| (0..t.len()).map(move |i| (e.x[i] - t[i]).abs() / e.p[(i, i)].sqrt()))
        .fold(0.0, f64::max)
}

pub fn at_a_glance() -> Row {
    let c = cell(
        3,
        (|| {
            let s = real(3);
            let d = s.discrete(Method::Pade)?;
            let p0 = s.p0()?.clone();
            let factors = NoiseFactors::new(&d, &p0)?;
            let steps = 100;
            let sf = sample_function(&d, &s.x0, &factors, steps, SEED);
            // The mean path is the straight line x = 10 + 4t, v = 4; its covariance the time update.
            let mut prior = Estimate { x: s.x0.clone(), p: p0.clone() };
            let mut line_sigma = 0.0f64;
            for k in 1..=steps {
                prior = predict(&d, &prior);
                let t = k as f64 * d.dt_s;
                let want = [10.0 + 4.0 * t, 4.0];
                for (i, w) in want.iter().enumerate() {
                    line_sigma = line_sigma.max((sf.x[k][i] - w).abs() / prior.p[(i, i)].sqrt());
                }
            }
            let z: Vec<Vec<Option<f64>>> = sf.z.iter().map(|z| z.iter().map(|v| Some(*v)).collect()).collect();
            let run: FilterRun<f64> = forward(&d, &s.x0, &p0, &z)?;
            let sm = smooth(&d, &run)?;
            let truth = &sf.x[1..];
            let (fs, ss) = (worst_sigma(&run.filtered(), truth), worst_sigma(&sm, truth));
            let end = &sf.x[steps];
            Ok((
            line_sigma < 5.0 && fs < 5.0 && ss < 5.0,
            format!(
                "sample path on the line 10 + 4t within {line_sigma:.2}σ (x(50 s) = {:.6}, {:.6}); filter within {fs:.2}σ, smoother within {ss:.2}σ of the truth",
                end[0], end[1]
            ),
            json!({"line_sigma": line_sigma, "filter_sigma": fs, "smoother_sigma": ss, "x_end": [end[0], end[1]]}),
        ))
        })(),
    );
    Row { function: "Obvious Aggregate High Level At-A-Glance Confirmation From Output that all Functions Work Properly in Concert", cells: vec![c] }
}

fn smoother_check<T: Scalar>(m: &Model) -> Result<(bool, String, serde_json::Value), KfError> {
    let s = m.system::<T>()?;
    let d = s.discrete(Method::Pade)?;
    let factors = NoiseFactors::new(&d, s.p0()?)?;
    let sf = sample_function(&d, &s.x0, &factors, 100, SEED);
    let z: Vec<Vec<Option<T>>> =
        sf.z.iter().enumerate().map(|(k, z)| z.iter().map(|v| (k % 3 != 1).then_some(*v)).collect()).collect();
    let run = forward(&d, &s.x0, s.p0()?, &z)?;
    let sm = smooth(&d, &run)?;
    let mut worst = f64::INFINITY;
    for (f, s) in run.filtered().iter().zip(&sm) {
        let diff = &f.p - &s.p;
        let d = definiteness(&diff);
        let scale = f.p.iter().map(|v| v.modulus()).fold(0.0, f64::max);
        worst = worst.min(d.min_eigenvalue / scale);
    }
    Ok((
        worst >= -1e-12,
        format!("min over 100 steps of λmin(P(k|k) − P(k|K))/‖P‖ = {worst:+.2e} (every third measurement missing)"),
        json!({"worst_relative_min_eigenvalue": worst}),
    ))
}

pub fn smoother_below_filter() -> Row {
    let cells = (1..=4)
        .map(|k| {
            let m = case_model(k);
            cell(k, if m.complex { smoother_check::<C64>(&m) } else { smoother_check::<f64>(&m) })
        })
        .collect();
    Row { function: "RTS smoother covariance never above the filter's (every step)", cells }
}
