//! Comparing a trajectory against a truth table (`truth.parquet` / `truth.csv` of the
//! simulator, or any table with the trajectory columns): per-epoch errors east, north, up (m)
//! and roll, pitch, heading (deg), their RMS and maxima, and the NEES of the smoothed
//! position and attitude (6 dof: the error vector against the smoothed covariance).
//!
//! Rows are matched by `time_s` (within 1 ms); rows without a partner are skipped and counted.
//! Must not: change either trajectory.

use std::path::Path;

use nalgebra::{DMatrix, Rotation3};
use polars::prelude::*;
use serde::Serialize;

use super::backward::{packed, EpochEstimate};
use super::model::wgs84_metres_per_rad;
use super::solution::enu_from_flu_of_euler;
use super::SmoothError;

/// The columns a comparison reads.
pub const NEEDED: [&str; 7] = ["time_s", "lat_deg", "lon_deg", "height_m", "roll_deg", "pitch_deg", "heading_deg"];
/// The velocity columns, compared when both tables have them.
pub const VELOCITY: [&str; 3] = ["vel_e_mps", "vel_n_mps", "vel_u_mps"];

/// A trajectory as the columns of [`NEEDED`] (and of [`VELOCITY`], when present).
#[derive(Debug, Clone, Default)]
pub struct Table {
    pub cols: Vec<Vec<f64>>,
    pub velocity: Option<[Vec<f64>; 3]>,
}

impl Table {
    pub fn len(&self) -> usize {
        self.cols.first().map_or(0, |c| c.len())
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Reads a parquet (by extension `.parquet`) or CSV table.
    pub fn read(path: &Path) -> Result<Table, SmoothError> {
        let fail = |detail: String| SmoothError::Read { path: path.to_path_buf(), detail };
        let csv = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv"));
        if csv {
            return Self::read_csv(path);
        }
        let file = std::fs::File::open(path).map_err(|e| fail(e.to_string()))?;
        let df = ParquetReader::new(file).finish().map_err(|e| fail(e.to_string()))?;
        let column = |name: &str| -> Result<Vec<f64>, SmoothError> {
            let miss = |d: String| fail(format!("column `{name}`: {d}"));
            let c = df.column(name).map_err(|e| miss(e.to_string()))?;
            let c = c.cast(&DataType::Float64).map_err(|e| miss(e.to_string()))?;
            let ca = c.f64().map_err(|e| miss(e.to_string()))?;
            Ok(ca.rechunk().cont_slice().map_err(|e| miss(e.to_string()))?.to_vec())
        };
        let cols = NEEDED.iter().map(|n| column(n)).collect::<Result<Vec<_>, _>>()?;
        let velocity = match VELOCITY.map(|n| df.column(n).is_ok()) {
            [true, true, true] => Some([column(VELOCITY[0])?, column(VELOCITY[1])?, column(VELOCITY[2])?]),
            _ => None,
        };
        Ok(Table { cols, velocity })
    }

    fn read_csv(path: &Path) -> Result<Table, SmoothError> {
        let fail = |detail: String| SmoothError::Read { path: path.to_path_buf(), detail };
        let mut r = csv::Reader::from_path(path).map_err(|e| fail(e.to_string()))?;
        let header = r.headers().map_err(|e| fail(e.to_string()))?.clone();
        let idx: Vec<usize> = NEEDED
            .iter()
            .map(|n| header.iter().position(|h| h.trim() == *n).ok_or_else(|| fail(format!("no column `{n}`"))))
            .collect::<Result<_, _>>()?;
        let mut cols = vec![Vec::new(); NEEDED.len()];
        for (line, rec) in r.records().enumerate() {
            let rec = rec.map_err(|e| fail(e.to_string()))?;
            for (c, &j) in cols.iter_mut().zip(&idx) {
                let v = rec.get(j).and_then(|s| s.trim().parse::<f64>().ok());
                c.push(v.ok_or_else(|| fail(format!("row {}: column {j} is not a number", line + 2)))?);
            }
        }
        Ok(Table { cols, velocity: None })
    }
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
    let both_velocity = traj.velocity.as_ref().zip(truth.velocity.as_ref());
    let tt = &truth.cols[0];
    for i in 0..traj.len() {
        let t = traj.cols[0][i];
        let k = tt.partition_point(|&x| x < t - 1e-3);
        if k >= tt.len() || (tt[k] - t).abs() > 1e-3 {
            c.unmatched += 1;
            continue;
        }
        let g = |tab: &Table, r: usize| [1, 2, 3, 4, 5, 6].map(|j| tab.cols[j][r]);
        let (a, b) = (g(traj, i), g(truth, k));
        let (m_lat, m_lon) = wgs84_metres_per_rad(b[0].to_radians(), b[2]);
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
        if let Some((va, vb)) = both_velocity {
            for j in 0..3 {
                let d = va[j][i] - vb[j][k];
                vel_sum[j] += d * d;
                vel_max[j] = vel_max[j].max(d.abs());
            }
        }
        c.errors.push((t, e));
        c.rows.push(i);
        c.matched += 1;
    }
    let n = c.matched.max(1) as f64;
    if both_velocity.is_some() {
        c.velocity_rms_mps = Some(vel_sum.map(|s| (s / n).sqrt()));
        c.velocity_max_abs_mps = Some(vel_max);
    }
    c.rms = sum.map(|s| (s / n).sqrt());
    c.horizontal_rms_m = ((sum[0] + sum[1]) / n).sqrt();
    c
}

/// NEES of the smoothed position and attitude at each matched row (6 dof), from the truth
/// row `k` and trajectory row `i` of the comparison. The attitude error is the rotation
/// vector of enu_from_body_smoothed · body_from_enu_true.
pub fn nees(traj: &Table, truth: &Table, cmp: &Comparison, est: &[EpochEstimate]) -> Vec<(f64, f64)> {
    let tt = &truth.cols[0];
    let mut out = Vec::with_capacity(cmp.rows.len());
    for (&i, (t, e)) in cmp.rows.iter().zip(&cmp.errors) {
        let k = tt.partition_point(|&x| x < t - 1e-3);
        let r = |tab: &Table, r: usize| {
            enu_from_flu_of_euler(tab.cols[4][r].to_radians(), tab.cols[5][r].to_radians(), tab.cols[6][r].to_radians())
        };
        let rot = Rotation3::from_matrix(&(r(traj, i) * r(truth, k).transpose()));
        let att = rot.scaled_axis();
        let s = &est[i];
        let lat = truth.cols[1][k].to_radians();
        let (m_lat, m_lon) = wgs84_metres_per_rad(lat, truth.cols[3][k]);
        // Error in the covariance's units: δlat, δlon rad, δh m, ψ rad.
        let v = DMatrix::from_column_slice(6, 1, &[e[1] / m_lat, e[0] / m_lon, e[2], att.x, att.y, att.z]);
        let p = DMatrix::from_fn(6, 6, |a, b| s.cov6[packed(a, b)]);
        let Ok(l) = crate::kf::linalg::cholesky(&p, 0.0) else { continue };
        let w = crate::kf::linalg::cholesky_solve(&l, &v);
        let q: f64 = v.iter().zip(w.iter()).map(|(a, b)| a * b).sum();
        out.push((*t, q));
    }
    out
}
