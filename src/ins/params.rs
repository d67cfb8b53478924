//! LASERNAV II parameters: the committed `pipelines/lasernav-ii.toml`, every key with its unit
//! in its name, and their conversion to SI.
//!
//! The file is embedded as the default ([`LasernavParams::builtin`]), so the study and the
//! tests use exactly the committed numbers. Parsing rejects unknown and missing keys and
//! negative or non-finite values, naming the file and the key. Must not: apply any model
//! choice — how a parameter enters P0 or Qc is decided in [`super::model`].

use crate::FileError;
use std::path::Path;

use serde::Deserialize;

use super::{InsError, GRAVITY_MPS2};

/// The committed parameter file, embedded.
pub const BUILTIN_TOML: &str = include_str!("../../pipelines/lasernav-ii.toml");

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Gyro error sources, 1σ.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GyroParams {
    pub bias_x_dph: f64,
    pub bias_y_dph: f64,
    pub bias_z_dph: f64,
    pub arw_x_dprh: f64,
    pub arw_y_dprh: f64,
    pub arw_z_dprh: f64,
    pub scale_factor_ppm: f64,
    pub orthogonality_urad: f64,
    pub misalignment_urad: f64,
}

/// Accelerometer error sources, 1σ.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AccelerometerParams {
    pub bias_x_ug: f64,
    pub bias_y_ug: f64,
    pub bias_z_ug: f64,
    pub nonlinearity_x_ug: f64,
    pub nonlinearity_y_ug: f64,
    pub nonlinearity_z_ug: f64,
    pub scale_factor_x_ppm: f64,
    pub scale_factor_y_ppm: f64,
    pub scale_factor_z_ppm: f64,
    pub orthogonality_x_urad: f64,
    pub orthogonality_y_urad: f64,
    pub orthogonality_z_urad: f64,
}

/// The whole LASERNAV II error budget.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LasernavParams {
    pub gyro: GyroParams,
    pub accelerometer: AccelerometerParams,
}

/// Gyro drift (°/h) to rad/s.
pub fn dph_to_radps(v_dph: f64) -> f64 {
    v_dph * DEG / 3600.0
}

/// Angle random walk (°/√h) to rad/√s: divide by √3600 = 60, not by 3600.
pub fn dprh_to_rad_per_rs(v_dprh: f64) -> f64 {
    v_dprh * DEG / 60.0
}

/// Micro-g to m/s² with the briefing's g.
pub fn ug_to_mps2(v_ug: f64) -> f64 {
    v_ug * 1e-6 * GRAVITY_MPS2
}

impl LasernavParams {
    /// The committed parameter file.
    pub fn builtin() -> Self {
        // The embedded file is part of the source; its tests prove it parses.
        Self::parse(BUILTIN_TOML, "pipelines/lasernav-ii.toml (embedded)").unwrap_or_else(|e| panic!("{e}"))
    }

    /// Reads and validates a parameter file.
    pub fn load(path: &Path) -> Result<Self, InsError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| FileError::read("LASERNAV parameter file", path, e))?;
        Self::parse(&text, &file)
    }

    /// Parses and validates parameter text; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self, InsError> {
        let p: LasernavParams =
            toml::from_str(text).map_err(|e| FileError::syntax("LASERNAV parameter file", file, e))?;
        for (key, value) in p.entries() {
            if !value.is_finite() || value < 0.0 {
                let detail = format!("`{key}` = {value}: must be a finite 1-sigma value ≥ 0");
                return Err(FileError::invalid("LASERNAV parameter file", file, detail).into());
            }
        }
        Ok(p)
    }

    /// Every parameter as (key, value), for validation and reports.
    pub fn entries(&self) -> Vec<(&'static str, f64)> {
        let g = &self.gyro;
        let a = &self.accelerometer;
        vec![
            ("gyro.bias_x_dph", g.bias_x_dph),
            ("gyro.bias_y_dph", g.bias_y_dph),
            ("gyro.bias_z_dph", g.bias_z_dph),
            ("gyro.arw_x_dprh", g.arw_x_dprh),
            ("gyro.arw_y_dprh", g.arw_y_dprh),
            ("gyro.arw_z_dprh", g.arw_z_dprh),
            ("gyro.scale_factor_ppm", g.scale_factor_ppm),
            ("gyro.orthogonality_urad", g.orthogonality_urad),
            ("gyro.misalignment_urad", g.misalignment_urad),
            ("accelerometer.bias_x_ug", a.bias_x_ug),
            ("accelerometer.bias_y_ug", a.bias_y_ug),
            ("accelerometer.bias_z_ug", a.bias_z_ug),
            ("accelerometer.nonlinearity_x_ug", a.nonlinearity_x_ug),
            ("accelerometer.nonlinearity_y_ug", a.nonlinearity_y_ug),
            ("accelerometer.nonlinearity_z_ug", a.nonlinearity_z_ug),
            ("accelerometer.scale_factor_x_ppm", a.scale_factor_x_ppm),
            ("accelerometer.scale_factor_y_ppm", a.scale_factor_y_ppm),
            ("accelerometer.scale_factor_z_ppm", a.scale_factor_z_ppm),
            ("accelerometer.orthogonality_x_urad", a.orthogonality_x_urad),
            ("accelerometer.orthogonality_y_urad", a.orthogonality_y_urad),
            ("accelerometer.orthogonality_z_urad", a.orthogonality_z_urad),
        ]
    }

    /// Angle random walk (x, y, z) in rad/√s.
    pub fn arw_rad_per_rs(&self) -> [f64; 3] {
        let g = &self.gyro;
        [g.arw_x_dprh, g.arw_y_dprh, g.arw_z_dprh].map(dprh_to_rad_per_rs)
    }

    /// Initial 1σ gyro drift (x, y, z) in rad/s: bias instability RSS the drift that the scale
    /// factor, orthogonality and misalignment errors make of Earth rate (the briefing's
    /// "specifies initial conditions").
    pub fn drift_p0_radps(&self) -> [f64; 3] {
        let g = &self.gyro;
        let coupling = super::EARTH_RATE_RADPS
            * ((g.scale_factor_ppm * 1e-6).powi(2)
                + (g.orthogonality_urad * 1e-6).powi(2)
                + (g.misalignment_urad * 1e-6).powi(2))
            .sqrt();
        [g.bias_x_dph, g.bias_y_dph, g.bias_z_dph].map(|b| dph_to_radps(b).hypot(coupling))
    }

    /// Initial 1σ accelerometer bias (x, y, z) in m/s²: bias instability RSS nonlinearity RSS
    /// the specific force that the orthogonality error couples in from the vertical (1 g).
    pub fn acc_bias_p0_mps2(&self) -> [f64; 3] {
        let a = &self.accelerometer;
        let one = |bias_ug: f64, nonlin_ug: f64, orth_urad: f64| {
            let bias = ug_to_mps2(bias_ug).hypot(ug_to_mps2(nonlin_ug));
            bias.hypot(orth_urad * 1e-6 * GRAVITY_MPS2)
        };
        [
            one(a.bias_x_ug, a.nonlinearity_x_ug, a.orthogonality_x_urad),
            one(a.bias_y_ug, a.nonlinearity_y_ug, a.orthogonality_y_urad),
            // The vertical accelerometer's orthogonality couples horizontal specific force, ≈ 0
            // in level flight.
            ug_to_mps2(a.bias_z_ug).hypot(ug_to_mps2(a.nonlinearity_z_ug)),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn committed_file_parses_with_the_briefing_numbers() {
        let p = LasernavParams::builtin();
        assert_eq!(p.gyro.bias_z_dph, 0.0088);
        assert_eq!(p.accelerometer.bias_z_ug, 840.0);
        // 0.00214 °/√h = 6.2244e-7 rad/√s.
        assert!((p.arw_rad_per_rs()[0] - 6.2244e-7).abs() < 1e-10);
    }

    #[test]
    fn unknown_and_bad_keys_are_named() {
        let bad = BUILTIN_TOML.replace("bias_x_dph", "bias_x_degph");
        let e = LasernavParams::parse(&bad, "t.toml").unwrap_err().to_string();
        assert!(e.contains("bias_x_degph") && e.contains("t.toml"), "{e}");
        let neg = BUILTIN_TOML.replace("arw_z_dprh = 0.005", "arw_z_dprh = -0.005");
        let e = LasernavParams::parse(&neg, "t.toml").unwrap_err().to_string();
        assert!(e.contains("gyro.arw_z_dprh"), "{e}");
    }
}
