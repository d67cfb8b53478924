//! Synthetic flights for the tape tests and the `tape_read` benchmark: deterministic message
//! values from closed-form functions of the epoch number, so any value can be recomputed.
// Shared with the `tape_read` benchmark, which uses only part of it.
#![allow(dead_code)]

use std::path::Path;

use dovetail::tape::{
    Body, GnssConfig, Header, Imu, MissionConfig, NavSatFix, NavSatStatus, Quaternion, ScanLine, ScannerConfig,
    TapeMetadata, TapeWriter, Twist, TwistStamped, Vector3, WriterOptions,
};
use dovetail::time::UtcNs;

/// 2023-11-14T22:13:20Z, the first stamp of every synthetic flight.
pub const T0: i64 = 1_700_000_000_000_000_000;

/// Rates and length of a synthetic flight.
#[derive(Debug, Clone)]
pub struct Flight {
    pub seconds: f64,
    pub ins_hz: i64,
    pub gnss_hz: i64,
    pub line_hz: i64,
    pub pixels: usize,
    /// GNSS messages are written this late (recorder latency), within the reorder window.
    pub gnss_delay_ns: i64,
}

impl Default for Flight {
    fn default() -> Self {
        Flight { seconds: 10.0, ins_hz: 50, gnss_hz: 1, line_hz: 70, pixels: 256, gnss_delay_ns: 0 }
    }
}

pub fn metadata() -> TapeMetadata {
    let mut m = TapeMetadata {
        scanner: Some(ScannerConfig {
            pixels: 256,
            ifov_rad: 0.0035,
            boresight_roll_rad: 0.001,
            boresight_pitch_rad: -0.0005,
            boresight_yaw_rad: 0.002,
            lever_arm_m: [0.25, 0.0, -0.4],
            saturation_dn: 60000,
        }),
        gnss: Some(GnssConfig { lever_arm_m: [0.1, 0.0, 1.35], sigma_horizontal_m: 0.05, sigma_vertical_m: 0.1 }),
        mission: Some(MissionConfig { name: "synthetic".into(), terrain_height_m: 120.0, utm_epsg: Some(32632) }),
        ..Default::default()
    };
    for (name, values) in [
        ("dovetail.scanner", m.scanner.as_ref().map(|s| s.to_map())),
        ("dovetail.gnss", m.gnss.as_ref().map(|s| s.to_map())),
        ("dovetail.mission", m.mission.as_ref().map(|s| s.to_map())),
    ] {
        m.records.insert(name.to_string(), values.unwrap_or_default());
    }
    m
}

fn stamp(k: i64, hz: i64, offset_ns: i64) -> UtcNs {
    UtcNs(T0 + k * 1_000_000_000 / hz + offset_ns)
}

pub fn imu(k: i64, hz: i64) -> Body {
    let yaw = 0.3 + 1e-4 * k as f64;
    let roll = 0.02 * (k as f64 * 0.01).sin();
    let (sy, cy) = (yaw / 2.0).sin_cos();
    let (sr, cr) = (roll / 2.0).sin_cos();
    let mut cov = [0.0; 9];
    cov[0] = -1.0;
    Body::Imu(Imu {
        header: Header::at(stamp(k, hz, 0), "imu"),
        orientation: Quaternion { x: sr * cy, y: -sr * sy, z: cr * sy, w: cr * cy },
        orientation_covariance: cov,
        angular_velocity: Vector3 { x: 1e-3 * (k as f64 * 0.1).cos(), y: -2e-4, z: 1e-4 * k as f64 % 0.01 },
        angular_velocity_covariance: cov,
        linear_acceleration: Vector3 { x: 0.05, y: -0.01 * (k % 7) as f64, z: 9.806_65 + 1e-3 * (k % 11) as f64 },
        linear_acceleration_covariance: cov,
    })
}

pub fn ins_fix(k: i64, hz: i64) -> Body {
    Body::InsFix(NavSatFix {
        header: Header::at(stamp(k, hz, 0), "imu"),
        status: NavSatStatus { status: 0, service: 1 },
        latitude: 48.1 + 4.5e-6 * k as f64,
        longitude: 11.5 + 1.0e-7 * k as f64,
        altitude: 1520.0 + 0.5 * (k as f64 * 0.01).sin(),
        position_covariance: [0.0; 9],
        position_covariance_type: 0,
    })
}

pub fn velocity(k: i64, hz: i64) -> Body {
    Body::InsVelocity(TwistStamped {
        header: Header::at(stamp(k, hz, 0), "imu"),
        twist: Twist {
            linear: Vector3 { x: 2.0, y: 50.0 + 0.01 * (k % 13) as f64, z: -0.1 },
            angular: Vector3::default(),
        },
    })
}

pub fn gnss(k: i64, hz: i64, status: i8) -> Body {
    let mut cov = [0.0; 9];
    cov[0] = 0.0025;
    cov[4] = 0.0025;
    cov[8] = 0.01;
    Body::GnssFix(NavSatFix {
        header: Header::at(stamp(k, hz, 7_000_000), "gnss"),
        status: NavSatStatus { status, service: 1 },
        latitude: 48.1 + 4.5e-6 * 50.0 * k as f64 + 1e-8,
        longitude: 11.5 + 1.0e-7 * 50.0 * k as f64,
        altitude: 1521.3,
        position_covariance: cov,
        position_covariance_type: 2,
    })
}

pub fn line(k: i64, hz: i64, pixels: usize) -> Body {
    let pixels: Vec<u16> = (0..pixels).map(|i| 1 + ((i as i64 * 37 + k * 11) % 60_000) as u16).collect();
    Body::ScannerLine(ScanLine { header: Header::at(stamp(k, hz, 3_000_000), "scanner"), pixels })
}

impl Flight {
    /// The flight's messages in the order a recorder writes them (by log time = stamp +
    /// latency), with their log times.
    pub fn messages(&self) -> Vec<(Body, u64)> {
        let mut out = Vec::new();
        self.for_each(|b, log| out.push((b, log)));
        out
    }

    /// Calls `f` for every message in write order without holding the flight (for long
    /// benchmark tapes).
    pub fn for_each(&self, mut f: impl FnMut(Body, u64)) {
        let n_ins = (self.seconds * self.ins_hz as f64) as i64;
        let n_gnss = (self.seconds * self.gnss_hz as f64) as i64;
        let n_line = (self.seconds * self.line_hz as f64) as i64;
        // Merge the three clocks by log time.
        let (mut i, mut g, mut l) = (0, 0, 0);
        let ins_t = |i: i64| stamp(i, self.ins_hz, 0).0;
        let gnss_t = |g: i64| stamp(g, self.gnss_hz, 7_000_000).0 + self.gnss_delay_ns;
        let line_t = |l: i64| stamp(l, self.line_hz, 3_000_000).0;
        while i < n_ins || g < n_gnss || l < n_line {
            let ti = if i < n_ins { ins_t(i) } else { i64::MAX };
            let tg = if g < n_gnss { gnss_t(g) } else { i64::MAX };
            let tl = if l < n_line { line_t(l) } else { i64::MAX };
            if ti <= tg && ti <= tl {
                for b in [imu(i, self.ins_hz), ins_fix(i, self.ins_hz), velocity(i, self.ins_hz)] {
                    f(b, ti as u64);
                }
                i += 1;
            } else if tg <= tl {
                f(gnss(g, self.gnss_hz, 2), tg as u64);
                g += 1;
            } else {
                f(line(l, self.line_hz, self.pixels), tl as u64);
                l += 1;
            }
        }
    }

    /// Writes the flight to `path`.
    pub fn write(&self, path: &Path, options: &WriterOptions) {
        let mut w = TapeWriter::create(path, options, &metadata()).expect("create tape");
        self.for_each(|b, log| w.write_recorded_at(&b, log).expect("write message"));
        w.finish().expect("finish tape");
    }
}

/// The bodies sorted as the reader must deliver them: by stamp, ties in file order.
pub fn in_stamp_order(messages: &[(Body, u64)]) -> Vec<Body> {
    let mut indexed: Vec<(i64, usize, &Body)> =
        messages.iter().enumerate().map(|(i, (b, _))| (b.stamp().0, i, b)).collect();
    indexed.sort_by_key(|(s, i, _)| (*s, *i));
    indexed.into_iter().map(|(_, _, b)| b.clone()).collect()
}
