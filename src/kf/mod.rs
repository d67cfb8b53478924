//! The validated Kalman filter toolkit: the seed briefing's PC package, rebuilt.
//!
//! Transition matrices (Padé, Taylor, closed form), discrete process noise (Van Loan), steady
//! state (Lyapunov), definiteness, controllability/observability ranks, the Joseph-form filter
//! and RTS smoother (and its first step by the modified Bryson–Frazier adjoint pass), seeded
//! sample functions, Welch spectra and the briefing's four validation cases. Everything is generic over real and complex scalars ([`scalar::Scalar`]).
//! Must not: read files other than model and measurement files, or print (the CLI does that).

pub mod bryson_frazier;
pub(crate) mod definite;
pub mod discretize;
pub mod expm;
pub mod filter;
pub mod linalg;
pub(crate) mod lyapunov;
pub mod model;
pub(crate) mod psd;
pub(crate) mod rank;
pub(crate) mod scalar;
pub(crate) mod simulate;
pub(crate) mod spectrum;
pub(crate) mod validate;

/// Errors of the toolkit's numerics.
#[derive(Debug, thiserror::Error)]
pub enum KfError {
    #[error("step {step}: {what} is not positive definite (pivot {index} is {pivot:+.6e})")]
    Factorization { step: usize, what: &'static str, index: usize, pivot: f64 },
    #[error("{0}")]
    Method(String),
    #[error("{0}")]
    Unstable(String),
    #[error("the model has no {0}")]
    Missing(String),
}
