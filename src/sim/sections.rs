//! The sections of a scenario file as written — `[flight]`, `[wind]`, `[ins]`, `[gnss]`,
//! `[scanner]`, `[terrain]`, `[tape]` — each with its defaults (`Default`) and unknown keys
//! refused by serde. `scenario` checks them and resolves what depends on the plan.
//!
//! Must not: check values against each other or the plan (that is `scenario`), or read files.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// Default start of the flight: 2024-06-01T15:00:00Z, UTC seconds since 1970.
pub const DEFAULT_START_TIME_S: f64 = 1_717_254_000.0;

/// A scenario file as written. `plan` is relative to the scenario file's folder.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    pub plan: PathBuf,
    pub name: Option<String>,
    pub start_time_s: Option<f64>,
    #[serde(default)]
    pub flight: FlightSection,
    #[serde(default)]
    pub wind: WindSection,
    #[serde(default)]
    pub ins: InsSection,
    #[serde(default)]
    pub gnss: GnssSection,
    #[serde(default)]
    pub scanner: ScannerSection,
    #[serde(default)]
    pub terrain: TerrainSection,
    #[serde(default)]
    pub tape: TapeSection,
}

/// `[flight]`: how much of the plan is flown, and how.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FlightSection {
    /// Index (flight order) of the first row flown.
    pub first_row: usize,
    /// Rows flown (default: every row from `first_row`).
    pub rows: Option<usize>,
    /// Straight transit before the first row, s (default: half the plan's transit time).
    pub transit_in_s: Option<f64>,
    /// Straight transit after the last row, s (default: half the plan's transit time).
    pub transit_out_s: Option<f64>,
    /// Stop the flight after this long, s (default: fly the whole path).
    pub duration_s: Option<f64>,
    /// Bank limit of the end-of-row turns, degrees.
    pub max_bank_deg: f64,
    /// Duration of a bank-in or bank-out (roll) transition in the turns, s.
    pub roll_in_s: f64,
    /// Angle of attack: body x above the air-relative velocity, degrees.
    pub angle_of_attack_deg: f64,
    /// Attitude manoeuvres added to the coordinated attitude (default: none).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub manoeuvres: Vec<Manoeuvre>,
}

/// One sharp attitude manoeuvre: a disturbance of roll, pitch and yaw added to the truth
/// attitude over `[t_s, t_s + duration_s]`, rising from zero to its peak at mid-window and back
/// with zero rate and acceleration at both ends (the bump 64u³(1−u)³). The path is unchanged:
/// only the body turns, so the scanner's lines fold over each other and open gaps.
///
/// # Units
/// Seconds from the start of the flight; peak angles in degrees, aircraft convention (roll
/// right wing down, pitch nose up, yaw nose right), applied in the body axes yaw·pitch·roll.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manoeuvre {
    pub t_s: f64,
    pub duration_s: f64,
    #[serde(default)]
    pub roll_deg: f64,
    #[serde(default)]
    pub pitch_deg: f64,
    #[serde(default)]
    pub yaw_deg: f64,
}

impl Default for FlightSection {
    fn default() -> Self {
        FlightSection {
            first_row: 0,
            rows: None,
            transit_in_s: None,
            transit_out_s: None,
            duration_s: None,
            max_bank_deg: 25.0,
            roll_in_s: 5.0,
            angle_of_attack_deg: 2.5,
            manoeuvres: Vec::new(),
        }
    }
}

/// `[wind]`: mean wind and gusts.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WindSection {
    /// Mean wind speed, m/s.
    pub speed_mps: f64,
    /// Direction the wind blows from, degrees clockwise from true north.
    pub from_deg: f64,
    /// Horizontal gust 1σ per axis, m/s.
    pub gust_sigma_mps: f64,
    /// Vertical gust 1σ, m/s.
    pub gust_vertical_sigma_mps: f64,
    /// Shortest and longest gust period, s.
    pub gust_period_min_s: f64,
    pub gust_period_max_s: f64,
    /// Sinusoidal components per axis.
    pub gust_components: usize,
    /// Fraction of a gust's velocity the aircraft follows before the autopilot corrects.
    pub gust_response: f64,
    /// Autopilot bandwidth: the track correction's corner frequency, rad/s.
    pub autopilot_radps: f64,
}

impl Default for WindSection {
    fn default() -> Self {
        WindSection {
            speed_mps: 6.0,
            from_deg: 300.0,
            gust_sigma_mps: 1.5,
            gust_vertical_sigma_mps: 0.6,
            gust_period_min_s: 4.0,
            gust_period_max_s: 90.0,
            gust_components: 8,
            gust_response: 0.5,
            autopilot_radps: 0.1,
        }
    }
}

/// How the recorded INS solution is made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InsErrorsKey {
    /// A strapdown navigator mechanizing an erroneous IMU along the truth (`strapdown.rs`).
    Strapdown,
    /// The truth plus a sample function of the linear LASERNAV II error model
    /// (`ins_error.rs`), for comparisons with the covariance study.
    Linear,
}

/// `[ins]`: rate, LASERNAV II parameters, initial errors, vertical channel.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InsSection {
    /// Output rate of `/ins/*`, Hz.
    pub rate_hz: f64,
    /// How the INS solution is made (default: strapdown).
    pub errors: InsErrorsKey,
    /// Strapdown: IMU sample and mechanization rate, Hz (an even multiple of `rate_hz`).
    pub imu_rate_hz: f64,
    /// Strapdown: also write every IMU sample on the raw IMU topic `/ins/imu_raw` (the
    /// contract extension of docs/tape-format.md; `imu_rate_hz` then within 100–2000 Hz).
    pub raw_topic: bool,
    /// Strapdown: multipliers of the gyro drift terms (bias, in-run, ARW) and of the
    /// accelerometer bias terms of the parameter file.
    pub gyro_error_scale: f64,
    pub accel_error_scale: f64,
    /// Strapdown: in-run gyro drift (Gauss–Markov), 1σ °/h and correlation time s.
    pub gyro_in_run_sigma_dph: f64,
    pub gyro_in_run_tau_s: f64,
    /// Strapdown: accelerometer bias (1σ µg), scale factor (1σ ppm) and misalignment (1σ µrad
    /// per off-diagonal element), the same on the three body axes.
    pub accel_bias_ug: f64,
    pub accel_scale_factor_ppm: f64,
    pub accel_misalignment_urad: f64,
    /// Strapdown: in-run accelerometer bias (Gauss–Markov), 1σ µg and correlation time s.
    pub accel_in_run_sigma_ug: f64,
    pub accel_in_run_tau_s: f64,
    /// Strapdown: the frame skew of the recorded specific force, ms: each sample's force is
    /// expressed in the body frame of τ before the one its rates integrate to, f += τ·(ω × f)
    /// (a recorder or simulator that rotates the force with its interval's starting attitude
    /// has half the interval; a physical accelerometer 0, the default).
    pub accel_frame_skew_ms: f64,
    /// Strapdown: alignment residuals on top of the levelling and gyrocompass errors, 1σ mrad.
    pub alignment_tilt_residual_mrad: f64,
    pub alignment_azimuth_residual_mrad: f64,
    /// Strapdown: order of the baro-inertial loop (2 or 3).
    pub baro_loop_order: u8,
    /// Strapdown: the barometric (INS) height datum minus the ellipsoidal height, m.
    pub height_datum_offset_m: f64,
    /// LASERNAV II parameter file, relative to the scenario (default: the committed
    /// `pipelines/lasernav-ii.toml`, embedded).
    pub parameters: Option<PathBuf>,
    /// Step of the error-model propagation, s.
    pub error_step_s: f64,
    /// Initial 1σ errors at the start of the flight.
    pub initial_position_sigma_m: f64,
    pub initial_velocity_sigma_mps: f64,
    pub initial_tilt_sigma_mrad: f64,
    pub initial_azimuth_sigma_mrad: f64,
    pub initial_height_sigma_m: f64,
    /// White accelerometer noise on the IMU output, m/s/√s (velocity random walk).
    pub accel_noise_mps_rs: f64,
    /// Baro-inertial loop: natural frequency (rad/s) and damping.
    pub baro_loop_radps: f64,
    pub baro_loop_damping: f64,
    /// Baro bias: steady 1σ (m) and correlation time (s).
    pub baro_bias_sigma_m: f64,
    pub baro_bias_tau_s: f64,
}

impl Default for InsSection {
    fn default() -> Self {
        InsSection {
            rate_hz: 50.0,
            errors: InsErrorsKey::Strapdown,
            imu_rate_hz: 200.0,
            raw_topic: false,
            gyro_error_scale: 1.0,
            accel_error_scale: 1.0,
            gyro_in_run_sigma_dph: 0.002,
            gyro_in_run_tau_s: 3600.0,
            accel_bias_ug: 50.0,
            accel_scale_factor_ppm: 5.0,
            accel_misalignment_urad: 20.0,
            accel_in_run_sigma_ug: 0.0,
            accel_in_run_tau_s: 600.0,
            accel_frame_skew_ms: 0.0,
            alignment_tilt_residual_mrad: 0.01,
            alignment_azimuth_residual_mrad: 0.1,
            baro_loop_order: 3,
            height_datum_offset_m: 0.0,
            parameters: None,
            error_step_s: 1.0,
            initial_position_sigma_m: 1.0,
            initial_velocity_sigma_mps: 0.01,
            initial_tilt_sigma_mrad: 0.06,
            initial_azimuth_sigma_mrad: 0.3,
            initial_height_sigma_m: 1.0,
            accel_noise_mps_rs: 1e-4,
            baro_loop_radps: 0.05,
            baro_loop_damping: 0.7,
            baro_bias_sigma_m: 20.0 * 0.3048,
            baro_bias_tau_s: 3600.0,
        }
    }
}

/// GNSS operating mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GnssMode {
    /// Post-processed differential GPS: 5 cm (status 2, GBAS).
    PostProcessed,
    /// Real-time differential GPS: 5 m (status 2, GBAS).
    RealTime,
    /// Standalone GPS: 30 ft (status 0).
    Standalone,
    /// No receiver: the `/gnss/fix` channel exists and stays empty.
    None,
}

impl GnssMode {
    /// (horizontal σ per axis, vertical σ, correlation time s, white fraction) of the mode.
    /// Post-processed carrier-phase DGPS is mostly white (receiver noise, fast multipath) with
    /// a quarter of the variance in slow residuals (troposphere, ambiguity-fixing biases): 2.5
    /// cm per axis over τ = 300 s. Code DGPS and standalone fixes are dominated by slow errors.
    pub fn defaults(self) -> (f64, f64, f64, f64) {
        match self {
            GnssMode::PostProcessed => (0.05, 0.08, 300.0, 0.75),
            GnssMode::RealTime => (5.0, 7.5, 120.0, 0.2),
            GnssMode::Standalone | GnssMode::None => (9.144, 14.0, 300.0, 0.2),
        }
    }

    /// `status.status` of a valid fix.
    pub fn status(self) -> i8 {
        match self {
            GnssMode::PostProcessed | GnssMode::RealTime => 2,
            GnssMode::Standalone | GnssMode::None => 0,
        }
    }
}

/// What the receiver records during a dropout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DropoutStyle {
    /// A message with `status.status` −1 (no fix) at every fix time.
    NoFix,
    /// No message at all.
    Missing,
}

/// `[gnss]`: the receiver and its errors.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GnssSection {
    pub mode: GnssMode,
    pub rate_hz: f64,
    /// Antenna phase centre from the IMU reference point, body FLU, m.
    pub lever_arm_m: [f64; 3],
    /// 1σ per horizontal axis and vertical, m (default: by mode).
    pub sigma_horizontal_m: Option<f64>,
    pub sigma_vertical_m: Option<f64>,
    /// Correlation time of the Gauss–Markov error, s (default: by mode).
    pub correlation_time_s: Option<f64>,
    /// Fraction of the error variance that is white (the rest is Gauss–Markov; default: by mode).
    pub white_fraction: Option<f64>,
    /// Dropout intervals `[start_s, end_s]`, seconds from the start of the flight.
    pub dropouts: Vec<[f64; 2]>,
    pub dropout_style: DropoutStyle,
    /// Probability that a fix is an outlier, and the outliers' 1σ per axis, m.
    pub outlier_probability: f64,
    pub outlier_sigma_m: f64,
    /// Fix times (s from the start) forced to be outliers.
    pub outliers_at_s: Vec<f64>,
}

impl Default for GnssSection {
    fn default() -> Self {
        GnssSection {
            mode: GnssMode::PostProcessed,
            rate_hz: 1.0,
            lever_arm_m: [0.0, 0.0, 1.2],
            sigma_horizontal_m: None,
            sigma_vertical_m: None,
            correlation_time_s: None,
            white_fraction: None,
            dropouts: Vec::new(),
            dropout_style: DropoutStyle::NoFix,
            outlier_probability: 0.0,
            outlier_sigma_m: 30.0,
            outliers_at_s: Vec::new(),
        }
    }
}

/// `[scanner]`: the line scanner.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScannerSection {
    pub pixels: u32,
    /// Angle between samples, rad (default: the plan's swath over `pixels`).
    pub ifov_rad: Option<f64>,
    pub line_rate_hz: f64,
    pub boresight_roll_rad: f64,
    pub boresight_pitch_rad: f64,
    pub boresight_yaw_rad: f64,
    /// How far the scanner's true mounting is off the boresight the tape records (roll, pitch,
    /// yaw added to the recorded angles), rad: a calibration error for the global calibration
    /// to find.
    pub boresight_error_rad: [f64; 3],
    /// How late each line is stamped after its exposure, s: a recorder latency for the global
    /// calibration to find.
    pub stamp_delay_s: f64,
    /// Scanner origin from the IMU reference point, body FLU, m.
    pub lever_arm_m: [f64; 3],
    pub saturation_dn: u16,
    /// Sensor (read) noise 1σ, DN.
    pub noise_dn: f64,
    /// Dark level and the DN of a white (albedo 1) ground.
    pub dark_dn: f64,
    pub white_dn: f64,
    /// Retroreflector disc diameter, m, and its radiance in units of `saturation_dn` (a
    /// sample covered by more than 1/brightness of its area saturates).
    pub retro_diameter_m: f64,
    pub retro_brightness: f64,
}

impl Default for ScannerSection {
    fn default() -> Self {
        ScannerSection {
            pixels: 256,
            ifov_rad: None,
            line_rate_hz: 70.0,
            boresight_roll_rad: 0.0,
            boresight_pitch_rad: 0.0,
            boresight_yaw_rad: 0.0,
            boresight_error_rad: [0.0; 3],
            stamp_delay_s: 0.0,
            lever_arm_m: [0.4, 0.0, -0.3],
            saturation_dn: 60_000,
            noise_dn: 25.0,
            dark_dn: 400.0,
            white_dn: 30_000.0,
            retro_diameter_m: 3.5,
            retro_brightness: 3.0,
        }
    }
}

/// `[terrain]`: the flat terrain.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TerrainSection {
    /// Ellipsoidal height of the terrain, m (default: the plan's).
    pub height_m: Option<f64>,
}

/// Chunk compression of the tape.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CompressionKey {
    None,
    Zstd,
    Lz4,
}

/// `[tape]`: container options.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TapeSection {
    pub compression: CompressionKey,
    pub chunk_size_bytes: u64,
}

impl Default for TapeSection {
    fn default() -> Self {
        TapeSection { compression: CompressionKey::Zstd, chunk_size_bytes: 1 << 20 }
    }
}
