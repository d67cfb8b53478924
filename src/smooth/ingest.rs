//! Reading what the smoother needs from a tape: the INS epochs (`/ins/imu`, `/ins/fix` and
//! `/ins/velocity` joined on their common header stamp) and the GNSS fixes, in stamp order,
//! with the counts and problems the report lists. A no-fix GNSS message (status −1) is counted
//! and skipped; an INS epoch missing one of its three messages is counted and dropped. When
//! asked (`--ins raw`), also the higher-rate raw IMU of the contract extension
//! (`/ins/imu_raw`, docs/tape-format.md), checked as a whole: a raw record with a gap, out of
//! order, non-finite, of a rate outside 100–2000 Hz or not covering the INS epochs is an error
//! (the raw samples are integrated one after another, so a hole cannot be skipped).
//!
//! Must not: interpolate, filter or correct anything; hold scanner lines.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use crate::ins::strapdown::ImuSample;
use crate::tape::{fmt_stamp, Body, NavSatStatus, ReadOptions, Stream, Tape, TopicNames};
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

/// The raw IMU topic's samples (`/ins/imu_raw`), as recorded and checked.
#[derive(Debug, Clone, Default)]
pub struct RawTopic {
    pub topic: String,
    /// Sensor means over each sample's interval centred on its stamp, body FLU; stamps
    /// strictly increasing, no gap longer than 1.5 nominal periods.
    pub samples: Vec<ImuSample>,
    /// The median step of the first steps, s.
    pub nominal_period_s: f64,
}

/// The documented rate range of the raw IMU topic, Hz.
pub const RAW_RATE_RANGE_HZ: (f64, f64) = (100.0, 2000.0);

/// The nominal period of `stamps` (ascending) as `dovetail inspect` finds it
/// (`tape::inspect::nominal_step_ns`), s; NaN without a step.
pub fn nominal_period_s(stamps: impl Iterator<Item = UtcNs>) -> f64 {
    crate::tape::inspect::nominal_step_ns(stamps.map(|t| t.0)).map_or(f64::NAN, |d| d as f64 * 1e-9)
}

/// What a raw record that cannot be used tells the user to do.
const RAW_ADVICE: &str = "repair the record, or mechanize the /ins/imu means alone with `--imu ins-imu` \
                          (pipelines: `[processing] imu = \"ins_imu\"`)";

impl RawTopic {
    /// Checks the record against the INS `epochs` it is to stand for; `indices` are the
    /// samples' record indices in the tape, `lost` the messages of its topic the reader
    /// dropped (non-finite, undecodable, late).
    fn check(&mut self, path: &Path, indices: &[u64], lost: u64, epochs: &[InsEpoch]) -> Result<(), SmoothError> {
        let topic = self.topic.clone();
        let fail = |what: String| SmoothError::Input {
            path: path.to_path_buf(),
            detail: format!("the raw IMU topic {topic} cannot be mechanized: {what}; {RAW_ADVICE}"),
        };
        let lost_note = if lost > 0 {
            format!(" ({lost} of its messages the tape reader dropped, listed above)")
        } else {
            String::new()
        };
        if self.samples.len() < 2 {
            return Err(fail(format!("it holds {} usable message(s){lost_note}", self.samples.len())));
        }
        let s = &self.samples;
        if let Some(i) = s.iter().position(|x| !x.gyro_flu_radps.iter().chain(&x.accel_flu_mps2).all(|v| v.is_finite()))
        {
            return Err(fail(format!("message {} at {} holds a non-finite value", indices[i], fmt_stamp(s[i].t))));
        }
        if let Some(i) = s.windows(2).position(|w| w[1].t <= w[0].t) {
            return Err(fail(format!(
                "message {} at {} is not after message {} at {}",
                indices[i + 1],
                fmt_stamp(s[i + 1].t),
                indices[i],
                fmt_stamp(s[i].t)
            )));
        }
        let period = nominal_period_s(s.iter().map(|x| x.t));
        let rate = 1.0 / period;
        if !(RAW_RATE_RANGE_HZ.0..=RAW_RATE_RANGE_HZ.1).contains(&rate) {
            return Err(fail(format!(
                "its rate is {rate:.1} Hz (median step {:.3} ms), outside the extension's {}–{} Hz",
                period * 1e3,
                RAW_RATE_RANGE_HZ.0,
                RAW_RATE_RANGE_HZ.1
            )));
        }
        let limit_ns = (1.5 * period * 1e9) as i64;
        let gaps: Vec<usize> = (1..s.len()).filter(|&i| s[i].t.0 - s[i - 1].t.0 > limit_ns).collect();
        if let Some(&i) = gaps.first() {
            return Err(fail(format!(
                "{} gap(s) longer than 1.5 nominal periods ({:.3} ms), the first {:.3} s between message {} at {} and \
                 message {} at {}{lost_note}",
                gaps.len(),
                period * 1e3,
                s[i].t.seconds_since(s[i - 1].t),
                indices[i - 1],
                fmt_stamp(s[i - 1].t),
                indices[i],
                fmt_stamp(s[i].t)
            )));
        }
        // Each sample covers half a period either side of its stamp.
        let half_ns = (0.5 * period * 1e9) as i64;
        let (first, last) = (s[0].t, s[s.len() - 1].t);
        let (e0, e1) = (epochs[0].t, epochs[epochs.len() - 1].t);
        if first.0 - half_ns > e0.0 || last.0 + half_ns < e1.0 {
            return Err(fail(format!(
                "it covers {} to {}, the INS epochs (/ins/imu) {} to {}",
                fmt_stamp(first),
                fmt_stamp(last),
                fmt_stamp(e0),
                fmt_stamp(e1)
            )));
        }
        self.nominal_period_s = period;
        Ok(())
    }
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
    /// The raw IMU topic, when asked for and the tape has messages on it.
    pub raw_topic: Option<RawTopic>,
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

impl GnssFix {
    /// The fix of a `/gnss/fix` message, or the count it is skipped under (a no-fix status,
    /// a non-finite position); the covariance only where the message declares one with
    /// finite, positive variances.
    fn of(m: &crate::tape::NavSatFix, t: UtcNs, index: u64) -> Result<GnssFix, &'static str> {
        if m.status.status <= NavSatStatus::STATUS_NO_FIX {
            return Err("gnss_no_fix");
        }
        if ![m.latitude, m.longitude, m.altitude].iter().all(|v| v.is_finite()) {
            return Err("gnss_invalid");
        }
        let c = &m.position_covariance;
        let declared = m.position_covariance_type > 0 && c.iter().all(|v| v.is_finite());
        let cov = (declared && c[0] > 0.0 && c[4] > 0.0 && c[8] > 0.0).then_some(*c);
        Ok(GnssFix {
            t,
            lat_deg: m.latitude,
            lon_deg: m.longitude,
            height_m: m.altitude,
            status: m.status.status,
            cov_enu_m2: cov,
            index,
        })
    }
}

/// At least two epochs, every one usable (`usable`), or the error naming the tape at `path`.
fn check_epochs(epochs: &[InsEpoch], path: &Path, imu_only: bool) -> Result<(), SmoothError> {
    if epochs.len() < 2 {
        return Err(SmoothError::Input {
            path: path.to_path_buf(),
            detail: format!(
                "the tape holds {} {} INS epochs; at least 2 are needed",
                epochs.len(),
                if imu_only { "IMU" } else { "complete" }
            ),
        });
    }
    match epochs.iter().position(|e| !usable(e, imu_only)) {
        Some(i) => Err(SmoothError::Input {
            path: path.to_path_buf(),
            detail: format!("INS epoch {i} at {} holds a non-finite value", crate::tape::fmt_stamp(epochs[i].t)),
        }),
        None => Ok(()),
    }
}

impl Ingested {
    /// Reads the tape at `path`.
    pub fn read(path: &Path) -> Result<Ingested, SmoothError> {
        Ingested::read_for(path, &TopicNames::default(), false, false)
    }

    /// Reads the tape at `path`; `imu_only`: every `/ins/imu` message is an epoch, with or
    /// without the recorded solution's `/ins/fix` and `/ins/velocity` (NaN where missing) —
    /// what `--ins raw` needs of a tape that carries the raw IMU alone (`dovetail import`
    /// without an INS solution file); `raw_topic`: the `/ins/imu_raw` samples too, checked
    /// (an error when the tape has them but they cannot be mechanized).
    pub fn read_for(
        path: &Path,
        topics: &TopicNames,
        imu_only: bool,
        raw_topic: bool,
    ) -> Result<Ingested, SmoothError> {
        let extensions = if raw_topic { vec![Stream::ImuRaw] } else { Vec::new() };
        let options = ReadOptions { topics: topics.clone(), log_problems: true, extensions, ..ReadOptions::default() };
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
        let mut raw = tape
            .resolution
            .found
            .get(&Stream::ImuRaw)
            .map(|f| RawTopic { topic: f.topic.clone(), ..Default::default() });
        let mut raw_indices: Vec<u64> = Vec::new();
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
                    if m.status.status > NavSatStatus::STATUS_NO_FIX {
                        count(&mut out, "gnss_fix");
                    }
                    match GnssFix::of(m, msg.stamp, msg.index) {
                        Ok(fix) => out.fixes.push(fix),
                        Err(skipped) => count(&mut out, skipped),
                    }
                    continue;
                }
                Body::ImuRaw(m) => {
                    if let Some(r) = raw.as_mut() {
                        count(&mut out, "imu_raw");
                        let v = |v: &crate::tape::Vector3| [v.x, v.y, v.z];
                        r.samples.push(ImuSample {
                            t: msg.stamp,
                            gyro_flu_radps: v(&m.angular_velocity),
                            accel_flu_mps2: v(&m.linear_acceleration),
                        });
                        raw_indices.push(msg.index);
                    }
                    continue;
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
        let raw_lost = raw
            .as_ref()
            .map_or(0, |r| stream.problems().iter().filter(|p| p.topic() == Some(r.topic.as_str())).count() as u64);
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
        check_epochs(&out.epochs, path, imu_only)?;
        // A channel that exists and carries no messages is as if it were absent.
        if let Some(mut r) = raw.filter(|r| !r.samples.is_empty() || raw_lost > 0) {
            r.check(path, &raw_indices, raw_lost, &out.epochs)?;
            out.raw_topic = Some(r);
        }
        Ok(out)
    }
}
