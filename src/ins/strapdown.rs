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
//! Any rate: [`mechanize`] steps from stamp to stamp of one record (`/ins/imu`, or the raw
//! topic `/ins/imu_raw` at 100–2000 Hz), each mean held over its sample's interval (from the
//! midpoint to the stamp before to the midpoint to the stamp after — the centred-means
//! assumption, exact for a uniform rate); [`mechanize_at`] does the same from a start between
//! two stamps and returns the states at the stamps of a slower record (each a branch off the
//! chain over the part of a step up to it), and [`interval_means`] the means over that
//! record's intervals. The coning drift from means at step h is ½Ωs²(1 − sin Ωh/(Ωh)) per
//! second for a cone of half-angle asin s at Ω rad/s (tests): it falls as h².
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

/// The angle and velocity increments of one piece of an interval over which the sensor
/// means are constant, rad and m/s, body FLU.
type Piece = (Vector3<f64>, Vector3<f64>);

/// The navigator's state between steps: the solution, the velocity one step back (for the
/// midpoint extrapolation) and the vertical loop's integrator.
#[derive(Clone)]
struct Navigator<'r> {
    s: NavState,
    previous_vel: Vector3<f64>,
    accel_correction_up: f64,
    reference: &'r HeightReference,
    vertical: VerticalLoop,
}

impl<'r> Navigator<'r> {
    fn new(start: NavState, reference: &'r HeightReference, vertical: VerticalLoop) -> Self {
        Navigator { s: start, previous_vel: start.vel_enu_mps, accel_correction_up: 0.0, reference, vertical }
    }

    /// Advances to `t1` over an interval made of two pieces of constant rate and specific force,
    /// in time order (the two-sample coning and sculling terms of the module doc, exact for
    /// constant pieces of any lengths).
    fn step(&mut self, t1: UtcNs, [(a1, u1), (a2, u2)]: [Piece; 2]) {
        let s = self.s;
        let vertical = self.vertical;
        let dt = t1.seconds_since(s.t);
        let phi = a1 + a2 + a1.cross(&a2) * 0.5;
        let dv_body = u1 + u2 + (a1 + a2).cross(&(u1 + u2)) * 0.5 + (a1.cross(&u2) - a2.cross(&u1)) * 0.5;

        // Midpoint latitude, height and velocity, extrapolated from the last step.
        let v_pred = s.vel_enu_mps * 1.5 - self.previous_vel * 0.5;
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

        let dh = self.reference.at(s.t).map(|h_ref| s.height_m - h_ref);
        let mut dv = (frame_half * s.enu_from_flu) * dv_body - (earth * 2.0 + transport).cross(&v_pred) * dt;
        dv.z -= normal_gravity_mps2(lat_pred, h_pred) * dt;
        if let Some(dh) = dh {
            dv.z -= (vertical.k2_per_s2 * dh + self.accel_correction_up) * dt;
            self.accel_correction_up += vertical.k3_per_s3 * dh * dt;
        }
        let vel = s.vel_enu_mps + dv;

        let v_mid = (s.vel_enu_mps + vel) * 0.5;
        let climb = v_mid.z - dh.map_or(0.0, |dh| vertical.k1_per_s * dh);
        let height_m = s.height_m + climb * dt;
        let lat_mid = s.lat_rad + 0.5 * dt * v_mid.y / rn0;
        let (rn, re) = radii_m(lat_mid, 0.5 * (s.height_m + height_m));
        let lat_rad = s.lat_rad + dt * v_mid.y / rn;
        let lon_rad = s.lon_rad + dt * v_mid.x / (re * lat_mid.cos());

        self.previous_vel = s.vel_enu_mps;
        self.s = NavState { t: t1, lat_rad, lon_rad, height_m, vel_enu_mps: vel, enu_from_flu: q };
    }

    /// The state at `t1` a step would reach, the navigator left where it is.
    fn peek(&self, t1: UtcNs, pieces: [Piece; 2]) -> NavState {
        let mut branch = self.clone();
        branch.step(t1, pieces);
        branch.s
    }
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
    let mut nav = Navigator::new(s, reference, vertical);
    for w in samples.windows(2) {
        let dt = w[1].t.seconds_since(w[0].t);
        let (a1, a2) =
            (Vector3::from(w[0].gyro_flu_radps) * (0.5 * dt), Vector3::from(w[1].gyro_flu_radps) * (0.5 * dt));
        let (u1, u2) =
            (Vector3::from(w[0].accel_flu_mps2) * (0.5 * dt), Vector3::from(w[1].accel_flu_mps2) * (0.5 * dt));
        nav.step(w[1].t, [(a1, u1), (a2, u2)]);
        out.push(nav.s);
    }
    out
}

/// Where the interval of sample `j` of `samples` ends: the midpoint to the next stamp (half
/// the step before it after the last sample).
fn interval_end(samples: &[ImuSample], j: usize) -> UtcNs {
    let t = samples[j].t.0;
    match (samples.get(j + 1), j.checked_sub(1).map(|i| samples[i].t.0)) {
        (Some(next), _) => UtcNs(t + (next.t.0 - t) / 2),
        (None, Some(before)) => UtcNs(t + (t - before) / 2),
        (None, None) => UtcNs(t),
    }
}

/// Where the interval of sample `j` begins (the end of the one before, or half the next step
/// before the first).
fn interval_start(samples: &[ImuSample], j: usize) -> UtcNs {
    match j.checked_sub(1) {
        Some(i) => interval_end(samples, i),
        None => {
            let t = samples[0].t.0;
            UtcNs(t - samples.get(1).map_or(0, |next| (next.t.0 - t) / 2))
        }
    }
}

/// The increments over [`ta`, `tb`] (within the stamps of samples `j` − 1 and `j`, or before
/// the first or after the last) of the corrected samples, each constant over its interval.
fn pieces(samples: &[ImuSample], corrections: &SensorCorrections, j: usize, ta: UtcNs, tb: UtcNs) -> [Piece; 2] {
    let piece = |k: usize, from: UtcNs, to: UtcNs| -> Piece {
        let d = to.seconds_since(from).max(0.0);
        let m = corrections.apply(&samples[k]);
        (Vector3::from(m.gyro_flu_radps) * d, Vector3::from(m.accel_flu_mps2) * d)
    };
    let zero = (Vector3::zeros(), Vector3::zeros());
    match (j.checked_sub(1), j < samples.len()) {
        (Some(a), true) => {
            let m = interval_end(samples, a);
            [piece(a, ta, tb.min(m)), piece(j, ta.max(m), tb)]
        }
        (None, true) => [piece(j, ta, tb), zero],
        (Some(a), false) => [piece(a, ta, tb), zero],
        (None, false) => [zero, zero],
    }
}

/// Mechanizes `samples` — the sensor means over each sample's interval centred on its stamp,
/// at any rate; each mean held over the interval from the midpoint to the stamp before to the
/// midpoint to the stamp after — with `corrections` applied to each, from `start` (at
/// `start.t`, anywhere within the samples' intervals), and returns the states at `stamps`
/// (ascending, none before `start.t`). The navigator steps from stamp to stamp of the samples
/// as [`mechanize`] does (a step from the start to the first stamp after it covers part of an
/// interval); a state at an output stamp between two sample stamps is a branch off the chain
/// over the part of the step up to it, so the chain is the same whichever stamps are asked
/// for. The corrected samples are not held: memory is the output.
pub fn mechanize_at(
    samples: &[ImuSample],
    corrections: &SensorCorrections,
    start: &NavState,
    reference: &HeightReference,
    vertical: VerticalLoop,
    stamps: &[UtcNs],
) -> Vec<NavState> {
    let mut out = Vec::with_capacity(stamps.len());
    let mut nav = Navigator::new(*start, reference, vertical);
    // samples[j − 1].t ≤ nav.s.t < samples[j].t
    let mut j = samples.partition_point(|x| x.t <= start.t);
    let mut next = stamps.iter().copied().peekable();
    loop {
        let end = samples.get(j).map_or(UtcNs(i64::MAX), |x| x.t);
        while let Some(t) = next.next_if(|t| *t <= end) {
            out.push(nav.peek(t, pieces(samples, corrections, j, nav.s.t, t)));
        }
        if j == samples.len() || next.peek().is_none() {
            return out;
        }
        nav.step(end, pieces(samples, corrections, j, nav.s.t, end));
        j += 1;
    }
}

/// The means of `samples` over the intervals of `width_s` centred on each of `stamps`
/// (ascending): each sample's mean weighted by the overlap of its interval (as in
/// [`mechanize_at`]) with the interval asked for; `None` where no sample's interval overlaps.
/// What an IMU of the stamps' rate would have recorded, at half the cost of a second pass.
pub fn interval_means(samples: &[ImuSample], stamps: &[UtcNs], width_s: f64) -> Vec<Option<ImuSample>> {
    let half_ns = (0.5 * width_s * 1e9).round() as i64;
    let mut first = 0;
    stamps
        .iter()
        .map(|&t| {
            let (from, to) = (UtcNs(t.0 - half_ns), UtcNs(t.0 + half_ns));
            while first < samples.len() && interval_end(samples, first) <= from {
                first += 1;
            }
            let (mut w_sum, mut gyro, mut accel) = (0.0, Vector3::zeros(), Vector3::zeros());
            let mut k = first;
            while k < samples.len() && interval_start(samples, k) < to {
                let w = to.min(interval_end(samples, k)).seconds_since(from.max(interval_start(samples, k)));
                if w > 0.0 {
                    w_sum += w;
                    gyro += Vector3::from(samples[k].gyro_flu_radps) * w;
                    accel += Vector3::from(samples[k].accel_flu_mps2) * w;
                }
                k += 1;
            }
            (w_sum > 0.0).then(|| {
                let (g, a) = (gyro / w_sum, accel / w_sum);
                ImuSample { t, gyro_flu_radps: [g.x, g.y, g.z], accel_flu_mps2: [a.x, a.y, a.z] }
            })
        })
        .collect()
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

    /// Classic coning at latitude `lat_rad`, at rest: the body FLU's z axis cones about the
    /// Earth's rotation axis with half-angle θ at Ω rad/s. In the reference frame R (its z
    /// axis along the Earth rate, R = C0ᵀ·ENU with C0 = Rx(−(π/2 − L))), the attitude is
    /// C(t) = Rz(Ωt)·Rx(θ)·Rz(−Ωt) and enu_from_flu = C0·C(t) exactly: the body rate w.r.t.
    /// inertial space is the coning rate Ω·Rz(Ωt)(Bᵀe_z − e_z) plus the Earth rate C(t)ᵀ·Ω_e e_z
    /// = Ω_e·Rz(Ωt)(0, sin θ, cos θ), so Ċ_nb = C_nb[ω_cone×] (the Earth rate in the body and
    /// the frame's rotation cancel). Both rates have closed-form integrals, so each sample's
    /// gyro mean (increment / Δt) is exact; the specific force (gravity, at rest) is Gauss–
    /// Legendre-integrated to 1e-15.
    struct Coning {
        lat_rad: f64,
        omega_radps: f64,
        half_angle_rad: f64,
    }

    impl Coning {
        fn c0(&self) -> nalgebra::Rotation3<f64> {
            nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), -(std::f64::consts::FRAC_PI_2 - self.lat_rad))
        }

        fn enu_from_flu(&self, t_s: f64) -> nalgebra::Rotation3<f64> {
            let z = |a: f64| nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), a);
            let b = nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), self.half_angle_rad);
            self.c0() * z(self.omega_radps * t_s) * b * z(-self.omega_radps * t_s)
        }

        /// The body rate's integral over [a, b], rad.
        fn angle_increment(&self, a: f64, b: f64) -> Vector3<f64> {
            let (w, th, we) = (self.omega_radps, self.half_angle_rad, EARTH_RATE_RADPS);
            let xy = (w + we) / w * th.sin();
            Vector3::new(
                xy * ((w * b).cos() - (w * a).cos()),
                xy * ((w * b).sin() - (w * a).sin()),
                (w * (th.cos() - 1.0) + we * th.cos()) * (b - a),
            )
        }

        /// The sensor means of the sample centred on `t_s` of `dt_s`.
        fn sample(&self, t_s: f64, dt_s: f64, g_mps2: f64) -> ImuSample {
            let (a, b) = (t_s - 0.5 * dt_s, t_s + 0.5 * dt_s);
            let gyro = self.angle_increment(a, b) / dt_s;
            // 4-point Gauss–Legendre of the specific force (g up, in the body).
            let (x, w) =
                ([0.339_981_043_584_856, 0.861_136_311_594_053], [0.652_145_154_862_546, 0.347_854_845_137_454]);
            let mut f = Vector3::zeros();
            for (xi, wi) in x.iter().zip(w) {
                for sgn in [-1.0, 1.0] {
                    let t = 0.5 * (a + b) + sgn * xi * 0.5 * dt_s;
                    f += self.enu_from_flu(t).transpose() * Vector3::new(0.0, 0.0, g_mps2) * (0.5 * wi);
                }
            }
            ImuSample { t: UtcNs((t_s * 1e9).round() as i64), gyro_flu_radps: gyro.into(), accel_flu_mps2: f.into() }
        }
    }

    /// Mechanizes `seconds` of the coning at `rate_hz` and returns the attitude error at the end
    /// (rotation vector of computed · trueᵀ, ENU, rad) and its component along the cone axis.
    fn coning_error(cone: &Coning, rate_hz: f64, seconds: f64) -> (f64, f64) {
        let h = 100.0;
        let g = normal_gravity_mps2(cone.lat_rad, h);
        let n = (seconds * rate_hz).round() as usize;
        let samples: Vec<ImuSample> = (0..=n).map(|k| cone.sample(k as f64 / rate_hz, 1.0 / rate_hz, g)).collect();
        let start = NavState {
            t: samples[0].t,
            lat_rad: cone.lat_rad,
            lon_rad: 0.1,
            height_m: h,
            vel_enu_mps: Vector3::zeros(),
            enu_from_flu: UnitQuaternion::from_rotation_matrix(&cone.enu_from_flu(0.0)),
        };
        let end = UtcNs(samples[n].t.0 + 1_000_000_000);
        let reference = HeightReference { points: vec![(UtcNs(-1_000_000_000), h), (end, h)], max_gap_s: 1e9 };
        let out = mechanize(&samples, &start, &reference, VerticalLoop::new(0.02));
        let last = out.last().unwrap();
        let truth = UnitQuaternion::from_rotation_matrix(&cone.enu_from_flu(last.t.seconds_since(UtcNs(0))));
        let e = (last.enu_from_flu * truth.inverse()).scaled_axis();
        let axis = cone.c0() * Vector3::z();
        (e.norm(), e.dot(&axis))
    }

    #[test]
    fn coning_from_400_hz_means_drifts_far_less_than_from_50_hz_means() {
        // 4 Hz coning of 1° half-angle for 10 s (40 cone periods).
        let cone = Coning {
            lat_rad: 45f64.to_radians(),
            omega_radps: 2.0 * std::f64::consts::PI * 4.0,
            half_angle_rad: 1f64.to_radians(),
        };
        let seconds = 10.0;
        // The bound, derived: with centred means at step h each sample's mean times h is the
        // chord 2s·sin(Ωh/2) of the circle of radius s = sin θ (the xy part of the increments),
        // so a step's vector (ω_k + ω_k+1)h/2 is s·sin(Ωh) along the tangent at the step's
        // midpoint. Successive steps compose (quaternions) like chords of a circle of radius
        // s·cos(Ωh/2): ½s²cos²(Ωh/2)·sin(Ωh) of rotation about the cone axis per step; the
        // coning term ½α₁×α₂ adds ½s²sin²(Ωh/2)·sin(Ωh). Together ½s²sin(Ωh) per step, where
        // the motion turns by ½s²Ωh (to O(θ⁴)): the drift error is ½Ωs²(1 − sin(Ωh)/(Ωh)) per
        // second (≈ Ωs²(Ωh)²/12), the one-sample algorithm's of the same step. The O(θ⁴)
        // remainder, Ω(1 − cos θ)²/2 per second, and the start's and end's half samples
        // (each ≈ s·Ω²h²/8, not secular) are added to the tolerance.
        let s = cone.half_angle_rad.sin();
        let w = cone.omega_radps;
        let drift = |rate_hz: f64| {
            let wh = w / rate_hz;
            0.5 * w * s * s * (1.0 - wh.sin() / wh) * seconds
        };
        let remainder = |rate_hz: f64| {
            let h = 1.0 / rate_hz;
            0.5 * w * (1.0 - cone.half_angle_rad.cos()).powi(2) * seconds + 2.0 * s * w * w * h * h / 8.0
        };
        let (total_50, axis_50) = coning_error(&cone, 50.0, seconds);
        let (total_400, axis_400) = coning_error(&cone, 400.0, seconds);
        eprintln!(
            "coning 4 Hz, 1°, 10 s: 50 Hz error {total_50:.3e} rad ({axis_50:.3e} about the cone axis, predicted \
             {:.3e}); 400 Hz {total_400:.3e} rad ({axis_400:.3e}, predicted {:.3e}); ratio {:.1}",
            drift(50.0),
            drift(400.0),
            total_50 / total_400
        );
        // The drift about the cone axis is the predicted one, to the remainder.
        assert!((axis_50.abs() - drift(50.0)).abs() <= 0.02 * drift(50.0) + remainder(50.0), "50 Hz: {axis_50}");
        assert!((axis_400.abs() - drift(400.0)).abs() <= 0.02 * drift(400.0) + remainder(400.0), "400 Hz: {axis_400}");
        assert!(total_50 <= drift(50.0) + remainder(50.0) && total_400 <= drift(400.0) + remainder(400.0));
        // Eight times the rate: the drift falls as h², 64×; with the remainder at least 30×.
        let expected_ratio = drift(50.0) / (drift(400.0) + remainder(400.0));
        assert!(expected_ratio > 30.0, "{expected_ratio}");
        assert!(total_50 / total_400 >= expected_ratio, "50 Hz {total_50} against 400 Hz {total_400}");
    }

    #[test]
    fn raw_samples_give_states_and_means_at_the_stamps_of_a_slower_record() {
        // The simulator's layout: 400 Hz samples centred on (k + ½)/400 s, the 50 Hz record's
        // stamps j/50 s on boundaries between them, the start at 0 (a boundary too).
        let cone = Coning {
            lat_rad: 45f64.to_radians(),
            omega_radps: 2.0 * std::f64::consts::PI * 3.0,
            half_angle_rad: 0.5f64.to_radians(),
        };
        let (rate, seconds, h) = (400.0, 4.0, 100.0);
        let g = normal_gravity_mps2(cone.lat_rad, h);
        let raw: Vec<ImuSample> =
            (-4..(seconds * rate) as i64 + 4).map(|k| cone.sample((k as f64 + 0.5) / rate, 1.0 / rate, g)).collect();
        let stamps: Vec<UtcNs> = (0..=(seconds * 50.0) as i64).map(|j| UtcNs(j * 20_000_000)).collect();
        // The means over each 20 ms interval are the 50 Hz record's: the increments add up.
        let means = interval_means(&raw, &stamps, 0.02);
        for (m, t) in means.iter().zip(&stamps) {
            let m = m.unwrap();
            let want = cone.sample(t.seconds_since(UtcNs(0)), 0.02, g);
            let d = (Vector3::from(m.gyro_flu_radps) - Vector3::from(want.gyro_flu_radps)).norm();
            assert!(d < 1e-12, "gyro mean at {t:?} off by {d}");
            let d = (Vector3::from(m.accel_flu_mps2) - Vector3::from(want.accel_flu_mps2)).norm();
            assert!(d < 1e-9, "accel mean at {t:?} off by {d}");
        }
        let start = NavState {
            t: UtcNs(0),
            lat_rad: cone.lat_rad,
            lon_rad: 0.1,
            height_m: h,
            vel_enu_mps: Vector3::zeros(),
            enu_from_flu: UnitQuaternion::from_rotation_matrix(&cone.enu_from_flu(0.0)),
        };
        let reference =
            HeightReference { points: vec![(UtcNs(-1_000_000_000), h), (UtcNs(10_000_000_000), h)], max_gap_s: 1e9 };
        let loop_ = VerticalLoop::new(0.02);
        let states = mechanize_at(&raw, &SensorCorrections::default(), &start, &reference, loop_, &stamps);
        assert_eq!(states.len(), stamps.len());
        // At every stamp within the 400 Hz drift bound of the test above (about the cone axis,
        // plus the half-sample terms), far below the 50 Hz record's own.
        let s = cone.half_angle_rad.sin();
        let (w, step) = (cone.omega_radps, cone.omega_radps / rate);
        let bound = 0.5 * w * s * s * (1.0 - step.sin() / step) * seconds
            + 0.5 * w * (1.0 - cone.half_angle_rad.cos()).powi(2) * seconds
            + 2.0 * s * w * w / (rate * rate) / 8.0;
        let mut worst = 0.0f64;
        for (st, t) in states.iter().zip(&stamps) {
            assert_eq!(st.t, *t);
            let truth = UnitQuaternion::from_rotation_matrix(&cone.enu_from_flu(t.seconds_since(UtcNs(0))));
            worst = worst.max((st.enu_from_flu * truth.inverse()).angle());
        }
        let at_50 =
            (coning_error(&cone, 50.0, seconds).0, 0.5 * w * s * s * (1.0 - (w / 50.0).sin() / (w / 50.0)) * seconds);
        eprintln!("400 Hz mechanized, 50 Hz states: worst attitude error {worst:.3e} rad (bound {bound:.3e}); 50 Hz record {:.3e} (predicted {:.3e})", at_50.0, at_50.1);
        assert!(worst <= bound, "{worst} > {bound}");
        assert!(worst * 30.0 < at_50.0, "{worst} against the 50 Hz record's {}", at_50.0);
        // The chain does not depend on the stamps asked for: the states at the sample stamps
        // are those of `mechanize` from the first one.
        let from_first = NavState { t: raw[4].t, ..states[0] };
        let chain = mechanize(&raw[4..], &from_first, &reference, loop_);
        let at_samples: Vec<UtcNs> = raw[4..].iter().map(|x| x.t).collect();
        let again = mechanize_at(&raw, &SensorCorrections::default(), &from_first, &reference, loop_, &at_samples);
        assert_eq!(chain.len(), again.len());
        for (a, b) in chain.iter().zip(&again) {
            assert!((a.enu_from_flu.angle_to(&b.enu_from_flu)) < 1e-12 && (a.height_m - b.height_m).abs() < 1e-9);
        }
    }
}
