//! dovetail: post-processing of airborne survey flight tapes.
//!
//! The modules follow the path of the data (ARCHITECTURE.md has the table of every module, its
//! one responsibility, what it must not do, and who calls whom): `tape` reads and validates
//! flight tapes; `ins` and `navaid` hold the LASERNAV II error model and the navaid
//! measurement models; `kf` is the validated Kalman filter toolkit everything else stands on;
//! `smooth` turns a tape's INS and GNSS into the best trajectory with honest sigmas and a typed
//! report; `georef` takes rays to the ground and finds the retroreflectors; `strips` makes the
//! georeferenced, aligned strips and the mosaic; `export` writes what people and tools read
//! (the trajectory table, the QC report, plots, GeoTIFF helpers); `pipeline` runs the chain
//! over many tapes (batch, nightly, Slurm). Beside them: `plan` (the mission planner), `study`
//! (the covariance trade study), `sim` (the flight simulator), `import` (tapes from a logger's
//! IMU, GNSS and INS files), `evaluate` (the briefing's seven questions answered by measurement,
//! from all of them), `geo` (WGS-84, the one home of frames — ECEF/ENU/NED, body FLU/FRD, Euler
//! angles ↔ quaternions, radii, gravity — and UTM),
//! `time` (one time type), `choice` (names a user picks), `file_error` (the one error of a
//! configuration file). Each module's `mod.rs` is its public front; the rest is `pub(crate)`.
//! The binary (`src/main.rs`) only calls `cli::main`, which parses arguments and maps
//! errors to exit codes; every command lives in `cli/`.

// Errors are values on the cold path: `TapeError` names the file, the topic, the schema and the
// layout it expected (128 bytes), and every stage's error carries it. Boxing it would add a
// conversion to every `?` for no measurable gain.
#![allow(clippy::result_large_err)]
// `!(x > 0.0)` is how a value is refused when it is NaN as well as when it is not positive:
// the negation is the point, and `partial_cmp` would hide it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod choice;
pub mod cli;
pub mod evaluate;
pub mod export;
pub mod file_error;
pub mod geo;
pub mod georef;
pub(crate) mod hash;
pub mod import;
pub mod ins;
pub mod kf;
pub mod navaid;
pub mod pipeline;
pub mod plan;
pub mod sim;
pub mod smooth;
pub mod strips;
pub mod study;
pub mod tape;
pub mod time;

pub use file_error::FileError;

/// Process exit codes, documented in the README (the mcap CLI's convention).
pub mod exit {
    /// The command did what it was asked.
    pub const SUCCESS: i32 = 0;
    /// The command failed: bad input, a failed check, an I/O error.
    pub const ERROR: i32 = 1;
    /// The command line itself was wrong (clap's usage errors).
    pub const USAGE: i32 = 2;
    /// The command finished, but with data loss: rows skipped, gaps bridged, tapes failed.
    pub const DATA_LOSS: i32 = 3;
}
