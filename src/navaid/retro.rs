//! The surveyed retroreflector fix: the line scanner sees a reflector of known position at
//! depression angle φ (below the horizontal, at the aircraft) from height h, so the slant
//! range is R = h csc φ and, to first order (the briefing's "SURVEYED RETROREFLECTOR POSITION
//! FIXES"),
//!
//! ```text
//! σ_R² = csc²φ [σ_h² + h² cot²φ σ_φ²]
//! ```
//!
//! The angle is measured against the aircraft body, which is referred to the INS; the INS tilt
//! error and the scanner's own angle error are independent, so the effective σ_φ is their RSS
//! (the briefing's "effective tilt", taken at its worst over the mission). The fix the filter
//! receives is isotropic in the horizontal with σ = σ_R per axis, as the briefing's
//! σ_R² ≈ 2σ_h² at φ = 45° is used. The georeferencing stage reuses [`slant_range_sigma_m`].
//! Must not: assume a geometry the caller did not give.

use super::{check, NavaidError};

/// Slant range R = h csc φ.
///
/// # Units
/// `height_m` in metres above the reflector, `depression_rad` in radians below the horizontal
/// (0 < φ ≤ π/2); returns metres.
pub fn slant_range_m(height_m: f64, depression_rad: f64) -> Result<f64, NavaidError> {
    check("height_m", height_m, 0.0, f64::MAX, "finite, ≥ 0")?;
    check("depression_rad", depression_rad, 1e-6, std::f64::consts::FRAC_PI_2, "in (0, π/2]")?;
    Ok(height_m / depression_rad.sin())
}

/// 1σ of the slant range, σ_R = csc φ · √(σ_h² + h² cot²φ σ_φ²).
///
/// # Units
/// `height_m` and `sigma_height_m` in metres; `depression_rad` (0 < φ ≤ π/2) and
/// `sigma_depression_rad` in radians; returns metres.
pub fn slant_range_sigma_m(
    height_m: f64,
    depression_rad: f64,
    sigma_height_m: f64,
    sigma_depression_rad: f64,
) -> Result<f64, NavaidError> {
    check("height_m", height_m, 0.0, f64::MAX, "finite, ≥ 0")?;
    check("depression_rad", depression_rad, 1e-6, std::f64::consts::FRAC_PI_2, "in (0, π/2]")?;
    check("sigma_height_m", sigma_height_m, 0.0, f64::MAX, "finite, ≥ 0")?;
    check("sigma_depression_rad", sigma_depression_rad, 0.0, 1.0, "in [0, 1] rad")?;
    let csc = 1.0 / depression_rad.sin();
    let cot = depression_rad.cos() * csc;
    Ok(csc * (sigma_height_m.powi(2) + (height_m * cot * sigma_depression_rad).powi(2)).sqrt())
}

/// The retroreflector sighting geometry and error sources.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RetroGeometry {
    pub height_m: f64,
    pub depression_rad: f64,
    /// Baro-altimeter height uncertainty (the briefing: 20 ft).
    pub sigma_height_m: f64,
    /// Line-scanner angular resolution (the briefing: 1 mrad).
    pub sigma_scanner_rad: f64,
    /// Worst INS tilt 1σ over the mission, RSS'd with the scanner's angle error.
    pub sigma_ins_tilt_rad: f64,
}

impl RetroGeometry {
    /// Effective depression-angle 1σ: scanner ⊕ INS tilt.
    pub fn sigma_depression_rad(&self) -> f64 {
        self.sigma_scanner_rad.hypot(self.sigma_ins_tilt_rad)
    }

    /// σ_R from the csc/cot model with the effective angle error, m.
    pub fn sigma_range_m(&self) -> Result<f64, NavaidError> {
        slant_range_sigma_m(self.height_m, self.depression_rad, self.sigma_height_m, self.sigma_depression_rad())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn briefing_geometry_gives_sigma_r_squared_about_two_sigma_h_squared() {
        // φ₀ = 45°: csc φ₀ = √2, cot φ₀ = 1; h = 500 ft, σ_h = 20 ft, σ_φ = 1 mrad.
        let (h, sh) = (500.0 * 0.3048, 20.0 * 0.3048);
        let s = slant_range_sigma_m(h, std::f64::consts::FRAC_PI_4, sh, 1e-3).unwrap();
        let closed = (2.0 * (sh * sh + (h * 1e-3) * (h * 1e-3))).sqrt();
        assert!((s - closed).abs() < 1e-12 * closed);
        assert!((s * s / (2.0 * sh * sh) - 1.0).abs() < 1e-3, "σ_R²/(2σ_h²) = {}", s * s / (2.0 * sh * sh));
        assert!((slant_range_m(h, std::f64::consts::FRAC_PI_4).unwrap() - h * 2f64.sqrt()).abs() < 1e-9);
    }

    #[test]
    fn bad_inputs_are_named() {
        let e = slant_range_sigma_m(100.0, 0.0, 1.0, 1e-3).unwrap_err();
        assert!(e.to_string().contains("depression_rad"), "{e}");
        assert!(slant_range_m(f64::NAN, 0.5).is_err());
    }
}
