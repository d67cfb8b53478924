//! The output grid shared by every strip and the mosaic: north-up, in one UTM zone, square
//! pixels, the outer corner a multiple of the pixel size; a strip is a window of it.
//! Must not: hold pixel data.

use super::geotiff::GeoRef;

/// A north-up grid window: outer corner (left edge easting, top edge northing), pixel size,
/// and size in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    pub epsg: u32,
    pub pixel_m: f64,
    pub left_m: f64,
    pub top_m: f64,
    pub cols: usize,
    pub rows: usize,
}

impl Grid {
    /// The smallest grid with corners on multiples of `pixel_m` that covers the box.
    pub fn covering(epsg: u32, pixel_m: f64, min_e: f64, min_n: f64, max_e: f64, max_n: f64) -> Grid {
        let left_m = (min_e / pixel_m).floor() * pixel_m;
        let top_m = (max_n / pixel_m).ceil() * pixel_m;
        let right = (max_e / pixel_m).ceil() * pixel_m;
        let bottom = (min_n / pixel_m).floor() * pixel_m;
        Grid {
            epsg,
            pixel_m,
            left_m,
            top_m,
            cols: (((right - left_m) / pixel_m).round() as usize).max(1),
            rows: (((top_m - bottom) / pixel_m).round() as usize).max(1),
        }
    }

    /// The window of this grid covering a box (clipped to the grid).
    pub fn window(&self, min_e: f64, min_n: f64, max_e: f64, max_n: f64) -> Grid {
        let c0 = ((min_e - self.left_m) / self.pixel_m).floor().clamp(0.0, self.cols as f64) as usize;
        let c1 = ((max_e - self.left_m) / self.pixel_m).ceil().clamp(0.0, self.cols as f64) as usize;
        let r0 = ((self.top_m - max_n) / self.pixel_m).floor().clamp(0.0, self.rows as f64) as usize;
        let r1 = ((self.top_m - min_n) / self.pixel_m).ceil().clamp(0.0, self.rows as f64) as usize;
        Grid {
            left_m: self.left_m + c0 as f64 * self.pixel_m,
            top_m: self.top_m - r0 as f64 * self.pixel_m,
            cols: c1.saturating_sub(c0).max(1),
            rows: r1.saturating_sub(r0).max(1),
            ..*self
        }
    }

    /// Column and row of this window's corner in `parent` (same lattice).
    pub fn offset_in(&self, parent: &Grid) -> (usize, usize) {
        (
            ((self.left_m - parent.left_m) / self.pixel_m).round() as usize,
            ((parent.top_m - self.top_m) / self.pixel_m).round() as usize,
        )
    }

    /// Easting and northing of the centre of cell (col, row).
    pub fn centre(&self, col: usize, row: usize) -> (f64, f64) {
        (self.left_m + (col as f64 + 0.5) * self.pixel_m, self.top_m - (row as f64 + 0.5) * self.pixel_m)
    }

    /// Continuous column and row of a point (cell c spans [c, c + 1)).
    pub fn col_row(&self, east_m: f64, north_m: f64) -> (f64, f64) {
        ((east_m - self.left_m) / self.pixel_m, (self.top_m - north_m) / self.pixel_m)
    }

    /// The GeoTIFF georeferencing of this window.
    pub fn georef(&self) -> GeoRef {
        GeoRef { epsg: self.epsg, left_m: self.left_m, top_m: self.top_m, pixel_m: self.pixel_m }
    }

    pub fn len(&self) -> usize {
        self.cols * self.rows
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn snapped_and_windowed() {
        let g = Grid::covering(32613, 2.0, 100.3, 201.1, 150.9, 260.2);
        assert_eq!((g.left_m, g.top_m, g.cols, g.rows), (100.0, 262.0, 26, 31));
        let w = g.window(110.5, 220.0, 120.1, 230.0);
        assert_eq!((w.left_m, w.top_m, w.cols, w.rows), (110.0, 230.0, 6, 5));
        assert_eq!(w.offset_in(&g), (5, 16));
        assert_eq!(g.centre(0, 0), (101.0, 261.0));
    }
}
