//! The recorded INS solution of a simulated flight, epoch by epoch, from one of two sources
//! (`[ins] errors`): the strapdown navigator mechanizing an erroneous IMU (`strapdown.rs`, the
//! default), or the truth plus a sample function of the linear LASERNAV II error model
//! (`ins_error.rs`, for the study's comparisons).
//!
//! Must not: write anything (`run.rs` puts the epochs on the tape), or draw from an unseeded
//! generator.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use super::ins_error::{sample, ErrorSample, InsErrorModel, Propagation};
use super::motion::{imu_means, Motion, TruthState};
use super::scenario::{InsErrorsKey, Scenario};
use super::strapdown::{StrapdownConfig, StrapdownIns};
use super::SimError;
use crate::ins::extended::NavPoint3;
use crate::ins::state::*;

/// The error model's trajectory point of a true state.
pub fn nav_point(st: &TruthState) -> NavPoint3 {
    let v = st.velocity_enu_mps;
    let f = st.specific_force_enu_mps2;
    NavPoint3 {
        lat_rad: st.geodetic.lat_deg.to_radians(),
        lon_rad: st.geodetic.lon_deg.to_radians(),
        height_m: st.geodetic.height_m,
        v_enu_mps: [v.x, v.y, v.z],
        f_enu_mps2: [f.x, f.y, f.z],
        enu_from_body: Some(st.enu_from_body),
    }
}

/// The trajectory point at the middle of each propagation step (knot k to k + 1), covering
/// `epochs` INS epochs: F taken at a step's start would lag a turn's rotating specific force by
/// half a step, an error the smoother then reads as a heading error.
pub fn knots(m: &Motion, model: &InsErrorModel, epochs: u64) -> Vec<NavPoint3> {
    let n = (epochs as usize).div_ceil(model.epochs_per_step) + 1;
    (0..n).map(|k| nav_point(&m.state((k as f64 + 0.5) * model.step_s))).collect()
}

/// What the tape records at one INS epoch, and the truth there.
#[derive(Debug, Clone)]
pub struct InsOutput {
    pub truth: TruthState,
    /// Mean measured body rate and specific force over the output interval, body FLU.
    pub rate_body_radps: Vector3<f64>,
    pub force_body_mps2: Vector3<f64>,
    /// The INS's attitude, position and velocity.
    pub enu_from_body: UnitQuaternion<f64>,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub height_m: f64,
    pub vel_enu_mps: Vector3<f64>,
    /// The measured IMU intervals of the output interval, in time order (strapdown only; the
    /// linear model has none).
    pub samples: Vec<crate::sim::imu::ImuSample>,
}

/// The source of the recorded INS solution (`[ins] errors`). Both boxed: each holds several
/// hundred bytes of state and they differ by hundreds (one per simulation, so the indirection
/// costs nothing).
pub enum InsSource<'a> {
    /// Truth + a sample function of the linear error model.
    Linear(Box<LinearIns<'a>>),
    /// A strapdown navigator mechanizing an erroneous IMU.
    Strapdown(Box<StrapdownIns<'a>>),
}

/// The linear LASERNAV II error model's INS: the truth plus one sample function of its errors.
pub struct LinearIns<'a> {
    model: InsErrorModel,
    errors: ErrorSample,
    motion: &'a Motion,
    seed: u64,
    /// The true state half an interval after the previous epoch (the start of this one's).
    before: Option<TruthState>,
    /// The white noise of one propagation step: (step, one entry per epoch).
    noise_cache: (usize, Vec<[f64; 6]>),
}

impl<'a> InsSource<'a> {
    /// The INS of scenario `s` over `epochs` output epochs.
    pub fn new(s: &Scenario, motion: &'a Motion, seed: u64, epochs: u64) -> Result<InsSource<'a>, SimError> {
        Ok(match s.ins.errors {
            InsErrorsKey::Strapdown => {
                InsSource::Strapdown(Box::new(StrapdownIns::new(motion, &StrapdownConfig::new(s), seed)))
            }
            InsErrorsKey::Linear => {
                let model = InsErrorModel::new(s);
                let knot_points = knots(motion, &model, epochs);
                let propagation = Propagation::new(&model, &knot_points)?;
                let errors = sample(&model, &propagation, &nav_point(&motion.state(0.0)), seed)?;
                let noise_cache = (usize::MAX, Vec::new());
                InsSource::Linear(Box::new(LinearIns { model, errors, motion, seed, before: None, noise_cache }))
            }
        })
    }

    /// The IMU's drawn fixed errors (strapdown only), for flight.json: what a raw-IMU
    /// processing must recover. Biases body FLU; responses row-major (measured = response ·
    /// true), so scale factors are the diagonal minus 1 and misalignments the off-diagonal.
    pub fn imu_errors_json(&self) -> Option<serde_json::Value> {
        match self {
            InsSource::Strapdown(ins) => {
                let e = &ins.imu;
                let rows = |m: &nalgebra::Matrix3<f64>| -> Vec<[f64; 3]> {
                    (0..3).map(|i| [m[(i, 0)], m[(i, 1)], m[(i, 2)]]).collect()
                };
                Some(serde_json::json!({
                    "gyro_bias_flu_radps": [e.gyro_bias_body_radps.x, e.gyro_bias_body_radps.y, e.gyro_bias_body_radps.z],
                    "accel_bias_flu_mps2": [e.accel_bias_body_mps2.x, e.accel_bias_body_mps2.y, e.accel_bias_body_mps2.z],
                    "gyro_response": rows(&e.gyro_response),
                    "accel_response": rows(&e.accel_response),
                }))
            }
            InsSource::Linear(_) => None,
        }
    }

    /// The output of epoch `epoch` at `t_ns` (epochs in order, `dt_ns` apart).
    pub fn epoch(&mut self, epoch: u64, t_ns: i64, dt_ns: i64) -> InsOutput {
        match self {
            InsSource::Strapdown(ins) => {
                let e = ins.next_epoch();
                debug_assert_eq!(e.t_ns, t_ns);
                InsOutput {
                    truth: e.truth,
                    rate_body_radps: e.rate_body_radps,
                    force_body_mps2: e.force_body_mps2,
                    enu_from_body: e.nav.enu_from_body,
                    lat_deg: e.nav.lat_rad.to_degrees(),
                    lon_deg: e.nav.lon_rad.to_degrees(),
                    height_m: e.nav.height_m,
                    vel_enu_mps: e.nav.vel_enu_mps,
                    samples: e.samples,
                }
            }
            InsSource::Linear(ins) => ins.epoch(epoch, t_ns, dt_ns),
        }
    }
}

impl LinearIns<'_> {
    /// The output of epoch `epoch` at `t_ns`: the true IMU means and state with the sample
    /// function's errors added.
    fn epoch(&mut self, epoch: u64, t_ns: i64, dt_ns: i64) -> InsOutput {
        let half_dt_s = dt_ns as f64 * 0.5e-9;
        let m = epoch as usize;
        let t_s = t_ns as f64 * 1e-9;
        let start = match self.before.take() {
            Some(b) => b,
            None => self.motion.state(-half_dt_s),
        };
        let mid = self.motion.state(t_s);
        let after = self.motion.state(t_s + half_dt_s);
        let (rate_body, force_body) = imu_means(&start, &mid, &after);
        self.before = Some(after);
        let model = &self.model;
        let x = self.errors.at_epoch(model, m);
        let k = m / model.epochs_per_step;
        if self.noise_cache.0 != k {
            self.noise_cache = (k, model.step_noise(self.seed, k));
        }
        let n = self.noise_cache.1[m % model.epochs_per_step];
        let body_from_enu = mid.enu_from_body.transpose();
        // Strapdown: drifts and biases in body axes, the white noise drawn in E, N, U.
        let gyro = rate_body
            + Vector3::new(x[DRIFT_E], x[DRIFT_N], x[DRIFT_A])
            + body_from_enu * Vector3::new(n[0], n[1], n[2]);
        let accel =
            force_body + Vector3::new(x[ACC_E], x[ACC_N], x[ACC_U]) + body_from_enu * Vector3::new(n[3], n[4], n[5]);
        let psi = Vector3::new(x[PSI_E], x[PSI_N], x[PSI_A]);
        let reported: Matrix3<f64> = Rotation3::new(-psi).matrix() * mid.enu_from_body;
        let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(reported));
        let g = mid.geodetic;
        let v = mid.velocity_enu_mps;
        InsOutput {
            truth: mid,
            rate_body_radps: gyro,
            force_body_mps2: accel,
            enu_from_body: q,
            lat_deg: g.lat_deg + x[LAT].to_degrees(),
            lon_deg: g.lon_deg + x[LON].to_degrees(),
            height_m: g.height_m + x[HEIGHT],
            vel_enu_mps: Vector3::new(v.x + x[VE], v.y + x[VN], v.z + x[VU]),
            samples: Vec::new(),
        }
    }
}
