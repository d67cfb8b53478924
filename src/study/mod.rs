//! The covariance trade study (the briefing's "PREDICTING SYSTEM NAVIGATION ACCURACY VIA KF
//! COVARIANCE ANALYSIS"): LASERNAV II with each navaid at each fix interval over the 4-hour
//! mission, the two result tables and the sawtooth plots.
//!
//! `config` reads the study file, `mission` builds the trajectory, `covariance` propagates P,
//! `run` runs the cases, `report` writes tables and plots. Must not: print (the CLI does).

pub(crate) mod config;
pub(crate) mod covariance;
pub(crate) mod mission;
pub mod report;
pub(crate) mod run;

pub use config::StudyConfig;
pub use run::{run_study, CaseResult, Navaid, StudyResults};

/// Errors of the study.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error(transparent)]
    File(#[from] crate::FileError),
    #[error(transparent)]
    Ins(#[from] crate::ins::InsError),
    #[error(transparent)]
    Navaid(#[from] crate::navaid::NavaidError),
    #[error("{what}: {message}")]
    Numerics { what: String, message: String },
    #[error("case {case}: the innovation covariance is not positive definite at t = {time_s} s")]
    Factorization { case: String, time_s: f64 },
    #[error("cannot write {file}: {message}")]
    Output { file: String, message: String },
}
