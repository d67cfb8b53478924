//! One time type for the whole crate: UTC nanoseconds since 1970 (ROS time, as in a tape's
//! `header.stamp`). Conversion to GPS week-seconds happens only at export.
//!
//! Must not: carry a time zone, or silently mix GPS and UTC seconds.

use serde::{Deserialize, Serialize};

/// A UTC instant as whole nanoseconds since 1970-01-01T00:00:00Z.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct UtcNs(pub i64);

impl UtcNs {
    /// From a ROS `builtin_interfaces/Time` (sec, nanosec).
    pub fn from_sec_nanosec(sec: i32, nanosec: u32) -> Self {
        UtcNs(sec as i64 * 1_000_000_000 + nanosec as i64)
    }

    /// Seconds since 1970 as f64 (the `time_s` column of the outputs contract).
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 * 1e-9
    }

    /// From seconds since 1970, rounded to the nearest nanosecond.
    pub fn from_secs_f64(time_s: f64) -> Self {
        UtcNs((time_s * 1e9).round() as i64)
    }

    /// Signed difference `self - earlier` in seconds.
    pub fn seconds_since(self, earlier: UtcNs) -> f64 {
        (self.0 - earlier.0) as f64 * 1e-9
    }
}
