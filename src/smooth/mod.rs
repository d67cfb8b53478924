//! Tape post-processing (issue 8): from the INS solution and the GNSS fixes of a flight tape,
//! the best position and attitude at every INS epoch with honest 1-sigma figures.
//!
//! The data path: [`ingest`] reads the INS epochs and the GNSS fixes in stamp order;
//! [`model`] builds the error-state system along the recorded trajectory (the 16-state
//! LASERNAV II extended model, the INS's baro-inertial loop, and three Gauss–Markov states for
//! the correlated part of the GNSS error, three accelerometer scale factors, two misalignments, the z gyro scale factor: 25 states); [`forward`] runs the error-state Kalman
//! filter, applying each fix at its own stamp with χ² gating and keeping checkpoints only;
//! [`backward`] is the fixed-interval RTS smoother, recomputing the predictions between
//! checkpoints so memory stays per epoch a few dozen numbers; [`solution`] subtracts the
//! smoothed error from the INS (position, velocity, and attitude through the ψ angles) and
//! answers pose queries at any stamp; [`aid`] turns a retroreflector sighting into a fix
//! (`--aid retro`: `run` detects the sightings through `georef::find_sightings` with the
//! previous pass's trajectory and smooths again); [`output`] writes the trajectory table and SBET/smrmsg;
//! [`report`] and [`truth`] write the QA report and compare against a truth table.
//! [`raw`] (`--ins raw`) mechanizes the raw IMU instead of taking the recorded solution, and
//! iterates: each pass is smoothed open loop about its own mechanization, whose start and
//! sensor corrections the pass before estimated.
//! Must not: parse command lines (that is `cli/process.rs`) or feed corrections back into a
//! solution within a pass (the error state is open loop: the solution being corrected is the
//! linearization point).

pub(crate) mod aid;
pub(crate) mod backward;
pub(crate) mod forward;
pub mod ingest;
pub(crate) mod inputs;
pub(crate) mod measure;
pub mod model;
pub(crate) mod output;
pub mod raw;
pub(crate) mod report;
pub(crate) mod run;
pub(crate) mod sightings;
pub(crate) mod solution;
pub mod truth;
pub(crate) mod tune;

use std::path::PathBuf;

pub use aid::RetroFix;
pub use ingest::{GnssFix, Ingested, InsEpoch};
pub use raw::RawImuReport;
pub use report::ProcessReport;
pub use run::{process, smooth_epochs, smooth_epochs_aided, Outcome, ProcessOptions, Smoothed, TrajectoryOutputs};
pub use solution::{Pose, Solution};

/// Errors of tape post-processing.
#[derive(Debug, thiserror::Error)]
pub enum SmoothError {
    #[error(transparent)]
    Tape(#[from] crate::tape::TapeError),
    #[error("{path}: {detail}")]
    Input { path: PathBuf, detail: String },
    /// (`error` is not a `#[source]`: the message holds it, and a chain would print it twice.)
    #[error("the error model failed at {time_s:.3} s: {error}")]
    Model { time_s: f64, error: crate::ins::InsError },
    #[error("the filter failed at {time_s:.3} s (node {node}): {error}")]
    Filter { time_s: f64, node: usize, error: crate::kf::KfError },
    #[error("cannot write {path}: {detail}")]
    Write { path: PathBuf, detail: String },
    #[error("cannot read {path}: {detail}")]
    Read { path: PathBuf, detail: String },
    /// A trajectory table that cannot be read or written (the message names the file).
    #[error(transparent)]
    Table(#[from] crate::export::trajectory::TableError),
    #[error("retroreflector aiding: {0}")]
    Retro(String),
}

/// The navigation solution the smoother corrects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InsSource {
    /// The INS's own recorded solution (`/ins/fix`, `/ins/velocity`, the attitude).
    #[default]
    Solution,
    /// The raw IMU (`/ins/imu` rates and specific forces), mechanized by dovetail.
    Raw,
}

/// How the trajectory is processed. Defaults: the LASERNAV II alignment figures and
/// post-processed DGPS error model (see docs in `model`).
#[derive(Debug, Clone)]
pub struct ProcessConfig {
    /// LASERNAV II instrument parameters (`pipelines/lasernav-ii.toml`).
    pub lasernav: crate::ins::params::LasernavParams,
    pub vertical: crate::ins::extended::VerticalConfig,
    /// The INS's baro-inertial loop: natural frequency rad/s and damping (None: pure inertial
    /// vertical channel, as `ExtendedModel` alone).
    pub baro_loop: Option<(f64, f64)>,
    /// Initial 1σ after alignment: position m, velocity m/s, tilt rad, azimuth rad. The
    /// azimuth's default is an INS of unknown alignment's, not the LASERNAV II's 0.3 mrad: a
    /// gyrocompass leaves drift_E/(Ω cos L) (0.3 mrad for the specified 0.004 °/h, 2 mrad for
    /// a gyro drawn 5× worse, more for a tactical unit), straight flight shows none of it
    /// (the velocity does not turn with the heading), and a prior 7σ too tight cost 0.057° of
    /// heading RMS on a tape with 3.6 mrad (docs/smoother.md). The first turn observes it.
    pub initial_position_m: f64,
    pub initial_velocity_mps: f64,
    pub initial_tilt_rad: f64,
    pub initial_azimuth_rad: f64,
    /// GNSS error model: correlation time of its Gauss–Markov part, s, and the white fraction
    /// of each fix's variance (the rest is Gauss–Markov).
    pub gnss_correlation_time_s: f64,
    pub gnss_white_fraction: f64,
    /// The χ² gate as a tail probability: the chance that a fix agreeing with the model is
    /// rejected (a fix whose NIS exceeds the 1 − p quantile of χ² is). The pipeline file's
    /// `aiding.gate_probability` is this same tail probability.
    pub gate_tail_probability: f64,
    /// A GNSS gap longer than this is listed in the report, s.
    pub gap_threshold_s: f64,
    /// Longest run of nodes between smoother checkpoints (bounds the backward buffer).
    pub max_checkpoint_nodes: usize,
    /// Apply the tape's GNSS fixes (off: the unaided INS, or other aiding only).
    pub use_gnss: bool,
    /// Apply retroreflector sightings as fixes (`smooth::aid`; needs a survey).
    pub use_retro: bool,
    /// Detect-and-smooth passes of the retroreflector aiding: each detects the sightings with
    /// the previous pass's trajectory, then smooths again with them.
    pub retro_passes: usize,
    /// Interval of the error-state propagation, s (rounded to whole INS epochs; 0: every
    /// epoch). The epochs between are interpolated.
    pub propagation_interval_s: f64,
    /// Read the INS's vertical-channel corrections (baro loop) from the tape instead of
    /// modelling the loop (`smooth::inputs`; used when the tape carries the IMU's specific force).
    pub vertical_inputs: bool,
    /// Widen the initial position and velocity uncertainty to what the first GNSS fixes say
    /// of the INS (the configured figures stay the floor; `forward::initial_from_fixes`).
    pub initial_from_data: bool,
    /// Multiplier of the data sheet's 1σ of the instrument errors (gyro drifts, accelerometer
    /// biases, scale factors, misalignments) in the initial covariance.
    pub instrument_prior_scale: f64,
    /// Multipliers of the noise the filter assumes (variances): the GNSS fix covariance as the
    /// tape gives it, the gyro angle random walk, the accelerometer velocity random walk (all
    /// three axes). `smooth::tune` estimates them from the tape when `self_tune` is on.
    pub gnss_variance_scale: f64,
    pub gyro_noise_scale: f64,
    pub accel_noise_scale: f64,
    /// Estimate the noise figures from the tape by maximising the innovation likelihood
    /// (`smooth::tune`) before the final pass; `[model]` values given by the user stay fixed.
    pub self_tune: bool,
    /// The noise figures the user fixed (names of `smooth::tune::PARAMETERS`): not tuned.
    pub fixed: Vec<String>,
    /// What is smoothed: the INS's recorded solution, or the raw IMU mechanized here
    /// (`smooth::raw`).
    pub ins: InsSource,
    /// Where `--ins raw` starts its first pass (`smooth::raw::Alignment`).
    pub raw_alignment: raw::Alignment,
    /// Which IMU record `--ins raw` mechanizes: the raw topic `/ins/imu_raw` when the tape has
    /// it, or `/ins/imu` alone (`smooth::raw::RawImu`).
    pub raw_imu: raw::RawImu,
    /// This many fixes rejected in a row are a model mismatch, not outliers: the filter goes
    /// back to the first of them, widens the position and velocity uncertainty to what the
    /// innovations say, and applies them again (`forward`).
    pub mismatch_run: usize,
    /// Estimate the GNSS lever arm (three more states, `smooth::model::LA_X`) with this prior
    /// 1σ per body axis about the configured one, m; `None`: the configured lever arm is exact.
    pub lever_arm_sigma_m: Option<f64>,
    /// Estimate the frame skew of the recorded specific force (`smooth::model::Layout`) with
    /// this prior 1σ, s; `--ins raw` sets it (the recorded solution's INS handles its own IMU).
    pub frame_skew_sigma_s: Option<f64>,
}

/// The prior 1σ per axis of an estimated lever arm when none is configured, m: a tape-measured
/// arm is good to centimetres, a wrong sign or a forgotten offset costs decimetres to a metre.
pub const DEFAULT_LEVER_ARM_SIGMA_M: f64 = 0.5;

impl Default for ProcessConfig {
    fn default() -> Self {
        ProcessConfig {
            lasernav: crate::ins::params::LasernavParams::builtin(),
            vertical: crate::ins::extended::VerticalConfig {
                height_p0_m: 1.0,
                v_up_p0_mps: 0.01,
                ..Default::default()
            },
            baro_loop: Some((0.05, 0.7)),
            initial_position_m: 1.0,
            initial_velocity_mps: 0.01,
            initial_tilt_rad: 0.06e-3,
            initial_azimuth_rad: 10e-3,
            gnss_correlation_time_s: 300.0,
            gnss_white_fraction: 0.75,
            gate_tail_probability: 1e-6,
            gap_threshold_s: 2.5,
            max_checkpoint_nodes: 200,
            propagation_interval_s: 0.2,
            use_gnss: true,
            use_retro: false,
            retro_passes: 2,
            vertical_inputs: true,
            instrument_prior_scale: 1.0,
            gnss_variance_scale: 1.0,
            gyro_noise_scale: 1.0,
            accel_noise_scale: 1.0,
            self_tune: true,
            fixed: Vec::new(),
            initial_from_data: true,
            mismatch_run: 4,
            ins: InsSource::Solution,
            raw_alignment: raw::Alignment::Recorded,
            lever_arm_sigma_m: None,
            frame_skew_sigma_s: None,
            raw_imu: raw::RawImu::Auto,
        }
    }
}

/// χ² quantile with `dof` degrees of freedom at probability `p` (`statrs`: the inverse of the
/// regularized incomplete gamma function — exact in both tails, where Wilson–Hilferty's cube
/// put the 2.5 % point of 3 dof at 0.181 instead of 0.216).
pub fn chi2_quantile(dof: usize, p: f64) -> f64 {
    use statrs::distribution::{ChiSquared, ContinuousCDF};
    ChiSquared::new(dof.max(1) as f64).expect("a positive number of degrees of freedom").inverse_cdf(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi2_quantiles_match_tables() {
        // Tables (Abramowitz & Stegun 26.8): χ²₃(0.999) = 16.266, χ²₆(0.975) = 14.449,
        // χ²₆(0.025) = 1.2373, χ²₃(0.025) = 0.2158, χ²₃(0.975) = 9.348.
        for (dof, p, table) in
            [(3, 0.999, 16.266), (6, 0.975, 14.449), (6, 0.025, 1.2373), (3, 0.025, 0.2158), (3, 0.975, 9.348)]
        {
            let q = chi2_quantile(dof, p);
            assert!((q - table).abs() < 1e-3 * table.max(1.0), "χ²_{dof}({p}) = {q}, table {table}");
        }
    }
}
