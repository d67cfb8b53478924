//! The simulated INS by physics: the true IMU along the true trajectory at the IMU rate,
//! corrupted by the sensor errors of `imu.rs`, mechanized by a strapdown navigator in the
//! local-level frame — the recorded `/ins/*` solution, free of the linear error model the
//! smoother assumes (no "inverse crime").
//!
//! The navigator (Titterton & Weston 2004 ch. 3, Groves 2013 ch. 5): geodetic latitude,
//! longitude and ellipsoidal height, ENU velocity and the attitude quaternion enu_from_body
//! (FLU). Each IMU interval: the attitude turns by the body's rotation-vector increment on the
//! right and by the local-level frame's rotation w.r.t. inertial space (Earth rate + transport
//! rate, WGS-84 radii) on the left; the velocity integrates the specific force rotated with
//! the midpoint attitude, normal gravity and the Coriolis term; the position integrates the
//! midpoint velocity. The true IMU outputs the exact rotation vector of each interval
//! (`motion::imu_means`), so no coning correction is applied. The vertical channel is damped
//! by a second- or third-order baro loop against a barometer that reads true height + datum
//! offset + a Gauss–Markov error. The alignment leaves the residual errors a levelling and a
//! gyrocompass would: tilts that cancel the accelerometer bias, an azimuth error that cancels
//! the east gyro drift, plus small independent residuals.
//!
//! Must not: use the linear error model (`ins_error.rs`), read the truth inside the navigator
//! (only the barometer, the alignment and the IMU see it), invert a matrix, or draw from an
//! unseeded generator.

use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use rand::Rng;
use rand_distr::StandardNormal;
use rand_pcg::Pcg64;

use super::imu::{ImuErrorFigures, ImuErrors, ImuSample};
use super::motion::{imu_means, Motion, TruthState};
use super::scenario::Scenario;
use super::{domain, substream};
use crate::geo::frames::{normal_gravity_mps2, radii_of_curvature_m};
use crate::geo::WGS84_A_M;
use crate::ins::EARTH_RATE_RADPS;

/// The navigator's solution at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavState {
    pub lat_rad: f64,
    pub lon_rad: f64,
    /// Ellipsoidal height on the INS's (barometric) datum, m.
    pub height_m: f64,
    pub vel_enu_mps: Vector3<f64>,
    pub enu_from_body: UnitQuaternion<f64>,
}

/// Gains of the baro-inertial loop on δh = h_INS − h_baro: ḣ −= k₁δh, v̇_U −= k₂δh + c,
/// ċ = k₃δh (c: the loop's estimate of the vertical accelerometer error).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaroLoop {
    pub k1_per_s: f64,
    pub k2_per_s2: f64,
    pub k3_per_s3: f64,
}

impl BaroLoop {
    /// Gains placing the loop's poles for natural frequency ω and damping ζ: third order
    /// (s + ω)(s² + 2ζωs + ω²), second order s² + 2ζωs + ω², each with 2g/R added to k₂ to
    /// cancel the free-inertial vertical channel's instability (Titterton & Weston §4.4).
    pub fn new(omega_radps: f64, damping: f64, order: u8) -> BaroLoop {
        let w = omega_radps;
        let schuler2 = 2.0 * normal_gravity_mps2(0.0, 0.0) / WGS84_A_M;
        if order >= 3 {
            let a = 1.0 + 2.0 * damping;
            BaroLoop { k1_per_s: a * w, k2_per_s2: a * w * w + schuler2, k3_per_s3: w * w * w }
        } else {
            BaroLoop { k1_per_s: 2.0 * damping * w, k2_per_s2: w * w + schuler2, k3_per_s3: 0.0 }
        }
    }
}

/// The strapdown navigator.
#[derive(Debug, Clone)]
pub struct Navigator {
    pub state: NavState,
    pub baro_loop: BaroLoop,
    /// The loop's estimate of the vertical accelerometer error, m/s².
    pub accel_correction_up_mps2: f64,
    /// Velocity at the start of the previous step (for the midpoint extrapolation).
    previous_vel_enu_mps: Vector3<f64>,
}

impl Navigator {
    pub fn new(state: NavState, baro_loop: BaroLoop, accel_correction_up_mps2: f64) -> Navigator {
        Navigator { previous_vel_enu_mps: state.vel_enu_mps, state, baro_loop, accel_correction_up_mps2 }
    }

    /// One IMU interval of `dt_s`: mean body rate w.r.t. inertial space `rate_body_radps` and
    /// mean specific force `force_body_mps2` (body FLU), with the barometer's height at the
    /// interval's start (`None`: free inertial vertical channel).
    pub fn step(
        &mut self,
        rate_body_radps: &Vector3<f64>,
        force_body_mps2: &Vector3<f64>,
        dt_s: f64,
        baro_height_m: Option<f64>,
    ) {
        let s = self.state;
        // Midpoint latitude, height and velocity, extrapolated from the last step.
        let v_pred = s.vel_enu_mps * 1.5 - self.previous_vel_enu_mps * 0.5;
        let (rn0, _) = radii_of_curvature_m(s.lat_rad).north_east_m(s.height_m);
        let lat_pred = s.lat_rad + 0.5 * dt_s * v_pred.y / rn0;
        let h_pred = s.height_m + 0.5 * dt_s * v_pred.z;
        let (rn, re) = radii_of_curvature_m(lat_pred).north_east_m(h_pred);
        let (sl, cl) = lat_pred.sin_cos();
        let earth_enu_radps = Vector3::new(0.0, EARTH_RATE_RADPS * cl, EARTH_RATE_RADPS * sl);
        let transport_enu_radps = Vector3::new(-v_pred.y / rn, v_pred.x / re, v_pred.x * sl / (cl * re));
        let frame_enu_radps = earth_enu_radps + transport_enu_radps;

        // Attitude: body increment on the right, local-level frame's rotation on the left.
        let body_turn = UnitQuaternion::from_scaled_axis(rate_body_radps * dt_s);
        let body_half = UnitQuaternion::from_scaled_axis(rate_body_radps * (0.5 * dt_s));
        let frame_turn = UnitQuaternion::from_scaled_axis(frame_enu_radps * -dt_s);
        let frame_half = UnitQuaternion::from_scaled_axis(frame_enu_radps * (-0.5 * dt_s));
        let mid_enu_from_body = frame_half * s.enu_from_body * body_half;
        let mut enu_from_body = frame_turn * s.enu_from_body * body_turn;
        enu_from_body.renormalize_fast();

        // Velocity: specific force at the midpoint attitude, gravity, Coriolis, baro loop.
        let dh = baro_height_m.map_or(0.0, |b| s.height_m - b);
        let l = &self.baro_loop;
        let gravity = normal_gravity_mps2(lat_pred, h_pred);
        let mut accel =
            mid_enu_from_body * force_body_mps2 - (earth_enu_radps * 2.0 + transport_enu_radps).cross(&v_pred);
        accel.z -= gravity;
        if baro_height_m.is_some() {
            accel.z -= l.k2_per_s2 * dh + self.accel_correction_up_mps2;
            self.accel_correction_up_mps2 += l.k3_per_s3 * dh * dt_s;
        }
        let vel = s.vel_enu_mps + accel * dt_s;

        // Position: the midpoint velocity on the midpoint radii.
        let v_mid = (s.vel_enu_mps + vel) * 0.5;
        let climb = v_mid.z - if baro_height_m.is_some() { l.k1_per_s * dh } else { 0.0 };
        let height_m = s.height_m + climb * dt_s;
        let lat_mid = s.lat_rad + 0.5 * dt_s * v_mid.y / rn0;
        let (rn, re) = radii_of_curvature_m(lat_mid).north_east_m(0.5 * (s.height_m + height_m));
        let lat_rad = s.lat_rad + dt_s * v_mid.y / rn;
        let lon_rad = s.lon_rad + dt_s * v_mid.x / (re * lat_mid.cos());

        self.previous_vel_enu_mps = s.vel_enu_mps;
        self.state = NavState { lat_rad, lon_rad, height_m, vel_enu_mps: vel, enu_from_body };
    }
}

/// 1σ residuals of the alignment and the initial state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlignmentFigures {
    /// Horizontal position per axis and height, m; velocity per axis, m/s.
    pub position_m: f64,
    pub height_m: f64,
    pub velocity_mps: f64,
    /// Independent tilt (per level axis) and azimuth residuals, rad, on top of what the
    /// levelling and the gyrocompass leave from the sensor errors.
    pub tilt_rad: f64,
    pub azimuth_rad: f64,
    /// Whether the levelling and gyrocompass errors (tilt ≈ −bias/g, azimuth ≈ drift_E/(Ω cos
    /// L)) are applied at all.
    pub from_sensor_errors: bool,
}

/// The barometer: true height + datum offset + a first-order Gauss–Markov error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaroFigures {
    pub sigma_m: f64,
    pub tau_s: f64,
    pub datum_offset_m: f64,
}

/// Everything the strapdown INS of a scenario needs.
#[derive(Debug, Clone, PartialEq)]
pub struct StrapdownConfig {
    pub imu: ImuErrorFigures,
    pub alignment: AlignmentFigures,
    pub baro: BaroFigures,
    pub baro_loop: BaroLoop,
    /// Output interval and IMU intervals per output interval (even), ns.
    pub dt_ns: i64,
    pub sub_steps: i64,
}

impl StrapdownConfig {
    /// The configuration of a scenario (checked by `scenario.rs`: the IMU rate is an even
    /// multiple of the output rate, both whole numbers of ns).
    pub fn new(s: &Scenario) -> StrapdownConfig {
        let i = &s.ins;
        let dt_ns = (1e9 / i.rate_hz).round() as i64;
        let sub_steps = ((i.imu_rate_hz / i.rate_hz).round() as i64).max(2);
        StrapdownConfig {
            imu: ImuErrorFigures::new(s),
            alignment: AlignmentFigures {
                position_m: i.initial_position_sigma_m,
                height_m: i.initial_height_sigma_m,
                velocity_mps: i.initial_velocity_sigma_mps,
                tilt_rad: i.alignment_tilt_residual_mrad * 1e-3,
                azimuth_rad: i.alignment_azimuth_residual_mrad * 1e-3,
                from_sensor_errors: true,
            },
            baro: BaroFigures {
                sigma_m: i.baro_bias_sigma_m,
                tau_s: i.baro_bias_tau_s,
                datum_offset_m: i.height_datum_offset_m,
            },
            baro_loop: BaroLoop::new(i.baro_loop_radps, i.baro_loop_damping, i.baro_loop_order),
            dt_ns,
            sub_steps,
        }
    }

    /// The same INS with a perfect IMU, a perfect alignment and a perfect barometer.
    pub fn perfect(mut self) -> StrapdownConfig {
        self.imu = ImuErrorFigures::perfect();
        self.alignment = AlignmentFigures {
            position_m: 0.0,
            height_m: 0.0,
            velocity_mps: 0.0,
            tilt_rad: 0.0,
            azimuth_rad: 0.0,
            from_sensor_errors: false,
        };
        self.baro = BaroFigures { sigma_m: 0.0, tau_s: self.baro.tau_s, datum_offset_m: 0.0 };
        self
    }
}

/// One output epoch of the strapdown INS.
#[derive(Debug, Clone)]
pub struct InsEpoch {
    /// The epoch, ns from the start of the flight, and the truth there.
    pub t_ns: i64,
    pub truth: TruthState,
    /// The navigator's solution at the epoch.
    pub nav: NavState,
    /// The barometer's reading at the epoch, m.
    pub baro_height_m: f64,
    /// Mean measured rate and specific force over the output interval centred on the epoch.
    pub rate_body_radps: Vector3<f64>,
    pub force_body_mps2: Vector3<f64>,
    /// The IMU intervals of the output interval, in time order.
    pub samples: Vec<ImuSample>,
}

/// The strapdown INS flying a truth model: yields one [`InsEpoch`] per output epoch.
#[derive(Debug, Clone)]
pub struct StrapdownIns<'a> {
    motion: &'a Motion,
    pub imu: ImuErrors,
    pub navigator: Navigator,
    baro_error_m: f64,
    baro: BaroFigures,
    baro_rng: Pcg64,
    dt_ns: i64,
    sub_steps: i64,
    /// Next output epoch, and the truth at the current IMU boundary.
    epoch: i64,
    boundary: TruthState,
}

/// The residual-error rotation of a levelling and a gyrocompass: ENU(INS) ← ENU(true).
fn alignment_rotation(truth: &TruthState, imu: &ImuErrors, a: &AlignmentFigures, rng: &mut Pcg64) -> Rotation3<f64> {
    let mut normal = || -> f64 { rng.sample(StandardNormal) };
    let residual = Vector3::new(a.tilt_rad * normal(), a.tilt_rad * normal(), a.azimuth_rad * normal());
    let mut phi = residual;
    if a.from_sensor_errors {
        let c = truth.enu_from_body;
        let lat = truth.geodetic.lat_deg.to_radians();
        let g = normal_gravity_mps2(lat, truth.geodetic.height_m);
        // Levelling against the accelerometers at rest (f = g up): the INS's level frame
        // makes the measured specific force vertical.
        let f_rest_body = c.transpose() * Vector3::new(0.0, 0.0, g);
        let df = c * imu.accel_error_body_mps2(&f_rest_body);
        // Gyrocompassing: the azimuth that makes the measured Earth rate's east part vanish.
        let earth = Vector3::new(0.0, EARTH_RATE_RADPS * lat.cos(), EARTH_RATE_RADPS * lat.sin());
        let drift = c * imu.gyro_error_body_radps(&(c.transpose() * earth));
        phi += Vector3::new(df.y / g, -df.x / g, drift.x / earth.y);
    }
    Rotation3::new(phi)
}

impl<'a> StrapdownIns<'a> {
    /// Aligns the INS at the start of the first output interval (half an interval before the
    /// flight's start) and draws its IMU from the seed.
    pub fn new(motion: &'a Motion, cfg: &StrapdownConfig, seed: u64) -> StrapdownIns<'a> {
        let imu = ImuErrors::draw(&cfg.imu, seed);
        let t0_ns = -cfg.dt_ns / 2;
        let truth = motion.state(t0_ns as f64 * 1e-9);
        let mut rng = substream(seed, domain::IMU_ERRORS, 1);
        let a = &cfg.alignment;
        let turn = alignment_rotation(&truth, &imu, a, &mut rng);
        let mut normal = || -> f64 { rng.sample(StandardNormal) };
        let lat = truth.geodetic.lat_deg.to_radians();
        let (rn, re) = radii_of_curvature_m(lat).north_east_m(truth.geodetic.height_m);
        let mut baro_rng = substream(seed, domain::BARO, 0);
        let baro_error_m = cfg.baro.sigma_m * baro_rng.sample::<f64, _>(StandardNormal);
        let baro0 = truth.geodetic.height_m + cfg.baro.datum_offset_m + baro_error_m;
        let dv = Vector3::new(normal(), normal(), normal()) * a.velocity_mps;
        let state = NavState {
            lat_rad: lat + a.position_m * normal() / rn,
            lon_rad: truth.geodetic.lon_deg.to_radians() + a.position_m * normal() / (re * lat.cos()),
            height_m: baro0 + a.height_m * normal(),
            vel_enu_mps: truth.velocity_enu_mps + dv,
            enu_from_body: UnitQuaternion::from_rotation_matrix(
                &(turn * Rotation3::from_matrix_unchecked(truth.enu_from_body)),
            ),
        };
        // The baro loop has settled before take-off: its accelerometer estimate starts at the
        // vertical accelerometer error.
        let f_body = truth.enu_from_body.transpose() * truth.specific_force_enu_mps2;
        let c0 = (truth.enu_from_body * imu.accel_error_body_mps2(&f_body)).z;
        StrapdownIns {
            motion,
            imu,
            navigator: Navigator::new(state, cfg.baro_loop, c0),
            baro_error_m,
            baro: cfg.baro,
            baro_rng,
            dt_ns: cfg.dt_ns,
            sub_steps: cfg.sub_steps,
            epoch: 0,
            boundary: truth,
        }
    }

    fn baro_height_m(&self) -> f64 {
        self.boundary.geodetic.height_m + self.baro.datum_offset_m + self.baro_error_m
    }

    /// Runs the IMU and the navigator through the next output interval.
    pub fn next_epoch(&mut self) -> InsEpoch {
        let t_ns = self.epoch * self.dt_ns;
        let h_ns = self.dt_ns / self.sub_steps;
        let dt_s = h_ns as f64 * 1e-9;
        let phi = (-dt_s / self.baro.tau_s).exp();
        let drive = self.baro.sigma_m * (1.0 - phi * phi).max(0.0).sqrt();
        let mut samples = Vec::with_capacity(self.sub_steps as usize);
        let mut at_epoch = None;
        for j in 0..self.sub_steps {
            if j == self.sub_steps / 2 {
                at_epoch = Some((self.boundary, self.navigator.state, self.baro_height_m()));
            }
            let b0_ns = t_ns + (j - self.sub_steps / 2) * h_ns;
            let mid = self.motion.state((b0_ns as f64 + 0.5 * h_ns as f64) * 1e-9);
            let end = self.motion.state((b0_ns + h_ns) as f64 * 1e-9);
            let (true_rate, true_force) = imu_means(&self.boundary, &mid, &end);
            let (rate, force) = self.imu.measure(&true_rate, &true_force, dt_s);
            let baro = self.baro_height_m();
            self.navigator.step(&rate, &force, dt_s, Some(baro));
            let xi: f64 = self.baro_rng.sample(StandardNormal);
            self.baro_error_m = phi * self.baro_error_m + drive * xi;
            samples.push(ImuSample {
                t0_s: b0_ns as f64 * 1e-9,
                dt_s,
                true_rate_body_radps: true_rate,
                true_force_body_mps2: true_force,
                rate_body_radps: rate,
                force_body_mps2: force,
            });
            self.boundary = end;
        }
        let n = samples.len() as f64;
        let rate = samples.iter().map(|s| s.rate_body_radps).sum::<Vector3<f64>>() / n;
        let force = samples.iter().map(|s| s.force_body_mps2).sum::<Vector3<f64>>() / n;
        self.epoch += 1;
        // `sub_steps` ≥ 2, so the epoch's boundary was passed.
        let (truth, nav, baro_height_m) = at_epoch.unwrap_or((self.boundary, self.navigator.state, 0.0));
        InsEpoch { t_ns, truth, nav, baro_height_m, rate_body_radps: rate, force_body_mps2: force, samples }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::motion::small_rotation_vector;
    use crate::sim::run::motion;

    /// The 10 km × 10 km design with a 60 s transit: the first 10 minutes hold a row, a
    /// 180 s turn and most of the next row.
    fn scenario(ins: &str) -> Scenario {
        let plan = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/plan-approx-10x10-gps.toml");
        let text = format!("plan = {plan:?}\n[flight]\ntransit_in_s = 60.0\nduration_s = 600.0\n[ins]\n{ins}\n");
        Scenario::from_toml_str(&text, std::path::Path::new("strapdown-test.toml")).unwrap()
    }

    /// Largest horizontal position (m), vertical (m), velocity (m/s) and attitude (rad)
    /// errors over `seconds`, and the horizontal error at the end.
    struct Errors {
        horizontal_m: f64,
        vertical_m: f64,
        velocity_mps: f64,
        attitude_rad: f64,
        final_horizontal_m: f64,
    }

    fn fly(s: &Scenario, cfg: &StrapdownConfig, seed: u64, seconds: f64) -> Errors {
        let m = motion(s, seed).unwrap();
        let mut ins = StrapdownIns::new(&m, cfg, seed);
        let epochs = (seconds * 1e9 / cfg.dt_ns as f64).round() as usize + 1;
        let mut e = Errors {
            horizontal_m: 0.0,
            vertical_m: 0.0,
            velocity_mps: 0.0,
            attitude_rad: 0.0,
            final_horizontal_m: 0.0,
        };
        for _ in 0..epochs {
            let ep = ins.next_epoch();
            let t = &ep.truth;
            let (rn, re) = radii_of_curvature_m(ep.nav.lat_rad).north_east_m(ep.nav.height_m);
            let lat = t.geodetic.lat_deg.to_radians();
            let dn = (ep.nav.lat_rad - lat) * rn;
            let de = (ep.nav.lon_rad - t.geodetic.lon_deg.to_radians()) * re * lat.cos();
            let horizontal = de.hypot(dn);
            e.final_horizontal_m = horizontal;
            e.horizontal_m = e.horizontal_m.max(horizontal);
            let dh = ep.nav.height_m - t.geodetic.height_m - cfg.baro.datum_offset_m;
            e.vertical_m = e.vertical_m.max(dh.abs());
            e.velocity_mps = e.velocity_mps.max((ep.nav.vel_enu_mps - t.velocity_enu_mps).norm());
            let turn = ep.nav.enu_from_body.to_rotation_matrix().into_inner() * t.enu_from_body.transpose();
            e.attitude_rad = e.attitude_rad.max(small_rotation_vector(&turn).norm());
        }
        e
    }

    #[test]
    fn with_a_perfect_imu_the_navigator_reproduces_the_truth() {
        let s = scenario("");
        let cfg = StrapdownConfig::new(&s).perfect();
        let e = fly(&s, &cfg, 1, 600.0);
        eprintln!(
            "perfect IMU, 10 min: position {:.3e} m (vertical {:.3e} m), velocity {:.3e} m/s, attitude {:.3e} rad",
            e.horizontal_m, e.vertical_m, e.velocity_mps, e.attitude_rad
        );
        assert!(e.horizontal_m < 0.5 && e.vertical_m < 0.5, "position {} {}", e.horizontal_m, e.vertical_m);
        assert!(e.velocity_mps < 0.01, "velocity {}", e.velocity_mps);
        assert!(e.attitude_rad < 2e-6, "attitude {}", e.attitude_rad);
    }

    #[test]
    fn with_nav_grade_errors_the_ins_drifts_by_metres_to_hundreds_of_metres() {
        for (seed, extra) in
            [(1, ""), (2, "gyro_error_scale = 3.0"), (3, "gyro_error_scale = 0.3"), (4, "height_datum_offset_m = 30.0")]
        {
            let s = scenario(extra);
            let cfg = StrapdownConfig::new(&s);
            let e = fly(&s, &cfg, seed, 600.0);
            eprintln!(
                "seed {seed} [{extra}]: 10 min horizontal {:.2} m (max {:.2}), vertical max {:.2} m, velocity max {:.4} m/s, attitude max {:.3e} rad",
                e.final_horizontal_m, e.horizontal_m, e.vertical_m, e.velocity_mps, e.attitude_rad
            );
            assert!(e.final_horizontal_m > 0.3 && e.horizontal_m < 500.0, "seed {seed}: {}", e.horizontal_m);
            assert!(e.velocity_mps < 1.0 && e.attitude_rad < 5e-3, "seed {seed}");
            // The baro loop holds the height to the barometer: a few baro σ of the truth.
            let sigma = s.ins.baro_bias_sigma_m;
            assert!(e.vertical_m < 4.0 * sigma, "seed {seed}: vertical {} vs σ {sigma}", e.vertical_m);
        }
    }

    #[test]
    fn over_an_hour_of_transit_the_horizontal_error_is_that_of_a_one_nmi_per_hour_ins() {
        // Straight transit for an hour: the levelling and the gyrocompass cancel the bias and
        // the east drift, so what is left is mainly the north drift's R·ε(t − sin ω_s t/ω_s)
        // (≈ 540 m at 1 h for 0.004 °/h): hundreds of metres, about the 1 nmi/h class.
        let plan = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/plan-approx-10x10-gps.toml");
        let text = format!("plan = {plan:?}\n[flight]\ntransit_in_s = 3600.0\nduration_s = 3600.0\n");
        let s = Scenario::from_toml_str(&text, std::path::Path::new("hour.toml")).unwrap();
        let cfg = StrapdownConfig::new(&s);
        for seed in [1, 2] {
            let e = fly(&s, &cfg, seed, 3600.0);
            eprintln!(
                "seed {seed}, 1 h transit: horizontal {:.1} m (max {:.1}), vertical max {:.2} m, velocity max {:.3} m/s",
                e.final_horizontal_m, e.horizontal_m, e.vertical_m, e.velocity_mps
            );
            assert!(e.horizontal_m > 1.0 && e.horizontal_m < 3000.0, "seed {seed}: {}", e.horizontal_m);
            assert!(e.vertical_m < 4.0 * s.ins.baro_bias_sigma_m, "seed {seed}: {}", e.vertical_m);
        }
    }

    #[test]
    fn the_alignment_levels_against_the_accelerometers_and_gyrocompasses_against_the_gyros() {
        let s = scenario("");
        let m = motion(&s, 1).unwrap();
        let truth = m.state(0.0);
        let c = truth.enu_from_body;
        let lat = truth.geodetic.lat_deg.to_radians();
        let a = AlignmentFigures {
            position_m: 0.0,
            height_m: 0.0,
            velocity_mps: 0.0,
            tilt_rad: 0.0,
            azimuth_rad: 0.0,
            from_sensor_errors: true,
        };
        let full = ImuErrorFigures::new(&s);
        let mut rng = substream(1, domain::IMU_ERRORS, 1);
        // Levelling: the INS sees the measured specific force at rest as vertical.
        let mut accel_only = ImuErrorFigures::perfect();
        accel_only.accel_bias_mps2 = full.accel_bias_mps2;
        let imu = ImuErrors::draw(&accel_only, 9);
        let est = alignment_rotation(&truth, &imu, &a, &mut rng).matrix() * c;
        let g = normal_gravity_mps2(lat, truth.geodetic.height_m);
        let f_body = c.transpose() * Vector3::new(0.0, 0.0, g);
        let seen = est * (f_body + imu.accel_error_body_mps2(&f_body));
        let bias = imu.accel_bias_body_mps2.norm();
        assert!(bias > 1e-5 && seen.x.hypot(seen.y) < 1e-3 * bias, "{seen} for a bias of {bias}");
        // Gyrocompassing: the measured Earth rate has no east part.
        let mut gyro_only = ImuErrorFigures::perfect();
        gyro_only.gyro_bias_radps = full.gyro_bias_radps;
        let imu = ImuErrors::draw(&gyro_only, 9);
        let est = alignment_rotation(&truth, &imu, &a, &mut rng).matrix() * c;
        let earth = Vector3::new(0.0, EARTH_RATE_RADPS * lat.cos(), EARTH_RATE_RADPS * lat.sin());
        let w_body = c.transpose() * earth;
        let seen = est * (w_body + imu.gyro_error_body_radps(&w_body));
        let drift = (c * imu.gyro_bias_body_radps).x;
        assert!(drift.abs() > 1e-10 && seen.x.abs() < 1e-3 * drift.abs(), "{} for an east drift of {drift}", seen.x);
    }

    #[test]
    fn the_baro_loop_poles_are_where_the_gains_put_them() {
        let l = BaroLoop::new(0.05, 0.7, 3);
        let g = 2.0 * normal_gravity_mps2(0.0, 0.0) / WGS84_A_M;
        // (s + ω)(s² + 2ζωs + ω²) = s³ + k₁s² + (k₂ − 2g/R)s + k₃ vanishes at s = −ω.
        let w = 0.05;
        let p = |x: f64| x.powi(3) + l.k1_per_s * x * x + (l.k2_per_s2 - g) * x + l.k3_per_s3;
        assert!(p(-w).abs() < 1e-15);
        let l2 = BaroLoop::new(0.05, 0.7, 2);
        assert_eq!(l2.k3_per_s3, 0.0);
        assert!((l2.k1_per_s - 0.07).abs() < 1e-15);
    }
}
