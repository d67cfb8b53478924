//! Comparing a trajectory against a truth table (`truth.parquet` / `truth.csv` of the
//! simulator, or any table with the trajectory columns): per-epoch errors east, north, up (m)
//! and roll, pitch, heading (deg), their RMS and maxima, and the NEES of the smoothed
//! position and attitude (6 dof: the error vector against the smoothed covariance).
//!
//! Rows are matched by `time_s` (within 1 ms); rows without a partner are skipped and counted.
//! Must not: change either trajectory.

use std::path::Path;

use nalgebra::{DMatrix, Rotation3};
use serde::Serialize;

use super::backward::{packed, EpochEstimate};
use super::SmoothError;
use crate::export::trajectory::Row;
use crate::geo::frames::{enu_from_flu_of_euler_rad, metres_per_rad};

pub use crate::export::trajectory::Table;

/// Reads a trajectory or truth table to compare (Parquet, or CSV by extension) with the one
/// reader of the table. The velocity of a CSV table is not compared, as the comparison has
/// never compared it (only a Parquet table's); kept so that outputs do not change.
pub fn read(path: &Path) -> Result<Table, SmoothError> {
    let mut table = crate::export::trajectory::read(path)?;
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")) {
        table.has_velocity = false;
    }
    Ok(table)
}

/// Component names of the errors, in order.
pub const COMPONENTS: [&str; 6] = ["east_m", "north_m", "up_m", "roll_deg", "pitch_deg", "heading_deg"];

/// The comparison of a trajectory against truth.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Comparison {
    pub matched: usize,
    pub unmatched: usize,
    pub rms: [f64; 6],
    pub max_abs: [f64; 6],
    pub horizontal_rms_m: f64,
    /// Velocity error RMS and maximum, east, north, up, m/s (when both tables have velocity).
    pub velocity_rms_mps: Option<[f64; 3]>,
    pub velocity_max_abs_mps: Option<[f64; 3]>,
    /// Per matched row: time_s and the six errors (trajectory − truth).
    #[serde(skip)]
    pub errors: Vec<(f64, [f64; 6])>,
    /// Index into the trajectory of each matched row.
    #[serde(skip)]
    pub rows: Vec<usize>,
}

fn wrap_deg(d: f64) -> f64 {
    (d + 180.0).rem_euclid(360.0) - 180.0
}

/// Compares `traj` against `truth`.
pub fn compare(traj: &Table, truth: &Table) -> Comparison {
    let mut c = Comparison::default();
    let mut sum = [0.0; 6];
    let mut vel_sum = [0.0; 3];
    let mut vel_max = [0.0f64; 3];
    let both_velocity = traj.has_velocity && truth.has_velocity;
    let tt = &truth.rows;
    for (i, ra) in traj.rows.iter().enumerate() {
        let t = ra.time_s;
        let k = tt.partition_point(|x| x.time_s < t - 1e-3);
        if k >= tt.len() || (tt[k].time_s - t).abs() > 1e-3 {
            c.unmatched += 1;
            continue;
        }
        let rb = &tt[k];
        let g = |r: &Row| [r.lat_deg, r.lon_deg, r.height_m, r.roll_deg, r.pitch_deg, r.heading_deg];
        let (a, b) = (g(ra), g(rb));
        let (m_lat, m_lon) = metres_per_rad(b[0].to_radians(), b[2]);
        let e = [
            wrap_deg(a[1] - b[1]).to_radians() * m_lon,
            (a[0] - b[0]).to_radians() * m_lat,
            a[2] - b[2],
            wrap_deg(a[3] - b[3]),
            wrap_deg(a[4] - b[4]),
            wrap_deg(a[5] - b[5]),
        ];
        if e.iter().any(|v| !v.is_finite()) {
            c.unmatched += 1;
            continue;
        }
        for j in 0..6 {
            sum[j] += e[j] * e[j];
            c.max_abs[j] = c.max_abs[j].max(e[j].abs());
        }
        if both_velocity {
            for j in 0..3 {
                let d = ra.vel_enu_mps[j] - rb.vel_enu_mps[j];
                vel_sum[j] += d * d;
                vel_max[j] = vel_max[j].max(d.abs());
            }
        }
        c.errors.push((t, e));
        c.rows.push(i);
        c.matched += 1;
    }
    let n = c.matched.max(1) as f64;
    if both_velocity {
        c.velocity_rms_mps = Some(vel_sum.map(|s| (s / n).sqrt()));
        c.velocity_max_abs_mps = Some(vel_max);
    }
    c.rms = sum.map(|s| (s / n).sqrt());
    c.horizontal_rms_m = ((sum[0] + sum[1]) / n).sqrt();
    c
}

/// NEES at one matched epoch: position and attitude (6 dof), the position alone and the
/// attitude alone (3 dof each, the covariance's diagonal blocks).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpochNees {
    pub time_s: f64,
    pub both: f64,
    pub position: f64,
    pub attitude: f64,
}

/// vᵀ P⁻¹ v by a Cholesky solve; `None` when P is not positive definite.
fn quadratic_form(p: &DMatrix<f64>, v: &DMatrix<f64>) -> Option<f64> {
    let l = crate::kf::linalg::cholesky(p, 0.0).ok()?;
    let w = crate::kf::linalg::cholesky_solve(&l, v);
    Some(v.iter().zip(w.iter()).map(|(a, b)| a * b).sum())
}

/// NEES of the smoothed position and attitude at each matched row, from the truth row `k` and
/// trajectory row `i` of the comparison ([`EpochNees`]). The attitude error is the rotation
/// vector of enu_from_body_smoothed · body_from_enu_true.
pub fn nees(traj: &Table, truth: &Table, cmp: &Comparison, est: &[EpochEstimate]) -> Vec<EpochNees> {
    let tt = &truth.rows;
    let mut out = Vec::with_capacity(cmp.rows.len());
    for (&i, (t, e)) in cmp.rows.iter().zip(&cmp.errors) {
        let k = tt.partition_point(|x| x.time_s < t - 1e-3);
        let r = |r: &Row| {
            enu_from_flu_of_euler_rad(r.roll_deg.to_radians(), r.pitch_deg.to_radians(), r.heading_deg.to_radians())
        };
        let rot = Rotation3::from_matrix_unchecked(r(&traj.rows[i]) * r(&tt[k]).transpose());
        let att = rot.scaled_axis();
        let s = &est[i];
        let lat = tt[k].lat_deg.to_radians();
        let (m_lat, m_lon) = metres_per_rad(lat, tt[k].height_m);
        // Error in the covariance's units: δlat, δlon rad, δh m, ψ rad.
        let v = DMatrix::from_column_slice(6, 1, &[e[1] / m_lat, e[0] / m_lon, e[2], att.x, att.y, att.z]);
        let p = DMatrix::from_fn(6, 6, |a, b| s.cov6[packed(a, b)]);
        let block = |at: usize| (p.view((at, at), (3, 3)).into_owned(), v.rows(at, 3).into_owned());
        let ((pp, vp), (pa, va)) = (block(0), block(3));
        let (Some(both), Some(position), Some(attitude)) =
            (quadratic_form(&p, &v), quadratic_form(&pp, &vp), quadratic_form(&pa, &va))
        else {
            continue;
        };
        out.push(EpochNees { time_s: *t, both, position, attitude });
    }
    out
}
