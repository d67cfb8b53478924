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
use super::tiled::{Slot, Tiled, TILE};
use super::StripsError;
use crate::georef::GroundPoint;

/// The resampling kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Resampling {
    #[default]
    Nearest,
    Bilinear,
    Cubic,
}

impl crate::choice::Choice for Resampling {
    const ALL: &'static [(Self, &'static str)] =
        &[(Resampling::Nearest, "nearest"), (Resampling::Bilinear, "bilinear"), (Resampling::Cubic, "cubic")];
}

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

/// The output cells of a strip and which of their tiles are finished: what applying candidates
/// and handing out tiles change (the held lines are read meanwhile, for the next candidates).
pub struct StripCells {
    grid: Grid,
    /// Resampled DN, 0 = nodata.
    pub dn: Tiled<u16>,
    /// Nearest raw sample per cell (row-local line, sample), −1 where none.
    pub glt_line: Tiled<i32>,
    pub glt_sample: Tiled<i32>,
    /// |sample − N/2| of the winning sample, in pixels (smaller is more nadir).
    pub score: Tiled<f32>,
    /// Cells some quad spans geometrically but no raw sample covers.
    gap: Tiled<bool>,
    /// Pairs applied so far (the next pair to apply).
    applied_pairs: i64,
    /// Lines pushed before the candidates applied last were made.
    lines: i64,
    /// Tiles in the order they finish: (last pair that can reach the tile, tile index).
    finish_order: Vec<(i64, usize)>,
    /// How many of `finish_order` were handed out.
    handed_out: usize,
    /// Which tiles were handed out.
    out: Vec<bool>,
    /// Lines the schedule knows of (a later line holds every tile back to the end).
    scheduled_lines: i64,
    /// Hole and defined cells of the tiles handed out.
    holes_out: u64,
    defined_out: u64,
    /// Candidates that fell in a tile already handed out (a broken footprint bound; must be 0).
    pub late_cells: u64,
    done: bool,
}

/// The candidates of a run of pairs, in pair order, and how far they reach.
struct Candidates {
    cells: Vec<Vec<Candidate>>,
    /// The pair after the last one they are of.
    pairs_end: i64,
    /// Lines pushed when they were made.
    lines: i64,
}

impl Candidates {
    fn bytes(&self) -> usize {
        self.cells.iter().map(|c| c.capacity() * std::mem::size_of::<Candidate>()).sum()
    }
}

/// A finished tile of the strip; `cells` is `None` where no sample fell (all nodata).
pub struct FinishedTile {
    pub index: usize,
    pub cells: Option<TileCells>,
}

/// The cells of a tile: TILE × TILE row-major (cells beyond the strip's edge included, as
/// nodata).
pub struct TileCells {
    pub dn: Box<[u16]>,
    pub glt_line: Box<[i32]>,
    pub glt_sample: Box<[i32]>,
    pub score: Box<[f32]>,
}

/// What a quad gives one cell: where, the image coordinate, and the resampled value; or that
/// the cell lies in a gap no raw sample covers. 20 bytes: a strip's worth passes through
/// memory once per block.
struct Candidate {
    cell: Slot,
    /// The resampled DN, ≥ 1; 0 where the cell lies in a gap (no raw sample covers it).
    value: u16,
    /// The nearest raw sample (row-local line, sample) and its nadir score.
    line: i32,
    sample: u16,
    score: f32,
}

/// Rounds a coordinate that is at least −0.5 to the nearest integer (halves up): `f64::round`
/// without the library call.
fn round_nonneg(x: f64) -> i64 {
    (x + 0.5) as i64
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

/// The cell span [floor(lo), ceil(hi)) of an interval of continuous cell coordinates, clipped
/// to [0, len).
fn cell_span(lo: f64, hi: f64, len: usize) -> (usize, usize) {
    let start = lo.max(0.0) as usize; // truncation is floor for non-negative values
    let hi = hi.max(0.0);
    let end = hi as usize;
    let end = if (end as f64) < hi { end + 1 } else { end };
    (start.min(len), end.min(len))
}

fn cubic_weights(t: f64) -> [f64; 4] {
    // Catmull-Rom (Keys, a = −0.5).
    let a = -0.5;
    let w = |x: f64| {
        let x = x.abs();
        if x <= 1.0 {
            (a + 2.0) * x * x * x - (a + 3.0) * x * x + 1.0
        } else if x < 2.0 {
            a * x * x * x - 5.0 * a * x * x + 8.0 * a * x - 4.0 * a
        } else {
            0.0
        }
    };
    [w(1.0 + t), w(t), w(1.0 - t), w(2.0 - t)]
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
            cells: StripCells {
                grid,
                dn: Tiled::new(c, r, 0),
                glt_line: Tiled::new(c, r, -1),
                glt_sample: Tiled::new(c, r, -1),
                score: Tiled::new(c, r, f32::INFINITY),
                gap: Tiled::new(c, r, false),
                applied_pairs: 0,
                lines: 0,
                finish_order: Vec::new(),
                handed_out: 0,
                out: Vec::new(),
                scheduled_lines: 0,
                holes_out: 0,
                defined_out: 0,
                late_cells: 0,
                done: false,
            },
        })
    }

    /// Sets when each tile finishes from the footprint of every line the strip will get
    /// (east/north min and max of the line's ground points, grid CRS, m; `None` for a line with
    /// no hit): pair a (lines a, a + 1) reaches at most the box around both footprints, widened
    /// by a cell. Without a schedule every tile finishes with the strip.
    pub fn schedule(&mut self, line_boxes: &[Option<[f64; 4]>]) {
        let c = &mut self.cells;
        let mut last = vec![-1i64; c.dn.tile_count()];
        let tiles_across = c.dn.tiles_across();
        let grid = self.grid;
        let tile_span = |lo: f64, hi: f64, len: usize| -> (usize, usize) {
            let (a, b) = cell_span(lo - 1.0, hi + 1.0, len);
            (a / TILE, b.div_ceil(TILE))
        };
        for (a, pair) in line_boxes.windows(2).enumerate() {
            let boxes: Vec<&[f64; 4]> = pair.iter().flatten().collect();
            if boxes.is_empty() {
                continue;
            }
            let b = boxes.iter().fold([f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY], |u, b| {
                [u[0].min(b[0]), u[1].min(b[1]), u[2].max(b[2]), u[3].max(b[3])]
            });
            let (c0, r1) = grid.col_row(b[0], b[1]);
            let (c1, r0) = grid.col_row(b[2], b[3]);
            let (tx0, tx1) = tile_span(c0, c1, grid.cols);
            let (ty0, ty1) = tile_span(r0, r1, grid.rows);
            for ty in ty0..ty1 {
                for tx in tx0..tx1 {
                    last[ty * tiles_across + tx] = a as i64;
                }
            }
        }
        c.finish_order = last.into_iter().enumerate().map(|(t, a)| (a, t)).collect();
        c.finish_order.sort_unstable();
        c.out = vec![false; c.dn.tile_count()];
        c.scheduled_lines = line_boxes.len() as i64;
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
        self.cells.done = true;
        let c = &self.cells;
        let mut holes = c.holes_out;
        c.gap.for_each_set(|i, _| holes += u64::from(c.glt_line.get(i) < 0));
        holes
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
        let mut n = self.cells.defined_out;
        self.cells.glt_line.for_each_set(|_, _| n += 1);
        n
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

impl StripCells {
    /// Applies candidates in order, the nadir-most rule deciding where several reach a cell.
    fn apply(&mut self, candidates: Candidates) {
        let (dn, glt_line, glt_sample, score) =
            (&mut self.dn, &mut self.glt_line, &mut self.glt_sample, &mut self.score);
        // The tile of the last candidate (consecutive candidates mostly share one), `None`
        // when it was handed out already.
        let mut cells: (usize, Option<(&mut [u16], &mut [i32], &mut [i32], &mut [f32])>) = (usize::MAX, None);
        for c in candidates.cells.iter().flatten() {
            let t = c.cell.tile();
            if c.value == 0 {
                match self.out.get(t).copied().unwrap_or(false) {
                    true => self.late_cells += 1,
                    false => *self.gap.at_mut(c.cell) = true,
                }
                continue;
            }
            if cells.0 != t {
                let out = self.out.get(t).copied().unwrap_or(false);
                cells = (
                    t,
                    (!out).then(|| (dn.tile_mut(t), glt_line.tile_mut(t), glt_sample.tile_mut(t), score.tile_mut(t))),
                );
            }
            let Some((dn, line, sample, score)) = cells.1.as_mut() else {
                self.late_cells += 1;
                continue;
            };
            let o = c.cell.offset();
            if line[o] < 0 || c.score < score[o] {
                (dn[o], line[o], sample[o], score[o]) = (c.value, c.line, i32::from(c.sample), c.score);
            }
        }
        self.applied_pairs = candidates.pairs_end;
        self.lines = candidates.lines;
    }

    /// Hands out the next tile no later line can reach (after [`StripRaster::finish`]: every
    /// other tile), in the order they finish, and lets go of its memory; `None` when no tile is
    /// finished yet (or none is left).
    pub fn next_finished(&mut self) -> Option<FinishedTile> {
        if self.done && self.finish_order.is_empty() {
            // No schedule: every tile at the end, once.
            self.finish_order = (0..self.dn.tile_count()).map(|t| (-1, t)).collect();
        }
        let &(last, t) = self.finish_order.get(self.handed_out)?;
        if !self.done && (last >= self.applied_pairs || self.lines > self.scheduled_lines) {
            return None;
        }
        self.handed_out += 1;
        if let Some(o) = self.out.get_mut(t) {
            *o = true;
        }
        let gap = self.gap.take_tile_if_written(t);
        let cells = self.dn.take_tile_if_written(t).map(|dn| TileCells {
            dn,
            glt_line: self.glt_line.take_tile(t),
            glt_sample: self.glt_sample.take_tile(t),
            score: self.score.take_tile(t),
        });
        let (r0, c0) = self.dn.tile_origin(t);
        let inside = |o: usize| r0 + o / TILE < self.grid.rows && c0 + o % TILE < self.grid.cols;
        let line = |o: usize| cells.as_ref().map_or(-1, |c| c.glt_line[o]);
        for o in 0..TILE * TILE {
            let gap = gap.as_ref().is_some_and(|g| g[o]);
            self.holes_out += u64::from(inside(o) && gap && line(o) < 0);
            self.defined_out += u64::from(inside(o) && line(o) >= 0);
        }
        Some(FinishedTile { index: t, cells })
    }

    /// Memory held by the output tiles, bytes.
    fn memory_bytes(&self) -> usize {
        self.dn.allocated_bytes()
            + self.glt_line.allocated_bytes()
            + self.glt_sample.allocated_bytes()
            + self.score.allocated_bytes()
            + self.gap.allocated_bytes()
    }
}

/// A quad of four neighbouring ground points, corners in (line, sample) order 0: (a, s),
/// 1: (a, s+1), 2: (a+1, s+1), 3: (a+1, s), split along its diagonal 0–2 into the triangles
/// (0, 1, 2) and (0, 2, 3): the barycentric coordinates of a point from precomputed edge terms
/// (w1 = (x − x0)·a1 + (y − y0)·b1, w2 = (x − x0)·a2 + (y − y0)·b2, divided by the determinant),
/// and from them the image coordinate.
struct Quad {
    p0: (f64, f64),
    /// The edge terms of each triangle, and whether it is not degenerate.
    halves: [[f64; 4]; 2],
    ok: [bool; 2],
}

impl Quad {
    fn new(p0: (f64, f64), p1: (f64, f64), p2: (f64, f64), p3: (f64, f64)) -> Self {
        let terms = |p1: (f64, f64), p2: (f64, f64)| {
            let det = (p1.0 - p0.0) * (p2.1 - p0.1) - (p2.0 - p0.0) * (p1.1 - p0.1);
            let inv = 1.0 / det;
            ([(p2.1 - p0.1) * inv, -(p2.0 - p0.0) * inv, -(p1.1 - p0.1) * inv, (p1.0 - p0.0) * inv], det.abs() >= 1e-12)
        };
        let ((h0, ok0), (h1, ok1)) = (terms(p1, p2), terms(p2, p3));
        Quad { p0, halves: [h0, h1], ok: [ok0, ok1] }
    }

    /// The interpolated image coordinate (line, sample offsets, within [0, 1] up to the inside
    /// test's tolerance) at (x, y), from the first triangle that holds the point.
    fn image_at(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        let (dx, dy) = (x - self.p0.0, y - self.p0.1);
        // Both halves evaluated, then chosen (no branch to mispredict between them).
        let [a1, b1, a2, b2] = self.halves[0];
        let [c1, d1, c2, d2] = self.halves[1];
        let (w1, w2) = (dx * a1 + dy * b1, dx * a2 + dy * b2);
        let (u1, u2) = (dx * c1 + dy * d1, dx * c2 + dy * d2);
        let first = self.ok[0] & (1.0 - w1 - w2 >= -1e-9) & (w1 >= -1e-9) & (w2 >= -1e-9);
        let second = self.ok[1] & (1.0 - u1 - u2 >= -1e-9) & (u1 >= -1e-9) & (u2 >= -1e-9);
        // Corner image coordinates: (0, 0), (0, 1), (1, 1) in the first half, (0, 0), (1, 1),
        // (1, 0) in the second.
        let (tl, ts) = if first { (w2, w1 + w2) } else { (u1 + u2, u1) };
        (first | second).then_some((tl, ts))
    }
}

/// The DN at a fractional image coordinate (line, sample index units, centres at integers)
/// from a window of consecutive lines; lines outside it clamp to its ends.
fn resample(window: &[LineData], pixels: usize, resampling: Resampling, fl: f64, fs: f64) -> u16 {
    let n = pixels as i64;
    let (first, last) = (window[0].line, window[window.len() - 1].line);
    let dn_at = |l: i64, s: i64| -> Option<f64> {
        let s = s.clamp(0, n - 1) as usize;
        let d = window.get((l.clamp(first, last) - first) as usize)?;
        Some(f64::from(d.dn[s]))
    };
    let value = match resampling {
        Resampling::Nearest => dn_at(round_nonneg(fl), round_nonneg(fs)),
        Resampling::Bilinear => {
            let (l0, s0) = (fl.floor(), fs.floor());
            let (tl, ts) = (fl - l0, fs - s0);
            let (l0, s0) = (l0 as i64, s0 as i64);
            (|| {
                let a = dn_at(l0, s0)? * (1.0 - ts) + dn_at(l0, s0 + 1)? * ts;
                let b = dn_at(l0 + 1, s0)? * (1.0 - ts) + dn_at(l0 + 1, s0 + 1)? * ts;
                Some(a * (1.0 - tl) + b * tl)
            })()
        }
        Resampling::Cubic => {
            let (l0, s0) = (fl.floor(), fs.floor());
            let (wl, ws) = (cubic_weights(fl - l0), cubic_weights(fs - s0));
            let (l0, s0) = (l0 as i64, s0 as i64);
            (|| {
                let mut acc = 0.0;
                for (i, wli) in wl.iter().enumerate() {
                    let mut row = 0.0;
                    for (j, wsj) in ws.iter().enumerate() {
                        row += wsj * dn_at(l0 - 1 + i as i64, s0 - 1 + j as i64)?;
                    }
                    acc += wli * row;
                }
                Some(acc)
            })()
        }
    };
    value.map(|v| round_nonneg(v.clamp(1.0, 65535.0)) as u16).unwrap_or(0)
}

#[cfg(test)]
mod tests {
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
        let run = |scheduled: bool, lines: usize| -> (Vec<(usize, Vec<u16>, Vec<i32>)>, usize, u64) {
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
