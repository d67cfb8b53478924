//! A row's strip GeoTIFF and GLT, written tile by tile as the raster finishes the tiles, each
//! tile merged into the mosaic where its cells are more nadir (and, before that, correlated
//! with the rows already there, [`super::correlate`]); the mosaic itself is a tiled raster on
//! the shared grid, the winning DN and its nadir score per cell.
//! Must not: hold a finished tile, or write a tile twice.

use std::path::Path;

use super::correlate::{tile_shift, TileShift};
use super::geotiff::{GeoTiffWriter, RasterShape, SampleType};
use super::grid::Grid;
use super::raster::{StripCells, StripRaster};
use super::tiled::{Tiled, TILE};
use super::StripsError;

/// The mosaic being built: the winning DN and its nadir score per cell of the shared grid.
pub struct Mosaic {
    pub dn: Tiled<u16>,
    score: Tiled<f32>,
    pub grid: Grid,
}

impl Mosaic {
    /// An empty mosaic on `grid`.
    pub fn new(grid: Grid) -> Self {
        Mosaic {
            dn: Tiled::new(grid.cols, grid.rows, 0u16),
            score: Tiled::new(grid.cols, grid.rows, f32::INFINITY),
            grid,
        }
    }
}

/// A row's strip GeoTIFF (and GLT) written tile by tile as the raster finishes the tiles.
pub struct StripFiles {
    /// The strip's file (named in errors whether or not it is written).
    strip_path: std::path::PathBuf,
    /// `None` when the strips are not among the outputs: the tiles still go into the mosaic.
    strip: Option<GeoTiffWriter>,
    glt: Option<GeoTiffWriter>,
    window: Grid,
    /// The bytes of a tile where no sample fell, for the strip and the GLT.
    nodata_dn: Vec<u8>,
    nodata_glt: Vec<u8>,
    glt_buf: Vec<i32>,
    /// The image-correlation shifts of the tiles merged into a mosaic ([`super::correlate`]).
    pub shifts: Vec<TileShift>,
}

impl StripFiles {
    /// The files of a row; with `write` false none is created (the cells only reach the
    /// mosaic).
    pub fn create(strip: &Path, glt: Option<&Path>, window: Grid, write: bool) -> Result<Self, StripsError> {
        let (w, h, geo, tile) = (window.cols as u32, window.rows as u32, window.georef(), TILE as u32);
        let glt = glt.filter(|_| write);
        Ok(StripFiles {
            strip_path: strip.to_path_buf(),
            strip: write
                .then(|| {
                    GeoTiffWriter::create_tiled(
                        strip,
                        RasterShape::new(w, h, 1, SampleType::U16),
                        Some(&geo),
                        Some("0"),
                        tile,
                    )
                })
                .transpose()?,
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
    pub fn put(&mut self, raster: &mut StripCells, mut mosaic: Option<&mut Mosaic>) -> Result<(), StripsError> {
        let w = self.window;
        let tiles_across = w.cols.div_ceil(TILE);
        while let Some(t) = raster.next_finished() {
            let Some(cells) = t.cells else {
                if let Some(s) = self.strip.as_mut() {
                    s.write_tile_bytes(t.index, &self.nodata_dn)?;
                }
                if let Some(g) = self.glt.as_mut() {
                    g.write_tile_bytes(t.index, &self.nodata_glt)?;
                }
                continue;
            };
            if let Some(s) = self.strip.as_mut() {
                s.write_tile(t.index, &cells.dn)?;
            }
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
    pub fn finish(self, raster: &StripRaster) -> Result<(), StripsError> {
        if raster.cells.late_cells > 0 {
            return Err(StripsError::Raster {
                path: self.strip_path.clone(),
                detail: format!(
                    "{} cells fell in strip tiles already written (a line's samples outside the box of \
                     its edge samples): the scan geometry of the tape's `dovetail.scanner` record is far \
                     from a line scanner's (correct the record), or this is a dovetail bug: please report it \
                     with the tape",
                    raster.cells.late_cells
                ),
            });
        }
        if let Some(s) = self.strip {
            s.finish()?;
        }
        self.glt.map_or(Ok(()), |g| g.finish())
    }
}
