//! Strips: the georeferenced scan lines of each flight row resampled once onto one ground
//! grid, the per-row IGM and GLT for tools that resample themselves, retroreflector sightings,
//! and the mosaic of all rows (the nadir-most sample wins in overlaps).
//!
//! [`rows`] cuts the lines into rows, [`grid`] is the shared grid, [`raster`] the inverse
//! mapping and resampling of one strip, [`geotiff`] the streaming GeoTIFF writer, [`run`] the
//! two passes over a tape that tie it together. Must not: fill holes, resample a sample twice,
//! or hold a whole row of raw lines in memory.

pub mod align;
pub mod calibrate;
pub mod correlate;
pub mod coverage;
pub mod geotiff;
pub mod grid;
pub mod raster;
pub mod rows;
pub mod run;
pub mod tiled;

use std::path::PathBuf;

pub use grid::Grid;
pub use raster::{Resampling, StripRaster};
pub use rows::{find_rows, RowSpan};
pub use run::{find_sightings, georeference_tape, GeorefOptions, GeorefSummary};

/// What can go wrong while making strips.
#[derive(Debug, thiserror::Error)]
pub enum StripsError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: {detail}")]
    Raster { path: PathBuf, detail: String },
    #[error(transparent)]
    Tape(#[from] crate::tape::TapeError),
    #[error(transparent)]
    Georef(#[from] crate::georef::GeorefError),
    #[error("{0}")]
    Input(String),
}
