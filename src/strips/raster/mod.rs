//! One strip on the shared grid by inverse mapping: every quad of four neighbouring raw samples
//! (lines l, l+1 × samples s, s+1, corners at the sample centres' ground points) is split into
//! two triangles; each output cell whose centre falls inside gets the fractional image
//! coordinate (line, sample) of that centre by barycentric interpolation, and its value is
//! resampled once from the raw DN there (nearest, bilinear or Catmull-Rom cubic). The GLT keeps
//! the nearest raw sample. Where several quads cover a cell (overlapping lines in a foldover)
//! the most nadir sample wins.
//!
//! No hole filling: a cell is covered only when it lies within half an along-track footprint
//! (range × ifov, with 15 % tolerance for rounding) of the nearest line. Where consecutive lines
//! are spread apart by a manoeuvre, the cells between them are left nodata and counted as holes.
//! Lines arrive in blocks; the quads of a block are rasterized in parallel into candidate cell
//! values, which are applied in line order with the nadir-most rule while the next block's
//! candidates are made (the serial apply overlaps the parallel work; the cells lag one block
//! behind the lines), so the result is the same for any thread count and block size. Only the
//! block and the three lines before it are held, with one block of candidates, and the output
//! cells live in tiles allocated where the footprint falls ([`super::tiled`]). Given each
//! line's footprint box beforehand ([`StripRaster::schedule`]), the raster knows the last pair
//! of lines that can reach each tile, and hands a tile out ([`StripCells::next_finished`]) as
//! soon as that pair is applied: the tiles in memory are then those under the recent lines,
//! bounded by the block and the swath, not by the strip's length. Must not: fill a hole,
//! resample a sample twice, or hand out a tile a later line can still reach.

use rayon::prelude::*;

use super::grid::Grid;
use super::tiled::Tiled;
use super::StripsError;

mod cells;
mod kernel;

use crate::georef::GroundPoint;
use cells::{Candidate, Candidates};
pub use cells::{FinishedTile, StripCells};
pub use kernel::Resampling;
use kernel::{resample, Quad};

/// Along-track coverage tolerance on the half footprint.
const COVER_TOLERANCE: f64 = 1.15;

struct LineData {
    line: i64,
    /// Grid (col, row) of each sample's ground point; NaN where the ray missed.
    xy: Vec<(f64, f64)>,
    range_m: Vec<f64>,
    dn: Vec<u16>,
}

/// A strip being rasterized.
pub struct StripRaster {
    pub grid: Grid,
    pub pixels: usize,
    /// The lines held and their quads.
    quads: Quads,
    /// The candidates made on the last push, applied on the next (alongside the next block's).
    pending: Option<Candidates>,
    /// The output cells.
    pub cells: StripCells,
}

/// The lines of a strip held for the quads still to rasterize, and how to rasterize them.
struct Quads {
    grid: Grid,
    pixels: usize,
    ifov_rad: f64,
    resampling: Resampling,
    /// The tile layout of the output cells (no cells: nothing is ever written to it).
    layout: Tiled<()>,
    /// The held lines, consecutive, the oldest first.
    held: Vec<LineData>,
    /// Lines pushed so far.
    lines: i64,
    /// The next pair (first line of its two) to make candidates of.
    next_pair: i64,
}

/// The cells whose centres (c + 0.5) lie in [lo, hi], an interval of continuous cell
/// coordinates, widened by 1e-6 (more than the inside test's tolerance), clipped to [0, len).
fn centre_span(lo: f64, hi: f64, len: usize) -> (usize, usize) {
    let (lo, hi) = (lo - 0.5 - 1e-6, hi - 0.5 + 1e-6);
    if hi < 0.0 {
        return (0, 0);
    }
    // Signed conversions (cheaper than unsigned ones); truncation is floor for non-negative
    // values.
    let lo = lo.max(0.0);
    let start = lo as i64;
    let start = start + i64::from((start as f64) < lo);
    let len = len as i64;
    (start.min(len) as usize, (hi as i64 + 1).min(len) as usize)
}

impl StripRaster {
    /// An empty strip on `grid` for a scanner of `pixels` samples (1 to 65535: a candidate
    /// holds its sample in 16 bits).
    pub fn new(grid: Grid, pixels: usize, ifov_rad: f64, resampling: Resampling) -> Result<Self, StripsError> {
        let (c, r) = (grid.cols, grid.rows);
        if pixels == 0 || pixels > usize::from(u16::MAX) {
            return Err(StripsError::Input(format!(
                "the scanner record `dovetail.scanner` has `pixels` = {pixels}; a strip takes 1 to 65535 samples \
                 per line: correct the record"
            )));
        }
        Ok(StripRaster {
            grid,
            pixels,
            quads: Quads {
                grid,
                pixels,
                ifov_rad,
                resampling,
                layout: Tiled::new(c, r, ()),
                held: Vec::new(),
                lines: 0,
                next_pair: 0,
            },
            pending: None,
            cells: StripCells::new(grid),
        })
    }

    /// Sets when each tile finishes from the footprint of every line the strip will get
    /// ([`StripCells::schedule`]). Without a schedule every tile finishes with the strip.
    pub fn schedule(&mut self, line_boxes: &[Option<[f64; 4]>]) {
        self.cells.schedule(line_boxes);
    }

    /// Adds the next raw line (its ground points and DN, `pixels` each).
    pub fn push_line(&mut self, ground: &[GroundPoint], dn: Vec<u16>) {
        self.push_block(ground, vec![dn]);
    }

    /// Adds the next lines: their ground points (row-major, `pixels` per line) and DN.
    pub fn push_block(&mut self, ground: &[GroundPoint], dn: Vec<Vec<u16>>) {
        self.push_block_draining::<std::convert::Infallible>(ground, dn, &mut |_| Ok(()))
            .unwrap_or_else(|e| match e {});
    }

    /// Adds the next lines: their ground points (row-major, `pixels` per line) and DN. The quads
    /// of every pair whose four neighbouring lines (for the cubic kernel) are now held are
    /// rasterized into candidates (in parallel), while the candidates of the push before are
    /// applied and `drain` takes the tiles that finishes (on the cores left): the cells lag a
    /// push behind the lines.
    pub fn push_block_draining<E: Send>(
        &mut self,
        ground: &[GroundPoint],
        dn: Vec<Vec<u16>>,
        drain: &mut (dyn FnMut(&mut StripCells) -> Result<(), E> + Send),
    ) -> Result<(), E> {
        let q = &mut self.quads;
        let n = q.pixels.max(1);
        let grid = q.grid;
        let first = q.lines;
        let new: Vec<LineData> = ground
            .par_chunks(n)
            .zip(dn)
            .enumerate()
            .map(|(k, (g, dn))| {
                let xy: Vec<(f64, f64)> = g
                    .iter()
                    .map(|p| if p.is_hit() { grid.col_row(p.east_m, p.north_m) } else { (f64::NAN, f64::NAN) })
                    .collect();
                LineData { line: first + k as i64, xy, range_m: g.iter().map(|p| p.range_m).collect(), dn }
            })
            .collect();
        q.lines += new.len() as i64;
        q.held.extend(new);
        let pending = self.pending.take();
        let (quads, cells) = (&self.quads, &mut self.cells);
        let (made, drained) = rayon::join(
            || quads.make_candidates(quads.lines - 3),
            || {
                if let Some(c) = pending {
                    cells.apply(c);
                }
                drain(cells)
            },
        );
        self.quads.let_go(made.as_ref());
        self.pending = made;
        drained
    }

    /// Rasterizes the last pair and applies what is pending; returns the number of hole cells
    /// of the whole strip.
    pub fn finish(&mut self) -> u64 {
        if let Some(c) = self.pending.take() {
            self.cells.apply(c);
        }
        if let Some(c) = self.quads.make_candidates(self.quads.lines - 2) {
            self.cells.apply(c);
        }
        self.quads.held.clear();
        self.cells.close()
    }

    /// Hands out the next finished tile ([`StripCells::next_finished`]).
    pub fn next_finished(&mut self) -> Option<FinishedTile> {
        self.cells.next_finished()
    }

    /// Memory held by the output tiles, the candidates waiting and the held lines, bytes.
    pub fn memory_bytes(&self) -> usize {
        let per_sample = std::mem::size_of::<(f64, f64)>() + std::mem::size_of::<f64>() + std::mem::size_of::<u16>();
        self.cells.memory_bytes()
            + self.pending.as_ref().map_or(0, Candidates::bytes)
            + self.quads.held.len() * self.pixels * per_sample
    }

    /// Defined (non-nodata) cells.
    pub fn defined(&self) -> u64 {
        self.cells.defined()
    }
}

impl Quads {
    /// The candidates of the pairs from `next_pair` to `last` (in parallel), `None` if there is
    /// none to make yet.
    fn make_candidates(&self, last: i64) -> Option<Candidates> {
        if last < self.next_pair || last + 1 >= self.lines {
            return None;
        }
        let held = &self.held;
        // One candidate list per run of pairs a thread takes (in pair order).
        let cells = (self.next_pair as usize..last as usize + 1)
            .into_par_iter()
            .with_min_len(8)
            .fold(Vec::new, |mut out, a| {
                self.pair_candidates(held, a as i64, &mut out);
                out
            })
            .collect();
        Some(Candidates { cells, pairs_end: last + 1, lines: self.lines })
    }

    /// Moves past the pairs `made` and lets go of the lines no later pair needs.
    fn let_go(&mut self, made: Option<&Candidates>) {
        if let Some(c) = made {
            self.next_pair = c.pairs_end;
        }
        // The next pair a needs lines a − 1 to a + 2.
        let keep_from = self.next_pair - 1;
        let drop = self.held.iter().take_while(|d| d.line < keep_from).count();
        self.held.drain(..drop);
    }

    /// Appends the candidates of the quads between lines `a` and `a + 1` to `out`, in quad and
    /// cell order.
    fn pair_candidates(&self, held: &[LineData], a: i64, out: &mut Vec<Candidate>) {
        let centre = self.pixels as f64 / 2.0;
        let first = held[0].line;
        let (la, lb) = (&held[(a - first) as usize], &held[(a + 1 - first) as usize]);
        // Lines outside the held ones clamp to the first line of the strip and the last pushed.
        let window = (a - 1).max(0)..=(a + 2).min(self.lines - 1);
        let lines = &held[(window.start() - first) as usize..=(window.end() - first) as usize];
        let n = self.pixels;
        let (cols, rows) = (self.grid.cols, self.grid.rows);
        let pixel_m = self.grid.pixel_m;
        // Half an along-track footprint per metre of range (the quad's mean range, a quarter of
        // the sum of its corners').
        let half_footprint_per_range_sum = 0.25 * 0.5 * self.ifov_rad * COVER_TOLERANCE;
        // Ground distance between the two lines at a sample, m.
        let along =
            |p: (f64, f64), q: (f64, f64)| ((p.0 - q.0) * (p.0 - q.0) + (p.1 - q.1) * (p.1 - q.1)).sqrt() * pixel_m;
        let (xa, xb, ra, rb) = (&la.xy[..n], &lb.xy[..n], &la.range_m[..n], &lb.range_m[..n]);
        let a_f = a as f64;
        let mut g1 = along(xa[0], xb[0]);
        for s in 0..n.saturating_sub(1) {
            let g0 = g1;
            g1 = along(xa[s + 1], xb[s + 1]);
            // Corners in (line, sample) order 0: (a, s), 1: (a, s+1), 2: (a+1, s+1), 3: (a+1, s).
            let [p0, p1, p2, p3] = [xa[s], xa[s + 1], xb[s + 1], xb[s]];
            // A ray that missed is NaN; the sum of the corners is finite only if all are.
            if !(p0.0 + p1.0 + p2.0 + p3.0 + p0.1 + p1.1 + p2.1 + p3.1).is_finite() {
                continue;
            }
            let (min_c, max_c) =
                centre_span(p0.0.min(p1.0).min(p2.0.min(p3.0)), p0.0.max(p1.0).max(p2.0.max(p3.0)), cols);
            let (min_r, max_r) =
                centre_span(p0.1.min(p1.1).min(p2.1.min(p3.1)), p0.1.max(p1.1).max(p2.1.max(p3.1)), rows);
            if min_c >= max_c || min_r >= max_r {
                continue;
            }
            let half_footprint = (ra[s] + ra[s + 1] + rb[s + 1] + rb[s]) * half_footprint_per_range_sum;
            let quad = Quad::new(p0, p1, p2, p3);
            let s_f = s as f64;
            for row in min_r..max_r {
                let py = row as f64 + 0.5;
                for col in min_c..max_c {
                    let Some((tl, ts)) = quad.image_at(col as f64 + 0.5, py) else { continue };
                    let gap_along = g0 * (1.0 - ts) + g1 * ts;
                    let covered = tl.min(1.0 - tl) * gap_along <= half_footprint;
                    let (line, sample) = (a_f + tl, s_f + ts);
                    // The nearest line and sample, rounding halves up: the quad's corners (the
                    // barycentric coordinates are within [0, 1] up to the inside tolerance).
                    let (next_line, next_sample) = (line + 0.5 >= a_f + 1.0, sample + 0.5 >= s_f + 1.0);
                    let (line_i, sample_i) = (a + i64::from(next_line), s + usize::from(next_sample));
                    let value = match (covered, self.resampling) {
                        (false, _) => 0,
                        // The nearest raw sample is the GLT's ([`resample`] gives the same).
                        (true, Resampling::Nearest) => if next_line { lb } else { la }.dn[sample_i].max(1),
                        (true, kernel) => resample(lines, n, kernel, line, sample),
                    };
                    out.push(Candidate {
                        cell: self.layout.slot(row, col),
                        value,
                        line: line_i as i32,
                        sample: sample_i as u16, // < pixels ≤ u16::MAX (refused in `new`)
                        score: (sample + 0.5 - centre).abs() as f32,
                    });
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::tiled::TILE;
    use super::*;

    fn line(y: f64, n: usize) -> Vec<GroundPoint> {
        (0..n).map(|s| GroundPoint { east_m: s as f64 + 0.5, north_m: y, height_m: 0.0, range_m: 100.0 }).collect()
    }

    #[test]
    fn identity_mapping_copies_samples_and_gaps_are_holes() {
        let grid = Grid { epsg: 32613, pixel_m: 1.0, left_m: 0.0, top_m: 0.0, cols: 8, rows: 12 };
        let mut r = StripRaster::new(grid, 8, 0.01, Resampling::Nearest).unwrap();
        // Lines at northings −0.5, −1.5, …: cell (col, row) centre = sample col, line row.
        for l in 0..6 {
            let dn: Vec<u16> = (0..8).map(|s| (100 * l + s + 1) as u16).collect();
            r.push_line(&line(-(l as f64) - 0.5, 8), dn);
        }
        // A jump of 3 m between lines 5 and 6 (footprint 1 m): the two cells between are holes.
        for l in 6..8 {
            let dn: Vec<u16> = (0..8).map(|s| (100 * l + s + 1) as u16).collect();
            r.push_line(&line(-(l as f64) - 2.5, 8), dn);
        }
        let holes = r.finish();
        assert_eq!(r.cells.dn.get(3 * 8 + 2), 303);
        assert_eq!((r.cells.glt_line.get(3 * 8 + 2), r.cells.glt_sample.get(3 * 8 + 2)), (3, 2));
        // Rows 6 and 7 (centres 6.5, 7.5) are 1 m from the nearest line, beyond half a
        // footprint (0.575 m): uncovered. Row 8 is line 6.
        assert_eq!(holes, 2 * 8);
        assert_eq!(r.cells.glt_line.get(7 * 8 + 3), -1);
        assert_eq!(r.cells.dn.get(8 * 8 + 3), 604);
    }

    /// Tiles handed out as the lines pass them equal the tiles of the same strip kept whole to
    /// the end, none is reached after it was handed out, and the memory held stays under the
    /// recent lines: the same for a strip twice as long, a fraction of the whole strip's.
    #[test]
    fn a_scheduled_strip_hands_out_the_same_tiles_early() {
        let n = 40usize;
        // A row flown south-east at 1 m per line, samples 1 m apart across, slightly wavy.
        let ground = |l: usize| -> Vec<GroundPoint> {
            let (along, wave) = (l as f64, 0.3 * (l as f64 / 17.0).sin());
            (0..n)
                .map(|s| {
                    let across = s as f64 + 0.5 + wave;
                    let (e, nn) = (0.6 * along + 0.8 * across, -0.8 * along + 0.6 * across);
                    GroundPoint { east_m: 5.0 + e, north_m: -5.0 + nn, height_m: 0.0, range_m: 100.0 }
                })
                .collect()
        };
        let cells_of = |t: FinishedTile| match t.cells {
            Some(c) => (t.index, c.dn.to_vec(), c.glt_line.to_vec()),
            None => (t.index, vec![0; TILE * TILE], vec![-1; TILE * TILE]),
        };
        let dn = |l: usize| -> Vec<u16> { (0..n).map(|s| (1 + (l * 7 + s * 3) % 4000) as u16).collect() };
        let grid = Grid { epsg: 32613, pixel_m: 1.0, left_m: 0.0, top_m: 0.0, cols: 1900, rows: 2450 };
        type Tiles = Vec<(usize, Vec<u16>, Vec<i32>)>;
        let run = |scheduled: bool, lines: usize| -> (Tiles, usize, u64) {
            let mut r = StripRaster::new(grid, n, 0.01, Resampling::Bilinear).unwrap();
            if scheduled {
                let boxes: Vec<Option<[f64; 4]>> =
                    (0..lines)
                        .map(|l| {
                            let g = ground(l);
                            Some(g.iter().fold(
                                [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY],
                                |b, p| {
                                    [b[0].min(p.east_m), b[1].min(p.north_m), b[2].max(p.east_m), b[3].max(p.north_m)]
                                },
                            ))
                        })
                        .collect();
                r.schedule(&boxes);
            }
            let (mut tiles, mut peak) = (Vec::new(), 0);
            for block in (0..lines).collect::<Vec<_>>().chunks(100) {
                let g: Vec<GroundPoint> = block.iter().flat_map(|&l| ground(l)).collect();
                r.push_block(&g, block.iter().map(|&l| dn(l)).collect());
                peak = peak.max(r.memory_bytes());
                while let Some(t) = r.next_finished() {
                    tiles.push(cells_of(t));
                }
            }
            let holes = r.finish();
            while let Some(t) = r.next_finished() {
                tiles.push(cells_of(t));
            }
            assert_eq!(r.cells.late_cells, 0);
            tiles.sort_by_key(|t| t.0);
            (tiles, peak, holes)
        };
        let (whole, whole_peak, whole_holes) = run(false, 1500);
        let (early, early_peak, early_holes) = run(true, 1500);
        let (_, twice_whole_peak, _) = run(false, 3000);
        let (_, twice_early_peak, _) = run(true, 3000);
        assert_eq!(whole.len(), grid.cols.div_ceil(TILE) * grid.rows.div_ceil(TILE));
        assert!(whole.iter().any(|t| t.2.iter().any(|&l| l > 1000)), "the strip reaches its last lines");
        assert!(whole == early, "the early tiles differ from the whole strip's");
        assert_eq!(whole_holes, early_holes);
        assert!(early_peak * 5 < whole_peak, "held {early_peak} B of {whole_peak} B");
        assert!(twice_whole_peak as f64 > 1.8 * whole_peak as f64, "{twice_whole_peak} vs {whole_peak}");
        assert!((twice_early_peak as f64) < 1.1 * early_peak as f64, "{twice_early_peak} vs {early_peak}");
    }
}
