//! Writing the imported records as a tape of the contract: `/ins/imu`, `/ins/fix` and
//! `/ins/velocity` on the INS epochs and `/gnss/fix` on the receiver's, merged in stamp order
//! (at one stamp the INS epoch first, as the simulator writes them), the metadata records first
//! (`dovetail.gnss`, `dovetail.mission` when configured, and `dovetail.import` saying where the
//! data came from), no scanner channel; through [`TapeWriter::create`], so the tape appears
//! under its name only when it is complete.
//!
//! Must not: change a value (every conversion happened in the readers).

use std::collections::BTreeMap;
use std::path::Path;

use super::gnss_csv::Fix;
use super::ImportError;
use crate::tape::{
    Body, GnssConfig, Header, Imu, MissionConfig, NavSatFix, NavSatStatus, Quaternion, Stream, TapeMetadata,
    TapeWriter, Twist, TwistStamped, Vector3, WriterOptions,
};
use crate::time::UtcNs;

/// Name of the metadata record an imported tape carries (docs/tape-format.md).
pub const IMPORT_RECORD: &str = "dovetail.import";

/// One INS epoch of the tape: the IMU means and, from a recorded solution, the pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Epoch {
    pub t_ns: i64,
    pub rate_flu_radps: [f64; 3],
    pub force_flu_mps2: [f64; 3],
    /// Position (lat deg, lon deg, height m), ENU velocity m/s and enu_from_body (x, y, z, w).
    pub solution: Option<([f64; 3], [f64; 3], [f64; 4])>,
}

/// What goes on the tape besides the messages.
pub(crate) struct Records {
    pub gnss: GnssConfig,
    pub mission: Option<MissionConfig>,
    pub import: BTreeMap<String, String>,
}

fn vector(v: [f64; 3]) -> Vector3 {
    Vector3 { x: v[0], y: v[1], z: v[2] }
}

/// The three messages of an epoch (no solution: identity orientation, and no fix or velocity).
fn epoch_bodies(e: &Epoch) -> Vec<Body> {
    let stamp = UtcNs(e.t_ns);
    let mut unknown = [0.0; 9];
    unknown[0] = -1.0;
    let q = e.solution.map_or([0.0, 0.0, 0.0, 1.0], |s| s.2);
    let mut out = vec![Body::Imu(Imu {
        header: Header::at(stamp, "imu"),
        orientation: Quaternion { x: q[0], y: q[1], z: q[2], w: q[3] },
        orientation_covariance: unknown,
        angular_velocity: vector(e.rate_flu_radps),
        angular_velocity_covariance: unknown,
        linear_acceleration: vector(e.force_flu_mps2),
        linear_acceleration_covariance: unknown,
    })];
    if let Some((p, v, _)) = e.solution {
        out.push(Body::InsFix(NavSatFix {
            header: Header::at(stamp, "imu"),
            status: NavSatStatus { status: NavSatStatus::STATUS_FIX, service: NavSatStatus::SERVICE_GPS },
            latitude: p[0],
            longitude: p[1],
            altitude: p[2],
            position_covariance: [0.0; 9],
            position_covariance_type: 0,
        }));
        out.push(Body::InsVelocity(TwistStamped {
            header: Header::at(stamp, "enu"),
            twist: Twist { linear: vector(v), angular: Vector3::default() },
        }));
    }
    out
}

/// The `/gnss/fix` message of a fix.
fn fix_body(f: &Fix) -> Body {
    let (cov, ty) = match f.sigma_enu_m {
        Some((s, approximated)) if f.status >= 0 => {
            let mut cov = [0.0; 9];
            for k in 0..3 {
                cov[4 * k] = s[k] * s[k];
            }
            (cov, if approximated { 1 } else { 2 })
        }
        _ => ([0.0; 9], 0),
    };
    Body::GnssFix(NavSatFix {
        header: Header::at(UtcNs(f.t_ns), "gnss_antenna"),
        status: NavSatStatus { status: f.status, service: NavSatStatus::SERVICE_GPS },
        latitude: f.lat_deg,
        longitude: f.lon_deg,
        altitude: f.height_m,
        position_covariance: cov,
        position_covariance_type: ty,
    })
}

/// Writes the tape at `out`: epochs and fixes (each increasing) merged by stamp.
pub(crate) fn write_tape(out: &Path, epochs: &[Epoch], fixes: &[Fix], records: Records) -> Result<(), ImportError> {
    let metadata = TapeMetadata {
        scanner: None,
        gnss: Some(records.gnss),
        mission: records.mission,
        records: [(IMPORT_RECORD.to_string(), records.import)].into(),
    };
    let options = WriterOptions {
        streams: vec![Stream::Imu, Stream::InsFix, Stream::InsVelocity, Stream::GnssFix],
        ..WriterOptions::default()
    };
    let mut tape = TapeWriter::create(out, &options, &metadata)?;
    let (mut e, mut f) = (epochs.iter().peekable(), fixes.iter().peekable());
    loop {
        let epoch_first = match (e.peek(), f.peek()) {
            (Some(a), Some(b)) => a.t_ns <= b.t_ns,
            (Some(_), None) => true,
            (None, Some(_)) => false,
            (None, None) => break,
        };
        if epoch_first {
            let epoch = e.next().expect("peeked");
            for body in epoch_bodies(epoch) {
                tape.write(&body)?;
            }
        } else {
            tape.write(&fix_body(f.next().expect("peeked")))?;
        }
    }
    tape.finish()?;
    Ok(())
}
