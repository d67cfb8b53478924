//! Rows: how many rows cover the patch, where each one starts and ends (local east/north
//! about the patch centre and latitude/longitude), its heading, alternating direction and
//! balloon colour; and the patch axes every other part of the layout is placed with.
//! Must not: place waypoints or markers (their own files do), or decide feasibility.

use serde::{Deserialize, Serialize};

use super::file::Compat;
use super::validate::Spec;
use crate::geo::{heading_deg_of, unit_from_heading, LocalFrame};

/// Tolerance for "the patch width is a whole number of rows", m.
const WHOLE_ROWS_TOLERANCE_M: f64 = 1e-6;

/// A point of the layout: local east/north about the patch centre (tangent plane) and the
/// point of the terrain below it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlanPoint {
    pub east_m: f64,
    pub north_m: f64,
    pub lat_deg: f64,
    pub lon_deg: f64,
}

/// Which way a row is flown relative to `patch.row_heading_deg`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// Along the first row's heading.
    Forward,
    /// Back-sweep: the opposite heading.
    Reverse,
}

/// One row, in flight order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// 0-based position in flight order (row 0 is flown first).
    pub index: usize,
    pub direction: Direction,
    /// Heading flown, degrees clockwise from true north, in [0, 360).
    pub heading_deg: f64,
    /// Offset of the row's centreline from the patch centre, m, positive to the left of the
    /// first row's heading (rows are stacked from right to left; for east-going rows, from
    /// south to north).
    pub across_m: f64,
    /// Where the row begins and ends on the patch edges.
    pub start: PlanPoint,
    pub end: PlanPoint,
    pub length_m: f64,
    /// Colour of the balloons on this row's end-of-row markers.
    pub balloon_colour: String,
}

/// How well the rows cover the patch's width.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Coverage {
    /// Patch width across the rows, m.
    pub patch_across_m: f64,
    /// Patch width divided by the effective row width (the briefing's "≈ 10 km/280 m").
    pub rows_exact: f64,
    pub rows: usize,
    /// Width the rows' effective footprints cover: rows × effective row width, m.
    pub covered_across_m: f64,
    /// covered − patch width, m: negative when the patch is under-covered.
    pub margin_m: f64,
}

impl Coverage {
    /// True when the rows leave part of the patch unimaged.
    pub fn under_covered(&self) -> bool {
        self.margin_m < -WHOLE_ROWS_TOLERANCE_M
    }
}

/// The patch's own axes in the local frame: `along` is the first row's heading, `left` the
/// across-track direction 90° to its left; (along, across) = (0, 0) is the patch centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PatchAxes {
    along_e: f64,
    along_n: f64,
    frame: LocalFrame,
    terrain_height_m: f64,
}

impl PatchAxes {
    /// The axes of a validated plan.
    pub fn new(spec: &Spec) -> Self {
        let (along_e, along_n) = unit_from_heading(spec.row_heading_deg);
        Self { along_e, along_n, frame: LocalFrame::new(spec.centre), terrain_height_m: spec.centre.height_m }
    }

    /// The layout point at `along_m` along the first row's heading and `across_m` to its left
    /// of the patch centre.
    pub fn point(&self, along_m: f64, across_m: f64) -> PlanPoint {
        // left = along rotated 90° anticlockwise: (e, n) → (−n, e).
        let east_m = along_m * self.along_e - across_m * self.along_n;
        let north_m = along_m * self.along_n + across_m * self.along_e;
        let g = self.frame.on_surface(east_m, north_m, self.terrain_height_m);
        PlanPoint { east_m, north_m, lat_deg: g.lat_deg, lon_deg: g.lon_deg }
    }
}

/// Row count for a patch: `(rows_exact, rows)`. The default rounds up so the rows cover the
/// patch; the briefing rounds to the nearest whole row.
pub fn row_count(across_m: f64, effective_row_width_m: f64, compat: Compat) -> (f64, usize) {
    let exact = across_m / effective_row_width_m;
    let rows = match compat {
        Compat::None => (exact - WHOLE_ROWS_TOLERANCE_M / effective_row_width_m).ceil(),
        Compat::Briefing => exact.round(),
    };
    (exact, (rows as usize).max(1))
}

/// Offset of border `k` (0..=rows) from the patch centre, m, positive to the left: border k is
/// the upper border of row k − 1 and the lower border of row k.
pub fn border_across_m(k: usize, rows: usize, effective_row_width_m: f64) -> f64 {
    (k as f64 - rows as f64 / 2.0) * effective_row_width_m
}

/// Positions along a line of length `length_m` at `spacing_m` from its start, the end
/// included: 0, s, 2s, …, length.
pub fn stations_m(length_m: f64, spacing_m: f64) -> Vec<f64> {
    let mut out = Vec::new();
    let mut k = 0usize;
    loop {
        let d = k as f64 * spacing_m;
        if d >= length_m - WHOLE_ROWS_TOLERANCE_M {
            break;
        }
        out.push(d);
        k += 1;
    }
    out.push(length_m);
    out
}

/// Lays out the rows of a validated plan: coverage and the rows in flight order.
pub fn lay_out_rows(spec: &Spec, axes: &PatchAxes) -> (Coverage, Vec<Row>) {
    let (rows_exact, n) = row_count(spec.across_m, spec.effective_row_width_m, spec.compat);
    let covered_across_m = n as f64 * spec.effective_row_width_m;
    let coverage = Coverage {
        patch_across_m: spec.across_m,
        rows_exact,
        rows: n,
        covered_across_m,
        margin_m: covered_across_m - spec.across_m,
    };
    let half_m = spec.along_m / 2.0;
    let rows = (0..n)
        .map(|i| {
            let across_m = border_across_m(i, n, spec.effective_row_width_m) + spec.effective_row_width_m / 2.0;
            let (direction, sign) = if i % 2 == 0 { (Direction::Forward, 1.0) } else { (Direction::Reverse, -1.0) };
            let start = axes.point(-sign * half_m, across_m);
            let end = axes.point(sign * half_m, across_m);
            Row {
                index: i,
                direction,
                heading_deg: heading_deg_of(end.east_m - start.east_m, end.north_m - start.north_m),
                across_m,
                start,
                end,
                length_m: spec.along_m,
                balloon_colour: spec.balloon_colours[i % spec.balloon_colours.len()].clone(),
            }
        })
        .collect();
    (coverage, rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn briefing_row_counts() {
        // The briefing's slides: 10 km/280 m = 35.7 → 36; 10 km/304.8 m = 32.8 → 33;
        // 6.5 km/280 m = 23.2 → 23 (nearest), which the default rounds up to 24.
        assert_eq!(row_count(10_000.0, 280.0, Compat::Briefing).1, 36);
        assert_eq!(row_count(10_000.0, 280.0, Compat::None).1, 36);
        assert_eq!(row_count(10_000.0, 304.8, Compat::Briefing).1, 33);
        assert_eq!(row_count(10_000.0, 304.8, Compat::None).1, 33);
        assert_eq!(row_count(6_500.0, 280.0, Compat::Briefing).1, 23);
        assert_eq!(row_count(6_500.0, 280.0, Compat::None).1, 24);
        // An exact multiple needs no extra row, even with rounding noise.
        assert_eq!(row_count(10_000.0, 250.0, Compat::None).1, 40);
        assert_eq!(row_count(0.3 * 3.0, 0.3, Compat::None).1, 3);
        assert_eq!(row_count(100.0, 280.0, Compat::Briefing).1, 1);
    }

    #[test]
    fn stations_include_both_ends() {
        assert_eq!(stations_m(10_000.0, 1000.0).len(), 11);
        assert_eq!(stations_m(10_000.0, 2500.0), vec![0.0, 2500.0, 5000.0, 7500.0, 10_000.0]);
        assert_eq!(stations_m(10_000.0, 3000.0), vec![0.0, 3000.0, 6000.0, 9000.0, 10_000.0]);
        assert_eq!(stations_m(10_000.0, 20_000.0), vec![0.0, 10_000.0]);
    }

    #[test]
    fn borders_are_symmetric() {
        assert_eq!(border_across_m(0, 4, 100.0), -200.0);
        assert_eq!(border_across_m(4, 4, 100.0), 200.0);
        assert_eq!(border_across_m(2, 4, 100.0), 0.0);
    }
}
