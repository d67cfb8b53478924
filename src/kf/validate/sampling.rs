//! Rows of the coverage matrix about the random number generator and the sample functions:
//! noise statistics, the recursion, seed handling, (non)stationarity; and the 10,000-run
//! Monte Carlo extension.
//! Must not: use an unseeded generator (every figure here is reproducible).

use nalgebra::{DMatrix, DVector};
use serde_json::json;

use super::numerics::real;
use super::{case_model, cell, Cell, Row};
use crate::kf::expm::Method;
use crate::kf::filter::{forward, predict, Estimate, Stored};
use crate::kf::linalg::mul_vec;
use crate::kf::model::{Discrete, System};
use crate::kf::scalar::{Scalar, C64};
use crate::kf::simulate::{ensemble, sample_covariance, sample_function, stationarity, NoiseFactors};
use crate::kf::KfError;

/// Seed of every validation run (reproducible figures).
pub const SEED: u64 = 19911031;

/// Largest |sample − expected| in standard errors, over every entry of a covariance.
/// Standard error of a sample covariance entry: √((Σᵢᵢ Σⱼⱼ + Σᵢⱼ²)/N).
fn covariance_z(sample: &DMatrix<f64>, want: &DMatrix<f64>, count: usize) -> f64 {
    let n = want.nrows();
    let mut worst = 0.0f64;
    for i in 0..n {
        for j in 0..n {
            let se = ((want[(i, i)] * want[(j, j)] + want[(i, j)].powi(2)) / count as f64).sqrt();
            worst = worst.max((sample[(i, j)] - want[(i, j)]).abs() / se);
        }
    }
    worst
}

/// A case's continuous system, its discrete system and the noise factors it draws with.
type SampledCase = (System<f64>, Discrete<f64>, NoiseFactors<f64>);

/// Case `k` (real), its discrete system and the noise factors its sample functions draw with.
fn sampled_case(k: usize) -> Result<SampledCase, KfError> {
    let s = real(k);
    let d = s.discrete(Method::Pade)?;
    let factors = NoiseFactors::new(&d, s.p0()?)?;
    Ok((s, d, factors))
}

fn noise_row(function: &'static str, measurement: bool) -> Row {
    let check = |k: usize| {
        cell(
            k,
            (|| {
                let (s, d, factors) = sampled_case(k)?;
                let steps = 20_000;
                let sf = sample_function(&d, &s.x0, &factors, steps, SEED);
                let (draws, want, name) = if measurement { (&sf.v, &d.r, "R") } else { (&sf.w, &d.qd, "Qd") };
                let refs: Vec<&DVector<f64>> = draws.iter().collect();
                let cov = sample_covariance(&refs);
                let z = covariance_z(&cov, want, steps);
                let mean_z = (0..want.nrows())
                    .map(|i| {
                        (draws.iter().map(|v| v[i]).sum::<f64>() / steps as f64).abs()
                            / (want[(i, i)] / steps as f64).sqrt()
                    })
                    .fold(0.0, f64::max);
                Ok((
                z < 4.0 && mean_z < 4.0,
                format!("{steps} draws: sample covariance within {z:.2} standard errors of {name}, mean within {mean_z:.2}"),
                json!({"draws": steps, "covariance_z": z, "mean_z": mean_z}),
            ))
            })(),
        )
    };
    Row { function, cells: vec![check(1), check(2)] }
}

pub fn process_noise_rng() -> Row {
    noise_row("Checked Process Noise Calculations as Output from Random Number Generator", false)
}

pub fn measurement_noise_rng() -> Row {
    noise_row("Checked Measurement Noise Calculations as Output from Random Number Generator", true)
}

pub fn recursion() -> Row {
    let check = |k: usize| {
        cell(
            k,
            (|| {
                let (s, d, factors) = sampled_case(k)?;
                let steps = 50;
                let sf = sample_function(&d, &s.x0, &factors, steps, SEED);
                // Rebuild every component from x(0) and the recorded noises.
                let mut x = sf.x[0].clone();
                let mut identical = true;
                for i in 0..steps {
                    x = mul_vec(&d.phi, &x) + &sf.w[i];
                    let z = mul_vec(&d.h, &x) + &sf.v[i];
                    identical &= x == sf.x[i + 1] && z == sf.z[i];
                }
                Ok((
                    identical,
                    format!("x(k+1) = Φx(k) + w(k), z(k) = Hx(k) + v(k) rebuilt bit for bit over {steps} iterations"),
                    json!({"iterations": steps, "identical": identical}),
                ))
            })(),
        )
    };
    Row { function: "Checked Recursive Calculation of all Constituent Components of Entire Random Process Over Several Iterations", cells: vec![check(1), check(2)] }
}

pub fn seed_handling() -> Row {
    let check = |k: usize| {
        cell(
            k,
            (|| {
                let (s, d, factors) = sampled_case(k)?;
                let a = sample_function(&d, &s.x0, &factors, 100, SEED);
                let b = sample_function(&d, &s.x0, &factors, 100, SEED);
                let c = sample_function(&d, &s.x0, &factors, 100, SEED + 1);
                let ens = ensemble(&d, &s.x0, &factors, 100, 3, SEED);
                let same = a.x == b.x && a.z == b.z;
                let differs = a.x != c.x;
                let ensemble_ok = ens[0].x == a.x && ens[1].x == c.x;
                Ok((
                same && differs && ensemble_ok,
                format!("same seed → identical ({same}); seed + 1 → different ({differs}); ensemble run r uses seed + r ({ensemble_ok})"),
                json!({"same_seed_identical": same, "other_seed_differs": differs, "ensemble_seeding": ensemble_ok}),
            ))
            })(),
        )
    };
    Row { function: "Checked Proper Handling of PRN Seed", cells: vec![check(1), check(2)] }
}

fn stationarity_cell<T: Scalar>(k: usize, d: &Discrete<T>, x0: &DVector<T>, p0: &DMatrix<T>, want: bool) -> Cell {
    cell(
        k,
        (|| {
            let factors = NoiseFactors::new(d, p0)?;
            let st = stationarity(d, x0, &factors, 200, 200, SEED);
            let ok = st.stationary == want && st.empirical_stationary == want;
            Ok((
                ok,
                format!(
                    "spectral radius of Φ {:.4}; ensemble ‖x‖² last quarter / second quarter = {:.3e} → {}",
                    st.spectral_radius,
                    st.second_moment_ratio,
                    if st.empirical_stationary { "stationary" } else { "non-stationary" }
                ),
                json!(st),
            ))
        })(),
    )
}

fn case_cell(k: usize, want: bool) -> Cell {
    let m = case_model(k);
    if m.complex {
        match m.system::<C64>().and_then(|s| Ok((s.discrete(Method::Pade)?, s.p0()?.clone(), s.x0.clone()))) {
            Ok((d, p0, x0)) => stationarity_cell(k, &d, &x0, &p0, want),
            Err(e) => cell(k, Err(e)),
        }
    } else {
        match m.system::<f64>().and_then(|s| Ok((s.discrete(Method::Pade)?, s.p0()?.clone(), s.x0.clone()))) {
            Ok((d, p0, x0)) => stationarity_cell(k, &d, &x0, &p0, want),
            Err(e) => cell(k, Err(e)),
        }
    }
}

pub fn stable_samples() -> Row {
    Row {
        function: "Verification of Stable Sample Functions Indicative of Stationary Process",
        cells: vec![case_cell(2, true), case_cell(4, true)],
    }
}

pub fn unstable_samples() -> Row {
    Row {
        function: "Verification of Unstable Sample Functions Indicative of Nonstationary Process",
        cells: vec![case_cell(1, false), case_cell(3, false)],
    }
}

/// Within `tol` relative: diagonal entries relative to themselves, off-diagonal relative to
/// √(PᵢᵢPⱼⱼ) (the scale a correlation is measured on).
fn covariance_rel(sample: &DMatrix<f64>, want: &DMatrix<f64>) -> f64 {
    let n = want.nrows();
    let mut worst = 0.0f64;
    for i in 0..n {
        for j in 0..n {
            let scale = (want[(i, i)] * want[(j, j)]).sqrt();
            worst = worst.max((sample[(i, j)] - want[(i, j)]).abs() / scale);
        }
    }
    worst
}

/// Monte Carlo: 10,000 runs of case 2 against the filter-propagated covariances.
pub fn monte_carlo_covariance() -> Row {
    let c = cell(
        2,
        (|| -> Result<(bool, String, serde_json::Value), KfError> {
            let s = real(2);
            let d = s.discrete(Method::Pade)?;
            let p0 = s.p0()?.clone();
            let factors = NoiseFactors::new(&d, &p0)?;
            let (runs, steps) = (10_000, 20);
            let samples = ensemble(&d, &s.x0, &factors, steps, runs, SEED);
            // State covariance: the filter's time update alone, P(k) = ΦP(k−1)Φᵀ + Qd.
            let mut prior = Estimate { x: s.x0.clone(), p: p0.clone() };
            for _ in 0..steps {
                prior = predict(&d, &prior);
            }
            let xs: Vec<&DVector<f64>> = samples.iter().map(|r| &r.x[steps]).collect();
            let state_err = covariance_rel(&sample_covariance(&xs), &prior.p);
            // Estimation error: filter each run on its own measurements; compare with P(k|k).
            let errors: Vec<DVector<f64>> = samples
                .iter()
                .map(|r| {
                    let z: Vec<Vec<Option<f64>>> = r.z.iter().map(|z| z.iter().map(|v| Some(*v)).collect()).collect();
                    forward(&d, &s.x0, &p0, &z).map(|run| run.at(Stored::Filtered, steps - 1).x - &r.x[steps])
                })
                .collect::<Result<_, _>>()?;
            let run0 = forward(&d, &s.x0, &p0, &vec![vec![Some(0.0); 2]; steps])?;
            let refs: Vec<&DVector<f64>> = errors.iter().collect();
            let filter_err = covariance_rel(&sample_covariance(&refs), &run0.at(Stored::Filtered, steps - 1).p);
            Ok((
            state_err <= 0.05 && filter_err <= 0.05,
            format!(
                "{runs} runs, step {steps}: state covariance within {:.2}% of ΦPΦᵀ + Qd, estimation-error covariance within {:.2}% of P(k|k) (limit 5%)",
                100.0 * state_err,
                100.0 * filter_err
            ),
            json!({"runs": runs, "step": steps, "state_relative": state_err, "filter_relative": filter_err}),
        ))
        })(),
    );
    Row {
        function: "Monte Carlo: sample covariance of 10,000 seeded runs vs filter-propagated covariance",
        cells: vec![c],
    }
}
