//! Seeded Monte Carlo sample functions of x(k+1) = Φ x(k) + w(k), z(k) = H x(k) + v(k).
//!
//! The generator is PCG-XSL-RR 128/64 (`rand_pcg::Pcg64`, O'Neill 2014) seeded with
//! `seed_from_u64(seed)`; normal deviates come from `rand_distr::StandardNormal` (Ziggurat).
//! Draw order, fixed: x(0) = x0 + L_P0 ξ (n deviates), then for each step k = 1..K the process
//! noise w = L_Qd ξ (n deviates) and the measurement noise v = L_R ξ (m deviates), where L is
//! the (semidefinite) Cholesky factor of the covariance. The deviates ξ are always real, so a
//! real model simulated in complex arithmetic draws exactly the same numbers. Run r of an
//! ensemble uses seed `seed + r`.
//!
//! Must not: use a thread-local or time-seeded generator; every result comes from the seed.

use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64;
use rayon::prelude::*;
use serde::Serialize;

use super::linalg::{cholesky_semidefinite, max_abs, mul_vec};
use super::model::Discrete;
use super::scalar::Scalar;
use super::spectrum::{discrete_stability, eigenvalues};
use super::KfError;

/// One sample function: x(0..=K), z(1..=K), and the noises that made them.
#[derive(Debug, Clone)]
pub struct SampleFunction<T: Scalar> {
    pub x: Vec<DVector<T>>,
    pub z: Vec<DVector<T>>,
    pub w: Vec<DVector<T>>,
    pub v: Vec<DVector<T>>,
}

/// Square-root factors of the three covariances, computed once per model.
#[derive(Debug, Clone)]
pub struct NoiseFactors<T: Scalar> {
    pub p0: DMatrix<T>,
    pub qd: DMatrix<T>,
    pub r: DMatrix<T>,
}

fn factor<T: Scalar>(what: &'static str, a: &DMatrix<T>) -> Result<DMatrix<T>, KfError> {
    let tol = a.nrows() as f64 * 64.0 * f64::EPSILON * max_abs(a);
    cholesky_semidefinite(a, tol).map_err(|f| KfError::Factorization { step: 0, what, index: f.index, pivot: f.pivot })
}

impl<T: Scalar> NoiseFactors<T> {
    pub fn new(sys: &Discrete<T>, p0: &DMatrix<T>) -> Result<Self, KfError> {
        Ok(NoiseFactors { p0: factor("P0", p0)?, qd: factor("Qd", &sys.qd)?, r: factor("R", &sys.r)? })
    }
}

fn draw<T: Scalar>(rng: &mut Pcg64, l: &DMatrix<T>) -> DVector<T> {
    let xi = DVector::<T>::from_fn(l.ncols(), |_, _| T::from_real(StandardNormal.sample(rng)));
    mul_vec(l, &xi)
}

/// One seeded sample function of `steps` steps.
pub fn sample_function<T: Scalar>(
    sys: &Discrete<T>,
    x0: &DVector<T>,
    factors: &NoiseFactors<T>,
    steps: usize,
    seed: u64,
) -> SampleFunction<T> {
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut x = Vec::with_capacity(steps + 1);
    let mut z = Vec::with_capacity(steps);
    let mut w = Vec::with_capacity(steps);
    let mut v = Vec::with_capacity(steps);
    x.push(x0 + draw(&mut rng, &factors.p0));
    for k in 0..steps {
        let wk = draw(&mut rng, &factors.qd);
        let vk = draw(&mut rng, &factors.r);
        let xk = mul_vec(&sys.phi, &x[k]) + &wk;
        z.push(mul_vec(&sys.h, &xk) + &vk);
        x.push(xk);
        w.push(wk);
        v.push(vk);
    }
    SampleFunction { x, z, w, v }
}

/// `runs` independent sample functions (run r seeded with `seed + r`), in run order.
pub fn ensemble<T: Scalar>(
    sys: &Discrete<T>,
    x0: &DVector<T>,
    factors: &NoiseFactors<T>,
    steps: usize,
    runs: usize,
    seed: u64,
) -> Vec<SampleFunction<T>> {
    (0..runs).into_par_iter().map(|r| sample_function(sys, x0, factors, steps, seed.wrapping_add(r as u64))).collect()
}

/// Stationary or not, by theory (spectral radius of Φ) and by the sample functions.
#[derive(Debug, Clone, Serialize)]
pub struct Stationarity {
    pub stationary: bool,
    pub spectral_radius: f64,
    /// Ensemble mean of ‖x‖² over the last quarter of the steps divided by that over the
    /// second quarter; near 1 for a stationary process, far above 1 for a growing one.
    pub second_moment_ratio: f64,
    /// The empirical verdict (ratio within [1/1.5, 1.5]).
    pub empirical_stationary: bool,
    pub runs: usize,
    pub steps: usize,
}

/// Classifies a model by theory and by an ensemble of `runs` sample functions of `steps` steps.
pub fn stationarity<T: Scalar>(
    sys: &Discrete<T>,
    x0: &DVector<T>,
    factors: &NoiseFactors<T>,
    steps: usize,
    runs: usize,
    seed: u64,
) -> Stationarity {
    let spectral_radius = discrete_stability(&eigenvalues(&sys.phi)).margin;
    let samples = ensemble(sys, x0, factors, steps, runs, seed);
    let moment = |range: std::ops::Range<usize>| -> f64 {
        let count = (range.len() * samples.len()) as f64;
        samples
            .iter()
            .map(|s| range.clone().map(|k| s.x[k].iter().map(|v| v.modulus_squared()).sum::<f64>()).sum::<f64>())
            .sum::<f64>()
            / count
    };
    let q = steps / 4;
    let ratio = moment(3 * q..steps + 1) / moment(q..2 * q);
    let empirical = ratio > 1.0 / 1.5 && ratio < 1.5;
    Stationarity {
        stationary: spectral_radius < 1.0 - 1e-12,
        spectral_radius,
        second_moment_ratio: ratio,
        empirical_stationary: empirical,
        runs,
        steps,
    }
}

/// Sample covariance of the vectors `v` (about their sample mean).
pub fn sample_covariance<T: Scalar>(v: &[&DVector<T>]) -> DMatrix<T> {
    let n = v[0].len();
    let count = v.len() as f64;
    let mut mean = DVector::<T>::zeros(n);
    for x in v {
        mean += *x;
    }
    let mean = mean.unscale(count);
    let mut c = DMatrix::<T>::zeros(n, n);
    for x in v {
        let d = *x - &mean;
        for j in 0..n {
            for i in 0..n {
                c[(i, j)] += d[i] * d[j].conjugate();
            }
        }
    }
    c.unscale(count - 1.0)
}
