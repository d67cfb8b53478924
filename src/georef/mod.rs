//! Georeferencing: from a smoothed trajectory and the scanner geometry of the tape contract to
//! the ground coordinates of every raw sample, in the UTM zone of the patch.
//!
//! The path of one sample: the pose of the IMU point at the line's mid-exposure stamp
//! ([`pose`]: a trajectory table interpolated on the rotation manifold), the ray of pixel i in
//! the scanner frame turned through the boresight into the body and through the attitude into
//! local ENU, from the scanner origin at the lever arm ([`scanner`]); the ray meets the
//! terrain ([`terrain`]: flat at an ellipsoidal height or a DEM GeoTIFF, by ray marching in
//! ECEF with a convergence bound; over flat terrain a closed-form local model per line,
//! [`flat`]); the ground point is projected to UTM (`geo::utm`, a Krüger
//! series checked against PROJ). [`ground`] ties these together per line. [`layout`] is the one pass over a
//! tape's lines that finds their stamps, the flight rows ([`rows`]) and the saturated blobs
//! ([`blobs`]);
//! [`retro`] turns the blobs into retroreflector sightings, each with a range and its σ
//! ([`disc`]: the disc fitted to the coverages), and finds the sightings of a tape for the
//! smoother.
//! Must not: rasterize (that is `strips/`), read the tape's navigation streams (the trajectory
//! comes from the smoother or the simulator's truth), or panic on data.

pub(crate) mod blobs;
pub(crate) mod disc;
pub(crate) mod flat;
pub(crate) mod ground;
pub(crate) mod layout;
pub(crate) mod pose;
pub mod retro;
pub(crate) mod rows;
pub(crate) mod scanner;
pub(crate) mod terrain;

use std::path::PathBuf;

pub use ground::{GroundPoint, LineGeoreferencer};
pub use layout::{LayoutOptions, TapeLayout};
pub use pose::{Pose, PoseSource, TrajectoryTable};
pub use retro::{find_sightings, SightingOptions};
pub use rows::{find_rows, RowSpan};
pub use scanner::ScannerGeometry;
pub use terrain::{DemTerrain, FlatTerrain, Terrain};

/// What can go wrong while georeferencing.
#[derive(Debug, thiserror::Error)]
pub enum GeorefError {
    #[error("{path}: {detail}")]
    Read { path: PathBuf, detail: String },
    #[error("{path}: column `{column}` is missing or not numeric; a trajectory table needs the columns of outputs.md")]
    Column { path: PathBuf, column: String },
    #[error("{path}: the trajectory table is unusable: {detail}")]
    Trajectory { path: PathBuf, detail: String },
    #[error("time {time_s:.6} s is outside the trajectory ({start_s:.3} s to {end_s:.3} s); give a trajectory covering the scan lines")]
    OutsideTrajectory { time_s: f64, start_s: f64, end_s: f64 },
    #[error(transparent)]
    Utm(#[from] crate::geo::UtmError),
    #[error("{path}: DEM GeoTIFF not usable: {detail}")]
    Dem { path: PathBuf, detail: String },
    #[error("{path}: survey CSV line {line}: {detail}")]
    Survey { path: PathBuf, line: usize, detail: String },
    #[error(transparent)]
    Tape(#[from] crate::tape::TapeError),
    #[error("{path}: {source} ({what})")]
    Zone { path: PathBuf, what: &'static str, source: crate::geo::UtmError },
    #[error("{path}: no flight row found among {lines} lines")]
    NoRows { path: PathBuf, lines: usize },
    /// Scan-line messages exist but none could be read (e.g. an encoding other than the
    /// contract's `mono16`): the first problem says why.
    #[error(
        "{path}: none of the {skipped} scan-line messages could be read ({first}); the tape contract's \
         lines are `mono16` sensor_msgs/Image (docs/tape-format.md): re-record or convert the scanner stream"
    )]
    NoLines { path: PathBuf, skipped: u64, first: String },
    #[error("{what}: {detail}")]
    Invalid { what: &'static str, detail: String },
}
