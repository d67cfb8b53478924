//! Strapdown mechanization of a recorded IMU: the navigation solution computed in the
//! post-processor from the body rates and specific forces (`/ins/imu`), so that the sensor
//! errors can be estimated instead of inherited from the INS's own solution.
//!
//! The navigator (Titterton & Weston 2004 ch. 3, Groves 2013 ch. 5, as KF-GINS does it):
//! geodetic latitude, longitude and ellipsoidal height, ENU velocity and the attitude
//! quaternion enu_from_body (FLU), advanced from stamp to stamp. The tape's IMU values are the
//! sensor means over the interval centred on each stamp, so the interval from t_k to t_k+1 is
//! the second half of sample k and the first half of sample k+1: their angle increments
//! α₁ = ω_k Δ/2, α₂ = ω_k+1 Δ/2 and velocity increments υ₁, υ₂ are composed with the coning
//! term ½ α₁×α₂ (φ = α₁ + α₂ + ½ α₁×α₂) and the rotation and sculling terms
//! (Δv_b = υ₁ + υ₂ + ½(α₁+α₂)×(υ₁+υ₂) + ½(α₁×υ₂ − α₂×υ₁)). The attitude turns by φ on the right
//! and by the local-level frame's rotation (Earth rate + transport rate, WGS-84 radii) on the
//! left; the velocity adds the increment at the interval's start attitude rotated half-way
//! with the frame, normal gravity and the Coriolis term; the position integrates the midpoint
//! velocity.
//!
//! The vertical channel of a free inertial navigator diverges (time constant √(R/2g) ≈ 9.5
//! min), so it is damped by a third-order loop against a height reference — the GNSS height of
//! the IMU point, interpolated between fixes — as an INS's baro loop damps it against the
//! barometer; the loop opens across a reference gap. The smoother reads the loop's
//! corrections back from the solution as known inputs (`smooth::inputs`), so it needs no
//! model of the loop. The sensor corrections ([`SensorCorrections`]) are applied to every
//! sample before it is integrated.
//!
//! Must not: read the truth, invert a matrix, or depend on the smoother (it stands below it).

use nalgebra::{UnitQuaternion, Vector3};

use crate::geo::{normal_gravity_mps2, radii_of_curvature_m, WGS84_A_M};
use crate::time::UtcNs;

use super::EARTH_RATE_RADPS;

/// One IMU sample: the sensor means over the interval centred on its stamp, body FLU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    pub t: UtcNs,
    /// Body rate w.r.t. inertial space, rad/s.
    pub gyro_flu_radps: [f64; 3],
    /// Specific force, m/s².
    pub accel_flu_mps2: [f64; 3],
}

/// The navigation solution at a stamp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavState {
    pub t: UtcNs,
    pub lat_rad: f64,
    pub lon_rad: f64,
    /// Ellipsoidal height, m.
    pub height_m: f64,
    pub vel_enu_mps: Vector3<f64>,
    pub enu_from_flu: UnitQuaternion<f64>,
}

/// What is known of the sensors' errors (each *measured minus true*), removed from every
/// sample: ω = (ω̃ − b_g) with the z rate divided by (1 + s_gz); f = f̃ − b_a − s_a∘f̃ − m·f̃_z
/// − τ·(ω̃ × f̃) (m: the x and y accelerometers' misalignment towards z; τ: the frame skew of the
/// specific force, `smooth::model::Layout`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorCorrections {
    pub gyro_bias_flu_radps: [f64; 3],
    pub gyro_scale_z: f64,
    pub accel_bias_flu_mps2: [f64; 3],
    pub accel_scale_flu: [f64; 3],
    pub accel_misalignment_xz_yz_rad: [f64; 2],
    pub frame_skew_s: f64,
}

impl SensorCorrections {
    /// The sample with the known errors removed.
    pub fn apply(&self, s: &ImuSample) -> ImuSample {
        let g = s.gyro_flu_radps;
        let a = s.accel_flu_mps2;
        let gyro = [
            g[0] - self.gyro_bias_flu_radps[0],
            g[1] - self.gyro_bias_flu_radps[1],
            (g[2] - self.gyro_bias_flu_radps[2]) / (1.0 + self.gyro_scale_z),
        ];
        let m = self.accel_misalignment_xz_yz_rad;
        let skew = Vector3::from(g).cross(&Vector3::from(a)) * self.frame_skew_s;
        let accel = [
            a[0] - self.accel_bias_flu_mps2[0] - self.accel_scale_flu[0] * a[0] - m[0] * a[2] - skew.x,
            a[1] - self.accel_bias_flu_mps2[1] - self.accel_scale_flu[1] * a[1] - m[1] * a[2] - skew.y,
            a[2] - self.accel_bias_flu_mps2[2] - self.accel_scale_flu[2] * a[2] - skew.z,
        ];
        ImuSample { t: s.t, gyro_flu_radps: gyro, accel_flu_mps2: accel }
    }
}

/// The height reference of the vertical loop: (stamp, ellipsoidal height of the IMU point, m),
/// in time order; the loop opens where neighbours are more than `max_gap_s` apart.
#[derive(Debug, Clone, Default)]
pub struct HeightReference {
    pub points: Vec<(UtcNs, f64)>,
    pub max_gap_s: f64,
}

impl HeightReference {
    /// The reference at `t`, linearly interpolated; `None` outside or across a gap.
    fn at(&self, t: UtcNs) -> Option<f64> {
        let i = self.points.partition_point(|p| p.0 <= t);
        if i == 0 || i == self.points.len() {
            return None;
        }
        let ((t0, h0), (t1, h1)) = (self.points[i - 1], self.points[i]);
        let span = t1.seconds_since(t0);
        if span > self.max_gap_s || span <= 0.0 {
            return None;
        }
        Some(h0 + (h1 - h0) * t.seconds_since(t0) / span)
    }
}

/// Gains of the third-order vertical loop on δh = h − h_ref (ḣ −= k₁δh, v̇_U −= k₂δh + c,
/// ċ = k₃δh): the three poles at −ω, the 2g/R of the free channel cancelled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VerticalLoop {
    pub k1_per_s: f64,
    pub k2_per_s2: f64,
    pub k3_per_s3: f64,
}

impl VerticalLoop {
    /// Triple pole at −`omega_radps` (0.02: a 50-s time constant, which averages the GNSS
    /// height's white noise over a minute and still holds the channel).
    pub fn new(omega_radps: f64) -> VerticalLoop {
        let w = omega_radps;
        VerticalLoop { k1_per_s: 3.0 * w, k2_per_s2: 3.0 * w * w + 2.0 * 9.80665 / WGS84_A_M, k3_per_s3: w * w * w }
    }
}

/// Meridian and prime-vertical radii of curvature plus height, m.
fn radii_m(lat_rad: f64, height_m: f64) -> (f64, f64) {
    radii_of_curvature_m(lat_rad).north_east_m(height_m)
}

/// Mechanizes `samples` (already corrected) from `start` (at the first sample's stamp): one
/// state per sample.
pub fn mechanize(
    samples: &[ImuSample],
    start: &NavState,
    reference: &HeightReference,
    vertical: VerticalLoop,
) -> Vec<NavState> {
    let mut out = Vec::with_capacity(samples.len());
    let mut s = *start;
    s.t = samples.first().map_or(start.t, |x| x.t);
    out.push(s);
    let mut previous_vel = s.vel_enu_mps;
    let mut accel_correction_up = 0.0;
    for w in samples.windows(2) {
        let dt = w[1].t.seconds_since(w[0].t);
        let (a1, a2) =
            (Vector3::from(w[0].gyro_flu_radps) * (0.5 * dt), Vector3::from(w[1].gyro_flu_radps) * (0.5 * dt));
        let (u1, u2) =
            (Vector3::from(w[0].accel_flu_mps2) * (0.5 * dt), Vector3::from(w[1].accel_flu_mps2) * (0.5 * dt));
        let phi = a1 + a2 + a1.cross(&a2) * 0.5;
        let dv_body = u1 + u2 + (a1 + a2).cross(&(u1 + u2)) * 0.5 + (a1.cross(&u2) - a2.cross(&u1)) * 0.5;

        // Midpoint latitude, height and velocity, extrapolated from the last step.
        let v_pred = s.vel_enu_mps * 1.5 - previous_vel * 0.5;
        let (rn0, _) = radii_m(s.lat_rad, s.height_m);
        let lat_pred = s.lat_rad + 0.5 * dt * v_pred.y / rn0;
        let h_pred = s.height_m + 0.5 * dt * v_pred.z;
        let (rn, re) = radii_m(lat_pred, h_pred);
        let (sl, cl) = lat_pred.sin_cos();
        let earth = Vector3::new(0.0, EARTH_RATE_RADPS * cl, EARTH_RATE_RADPS * sl);
        let transport = Vector3::new(-v_pred.y / rn, v_pred.x / re, v_pred.x * sl / (cl * re));
        let frame = earth + transport;

        let frame_turn = UnitQuaternion::from_scaled_axis(frame * -dt);
        let frame_half = UnitQuaternion::from_scaled_axis(frame * (-0.5 * dt));
        let mut q = frame_turn * s.enu_from_flu * UnitQuaternion::from_scaled_axis(phi);
        q.renormalize_fast();

        let dh = reference.at(s.t).map(|h_ref| s.height_m - h_ref);
        let mut dv = (frame_half * s.enu_from_flu) * dv_body - (earth * 2.0 + transport).cross(&v_pred) * dt;
        dv.z -= normal_gravity_mps2(lat_pred, h_pred) * dt;
        if let Some(dh) = dh {
            dv.z -= (vertical.k2_per_s2 * dh + accel_correction_up) * dt;
            accel_correction_up += vertical.k3_per_s3 * dh * dt;
        }
        let vel = s.vel_enu_mps + dv;

        let v_mid = (s.vel_enu_mps + vel) * 0.5;
        let climb = v_mid.z - dh.map_or(0.0, |dh| vertical.k1_per_s * dh);
        let height_m = s.height_m + climb * dt;
        let lat_mid = s.lat_rad + 0.5 * dt * v_mid.y / rn0;
        let (rn, re) = radii_m(lat_mid, 0.5 * (s.height_m + height_m));
        let lat_rad = s.lat_rad + dt * v_mid.y / rn;
        let lon_rad = s.lon_rad + dt * v_mid.x / (re * lat_mid.cos());

        previous_vel = s.vel_enu_mps;
        s = NavState { t: w[1].t, lat_rad, lon_rad, height_m, vel_enu_mps: vel, enu_from_flu: q };
        out.push(s);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An IMU at rest on the Earth, level and facing north: gravity up, Earth rate in the body.
    fn at_rest(lat_rad: f64, seconds: f64) -> (Vec<ImuSample>, NavState) {
        let g = normal_gravity_mps2(lat_rad, 100.0);
        let n = (seconds * 50.0) as usize;
        // Body FLU facing north: x = north, y = west, z = up.
        let omega_body = [EARTH_RATE_RADPS * lat_rad.cos(), 0.0, EARTH_RATE_RADPS * lat_rad.sin()];
        let samples = (0..n)
            .map(|k| ImuSample {
                t: UtcNs(k as i64 * 20_000_000),
                gyro_flu_radps: omega_body,
                accel_flu_mps2: [0.0, 0.0, g],
            })
            .collect();
        let facing_north = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
        let start = NavState {
            t: UtcNs(0),
            lat_rad,
            lon_rad: 0.3,
            height_m: 100.0,
            vel_enu_mps: Vector3::zeros(),
            enu_from_flu: facing_north,
        };
        (samples, start)
    }

    #[test]
    fn an_imu_at_rest_stays_where_it_is() {
        let lat = 35f64.to_radians();
        let (samples, start) = at_rest(lat, 600.0);
        let reference =
            HeightReference { points: vec![(UtcNs(0), 100.0), (UtcNs(601_000_000_000), 100.0)], max_gap_s: 1e9 };
        let out = mechanize(&samples, &start, &reference, VerticalLoop::new(0.02));
        let last = out.last().unwrap();
        let (rn, re) = radii_m(lat, 100.0);
        let north_m = (last.lat_rad - lat) * rn;
        let east_m = (last.lon_rad - 0.3) * re * lat.cos();
        assert!(north_m.abs() < 0.05 && east_m.abs() < 0.05, "drifted {east_m} m east, {north_m} m north");
        assert!((last.height_m - 100.0).abs() < 0.01, "height {}", last.height_m);
        assert!(last.vel_enu_mps.norm() < 1e-3, "velocity {}", last.vel_enu_mps);
        let turned = (last.enu_from_flu.inverse() * start.enu_from_flu).angle();
        assert!(turned < 1e-7, "attitude turned by {turned} rad");
    }

    #[test]
    fn a_gyro_bias_tilts_and_a_corrected_one_does_not() {
        let lat = 35f64.to_radians();
        let (mut samples, start) = at_rest(lat, 120.0);
        for s in &mut samples {
            s.gyro_flu_radps[0] += 1e-5;
        }
        let reference = HeightReference::default();
        let biased = mechanize(&samples, &start, &reference, VerticalLoop::new(0.02));
        let correction = SensorCorrections { gyro_bias_flu_radps: [1e-5, 0.0, 0.0], ..Default::default() };
        let corrected: Vec<ImuSample> = samples.iter().map(|s| correction.apply(s)).collect();
        let fixed = mechanize(&corrected, &start, &reference, VerticalLoop::new(0.02));
        let (vb, vf) = (biased.last().unwrap().vel_enu_mps, fixed.last().unwrap().vel_enu_mps);
        // 1e-5 rad/s for 120 s tilts by 1.2 mrad: the velocity error grows to ≈ ½·g·1.2e-3·120.
        assert!(vb.xy().norm() > 0.3, "the bias shows: {vb}");
        assert!(vf.xy().norm() < 1e-3, "the correction removes it: {vf}");
    }
}
