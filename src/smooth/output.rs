//! Writing the smoothed trajectory per `shared/contracts/outputs.md`: the trajectory table
//! (`trajectory.parquet`, `trajectory.csv` on request), the Applanix SBET and smoothed-RMS
//! files (`trajectory.sbet`, `trajectory.smrmsg`: headerless little-endian float64 records of
//! 17 and 10 values, the layout PDAL's readers.sbet reads) and the SBET sidecar
//! (`trajectory.sbet.json`: datum, time base, GPS week, leap seconds). UTC → GPS time uses the
//! leap-second table below; SBET time is GPS seconds of the week of the first epoch (a tape
//! crossing a week boundary keeps counting past 604 800 s, as the sidecar says).
//! Every file is written under a temporary name and renamed.
//!
//! Must not: compute anything the solution does not already hold.

use std::path::Path;

use crate::export::atomic::write_atomic;
use crate::export::trajectory;
use crate::time::UtcNs;

use super::solution::Pose;
use super::SmoothError;

/// GPS − UTC, s, from each UTC date (year, month, day) on: the IERS leap seconds since the GPS
/// epoch 1980-01-06.
const LEAP_SECONDS: [(i64, u32, u32, i64); 18] = [
    (1981, 7, 1, 1),
    (1982, 7, 1, 2),
    (1983, 7, 1, 3),
    (1985, 7, 1, 4),
    (1988, 1, 1, 5),
    (1990, 1, 1, 6),
    (1991, 1, 1, 7),
    (1992, 7, 1, 8),
    (1993, 7, 1, 9),
    (1994, 7, 1, 10),
    (1996, 1, 1, 11),
    (1997, 7, 1, 12),
    (1999, 1, 1, 13),
    (2006, 1, 1, 14),
    (2009, 1, 1, 15),
    (2012, 7, 1, 16),
    (2015, 7, 1, 17),
    (2017, 1, 1, 18),
];

/// Unix seconds of the GPS epoch, 1980-01-06T00:00:00Z.
pub const GPS_EPOCH_UNIX_S: i64 = 315_964_800;
const WEEK_S: f64 = 604_800.0;

/// Days since 1970-01-01 of a proleptic Gregorian date (Hinnant's days_from_civil).
fn days_from_civil(y: i64, m: u32, d: u32) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m as i64 + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d as i64 - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// GPS − UTC at a UTC instant, s.
pub fn leap_seconds(t: UtcNs) -> i64 {
    let s = t.0.div_euclid(1_000_000_000);
    LEAP_SECONDS.iter().rev().find(|(y, m, d, _)| s >= days_from_civil(*y, *m, *d) * 86_400).map_or(0, |l| l.3)
}

/// GPS seconds since the GPS epoch of a UTC instant.
pub fn gps_seconds(t: UtcNs) -> f64 {
    (t.0 - GPS_EPOCH_UNIX_S * 1_000_000_000) as f64 * 1e-9 + leap_seconds(t) as f64
}

/// GPS week of a UTC instant.
pub fn gps_week(t: UtcNs) -> i64 {
    (gps_seconds(t) / WEEK_S).floor() as i64
}

fn write_err(path: &Path) -> impl Fn(String) -> SmoothError + '_ {
    move |detail| SmoothError::Write { path: path.to_path_buf(), detail }
}

/// The trajectory table's row of a pose.
pub fn row(p: &Pose) -> trajectory::Row {
    trajectory::Row {
        time_s: p.t.as_secs_f64(),
        lat_deg: p.lat_rad.to_degrees(),
        lon_deg: p.lon_rad.to_degrees(),
        height_m: p.height_m,
        vel_enu_mps: p.vel_enu_mps,
        roll_deg: p.roll_rad.to_degrees(),
        pitch_deg: p.pitch_rad.to_degrees(),
        heading_deg: p.heading_rad.to_degrees(),
        sigma_enu_m: p.sigma_enu_m,
        sigma_rph_deg: p.sigma_rph_rad.map(f64::to_degrees),
        gnss_used: p.gnss_used,
    }
}

/// Writes `trajectory.parquet`.
pub fn write_parquet(path: &Path, poses: &[Pose]) -> Result<(), SmoothError> {
    let rows: Vec<trajectory::Row> = poses.iter().map(row).collect();
    Ok(trajectory::write_parquet(path, &rows, trajectory::ParquetStatistics::MinMaxNulls)?)
}

/// Writes `trajectory.csv` (header = [`trajectory::COLUMNS`], fixed digits).
pub fn write_csv(path: &Path, poses: &[Pose]) -> Result<(), SmoothError> {
    let rows: Vec<trajectory::Row> = poses.iter().map(row).collect();
    Ok(trajectory::write_csv(path, &rows, trajectory::CsvNumbers::Fixed)?)
}

/// Writes `trajectory.sbet`, `trajectory.smrmsg` and `trajectory.sbet.json` into `dir`.
pub fn write_sbet(dir: &Path, poses: &[Pose]) -> Result<(), SmoothError> {
    let Some(first) = poses.first() else { return Ok(()) };
    let week = gps_week(first.t);
    let sow = |t: UtcNs| gps_seconds(t) - week as f64 * WEEK_S;
    let mut sbet = Vec::with_capacity(poses.len() * 17 * 8);
    let mut rms = Vec::with_capacity(poses.len() * 10 * 8);
    for p in poses {
        let rec: [f64; 17] = [
            sow(p.t),
            p.lat_rad,
            p.lon_rad,
            p.height_m,
            p.vel_enu_mps[0],
            p.vel_enu_mps[1],
            p.vel_enu_mps[2],
            p.roll_rad,
            p.pitch_rad,
            p.heading_rad,
            0.0,
            p.accel_frd_mps2[0],
            p.accel_frd_mps2[1],
            p.accel_frd_mps2[2],
            p.gyro_frd_radps[0],
            p.gyro_frd_radps[1],
            p.gyro_frd_radps[2],
        ];
        rec.iter().for_each(|v| sbet.extend_from_slice(&v.to_le_bytes()));
        let arcmin = |r: f64| r.to_degrees() * 60.0;
        let m: [f64; 10] = [
            sow(p.t),
            p.sigma_enu_m[1],
            p.sigma_enu_m[0],
            p.sigma_enu_m[2],
            p.sigma_vel_enu_mps[1],
            p.sigma_vel_enu_mps[0],
            p.sigma_vel_enu_mps[2],
            arcmin(p.sigma_rph_rad[0]),
            arcmin(p.sigma_rph_rad[1]),
            arcmin(p.sigma_rph_rad[2]),
        ];
        m.iter().for_each(|v| rms.extend_from_slice(&v.to_le_bytes()));
    }
    let sbet_path = dir.join("trajectory.sbet");
    let rms_path = dir.join("trajectory.smrmsg");
    write_atomic(&sbet_path, &sbet).map_err(|e| write_err(&sbet_path)(e.to_string()))?;
    write_atomic(&rms_path, &rms).map_err(|e| write_err(&rms_path)(e.to_string()))?;
    let last = poses[poses.len() - 1].t;
    let sidecar = serde_json::json!({
        "format": "Applanix SBET (17 little-endian float64 per record, no header) and smrmsg (10)",
        "datum": "WGS-84",
        "height": "ellipsoidal",
        "time_base": "GPS seconds of week",
        "gps_week": week,
        "leap_seconds": leap_seconds(first.t),
        "leap_seconds_at_end": leap_seconds(last),
        "records": poses.len(),
        "note": "seconds of week keep counting past 604800 if the tape crosses a week boundary; \
                 velocity x east, y north, z up (wander angle 0); attitude and body rates of body FRD relative to NED",
        "sbet_fields": ["time_s", "lat_rad", "lon_rad", "alt_m", "vel_x_mps", "vel_y_mps", "vel_z_mps", "roll_rad",
            "pitch_rad", "heading_rad", "wander_rad", "acc_x_mps2", "acc_y_mps2", "acc_z_mps2",
            "rate_x_radps", "rate_y_radps", "rate_z_radps"],
        "smrmsg_fields": ["time_s", "north_m", "east_m", "down_m", "vel_north_mps", "vel_east_mps", "vel_down_mps",
            "roll_arcmin", "pitch_arcmin", "heading_arcmin"],
    });
    let path = dir.join("trajectory.sbet.json");
    let text = serde_json::to_string_pretty(&sidecar).map_err(|e| write_err(&path)(e.to_string()))?;
    write_atomic(&path, text.as_bytes()).map_err(|e| write_err(&path)(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gps_time_uses_the_leap_second_table() {
        // 2017-01-01T00:00:00Z: 18 s; GPS week 1930 began 2017-01-01T00:00:00 GPS (= 2016-12-31T23:59:43Z).
        let t = UtcNs(days_from_civil(2017, 1, 1) * 86_400 * 1_000_000_000);
        assert_eq!(days_from_civil(2017, 1, 1) * 86_400, 1_483_228_800);
        assert_eq!(leap_seconds(t), 18);
        assert_eq!(leap_seconds(UtcNs(t.0 - 1)), 17);
        assert_eq!(gps_week(t), 1930);
        assert!((gps_seconds(t) - 1930.0 * WEEK_S - 18.0).abs() < 1e-6);
    }
}
