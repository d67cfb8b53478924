//! The LASERNAV II inertial error model: the briefing's 12-state linearized error model for the
//! covariance trade study, its modes, and an extended model with the vertical channel for the
//! tape smoother.
//!
//! Frame and signs (documented at length in `docs/lasernav.md`): local level East-North-Up;
//! every error is *computed minus true*; ψ is the small rotation of the platform (computed) frame
//! relative to the true local-level frame, right-handed about E, N and Up (the briefing's
//! "azimuth" A). The briefing writes latitude as λ in its equations but as L in Ω̄ and ρ; here
//! latitude is always `lat` and longitude `lon`. Must not: read tapes, run filters or print —
//! it only builds matrices from a trajectory point and the parameter file.

pub mod extended;
pub mod model;
pub mod modes;
pub mod params;
pub mod state;
pub mod strapdown;

pub use model::{ErrorModel, NavPoint};
pub use params::LasernavParams;

/// Acceleration of gravity the briefing uses, 32.095 ft/s².
pub const GRAVITY_MPS2: f64 = 9.78049;
/// Earth rotation rate Ω the briefing uses.
pub const EARTH_RATE_RADPS: f64 = 7.292115856e-5;
/// Mean Earth radius R₀ the briefing uses, 6378.145 km.
pub const EARTH_RADIUS_M: f64 = 6_378_145.0;

/// Errors of the INS models.
#[derive(Debug, thiserror::Error)]
pub enum InsError {
    #[error(transparent)]
    File(#[from] crate::FileError),
    #[error("trajectory point: {what} (lat {lat_deg:.6}°)")]
    BadPoint { what: String, lat_deg: f64 },
}
