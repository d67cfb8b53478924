//! The output cells of a strip and the hand-out of its finished tiles: candidates applied in
//! line order with the nadir-most rule, the schedule of when each tile can no longer be reached
//! (from every line's footprint box), and each finished tile handed out once, its memory let go
//! and its holes and defined cells counted.
//! Must not: hand out a tile a later line can still reach, or write into a tile handed out
//! (such a candidate is counted as late, a broken footprint bound).

use super::super::grid::Grid;
use super::super::tiled::{Slot, Tiled, TILE};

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
pub(super) struct Candidates {
    pub(super) cells: Vec<Vec<Candidate>>,
    /// The pair after the last one they are of.
    pub(super) pairs_end: i64,
    /// Lines pushed when they were made.
    pub(super) lines: i64,
}

impl Candidates {
    pub(super) fn bytes(&self) -> usize {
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
pub(super) struct Candidate {
    pub(super) cell: Slot,
    /// The resampled DN, ≥ 1; 0 where the cell lies in a gap (no raw sample covers it).
    pub(super) value: u16,
    /// The nearest raw sample (row-local line, sample) and its nadir score.
    pub(super) line: i32,
    pub(super) sample: u16,
    pub(super) score: f32,
}

/// The four bands of one tile, borrowed to apply candidates: DN, GLT line and sample, score.
type TileBands<'a> = (&'a mut [u16], &'a mut [i32], &'a mut [i32], &'a mut [f32]);

impl StripCells {
    /// No cell written yet on `grid`, no schedule.
    pub(super) fn new(grid: Grid) -> Self {
        let (c, r) = (grid.cols, grid.rows);
        StripCells {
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
        }
    }

    /// Sets when each tile finishes from the footprint of every line the strip will get
    /// (east/north min and max of the line's ground points, grid CRS, m; `None` for a line with
    /// no hit): pair a (lines a, a + 1) reaches at most the box around both footprints, widened
    /// by a cell.
    pub(super) fn schedule(&mut self, line_boxes: &[Option<[f64; 4]>]) {
        let c = self;
        let mut last = vec![-1i64; c.dn.tile_count()];
        let tiles_across = c.dn.tiles_across();
        let grid = c.grid;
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

    /// Marks the strip done (every tile may now be handed out); returns the hole cells of the
    /// whole strip.
    pub(super) fn close(&mut self) -> u64 {
        self.done = true;
        let mut holes = self.holes_out;
        self.gap.for_each_set(|i, _| holes += u64::from(self.glt_line.get(i) < 0));
        holes
    }

    /// Defined (non-nodata) cells.
    pub(super) fn defined(&self) -> u64 {
        let mut n = self.defined_out;
        self.glt_line.for_each_set(|_, _| n += 1);
        n
    }

    /// Applies candidates in order, the nadir-most rule deciding where several reach a cell.
    pub(super) fn apply(&mut self, candidates: Candidates) {
        let (dn, glt_line, glt_sample, score) =
            (&mut self.dn, &mut self.glt_line, &mut self.glt_sample, &mut self.score);
        // The tile of the last candidate (consecutive candidates mostly share one), `None`
        // when it was handed out already.
        let mut cells: (usize, Option<TileBands>) = (usize::MAX, None);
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
    pub(super) fn memory_bytes(&self) -> usize {
        self.dn.allocated_bytes()
            + self.glt_line.allocated_bytes()
            + self.glt_sample.allocated_bytes()
            + self.score.allocated_bytes()
            + self.gap.allocated_bytes()
    }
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
