//! GPS and differential GPS fixes: isotropic horizontal position errors of a given 1σ.
//!
//! The briefing's figures: standard GPS 30 ft (9.144 m) — its footnote also quotes ~30 m
//! P-code / 100 m C/A real-time, the study uses the 30 ft it proposes for LASERNAV II
//! fix/resets —, real-time DGPS 5 m, post-processed DGPS 5–12 cm. Treating them as white at
//! 1 Hz is optimistic (real GPS errors are correlated over minutes), the same caveat as the
//! briefing's footnote on VOR/DME. Must not: model clocks or satellites.

use super::{check, isotropic, FixCovNeM2, NavaidError};

/// A GNSS fix covariance of 1σ `sigma_m` per horizontal axis.
///
/// # Units
/// `sigma_m` in metres; returns m².
pub fn fix_cov_ne_m2(sigma_m: f64) -> Result<FixCovNeM2, NavaidError> {
    Ok(isotropic(check("sigma_m", sigma_m, 0.0, 1e6, "finite, ≥ 0")?))
}
