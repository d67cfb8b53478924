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

    /// The current time of the system clock.
    pub fn now() -> Self {
        let d = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
        UtcNs(d.as_nanos() as i64)
    }

    /// The UTC calendar date and time of day (proleptic Gregorian; no leap seconds).
    pub fn civil(self) -> Civil {
        let secs = self.0.div_euclid(1_000_000_000);
        let (days, sod) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
        // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
        let z = days + 719_468;
        let era = z.div_euclid(146_097);
        let doe = z.rem_euclid(146_097);
        let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
        let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
        let mp = (5 * doy + 2) / 153;
        let day = doy - (153 * mp + 2) / 5 + 1;
        let month = if mp < 10 { mp + 3 } else { mp - 9 };
        let year = yoe + era * 400 + i64::from(month <= 2);
        Civil {
            year,
            month,
            day,
            hour: sod / 3600,
            minute: sod / 60 % 60,
            second: sod % 60,
            nanos: self.0.rem_euclid(1_000_000_000),
            unix_s: secs,
        }
    }

    /// RFC 3339 in UTC, whole seconds (truncated): `2026-12-19T21:20:00Z`.
    pub fn to_rfc3339(self) -> String {
        let c = self.civil();
        format!("{:04}-{:02}-{:02}T{:02}:{:02}:{:02}Z", c.year, c.month, c.day, c.hour, c.minute, c.second)
    }
}

/// A UTC instant as calendar fields ([`UtcNs::civil`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Civil {
    pub year: i64,
    pub month: i64,
    pub day: i64,
    pub hour: i64,
    pub minute: i64,
    pub second: i64,
    pub nanos: i64,
    /// Whole seconds since 1970 (floor).
    pub unix_s: i64,
}

#[cfg(test)]
mod tests {
    use super::UtcNs;

    #[test]
    fn rfc3339_of_known_instants() {
        assert_eq!(UtcNs(0).to_rfc3339(), "1970-01-01T00:00:00Z");
        assert_eq!(UtcNs(1_717_254_000_999_999_999).to_rfc3339(), "2024-06-01T15:00:00Z");
        assert_eq!(UtcNs(951_782_400 * 1_000_000_000).to_rfc3339(), "2000-02-29T00:00:00Z");
        assert_eq!(UtcNs(1_797_715_200 * 1_000_000_000).to_rfc3339(), "2026-12-19T21:20:00Z");
        assert_eq!(UtcNs(-1_000_000_000).to_rfc3339(), "1969-12-31T23:59:59Z");
    }
}
