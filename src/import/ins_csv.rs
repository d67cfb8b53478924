//! The recorded INS solution CSV: time, position of the IMU reference point (latitude and
//! longitude in degrees on WGS-84, ellipsoidal height in m), velocity (east, north, up — or
//! north, east, down with `ins.velocity_frame = "NED"`, m/s) and attitude (roll, pitch,
//! heading of body FRD relative to NED, Z-Y-X, as in the trajectory table of outputs.md; in
//! `ins.attitude_unit`), turned into what the tape carries: ENU velocity and the unit
//! quaternion of enu_from_body (body FLU).
//!
//! Must not: correct or smooth anything (the INS's solution is recorded as it was).

use nalgebra::{Rotation3, UnitQuaternion};

use super::config::{InsImport, TimeBase};
use super::table::Table;
use super::ImportError;
use crate::geo::frames::enu_from_flu_of_euler_rad as enu_from_flu_of_euler;

/// One epoch of the recorded INS solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct InsRow {
    pub t_ns: i64,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub height_m: f64,
    pub vel_enu_mps: [f64; 3],
    /// enu_from_body (FLU) as (x, y, z, w).
    pub q_enu_from_flu: [f64; 4],
}

/// The unit quaternion (x, y, z, w) of enu_from_body (FLU) of roll, pitch, heading, rad.
pub(crate) fn quaternion_of_euler(roll_rad: f64, pitch_rad: f64, heading_rad: f64) -> [f64; 4] {
    let m = enu_from_flu_of_euler(roll_rad, pitch_rad, heading_rad);
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
    [q.i, q.j, q.k, q.w]
}

/// Reads the INS solution CSV.
pub(crate) fn read(cfg: &InsImport, time: TimeBase) -> Result<Vec<InsRow>, ImportError> {
    let mut table = Table::open(&cfg.file)?;
    let c = &cfg.columns;
    let t_col = table.column(&c.time)?;
    let position = [table.column(&c.lat)?, table.column(&c.lon)?, table.column(&c.height)?];
    let velocity = [table.column(&c.velocity[0])?, table.column(&c.velocity[1])?, table.column(&c.velocity[2])?];
    let attitude = [table.column(&c.attitude[0])?, table.column(&c.attitude[1])?, table.column(&c.attitude[2])?];
    let mut rows = Vec::new();
    while table.next_row()? {
        let t_ns = table.stamp(t_col, time)?;
        let [lat_deg, lon_deg, height_m] = table.vector(&position)?;
        if lat_deg.abs() > 90.0 || lon_deg.abs() > 180.0 {
            let col = if lat_deg.abs() > 90.0 { position[0] } else { position[1] };
            return Err(table.error(col, format!("({lat_deg}, {lon_deg}) is not a latitude and longitude in degrees")));
        }
        let v = table.vector(&velocity)?;
        let vel_enu_mps = if cfg.velocity_ned { [v[1], v[0], -v[2]] } else { v };
        let [roll, pitch, heading] = table.vector(&attitude)?.map(|a| a * cfg.attitude_to_rad);
        if pitch.abs() > std::f64::consts::FRAC_PI_2 + 1e-9 {
            let unit = if cfg.attitude_to_rad == 1.0 { "rad" } else { "deg" };
            return Err(table.error(attitude[1], format!("pitch beyond ±90°: is `ins.attitude_unit` ({unit}) right?")));
        }
        rows.push(InsRow {
            t_ns,
            lat_deg,
            lon_deg,
            height_m,
            vel_enu_mps,
            q_enu_from_flu: quaternion_of_euler(roll, pitch, heading),
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geo::frames::euler_rad_of_enu_from_flu as euler_rad;

    #[test]
    fn euler_angles_round_trip_through_the_quaternion() {
        for (r, p, h) in [(0.1, -0.05, 4.0), (-1.0, 0.7, 0.2), (0.0, 0.0, 6.2)] {
            let [x, y, z, w] = quaternion_of_euler(r, p, h);
            let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
            let back = euler_rad(q.to_rotation_matrix().matrix());
            for (a, b) in back.iter().zip([r, p, h]) {
                assert!((a - b).abs() < 1e-12, "{back:?} vs {:?}", (r, p, h));
            }
        }
    }
}
