//! Image correlation in the overlaps: an independent check of the misregistration between
//! rows over the whole overlap, not only at the fiducial markers. As a strip's tiles are
//! finished, each tile is compared with the mosaic of the rows before it where both have data:
//! the normalized cross-correlation (NCC) of the tile's cells with the mosaic's shifted by
//! every whole-cell shift within ±[`MAX_SHIFT`], the best one refined by a parabola through its
//! neighbours along each axis. A tile with fewer than [`MIN_CELLS`] overlap cells, a peak below
//! [`MIN_NCC`] or on the edge of the search is no evidence and is left out. The shifts are
//! reported per row (median, RMS, max); they are a check, not an input of the alignment (the
//! strips are made after it). Must not: change a cell, or read a tile not yet merged.

use super::tiled::{Tiled, TILE};

/// Largest shift searched, cells.
const MAX_SHIFT: i64 = 3;
/// Fewest cells of a tile's overlap for a shift.
const MIN_CELLS: usize = 256;
/// Weakest correlation peak taken.
const MIN_NCC: f64 = 0.5;

/// Where a tile's content lies in the mosaic of the rows before it: mosaic(r + dy, c + dx) ≈
/// tile(r, c), cells.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TileShift {
    pub dx_px: f64,
    pub dy_px: f64,
    pub ncc: f64,
    pub cells: usize,
}

/// The shifts of one row's tiles against the rows before it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OverlapCorrelation {
    /// Tiles whose overlap gave a shift.
    pub windows: usize,
    /// Median shift across (columns, east) and down (rows, south), pixels.
    pub median_dx_px: f64,
    pub median_dy_px: f64,
    /// RMS and largest length of the shifts, pixels.
    pub rms_px: f64,
    pub max_px: f64,
}

/// The shift of a finished tile (`dn`, TILE × TILE row-major, 0 = nodata; its first cell at
/// mosaic row `r0`, column `c0`) against the mosaic `mosaic` (0 = nodata) before the tile is
/// merged into it; `None` where the overlap is no evidence.
pub fn tile_shift(
    dn: &[u16],
    r0: usize,
    c0: usize,
    mosaic: &Tiled<u16>,
    cols: usize,
    rows: usize,
) -> Option<TileShift> {
    // The mosaic around the tile, widened by the search, read once (0 beyond its edges) —
    // where any of it was written.
    const SIDE: usize = TILE + 2 * MAX_SHIFT as usize;
    let margin = MAX_SHIFT as usize;
    if !mosaic.any_written_in(
        r0.saturating_sub(margin),
        c0.saturating_sub(margin),
        r0 + TILE + margin,
        c0 + TILE + margin,
    ) {
        return None;
    }
    let mut around = vec![0u16; SIDE * SIDE];
    for (k, v) in around.iter_mut().enumerate() {
        let (r, c) = ((r0 + k / SIDE) as i64 - MAX_SHIFT, (c0 + k % SIDE) as i64 - MAX_SHIFT);
        if r >= 0 && c >= 0 && (r as usize) < rows && (c as usize) < cols {
            *v = mosaic.get(r as usize * cols + c as usize);
        }
    }
    // The mosaic at tile cell `o` moved by (dy, dx).
    let at = |o: usize, dy: i64, dx: i64| -> u16 {
        let (r, c) = ((o / TILE) as i64 + MAX_SHIFT + dy, (o % TILE) as i64 + MAX_SHIFT + dx);
        around[r as usize * SIDE + c as usize]
    };
    // The overlap at zero shift: cells of the tile with data where the mosaic has data too.
    let cells: Vec<(usize, f64)> =
        (0..TILE * TILE).filter(|&o| dn[o] != 0 && at(o, 0, 0) != 0).map(|o| (o, f64::from(dn[o]))).collect();
    if cells.len() < MIN_CELLS {
        return None;
    }
    let ncc = |dy: i64, dx: i64| -> Option<f64> {
        let (mut n, mut sa, mut sb, mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for &(o, a) in &cells {
            let b = at(o, dy, dx);
            if b == 0 {
                continue;
            }
            let b = f64::from(b);
            (n, sa, sb, saa, sbb, sab) = (n + 1.0, sa + a, sb + b, saa + a * a, sbb + b * b, sab + a * b);
        }
        let var = (n * saa - sa * sa) * (n * sbb - sb * sb);
        (n >= (MIN_CELLS / 2) as f64 && var > 0.0).then(|| (n * sab - sa * sb) / var.sqrt())
    };
    let side = 2 * MAX_SHIFT + 1;
    let grid: Vec<Option<f64>> = (0..side * side).map(|k| ncc(k / side - MAX_SHIFT, k % side - MAX_SHIFT)).collect();
    let value = |dy: i64, dx: i64| grid[((dy + MAX_SHIFT) * side + dx + MAX_SHIFT) as usize];
    let (best, peak) =
        grid.iter().enumerate().filter_map(|(k, v)| v.map(|v| (k as i64, v))).max_by(|a, b| a.1.total_cmp(&b.1))?;
    let (dy, dx) = (best / side - MAX_SHIFT, best % side - MAX_SHIFT);
    if peak < MIN_NCC || dy.abs() == MAX_SHIFT || dx.abs() == MAX_SHIFT {
        return None;
    }
    // Parabola through the peak and its two neighbours along an axis.
    let refine = |minus: Option<f64>, plus: Option<f64>| -> Option<f64> {
        let (l, r) = (minus?, plus?);
        let curvature = l - 2.0 * peak + r;
        (curvature < 0.0).then(|| (0.5 * (l - r) / curvature).clamp(-0.5, 0.5))
    };
    let fx = refine(value(dy, dx - 1), value(dy, dx + 1))?;
    let fy = refine(value(dy - 1, dx), value(dy + 1, dx))?;
    Some(TileShift { dx_px: dx as f64 + fx, dy_px: dy as f64 + fy, ncc: peak, cells: cells.len() })
}

/// Median, RMS and largest of a row's tile shifts; `None` without any.
pub fn summarize(shifts: &[TileShift]) -> Option<OverlapCorrelation> {
    if shifts.is_empty() {
        return None;
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let lengths: Vec<f64> = shifts.iter().map(|s| s.dx_px.hypot(s.dy_px)).collect();
    Some(OverlapCorrelation {
        windows: shifts.len(),
        median_dx_px: median(shifts.iter().map(|s| s.dx_px).collect()),
        median_dy_px: median(shifts.iter().map(|s| s.dy_px).collect()),
        rms_px: (lengths.iter().map(|d| d * d).sum::<f64>() / lengths.len() as f64).sqrt(),
        max_px: lengths.iter().copied().fold(0.0, f64::max),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A textured mosaic and a tile cut from it shifted by a known whole and fractional
    /// amount (linear interpolation of a smooth texture): the shift comes back.
    #[test]
    fn a_shifted_tile_is_found_where_it_came_from() {
        let (cols, rows) = (3 * TILE, 3 * TILE);
        let texture =
            |r: f64, c: f64| 2000.0 + 800.0 * (0.45 * c).sin() * (0.37 * r).cos() + 500.0 * (0.21 * (r + c)).sin();
        let mut mosaic = Tiled::new(cols, rows, 0u16);
        for r in 0..rows {
            for c in 0..cols {
                *mosaic.get_mut(r * cols + c) = texture(r as f64, c as f64) as u16;
            }
        }
        let (r0, c0) = (TILE, TILE);
        for (dx, dy) in [(0.0, 0.0), (1.3, -0.4), (-2.2, 0.7)] {
            // tile(r, c) = mosaic(r + dy, c + dx).
            let dn: Vec<u16> = (0..TILE * TILE)
                .map(|o| texture((r0 + o / TILE) as f64 + dy, (c0 + o % TILE) as f64 + dx) as u16)
                .collect();
            let s = tile_shift(&dn, r0, c0, &mosaic, cols, rows).expect("a shift");
            assert!((s.dx_px - dx).abs() < 0.15 && (s.dy_px - dy).abs() < 0.15, "{s:?} for ({dx}, {dy})");
            assert!(s.ncc > 0.9 && s.cells == TILE * TILE, "{s:?}");
        }
        // No overlap: no evidence.
        let empty = Tiled::new(cols, rows, 0u16);
        assert_eq!(tile_shift(&vec![100; TILE * TILE], r0, c0, &empty, cols, rows), None);
    }
}
