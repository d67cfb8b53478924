//! Reading what the smoother needs from a tape: the INS epochs (`/ins/imu`, `/ins/fix` and
//! `/ins/velocity` joined on their common header stamp) and the GNSS fixes, in stamp order,
//! with the counts and problems the report lists. A no-fix GNSS message (status −1) is counted
//! and skipped; an INS epoch missing one of its three messages is counted and dropped.
//!
//! Must not: interpolate, filter or correct anything; hold scanner lines.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use crate::tape::{Body, NavSatStatus, ReadOptions, Tape};
use crate::time::UtcNs;

use super::SmoothError;

/// One INS output epoch, as recorded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InsEpoch {
    pub t: UtcNs,
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub height_m: f64,
    pub v_enu_mps: [f64; 3],
    /// The INS attitude: unit quaternion (x, y, z, w) of enu_from_body (body FLU).
    pub q_enu_from_flu: [f64; 4],
    /// Body rate w.r.t. inertial space, FLU, rad/s.
    pub gyro_flu_radps: [f64; 3],
    /// Specific force, FLU, m/s².
    pub accel_flu_mps2: [f64; 3],
}

/// One GNSS fix (status ≥ 0) of the antenna phase centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GnssFix {
    pub t: UtcNs,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub height_m: f64,
    pub status: i8,
    /// ENU covariance m², row-major, when the message carries one (type ≥ 1).
    pub cov_enu_m2: Option<[f64; 9]>,
    /// The message's record index in the tape (for the report).
    pub index: u64,
}

/// Lever arm and sigmas of the receiver (`dovetail.gnss`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GnssSetup {
    pub lever_arm_flu_m: [f64; 3],
    pub sigma_horizontal_m: f64,
    pub sigma_vertical_m: f64,
}

/// Everything read from a tape.
#[derive(Debug, Clone, Default)]
pub struct Ingested {
    pub epochs: Vec<InsEpoch>,
    pub fixes: Vec<GnssFix>,
    pub gnss: Option<GnssSetup>,
    /// Why `gnss` is missing: the tape reader's message (names the file and the record).
    pub gnss_problem: Option<String>,
    /// Message counts by name (imu, ins_fix, ins_velocity, gnss_fix, gnss_no_fix, epochs,
    /// incomplete_epochs, duplicate_stamps).
    pub counts: BTreeMap<String, u64>,
    /// Problems the tape reader reported (as text) and whether data was lost.
    pub problems: Vec<String>,
    pub data_loss: bool,
}

/// The `/ins/imu` messages without the recorded solution's fix and velocity, as epochs with
/// NaN there (`Ingested::read_for` with `imu_only`); they leave `pending`.
fn imu_only_epochs(out: &mut Ingested, pending: &mut HashMap<i64, Partial>) {
    let nan = f64::NAN;
    for (key, p) in pending.iter() {
        if let Some((q, w, f)) = p.imu {
            let (lat, lon, h) = p.fix.unwrap_or((nan, nan, nan));
            out.epochs.push(InsEpoch {
                t: UtcNs(*key),
                lat_rad: lat,
                lon_rad: lon,
                height_m: h,
                v_enu_mps: p.vel.unwrap_or([nan; 3]),
                q_enu_from_flu: q,
                gyro_flu_radps: w,
                accel_flu_mps2: f,
            });
            *out.counts.entry("imu_only_epochs".to_string()).or_insert(0) += 1;
        }
    }
    pending.retain(|_, p| p.imu.is_none());
}

/// An epoch the smoother can use: finite IMU values, and a finite recorded solution unless
/// only the IMU is needed.
pub(super) fn usable(e: &InsEpoch, imu_only: bool) -> bool {
    let imu = e.gyro_flu_radps.iter().chain(&e.accel_flu_mps2).all(|v| v.is_finite());
    let solution =
        [e.lat_rad, e.lon_rad, e.height_m].iter().chain(&e.v_enu_mps).chain(&e.q_enu_from_flu).all(|v| v.is_finite());
    imu && (imu_only || solution)
}

#[derive(Default)]
struct Partial {
    imu: Option<([f64; 4], [f64; 3], [f64; 3])>,
    fix: Option<(f64, f64, f64)>,
    vel: Option<[f64; 3]>,
}

impl Ingested {
    /// Reads the tape at `path`.
    pub fn read(path: &Path) -> Result<Ingested, SmoothError> {
        Ingested::read_for(path, false)
    }

    /// Reads the tape at `path`; `imu_only`: every `/ins/imu` message is an epoch, with or
    /// without the recorded solution's `/ins/fix` and `/ins/velocity` (NaN where missing) —
    /// what `--ins raw` needs of a tape that carries the raw IMU alone (`dovetail import`
    /// without an INS solution file).
    pub fn read_for(path: &Path, imu_only: bool) -> Result<Ingested, SmoothError> {
        let options = ReadOptions { log_problems: true, ..ReadOptions::default() };
        let tape = Tape::open(path, &options)?;
        let gnss = tape.gnss_config().map(|g| GnssSetup {
            lever_arm_flu_m: g.lever_arm_m,
            sigma_horizontal_m: g.sigma_horizontal_m,
            sigma_vertical_m: g.sigma_vertical_m,
        });
        let mut out = Ingested {
            gnss_problem: gnss.as_ref().err().map(|e| e.to_string()),
            gnss: gnss.ok(),
            ..Default::default()
        };
        let mut pending: HashMap<i64, Partial> = HashMap::new();
        let count = |out: &mut Ingested, k: &str| *out.counts.entry(k.to_string()).or_insert(0) += 1;
        let mut stream = tape.messages()?;
        for msg in stream.by_ref() {
            let key = msg.stamp.0;
            match &msg.body {
                Body::Imu(m) => {
                    count(&mut out, "imu");
                    let o = m.orientation;
                    let v = |v: &crate::tape::Vector3| [v.x, v.y, v.z];
                    let e = pending.entry(key).or_default();
                    if e.imu.is_some() {
                        count(&mut out, "duplicate_stamps");
                    }
                    e.imu = Some(([o.x, o.y, o.z, o.w], v(&m.angular_velocity), v(&m.linear_acceleration)));
                }
                Body::InsFix(m) => {
                    count(&mut out, "ins_fix");
                    pending.entry(key).or_default().fix =
                        Some((m.latitude.to_radians(), m.longitude.to_radians(), m.altitude));
                }
                Body::InsVelocity(m) => {
                    count(&mut out, "ins_velocity");
                    let l = m.twist.linear;
                    pending.entry(key).or_default().vel = Some([l.x, l.y, l.z]);
                }
                Body::GnssFix(m) => {
                    if m.status.status <= NavSatStatus::STATUS_NO_FIX {
                        count(&mut out, "gnss_no_fix");
                        continue;
                    }
                    count(&mut out, "gnss_fix");
                    let finite = [m.latitude, m.longitude, m.altitude].iter().all(|v| v.is_finite());
                    if !finite {
                        count(&mut out, "gnss_invalid");
                        continue;
                    }
                    let cov = (m.position_covariance_type > 0
                        && m.position_covariance.iter().all(|v| v.is_finite())
                        && m.position_covariance[0] > 0.0
                        && m.position_covariance[4] > 0.0
                        && m.position_covariance[8] > 0.0)
                        .then_some(m.position_covariance);
                    out.fixes.push(GnssFix {
                        t: msg.stamp,
                        lat_deg: m.latitude,
                        lon_deg: m.longitude,
                        height_m: m.altitude,
                        status: m.status.status,
                        cov_enu_m2: cov,
                        index: msg.index,
                    });
                }
                Body::ScannerLine(_) => {}
            }
            if let Some(p) = pending.get(&key) {
                if let (Some((q, w, f)), Some((lat, lon, h)), Some(v)) = (p.imu, p.fix, p.vel) {
                    pending.remove(&key);
                    out.epochs.push(InsEpoch {
                        t: msg.stamp,
                        lat_rad: lat,
                        lon_rad: lon,
                        height_m: h,
                        v_enu_mps: v,
                        q_enu_from_flu: q,
                        gyro_flu_radps: w,
                        accel_flu_mps2: f,
                    });
                    count(&mut out, "epochs");
                }
            }
        }
        out.data_loss = stream.data_loss();
        out.problems = stream.problems().iter().take(50).map(|p| p.to_string()).collect();
        if imu_only {
            imu_only_epochs(&mut out, &mut pending);
        }
        let incomplete = pending.len() as u64;
        if incomplete > 0 {
            out.counts.insert("incomplete_epochs".to_string(), incomplete);
            out.data_loss = true;
        }
        out.epochs.sort_by_key(|e| e.t);
        out.epochs.dedup_by_key(|e| e.t);
        out.fixes.sort_by_key(|f| f.t);
        if out.epochs.len() < 2 {
            return Err(SmoothError::Input {
                path: path.to_path_buf(),
                detail: format!(
                    "the tape holds {} {} INS epochs; at least 2 are needed",
                    out.epochs.len(),
                    if imu_only { "IMU" } else { "complete" }
                ),
            });
        }
        let bad = out.epochs.iter().position(|e| !usable(e, imu_only));
        if let Some(i) = bad {
            return Err(SmoothError::Input {
                path: path.to_path_buf(),
                detail: format!(
                    "INS epoch {i} at {} holds a non-finite value",
                    crate::tape::fmt_stamp(out.epochs[i].t)
                ),
            });
        }
        Ok(out)
    }
}
