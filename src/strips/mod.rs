//! Strips: the georeferenced scan lines of each flight row resampled once onto one ground
//! grid, the per-row IGM and GLT for tools that resample themselves, retroreflector sightings,
//! and the mosaic of all rows (the nadir-most sample wins in overlaps).
//!
//! In the order of a run ([`run`] ties the steps together; pass one over the lines and the
//! rows are `georef::layout`): [`footprints`] of the rows, their [`correct`]ion ([`align`],
//! [`calibrate`]), the [`coverage`] analysis, the shared [`grid`]; pass two ([`writer`]) feeds
//! each row's lines through the inverse mapping and resampling of one strip ([`raster`], on
//! [`tiled`] cells) into its files and the mosaic ([`files`], with the [`correlate`] check,
//! written by the streaming [`geotiff`] writer); then the [`outputs`].
//! Must not: fill holes, resample a sample twice, or hold a whole row of raw lines in memory.

pub mod align;
pub(crate) mod calibrate;
pub(crate) mod correct;
pub(crate) mod correlate;
pub(crate) mod coverage;
pub(crate) mod files;
pub(crate) mod footprints;
pub(crate) mod geotiff;
pub(crate) mod grid;
pub mod outputs;
pub(crate) mod raster;
pub(crate) mod run;
pub(crate) mod tiled;
pub mod writer;

use std::path::PathBuf;

pub use grid::Grid;
pub use raster::{Resampling, StripRaster};
pub use run::{georeference_tape, GeorefOptions, GeorefSummary, RowSummary};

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
