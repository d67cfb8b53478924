//! The simulated INS's errors: a sample function of the LASERNAV II extended error model
//! (`ins::extended`, 16 states) along the true trajectory, with the INS's baro-inertial loop
//! closing the vertical channel.
//!
//! The INS is strapdown: gyro drifts and accelerometer biases are fixed in the body frame
//! (`NavPoint3::enu_from_body` is set at every knot) and appear as such in the IMU output.
//! They and the initial position, velocity, tilt and height errors are drawn once from the
//! model's P0 (levelled: the tilts cancel the level-frame accelerometer biases at the start,
//! as an alignment leaves them); the state is then
//! propagated knot to knot (every `error_step_s`) with Φ = e^(FΔ) at the knot's trajectory
//! point (`kf::discretize::transition`), driven by the same white gyro and vertical
//! accelerometer noise that appears in the IMU output at the INS rate (so the random walk of
//! ψ is the integral of the recorded rate noise), entered through Γ = (I + FΔ/2)·G. The
//! baro bias is the model's first-order Gauss–Markov state. INS epochs between knots
//! interpolate the state linearly. The baro loop (2nd order, natural frequency ω_b, damping ζ)
//! adds δh' −= k₁(δh − b), δv_U' −= k₂(δh − b) with k₁ = 2ζω_b, k₂ = ω_b² + 2g/R.
//!
//! Must not: know about tapes or files; every number comes from the seed.

use nalgebra::{DMatrix, DVector};
use rand::Rng;
use rand_distr::StandardNormal;

use super::scenario::Scenario;
use super::{domain, substream, SimError};
use crate::ins::extended::{ExtendedModel, NavPoint3, VerticalConfig, N_NOISE};
use crate::ins::state::*;
use crate::ins::{EARTH_RADIUS_M, GRAVITY_MPS2};
use crate::kf::expm::Method;
use crate::kf::linalg::{cholesky_semidefinite, mul_vec};

/// The error model as the simulator runs it.
#[derive(Debug, Clone)]
pub struct InsErrorModel {
    pub model: ExtendedModel,
    /// INS output interval and knots: `epochs_per_step` outputs per propagation step.
    pub dt_s: f64,
    pub epochs_per_step: usize,
    pub step_s: f64,
    /// White accelerometer noise, m/s/√s, and the gyro angle random walk, rad/√s (E, N, A).
    pub accel_noise_mps_rs: f64,
    pub arw_rad_rs: [f64; 3],
    /// Baro loop gains.
    pub k1_per_s: f64,
    pub k2_per_s2: f64,
    /// Initial 1σ: position m, velocity m/s, tilt rad, azimuth rad.
    pub initial: [f64; 4],
}

/// Gyro (rad/s, E, N, A) and accelerometer (m/s², E, N, U) white noise of one INS epoch.
pub type EpochNoise = [f64; 6];

/// The continuous-time error system at one trajectory point: ẋ = F x + G w, with white noise w
/// of spectral density Qc.
#[derive(Debug, Clone)]
pub struct ContinuousSystem {
    pub f: DMatrix<f64>,
    pub g: DMatrix<f64>,
    pub qc: DMatrix<f64>,
}

impl InsErrorModel {
    /// The model of a scenario.
    pub fn new(s: &Scenario) -> InsErrorModel {
        let i = &s.ins;
        let vertical = VerticalConfig {
            vrw_up_mps_per_rs: i.accel_noise_mps_rs,
            baro_bias_sigma_m: i.baro_bias_sigma_m,
            baro_bias_tau_s: i.baro_bias_tau_s,
            height_p0_m: i.initial_height_sigma_m,
            v_up_p0_mps: i.initial_velocity_sigma_mps,
        };
        let model = ExtendedModel::new(&s.lasernav, vertical);
        let dt_s = 1.0 / i.rate_hz;
        let epochs_per_step = ((i.error_step_s / dt_s).round() as usize).max(1);
        let w = i.baro_loop_radps;
        InsErrorModel {
            arw_rad_rs: model.horizontal.arw_rad_per_rs,
            model,
            dt_s,
            epochs_per_step,
            step_s: epochs_per_step as f64 * dt_s,
            accel_noise_mps_rs: i.accel_noise_mps_rs,
            k1_per_s: 2.0 * i.baro_loop_damping * w,
            k2_per_s2: w * w + 2.0 * GRAVITY_MPS2 / EARTH_RADIUS_M,
            initial: [
                i.initial_position_sigma_m,
                i.initial_velocity_sigma_mps,
                i.initial_tilt_sigma_mrad * 1e-3,
                i.initial_azimuth_sigma_mrad * 1e-3,
            ],
        }
    }

    /// F (with the baro loop), G and Qc at a trajectory point.
    pub fn system(&self, p: &NavPoint3) -> Result<ContinuousSystem, SimError> {
        let mut f = self.model.f(p)?;
        f[(HEIGHT, HEIGHT)] -= self.k1_per_s;
        f[(HEIGHT, BARO_BIAS)] += self.k1_per_s;
        f[(VU, HEIGHT)] -= self.k2_per_s2;
        f[(VU, BARO_BIAS)] += self.k2_per_s2;
        let (g, qc) = self.model.noise();
        Ok(ContinuousSystem { f, g, qc })
    }

    /// The initial covariance at the first trajectory point, after a levelling alignment
    /// (`ExtendedModel::p0_levelled`: the tilts cancel the level-frame accelerometer bias, so
    /// that δv' = 0 at the start) up to the independent tilt σ.
    pub fn p0(&self, start: &NavPoint3) -> DMatrix<f64> {
        let [pos, vel, tilt, az] = self.initial;
        self.model.p0_levelled(start, pos, vel, tilt, az)
    }

    /// The white noise of the INS epochs of propagation step `k` (regenerated identically by
    /// the propagation and by the IMU output).
    pub fn step_noise(&self, seed: u64, k: usize) -> Vec<EpochNoise> {
        let mut rng = substream(seed, domain::INS_NOISE, k as u64);
        let rs = 1.0 / self.dt_s.sqrt();
        let a = self.arw_rad_rs;
        (0..self.epochs_per_step)
            .map(|_| {
                let mut n = [0.0; 6];
                for (j, v) in n.iter_mut().enumerate() {
                    let sigma = if j < 3 { a[j] } else { self.accel_noise_mps_rs };
                    let xi: f64 = rng.sample(StandardNormal);
                    *v = sigma * rs * xi;
                }
                n
            })
            .collect()
    }
}

/// Φ and Γ of every propagation step along a trajectory.
#[derive(Debug, Clone)]
pub struct Propagation {
    pub phi: Vec<DMatrix<f64>>,
    pub gamma: Vec<DMatrix<f64>>,
}

impl Propagation {
    /// One step per trajectory point of `knots` (the points at the middle of each step).
    pub fn new(model: &InsErrorModel, knots: &[NavPoint3]) -> Result<Propagation, SimError> {
        let dt = model.step_s;
        let mut phi = Vec::with_capacity(knots.len());
        let mut gamma = Vec::with_capacity(knots.len());
        for (k, p) in knots.iter().enumerate() {
            let ContinuousSystem { f, g, .. } = model.system(p)?;
            let t = crate::kf::discretize::transition(&f, dt, Method::Pade)
                .map_err(|source| SimError::Kf { time_s: k as f64 * dt, source })?;
            let half = DMatrix::identity(N16, N16) + &f * (dt / 2.0);
            gamma.push(half * g);
            phi.push(t);
        }
        Ok(Propagation { phi, gamma })
    }
}

/// One sample function: the error state at every knot.
#[derive(Debug, Clone)]
pub struct ErrorSample {
    pub knots: Vec<DVector<f64>>,
}

/// Draws the initial errors from P0 (levelled at the trajectory point `start`) and propagates
/// them through `prop` with the seed's noise.
pub fn sample(
    model: &InsErrorModel,
    prop: &Propagation,
    start: &NavPoint3,
    seed: u64,
) -> Result<ErrorSample, SimError> {
    let p0 = model.p0(start);
    let l = cholesky_semidefinite(&p0, 1e-300).map_err(|f| SimError::Kf {
        time_s: 0.0,
        source: crate::kf::KfError::Factorization { step: 0, what: "P0", index: f.index, pivot: f.pivot },
    })?;
    let mut rng = substream(seed, domain::INS_INITIAL, 0);
    let xi = DVector::from_fn(N16, |_, _| rng.sample::<f64, _>(StandardNormal));
    let mut x = mul_vec(&l, &xi);
    let baro_q = 2.0 * model.model.vertical.baro_bias_sigma_m.powi(2) / model.model.vertical.baro_bias_tau_s;
    let mut knots = Vec::with_capacity(prop.phi.len() + 1);
    knots.push(x.clone());
    for k in 0..prop.phi.len() {
        let noise = model.step_noise(seed, k);
        let mut w = DVector::zeros(N_NOISE);
        for n in &noise {
            for j in 0..3 {
                w[j] += n[j] * model.dt_s;
            }
            w[3] += n[5] * model.dt_s;
        }
        let mut brng = substream(seed, domain::INS_NOISE, u64::MAX - k as u64);
        let xb: f64 = brng.sample(StandardNormal);
        w[4] = (baro_q * model.step_s).sqrt() * xb;
        x = mul_vec(&prop.phi[k], &x) + mul_vec(&prop.gamma[k], &w);
        knots.push(x.clone());
    }
    Ok(ErrorSample { knots })
}

impl ErrorSample {
    /// The error state at INS epoch `m` (linear between knots).
    pub fn at_epoch(&self, model: &InsErrorModel, m: usize) -> DVector<f64> {
        let k = (m / model.epochs_per_step).min(self.knots.len() - 2);
        let frac = (m - k * model.epochs_per_step) as f64 / model.epochs_per_step as f64;
        &self.knots[k] * (1.0 - frac) + &self.knots[k + 1] * frac
    }
}

/// The covariance the model predicts at every knot: P ← Φ P Φᵀ + Qd with Qd from Van Loan
/// (`kf::discretize`), from P0 levelled at `start` — what a seeded ensemble of [`sample`]
/// started there must match.
pub fn predicted_covariance(
    model: &InsErrorModel,
    knots: &[NavPoint3],
    start: &NavPoint3,
) -> Result<Vec<DMatrix<f64>>, SimError> {
    let mut p = model.p0(start);
    let mut out = Vec::with_capacity(knots.len() + 1);
    out.push(p.clone());
    for (k, pt) in knots.iter().enumerate() {
        let ContinuousSystem { f, g, qc } = model.system(pt)?;
        let d = crate::kf::discretize::discretize(&f, &g, &qc, model.step_s, Method::Pade)
            .map_err(|source| SimError::Kf { time_s: k as f64 * model.step_s, source })?;
        p = &d.phi * &p * d.phi.transpose() + d.qd;
        p = (&p + p.transpose()) * 0.5;
        out.push(p.clone());
    }
    Ok(out)
}
