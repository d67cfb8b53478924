//! The footprints of the rows, from pass one's layout before any line is rasterized: each
//! row's box (east/north min and max of its edge and centre samples), its edge points every
//! [`EDGE_EVERY_LINES`] lines (for the coverage analysis) and the box of every line (for the
//! raster's schedule), and all of them moved by the rows' alignment corrections.
//! Must not: read the tape (the stamps come from the layout), or rasterize.

use rayon::prelude::*;

use super::align::RowCorrection;
use super::coverage::RowEdges;
use super::StripsError;
use crate::georef::{GroundPoint, LineGeoreferencer, PoseSource, RowSpan};

/// Lines between the edge points kept for the coverage analysis.
const EDGE_EVERY_LINES: usize = 20;

/// An empty box (east/north min and max), the start of a fold.
const EMPTY_BOX: [f64; 4] = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];

/// The footprints of the rows of a tape.
#[derive(Debug, Clone)]
pub struct Footprints {
    /// Per row, the box of its hits, grid CRS, m.
    pub boxes: Vec<[f64; 4]>,
    /// Per row, its left and right edge points.
    pub edges: Vec<RowEdges>,
    /// Per tape line, the box of its samples (`None` outside the rows or where no ray hit).
    pub line_boxes: Vec<Option<[f64; 4]>>,
}

impl Footprints {
    /// The footprints of `rows` of the lines stamped `stamps_s`, seen through `georef`.
    pub fn of(
        georef: &LineGeoreferencer,
        poses: &dyn PoseSource,
        stamps_s: &[f64],
        rows: &[RowSpan],
    ) -> Result<Self, StripsError> {
        let n = georef.scanner.pixels;
        let mut boxes = Vec::new();
        let mut edges = Vec::new();
        let mut line_boxes: Vec<Option<[f64; 4]>> = vec![None; stamps_s.len()];
        for r in rows {
            let mut b = EMPTY_BOX;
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
        Ok(Footprints { boxes, edges, line_boxes })
    }

    /// Per row, its number and the centre of its box (what the alignment rotates about).
    pub fn centres(&self, rows: &[RowSpan]) -> Vec<(usize, f64, f64)> {
        rows.iter().zip(&self.boxes).map(|(r, b)| (r.number, 0.5 * (b[0] + b[2]), 0.5 * (b[1] + b[3]))).collect()
    }

    /// The row boxes and edge points moved by the rows' corrections (the line boxes are moved
    /// per row as it is rasterized, [`corrected_boxes`]).
    pub fn correct(&mut self, corrections: &[RowCorrection]) {
        for (e, c) in self.edges.iter_mut().zip(corrections) {
            for p in e.left.iter_mut().chain(e.right.iter_mut()) {
                *p = c.apply(p.0, p.1);
            }
        }
        for (b, c) in self.boxes.iter_mut().zip(corrections) {
            *b = corrected_box(b, c);
        }
    }

    /// The box of every row's box.
    pub fn all(&self) -> [f64; 4] {
        self.boxes.iter().fold(EMPTY_BOX, |a, b| [a[0].min(b[0]), a[1].min(b[1]), a[2].max(b[2]), a[3].max(b[3])])
    }
}

/// A box (east/north min and max) moved by a row's alignment correction: the box of its moved
/// corners.
pub fn corrected_box(b: &[f64; 4], c: &RowCorrection) -> [f64; 4] {
    let corners = [(b[0], b[1]), (b[0], b[3]), (b[2], b[1]), (b[2], b[3])].map(|(e, n)| c.apply(e, n));
    corners.iter().fold(EMPTY_BOX, |a, p| [a[0].min(p.0), a[1].min(p.1), a[2].max(p.0), a[3].max(p.1)])
}

/// The line boxes of a row moved by its alignment correction.
pub fn corrected_boxes(boxes: &[Option<[f64; 4]>], c: &RowCorrection) -> Vec<Option<[f64; 4]>> {
    boxes.iter().map(|b| b.map(|b| corrected_box(&b, c))).collect()
}
