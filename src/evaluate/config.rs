//! The evaluation file (`pipelines/evaluation.toml`): which study, LASERNAV II parameters, patch
//! and designs to evaluate, the dovetailing requirement's factor, and the short simulated
//! flights (plan, seed, scanner, wind) of the measured questions.
//!
//! Parsing is strict: an unknown or missing key, a wrong type or a value out of range is a
//! [`FileError`] naming the file and the key; every referenced file must exist (its path is
//! resolved against the evaluation file's folder). Must not: run anything.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::FileError;

const KIND: &str = "evaluation file";

/// `[inputs]`: the files evaluated, relative to the evaluation file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputsSection {
    pub study: PathBuf,
    pub lasernav: PathBuf,
    pub patch: PathBuf,
    pub designs: Vec<PathBuf>,
}

/// `[requirement]`: the dovetailing requirement.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RequirementSection {
    /// Cross-track 1σ × this ≤ the planned border overlap.
    pub sigma_factor: f64,
}

/// The wind of one simulated flight.
#[derive(Debug, Clone, Copy, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct WindSection {
    pub wind_speed_mps: f64,
    pub gust_sigma_mps: f64,
    pub gust_vertical_sigma_mps: f64,
}

/// `[flights]`: the short simulated flights.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightsSection {
    pub plan: PathBuf,
    pub seed: u64,
    pub ins_rate_hz: f64,
    pub pixels: u32,
    pub line_rate_hz: f64,
    pub transit_in_s: f64,
    pub transit_out_s: f64,
    pub georef_pixel_m: f64,
    pub georef_gate_m: f64,
    pub gusts: WindSection,
    pub smooth: WindSection,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct EvaluationFile {
    name: String,
    inputs: InputsSection,
    requirement: RequirementSection,
    flights: FlightsSection,
}

/// A checked evaluation file, every path resolved.
#[derive(Debug, Clone)]
pub struct EvaluationConfig {
    /// The file it came from.
    pub source: PathBuf,
    pub name: String,
    pub inputs: InputsSection,
    pub requirement: RequirementSection,
    pub flights: FlightsSection,
}

impl EvaluationConfig {
    /// Reads and checks an evaluation file.
    pub fn load(path: &Path) -> Result<EvaluationConfig, FileError> {
        let text = std::fs::read_to_string(path).map_err(|e| FileError::read(KIND, path, e))?;
        Self::parse(&text, path)
    }

    /// Parses evaluation TOML; `origin` names it and anchors the relative paths.
    pub fn parse(text: &str, origin: &Path) -> Result<EvaluationConfig, FileError> {
        let file: EvaluationFile = toml::from_str(text).map_err(|e| FileError::syntax(KIND, origin, e))?;
        let dir = origin.parent().unwrap_or(Path::new(""));
        let resolve = |key: &str, p: &Path| -> Result<PathBuf, FileError> {
            let full = dir.join(p);
            if full.is_file() {
                Ok(full)
            } else {
                Err(FileError::invalid(KIND, origin, format!("`{key}`: {} is not a file", full.display())))
            }
        };
        let mut inputs = file.inputs.clone();
        inputs.study = resolve("inputs.study", &file.inputs.study)?;
        inputs.lasernav = resolve("inputs.lasernav", &file.inputs.lasernav)?;
        inputs.patch = resolve("inputs.patch", &file.inputs.patch)?;
        if inputs.designs.is_empty() {
            return Err(FileError::invalid(KIND, origin, "`inputs.designs` is empty: name at least one plan file"));
        }
        for (i, d) in file.inputs.designs.iter().enumerate() {
            inputs.designs[i] = resolve(&format!("inputs.designs[{i}]"), d)?;
        }
        let mut flights = file.flights.clone();
        flights.plan = resolve("flights.plan", &file.flights.plan)?;
        let c = EvaluationConfig {
            source: origin.to_path_buf(),
            name: file.name,
            inputs,
            requirement: file.requirement,
            flights,
        };
        c.check(origin)?;
        Ok(c)
    }

    /// Range checks, each naming its key.
    fn check(&self, origin: &Path) -> Result<(), FileError> {
        let f = &self.flights;
        let ranges: [(&str, f64, f64, f64); 14] = [
            ("requirement.sigma_factor", self.requirement.sigma_factor, 0.5, 10.0),
            ("flights.ins_rate_hz", f.ins_rate_hz, 10.0, 200.0),
            ("flights.pixels", f64::from(f.pixels), 16.0, 4096.0),
            ("flights.line_rate_hz", f.line_rate_hz, 1.0, 1000.0),
            ("flights.transit_in_s", f.transit_in_s, 0.0, 3600.0),
            ("flights.transit_out_s", f.transit_out_s, 0.0, 3600.0),
            ("flights.georef_pixel_m", f.georef_pixel_m, 0.05, 100.0),
            ("flights.georef_gate_m", f.georef_gate_m, 1.0, 1000.0),
            ("flights.gusts.wind_speed_mps", f.gusts.wind_speed_mps, 0.0, 30.0),
            ("flights.gusts.gust_sigma_mps", f.gusts.gust_sigma_mps, 0.0, 10.0),
            ("flights.gusts.gust_vertical_sigma_mps", f.gusts.gust_vertical_sigma_mps, 0.0, 10.0),
            ("flights.smooth.wind_speed_mps", f.smooth.wind_speed_mps, 0.0, 30.0),
            ("flights.smooth.gust_sigma_mps", f.smooth.gust_sigma_mps, 0.0, 10.0),
            ("flights.smooth.gust_vertical_sigma_mps", f.smooth.gust_vertical_sigma_mps, 0.0, 10.0),
        ];
        for (key, value, lo, hi) in ranges {
            if !(value.is_finite() && value >= lo && value <= hi) {
                return Err(FileError::invalid(
                    KIND,
                    origin,
                    format!("`{key}` = {value} is out of range (expected {lo} to {hi})"),
                ));
            }
        }
        Ok(())
    }
}
