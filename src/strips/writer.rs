//! Pass two over a tape's lines: the lines of each row, in blocks of `block_lines`, are
//! georeferenced (moved by the row's correction) while the block before is rasterized; each
//! block's IGM rows are appended to `row_NN.igm.tif`, and the strip and GLT tiles the raster
//! finishes are written and merged into the mosaic ([`super::files`]). At the end of a row its
//! files are closed and its figures kept. [`rasterize_row`] is the same for one row held in
//! memory, without the IGM, GLT and mosaic.
//! Must not: hold more than a block of raw lines (and the block waiting to be rasterized), or
//! write a file in place.

use std::path::{Path, PathBuf};

use super::align::RowCorrection;
use super::correlate::summarize;
use super::files::{Mosaic, StripFiles};
use super::footprints::{corrected_boxes, Footprints};
use super::geotiff::{GeoTiffWriter, RasterShape, SampleType};
use super::grid::Grid;
use super::raster::{StripCells, StripRaster};
use super::run::{GeorefOptions, RowSummary};
use super::tiled::TILE;
use super::StripsError;
use crate::georef::{GroundPoint, LineGeoreferencer, PoseSource, TapeLayout};

/// What to check when a footprint is too large for its files.
pub const FOOTPRINT_ADVICE: &str = "check the scanner record `dovetail.scanner` (`ifov_rad`, the boresight angles, \
     `lever_arm_m`), the mission's `terrain_height_m` and the trajectory, or give a larger pixel size";

/// Whether a file of `bytes` pixel data (and its directory) fits a classic TIFF.
pub fn fits_tiff(bytes: f64) -> bool {
    bytes + f64::from(1u32 << 20) <= f64::from(u32::MAX)
}

/// How a row's lines become ground points: the georeferencer, the trajectory, and the row's
/// alignment correction.
#[derive(Clone, Copy)]
pub struct RowRays<'a> {
    pub georef: &'a LineGeoreferencer<'a>,
    pub poses: &'a dyn PoseSource,
    pub correction: &'a RowCorrection,
}

impl RowRays<'_> {
    /// The ground points of the lines stamped `stamps_s` (row-major, a line's samples in
    /// order), moved by the correction.
    fn ground(&self, stamps_s: &[f64]) -> Result<Vec<GroundPoint>, StripsError> {
        let mut ground = self.georef.block(self.poses, stamps_s)?;
        for p in ground.iter_mut().filter(|p| p.is_hit()) {
            (p.east_m, p.north_m) = self.correction.apply(p.east_m, p.north_m);
        }
        Ok(ground)
    }
}

/// A row's blocks of lines on their way into the strip: the rays of a block are cast while the
/// block before it is rasterized (the two overlap on the cores; the result does not depend on
/// it), so one block waits here between the two.
#[derive(Default)]
struct RowPipeline {
    pending: Option<(Vec<GroundPoint>, Vec<Vec<u16>>)>,
}

impl RowPipeline {
    /// Casts the rays of a new block while the previous block is rasterized and `drain` takes
    /// the tiles it finished; returns the new block's ground points (its IGM rows).
    fn push(
        &mut self,
        rays: &RowRays,
        stamps_s: &[f64],
        dn: Vec<Vec<u16>>,
        raster: &mut StripRaster,
        drain: &mut (dyn FnMut(&mut StripCells) -> Result<(), StripsError> + Send),
    ) -> Result<&[GroundPoint], StripsError> {
        let previous = self.pending.take();
        let (ground, drained) = rayon::join(
            || rays.ground(stamps_s),
            || match previous {
                Some((g, d)) => raster.push_block_draining(&g, d, drain),
                None => drain(&mut raster.cells),
            },
        );
        drained?;
        Ok(&self.pending.insert((ground?, dn)).0)
    }

    /// Rasterizes the block still waiting.
    fn flush(&mut self, raster: &mut StripRaster) {
        if let Some((g, d)) = self.pending.take() {
            raster.push_block(&g, d);
        }
    }
}

/// One row being written: its raster, strip and GLT files, IGM, and the block of lines held.
struct RowWriter {
    /// Index of the row in the layout.
    k: usize,
    raster: StripRaster,
    files: StripFiles,
    /// `None` when the strips are not among the outputs.
    igm: Option<GeoTiffWriter>,
    /// The lines held: tape line index and DN.
    block: Vec<(usize, Vec<u16>)>,
    missed: u64,
    pipeline: RowPipeline,
}

impl RowWriter {
    /// Georeferences the block of lines held into the pipeline, appends the IGM rows of the
    /// block cast, and merges the tiles the raster finished into the mosaic.
    fn push_block(&mut self, rays: &RowRays, stamps_s: &[f64], mosaic: &mut Mosaic) -> Result<(), StripsError> {
        let stamps: Vec<f64> = self.block.iter().map(|(i, _)| stamps_s[*i]).collect();
        let dn = self.block.drain(..).map(|(_, dn)| dn).collect();
        let files = &mut self.files;
        let ground =
            self.pipeline.push(rays, &stamps, dn, &mut self.raster, &mut |r| files.put(r, Some(&mut *mosaic)))?;
        let mut igm = Vec::with_capacity(ground.len() * 3);
        for p in ground {
            igm.extend_from_slice(&[p.east_m, p.north_m, p.height_m]);
        }
        if let Some(w) = self.igm.as_mut() {
            w.write_rows(&igm)?;
        }
        self.missed += ground.iter().filter(|p| !p.is_hit()).count() as u64;
        Ok(())
    }

    /// Pushes the lines held, writes the tiles the raster finished.
    fn flush(&mut self, rays: &RowRays, stamps_s: &[f64], mosaic: &mut Mosaic) -> Result<(), StripsError> {
        if !self.block.is_empty() {
            self.push_block(rays, stamps_s, mosaic)?;
        }
        self.files.put(&mut self.raster.cells, Some(mosaic))
    }

    /// Pushes the last lines, rasterizes the last pair, writes every remaining tile and closes
    /// the files; returns the row's figures.
    fn finish(
        mut self,
        rays: &RowRays,
        stamps_s: &[f64],
        mosaic: &mut Mosaic,
        layout: &TapeLayout,
    ) -> Result<RowSummary, StripsError> {
        if !self.block.is_empty() {
            self.push_block(rays, stamps_s, mosaic)?;
        }
        self.pipeline.flush(&mut self.raster);
        let holes = self.raster.finish();
        self.files.put(&mut self.raster.cells, Some(mosaic))?;
        let (r, w) = (&layout.rows[self.k], self.raster.grid);
        if let Some(w) = self.igm {
            w.finish()?;
        }
        let overlap_correlation = summarize(&self.files.shifts);
        let shift = overlap_correlation
            .as_ref()
            .map_or("–".to_string(), |o| format!("{:+.3} / {:+.3}", o.median_dx_px, o.median_dy_px));
        tracing::info!(row = r.number, holes, "strip done; overlap shift to the rows before (median): {shift} px");
        self.files.finish(&self.raster)?;
        Ok(RowSummary {
            row: r.clone(),
            grid_left_m: w.left_m,
            grid_top_m: w.top_m,
            cols: w.cols,
            rows: w.rows,
            defined_cells: self.raster.defined(),
            hole_cells: holes,
            missed_samples: self.missed,
            overlap_correlation,
        })
    }
}

/// What pass two works on: the layout, the corrected rows and where the strips go.
pub struct PassTwo<'a> {
    /// The tape, for the errors.
    pub tape_path: &'a Path,
    pub georef: &'a LineGeoreferencer<'a>,
    pub poses: &'a dyn PoseSource,
    pub layout: &'a TapeLayout,
    /// The line stamps the lines are georeferenced at (calibrated where a calibration was
    /// taken).
    pub stamps_s: &'a [f64],
    pub corrections: &'a [RowCorrection],
    pub footprints: &'a Footprints,
    pub opts: &'a GeorefOptions,
    /// The folder of the strips, IGMs and GLTs.
    pub strips_dir: PathBuf,
}

/// Pass two under way: the row being written, the rows done and the mosaic.
pub struct StripWriter<'a> {
    pass: PassTwo<'a>,
    mosaic: Mosaic,
    current: Option<RowWriter>,
    rows: Vec<RowSummary>,
}

impl<'a> StripWriter<'a> {
    /// Starts pass two with an empty mosaic on `grid`.
    pub fn new(pass: PassTwo<'a>, grid: Grid) -> Self {
        StripWriter { pass, mosaic: Mosaic::new(grid), current: None, rows: Vec::new() }
    }

    fn rays(&self, k: usize) -> RowRays<'a> {
        RowRays { georef: self.pass.georef, poses: self.pass.poses, correction: &self.pass.corrections[k] }
    }

    /// Takes tape line `line` (its index among the scan lines, and its DN); a line outside
    /// every row is passed over.
    pub fn push_line(&mut self, line: usize, pixels: Vec<u16>, stamp_s: f64) -> Result<(), StripsError> {
        let Some(k) = self.pass.layout.row_of(line) else { return Ok(()) };
        if self.current.as_ref().is_some_and(|c| c.k != k) {
            self.finish_row()?;
        }
        if self.current.is_none() {
            self.current = Some(self.start_row(k)?);
        }
        let n = self.pass.georef.scanner.pixels;
        if pixels.len() != n {
            return Err(StripsError::Input(format!(
                "{}: scan line {line} (stamp {stamp_s:.6} s) has {} samples, the scanner record \
                 `dovetail.scanner` says {n} (`pixels`); the tape is inconsistent: correct the record",
                self.pass.tape_path.display(),
                pixels.len()
            )));
        }
        let rays = self.rays(k);
        let Some(c) = self.current.as_mut() else { return Ok(()) };
        c.block.push((line, pixels));
        if c.block.len() >= self.pass.opts.block_lines {
            c.flush(&rays, self.pass.stamps_s, &mut self.mosaic)?;
        }
        Ok(())
    }

    /// The files and raster of row `k`.
    fn start_row(&self, k: usize) -> Result<RowWriter, StripsError> {
        let (pass, px) = (&self.pass, self.pass.opts.pixel_m);
        let scanner = pass.georef.scanner;
        let r = &pass.layout.rows[k];
        let b = pass.footprints.boxes[k];
        let w = self.mosaic.grid.window(b[0] - px, b[1] - px, b[2] + px, b[3] + px);
        // The GLT (two i32 per cell, whole tiles) and the IGM (three f64 per sample) are the
        // largest files of a row.
        let glt_bytes = (w.cols.div_ceil(TILE) * TILE) as f64 * (w.rows.div_ceil(TILE) * TILE) as f64 * 8.0;
        let igm_bytes = scanner.pixels as f64 * r.lines() as f64 * 24.0;
        if !fits_tiff(glt_bytes) || !fits_tiff(igm_bytes) {
            return Err(StripsError::Raster {
                path: pass.tape_path.to_path_buf(),
                detail: format!(
                    "row {}: {} lines of {} samples on a footprint of {} × {} cells of {px} m do not fit a \
                     GeoTIFF (4 GiB); {}",
                    r.number,
                    r.lines(),
                    scanner.pixels,
                    w.cols,
                    w.rows,
                    FOOTPRINT_ADVICE
                ),
            });
        }
        let igm_path = pass.strips_dir.join(format!("row_{:02}.igm.tif", r.number));
        let write = pass.opts.write_strips;
        let igm = write
            .then(|| {
                GeoTiffWriter::create_with_crs(
                    &igm_path,
                    RasterShape::new(scanner.pixels as u32, r.lines() as u32, 3, SampleType::F64),
                    pass.georef.utm.epsg(),
                )
            })
            .transpose()?;
        let mut raster = StripRaster::new(w, scanner.pixels, scanner.ifov_rad, pass.opts.resampling)?;
        raster.schedule(&corrected_boxes(&pass.footprints.line_boxes[r.first_line..r.end_line], &pass.corrections[k]));
        let name = format!("row_{:02}", r.number);
        let files = StripFiles::create(
            &pass.strips_dir.join(format!("{name}.tif")),
            Some(&pass.strips_dir.join(format!("{name}.glt.tif"))),
            w,
            write,
        )?;
        Ok(RowWriter {
            k,
            files,
            raster,
            igm,
            block: Vec::with_capacity(pass.opts.block_lines),
            missed: 0,
            pipeline: RowPipeline::default(),
        })
    }

    /// Finishes the row being written, if any.
    fn finish_row(&mut self) -> Result<(), StripsError> {
        let Some(c) = self.current.take() else { return Ok(()) };
        let rays = self.rays(c.k);
        let summary = c.finish(&rays, self.pass.stamps_s, &mut self.mosaic, self.pass.layout)?;
        self.rows.push(summary);
        Ok(())
    }

    /// Finishes the last row; returns every row's figures and the mosaic.
    pub fn finish(mut self) -> Result<(Vec<RowSummary>, Mosaic), StripsError> {
        self.finish_row()?;
        Ok((self.rows, self.mosaic))
    }
}

/// Georeferences and rasterizes one row whose lines are in memory (stamps in UTC seconds, DN
/// per line) onto `window` and writes the strip GeoTIFF to `path`: pass 2 of
/// `georeference_tape` for one row without the IGM, GLT and mosaic files, block by block as
/// there. The benchmark against `gdalwarp -geoloc` times this (examples/georef_vs_gdalwarp.rs).
/// Returns the strip's hole count and the most memory its raster held at once, bytes.
pub fn rasterize_row(
    rays: &RowRays,
    stamps_s: &[f64],
    dn: Vec<Vec<u16>>,
    window: Grid,
    opts: &GeorefOptions,
    path: &Path,
) -> Result<(u64, usize), StripsError> {
    let scanner = rays.georef.scanner;
    let mut raster = StripRaster::new(window, scanner.pixels, scanner.ifov_rad, opts.resampling)?;
    let boxes = rays.georef.line_boxes(rays.poses, stamps_s)?;
    raster.schedule(&corrected_boxes(&boxes, rays.correction));
    let mut files = StripFiles::create(path, None, window, true)?;
    let block = opts.block_lines.max(1);
    let mut peak_bytes = 0;
    let mut dn = dn.into_iter();
    let mut pipeline = RowPipeline::default();
    for stamps in stamps_s.chunks(block) {
        let lines = dn.by_ref().take(stamps.len()).collect();
        pipeline.push(rays, stamps, lines, &mut raster, &mut |r| files.put(r, None))?;
        peak_bytes = peak_bytes.max(raster.memory_bytes());
    }
    pipeline.flush(&mut raster);
    let holes = raster.finish();
    peak_bytes = peak_bytes.max(raster.memory_bytes());
    files.put(&mut raster.cells, None)?;
    files.finish(&raster)?;
    Ok((holes, peak_bytes))
}
