//! The covariance study behind questions 1–3 and the disagreements: the same library call as
//! `dovetail study` (`study::run_study` on the study file and the LASERNAV II parameters the
//! evaluation file names), with look-ups by variant, navaid and fix interval, and the model's
//! modes (`ins::modes`, as `dovetail ins modes` computes them).
//!
//! Must not: change a figure of the study (the evaluation quotes it, so `dovetail study` on the
//! same files prints the same numbers), or keep its timing.

use std::path::{Path, PathBuf};

use super::EvaluateError;
use crate::ins::modes::{summarize, ModeSummary};
use crate::ins::{ErrorModel, LasernavParams, NavPoint};
use crate::study::{run_study, CaseResult, Navaid, StudyConfig, StudyResults};

/// Radians to arc-minutes.
pub const RAD_TO_ARCMIN: f64 = 180.0 / std::f64::consts::PI * 60.0;

/// The study's results with what the questions look up in them.
pub struct StudyFacts {
    pub study_path: PathBuf,
    pub lasernav_path: PathBuf,
    pub config: StudyConfig,
    pub params: LasernavParams,
    pub results: StudyResults,
    pub variants: Vec<String>,
    pub intervals_s: Vec<u32>,
    /// The modes at the study's latitude: parked, and flying east at the study's speed.
    pub modes_stationary: ModeSummary,
    pub modes_moving: ModeSummary,
}

impl StudyFacts {
    /// Runs the study of `study_path` with the parameters of `lasernav_path`.
    pub fn run(study_path: &Path, lasernav_path: &Path) -> Result<StudyFacts, EvaluateError> {
        let config = StudyConfig::load(study_path)?;
        let params = LasernavParams::load(lasernav_path)?;
        let results = run_study(&config, &params)?;
        let model = ErrorModel::new(&params);
        let lat_rad = config.mission.latitude_deg.to_radians();
        let parked = NavPoint { lat_rad, ..Default::default() };
        let moving = NavPoint { lat_rad, v_east_mps: config.mission.speed_mps, ..Default::default() };
        Ok(StudyFacts {
            study_path: study_path.to_path_buf(),
            lasernav_path: lasernav_path.to_path_buf(),
            variants: config.ins.variants.iter().map(|v| v.name.clone()).collect(),
            intervals_s: config.cases.intervals_s.iter().map(|&t| t as u32).collect(),
            modes_stationary: summarize(&model.f(&parked)?),
            modes_moving: summarize(&model.f(&moving)?),
            config,
            params,
            results,
        })
    }

    /// The case of `variant`, `navaid` and fix interval (None: the no-fix case).
    pub fn case(&self, variant: &str, navaid: Navaid, interval_s: Option<u32>) -> Option<&CaseResult> {
        self.results.cases.iter().find(|c| {
            c.variant == variant && c.navaid == navaid && (navaid == Navaid::None || c.interval_s == interval_s)
        })
    }

    /// Largest steady-state position 1σ (radial), m.
    pub fn position_m(&self, variant: &str, navaid: Navaid, interval_s: Option<u32>) -> Option<f64> {
        self.case(variant, navaid, interval_s).map(|c| c.summary.position_max_steady_m)
    }

    /// Largest level-tilt 1σ over the mission, arcmin.
    pub fn tilt_arcmin(&self, variant: &str, navaid: Navaid, interval_s: Option<u32>) -> Option<f64> {
        self.case(variant, navaid, interval_s).map(|c| c.summary.tilt_max_rad * RAD_TO_ARCMIN)
    }

    /// The GNSS fix interval of the study, s.
    pub fn gnss_interval_s(&self) -> u32 {
        self.config.gnss.interval_s as u32
    }

    /// The first variant (the specification's reading: the correct model) and the second (the
    /// reading that reproduces the briefing), by position in the study file.
    pub fn spec_and_briefing(&self) -> (&str, &str) {
        let spec = self.variants.first().map_or("spec", String::as_str);
        let briefing = self.variants.get(1).map_or(spec, String::as_str);
        (spec, briefing)
    }

    /// The slowest fix interval at which `navaid` keeps σ ≤ `limit_m` in `variant`.
    pub fn slowest_meeting(&self, variant: &str, navaid: Navaid, limit_m: f64) -> Option<u32> {
        self.intervals_s
            .iter()
            .copied()
            .filter(|&t| self.position_m(variant, navaid, Some(t)).is_some_and(|p| p <= limit_m))
            .max()
    }

    /// `dovetail study` on the same file.
    pub fn command(&self) -> String {
        format!("dovetail study {} --out DIR/study --json", self.study_path.display())
    }
}
