//! Poses of the IMU reference point at arbitrary stamps: the [`PoseSource`] trait and its
//! implementation over a trajectory table (trajectory.parquet from the smoother or
//! truth.parquet from the simulator; the same columns, outputs.md).
//!
//! Position is interpolated linearly in latitude, longitude and height between the two
//! bracketing epochs (at 50 Hz and 1 g the chord error is below a millimetre); the attitude is
//! interpolated by slerp between the epochs' unit quaternions R_enu_from_body (body FLU, see
//! [`crate::geo::frames`]), never by Euler angles; the sigmas linearly. Must not: extrapolate
//! beyond the table, or silently accept a table whose stamps do not increase.

use std::path::Path;

use nalgebra::UnitQuaternion;

use super::GeorefError;
use crate::export::trajectory::{self, TableError};
use crate::geo::frames::quat_enu_from_flu_of_euler_deg;
use crate::geo::Geodetic;

/// The pose of the IMU reference point at one stamp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub time_s: f64,
    pub position: Geodetic,
    /// Body FLU → local ENU at `position`.
    pub enu_from_body: UnitQuaternion<f64>,
    /// 1σ vertical position, m (0 for truth).
    pub sigma_up_m: f64,
    /// 1σ tilt (RSS of roll and pitch sigmas), rad (0 for truth).
    pub sigma_tilt_rad: f64,
}

/// Anything that gives the pose of the IMU point at a stamp.
pub trait PoseSource: Sync {
    /// The pose at `time_s` (UTC seconds since 1970).
    fn pose_at(&self, time_s: f64) -> Result<Pose, GeorefError>;
    /// The time span covered, s.
    fn span_s(&self) -> (f64, f64);
}

/// A trajectory table in memory: one entry per INS epoch.
#[derive(Debug, Clone)]
pub struct TrajectoryTable {
    pub time_s: Vec<f64>,
    pub position: Vec<Geodetic>,
    pub enu_from_body: Vec<UnitQuaternion<f64>>,
    pub sigma_up_m: Vec<f64>,
    pub sigma_tilt_rad: Vec<f64>,
}

impl TrajectoryTable {
    /// Builds a table from epochs of (time, position, roll/pitch/heading in degrees) with zero
    /// sigmas; stamps must increase strictly.
    pub fn from_euler(rows: &[(f64, Geodetic, [f64; 3])]) -> Result<Self, GeorefError> {
        let t = TrajectoryTable {
            time_s: rows.iter().map(|r| r.0).collect(),
            position: rows.iter().map(|r| r.1).collect(),
            enu_from_body: rows.iter().map(|r| quat_enu_from_flu_of_euler_deg(r.2[0], r.2[1], r.2[2])).collect(),
            sigma_up_m: vec![0.0; rows.len()],
            sigma_tilt_rad: vec![0.0; rows.len()],
        };
        t.check(Path::new("<memory>"))?;
        Ok(t)
    }

    fn check(&self, path: &Path) -> Result<(), GeorefError> {
        let bad = |detail: String| GeorefError::Trajectory { path: path.to_path_buf(), detail };
        if self.time_s.len() < 2 {
            return Err(bad(format!("{} epochs; at least 2 are needed", self.time_s.len())));
        }
        for (i, w) in self.time_s.windows(2).enumerate() {
            if !(w[1] > w[0]) {
                return Err(bad(format!("time_s does not increase at row {} ({} then {})", i + 1, w[0], w[1])));
            }
        }
        if let Some(i) = self
            .position
            .iter()
            .position(|p| !(p.lat_deg.is_finite() && p.lon_deg.is_finite() && p.height_m.is_finite()))
        {
            return Err(bad(format!("row {i} has a non-finite position")));
        }
        Ok(())
    }

    /// Reads trajectory.parquet / truth.parquet, or the CSV twin (by extension `.csv`), with
    /// the one reader of the table (`export::trajectory`); absent sigma columns are 0.
    pub fn read(path: &Path) -> Result<Self, GeorefError> {
        let rows = trajectory::read(path).map_err(|e| read_error(path, e))?.rows;
        let table = TrajectoryTable {
            time_s: rows.iter().map(|r| r.time_s).collect(),
            position: rows.iter().map(|r| Geodetic::new(r.lat_deg, r.lon_deg, r.height_m)).collect(),
            enu_from_body: rows
                .iter()
                .map(|r| quat_enu_from_flu_of_euler_deg(r.roll_deg, r.pitch_deg, r.heading_deg))
                .collect(),
            sigma_up_m: rows.iter().map(|r| r.sigma_enu_m[2]).collect(),
            sigma_tilt_rad: rows.iter().map(|r| r.sigma_rph_deg[0].hypot(r.sigma_rph_deg[1]).to_radians()).collect(),
        };
        table.check(path)?;
        Ok(table)
    }

    /// Index k and fraction f with time_s[k] ≤ t ≤ time_s[k+1], t = time_s[k] + f·Δt.
    fn bracket(&self, time_s: f64) -> Result<(usize, f64), GeorefError> {
        let (start_s, end_s) = self.span_s();
        if !(time_s >= start_s && time_s <= end_s) {
            return Err(GeorefError::OutsideTrajectory { time_s, start_s, end_s });
        }
        let k = self.time_s.partition_point(|&t| t <= time_s).saturating_sub(1).min(self.time_s.len() - 2);
        let f = (time_s - self.time_s[k]) / (self.time_s[k + 1] - self.time_s[k]);
        Ok((k, f.clamp(0.0, 1.0)))
    }
}

/// The table reader's error as georeferencing has always reported it.
fn read_error(path: &Path, e: TableError) -> GeorefError {
    match e {
        TableError::Column { column, .. } => GeorefError::Column { path: path.to_path_buf(), column },
        TableError::NotANumber { line, field, .. } => GeorefError::Read {
            path: path.to_path_buf(),
            detail: format!("row {}: column {} is not a number", line - 1, field + 1),
        },
        TableError::Read { detail, .. } | TableError::Write { detail, .. } => {
            GeorefError::Read { path: path.to_path_buf(), detail }
        }
    }
}

fn lerp(a: f64, b: f64, f: f64) -> f64 {
    a + (b - a) * f
}

impl PoseSource for TrajectoryTable {
    fn pose_at(&self, time_s: f64) -> Result<Pose, GeorefError> {
        let (k, f) = self.bracket(time_s)?;
        let (a, b) = (&self.position[k], &self.position[k + 1]);
        // Longitudes may straddle ±180°: interpolate the short way.
        let dlon = (b.lon_deg - a.lon_deg + 540.0).rem_euclid(360.0) - 180.0;
        let position =
            Geodetic::new(lerp(a.lat_deg, b.lat_deg, f), a.lon_deg + dlon * f, lerp(a.height_m, b.height_m, f));
        let (qa, qb) = (&self.enu_from_body[k], &self.enu_from_body[k + 1]);
        // slerp takes the short arc; two epochs 20 ms apart are never near-antipodal.
        let enu_from_body = qa.try_slerp(qb, f, 1e-12).unwrap_or(if f < 0.5 { *qa } else { *qb });
        Ok(Pose {
            time_s,
            position,
            enu_from_body,
            sigma_up_m: lerp(self.sigma_up_m[k], self.sigma_up_m[k + 1], f),
            sigma_tilt_rad: lerp(self.sigma_tilt_rad[k], self.sigma_tilt_rad[k + 1], f),
        })
    }

    fn span_s(&self) -> (f64, f64) {
        (self.time_s[0], self.time_s[self.time_s.len() - 1])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geo::frames::euler_deg_of_quat_enu_from_flu;
    use nalgebra::Vector3;

    #[test]
    fn slerp_is_on_the_manifold_not_on_the_angles() {
        // Heading 350° → 10°: Euler interpolation would swing through 180°; slerp goes via 0°.
        let p = Geodetic::new(32.8, -106.25, 1500.0);
        let t = TrajectoryTable::from_euler(&[(0.0, p, [0.0, 0.0, 350.0]), (1.0, p, [0.0, 0.0, 10.0])]).unwrap();
        let mid = t.pose_at(0.5).unwrap();
        let (_, _, h) = euler_deg_of_quat_enu_from_flu(&mid.enu_from_body);
        assert!(h.min(360.0 - h) < 1e-9, "heading {h}");
        // A constant-rate roll is reproduced exactly at a quarter of the step.
        let t = TrajectoryTable::from_euler(&[(0.0, p, [0.0, 0.0, 90.0]), (1.0, p, [20.0, 0.0, 90.0])]).unwrap();
        let (r, pitch, h) = euler_deg_of_quat_enu_from_flu(&t.pose_at(0.25).unwrap().enu_from_body);
        assert!((r - 5.0).abs() < 1e-9 && pitch.abs() < 1e-9 && (h - 90.0).abs() < 1e-9);
        let fwd = t.pose_at(0.25).unwrap().enu_from_body * Vector3::x();
        assert!((fwd - Vector3::x()).norm() < 1e-12);
    }

    #[test]
    fn outside_and_bad_tables_are_errors() {
        let p = Geodetic::new(32.8, -106.25, 1500.0);
        let t = TrajectoryTable::from_euler(&[(0.0, p, [0.0; 3]), (1.0, p, [0.0; 3])]).unwrap();
        assert!(matches!(t.pose_at(1.5), Err(GeorefError::OutsideTrajectory { .. })));
        assert!(TrajectoryTable::from_euler(&[(0.0, p, [0.0; 3]), (0.0, p, [0.0; 3])]).is_err());
    }
}
