//! Georeferencing a tape into strips, the steps in order: pass one over the lines
//! ([`crate::georef::TapeLayout`]: stamps, blobs, rows, UTM zone), the rows' footprints
//! ([`super::footprints`]), the retroreflector sightings, the correction of the rows
//! ([`super::correct`]: alignment, global calibration, refinement), the coverage analysis and
//! the shared grid; pass two streams the lines again into the strips, IGMs, GLTs and the mosaic
//! ([`super::writer`]); then the mosaic, VRT, coverage and retro.csv ([`super::outputs`]).
//! The options and the summary of a run live here.
//! Must not: hold more than a block of raw lines, or write a file in place.

use std::path::Path;
use std::time::Instant;

use super::align::Alignment;
use super::calibrate::CalibrationFit;
use super::correct::Uncorrected;
use super::correlate::OverlapCorrelation;
use super::coverage::{analyse, PairCoverage};
use super::footprints::Footprints;
use super::grid::Grid;
use super::outputs::{retro_figures, write_outputs};
use super::raster::Resampling;
use super::writer::{fits_tiff, PassTwo, StripWriter, FOOTPRINT_ADVICE};
use super::StripsError;
use crate::georef::layout::open_lines;
use crate::georef::retro::{Sighting, SightingContext, SightingOptions, SurveyPoint};
use crate::georef::{LayoutOptions, LineGeoreferencer, PoseSource, RowSpan, ScannerGeometry, TapeLayout, Terrain};
use crate::tape::Body;

/// Options of `dovetail georef`.
#[derive(Debug, Clone)]
pub struct GeorefOptions {
    pub pixel_m: f64,
    pub resampling: Resampling,
    pub block_lines: usize,
    pub min_row_lines: usize,
    pub gate_m: f64,
    /// The trajectory carries vertical and tilt sigmas.
    pub has_sigmas: bool,
    pub epsg: Option<u32>,
    /// Radiance of a retroreflector disc as a multiple of the saturation DN (the tape
    /// contract: a sample more than about a third covered saturates, so about 3).
    pub retro_brightness: f64,
    /// Align the rows (offset and small rotation per row from the retroreflector anchors and
    /// the tie points between adjacent rows) before rasterizing; the strips, IGM and mosaic are
    /// then on the aligned coordinates, retro.csv keeps the unaligned (independent) sightings.
    pub align: bool,
    /// The planned overlap of adjacent rows, m (reported beside the measured widths).
    pub planned_overlap_m: Option<f64>,
    /// Angular resolution of a disc centroid in IFOVs. 1/40: the RMS across-track angular
    /// error of the fitted centres with the TRUE trajectory on a simulated four-row tape
    /// (seed 3, 23 sightings: 0.026 ifov; docs/georef.md).
    pub centroid_resolution_ifov: f64,
    /// Which correction model aligns the rows: per-row offsets and rotations, one global
    /// boresight and stamp-delay calibration, or whichever the evidence favours
    /// ([`super::calibrate::choose`]).
    pub model: AlignModel,
    /// Write the strips (`strips/row_NN.tif`, `.glt.tif`, `.igm.tif`); without them the rows
    /// still reach the mosaic and the figures.
    pub write_strips: bool,
    /// The tape's topic names (the contract's unless a pipeline renames them).
    pub topics: crate::tape::TopicNames,
    /// Write `mosaic.tif` and `mosaic.vrt`.
    pub write_mosaic: bool,
}

/// The correction model of the alignment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AlignModel {
    /// The global calibration where it is significant and fits no worse (information
    /// criterion) than the per-row corrections, else the per-row corrections.
    #[default]
    Auto,
    /// Per-row offsets and rotations.
    Rows,
    /// One boresight and stamp-delay calibration for the tape.
    Global,
}

impl crate::choice::Choice for AlignModel {
    const ALL: &'static [(Self, &'static str)] =
        &[(AlignModel::Auto, "auto"), (AlignModel::Rows, "rows"), (AlignModel::Global, "global")];
}

impl Default for GeorefOptions {
    fn default() -> Self {
        GeorefOptions {
            pixel_m: 1.0,
            resampling: Resampling::Nearest,
            block_lines: 256,
            min_row_lines: 200,
            gate_m: 10.0,
            has_sigmas: true,
            epsg: None,
            retro_brightness: 3.0,
            align: true,
            planned_overlap_m: None,
            centroid_resolution_ifov: 1.0 / 40.0,
            model: AlignModel::Auto,
            write_strips: true,
            write_mosaic: true,
            topics: crate::tape::TopicNames::default(),
        }
    }
}

/// Per-row figures.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RowSummary {
    pub row: RowSpan,
    pub grid_left_m: f64,
    pub grid_top_m: f64,
    pub cols: usize,
    pub rows: usize,
    pub defined_cells: u64,
    pub hole_cells: u64,
    pub missed_samples: u64,
    /// Image correlation of the row's overlap with the rows before it (`None` for the first
    /// row, or where no tile overlap was evidence).
    pub overlap_correlation: Option<OverlapCorrelation>,
}

/// What a run produced.
#[derive(Debug, Clone, serde::Serialize)]
pub struct GeorefSummary {
    pub epsg: u32,
    pub pixel_m: f64,
    pub grid_left_m: f64,
    pub grid_top_m: f64,
    pub grid_cols: usize,
    pub grid_rows: usize,
    pub lines: usize,
    pub lines_outside_rows: usize,
    pub rows: Vec<RowSummary>,
    #[serde(skip)]
    pub sightings: Vec<Sighting>,
    pub retro_count: usize,
    pub retro_rms_horizontal_m: Option<f64>,
    pub retro_normalized_range_rms: Option<f64>,
    /// Strip alignment (when enabled and there was a row): corrections, tie points, figures.
    pub alignment: Option<Alignment>,
    /// The global boresight and stamp-delay calibration fitted beside the per-row alignment
    /// (unless the model is `rows`), and whether it was applied instead.
    pub calibration: Option<CalibrationFit>,
    /// Per adjacent row pair: overlap width and gap area (coverage.geojson has the polygons).
    pub coverage: Vec<PairCoverage>,
    /// Wall-clock seconds of the run; `None` in byte-reproducible outputs (pipelines).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seconds: Option<f64>,
}

impl GeorefOptions {
    /// What pass one needs of these.
    pub fn layout_options(&self) -> LayoutOptions {
        LayoutOptions { min_row_lines: self.min_row_lines, epsg: self.epsg }
    }

    /// What the detection of the sightings needs of these.
    pub fn sighting_options(&self) -> SightingOptions {
        SightingOptions {
            min_row_lines: self.min_row_lines,
            epsg: self.epsg,
            gate_m: self.gate_m,
            has_sigmas: self.has_sigmas,
            retro_brightness: self.retro_brightness,
            centroid_resolution_ifov: self.centroid_resolution_ifov,
            topics: self.topics.clone(),
        }
    }
}

/// Georeferences every row of a tape into `out` (strips/, mosaic.tif, mosaic.vrt,
/// coverage.geojson, retro.csv).
pub fn georeference_tape(
    tape_path: &Path,
    poses: &dyn PoseSource,
    terrain: &dyn Terrain,
    survey: &[SurveyPoint],
    out: &Path,
    opts: &GeorefOptions,
) -> Result<GeorefSummary, StripsError> {
    let started = Instant::now();
    let tape = open_lines(tape_path, &opts.topics)?;
    let recorded = tape.scanner_config()?.clone();
    let scanner = ScannerGeometry::new(&recorded);
    if !scanner.looks_down() {
        return Err(StripsError::Raster {
            path: tape_path.to_path_buf(),
            detail: format!(
                "the metadata record `dovetail.scanner` gives rays that do not look down (`pixels` {} × \
                 `ifov_rad` {} is a swath of {:.1}°, boresight roll {}, pitch {}, yaw {} rad): correct the record",
                recorded.pixels,
                recorded.ifov_rad,
                (f64::from(recorded.pixels) * recorded.ifov_rad).to_degrees(),
                recorded.boresight_roll_rad,
                recorded.boresight_pitch_rad,
                recorded.boresight_yaw_rad
            ),
        });
    }
    let layout = TapeLayout::read(tape_path, &tape, &scanner, poses, &opts.layout_options())?;
    let georef = LineGeoreferencer { scanner: &scanner, terrain, utm: layout.utm };
    let footprints = Footprints::of(&georef, poses, &layout.stamps_s, &layout.rows)?;
    let sightings = SightingContext::new(&georef, poses, &layout.stamps_s, survey, &opts.sighting_options())
        .measure_blobs(&layout)?;
    let uncorrected = Uncorrected {
        recorded: &recorded,
        georef: &georef,
        poses,
        layout: &layout,
        survey,
        sightings: &sightings,
        opts,
    };
    let corrected = uncorrected.correct(footprints)?;
    let (coverage, coverage_geojson) = analyse(&corrected.footprints.edges, &layout.utm, opts.planned_overlap_m);
    let grid = shared_grid(tape_path, &corrected.footprints, layout.utm.epsg(), opts.pixel_m)?;
    // Pass 2, with the calibrated scanner and stamps where the calibration was taken.
    let (georef, stamps_s) = match &corrected.calibrated {
        Some((scanner, stamps_s)) => (LineGeoreferencer { scanner, ..georef }, stamps_s.as_slice()),
        None => (georef, layout.stamps_s.as_slice()),
    };
    let pass = PassTwo {
        tape_path,
        georef: &georef,
        poses,
        layout: &layout,
        stamps_s,
        corrections: &corrected.corrections,
        footprints: &corrected.footprints,
        opts,
        strips_dir: out.join("strips"),
    };
    let mut strips = StripWriter::new(pass, grid);
    for m in tape.messages()? {
        let Body::ScannerLine(line) = m.body else { continue };
        strips.push_line(m.seq as usize, line.pixels, m.stamp.as_secs_f64())?;
    }
    let (rows, mosaic) = strips.finish()?;
    write_outputs(out, opts.write_mosaic.then_some(&mosaic), &coverage_geojson, &sightings)?;
    let (retro_rms_horizontal_m, retro_normalized_range_rms) = retro_figures(&sightings);
    Ok(GeorefSummary {
        epsg: layout.utm.epsg(),
        pixel_m: opts.pixel_m,
        grid_left_m: grid.left_m,
        grid_top_m: grid.top_m,
        grid_cols: grid.cols,
        grid_rows: grid.rows,
        lines: layout.stamps_s.len(),
        lines_outside_rows: layout.lines_outside_rows(),
        rows,
        retro_count: sightings.len(),
        sightings,
        retro_rms_horizontal_m,
        retro_normalized_range_rms,
        alignment: corrected.alignment,
        calibration: corrected.calibration,
        coverage,
        seconds: Some(started.elapsed().as_secs_f64()),
    })
}

/// The grid over every row's (corrected) box, a pixel beyond it on every side; an error where
/// no ray met the terrain or the mosaic would not fit a GeoTIFF.
fn shared_grid(tape_path: &Path, footprints: &Footprints, epsg: u32, px: f64) -> Result<Grid, StripsError> {
    let all = footprints.all();
    let bad = |detail: String| StripsError::Raster { path: tape_path.to_path_buf(), detail };
    if !(all[0] <= all[2] && all[1] <= all[3]) {
        return Err(bad(format!("no ray of any row met the terrain; {FOOTPRINT_ADVICE}")));
    }
    // The mosaic: one u16 per cell, in strips.
    let (cols, rows) = ((all[2] - all[0]) / px + 4.0, (all[3] - all[1]) / px + 4.0);
    if !fits_tiff(cols * rows * 2.0) {
        return Err(bad(format!(
            "the rows' footprint is {:.0} × {:.0} m, {cols:.0} × {rows:.0} cells of {px} m: more than a GeoTIFF \
             mosaic holds (4 GiB); {FOOTPRINT_ADVICE}",
            all[2] - all[0],
            all[3] - all[1]
        )));
    }
    Ok(Grid::covering(epsg, px, all[0] - px, all[1] - px, all[2] + px, all[3] + px))
}
