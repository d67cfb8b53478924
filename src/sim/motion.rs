//! The true aircraft state at any instant: the ground track of `path.rs` plus the gusts'
//! displacement, at the planned ellipsoidal height, with an attitude that follows from the
//! motion — and the IMU's true outputs, consistent with it.
//!
//! Models (docs/simulator.md): wind = mean + gusts, each axis a sum of sinusoids with seeded
//! log-uniform periods and phases (σ per axis); the aircraft follows a fraction of each gust's
//! velocity, high-passed by the autopilot (ω²/(ω² + ω_c²)), which gives the track its wander.
//! Attitude is coordinated flight: body x along the air-relative velocity (so wind makes the
//! aircraft crab, vertical gusts pitch it) raised by the angle of attack, body z along the
//! specific force's part normal to it (so lateral acceleration rolls it). Specific force is
//! f = a + 2Ω×v − g (normal gravity); body rates are the rotation of the body relative to
//! inertial space over the output interval. Must not: add sensor errors (`ins_error.rs`).

use nalgebra::{Matrix3, Vector3};

use super::path::FlightPath;
use super::scenario::{Manoeuvre, WindSection};
use super::{domain, substream};
use crate::geo::frames::{ecef_from_enu, normal_gravity_mps2, radii_of_curvature_powf_m};
use crate::geo::{Enu, Geodetic, LocalFrame};
use crate::ins::EARTH_RATE_RADPS;
use rand::Rng;

/// One sinusoidal gust component: amplitude (m/s), angular frequency (rad/s), phase (rad).
#[derive(Debug, Clone, Copy)]
struct Component {
    amplitude_mps: f64,
    omega_radps: f64,
    phase_rad: f64,
    /// Fraction of the gust velocity the track follows at this frequency.
    response: f64,
}

/// Gusts on the three ENU axes.
#[derive(Debug, Clone)]
pub struct Gusts {
    axes: [Vec<Component>; 3],
}

/// Gust velocity and the aircraft's displacement response with two derivatives, ENU.
#[derive(Debug, Clone, Copy, Default)]
pub struct GustSample {
    pub wind_mps: [f64; 3],
    pub displacement_m: [f64; 3],
    pub displacement_rate_mps: [f64; 3],
    pub displacement_accel_mps2: [f64; 3],
}

impl Gusts {
    /// Seeded gusts of the `[wind]` section.
    pub fn new(w: &WindSection, seed: u64) -> Gusts {
        let mut rng = substream(seed, domain::GUSTS, 0);
        let (lo, hi) = (
            (2.0 * std::f64::consts::PI / w.gust_period_max_s).ln(),
            (2.0 * std::f64::consts::PI / w.gust_period_min_s).ln(),
        );
        let mut axis = |sigma: f64| -> Vec<Component> {
            let amplitude_mps = sigma * (2.0 / w.gust_components as f64).sqrt();
            (0..w.gust_components)
                .map(|_| {
                    let omega_radps = (lo + (hi - lo) * rng.random::<f64>()).exp();
                    let phase_rad = 2.0 * std::f64::consts::PI * rng.random::<f64>();
                    let o2 = omega_radps * omega_radps;
                    let response = w.gust_response * o2 / (o2 + w.autopilot_radps * w.autopilot_radps);
                    Component { amplitude_mps, omega_radps, phase_rad, response }
                })
                .collect()
        };
        let e = axis(w.gust_sigma_mps);
        let n = axis(w.gust_sigma_mps);
        let u = axis(w.gust_vertical_sigma_mps);
        Gusts { axes: [e, n, u] }
    }

    /// The gusts at `t_s`.
    pub fn at(&self, t_s: f64) -> GustSample {
        let mut g = GustSample::default();
        for (i, comps) in self.axes.iter().enumerate() {
            for c in comps {
                let (s, co) = (c.omega_radps * t_s + c.phase_rad).sin_cos();
                let a = c.amplitude_mps;
                g.wind_mps[i] += a * s;
                let k = a * c.response;
                g.displacement_m[i] -= k * co / c.omega_radps;
                g.displacement_rate_mps[i] += k * s;
                g.displacement_accel_mps2[i] += k * c.omega_radps * co;
            }
        }
        g
    }
}

/// The true state of the aircraft (IMU reference point) at one instant.
#[derive(Debug, Clone, Copy)]
pub struct TruthState {
    /// Seconds from the start of the flight.
    pub t_s: f64,
    pub segment: usize,
    /// Position in the plan's tangent frame (ENU about the patch centre), m.
    pub position_tan_m: Vector3<f64>,
    pub geodetic: Geodetic,
    /// Velocity and acceleration relative to the Earth, local-level ENU at the aircraft.
    pub velocity_enu_mps: Vector3<f64>,
    pub acceleration_enu_mps2: Vector3<f64>,
    /// Specific force, local-level ENU, m/s².
    pub specific_force_enu_mps2: Vector3<f64>,
    /// Body FLU → local-level ENU.
    pub enu_from_body: Matrix3<f64>,
    /// Local-level ENU → ECEF at the aircraft, and the tangent frame's ENU → local ENU.
    pub ecef_from_enu: Matrix3<f64>,
    pub enu_from_tan: Matrix3<f64>,
    pub wind_enu_mps: Vector3<f64>,
}

impl TruthState {
    /// Body FLU → the plan's tangent frame (for ray casting).
    pub fn tan_from_body(&self) -> Matrix3<f64> {
        self.enu_from_tan.transpose() * self.enu_from_body
    }
}

/// The truth model: path, gusts, flying height and the fixed frames.
#[derive(Debug, Clone)]
pub struct Motion {
    pub path: FlightPath,
    pub gusts: Gusts,
    pub frame: LocalFrame,
    /// Flying height above the tangent frame's origin (terrain), m.
    flying_up_m: f64,
    /// Radii of curvature (prime vertical, meridian) of the flying height's surface, m.
    radius_east_m: f64,
    radius_north_m: f64,
    wind_mean_enu_mps: Vector3<f64>,
    angle_of_attack_rad: f64,
    ecef_from_tan: Matrix3<f64>,
    /// Attitude manoeuvres on top of coordinated flight (`[flight] manoeuvres`).
    manoeuvres: Vec<Manoeuvre>,
}

/// The disturbance of the manoeuvres active at `t_s`: body-after-disturbance → body FLU, or
/// `None` when none is active.
fn manoeuvre_rotation(manoeuvres: &[Manoeuvre], t_s: f64) -> Option<Matrix3<f64>> {
    let mut total: Option<Matrix3<f64>> = None;
    for m in manoeuvres {
        let u = (t_s - m.t_s) / m.duration_s;
        if !(0.0..=1.0).contains(&u) {
            continue;
        }
        let bump = 64.0 * (u * (1.0 - u)).powi(3);
        // Aircraft convention (FRD) mapped to FLU: roll about +x, pitch nose up = −y_FLU,
        // yaw nose right = −z_FLU.
        let roll = nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), bump * m.roll_deg.to_radians());
        let pitch = nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), -bump * m.pitch_deg.to_radians());
        let yaw = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), -bump * m.yaw_deg.to_radians());
        let body_from_disturbed = (yaw * pitch * roll).into_inner();
        total = Some(total.map_or(body_from_disturbed, |r| r * body_from_disturbed));
    }
    total
}

impl Motion {
    /// The truth model for a path flown at `altitude_m` (ellipsoidal) over `frame`.
    pub fn new(
        path: FlightPath,
        gusts: Gusts,
        frame: LocalFrame,
        altitude_m: f64,
        w: &WindSection,
        aoa_deg: f64,
        manoeuvres: &[Manoeuvre],
    ) -> Motion {
        let lat0 = frame.origin.lat_deg.to_radians();
        let radii = radii_of_curvature_powf_m(lat0);
        let (s, c) = w.from_deg.to_radians().sin_cos();
        Motion {
            path,
            gusts,
            frame,
            flying_up_m: altitude_m - frame.origin.height_m,
            radius_east_m: radii.prime_vertical_m + altitude_m,
            radius_north_m: radii.meridian_m + altitude_m,
            wind_mean_enu_mps: Vector3::new(-w.speed_mps * s, -w.speed_mps * c, 0.0),
            angle_of_attack_rad: aoa_deg.to_radians(),
            ecef_from_tan: ecef_from_enu(lat0, frame.origin.lon_deg.to_radians()),
            manoeuvres: manoeuvres.to_vec(),
        }
    }

    /// The true state at `t_s` from the start of the flight.
    pub fn state(&self, t_s: f64) -> TruthState {
        let k = self.path.at(t_s);
        let g = self.gusts.at(t_s);
        let e = k.position_m[0] + g.displacement_m[0];
        let n = k.position_m[1] + g.displacement_m[1];
        let ve = k.velocity_mps[0] + g.displacement_rate_mps[0];
        let vn = k.velocity_mps[1] + g.displacement_rate_mps[1];
        let ae = k.acceleration_mps2[0] + g.displacement_accel_mps2[0];
        let an = k.acceleration_mps2[1] + g.displacement_accel_mps2[1];
        let (re, rn) = (self.radius_east_m, self.radius_north_m);
        // The surface of constant ellipsoidal height, seen from the tangent plane.
        let u = self.flying_up_m + g.displacement_m[2] - e * e / (2.0 * re) - n * n / (2.0 * rn);
        let vu = g.displacement_rate_mps[2] - e * ve / re - n * vn / rn;
        let au = g.displacement_accel_mps2[2] - (ve * ve + e * ae) / re - (vn * vn + n * an) / rn;
        let geodetic = self.frame.geodetic_from_enu(&Enu::new(e, n, u));
        let (lat, lon) = (geodetic.lat_deg.to_radians(), geodetic.lon_deg.to_radians());
        let ecef_from_local = ecef_from_enu(lat, lon);
        let enu_from_tan = ecef_from_local.transpose() * self.ecef_from_tan;
        let v = enu_from_tan * Vector3::new(ve, vn, vu);
        let a = enu_from_tan * Vector3::new(ae, an, au);
        let earth_rate = Vector3::new(0.0, EARTH_RATE_RADPS * lat.cos(), EARTH_RATE_RADPS * lat.sin());
        let gravity = Vector3::new(0.0, 0.0, -normal_gravity_mps2(lat, geodetic.height_m));
        let f = a + 2.0 * earth_rate.cross(&v) - gravity;
        let wind = self.wind_mean_enu_mps + Vector3::from(g.wind_mps);
        let air = v - wind;
        let x0 = air.normalize();
        let z0 = (f - x0 * f.dot(&x0)).normalize();
        let y0 = z0.cross(&x0);
        let (sa, ca) = self.angle_of_attack_rad.sin_cos();
        let xb = x0 * ca + z0 * sa;
        let zb = z0 * ca - x0 * sa;
        let mut enu_from_body = Matrix3::from_columns(&[xb, y0, zb]);
        if let Some(body_from_disturbed) = manoeuvre_rotation(&self.manoeuvres, t_s) {
            enu_from_body *= body_from_disturbed;
        }
        TruthState {
            t_s,
            segment: k.segment,
            position_tan_m: Vector3::new(e, n, u),
            geodetic,
            velocity_enu_mps: v,
            acceleration_enu_mps2: a,
            specific_force_enu_mps2: f,
            enu_from_body,
            ecef_from_enu: ecef_from_local,
            enu_from_tan,
            wind_enu_mps: wind,
        }
    }
}

/// Rotation vector of a rotation matrix close to the identity (|angle| < π/2), rad — from its
/// skew part, which keeps full precision for the tiny rotations of one output interval.
pub fn small_rotation_vector(r: &Matrix3<f64>) -> Vector3<f64> {
    let v = Vector3::new(r[(2, 1)] - r[(1, 2)], r[(0, 2)] - r[(2, 0)], r[(1, 0)] - r[(0, 1)]) * 0.5;
    let s = v.norm();
    if s < 1e-300 {
        v
    } else {
        v * (s.min(1.0).asin() / s)
    }
}

/// The IMU's true outputs over `[before, after]` (centred on `mid`): mean body rate w.r.t.
/// inertial space (rad/s) and mean specific force (m/s², Simpson's rule), body FLU.
pub fn imu_means(before: &TruthState, mid: &TruthState, after: &TruthState) -> (Vector3<f64>, Vector3<f64>) {
    let dt = after.t_s - before.t_s;
    let (s, c) = (EARTH_RATE_RADPS * dt).sin_cos();
    // Earth's rotation over the interval, ECEF(after) → ECEF(before) seen from inertial space.
    let earth = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
    let inertial_before_from_body_after = earth * after.ecef_from_enu * after.enu_from_body;
    let increment = (before.ecef_from_enu * before.enu_from_body).transpose() * inertial_before_from_body_after;
    let rate = small_rotation_vector(&increment) / dt;
    let fb = |st: &TruthState| st.enu_from_body.transpose() * st.specific_force_enu_mps2;
    let force = (fb(before) + fb(mid) * 4.0 + fb(after)) / 6.0;
    (rate, force)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geo::frames::euler_deg_of_enu_from_flu;
    use crate::sim::run::motion;
    use crate::sim::Scenario;

    fn sample_motion() -> Motion {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/sim-sample.toml");
        motion(&Scenario::load(&path).unwrap(), 1).unwrap()
    }

    #[test]
    fn acceleration_is_the_derivative_of_velocity_and_flight_is_coordinated() {
        let m = sample_motion();
        // On row 0 (30 s), in the turn's reversal (120 s) and on row 1 (240 s).
        for t in [30.0, 120.0, 240.0] {
            let h = 1e-3;
            let (a, b, c) = (m.state(t - h), m.state(t), m.state(t + h));
            let v_tan = |s: &TruthState| s.enu_from_tan.transpose() * s.velocity_enu_mps;
            let numeric = (v_tan(&c) - v_tan(&a)) / (2.0 * h);
            let analytic = b.enu_from_tan.transpose() * b.acceleration_enu_mps2;
            assert!((numeric - analytic).norm() < 1e-5, "t {t}: {numeric} vs {analytic}");
            let f_body = b.enu_from_body.transpose() * b.specific_force_enu_mps2;
            assert!(f_body.y.abs() < 1e-9, "sideslip force {}", f_body.y);
            // Body rates from the attitude change agree with the mean over a short interval.
            let (rate, _) = imu_means(&a, &b, &c);
            let (rate_wide, _) = imu_means(&m.state(t - 0.01), &b, &m.state(t + 0.01));
            assert!((rate - rate_wide).norm() < 1e-5, "{rate} vs {rate_wide}");
        }
        // In the reversal the aircraft banks up to the limit; on the rows it stays near level.
        let (roll_turn, _, _) = euler_deg_of_enu_from_flu(&m.state(120.0).enu_from_body);
        let (roll_row, _, _) = euler_deg_of_enu_from_flu(&m.state(30.0).enu_from_body);
        assert!(roll_turn.abs() > 15.0 && roll_turn.abs() < 27.0 && roll_row.abs() < 5.0, "{roll_turn} {roll_row}");
    }

    #[test]
    fn a_manoeuvre_turns_the_body_by_its_peak_at_mid_window_and_not_outside() {
        let base = sample_motion();
        let m = Manoeuvre { t_s: 30.0, duration_s: 2.0, roll_deg: 10.0, pitch_deg: 6.0, yaw_deg: 8.0 };
        let mut turned = base.clone();
        turned.manoeuvres = vec![m];
        for t in [29.9, 32.1] {
            assert_eq!(base.state(t).enu_from_body, turned.state(t).enu_from_body, "t {t}");
        }
        let (r0, p0, h0) = euler_deg_of_enu_from_flu(&base.state(31.0).enu_from_body);
        let (r1, p1, h1) = euler_deg_of_enu_from_flu(&turned.state(31.0).enu_from_body);
        // Near-level flight: the Euler angles move by about the peaks (cross-coupling ≲ 1°).
        assert!((r1 - r0 - 10.0).abs() < 1.0 && (p1 - p0 - 6.0).abs() < 1.0 && (h1 - h0 - 8.0).abs() < 1.0);
        // Smooth in: at the window's start the body rate is (nearly) the coordinated one.
        let rate = |mo: &Motion, t: f64| imu_means(&mo.state(t - 0.01), &mo.state(t), &mo.state(t + 0.01)).0;
        assert!((rate(&base, 30.0) - rate(&turned, 30.0)).norm() < 1e-3);
        assert!((rate(&base, 30.5) - rate(&turned, 30.5)).norm() > 0.05);
    }
}
