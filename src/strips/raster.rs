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
//! Lines arrive one at a time and only a window of four is held, and the output cells live in
//! tiles allocated where the footprint falls ([`super::tiled`]), so memory is bounded by the
//! footprint, not by the raw strip or its bounding box. Must not: fill a hole, or resample a
//! sample twice.

use std::collections::VecDeque;

use super::grid::Grid;
use super::tiled::Tiled;
use crate::georef::GroundPoint;

/// The resampling kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Resampling {
    #[default]
    Nearest,
    Bilinear,
    Cubic,
}

/// Along-track coverage tolerance on the half footprint.
const COVER_TOLERANCE: f64 = 1.15;

struct LineData {
    line: i64,
    ground: Vec<GroundPoint>,
    dn: Vec<u16>,
}

/// A strip being rasterized.
pub struct StripRaster {
    pub grid: Grid,
    pub pixels: usize,
    ifov_rad: f64,
    resampling: Resampling,
    /// Resampled DN, 0 = nodata.
    pub dn: Tiled<u16>,
    /// Nearest raw sample per cell (row-local line, sample), −1 where none.
    pub glt_line: Tiled<i32>,
    pub glt_sample: Tiled<i32>,
    /// |sample − N/2| of the winning sample, in pixels (smaller is more nadir).
    pub score: Tiled<f32>,
    /// Cells some quad spans geometrically but no raw sample covers.
    gap: Tiled<bool>,
    window: VecDeque<LineData>,
    lines: i64,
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
    /// An empty strip on `grid` for a scanner of `pixels` samples.
    pub fn new(grid: Grid, pixels: usize, ifov_rad: f64, resampling: Resampling) -> Self {
        let (c, r) = (grid.cols, grid.rows);
        StripRaster {
            grid,
            pixels,
            ifov_rad,
            resampling,
            dn: Tiled::new(c, r, 0),
            glt_line: Tiled::new(c, r, -1),
            glt_sample: Tiled::new(c, r, -1),
            score: Tiled::new(c, r, f32::INFINITY),
            gap: Tiled::new(c, r, false),
            window: VecDeque::with_capacity(5),
            lines: 0,
        }
    }

    /// Adds the next raw line (its ground points and DN, `pixels` each).
    pub fn push_line(&mut self, ground: Vec<GroundPoint>, dn: Vec<u16>) {
        self.window.push_back(LineData { line: self.lines, ground, dn });
        self.lines += 1;
        if self.window.len() > 4 {
            self.window.pop_front();
        }
        if self.lines >= 3 {
            self.pair(self.lines - 3);
        }
    }

    /// Rasterizes the last pair; returns the number of hole cells.
    pub fn finish(&mut self) -> u64 {
        if self.lines >= 2 {
            self.pair(self.lines - 2);
        }
        self.window.clear();
        let mut holes = 0;
        self.gap.for_each_set(|i, _| holes += u64::from(self.glt_line.get(i) < 0));
        holes
    }

    /// Defined (non-nodata) cells.
    pub fn defined(&self) -> u64 {
        let mut n = 0;
        self.glt_line.for_each_set(|_, _| n += 1);
        n
    }

    fn get(&self, line: i64) -> Option<&LineData> {
        self.window.iter().find(|d| d.line == line)
    }

    /// The DN at a fractional image coordinate (line, sample index units, centres at integers).
    fn resample(&self, fl: f64, fs: f64) -> u16 {
        let n = self.pixels as i64;
        let dn_at = |l: i64, s: i64| -> Option<f64> {
            let s = s.clamp(0, n - 1) as usize;
            let d = self
                .get(l)
                .or_else(|| self.get(l.clamp(self.window[0].line, self.window[self.window.len() - 1].line)))?;
            Some(f64::from(d.dn[s]))
        };
        let value = match self.resampling {
            Resampling::Nearest => dn_at(fl.round() as i64, fs.round() as i64),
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
        value.map(|v| v.round().clamp(1.0, 65535.0) as u16).unwrap_or(0)
    }

    /// Rasterizes the quads between lines `a` and `a + 1`.
    fn pair(&mut self, a: i64) {
        let (Some(la), Some(lb)) = (self.get(a), self.get(a + 1)) else { return };
        let n = self.pixels;
        let mut cells: Vec<(usize, f64, f64, bool)> = Vec::new();
        for s in 0..n.saturating_sub(1) {
            let q = [la.ground[s], la.ground[s + 1], lb.ground[s + 1], lb.ground[s]];
            if q.iter().any(|p| !p.is_hit()) {
                continue;
            }
            let xy: Vec<(f64, f64)> = q.iter().map(|p| self.grid.col_row(p.east_m, p.north_m)).collect();
            let img = [(0.0, 0.0), (0.0, 1.0), (1.0, 1.0), (1.0, 0.0)]; // (line, sample) offsets
            let min_c = xy.iter().map(|p| p.0).fold(f64::INFINITY, f64::min).floor().max(0.0) as usize;
            let max_c =
                xy.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max).ceil().min(self.grid.cols as f64) as usize;
            let min_r = xy.iter().map(|p| p.1).fold(f64::INFINITY, f64::min).floor().max(0.0) as usize;
            let max_r =
                xy.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max).ceil().min(self.grid.rows as f64) as usize;
            let along = |p: &GroundPoint, r: &GroundPoint| (p.east_m - r.east_m).hypot(p.north_m - r.north_m);
            let (g0, g1) = (along(&q[0], &q[3]), along(&q[1], &q[2]));
            let range = 0.25 * q.iter().map(|p| p.range_m).sum::<f64>();
            let half_footprint = 0.5 * range * self.ifov_rad * COVER_TOLERANCE;
            for row in min_r..max_r {
                for col in min_c..max_c {
                    let (px, py) = (col as f64 + 0.5, row as f64 + 0.5);
                    for tri in [[0usize, 1, 2], [0, 2, 3]] {
                        let (p0, p1, p2) = (xy[tri[0]], xy[tri[1]], xy[tri[2]]);
                        let det = (p1.0 - p0.0) * (p2.1 - p0.1) - (p2.0 - p0.0) * (p1.1 - p0.1);
                        if det.abs() < 1e-12 {
                            continue;
                        }
                        let w1 = ((px - p0.0) * (p2.1 - p0.1) - (p2.0 - p0.0) * (py - p0.1)) / det;
                        let w2 = ((p1.0 - p0.0) * (py - p0.1) - (px - p0.0) * (p1.1 - p0.1)) / det;
                        let w0 = 1.0 - w1 - w2;
                        if w0 < -1e-9 || w1 < -1e-9 || w2 < -1e-9 {
                            continue;
                        }
                        let w = [w0, w1, w2];
                        let tl: f64 = (0..3).map(|k| w[k] * img[tri[k]].0).sum();
                        let ts: f64 = (0..3).map(|k| w[k] * img[tri[k]].1).sum();
                        let gap_along = g0 * (1.0 - ts) + g1 * ts;
                        let covered = tl.min(1.0 - tl) * gap_along <= half_footprint;
                        cells.push((row * self.grid.cols + col, a as f64 + tl, s as f64 + ts, covered));
                        break;
                    }
                }
            }
        }
        let centre = n as f64 / 2.0;
        for (idx, fl, fs, covered) in cells {
            if !covered {
                *self.gap.get_mut(idx) = true;
                continue;
            }
            let score = (fs + 0.5 - centre).abs() as f32;
            if self.glt_line.get(idx) < 0 || score < self.score.get(idx) {
                let v = self.resample(fl, fs);
                *self.dn.get_mut(idx) = v;
                *self.glt_line.get_mut(idx) = fl.round() as i32;
                *self.glt_sample.get_mut(idx) = fs.round() as i32;
                *self.score.get_mut(idx) = score;
            }
        }
    }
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
        let mut r = StripRaster::new(grid, 8, 0.01, Resampling::Nearest);
        // Lines at northings −0.5, −1.5, …: cell (col, row) centre = sample col, line row.
        for l in 0..6 {
            let dn: Vec<u16> = (0..8).map(|s| (100 * l + s + 1) as u16).collect();
            r.push_line(line(-(l as f64) - 0.5, 8), dn);
        }
        // A jump of 3 m between lines 5 and 6 (footprint 1 m): the two cells between are holes.
        for l in 6..8 {
            let dn: Vec<u16> = (0..8).map(|s| (100 * l + s + 1) as u16).collect();
            r.push_line(line(-(l as f64) - 2.5, 8), dn);
        }
        let holes = r.finish();
        assert_eq!(r.dn.get(3 * 8 + 2), 303);
        assert_eq!((r.glt_line.get(3 * 8 + 2), r.glt_sample.get(3 * 8 + 2)), (3, 2));
        // Rows 6 and 7 (centres 6.5, 7.5) are 1 m from the nearest line, beyond half a
        // footprint (0.575 m): uncovered. Row 8 is line 6.
        assert_eq!(holes, 2 * 8);
        assert_eq!(r.glt_line.get(7 * 8 + 3), -1);
        assert_eq!(r.dn.get(8 * 8 + 3), 604);
    }
}
