//! Georeferencing a tape into strips, in two streaming passes.
//!
//! Pass 1 reads only the line stamps, cuts the rows ([`super::rows`]), georeferences the two
//! edge samples and the centre of every line to find each row's footprint, and lays the shared
//! grid over them (UTM zone of the patch centre unless the mission names one). Pass 2 streams
//! the lines again in blocks of `block_lines`: each block is georeferenced in parallel, its IGM
//! rows appended to `row_NN.igm.tif`, its lines pushed through the strip rasterizer and the
//! blob tracker. At the end of a row the strip and GLT are written and merged into the mosaic.
//! Must not: hold more than a block of raw lines, or write a file in place.

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;

use super::align::{align, Alignment, RowCorrection};
use super::calibrate::{choose, CalibrationFit, Remeasured};
use super::correlate::{summarize, tile_shift, OverlapCorrelation, TileShift};
use super::coverage::{analyse, PairCoverage, RowEdges};
use super::geotiff::{GeoTiffWriter, RasterShape, Sample, SampleType};
use super::grid::Grid;
use super::raster::{Resampling, StripCells, StripRaster};
use super::rows::{find_rows, RowSpan};
use super::tiled::{Tiled, TILE};
use super::StripsError;
use crate::export::atomic::write_atomic;
use crate::georef::retro::{retro_csv, Blob, BlobTracker, Sighting, SightingContext, SurveyPoint};
use crate::geo::Utm;
use crate::georef::{GeorefError, GroundPoint, LineGeoreferencer, PoseSource, ScannerGeometry, Terrain};
use crate::tape::{Body, ReadOptions, Stream, Tape};

/// Times at most a global calibration is refined on the blobs measured again with it.
const CALIBRATION_REFINEMENTS: usize = 3;

/// Lines between the edge points kept for the coverage analysis.
const EDGE_EVERY_LINES: usize = 20;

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
    pub seconds: f64,
}

fn tape_lines(path: &Path) -> Result<Tape, StripsError> {
    let opts = ReadOptions { required: vec![Stream::ScannerLine], ..ReadOptions::default() };
    Ok(Tape::open(path, &opts)?)
}

/// Pass 1 over a tape's lines: the stamps, the saturated blobs (the retroreflectors, needed
/// for the alignment before anything is rasterized; a pause of the recorder closes every open
/// blob), the rows, and the UTM zone (the mission's, else that of the mean IMU position over
/// the rows).
#[allow(clippy::type_complexity)]
fn pass_one(
    tape_path: &Path,
    tape: &Tape,
    scanner: &ScannerGeometry,
    poses: &dyn PoseSource,
    opts: &GeorefOptions,
) -> Result<(Vec<f64>, Vec<Blob>, Vec<RowSpan>, Utm), StripsError> {
    let mission_epsg = tape.mission_config().ok().and_then(|m| m.utm_epsg);
    let n = scanner.pixels;
    let mut stamps_s: Vec<f64> = Vec::new();
    let mut tracker = BlobTracker::new(scanner.saturation_dn);
    let mut blobs = Vec::new();
    for m in tape.messages()? {
        if let Body::ScannerLine(line) = m.body {
            let t = m.stamp.as_secs_f64();
            if stamps_s.last().is_some_and(|&p| t - p > 0.5) {
                blobs.extend(tracker.finish(n));
            }
            if line.pixels.len() == n {
                tracker.push(stamps_s.len(), &line.pixels);
            }
            stamps_s.push(t);
        }
    }
    blobs.extend(tracker.finish(n));
    let rows = find_rows(&stamps_s, poses, opts.min_row_lines);
    if rows.is_empty() {
        return Err(StripsError::Input(format!(
            "{}: no flight row found among {} lines",
            tape_path.display(),
            stamps_s.len()
        )));
    }
    let (mut lat, mut lon, mut k) = (0.0, 0.0, 0.0);
    for r in &rows {
        for i in (r.first_line..r.end_line).step_by(50) {
            let p = poses.pose_at(stamps_s[i])?;
            lat += p.position.lat_deg;
            lon += p.position.lon_deg;
            k += 1.0;
        }
    }
    let utm = match opts.epsg.or(mission_epsg) {
        Some(e) => Utm::from_epsg(e).map_err(GeorefError::from)?,
        None => Utm::of_point(lat / k, lon / k).map_err(GeorefError::from)?,
    };
    Ok((stamps_s, blobs, rows, utm))
}

/// Per line, the index of its row (`usize::MAX` outside every row).
fn row_of_line(rows: &[RowSpan], lines: usize) -> Vec<usize> {
    let mut row_of_line = vec![usize::MAX; lines];
    for (k, r) in rows.iter().enumerate() {
        row_of_line[r.first_line..r.end_line].fill(k);
    }
    row_of_line
}

/// The sightings of the blobs that start inside a row (`row_of_line` from [`row_of_line`]), in
/// row and line order.
#[allow(clippy::too_many_arguments)]
fn measure_blobs(
    georef: &LineGeoreferencer,
    poses: &dyn PoseSource,
    stamps_s: &[f64],
    blobs: &[Blob],
    rows: &[RowSpan],
    row_of_line: &[usize],
    survey: &[SurveyPoint],
    opts: &GeorefOptions,
) -> Result<Vec<Sighting>, StripsError> {
    let ctx = SightingContext {
        georef,
        poses,
        stamps_s,
        survey,
        gate_m: opts.gate_m,
        has_sigmas: opts.has_sigmas,
        retro_brightness: opts.retro_brightness,
        centroid_resolution_ifov: opts.centroid_resolution_ifov,
    };
    let mut sightings: Vec<Sighting> = Vec::new();
    for b in blobs {
        let Some(&k) = row_of_line.get(b.first_line()).filter(|k| **k != usize::MAX) else { continue };
        if let Some(s) = ctx.measure(b, rows[k].number)? {
            sightings.push(s);
        }
    }
    sightings.sort_by(|a, b| a.row.cmp(&b.row).then(a.line.total_cmp(&b.line)));
    Ok(sightings)
}

/// The retroreflector sightings of a tape seen with `poses`, without writing anything (the
/// detection of [`georeference_tape`]: same rows, blobs, gate and σ), and the tape's scanner.
pub fn find_sightings(
    tape_path: &Path,
    poses: &dyn PoseSource,
    terrain: &dyn Terrain,
    survey: &[SurveyPoint],
    opts: &GeorefOptions,
) -> Result<(Vec<Sighting>, ScannerGeometry), StripsError> {
    let tape = tape_lines(tape_path)?;
    let scanner = ScannerGeometry::new(tape.scanner_config()?);
    let (stamps_s, blobs, rows, utm) = pass_one(tape_path, &tape, &scanner, poses, opts)?;
    let georef = LineGeoreferencer { scanner: &scanner, terrain, utm };
    let row_of_line = row_of_line(&rows, stamps_s.len());
    let sightings = measure_blobs(&georef, poses, &stamps_s, &blobs, &rows, &row_of_line, survey, opts)?;
    Ok((sightings, scanner))
}

/// Row footprints of pass 1: each row's box, its edge points (every [`EDGE_EVERY_LINES`] lines)
/// and the box of every line.
#[allow(clippy::type_complexity)]
fn row_geometry(
    georef: &LineGeoreferencer,
    poses: &dyn PoseSource,
    stamps_s: &[f64],
    rows: &[RowSpan],
) -> Result<(Vec<[f64; 4]>, Vec<RowEdges>, Vec<Option<[f64; 4]>>), StripsError> {
    let n = georef.scanner.pixels;
    let mut boxes = Vec::new();
    let mut edges = Vec::new();
    let mut line_boxes: Vec<Option<[f64; 4]>> = vec![None; stamps_s.len()];
    for r in rows {
        let mut b = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
        let mut e = RowEdges { row: r.number, ..RowEdges::default() };
        // Each line's box and its edge and centre points, in parallel.
        let row_boxes = georef.line_boxes(poses, &stamps_s[r.first_line..r.end_line])?;
        line_boxes[r.first_line..r.end_line].copy_from_slice(&row_boxes);
        let per_line: Vec<[GroundPoint; 3]> = (r.first_line..r.end_line)
            .into_par_iter()
            .map(|i| {
                let pose = poses.pose_at(stamps_s[i])?;
                Ok([0.5, n as f64 / 2.0, n as f64 - 0.5].map(|s| georef.ground(&georef.ray(&pose, s))))
            })
            .collect::<Result<_, StripsError>>()?;
        for (i, points) in (r.first_line..r.end_line).zip(per_line) {
            let keep_edge = (i - r.first_line) % EDGE_EVERY_LINES == 0 || i + 1 == r.end_line;
            for (k, p) in points.into_iter().enumerate() {
                if p.is_hit() {
                    b = [b[0].min(p.east_m), b[1].min(p.north_m), b[2].max(p.east_m), b[3].max(p.north_m)];
                    match k {
                        0 if keep_edge => e.left.push((p.east_m, p.north_m)),
                        2 if keep_edge => e.right.push((p.east_m, p.north_m)),
                        _ => {}
                    }
                }
            }
        }
        boxes.push(b);
        edges.push(e);
    }
    Ok((boxes, edges, line_boxes))
}

/// Georeferences every row of a tape into `out` (strips/, mosaic.tif, mosaic.vrt, retro.csv).
pub fn georeference_tape(
    tape_path: &Path,
    poses: &dyn PoseSource,
    terrain: &dyn Terrain,
    survey: &[SurveyPoint],
    out: &Path,
    opts: &GeorefOptions,
) -> Result<GeorefSummary, StripsError> {
    let started = Instant::now();
    let tape = tape_lines(tape_path)?;
    let recorded = tape.scanner_config()?.clone();
    let scanner = ScannerGeometry::new(&recorded);
    let n = scanner.pixels;
    let (stamps_s, blobs, rows, utm) = pass_one(tape_path, &tape, &scanner, poses, opts)?;
    let georef = LineGeoreferencer { scanner: &scanner, terrain, utm };
    let (mut boxes, mut edges, mut line_boxes) = row_geometry(&georef, poses, &stamps_s, &rows)?;
    // Sightings, then the alignment; each row's box follows its correction.
    let row_of_line = row_of_line(&rows, stamps_s.len());
    let sightings = measure_blobs(&georef, poses, &stamps_s, &blobs, &rows, &row_of_line, survey, opts)?;
    let centres: Vec<(usize, f64, f64)> =
        rows.iter().zip(&boxes).map(|(r, b)| (r.number, 0.5 * (b[0] + b[2]), 0.5 * (b[1] + b[3]))).collect();
    let sigma_survey_m = survey.iter().map(|s| s.sigma_horizontal_m).sum::<f64>() / survey.len().max(1) as f64;
    let alignment =
        (opts.align && !survey.is_empty()).then(|| align(&centres, &sightings, sigma_survey_m, opts.pixel_m));
    let mut corrections: Vec<RowCorrection> = match &alignment {
        Some(a) => a.corrections.clone(),
        None => centres.iter().map(|c| RowCorrection::identity(c.0, c.1, c.2)).collect(),
    };
    // The global calibration beside the per-row alignment; where it is taken, the lines are
    // georeferenced again with it (pass 1's footprints follow) and the rows keep no correction.
    let mut calibration = match &alignment {
        Some(a) if opts.model != AlignModel::Rows => {
            let seen = |c: &&RowCorrection| sightings.iter().any(|s| s.row == c.row);
            let unknowns = a.corrections.iter().filter(seen).map(|c| 2 + usize::from(c.rotation_estimated)).sum();
            choose(&georef, &recorded, poses, &sightings, sigma_survey_m, &a.corrections, unknowns, opts.pixel_m)?.map(
                |mut fit| {
                    fit.chosen |= opts.model == AlignModel::Global;
                    fit
                },
            )
        }
        _ => None,
    };
    if let Some(a) = &alignment {
        let px = |v: Option<f64>| v.map_or("–".to_string(), |v| format!("{v:.3}"));
        tracing::info!(
            anchors = a.anchors,
            ties = a.ties.len(),
            "per-row alignment: misregistration at the ties {} px → {} px",
            px(a.tie_rms_before_px),
            px(a.tie_rms_after_px)
        );
    }
    let calibrated_scanner;
    let calibrated_stamps_s: Vec<f64>;
    let (georef, stamps_s) = match calibration.as_mut().filter(|c| c.chosen) {
        Some(fit) => {
            // Refined: the blobs measured again with the calibration and the fit repeated on
            // them (the model is linearized about the calibration so far).
            let mut total = fit.calibration;
            let mut settled = false;
            let (again, scanner, stamps) = loop {
                let scanner = total.scanner(&recorded);
                let stamps: Vec<f64> = stamps_s.iter().map(|t| t - total.stamp_delay_s).collect();
                let g = LineGeoreferencer { scanner: &scanner, terrain, utm };
                let again = measure_blobs(&g, poses, &stamps, &blobs, &rows, &row_of_line, survey, opts)?;
                let step = match settled || fit.refinements == CALIBRATION_REFINEMENTS {
                    true => None,
                    false => choose(&g, &total.config(&recorded), poses, &again, sigma_survey_m, &[], 0, opts.pixel_m)?,
                };
                let Some(step) = step else { break (again, scanner, stamps) };
                total = total.plus(&step.calibration);
                fit.refinements += 1;
                (fit.sigma, fit.tie_rms_after_px, fit.tie_max_after_px) =
                    (step.sigma, step.tie_rms_after_px, step.tie_max_after_px);
                (fit.anchor_rms_after_m, fit.rejected) = (step.anchor_rms_after_m, step.rejected);
                // A negligible step: measured once more with it, and done.
                settled = step.calibration.is_negligible();
            };
            fit.calibration = total;
            fit.remeasured = Some(Remeasured::of(&again, opts.pixel_m));
            (calibrated_scanner, calibrated_stamps_s) = (scanner, stamps);
            let georef = LineGeoreferencer { scanner: &calibrated_scanner, terrain, utm };
            (boxes, edges, line_boxes) = row_geometry(&georef, poses, &calibrated_stamps_s, &rows)?;
            corrections = rows
                .iter()
                .zip(&boxes)
                .map(|(r, b)| RowCorrection::identity(r.number, 0.5 * (b[0] + b[2]), 0.5 * (b[1] + b[3])))
                .collect();
            (georef, calibrated_stamps_s.as_slice())
        }
        None => (georef, stamps_s.as_slice()),
    };
    if let Some(fit) = &calibration {
        let c = fit.calibration;
        tracing::info!(
            taken = fit.chosen,
            "global calibration: roll {:.3}, pitch {:.3}, yaw {:.3} mrad, stamp delay {:.2} ms; \
             information criterion {:.1} (global) vs {:.1} (per row)",
            1e3 * c.roll_rad,
            1e3 * c.pitch_rad,
            1e3 * c.yaw_rad,
            1e3 * c.stamp_delay_s,
            fit.bic_global,
            fit.bic_rows
        );
    }
    for (e, c) in edges.iter_mut().zip(&corrections) {
        for p in e.left.iter_mut().chain(e.right.iter_mut()) {
            *p = c.apply(p.0, p.1);
        }
    }
    let (coverage, coverage_geojson) = analyse(&edges, &utm, opts.planned_overlap_m);
    drop(edges);
    for (b, c) in boxes.iter_mut().zip(&corrections) {
        *b = corrected_box(b, c);
    }
    let all = boxes.iter().fold([f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY], |a, b| {
        [a[0].min(b[0]), a[1].min(b[1]), a[2].max(b[2]), a[3].max(b[3])]
    });
    let px = opts.pixel_m;
    let grid = Grid::covering(utm.epsg(), px, all[0] - px, all[1] - px, all[2] + px, all[3] + px);
    let mosaic_dn = Tiled::new(grid.cols, grid.rows, 0u16);
    let mosaic_score = Tiled::new(grid.cols, grid.rows, f32::INFINITY);
    let strips_dir = out.join("strips");
    // Pass 2.
    let mut row_summaries = Vec::new();
    struct Current {
        k: usize,
        raster: StripRaster,
        files: StripFiles,
        igm: GeoTiffWriter,
        block: Vec<(usize, Vec<u16>)>,
        missed: u64,
        holes: u64,
        pipeline: RowPipeline,
    }
    let mut mosaic = Mosaic { dn: mosaic_dn, score: mosaic_score, grid };
    let mut cur: Option<Current> = None;
    let block_to_files = |c: &mut Current, mosaic: &mut Mosaic| -> Result<(), StripsError> {
        let stamps: Vec<f64> = c.block.iter().map(|(i, _)| stamps_s[*i]).collect();
        let dn = c.block.drain(..).map(|(_, dn)| dn).collect();
        let files = &mut c.files;
        let ground = c.pipeline.push(&georef, poses, &corrections[c.k], &stamps, dn, &mut c.raster, &mut |r| {
            files.put(r, Some(&mut *mosaic))
        })?;
        let mut igm = Vec::with_capacity(ground.len() * 3);
        for p in ground {
            igm.extend_from_slice(&[p.east_m, p.north_m, p.height_m]);
        }
        c.igm.write_rows(&igm)?;
        c.missed += ground.iter().filter(|p| !p.is_hit()).count() as u64;
        Ok(())
    };
    // Georeferences the block of lines held, and at the row's end the last pair; writes the
    // tiles the raster finished.
    let mut flush = |c: &mut Current, last: bool| -> Result<(), StripsError> {
        if !c.block.is_empty() {
            block_to_files(c, &mut mosaic)?;
        }
        if last {
            c.pipeline.flush(&mut c.raster);
            c.holes = c.raster.finish();
        }
        c.files.put(&mut c.raster.cells, Some(&mut mosaic))
    };
    let mut finish_row =
        |c: Current, flush: &mut dyn FnMut(&mut Current, bool) -> Result<(), StripsError>| -> Result<(), StripsError> {
            let mut c = c;
            flush(&mut c, true)?;
            let (holes, r, w) = (c.holes, &rows[c.k], c.raster.grid);
            c.igm.finish()?;
            let overlap_correlation = summarize(&c.files.shifts);
            let shift = overlap_correlation
                .as_ref()
                .map_or("–".to_string(), |o| format!("{:+.3} / {:+.3}", o.median_dx_px, o.median_dy_px));
            tracing::info!(row = r.number, holes, "strip done; overlap shift to the rows before (median): {shift} px");
            c.files.finish(&c.raster)?;
            row_summaries.push(RowSummary {
                row: r.clone(),
                grid_left_m: w.left_m,
                grid_top_m: w.top_m,
                cols: w.cols,
                rows: w.rows,
                defined_cells: c.raster.defined(),
                hole_cells: holes,
                missed_samples: c.missed,
                overlap_correlation,
            });
            Ok(())
        };
    for m in tape.messages()? {
        let Body::ScannerLine(line) = m.body else { continue };
        let i = m.seq as usize;
        let Some(&k) = row_of_line.get(i).filter(|k| **k != usize::MAX) else { continue };
        if cur.as_ref().is_some_and(|c| c.k != k) {
            if let Some(c) = cur.take() {
                finish_row(c, &mut flush)?;
            }
        }
        if cur.is_none() {
            let r = &rows[k];
            let b = boxes[k];
            let w = grid.window(b[0] - px, b[1] - px, b[2] + px, b[3] + px);
            let igm_path = strips_dir.join(format!("row_{:02}.igm.tif", r.number));
            let igm = GeoTiffWriter::create_with_crs(
                &igm_path,
                RasterShape::new(n as u32, r.lines() as u32, 3, SampleType::F64),
                utm.epsg(),
            )?;
            let mut raster = StripRaster::new(w, n, scanner.ifov_rad, opts.resampling);
            let corr = &corrections[k];
            raster.schedule(&corrected_boxes(&line_boxes[r.first_line..r.end_line], corr));
            let name = format!("row_{:02}", r.number);
            cur = Some(Current {
                k,
                files: StripFiles::create(
                    &strips_dir.join(format!("{name}.tif")),
                    Some(&strips_dir.join(format!("{name}.glt.tif"))),
                    w,
                )?,
                raster,
                igm,
                block: Vec::with_capacity(opts.block_lines),
                missed: 0,
                holes: 0,
                pipeline: RowPipeline::default(),
            });
        }
        if let Some(c) = cur.as_mut() {
            if line.pixels.len() != n {
                return Err(StripsError::Input(format!("line {i} has {} samples, the scanner {n}", line.pixels.len())));
            }
            c.block.push((i, line.pixels));
            if c.block.len() >= opts.block_lines {
                flush(c, false)?;
            }
        }
    }
    if let Some(c) = cur.take() {
        finish_row(c, &mut flush)?;
    }
    drop(finish_row);
    drop(flush);
    write_tiled(&out.join("mosaic.tif"), &grid, &[&mosaic.dn], "0")?;
    write_vrt(&out.join("mosaic.vrt"), &grid)?;
    let geojson_path = out.join("coverage.geojson");
    write_atomic(&geojson_path, coverage_geojson.as_bytes())
        .map_err(|e| StripsError::Io { path: geojson_path, source: e })?;
    let csv_path = out.join("retro.csv");
    write_atomic(&csv_path, retro_csv(&sightings).as_bytes())
        .map_err(|e| StripsError::Io { path: csv_path, source: e })?;
    let rms = (!sightings.is_empty()).then(|| {
        (sightings.iter().map(|s| s.residual_e_m.powi(2) + s.residual_n_m.powi(2)).sum::<f64>()
            / sightings.len() as f64)
            .sqrt()
    });
    let nrms = (!sightings.is_empty()).then(|| {
        (sightings.iter().map(|s| ((s.range_m - s.survey_range_m) / s.sigma_range_m.max(1e-9)).powi(2)).sum::<f64>()
            / sightings.len() as f64)
            .sqrt()
    });
    let in_rows: usize = rows.iter().map(|r| r.lines()).sum();
    Ok(GeorefSummary {
        epsg: utm.epsg(),
        pixel_m: px,
        grid_left_m: grid.left_m,
        grid_top_m: grid.top_m,
        grid_cols: grid.cols,
        grid_rows: grid.rows,
        lines: stamps_s.len(),
        lines_outside_rows: stamps_s.len() - in_rows,
        rows: row_summaries,
        retro_count: sightings.len(),
        sightings,
        retro_rms_horizontal_m: rms,
        retro_normalized_range_rms: nrms,
        alignment,
        calibration,
        coverage,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// The mosaic being built: the winning DN and its nadir score per cell of the shared grid.
struct Mosaic {
    dn: Tiled<u16>,
    score: Tiled<f32>,
    grid: Grid,
}

/// A box (east/north min and max) moved by a row's alignment correction: the box of its moved
/// corners.
fn corrected_box(b: &[f64; 4], c: &RowCorrection) -> [f64; 4] {
    let corners = [(b[0], b[1]), (b[0], b[3]), (b[2], b[1]), (b[2], b[3])].map(|(e, n)| c.apply(e, n));
    corners.iter().fold([f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY], |a, p| {
        [a[0].min(p.0), a[1].min(p.1), a[2].max(p.0), a[3].max(p.1)]
    })
}

/// The line boxes of a row moved by its alignment correction.
fn corrected_boxes(boxes: &[Option<[f64; 4]>], c: &RowCorrection) -> Vec<Option<[f64; 4]>> {
    boxes.iter().map(|b| b.map(|b| corrected_box(&b, c))).collect()
}

/// A row's strip GeoTIFF (and GLT) written tile by tile as the raster finishes the tiles.
struct StripFiles {
    strip: GeoTiffWriter,
    glt: Option<GeoTiffWriter>,
    window: Grid,
    /// The bytes of a tile where no sample fell, for the strip and the GLT.
    nodata_dn: Vec<u8>,
    nodata_glt: Vec<u8>,
    glt_buf: Vec<i32>,
    /// The image-correlation shifts of the tiles merged into a mosaic ([`super::correlate`]).
    shifts: Vec<TileShift>,
}

impl StripFiles {
    fn create(strip: &Path, glt: Option<&Path>, window: Grid) -> Result<Self, StripsError> {
        let (w, h, geo, tile) = (window.cols as u32, window.rows as u32, window.georef(), TILE as u32);
        Ok(StripFiles {
            strip: GeoTiffWriter::create_tiled(
                strip,
                RasterShape::new(w, h, 1, SampleType::U16),
                Some(&geo),
                Some("0"),
                tile,
            )?,
            glt: glt
                .map(|p| {
                    GeoTiffWriter::create_tiled(
                        p,
                        RasterShape::new(w, h, 2, SampleType::I32),
                        Some(&geo),
                        Some("-1"),
                        tile,
                    )
                })
                .transpose()?,
            window,
            nodata_dn: vec![0; TILE * TILE * 2],
            nodata_glt: (0..2 * TILE * TILE).flat_map(|_| (-1i32).to_le_bytes()).collect(),
            glt_buf: Vec::with_capacity(2 * TILE * TILE),
            shifts: Vec::new(),
        })
    }

    /// Writes the tiles the raster has finished, one at a time, and merges their cells into the
    /// mosaic where they are more nadir.
    fn put(&mut self, raster: &mut StripCells, mut mosaic: Option<&mut Mosaic>) -> Result<(), StripsError> {
        let w = self.window;
        let tiles_across = w.cols.div_ceil(TILE);
        while let Some(t) = raster.next_finished() {
            let Some(cells) = t.cells else {
                self.strip.write_tile_bytes(t.index, &self.nodata_dn)?;
                if let Some(g) = self.glt.as_mut() {
                    g.write_tile_bytes(t.index, &self.nodata_glt)?;
                }
                continue;
            };
            self.strip.write_tile(t.index, &cells.dn)?;
            if let Some(g) = self.glt.as_mut() {
                self.glt_buf.clear();
                self.glt_buf.extend(cells.glt_line.iter().zip(cells.glt_sample.iter()).flat_map(|(l, s)| [*l, *s]));
                g.write_tile(t.index, &self.glt_buf)?;
            }
            let Some(m) = mosaic.as_deref_mut() else { continue };
            let (c0, r0) = w.offset_in(&m.grid);
            let (tr, tc) = ((t.index / tiles_across) * TILE, (t.index % tiles_across) * TILE);
            // The check against the rows before, while the mosaic holds only theirs here.
            if let Some(s) = tile_shift(&cells.dn, r0 + tr, c0 + tc, &m.dn, m.grid.cols, m.grid.rows) {
                self.shifts.push(s);
            }
            for (o, &line) in cells.glt_line.iter().enumerate() {
                let (r, c) = (tr + o / TILE, tc + o % TILE);
                if line < 0 || r >= w.rows || c >= w.cols {
                    continue;
                }
                let j = (r0 + r) * m.grid.cols + c0 + c;
                if cells.score[o] < m.score.get(j) {
                    *m.score.get_mut(j) = cells.score[o];
                    *m.dn.get_mut(j) = cells.dn[o];
                }
            }
        }
        Ok(())
    }

    /// Checks that the raster's footprint bound held, and closes the files.
    fn finish(self, raster: &StripRaster) -> Result<(), StripsError> {
        if raster.cells.late_cells > 0 {
            return Err(StripsError::Input(format!(
                "{} cells fell in strip tiles already written (a line outside its footprint bound); \
                 this is a dovetail bug: please report it with the tape",
                raster.cells.late_cells
            )));
        }
        self.strip.finish()?;
        self.glt.map_or(Ok(()), |g| g.finish())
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
    /// Casts the rays of a new block (moved by the row's alignment correction) while the
    /// previous block is rasterized and `drain` takes the tiles it finished; returns the new
    /// block's ground points (its IGM rows).
    #[allow(clippy::too_many_arguments)]
    fn push(
        &mut self,
        georef: &LineGeoreferencer,
        poses: &dyn PoseSource,
        correction: &RowCorrection,
        stamps_s: &[f64],
        dn: Vec<Vec<u16>>,
        raster: &mut StripRaster,
        drain: &mut (dyn FnMut(&mut StripCells) -> Result<(), StripsError> + Send),
    ) -> Result<&[GroundPoint], StripsError> {
        let previous = self.pending.take();
        let (ground, drained) = rayon::join(
            || -> Result<Vec<GroundPoint>, StripsError> {
                let mut ground = georef.block(poses, stamps_s)?;
                for p in ground.iter_mut().filter(|p| p.is_hit()) {
                    (p.east_m, p.north_m) = correction.apply(p.east_m, p.north_m);
                }
                Ok(ground)
            },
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

/// Georeferences and rasterizes one row whose lines are in memory (stamps in UTC seconds, DN
/// per line) onto `window` and writes the strip GeoTIFF to `path`: pass 2 of
/// [`georeference_tape`] for one row without the IGM, GLT and mosaic files, block by block as
/// there. The benchmark against `gdalwarp -geoloc` times this (examples/georef_vs_gdalwarp.rs).
/// Returns the strip's hole count and the most memory its raster held at once, bytes.
#[allow(clippy::too_many_arguments)]
pub fn rasterize_row(
    georef: &LineGeoreferencer,
    poses: &dyn PoseSource,
    correction: &RowCorrection,
    stamps_s: &[f64],
    dn: Vec<Vec<u16>>,
    window: Grid,
    opts: &GeorefOptions,
    path: &Path,
) -> Result<(u64, usize), StripsError> {
    let mut raster = StripRaster::new(window, georef.scanner.pixels, georef.scanner.ifov_rad, opts.resampling);
    let boxes = georef.line_boxes(poses, stamps_s)?;
    raster.schedule(&corrected_boxes(&boxes, correction));
    let mut files = StripFiles::create(path, None, window)?;
    let block = opts.block_lines.max(1);
    let mut peak_bytes = 0;
    let mut dn = dn.into_iter();
    let mut pipeline = RowPipeline::default();
    for stamps in stamps_s.chunks(block) {
        let lines = dn.by_ref().take(stamps.len()).collect();
        pipeline.push(georef, poses, correction, stamps, lines, &mut raster, &mut |r| files.put(r, None))?;
        peak_bytes = peak_bytes.max(raster.memory_bytes());
    }
    pipeline.flush(&mut raster);
    let holes = raster.finish();
    peak_bytes = peak_bytes.max(raster.memory_bytes());
    files.put(&mut raster.cells, None)?;
    files.finish(&raster)?;
    Ok((holes, peak_bytes))
}

/// A GeoTIFF on `grid` from tiled bands (pixel-interleaved), streamed row by row.
fn write_tiled<T: Sample + PartialEq>(
    path: &Path,
    grid: &Grid,
    bands: &[&Tiled<T>],
    nodata: &str,
) -> Result<(), StripsError> {
    let shape = RasterShape::new(grid.cols as u32, grid.rows as u32, bands.len() as u16, T::TYPE);
    let mut w = GeoTiffWriter::create(path, shape, Some(&grid.georef()), Some(nodata))?;
    let (mut one, mut row) = (Vec::new(), Vec::with_capacity(grid.cols * bands.len()));
    let mut per_band: Vec<Vec<T>> = vec![Vec::new(); bands.len()];
    for r in 0..grid.rows {
        if let [b] = bands {
            b.row_into(r, &mut one);
            w.write_rows(&one)?;
            continue;
        }
        for (b, buf) in bands.iter().zip(per_band.iter_mut()) {
            b.row_into(r, buf);
        }
        row.clear();
        for c in 0..grid.cols {
            row.extend(per_band.iter().map(|b| b[c]));
        }
        w.write_rows(&row)?;
    }
    w.finish()
}

/// A GDAL VRT over a row's raw lines (`raw`: `lines` × `width` little-endian uint16 DN) with
/// geolocation arrays pointing at the easting and northing bands of its IGM (sample centres,
/// PIXEL_CENTER), for tools that resample the raw lines themselves (`gdalwarp -geoloc`).
pub fn geolocation_vrt(raw: &Path, width: usize, lines: usize, igm: &Path, epsg: u32) -> String {
    format!(
        r#"<VRTDataset rasterXSize="{width}" rasterYSize="{lines}">
  <Metadata domain="GEOLOCATION">
    <MDI key="SRS">EPSG:{epsg}</MDI>
    <MDI key="X_DATASET">{igm}</MDI><MDI key="X_BAND">1</MDI>
    <MDI key="Y_DATASET">{igm}</MDI><MDI key="Y_BAND">2</MDI>
    <MDI key="PIXEL_OFFSET">0</MDI><MDI key="LINE_OFFSET">0</MDI>
    <MDI key="PIXEL_STEP">1</MDI><MDI key="LINE_STEP">1</MDI>
    <MDI key="GEOREFERENCING_CONVENTION">PIXEL_CENTER</MDI>
  </Metadata>
  <VRTRasterBand dataType="UInt16" band="1" subClass="VRTRawRasterBand">
    <SourceFilename relativetoVRT="0">{raw}</SourceFilename>
    <ImageOffset>0</ImageOffset><PixelOffset>2</PixelOffset><LineOffset>{lo}</LineOffset>
    <ByteOrder>LSB</ByteOrder>
  </VRTRasterBand>
</VRTDataset>
"#,
        igm = igm.display(),
        raw = raw.display(),
        lo = 2 * width
    )
}

/// mosaic.vrt: a GDAL VRT over mosaic.tif on the shared grid (the overlap rule, nadir-most
/// wins, is already applied in mosaic.tif; a VRT cannot express it).
fn write_vrt(path: &Path, grid: &Grid) -> Result<(), StripsError> {
    let text = format!(
        r#"<VRTDataset rasterXSize="{c}" rasterYSize="{r}">
  <SRS dataAxisToSRSAxisMapping="1,2">EPSG:{epsg}</SRS>
  <GeoTransform>{l:.6}, {p:.6}, 0.0, {t:.6}, 0.0, {np:.6}</GeoTransform>
  <Metadata><MDI key="AREA_OR_POINT">Area</MDI></Metadata>
  <VRTRasterBand dataType="UInt16" band="1">
    <NoDataValue>0</NoDataValue>
    <SimpleSource>
      <SourceFilename relativeToVRT="1">mosaic.tif</SourceFilename>
      <SourceBand>1</SourceBand>
      <SrcRect xOff="0" yOff="0" xSize="{c}" ySize="{r}"/>
      <DstRect xOff="0" yOff="0" xSize="{c}" ySize="{r}"/>
    </SimpleSource>
  </VRTRasterBand>
</VRTDataset>
"#,
        c = grid.cols,
        r = grid.rows,
        epsg = grid.epsg,
        l = grid.left_m,
        p = grid.pixel_m,
        t = grid.top_m,
        np = -grid.pixel_m
    );
    write_atomic(path, text.as_bytes()).map_err(|e| StripsError::Io { path: PathBuf::from(path), source: e })
}
