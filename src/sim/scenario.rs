//! The scenario file: a TOML description of one simulated flight — which plan to fly and how
//! much of it, the wind, the INS, the GNSS receiver, the scanner, the terrain and the tape —
//! parsed strictly (an unknown key or a bad value is an error naming the key and the file),
//! with every default in one place. A bare plan file is a scenario with every default.
//!
//! Must not: simulate anything, or accept a value that would make the simulation meaningless
//! (non-positive rates, empty intervals, rows the plan does not have). docs/simulator.md
//! documents every key here; keep the two in step.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::SimError;
use crate::ins::LasernavParams;
use crate::plan::{Plan, PlanFile};
use crate::time::UtcNs;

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

/// `[ins]`: rate, LASERNAV II parameters, initial errors, vertical channel.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InsSection {
    /// Output rate of `/ins/*`, Hz.
    pub rate_hz: f64,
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

/// A checked scenario with its plan, every default resolved.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The file it came from (for messages).
    pub source: PathBuf,
    pub name: String,
    pub start: UtcNs,
    /// The plan as flown (terrain height applied), and its file form (written as plan.toml).
    pub plan_file: PlanFile,
    pub plan: Plan,
    pub flight: FlightSection,
    /// Rows flown, resolved: `first_row .. first_row + rows`.
    pub rows: std::ops::Range<usize>,
    pub transit_in_s: f64,
    pub transit_out_s: f64,
    pub wind: WindSection,
    pub ins: InsSection,
    pub lasernav: LasernavParams,
    pub gnss: GnssSection,
    /// Resolved GNSS σ (horizontal, vertical), correlation time and white fraction.
    pub gnss_sigma_m: (f64, f64),
    pub gnss_tau_s: f64,
    pub gnss_white_fraction: f64,
    pub scanner: ScannerSection,
    pub ifov_rad: f64,
    pub tape: TapeSection,
}

fn syntax(path: &Path, e: &toml::de::Error, text: &str) -> SimError {
    let mut message = e.message().trim().replace('\n', " ");
    if let Some(span) = e.span() {
        let start = span.start.min(text.len());
        let line_no = text[..start].matches('\n').count() + 1;
        let line = text.lines().nth(line_no - 1).unwrap_or("").trim();
        message = format!("line {line_no} (`{line}`): {message}");
    }
    SimError::Syntax { path: path.to_path_buf(), message }
}

impl Scenario {
    /// Reads a scenario file, or a plan file (flown with every default).
    pub fn load(path: &Path) -> Result<Scenario, SimError> {
        let text = std::fs::read_to_string(path).map_err(|source| SimError::Read { path: path.into(), source })?;
        Self::from_toml_str(&text, path)
    }

    /// Parses scenario (or plan) TOML; `origin` names it and anchors relative paths.
    pub fn from_toml_str(text: &str, origin: &Path) -> Result<Scenario, SimError> {
        let table: toml::Table = toml::from_str(text).map_err(|e| syntax(origin, &e, text))?;
        let dir = origin.parent().unwrap_or(Path::new(""));
        let (file, plan_path, plan_text) = if table.contains_key("plan") {
            let file: ScenarioFile = toml::from_str(text).map_err(|e| syntax(origin, &e, text))?;
            let plan_path = dir.join(&file.plan);
            let plan_text = std::fs::read_to_string(&plan_path).map_err(|source| SimError::Invalid {
                path: origin.into(),
                key: "plan".into(),
                message: format!("cannot read plan file {}: {source}", plan_path.display()),
            })?;
            (file, plan_path, plan_text)
        } else if table.contains_key("patch") {
            let file = ScenarioFile {
                plan: origin.to_path_buf(),
                name: None,
                start_time_s: None,
                flight: FlightSection::default(),
                wind: WindSection::default(),
                ins: InsSection::default(),
                gnss: GnssSection::default(),
                scanner: ScannerSection::default(),
                terrain: TerrainSection::default(),
                tape: TapeSection::default(),
            };
            (file, origin.to_path_buf(), text.to_string())
        } else {
            return Err(SimError::Invalid {
                path: origin.into(),
                key: "plan".into(),
                message: "missing: a scenario names the plan it flies (`plan = \"plan.toml\"`), \
                          or give a plan file (with a [patch] table) to fly it with every default"
                    .into(),
            });
        };
        resolve(file, origin, dir, &plan_path, &plan_text)
    }
}

struct Check<'a> {
    path: &'a Path,
}

impl Check<'_> {
    fn fail(&self, key: &str, message: String) -> SimError {
        SimError::Invalid { path: self.path.to_path_buf(), key: key.to_string(), message }
    }

    fn positive(&self, key: &str, v: f64) -> Result<f64, SimError> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.fail(key, format!("{v} must be a positive number")))
        }
    }

    fn non_negative(&self, key: &str, v: f64) -> Result<f64, SimError> {
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(self.fail(key, format!("{v} must be zero or positive")))
        }
    }

    fn within(&self, key: &str, v: f64, lo: f64, hi: f64) -> Result<f64, SimError> {
        if v.is_finite() && v >= lo && v <= hi {
            Ok(v)
        } else {
            Err(self.fail(key, format!("{v} must lie in [{lo}, {hi}]")))
        }
    }

    fn finite3(&self, key: &str, v: [f64; 3]) -> Result<(), SimError> {
        if v.iter().all(|x| x.is_finite() && x.abs() <= 100.0) {
            Ok(())
        } else {
            Err(self.fail(key, format!("{v:?} must be three finite numbers of at most 100 m")))
        }
    }
}

fn resolve(
    file: ScenarioFile,
    origin: &Path,
    dir: &Path,
    plan_path: &Path,
    plan_text: &str,
) -> Result<Scenario, SimError> {
    let c = Check { path: origin };
    let mut plan_file = PlanFile::from_toml_str(plan_text, plan_path)?;
    if let Some(h) = file.terrain.height_m {
        plan_file.patch.terrain_height_m = c.within("terrain.height_m", h, -500.0, 9000.0)?;
    }
    let plan = Plan::from_toml_str(&toml::to_string(&plan_file).unwrap_or_default(), plan_path, None)?;
    let start_time_s = file.start_time_s.unwrap_or(DEFAULT_START_TIME_S);
    c.within("start_time_s", start_time_s, 0.0, 2_147_000_000.0)?;

    let f = &file.flight;
    if f.first_row >= plan.rows.len() {
        return Err(c.fail("flight.first_row", format!("{} but the plan has {} rows", f.first_row, plan.rows.len())));
    }
    let rows = f.rows.unwrap_or(plan.rows.len() - f.first_row);
    if rows == 0 || f.first_row + rows > plan.rows.len() {
        let left = plan.rows.len() - f.first_row;
        return Err(c.fail("flight.rows", format!("{rows}: must be 1 to {left} (rows left after first_row)")));
    }
    let half_transit_s = plan.spec.transit_time_h * 3600.0 / 2.0;
    let transit_in_s = c.non_negative("flight.transit_in_s", f.transit_in_s.unwrap_or(half_transit_s))?;
    let transit_out_s = c.non_negative("flight.transit_out_s", f.transit_out_s.unwrap_or(half_transit_s))?;
    if let Some(d) = f.duration_s {
        c.positive("flight.duration_s", d)?;
    }
    c.within("flight.max_bank_deg", f.max_bank_deg, 5.0, 60.0)?;
    c.within("flight.roll_in_s", f.roll_in_s, 0.5, 30.0)?;
    c.within("flight.angle_of_attack_deg", f.angle_of_attack_deg, -5.0, 15.0)?;
    for (k, m) in f.manoeuvres.iter().enumerate() {
        c.non_negative(&format!("flight.manoeuvres[{k}].t_s"), m.t_s)?;
        c.within(&format!("flight.manoeuvres[{k}].duration_s"), m.duration_s, 0.1, 600.0)?;
        for (name, v) in [("roll_deg", m.roll_deg), ("pitch_deg", m.pitch_deg), ("yaw_deg", m.yaw_deg)] {
            c.within(&format!("flight.manoeuvres[{k}].{name}"), v, -60.0, 60.0)?;
        }
    }

    let w = &file.wind;
    c.within("wind.speed_mps", w.speed_mps, 0.0, 0.5 * plan.ground_speed_mps)?;
    c.within("wind.from_deg", w.from_deg, -360.0, 360.0)?;
    c.within("wind.gust_sigma_mps", w.gust_sigma_mps, 0.0, 10.0)?;
    c.within("wind.gust_vertical_sigma_mps", w.gust_vertical_sigma_mps, 0.0, 5.0)?;
    c.positive("wind.gust_period_min_s", w.gust_period_min_s)?;
    if !(w.gust_period_max_s >= w.gust_period_min_s) {
        return Err(c.fail("wind.gust_period_max_s", format!("{} is below gust_period_min_s", w.gust_period_max_s)));
    }
    c.within("wind.gust_components", w.gust_components as f64, 1.0, 64.0)?;
    c.within("wind.gust_response", w.gust_response, 0.0, 1.0)?;
    c.positive("wind.autopilot_radps", w.autopilot_radps)?;

    let i = &file.ins;
    c.within("ins.rate_hz", i.rate_hz, 1.0, 1000.0)?;
    if (1e9 / i.rate_hz).fract() != 0.0 {
        return Err(c.fail("ins.rate_hz", format!("{}: the interval must be a whole number of ns", i.rate_hz)));
    }
    c.within("ins.error_step_s", i.error_step_s, 1.0 / i.rate_hz, 60.0)?;
    for (key, v) in [
        ("ins.initial_position_sigma_m", i.initial_position_sigma_m),
        ("ins.initial_velocity_sigma_mps", i.initial_velocity_sigma_mps),
        ("ins.initial_tilt_sigma_mrad", i.initial_tilt_sigma_mrad),
        ("ins.initial_azimuth_sigma_mrad", i.initial_azimuth_sigma_mrad),
        ("ins.initial_height_sigma_m", i.initial_height_sigma_m),
        ("ins.accel_noise_mps_rs", i.accel_noise_mps_rs),
        ("ins.baro_bias_sigma_m", i.baro_bias_sigma_m),
    ] {
        c.non_negative(key, v)?;
    }
    c.positive("ins.baro_loop_radps", i.baro_loop_radps)?;
    c.within("ins.baro_loop_damping", i.baro_loop_damping, 0.05, 5.0)?;
    c.positive("ins.baro_bias_tau_s", i.baro_bias_tau_s)?;
    let lasernav = match &i.parameters {
        None => LasernavParams::builtin(),
        Some(p) => LasernavParams::load(&dir.join(p))?,
    };

    let g = &file.gnss;
    c.within("gnss.rate_hz", g.rate_hz, 0.01, 100.0)?;
    if (1e9 / g.rate_hz).fract() != 0.0 {
        return Err(c.fail("gnss.rate_hz", format!("{}: the interval must be a whole number of ns", g.rate_hz)));
    }
    c.finite3("gnss.lever_arm_m", g.lever_arm_m)?;
    let (sh, sv, tau, wf) = g.mode.defaults();
    let sigma_h = c.positive("gnss.sigma_horizontal_m", g.sigma_horizontal_m.unwrap_or(sh))?;
    let sigma_v = c.positive("gnss.sigma_vertical_m", g.sigma_vertical_m.unwrap_or(sv))?;
    let gnss_tau_s = c.positive("gnss.correlation_time_s", g.correlation_time_s.unwrap_or(tau))?;
    let gnss_white_fraction = g.white_fraction.unwrap_or(wf);
    c.within("gnss.white_fraction", gnss_white_fraction, 0.0, 1.0)?;
    for (k, [a, b]) in g.dropouts.iter().enumerate() {
        if !(a.is_finite() && b.is_finite() && a < b) {
            return Err(c.fail("gnss.dropouts", format!("interval {k} [{a}, {b}] must have start < end")));
        }
    }
    c.within("gnss.outlier_probability", g.outlier_probability, 0.0, 1.0)?;
    c.positive("gnss.outlier_sigma_m", g.outlier_sigma_m)?;

    let s = &file.scanner;
    c.within("scanner.pixels", s.pixels as f64, 2.0, 16384.0)?;
    let ifov_rad = match s.ifov_rad {
        Some(v) => c.within("scanner.ifov_rad", v, 1e-6, 0.05)?,
        None => 2.0 * (plan.swath_width_m / 2.0 / plan.altitude_agl_m).atan() / s.pixels as f64,
    };
    if ifov_rad * s.pixels as f64 >= 2.6 {
        return Err(c.fail("scanner.ifov_rad", format!("{ifov_rad}: the field of view must stay below 150°")));
    }
    c.within("scanner.line_rate_hz", s.line_rate_hz, 1.0, 2000.0)?;
    for (key, v) in [
        ("scanner.boresight_roll_rad", s.boresight_roll_rad),
        ("scanner.boresight_pitch_rad", s.boresight_pitch_rad),
        ("scanner.boresight_yaw_rad", s.boresight_yaw_rad),
    ] {
        c.within(key, v, -0.2, 0.2)?;
    }
    c.finite3("scanner.lever_arm_m", s.lever_arm_m)?;
    c.within("scanner.saturation_dn", s.saturation_dn as f64, 256.0, 65535.0)?;
    c.non_negative("scanner.noise_dn", s.noise_dn)?;
    c.within("scanner.dark_dn", s.dark_dn, 1.0, s.saturation_dn as f64 / 2.0)?;
    c.within("scanner.white_dn", s.white_dn, s.dark_dn, s.saturation_dn as f64)?;
    c.within("scanner.retro_diameter_m", s.retro_diameter_m, 0.1, 50.0)?;
    c.within("scanner.retro_brightness", s.retro_brightness, 1.0, 1000.0)?;
    c.within("tape.chunk_size_bytes", file.tape.chunk_size_bytes as f64, 4096.0, 1e9)?;

    let name = file.name.clone().unwrap_or_else(|| plan.name.clone());
    Ok(Scenario {
        source: origin.to_path_buf(),
        name,
        start: UtcNs::from_secs_f64(start_time_s),
        plan_file,
        plan,
        rows: f.first_row..f.first_row + rows,
        flight: file.flight.clone(),
        transit_in_s,
        transit_out_s,
        wind: file.wind.clone(),
        ins: file.ins.clone(),
        lasernav,
        gnss: file.gnss.clone(),
        gnss_sigma_m: (sigma_h, sigma_v),
        gnss_tau_s,
        gnss_white_fraction,
        scanner: file.scanner.clone(),
        ifov_rad,
        tape: file.tape,
    })
}
