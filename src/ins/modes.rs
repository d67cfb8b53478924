//! The modes of the unaided error model: its eigenvalues, classified as the zero modes of the
//! random constants, the 24-hour (Earth-rate) pair and the two Schuler pairs split by the
//! Foucault modulation, ω_s ± Ω sin L.
//!
//! The Schuler frequency is the geometric mean of the two pairs' frequencies and the Foucault rate half
//! their difference; with the briefing's g and R₀, 2π/√(g/R₀) = 84.57 min. A model with a
//! sign slip in the tilt–acceleration coupling shows a real pair ±√(g/R₀) ≈ ±1.24e-3 s⁻¹,
//! which [`ModeSummary::max_real_per_s`] exposes. Must not: decide what is printed.

use nalgebra::DMatrix;
use serde::Serialize;

use crate::kf::spectrum::eigenvalues;

/// Frequencies below this (rad/s) separate the Earth-rate pair from the Schuler pairs.
const SCHULER_BAND_LOW_RADPS: f64 = 5e-4;
/// |λ| below this counts as a zero eigenvalue (a random constant).
const ZERO_TOL: f64 = 1e-9;

/// One eigenvalue and what it is.
#[derive(Debug, Clone, Serialize)]
pub struct Mode {
    pub real_per_s: f64,
    pub imag_radps: f64,
    /// 2π/|Im λ| when the mode oscillates.
    pub period_s: Option<f64>,
    pub kind: &'static str,
}

/// What the modes say about the model.
#[derive(Debug, Clone, Serialize)]
pub struct ModeSummary {
    pub modes: Vec<Mode>,
    /// Largest |Re λ| of any eigenvalue (≈ 0 for a correct unaided horizontal model).
    pub max_real_per_s: f64,
    pub schuler_period_min: Option<f64>,
    /// Half the split of the two Schuler pairs; Ω sin L at rest.
    pub foucault_radps: Option<f64>,
    pub earth_rate_period_h: Option<f64>,
}

/// Classifies the eigenvalues of `f`.
pub fn summarize(f: &DMatrix<f64>) -> ModeSummary {
    let eigs = eigenvalues(f);
    let mut modes = Vec::with_capacity(eigs.len());
    let mut schuler: Vec<f64> = Vec::new();
    let mut earth: Option<f64> = None;
    for l in &eigs {
        let w = l.im.abs();
        let kind = if l.norm() < ZERO_TOL {
            "constant"
        } else if w < ZERO_TOL {
            "real (unstable or decaying)"
        } else if w < SCHULER_BAND_LOW_RADPS {
            earth = Some(w);
            "earth-rate"
        } else {
            if l.im > 0.0 {
                schuler.push(w);
            }
            "schuler-foucault"
        };
        modes.push(Mode {
            real_per_s: l.re,
            imag_radps: l.im,
            period_s: (w > ZERO_TOL).then(|| std::f64::consts::TAU / w),
            kind,
        });
    }
    let max_real_per_s = eigs.iter().map(|l| l.re.abs()).fold(0.0, f64::max);
    schuler.sort_by(f64::total_cmp);
    let (schuler_period_min, foucault_radps) = match schuler.as_slice() {
        // ω± = √(ω_s² + (Ω sin L)²) ± Ω sin L, so ω_s = √(ω₊ω₋) exactly.
        [lo, .., hi] => (Some(std::f64::consts::TAU / (lo * hi).sqrt() / 60.0), Some(0.5 * (hi - lo))),
        [only] => (Some(std::f64::consts::TAU / only / 60.0), Some(0.0)),
        [] => (None, None),
    };
    ModeSummary {
        modes,
        max_real_per_s,
        schuler_period_min,
        foucault_radps,
        earth_rate_period_h: earth.map(|w| std::f64::consts::TAU / w / 3600.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ins::{ErrorModel, LasernavParams, NavPoint, EARTH_RADIUS_M, GRAVITY_MPS2};

    #[test]
    fn schuler_period_with_the_briefing_constants() {
        let m = ErrorModel::new(&LasernavParams::builtin());
        let f = m.f(&NavPoint { lat_rad: 35f64.to_radians(), ..Default::default() }).unwrap();
        let s = summarize(&f);
        // Closed form 2π/√(g/R₀) = 84.5659 min with g = 9.78049, R₀ = 6378.145 km.
        let closed = std::f64::consts::TAU / (GRAVITY_MPS2 / EARTH_RADIUS_M).sqrt() / 60.0;
        assert!((closed - 84.5659).abs() < 1e-3);
        assert!((s.schuler_period_min.unwrap() - closed).abs() < 0.05, "{s:?}");
    }
}
