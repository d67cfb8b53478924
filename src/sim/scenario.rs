//! The scenario file: a TOML description of one simulated flight — which plan to fly and how
//! much of it, the wind, the INS, the GNSS receiver, the scanner, the terrain and the tape —
//! parsed strictly (an unknown key or a bad value is an error naming the key and the file),
//! with every default in one place. A bare plan file is a scenario with every default.
//!
//! Must not: simulate anything, or accept a value that would make the simulation meaningless
//! (non-positive rates, empty intervals, rows the plan does not have). docs/simulator.md
//! documents every key here; keep the two in step.

use std::path::{Path, PathBuf};

use super::SimError;
use crate::ins::LasernavParams;
use crate::plan::{Plan, PlanFile};
use crate::time::UtcNs;
use crate::FileError;

pub use super::sections::*;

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
    SimError::File(FileError::syntax("scenario file", path, message))
}

impl Scenario {
    /// Reads a scenario file, or a plan file (flown with every default).
    pub fn load(path: &Path) -> Result<Scenario, SimError> {
        let text =
            std::fs::read_to_string(path).map_err(|e| SimError::File(FileError::read("scenario file", path, e)))?;
        Self::from_toml_str(&text, path)
    }

    /// Parses scenario (or plan) TOML; `origin` names it and anchors relative paths.
    pub fn from_toml_str(text: &str, origin: &Path) -> Result<Scenario, SimError> {
        let table: toml::Table = toml::from_str(text).map_err(|e| syntax(origin, &e, text))?;
        let dir = origin.parent().unwrap_or(Path::new(""));
        let (file, plan_path, plan_text) = if table.contains_key("plan") {
            let file: ScenarioFile = toml::from_str(text).map_err(|e| syntax(origin, &e, text))?;
            let plan_path = dir.join(&file.plan);
            let plan_text = std::fs::read_to_string(&plan_path).map_err(|e| {
                let message = format!("cannot read plan file {}: {e}", plan_path.display());
                SimError::File(FileError::invalid("scenario file", origin, format!("`plan`: {message}")))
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
            let message = "missing: a scenario names the plan it flies (`plan = \"plan.toml\"`), \
                           or give a plan file (with a [patch] table) to fly it with every default";
            return Err(SimError::File(FileError::invalid("scenario file", origin, format!("`plan`: {message}"))));
        };
        resolve(file, origin, dir, &plan_path, &plan_text)
    }
}

struct Check<'a> {
    path: &'a Path,
}

impl Check<'_> {
    fn fail(&self, key: &str, message: String) -> SimError {
        SimError::File(FileError::invalid("scenario file", self.path, format!("`{key}`: {message}")))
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

/// The part of the plan flown, resolved from `[flight]`.
struct Flown {
    rows: std::ops::Range<usize>,
    transit_in_s: f64,
    transit_out_s: f64,
}

/// The GNSS error figures, resolved from `[gnss]` and its mode's defaults.
struct GnssFigures {
    sigma_m: (f64, f64),
    tau_s: f64,
    white_fraction: f64,
}

impl Check<'_> {
    /// `[flight]`: the rows flown, the transits, the bank limit and the manoeuvres.
    fn flight(&self, f: &FlightSection, plan: &Plan) -> Result<Flown, SimError> {
        if f.first_row >= plan.rows.len() {
            let message = format!("{} but the plan has {} rows", f.first_row, plan.rows.len());
            return Err(self.fail("flight.first_row", message));
        }
        let rows = f.rows.unwrap_or(plan.rows.len() - f.first_row);
        if rows == 0 || f.first_row + rows > plan.rows.len() {
            let left = plan.rows.len() - f.first_row;
            return Err(self.fail("flight.rows", format!("{rows}: must be 1 to {left} (rows left after first_row)")));
        }
        let half_transit_s = plan.spec.transit_time_h * 3600.0 / 2.0;
        let transit_in_s = self.non_negative("flight.transit_in_s", f.transit_in_s.unwrap_or(half_transit_s))?;
        let transit_out_s = self.non_negative("flight.transit_out_s", f.transit_out_s.unwrap_or(half_transit_s))?;
        if let Some(d) = f.duration_s {
            self.positive("flight.duration_s", d)?;
        }
        self.within("flight.max_bank_deg", f.max_bank_deg, 5.0, 60.0)?;
        self.within("flight.roll_in_s", f.roll_in_s, 0.5, 30.0)?;
        self.within("flight.angle_of_attack_deg", f.angle_of_attack_deg, -5.0, 15.0)?;
        for (k, m) in f.manoeuvres.iter().enumerate() {
            self.non_negative(&format!("flight.manoeuvres[{k}].t_s"), m.t_s)?;
            self.within(&format!("flight.manoeuvres[{k}].duration_s"), m.duration_s, 0.1, 600.0)?;
            for (name, v) in [("roll_deg", m.roll_deg), ("pitch_deg", m.pitch_deg), ("yaw_deg", m.yaw_deg)] {
                self.within(&format!("flight.manoeuvres[{k}].{name}"), v, -60.0, 60.0)?;
            }
        }
        Ok(Flown { rows: f.first_row..f.first_row + rows, transit_in_s, transit_out_s })
    }

    /// `[wind]`: the mean wind (at most half the ground speed) and the gusts.
    fn wind(&self, w: &WindSection, plan: &Plan) -> Result<(), SimError> {
        self.within("wind.speed_mps", w.speed_mps, 0.0, 0.5 * plan.ground_speed_mps)?;
        self.within("wind.from_deg", w.from_deg, -360.0, 360.0)?;
        self.within("wind.gust_sigma_mps", w.gust_sigma_mps, 0.0, 10.0)?;
        self.within("wind.gust_vertical_sigma_mps", w.gust_vertical_sigma_mps, 0.0, 5.0)?;
        self.positive("wind.gust_period_min_s", w.gust_period_min_s)?;
        if !(w.gust_period_max_s >= w.gust_period_min_s) {
            let message = format!("{} is below gust_period_min_s", w.gust_period_max_s);
            return Err(self.fail("wind.gust_period_max_s", message));
        }
        self.within("wind.gust_components", w.gust_components as f64, 1.0, 64.0)?;
        self.within("wind.gust_response", w.gust_response, 0.0, 1.0)?;
        self.positive("wind.autopilot_radps", w.autopilot_radps)?;
        Ok(())
    }

    /// `[ins]`: rates, initial errors, baro loop, IMU errors; the LASERNAV II parameters it
    /// names (relative to `dir`) or the built-in ones.
    fn ins(&self, i: &InsSection, dir: &Path) -> Result<LasernavParams, SimError> {
        self.within("ins.rate_hz", i.rate_hz, 1.0, 1000.0)?;
        if (1e9 / i.rate_hz).fract() != 0.0 {
            return Err(self.fail("ins.rate_hz", format!("{}: the interval must be a whole number of ns", i.rate_hz)));
        }
        self.within("ins.error_step_s", i.error_step_s, 1.0 / i.rate_hz, 60.0)?;
        for (key, v) in [
            ("ins.initial_position_sigma_m", i.initial_position_sigma_m),
            ("ins.initial_velocity_sigma_mps", i.initial_velocity_sigma_mps),
            ("ins.initial_tilt_sigma_mrad", i.initial_tilt_sigma_mrad),
            ("ins.initial_azimuth_sigma_mrad", i.initial_azimuth_sigma_mrad),
            ("ins.initial_height_sigma_m", i.initial_height_sigma_m),
            ("ins.accel_noise_mps_rs", i.accel_noise_mps_rs),
            ("ins.baro_bias_sigma_m", i.baro_bias_sigma_m),
        ] {
            self.non_negative(key, v)?;
        }
        self.positive("ins.baro_loop_radps", i.baro_loop_radps)?;
        self.within("ins.baro_loop_damping", i.baro_loop_damping, 0.05, 5.0)?;
        self.positive("ins.baro_bias_tau_s", i.baro_bias_tau_s)?;
        self.within("ins.imu_rate_hz", i.imu_rate_hz, 2.0 * i.rate_hz, 10_000.0)?;
        let sub_steps = i.imu_rate_hz / i.rate_hz;
        let dt_ns = (1e9 / i.rate_hz).round();
        if (sub_steps - sub_steps.round()).abs() > 1e-9
            || sub_steps.round() % 2.0 != 0.0
            || dt_ns % sub_steps.round() != 0.0
        {
            return Err(self.fail(
                "ins.imu_rate_hz",
                format!(
                    "{}: must be an even multiple of ins.rate_hz ({}) with a whole number of ns per IMU interval",
                    i.imu_rate_hz, i.rate_hz
                ),
            ));
        }
        if i.raw_topic && i.errors != InsErrorsKey::Strapdown {
            return Err(self.fail(
                "ins.raw_topic",
                "needs ins.errors = \"strapdown\" (the linear model has no IMU samples)".into(),
            ));
        }
        if i.raw_topic {
            let (lo, hi) = crate::smooth::ingest::RAW_RATE_RANGE_HZ;
            self.within("ins.imu_rate_hz", i.imu_rate_hz, lo, hi)?;
        }
        self.within("ins.gyro_error_scale", i.gyro_error_scale, 0.0, 100.0)?;
        self.within("ins.accel_error_scale", i.accel_error_scale, 0.0, 100.0)?;
        self.within("ins.accel_frame_skew_ms", i.accel_frame_skew_ms, -50.0, 50.0)?;
        for (key, v) in [
            ("ins.gyro_in_run_sigma_dph", i.gyro_in_run_sigma_dph),
            ("ins.accel_in_run_sigma_ug", i.accel_in_run_sigma_ug),
            ("ins.accel_bias_ug", i.accel_bias_ug),
            ("ins.accel_scale_factor_ppm", i.accel_scale_factor_ppm),
            ("ins.accel_misalignment_urad", i.accel_misalignment_urad),
            ("ins.alignment_tilt_residual_mrad", i.alignment_tilt_residual_mrad),
            ("ins.alignment_azimuth_residual_mrad", i.alignment_azimuth_residual_mrad),
        ] {
            self.within(key, v, 0.0, 1000.0)?;
        }
        self.positive("ins.gyro_in_run_tau_s", i.gyro_in_run_tau_s)?;
        self.positive("ins.accel_in_run_tau_s", i.accel_in_run_tau_s)?;
        if !(2..=3).contains(&i.baro_loop_order) {
            return Err(self.fail("ins.baro_loop_order", format!("{}: must be 2 or 3", i.baro_loop_order)));
        }
        self.within("ins.height_datum_offset_m", i.height_datum_offset_m, -1000.0, 1000.0)?;
        Ok(match &i.parameters {
            None => LasernavParams::builtin(),
            Some(p) => LasernavParams::load(&dir.join(p))?,
        })
    }

    /// `[gnss]`: rate, lever arm, the error figures (the mode's defaults where not given),
    /// dropouts and outliers.
    fn gnss(&self, g: &GnssSection) -> Result<GnssFigures, SimError> {
        self.within("gnss.rate_hz", g.rate_hz, 0.01, 100.0)?;
        if (1e9 / g.rate_hz).fract() != 0.0 {
            return Err(self.fail("gnss.rate_hz", format!("{}: the interval must be a whole number of ns", g.rate_hz)));
        }
        self.finite3("gnss.lever_arm_m", g.lever_arm_m)?;
        let (sh, sv, tau, wf) = g.mode.defaults();
        let sigma_h = self.positive("gnss.sigma_horizontal_m", g.sigma_horizontal_m.unwrap_or(sh))?;
        let sigma_v = self.positive("gnss.sigma_vertical_m", g.sigma_vertical_m.unwrap_or(sv))?;
        let tau_s = self.positive("gnss.correlation_time_s", g.correlation_time_s.unwrap_or(tau))?;
        let white_fraction = g.white_fraction.unwrap_or(wf);
        self.within("gnss.white_fraction", white_fraction, 0.0, 1.0)?;
        for (k, [a, b]) in g.dropouts.iter().enumerate() {
            if !(a.is_finite() && b.is_finite() && a < b) {
                return Err(self.fail("gnss.dropouts", format!("interval {k} [{a}, {b}] must have start < end")));
            }
        }
        self.within("gnss.outlier_probability", g.outlier_probability, 0.0, 1.0)?;
        self.positive("gnss.outlier_sigma_m", g.outlier_sigma_m)?;
        Ok(GnssFigures { sigma_m: (sigma_h, sigma_v), tau_s, white_fraction })
    }

    /// `[scanner]`: geometry, boresight, timing and radiometry; returns the IFOV, rad (by
    /// default the plan's swath over the pixels).
    fn scanner(&self, s: &ScannerSection, plan: &Plan) -> Result<f64, SimError> {
        self.within("scanner.pixels", s.pixels as f64, 2.0, 16384.0)?;
        let ifov_rad = match s.ifov_rad {
            Some(v) => self.within("scanner.ifov_rad", v, 1e-6, 0.05)?,
            None => 2.0 * (plan.swath_width_m / 2.0 / plan.altitude_agl_m).atan() / s.pixels as f64,
        };
        if ifov_rad * s.pixels as f64 >= 2.6 {
            return Err(self.fail("scanner.ifov_rad", format!("{ifov_rad}: the field of view must stay below 150°")));
        }
        self.within("scanner.line_rate_hz", s.line_rate_hz, 1.0, 2000.0)?;
        for (key, v) in [
            ("scanner.boresight_roll_rad", s.boresight_roll_rad),
            ("scanner.boresight_pitch_rad", s.boresight_pitch_rad),
            ("scanner.boresight_yaw_rad", s.boresight_yaw_rad),
        ] {
            self.within(key, v, -0.2, 0.2)?;
        }
        for v in s.boresight_error_rad {
            self.within("scanner.boresight_error_rad", v, -0.05, 0.05)?;
        }
        self.within("scanner.stamp_delay_s", s.stamp_delay_s, -0.5, 0.5)?;
        self.finite3("scanner.lever_arm_m", s.lever_arm_m)?;
        self.within("scanner.saturation_dn", s.saturation_dn as f64, 256.0, 65535.0)?;
        self.non_negative("scanner.noise_dn", s.noise_dn)?;
        self.within("scanner.dark_dn", s.dark_dn, 1.0, s.saturation_dn as f64 / 2.0)?;
        self.within("scanner.white_dn", s.white_dn, s.dark_dn, s.saturation_dn as f64)?;
        self.within("scanner.retro_diameter_m", s.retro_diameter_m, 0.1, 50.0)?;
        self.within("scanner.retro_brightness", s.retro_brightness, 1.0, 1000.0)?;
        Ok(ifov_rad)
    }
}

/// Checks `file` section by section (in the order of the file's documentation, so the first
/// error reported is always the same) and resolves it against its plan.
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
    let flown = c.flight(&file.flight, &plan)?;
    c.wind(&file.wind, &plan)?;
    let lasernav = c.ins(&file.ins, dir)?;
    let gnss = c.gnss(&file.gnss)?;
    let ifov_rad = c.scanner(&file.scanner, &plan)?;
    c.within("tape.chunk_size_bytes", file.tape.chunk_size_bytes as f64, 4096.0, 1e9)?;

    let name = file.name.clone().unwrap_or_else(|| plan.name.clone());
    Ok(Scenario {
        source: origin.to_path_buf(),
        name,
        start: UtcNs::from_secs_f64(start_time_s),
        plan_file,
        plan,
        rows: flown.rows,
        flight: file.flight,
        transit_in_s: flown.transit_in_s,
        transit_out_s: flown.transit_out_s,
        wind: file.wind,
        ins: file.ins,
        lasernav,
        gnss: file.gnss,
        gnss_sigma_m: gnss.sigma_m,
        gnss_tau_s: gnss.tau_s,
        gnss_white_fraction: gnss.white_fraction,
        scanner: file.scanner,
        ifov_rad,
        tape: file.tape,
    })
}
