//! The import file as written: the TOML sections and their defaults (docs/import.md), before
//! `config` checks them. Unknown keys are refused.
//!
//! Must not: check a value (that is `config`).

use std::path::PathBuf;

use serde::Deserialize;

use super::config::{GPS_MINUS_UTC_S, STANDARD_GRAVITY_MPS2};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct File {
    #[serde(default)]
    pub(crate) time: TimeSection,
    pub(crate) imu: ImuSection,
    pub(crate) gnss: GnssSection,
    pub(crate) ins: Option<InsSection>,
    pub(crate) mission: Option<MissionSection>,
}

#[derive(Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct TimeSection {
    pub(crate) format: String,
    pub(crate) gps_week: Option<i64>,
    pub(crate) gps_minus_utc_s: i64,
    pub(crate) offset_s: f64,
}

impl Default for TimeSection {
    fn default() -> Self {
        TimeSection { format: "unix_s".into(), gps_week: None, gps_minus_utc_s: GPS_MINUS_UTC_S, offset_s: 0.0 }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ImuSection {
    pub(crate) file: PathBuf,
    #[serde(default = "default_quantity")]
    pub(crate) quantity: String,
    pub(crate) gyro_unit: String,
    pub(crate) accel_unit: String,
    #[serde(default = "default_frame")]
    pub(crate) frame: String,
    #[serde(default = "default_axes")]
    pub(crate) axes: [String; 3],
    #[serde(default = "default_g")]
    pub(crate) g_mps2: f64,
    #[serde(default)]
    pub(crate) columns: ImuColumns,
}

pub(crate) fn default_quantity() -> String {
    "rates".into()
}
pub(crate) fn default_frame() -> String {
    "FLU".into()
}
pub(crate) fn default_axes() -> [String; 3] {
    ["x".into(), "y".into(), "z".into()]
}
pub(crate) fn default_g() -> f64 {
    STANDARD_GRAVITY_MPS2
}

/// The IMU CSV's column names.
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuColumns {
    pub time: String,
    pub gyro: [String; 3],
    pub accel: [String; 3],
}

impl Default for ImuColumns {
    fn default() -> Self {
        let names = |p: &str| ["x", "y", "z"].map(|a| format!("{p}_{a}"));
        ImuColumns { time: "time_s".into(), gyro: names("gyro"), accel: names("accel") }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct GnssSection {
    pub(crate) file: PathBuf,
    pub(crate) format: Option<String>,
    pub(crate) lever_arm_m: [f64; 3],
    #[serde(default = "default_frame")]
    pub(crate) lever_arm_frame: String,
    pub(crate) sigma_horizontal_m: f64,
    pub(crate) sigma_vertical_m: f64,
    #[serde(default = "default_status")]
    pub(crate) status: String,
    pub(crate) date: Option<String>,
    pub(crate) uere_m: Option<f64>,
    #[serde(default = "default_vertical_ratio")]
    pub(crate) vertical_over_horizontal: f64,
    #[serde(default = "yes")]
    pub(crate) require_checksum: bool,
    #[serde(default)]
    pub(crate) columns: GnssColumns,
}

pub(crate) fn default_status() -> String {
    "standalone".into()
}
pub(crate) fn default_vertical_ratio() -> f64 {
    1.5
}
pub(crate) fn yes() -> bool {
    true
}

/// The GNSS CSV's column names (`sigma_*` and `status` are used when the header has them).
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GnssColumns {
    pub time: String,
    pub lat: String,
    pub lon: String,
    pub height: String,
    pub sigma: [String; 3],
    pub status: String,
}

impl Default for GnssColumns {
    fn default() -> Self {
        GnssColumns {
            time: "time_s".into(),
            lat: "lat_deg".into(),
            lon: "lon_deg".into(),
            height: "height_m".into(),
            sigma: ["sigma_east_m".into(), "sigma_north_m".into(), "sigma_up_m".into()],
            status: "status".into(),
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct InsSection {
    pub(crate) file: PathBuf,
    #[serde(default = "default_velocity_frame")]
    pub(crate) velocity_frame: String,
    #[serde(default = "default_attitude_unit")]
    pub(crate) attitude_unit: String,
    #[serde(default)]
    pub(crate) columns: InsColumns,
}

pub(crate) fn default_velocity_frame() -> String {
    "ENU".into()
}
pub(crate) fn default_attitude_unit() -> String {
    "deg".into()
}

/// The INS solution CSV's column names (velocity east, north, up — or north, east, down with
/// `velocity_frame = "NED"`; attitude roll, pitch, heading).
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InsColumns {
    pub time: String,
    pub lat: String,
    pub lon: String,
    pub height: String,
    pub velocity: [String; 3],
    pub attitude: [String; 3],
}

impl Default for InsColumns {
    fn default() -> Self {
        InsColumns {
            time: "time_s".into(),
            lat: "lat_deg".into(),
            lon: "lon_deg".into(),
            height: "height_m".into(),
            velocity: ["vel_e_mps".into(), "vel_n_mps".into(), "vel_u_mps".into()],
            attitude: ["roll_deg".into(), "pitch_deg".into(), "heading_deg".into()],
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct MissionSection {
    pub(crate) name: Option<String>,
    pub(crate) terrain_height_m: f64,
    pub(crate) utm_epsg: Option<u32>,
}
