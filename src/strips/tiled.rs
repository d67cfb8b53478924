//! A raster stored in square tiles that are allocated when first written: a long row flown
//! across the grid's axes has a bounding box many times its footprint (a 100 km row at a
//! fraction of a degree of grid convergence spans 1.5 km across), and only the tiles the
//! footprint touches hold memory. Reads of a tile never written give the fill value.
//! Must not: allocate on a read.

/// Side of a tile, cells.
pub const TILE: usize = 64;

/// The place of a cell in the tiles of a raster of a given size.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Slot {
    tile: u32,
    offset: u16,
}

impl Slot {
    /// The tile the cell is in.
    pub fn tile(&self) -> usize {
        self.tile as usize
    }
    /// The cell's place in its tile (row-major, TILE × TILE).
    pub fn offset(&self) -> usize {
        usize::from(self.offset)
    }
}

/// A `cols` × `rows` raster of `T` (row-major cell index `row * cols + col`).
#[derive(Debug, Clone)]
pub struct Tiled<T> {
    cols: usize,
    rows: usize,
    tiles_x: usize,
    fill: T,
    tiles: Vec<Option<Box<[T]>>>,
}

impl<T: Copy + PartialEq> Tiled<T> {
    pub fn new(cols: usize, rows: usize, fill: T) -> Self {
        let (tiles_x, tiles_y) = (cols.div_ceil(TILE), rows.div_ceil(TILE));
        assert!(tiles_x * tiles_y <= u32::MAX as usize, "a raster of {cols} × {rows} cells has too many tiles");
        Tiled { cols, rows, tiles_x, fill, tiles: vec![None; tiles_x * tiles_y] }
    }

    /// Where cell (row, col) lives. Rasters of the same size share slots, so one lookup serves
    /// several bands of a cell.
    pub fn slot(&self, row: usize, col: usize) -> Slot {
        // Fits: fewer than u32::MAX tiles (checked in `new`), TILE² < 2^16 cells in a tile.
        Slot {
            tile: ((row / TILE) * self.tiles_x + col / TILE) as u32,
            offset: ((row % TILE) * TILE + col % TILE) as u16,
        }
    }

    /// The value in a slot.
    pub fn at(&self, s: Slot) -> T {
        self.tiles[s.tile()].as_ref().map_or(self.fill, |tile| tile[s.offset()])
    }

    /// The cell in a slot, its tile allocated (filled) if it was not.
    pub fn at_mut(&mut self, s: Slot) -> &mut T {
        let fill = self.fill;
        &mut self.tiles[s.tile()].get_or_insert_with(|| vec![fill; TILE * TILE].into_boxed_slice())[s.offset()]
    }

    /// Tile `t`'s cells, the tile allocated (filled) if it was not.
    pub fn tile_mut(&mut self, t: usize) -> &mut [T] {
        let fill = self.fill;
        self.tiles[t].get_or_insert_with(|| vec![fill; TILE * TILE].into_boxed_slice())
    }

    /// The value of cell `idx`.
    pub fn get(&self, idx: usize) -> T {
        self.at(self.slot(idx / self.cols, idx % self.cols))
    }

    /// Cell `idx`, its tile allocated (filled) if it was not.
    pub fn get_mut(&mut self, idx: usize) -> &mut T {
        self.at_mut(self.slot(idx / self.cols, idx % self.cols))
    }

    /// Row `row` into `out` (replaced).
    pub fn row_into(&self, row: usize, out: &mut Vec<T>) {
        out.clear();
        out.resize(self.cols, self.fill);
        let (ty, oy) = (row / TILE, row % TILE);
        for tx in 0..self.tiles_x {
            if let Some(tile) = &self.tiles[ty * self.tiles_x + tx] {
                let c0 = tx * TILE;
                let n = TILE.min(self.cols - c0);
                out[c0..c0 + n].copy_from_slice(&tile[oy * TILE..oy * TILE + n]);
            }
        }
    }

    /// Calls `f(idx, value)` for every cell of the allocated tiles whose value is not the fill.
    pub fn for_each_set(&self, mut f: impl FnMut(usize, T)) {
        for (t, tile) in self.tiles.iter().enumerate() {
            let Some(tile) = tile else { continue };
            let (r0, c0) = ((t / self.tiles_x) * TILE, (t % self.tiles_x) * TILE);
            for (o, &v) in tile.iter().enumerate() {
                let (r, c) = (r0 + o / TILE, c0 + o % TILE);
                if v != self.fill && r < self.rows && c < self.cols {
                    f(r * self.cols + c, v);
                }
            }
        }
    }

    /// Whether any tile holding a cell of rows [r0, r1) × columns [c0, c1) (clipped to the
    /// raster) was ever written.
    pub fn any_written_in(&self, r0: usize, c0: usize, r1: usize, c1: usize) -> bool {
        let (r1, c1) = (r1.min(self.rows), c1.min(self.cols));
        if r0 >= r1 || c0 >= c1 {
            return false;
        }
        (r0 / TILE..=(r1 - 1) / TILE)
            .any(|ty| (c0 / TILE..=(c1 - 1) / TILE).any(|tx| self.tiles[ty * self.tiles_x + tx].is_some()))
    }

    /// Tiles across and down.
    pub fn tiles_across(&self) -> usize {
        self.tiles_x
    }
    pub fn tile_count(&self) -> usize {
        self.tiles.len()
    }

    /// Row and column of the first cell of tile `t`.
    pub fn tile_origin(&self, t: usize) -> (usize, usize) {
        ((t / self.tiles_x) * TILE, (t % self.tiles_x) * TILE)
    }

    /// Takes tile `t` out (its cells row-major, TILE × TILE, cells beyond the raster's edge
    /// included), the fill where it was never written; the tile reads as fill afterwards.
    pub fn take_tile(&mut self, t: usize) -> Box<[T]> {
        self.tiles[t].take().unwrap_or_else(|| vec![self.fill; TILE * TILE].into_boxed_slice())
    }

    /// Takes tile `t` out if it was ever written; the tile reads as fill afterwards.
    pub fn take_tile_if_written(&mut self, t: usize) -> Option<Box<[T]>> {
        self.tiles[t].take()
    }

    /// Memory held by the tiles, bytes.
    pub fn allocated_bytes(&self) -> usize {
        self.tiles.iter().flatten().count() * TILE * TILE * std::mem::size_of::<T>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiles_appear_on_write_and_rows_read_back() {
        let mut t = Tiled::new(150, 70, 0u16);
        assert_eq!(t.allocated_bytes(), 0);
        *t.get_mut(69 * 150 + 149) = 7;
        *t.get_mut(5) = 3;
        assert_eq!(t.get(69 * 150 + 149), 7);
        assert_eq!(t.get(6), 0);
        assert_eq!(t.allocated_bytes(), 2 * TILE * TILE * 2);
        let mut row = Vec::new();
        t.row_into(69, &mut row);
        assert_eq!(row.len(), 150);
        assert_eq!((row[149], row[148], row[0]), (7, 0, 0));
        let mut seen = Vec::new();
        t.for_each_set(|i, v| seen.push((i, v)));
        seen.sort();
        assert_eq!(seen, vec![(5, 3), (69 * 150 + 149, 7)]);
    }
}
