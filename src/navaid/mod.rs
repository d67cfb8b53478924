//! Measurement models of the external navaids the briefing compares: VOR/DME, the surveyed
//! retroreflector sighted by the GaAs line scanner, GPS and differential GPS.
//!
//! Every navaid here yields a horizontal position fix: a 2×2 covariance in metres² with rows
//! and columns (north, east) — what the study and the smoother feed to the filter with
//! `ins::model::position_h`. Must not: know about the INS states beyond that layout, or choose
//! when fixes happen (the study does).

pub(crate) mod gnss;
pub(crate) mod retro;
pub(crate) mod vordme;

use nalgebra::Matrix2;

/// A horizontal position fix's error covariance, (north, east), m².
pub type FixCovNeM2 = Matrix2<f64>;

/// Errors of the navaid models.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum NavaidError {
    #[error("{what}: {value} is out of range ({expected})")]
    OutOfRange { what: &'static str, value: f64, expected: &'static str },
}

/// Checks a model input, naming it when it is not finite or not in `lo..=hi`.
pub(crate) fn check(
    what: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
    expected: &'static str,
) -> Result<f64, NavaidError> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(value)
    } else {
        Err(NavaidError::OutOfRange { what, value, expected })
    }
}

/// An isotropic horizontal fix of 1σ `sigma_m` per axis.
pub fn isotropic(sigma_m: f64) -> FixCovNeM2 {
    Matrix2::identity() * (sigma_m * sigma_m)
}
