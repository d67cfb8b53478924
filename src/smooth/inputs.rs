//! The INS's own vertical-channel corrections, read from its recorded kinematics: the known
//! inputs of the error state's height and vertical-velocity rows.
//!
//! An INS's vertical channel is not pure inertial: a baro-inertial loop (second or third
//! order, gains and barometer the post-processor does not know) feeds the difference between
//! its height and the barometer back into the height and the vertical velocity. Modelling that
//! loop means guessing its gains, its order and the barometer's error; a wrong guess lands in
//! the smoothed vertical velocity (a loop correction of k₁·(h − baro) ≈ 0.07 s⁻¹ × 6 m is
//! 0.4 m/s). But the loop's corrections can be *read* from the tape. The truth obeys
//! ḣ = v_U and v̇_U = a_U(f, v, h) exactly, so with the recorded height, vertical velocity and
//! specific force (errors computed minus true, `docs/lasernav.md`):
//!
//! ```text
//! δḣ   = δv_U + (ḣ_INS − v_U,INS)                            = δv_U + u_h(t)
//! δv̇_U = [linearized a_U error: (2g/R)δh, E_U, tilts, Coriolis] + (v̇_U,INS − a_U(f̃, v_INS, h_INS)) = … + u_v(t)
//! a_U(f, v, h) = (C f)_U − g(L, h) + v_N²/(M + h) + (2Ω cos L + v_E/(N + h)) v_E
//! ```
//!
//! u_h and u_v are whatever the INS did to its vertical channel beyond inertial navigation
//! (baro loop, resets), computed here as running sums D_h, D_v per epoch (trapezoid rule
//! between epochs; the IMU means are centred on their stamps, so the half-interval shift is a
//! boundary term that does not accumulate). A step from t₀ to t₁ adds b = (D(t₁) − D(t₀)) to
//! δh and δv_U. Then the baro loop needs no model at all. D_v's slope is minus the constant
//! vertical acceleration error the loop settled against (`v_up_trend`): the vertical bias
//! state starts from it.
//!
//! The inputs are used only when the tape's specific force is that of an IMU (its mean norm
//! within 20 % of g): a tape whose `/ins/imu` carries no specific force gets none.
//! Must not: read files, or touch the horizontal channels (they are pure inertial in every
//! INS this tool meets; a 1 Hz recorded solution would make their sums too coarse).

use nalgebra::Vector3;

use crate::geo::frames::{metres_per_rad, normal_gravity_mps2, quat_from_xyzw};
use crate::ins::EARTH_RATE_RADPS;
use crate::time::UtcNs;

use super::ingest::InsEpoch;

/// Running sums of the vertical channel's non-inertial corrections, one per epoch.
#[derive(Debug, Clone, Default)]
pub struct VerticalInputs {
    t: Vec<UtcNs>,
    /// D_h: recorded height change minus the integral of the recorded vertical velocity, m.
    height_m: Vec<f64>,
    /// D_v: recorded vertical-velocity change minus the integral of the inertial vertical
    /// acceleration, m/s.
    v_up_mps: Vec<f64>,
    /// The least-squares slope of D_v, m/s² (`v_up_trend`).
    trend_mps2: f64,
}

/// The inertial vertical acceleration of an epoch's recorded state, m/s² (module doc).
fn inertial_up_mps2(e: &InsEpoch) -> f64 {
    let enu_from_flu = quat_from_xyzw(e.q_enu_from_flu);
    let f_up = (enu_from_flu * Vector3::from(e.accel_flu_mps2)).z;
    let (m, n_cos) = metres_per_rad(e.lat_rad, e.height_m);
    let n = n_cos / e.lat_rad.cos();
    let [ve, vn, _] = e.v_enu_mps;
    f_up - normal_gravity_mps2(e.lat_rad, e.height_m)
        + vn * vn / m
        + (2.0 * EARTH_RATE_RADPS * e.lat_rad.cos() + ve / n) * ve
}

impl VerticalInputs {
    /// The sums over `epochs`, or `None` when the tape's specific force is not an IMU's.
    pub fn from_epochs(epochs: &[InsEpoch]) -> Option<VerticalInputs> {
        if epochs.len() < 2 {
            return None;
        }
        let g = normal_gravity_mps2(epochs[0].lat_rad, epochs[0].height_m);
        let mean_norm =
            epochs.iter().map(|e| Vector3::from(e.accel_flu_mps2).norm()).sum::<f64>() / epochs.len() as f64;
        if !(mean_norm - g).abs().lt(&(0.2 * g)) {
            return None;
        }
        let mut out = VerticalInputs {
            t: Vec::with_capacity(epochs.len()),
            height_m: Vec::with_capacity(epochs.len()),
            v_up_mps: Vec::with_capacity(epochs.len()),
            trend_mps2: 0.0,
        };
        let (mut dh, mut dv) = (0.0, 0.0);
        let mut a_prev = inertial_up_mps2(&epochs[0]);
        out.t.push(epochs[0].t);
        out.height_m.push(0.0);
        out.v_up_mps.push(0.0);
        for w in epochs.windows(2) {
            let (a, b) = (&w[0], &w[1]);
            let dt = b.t.seconds_since(a.t);
            let a_next = inertial_up_mps2(b);
            dh += (b.height_m - a.height_m) - 0.5 * (a.v_enu_mps[2] + b.v_enu_mps[2]) * dt;
            dv += (b.v_enu_mps[2] - a.v_enu_mps[2]) - 0.5 * (a_prev + a_next) * dt;
            a_prev = a_next;
            out.t.push(b.t);
            out.height_m.push(dh);
            out.v_up_mps.push(dv);
        }
        out.trend_mps2 = out.v_up_trend(epochs[0].t);
        Some(out)
    }

    /// The least-squares slope of D_v over the tape, m/s². A damped loop settles where its
    /// correction cancels the constant vertical acceleration error of the INS (accelerometer
    /// bias, or another gravity model than ours), so the slope is minus that error: the
    /// filter's vertical-bias state starts from it (`forward::initial_from_fixes`) instead of
    /// from zero with a prior set for the bias of a specification sheet.
    fn v_up_trend(&self, t0: UtcNs) -> f64 {
        let n = self.t.len() as f64;
        let ts: Vec<f64> = self.t.iter().map(|t| t.seconds_since(t0)).collect();
        let (mt, mv) = (ts.iter().sum::<f64>() / n, self.v_up_mps.iter().sum::<f64>() / n);
        let (mut stt, mut stv) = (0.0, 0.0);
        for (t, v) in ts.iter().zip(&self.v_up_mps) {
            stt += (t - mt) * (t - mt);
            stv += (t - mt) * (v - mv);
        }
        if stt > 0.0 {
            stv / stt
        } else {
            0.0
        }
    }

    /// The slope of D_v, m/s² (minus the vertical acceleration error the loop settled against).
    pub fn trend_mps2(&self) -> f64 {
        self.trend_mps2
    }

    /// (D_h, D_v) at stamp `t`, interpolated linearly between epochs (held outside the span).
    pub fn at(&self, t: UtcNs) -> (f64, f64) {
        let k = self.t.partition_point(|s| *s <= t);
        if k == 0 {
            return (self.height_m[0], self.v_up_mps[0]);
        }
        if k == self.t.len() {
            return (self.height_m[k - 1], self.v_up_mps[k - 1]);
        }
        let (a, b) = (k - 1, k);
        let u = t.seconds_since(self.t[a]) / self.t[b].seconds_since(self.t[a]);
        let l = |v: &[f64]| v[a] + (v[b] - v[a]) * u;
        (l(&self.height_m), l(&self.v_up_mps))
    }

    /// The inputs of a step from `t0` to `t1`: (height m, vertical velocity m/s).
    pub fn step(&self, t0: UtcNs, t1: UtcNs) -> (f64, f64) {
        let (h0, v0) = self.at(t0);
        let (h1, v1) = self.at(t1);
        (h1 - h0, v1 - v0)
    }

    /// The largest |D_h| and |D_v| over the tape (m, m/s), for the report.
    pub fn extent(&self) -> (f64, f64) {
        let m = |v: &[f64]| v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        (m(&self.height_m), m(&self.v_up_mps))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn epoch(t_s: f64, height_m: f64, v_up_mps: f64, f_up_mps2: f64) -> InsEpoch {
        InsEpoch {
            t: UtcNs::from_secs_f64(1000.0 + t_s),
            lat_rad: 0.7,
            lon_rad: 0.2,
            height_m,
            v_enu_mps: [0.0, 0.0, v_up_mps],
            q_enu_from_flu: [0.0, 0.0, 0.0, 1.0],
            gyro_flu_radps: [0.0; 3],
            accel_flu_mps2: [0.0, 0.0, f_up_mps2],
        }
    }

    #[test]
    fn a_kinematically_consistent_channel_has_no_input_and_a_loop_correction_is_read_back() {
        // Climbing at 1 m/s² from rest: h = t²/2, v = t, f = g + 1. Consistent: D ≈ 0.
        let g = |h: f64| normal_gravity_mps2(0.7, h);
        let consistent: Vec<InsEpoch> =
            (0..=500).map(|k| k as f64 * 0.02).map(|t| epoch(t, 0.5 * t * t, t, g(0.5 * t * t) + 1.0)).collect();
        let d = VerticalInputs::from_epochs(&consistent).unwrap();
        let (dh, dv) = d.extent();
        // The trapezoid rule is exact for the linear v and nearly so for the slowly changing g.
        assert!(dh < 1e-9, "{dh}");
        assert!(dv < 1e-6, "{dv}");
        // A loop that pulls the height by 0.3 m/s and the velocity by 0.01 m/s² on top.
        let looped: Vec<InsEpoch> = (0..=500)
            .map(|k| k as f64 * 0.02)
            .map(|t| epoch(t, 0.5 * t * t + 0.3 * t, t + 0.01 * t, g(0.5 * t * t + 0.3 * t) + 1.0))
            .collect();
        let d = VerticalInputs::from_epochs(&looped).unwrap();
        let (uh, uv) = d.step(looped[100].t, looped[400].t);
        // D_h = Δh − ∫v dt = 0.3·6 − 0.005·(8² − 2²); D_v = Δv − ∫a dt = 0.01·t, its slope 0.01.
        assert!((uh - (0.3 * 6.0 - 0.005 * (8.0f64.powi(2) - 2.0f64.powi(2)))).abs() < 1e-6, "{uh}");
        assert!((uv - 0.01 * 6.0).abs() < 1e-6, "{uv}");
        assert!((d.trend_mps2() - 0.01).abs() < 1e-6, "{}", d.trend_mps2());
        // No specific force on the tape: no inputs.
        let none: Vec<InsEpoch> = (0..10).map(|k| epoch(k as f64, 0.0, 0.0, 0.0)).collect();
        assert!(VerticalInputs::from_epochs(&none).is_none());
    }
}
