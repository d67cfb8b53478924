//! The flight simulator behind `dovetail simulate`: from a scenario (or a bare plan file) and a
//! seed to a flight tape with known truth — the way every accuracy figure of the project is
//! measured (docs/simulator.md describes the scenario format and the models).
//!
//! The data path, one file per step: `scenario.rs` reads and checks the scenario and the plan
//! it flies; `path.rs` lays out the ground track in the plan's tangent plane (transit, rows,
//! turns of the planned duration); `motion.rs` turns it into the true aircraft state (gusts,
//! crab, roll and pitch, specific force and body rates); `imu.rs` corrupts the true IMU with
//! seeded sensor errors and `strapdown.rs` mechanizes it into the recorded INS solution (the
//! default), while `ins_error.rs` propagates the linear LASERNAV II error model instead
//! (`[ins] errors = "linear"`), `ins_source.rs` giving either one's output epoch by epoch;
//! `gnss.rs` makes the 1 Hz antenna fixes;
//! `scene.rs` is the procedural ground with its retroreflectors and `scanner.rs` ray-casts the
//! scan lines onto it; `run.rs` flies the steps in order and writes everything (the truth
//! through the one trajectory table of `export::trajectory`).
//!
//! Every random number comes from `rand_pcg::Pcg64` (the generator `kf::simulate` documents),
//! seeded through [`substream`] from the user's seed, a domain and an index, so results do not
//! depend on the number of threads. Must not: use an unseeded generator, read tapes, or hold a
//! whole tape in memory.

pub(crate) mod gnss;
pub(crate) mod imu;
pub mod ins_error;
pub mod ins_source;
pub(crate) mod motion;
pub(crate) mod path;
pub mod run;
pub mod scanner;
pub mod scenario;
pub(crate) mod scene;
pub(crate) mod sections;
pub mod strapdown;

use std::path::PathBuf;

use rand::SeedableRng;
use rand_pcg::Pcg64;

pub use run::{simulate, SimReport};
pub use scenario::Scenario;

/// Everything that can go wrong while simulating.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The scenario file could not be read, is not valid TOML (an unknown key, a value of the
    /// wrong type), or a value is out of range or contradicts the plan. Rendered with the kind
    /// ("scenario file …"), not wrapped as a source, so a printed chain says it once.
    #[error(transparent)]
    File(#[from] crate::FileError),
    /// The plan the scenario references is invalid.
    #[error(transparent)]
    Plan(#[from] crate::plan::PlanError),
    /// The LASERNAV II parameters or a trajectory point are invalid.
    #[error(transparent)]
    Ins(#[from] crate::ins::InsError),
    /// A discretization failed.
    #[error("INS error model at t = {time_s:.1} s: {source}")]
    Kf { time_s: f64, source: crate::kf::KfError },
    /// The flight path cannot be laid out (e.g. a turn too short for the bank limit).
    #[error("flight path: {0}")]
    Path(String),
    /// Writing the tape failed.
    #[error(transparent)]
    Tape(#[from] crate::tape::TapeError),
    /// Writing the truth table failed.
    #[error(transparent)]
    Table(#[from] crate::export::trajectory::TableError),
    /// Writing another output failed.
    #[error("cannot write {path}: {detail}")]
    Write { path: PathBuf, detail: String },
}

/// Random-number domains: each part of the simulation draws from its own streams.
pub mod domain {
    /// Gust components (frequencies, directions, phases).
    pub const GUSTS: u64 = 1;
    /// Instrument errors and initial INS errors.
    pub const INS_INITIAL: u64 = 2;
    /// INS noise of one error-propagation interval (index = interval).
    pub const INS_NOISE: u64 = 3;
    /// GNSS errors and outliers.
    pub const GNSS: u64 = 4;
    /// The ground scene's texture.
    pub const SCENE: u64 = 5;
    /// Sensor noise of one scan line (index = line).
    pub const SCANNER_NOISE: u64 = 6;
    /// Strapdown INS: the IMU's fixed errors (index 0) and the alignment residuals (index 1).
    pub const IMU_ERRORS: u64 = 7;
    /// Strapdown INS: the IMU's white noise and in-run processes (index 0).
    pub const IMU_NOISE: u64 = 8;
    /// Strapdown INS: the barometer's Gauss–Markov error (index 0).
    pub const BARO: u64 = 9;
}

/// SplitMix64's finalizer: a bijective mix of 64 bits.
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The generator of one stream: `Pcg64::seed_from_u64` of the seed mixed with a domain and an
/// index (see [`domain`]).
pub fn substream(seed: u64, domain: u64, index: u64) -> Pcg64 {
    Pcg64::seed_from_u64(mix64(seed ^ mix64(domain.wrapping_mul(0x1000_0000_01B3) ^ mix64(index))))
}
