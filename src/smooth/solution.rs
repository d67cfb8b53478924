//! The corrected trajectory: the INS solution minus the smoothed error, and pose queries.
//!
//! Signs (errors are computed minus true, `docs/lasernav.md`): position lat = lat_INS − δlat,
//! lon = lon_INS − δlon, h = h_INS − δh; velocity v = v_INS − δv. Attitude: ψ is the rotation
//! of the INS's (computed) frame relative to the true local-level frame, so the INS reports
//! enu_from_body_INS = Rot(−ψ) · enu_from_body_true ≈ (I − [ψ×]) enu_from_body_true, and the
//! correction is enu_from_body = Rot(+ψ̂) · enu_from_body_INS (Rot(v) = exp([v×])).
//! Euler angles are those of the outputs contract (body FRD relative to NED, Z-Y-X,
//! `geo::frames::euler_rad_of_enu_from_flu`); their
//! 1σ come from the ψ covariance through J = E(roll, pitch) · diag(1, −1, −1) · body_from_enu
//! (E the body-rate-to-Euler-rate matrix; a left ψ perturbation is a right body one).
//!
//! Must not: read or write files.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use crate::geo::frames::{euler_rad_of_enu_from_flu, flu_from_frd, frd_of_flu, metres_per_rad};
use crate::time::UtcNs;

use super::backward::{packed, EpochEstimate};
use super::ingest::InsEpoch;
use super::model::enu_from_flu;

/// One row of the corrected trajectory (the trajectory table plus what SBET needs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub t: UtcNs,
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub height_m: f64,
    pub vel_enu_mps: [f64; 3],
    /// Corrected attitude enu_from_body (FLU), a unit quaternion.
    pub q_enu_from_flu: UnitQuaternion<f64>,
    /// The contract's Euler angles of the same attitude (`geo::frames`), computed once from
    /// the corrected rotation matrix (before it became the quaternion) and kept for the
    /// trajectory table and SBET.
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub heading_rad: f64,
    /// 1σ position east, north, up, m; velocity east, north, up, m/s; roll, pitch, heading, rad.
    pub sigma_enu_m: [f64; 3],
    pub sigma_vel_enu_mps: [f64; 3],
    pub sigma_rph_rad: [f64; 3],
    /// Body rates and specific force, body FRD (as recorded, rad/s and m/s²).
    pub gyro_frd_radps: [f64; 3],
    pub accel_frd_mps2: [f64; 3],
    pub gnss_used: bool,
}

impl Pose {
    /// The attitude enu_from_body (FLU), re-normalized (as every reader of the pose always
    /// did; keeping that keeps the outputs byte for byte).
    pub fn attitude(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_quaternion(self.q_enu_from_flu.into_inner())
    }

    /// The attitude as a rotation matrix enu_from_body (FLU).
    pub fn enu_from_flu(&self) -> Matrix3<f64> {
        self.attitude().to_rotation_matrix().into_inner()
    }
}

/// Applies the smoothed error of one epoch.
pub fn correct(e: &InsEpoch, s: &EpochEstimate, gnss_used: bool) -> Pose {
    let lat = e.lat_rad - s.dpos[0];
    let (m_lat, m_lon) = metres_per_rad(lat, e.height_m);
    let r_ins = enu_from_flu(e);
    let r = Rotation3::new(Vector3::from(s.psi_rad)).into_inner() * r_ins;
    let [roll, pitch, heading] = euler_rad_of_enu_from_flu(&r);
    // Closed form (r is orthonormal to rounding): `from_matrix`'s iterative fit took a quarter
    // of a 200 Hz raw run.
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    // Euler 1σ from the ψ block of the covariance.
    let (sr, cr, tp, cp) = (roll.sin(), roll.cos(), pitch.tan(), pitch.cos().max(1e-9));
    let e_rate = Matrix3::new(1.0, sr * tp, cr * tp, 0.0, cr, -sr, 0.0, sr / cp, cr / cp);
    let j = e_rate * flu_from_frd() * r.transpose();
    let p_psi = Matrix3::from_fn(|a, b| s.cov6[packed(3 + a, 3 + b)]);
    let p_euler = j * p_psi * j.transpose();
    let sd = |v: f64| v.max(0.0).sqrt();
    Pose {
        t: e.t,
        lat_rad: lat,
        lon_rad: e.lon_rad - s.dpos[1],
        height_m: e.height_m - s.dpos[2],
        vel_enu_mps: [0, 1, 2].map(|i| e.v_enu_mps[i] - s.dvel_enu_mps[i]),
        q_enu_from_flu: q,
        roll_rad: roll,
        pitch_rad: pitch,
        heading_rad: heading,
        sigma_enu_m: [sd(s.cov6[packed(1, 1)]) * m_lon, sd(s.cov6[packed(0, 0)]) * m_lat, sd(s.cov6[packed(2, 2)])],
        sigma_vel_enu_mps: s.vel_var.map(sd),
        sigma_rph_rad: [sd(p_euler[(0, 0)]), sd(p_euler[(1, 1)]), sd(p_euler[(2, 2)])],
        gyro_frd_radps: frd_of_flu(e.gyro_flu_radps),
        accel_frd_mps2: frd_of_flu(e.accel_flu_mps2),
        gnss_used,
    }
}

/// The smoothed trajectory, one pose per INS epoch, in stamp order.
#[derive(Debug, Clone, Default)]
pub struct Solution {
    pub poses: Vec<Pose>,
}

impl Solution {
    /// The pose at any stamp inside the trajectory: position, velocity and sigmas linear
    /// between the two epochs around `t`, attitude slerped (Euler angles recomputed from it).
    /// `None` outside the span of the epochs.
    pub fn pose_at(&self, t: UtcNs) -> Option<Pose> {
        let p = &self.poses;
        let first = p.first()?;
        if t < first.t || t > p[p.len() - 1].t {
            return None;
        }
        let k = p.partition_point(|q| q.t <= t);
        if k == 0 || p[k - 1].t == t {
            return Some(p[k.max(1) - 1]);
        }
        let (a, b) = (&p[k - 1], &p[k]);
        let u = t.seconds_since(a.t) / b.t.seconds_since(a.t);
        let lerp = |x: f64, y: f64| x + (y - x) * u;
        let l3 = |x: [f64; 3], y: [f64; 3]| [0, 1, 2].map(|i| lerp(x[i], y[i]));
        let (qa, qb) = (a.attitude(), b.attitude());
        let q = qa.try_slerp(&qb, u, 1e-12).unwrap_or(qa);
        let [roll, pitch, heading] = euler_rad_of_enu_from_flu(&q.to_rotation_matrix().into_inner());
        Some(Pose {
            t,
            lat_rad: lerp(a.lat_rad, b.lat_rad),
            lon_rad: lerp(a.lon_rad, b.lon_rad),
            height_m: lerp(a.height_m, b.height_m),
            vel_enu_mps: l3(a.vel_enu_mps, b.vel_enu_mps),
            q_enu_from_flu: q,
            roll_rad: roll,
            pitch_rad: pitch,
            heading_rad: heading,
            sigma_enu_m: l3(a.sigma_enu_m, b.sigma_enu_m),
            sigma_vel_enu_mps: l3(a.sigma_vel_enu_mps, b.sigma_vel_enu_mps),
            sigma_rph_rad: l3(a.sigma_rph_rad, b.sigma_rph_rad),
            gyro_frd_radps: l3(a.gyro_frd_radps, b.gyro_frd_radps),
            accel_frd_mps2: l3(a.accel_frd_mps2, b.accel_frd_mps2),
            gnss_used: false,
        })
    }
}
