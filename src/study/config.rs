//! The study file (`STUDY.toml`): mission, alignment, INS variants, navaid figures, cases and
//! report settings, every key with its unit in its name.
//!
//! Parsing is strict — unknown keys, missing keys, wrong types and out-of-range values are
//! errors naming the file and the key (`deny_unknown_fields` everywhere, then
//! [`StudyConfig::validate`]). Must not: run anything, or default a value that changes the
//! answer silently (the only default is the embedded LASERNAV II parameter file).

use crate::FileError;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::StudyError;

/// How the angle random walk figure (°/√h) is turned into a noise intensity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ArwReading {
    /// Correct: rad/√s = °/√h · (π/180) / 60.
    PerRootHour,
    /// The √h-read-as-h slip (÷3600 instead of ÷60): 1/60 of the amplitude. Reproduces the
    /// briefing's position table; kept to show that, not as a model.
    PerHourSlip,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MissionConfig {
    pub latitude_deg: f64,
    pub height_ft: f64,
    pub speed_mps: f64,
    pub duration_h: f64,
    pub transit_out_min: f64,
    pub transit_back_min: f64,
    pub row_length_km: f64,
    pub row_spacing_m: f64,
    pub turn_s: f64,
    /// Straight transit legs are split into pieces this long (F piecewise constant).
    pub transit_piece_s: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AlignmentConfig {
    pub duration_min: f64,
    pub zupt_sigma_mps: f64,
    pub position_sigma_m: f64,
    pub initial_position_sigma_m: f64,
    pub initial_velocity_sigma_mps: f64,
    pub initial_tilt_mrad: f64,
    pub initial_azimuth_deg: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VariantConfig {
    pub name: String,
    pub arw_reading: ArwReading,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InsConfig {
    /// LASERNAV II parameter file, relative to the study file; the embedded copy of
    /// `pipelines/lasernav-ii.toml` when absent.
    pub parameters: Option<PathBuf>,
    pub variants: Vec<VariantConfig>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RetroConfig {
    pub height_ft: f64,
    pub depression_deg: f64,
    pub sigma_height_ft: f64,
    pub sigma_scanner_mrad: f64,
    /// Worst INS tilt 1σ over the mission, RSS'd into the angle error.
    pub sigma_ins_tilt_arcmin: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VorDmeConfig {
    /// Station position relative to the patch centre.
    pub station_north_km: f64,
    pub station_east_km: f64,
    pub dme_sigma_nmi: f64,
    pub bearing_sigma_deg: f64,
    pub cone_radius_m: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GnssConfig {
    pub interval_s: f64,
    pub gps_sigma_ft: f64,
    pub dgps_realtime_sigma_m: f64,
    pub dgps_postprocessed_sigma_m: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CasesConfig {
    pub intervals_s: Vec<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReportConfig {
    /// The position table is the largest sawtooth peak at or after this time.
    pub steady_state_from_h: f64,
    /// … and at or before this time.
    pub steady_state_to_h: f64,
    pub plot_width_px: u32,
    pub plot_height_px: u32,
}

/// A whole study file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyConfig {
    pub mission: MissionConfig,
    pub alignment: AlignmentConfig,
    pub ins: InsConfig,
    pub retroreflector: RetroConfig,
    pub vordme: VorDmeConfig,
    pub gnss: GnssConfig,
    pub cases: CasesConfig,
    pub report: ReportConfig,
    /// Folder of the study file (parameter paths are relative to it); not a key.
    #[serde(skip)]
    pub base_dir: PathBuf,
}

impl StudyConfig {
    /// Reads, parses and validates a study file.
    pub fn load(path: &Path) -> Result<Self, StudyError> {
        let text = std::fs::read_to_string(path).map_err(|e| FileError::read("study file", path, e))?;
        let mut c = Self::parse(&text, &path.display().to_string())?;
        c.base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Ok(c)
    }

    /// Parses and validates study text; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self, StudyError> {
        let c: StudyConfig = toml::from_str(text).map_err(|e| FileError::syntax("study file", file, e))?;
        c.validate(file)?;
        Ok(c)
    }

    /// Range checks, each naming its key.
    pub fn validate(&self, file: &str) -> Result<(), StudyError> {
        let invalid = |key: &str, what: String| {
            StudyError::from(FileError::invalid("study file", file, format!("`{key}` {what}")))
        };
        let bad = |key: &str, value: f64, expected: &str| {
            invalid(key, format!("{value} is out of range (expected {expected})"))
        };
        let m = &self.mission;
        let a = &self.alignment;
        let r = &self.retroreflector;
        let v = &self.vordme;
        let g = &self.gnss;
        let positive: [(&str, f64); 22] = [
            ("mission.speed_mps", m.speed_mps),
            ("mission.duration_h", m.duration_h),
            ("mission.row_length_km", m.row_length_km),
            ("mission.row_spacing_m", m.row_spacing_m),
            ("mission.turn_s", m.turn_s),
            ("mission.transit_piece_s", m.transit_piece_s),
            ("alignment.zupt_sigma_mps", a.zupt_sigma_mps),
            ("alignment.position_sigma_m", a.position_sigma_m),
            ("alignment.initial_position_sigma_m", a.initial_position_sigma_m),
            ("alignment.initial_velocity_sigma_mps", a.initial_velocity_sigma_mps),
            ("alignment.initial_tilt_mrad", a.initial_tilt_mrad),
            ("alignment.initial_azimuth_deg", a.initial_azimuth_deg),
            ("retroreflector.height_ft", r.height_ft),
            ("retroreflector.depression_deg", r.depression_deg),
            ("retroreflector.sigma_height_ft", r.sigma_height_ft),
            ("vordme.dme_sigma_nmi", v.dme_sigma_nmi),
            ("vordme.bearing_sigma_deg", v.bearing_sigma_deg),
            ("gnss.interval_s", g.interval_s),
            ("gnss.gps_sigma_ft", g.gps_sigma_ft),
            ("gnss.dgps_realtime_sigma_m", g.dgps_realtime_sigma_m),
            ("gnss.dgps_postprocessed_sigma_m", g.dgps_postprocessed_sigma_m),
            ("report.steady_state_from_h", self.report.steady_state_from_h + 1.0),
        ];
        for (key, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(bad(key, value, "a finite number > 0"));
            }
        }
        let non_negative: [(&str, f64); 7] = [
            ("mission.height_ft", m.height_ft),
            ("mission.transit_out_min", m.transit_out_min),
            ("mission.transit_back_min", m.transit_back_min),
            ("alignment.duration_min", a.duration_min),
            ("retroreflector.sigma_scanner_mrad", r.sigma_scanner_mrad),
            ("retroreflector.sigma_ins_tilt_arcmin", r.sigma_ins_tilt_arcmin),
            ("vordme.cone_radius_m", v.cone_radius_m),
        ];
        for (key, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(bad(key, value, "a finite number ≥ 0"));
            }
        }
        if !(m.latitude_deg.is_finite() && m.latitude_deg.abs() <= 80.0) {
            return Err(bad("mission.latitude_deg", m.latitude_deg, "|latitude| ≤ 80°"));
        }
        if r.depression_deg > 90.0 {
            return Err(bad("retroreflector.depression_deg", r.depression_deg, "in (0, 90]"));
        }
        if !(m.duration_h <= 48.0) {
            return Err(bad("mission.duration_h", m.duration_h, "≤ 48 h"));
        }
        if self.report.steady_state_from_h > m.duration_h {
            return Err(bad("report.steady_state_from_h", self.report.steady_state_from_h, "≤ mission.duration_h"));
        }
        let to = self.report.steady_state_to_h;
        if !(to.is_finite() && to > self.report.steady_state_from_h && to <= m.duration_h) {
            return Err(bad("report.steady_state_to_h", to, "> report.steady_state_from_h and ≤ mission.duration_h"));
        }
        if self.cases.intervals_s.is_empty() {
            return Err(invalid("cases.intervals_s", "is empty".into()));
        }
        for (i, &t) in self.cases.intervals_s.iter().enumerate() {
            if !(t.is_finite() && t >= 1.0 && t.fract() == 0.0) {
                return Err(bad(&format!("cases.intervals_s[{i}]"), t, "a whole number of seconds ≥ 1"));
            }
        }
        if !(g.interval_s >= 1.0 && g.interval_s.fract() == 0.0) {
            return Err(bad("gnss.interval_s", g.interval_s, "a whole number of seconds ≥ 1"));
        }
        if self.ins.variants.is_empty() {
            return Err(invalid("ins.variants", "is empty".into()));
        }
        let (w, h) = (self.report.plot_width_px, self.report.plot_height_px);
        if !(200..=4000).contains(&w) || !(150..=4000).contains(&h) {
            return Err(invalid(
                "report.plot_width_px/plot_height_px",
                format!("{w}×{h} is out of range (200..4000 × 150..4000)"),
            ));
        }
        Ok(())
    }
}
