//! The simulated IMU's sensor errors: what turns the true mean body rate and specific force of
//! one IMU interval into what a navigation-grade ring-laser INS (the LASERNAV II) measures.
//!
//! Gyros: a constant bias per axis (drawn once), an in-run drift (first-order Gauss–Markov),
//! angle random walk (white rate noise), and a fixed response matrix I + scale factor +
//! misalignment. Accelerometers: a constant bias, an optional in-run Gauss–Markov bias,
//! velocity random walk, and their own response matrix. The gyro figures come from the LASERNAV II
//! parameter file (`pipelines/lasernav-ii.toml`), the accelerometer ones from the `[ins]` keys documented in
//! docs/simulator.md. All quantities are body FLU; rates rad/s, specific force m/s².
//!
//! Must not: know about navigation or tapes, draw from an unseeded generator, or consume a
//! different number of random draws per sample depending on the values drawn (so that a
//! stream stays aligned whatever the figures).

use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use rand_distr::StandardNormal;
use rand_pcg::Pcg64;

use super::scenario::Scenario;
use super::{domain, substream};
use crate::ins::params::{dph_to_radps, dprh_to_rad_per_rs, ug_to_mps2};

/// 1σ figures of the IMU's errors, SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct ImuErrorFigures {
    /// Constant (turn-on) gyro bias per axis, rad/s.
    pub gyro_bias_radps: [f64; 3],
    /// In-run gyro drift: steady 1σ (rad/s) and correlation time (s) of a first-order
    /// Gauss–Markov process per axis.
    pub gyro_in_run_radps: f64,
    pub gyro_in_run_tau_s: f64,
    /// Angle random walk per axis, rad/√s.
    pub gyro_arw_rad_rs: [f64; 3],
    /// Gyro scale-factor error (ratio) and misalignment (rad, each off-diagonal element).
    pub gyro_scale_factor: f64,
    pub gyro_misalignment_rad: f64,
    /// Constant accelerometer bias per axis, m/s².
    pub accel_bias_mps2: [f64; 3],
    /// In-run accelerometer bias: steady 1σ (m/s²) and correlation time (s).
    pub accel_in_run_mps2: f64,
    pub accel_in_run_tau_s: f64,
    /// Velocity random walk per axis, m/s/√s.
    pub accel_vrw_mps_rs: f64,
    /// Accelerometer scale-factor error (ratio) and misalignment (rad, the off-diagonal
    /// elements of row i) per axis.
    pub accel_scale_factor: [f64; 3],
    pub accel_misalignment_rad: [f64; 3],
    /// Frame skew of the specific force, s: measured force += τ·(ω × f) (0 for a physical
    /// accelerometer; `[ins] accel_frame_skew_ms`).
    pub accel_frame_skew_s: f64,
}

impl ImuErrorFigures {
    /// The figures of a scenario: the gyros from the LASERNAV II parameters, the
    /// accelerometers and the in-run terms from the `[ins]` keys; the gyro drift terms times
    /// `gyro_error_scale` and the accelerometer bias terms times `accel_error_scale`.
    ///
    /// The parameter file's accelerometer figures are not used: its z entries (840 µg,
    /// 1500 ppm) describe the linear model's baro-aided level-frame vertical channel, and on a
    /// body-fixed z accelerometer they would project into the horizontal in every banked turn.
    pub fn new(s: &Scenario) -> ImuErrorFigures {
        let (g, i) = (&s.lasernav.gyro, &s.ins);
        let gs = i.gyro_error_scale;
        let acs = i.accel_error_scale;
        ImuErrorFigures {
            gyro_bias_radps: [g.bias_x_dph, g.bias_y_dph, g.bias_z_dph].map(|v| gs * dph_to_radps(v)),
            gyro_in_run_radps: gs * dph_to_radps(i.gyro_in_run_sigma_dph),
            gyro_in_run_tau_s: i.gyro_in_run_tau_s,
            gyro_arw_rad_rs: [g.arw_x_dprh, g.arw_y_dprh, g.arw_z_dprh].map(|v| gs * dprh_to_rad_per_rs(v)),
            gyro_scale_factor: g.scale_factor_ppm * 1e-6,
            gyro_misalignment_rad: g.misalignment_urad * 1e-6,
            accel_bias_mps2: [acs * ug_to_mps2(i.accel_bias_ug); 3],
            accel_in_run_mps2: acs * ug_to_mps2(i.accel_in_run_sigma_ug),
            accel_in_run_tau_s: i.accel_in_run_tau_s,
            accel_vrw_mps_rs: i.accel_noise_mps_rs,
            accel_scale_factor: [i.accel_scale_factor_ppm * 1e-6; 3],
            accel_misalignment_rad: [i.accel_misalignment_urad * 1e-6; 3],
            accel_frame_skew_s: i.accel_frame_skew_ms * 1e-3,
        }
    }

    /// No errors at all.
    pub fn perfect() -> ImuErrorFigures {
        ImuErrorFigures {
            gyro_bias_radps: [0.0; 3],
            gyro_in_run_radps: 0.0,
            gyro_in_run_tau_s: 3600.0,
            gyro_arw_rad_rs: [0.0; 3],
            gyro_scale_factor: 0.0,
            gyro_misalignment_rad: 0.0,
            accel_bias_mps2: [0.0; 3],
            accel_in_run_mps2: 0.0,
            accel_in_run_tau_s: 600.0,
            accel_vrw_mps_rs: 0.0,
            accel_scale_factor: [0.0; 3],
            accel_misalignment_rad: [0.0; 3],
            accel_frame_skew_s: 0.0,
        }
    }
}

/// One first-order Gauss–Markov process per axis, stepped exactly: x ← φx + σ√(1 − φ²)ξ.
#[derive(Debug, Clone)]
struct GaussMarkov3 {
    value: Vector3<f64>,
    sigma: f64,
    tau_s: f64,
}

impl GaussMarkov3 {
    fn start(sigma: f64, tau_s: f64, rng: &mut Pcg64) -> GaussMarkov3 {
        let value = Vector3::from_fn(|_, _| sigma * rng.sample::<f64, _>(StandardNormal));
        GaussMarkov3 { value, sigma, tau_s }
    }

    fn step(&mut self, dt_s: f64, rng: &mut Pcg64) {
        let phi = (-dt_s / self.tau_s).exp();
        let drive = self.sigma * (1.0 - phi * phi).max(0.0).sqrt();
        for k in 0..3 {
            let xi: f64 = rng.sample(StandardNormal);
            self.value[k] = phi * self.value[k] + drive * xi;
        }
    }
}

/// The response matrix I + diag(scale factor) + misalignment (off-diagonal) of a triad.
fn response(rng: &mut Pcg64, scale_factor: [f64; 3], misalignment_rad: [f64; 3]) -> Matrix3<f64> {
    let mut m = Matrix3::identity();
    for i in 0..3 {
        for j in 0..3 {
            let xi: f64 = rng.sample(StandardNormal);
            m[(i, j)] += xi * if i == j { scale_factor[i] } else { misalignment_rad[i] };
        }
    }
    m
}

/// One drawn IMU: its fixed errors, the state of its in-run processes and its noise stream.
#[derive(Debug, Clone)]
pub struct ImuErrors {
    /// Constant biases, body FLU.
    pub gyro_bias_body_radps: Vector3<f64>,
    pub accel_bias_body_mps2: Vector3<f64>,
    /// Measured = response · true (+ biases and noise), per triad.
    pub gyro_response: Matrix3<f64>,
    pub accel_response: Matrix3<f64>,
    gyro_in_run: GaussMarkov3,
    accel_in_run: GaussMarkov3,
    arw_rad_rs: Vector3<f64>,
    vrw_mps_rs: f64,
    frame_skew_s: f64,
    noise: Pcg64,
}

/// One IMU interval: the true mean rate and specific force and what the IMU measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    /// Start of the interval, s from the start of the flight, and its length, s.
    pub t0_s: f64,
    pub dt_s: f64,
    pub true_rate_body_radps: Vector3<f64>,
    pub true_force_body_mps2: Vector3<f64>,
    pub rate_body_radps: Vector3<f64>,
    pub force_body_mps2: Vector3<f64>,
}

impl ImuErrors {
    /// Draws the fixed errors and the in-run processes' initial values from the seed
    /// (`domain::IMU_ERRORS`); the white noise and the in-run steps come from
    /// `domain::IMU_NOISE`.
    pub fn draw(f: &ImuErrorFigures, seed: u64) -> ImuErrors {
        let mut rng = substream(seed, domain::IMU_ERRORS, 0);
        let normal3 =
            |sigma: [f64; 3], rng: &mut Pcg64| Vector3::from_fn(|k, _| sigma[k] * rng.sample::<f64, _>(StandardNormal));
        let gyro_bias_body_radps = normal3(f.gyro_bias_radps, &mut rng);
        let accel_bias_body_mps2 = normal3(f.accel_bias_mps2, &mut rng);
        let gyro_response = response(&mut rng, [f.gyro_scale_factor; 3], [f.gyro_misalignment_rad; 3]);
        let accel_response = response(&mut rng, f.accel_scale_factor, f.accel_misalignment_rad);
        let gyro_in_run = GaussMarkov3::start(f.gyro_in_run_radps, f.gyro_in_run_tau_s, &mut rng);
        let accel_in_run = GaussMarkov3::start(f.accel_in_run_mps2, f.accel_in_run_tau_s, &mut rng);
        ImuErrors {
            gyro_bias_body_radps,
            accel_bias_body_mps2,
            gyro_response,
            accel_response,
            gyro_in_run,
            accel_in_run,
            arw_rad_rs: Vector3::from(f.gyro_arw_rad_rs),
            vrw_mps_rs: f.accel_vrw_mps_rs,
            frame_skew_s: f.accel_frame_skew_s,
            noise: substream(seed, domain::IMU_NOISE, 0),
        }
    }

    /// The systematic gyro error (everything but the white noise) at a true rate, rad/s.
    pub fn gyro_error_body_radps(&self, true_rate_body_radps: &Vector3<f64>) -> Vector3<f64> {
        (self.gyro_response - Matrix3::identity()) * true_rate_body_radps
            + self.gyro_bias_body_radps
            + self.gyro_in_run.value
    }

    /// The systematic accelerometer error at a true specific force, m/s².
    pub fn accel_error_body_mps2(&self, true_force_body_mps2: &Vector3<f64>) -> Vector3<f64> {
        (self.accel_response - Matrix3::identity()) * true_force_body_mps2
            + self.accel_bias_body_mps2
            + self.accel_in_run.value
    }

    /// What the IMU measures over an interval of `dt_s` whose true mean rate and specific
    /// force are given: the in-run processes step by `dt_s` first, then the white noise of the
    /// interval's mean (σ/√dt) is added.
    pub fn measure(
        &mut self,
        true_rate_body_radps: &Vector3<f64>,
        true_force_body_mps2: &Vector3<f64>,
        dt_s: f64,
    ) -> (Vector3<f64>, Vector3<f64>) {
        self.gyro_in_run.step(dt_s, &mut self.noise);
        self.accel_in_run.step(dt_s, &mut self.noise);
        let rs = 1.0 / dt_s.sqrt();
        let mut white = [0.0; 6];
        for w in white.iter_mut() {
            *w = self.noise.sample(StandardNormal);
        }
        let arw = Vector3::new(white[0], white[1], white[2]).component_mul(&self.arw_rad_rs) * rs;
        let vrw = Vector3::new(white[3], white[4], white[5]) * (self.vrw_mps_rs * rs);
        let rate = self.gyro_response * true_rate_body_radps + self.gyro_bias_body_radps + self.gyro_in_run.value + arw;
        let skew = true_rate_body_radps.cross(true_force_body_mps2) * self.frame_skew_s;
        let force = self.accel_response * true_force_body_mps2
            + self.accel_bias_body_mps2
            + self.accel_in_run.value
            + vrw
            + skew;
        (rate, force)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_perfect_imu_measures_the_truth_and_a_drawn_one_is_seeded() {
        let mut perfect = ImuErrors::draw(&ImuErrorFigures::perfect(), 5);
        let (w, f) = (Vector3::new(0.01, -0.02, 0.03), Vector3::new(0.3, 0.1, 9.8));
        assert_eq!(perfect.measure(&w, &f, 0.005), (w, f));
        let p = crate::ins::LasernavParams::builtin();
        let mut figures = ImuErrorFigures::perfect();
        figures.gyro_bias_radps = [p.gyro.bias_x_dph, p.gyro.bias_y_dph, p.gyro.bias_z_dph].map(dph_to_radps);
        figures.gyro_arw_rad_rs = p.arw_rad_per_rs();
        let (mut a, mut b) = (ImuErrors::draw(&figures, 5), ImuErrors::draw(&figures, 5));
        assert_eq!(a.measure(&w, &f, 0.005), b.measure(&w, &f, 0.005));
        let c = ImuErrors::draw(&figures, 6);
        assert_ne!(a.gyro_bias_body_radps, c.gyro_bias_body_radps);
        // A bias of the specified order: 0.004 °/h is about 2e-8 rad/s.
        assert!(a.gyro_bias_body_radps.norm() < 2e-7 && a.gyro_bias_body_radps.norm() > 1e-10);
    }
}
