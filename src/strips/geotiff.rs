//! A small streaming GeoTIFF writer: classic little-endian TIFF, uncompressed, pixel-interleaved
//! strips, with the GeoTIFF tags of the outputs contract (ModelPixelScale, ModelTiepoint at the
//! outer corner, a GeoKey directory with RasterPixelIsArea and the projected EPSG code, and
//! GDAL_NODATA).
//!
//! The header and directory come first and the pixel data follow, so data are written as they
//! are produced: rows in order for a stripped file (an IGM never sits whole in memory), or
//! square tiles in any order for a tiled one (a strip's tiles as the lines pass them; the tile
//! offsets are patched in at the end). The file is written under a temporary name and renamed
//! into place by [`GeoTiffWriter::finish`]. (The `tiff` crate's
//! encoder borrows itself while a strip is open, which does not fit a push pipeline; the crate
//! is used to read rasters back.) Must not: leave a partial file under the final name, or
//! write more than 4 GiB (classic TIFF).

use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use super::StripsError;
use crate::export::atomic::temp_path;

/// What a raster holds: `width` × `height` pixels of `bands` samples of type `ty`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RasterShape {
    pub width: u32,
    pub height: u32,
    pub bands: u16,
    pub ty: SampleType,
}

impl RasterShape {
    pub fn new(width: u32, height: u32, bands: u16, ty: SampleType) -> Self {
        RasterShape { width, height, bands, ty }
    }
}

/// The sample type of a band.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleType {
    U16,
    I32,
    F64,
}

impl SampleType {
    fn bytes(self) -> u32 {
        match self {
            SampleType::U16 => 2,
            SampleType::I32 => 4,
            SampleType::F64 => 8,
        }
    }
    fn format(self) -> u16 {
        match self {
            SampleType::U16 => 1,
            SampleType::I32 => 2,
            SampleType::F64 => 3,
        }
    }
}

/// A sample value the writer accepts.
pub trait Sample: Copy {
    const TYPE: SampleType;
    /// Appends the little-endian bytes of `samples` to `out`.
    fn put_all(samples: &[Self], out: &mut Vec<u8>);
}

/// [`Sample::put_all`] for a type of `N` bytes: one resize, then fixed-size copies the
/// compiler can vectorize.
fn put_le<T: Copy, const N: usize>(samples: &[T], out: &mut Vec<u8>, bytes: impl Fn(T) -> [u8; N]) {
    let start = out.len();
    out.resize(start + N * samples.len(), 0);
    for (chunk, &v) in out[start..].chunks_exact_mut(N).zip(samples) {
        chunk.copy_from_slice(&bytes(v));
    }
}

impl Sample for u16 {
    const TYPE: SampleType = SampleType::U16;
    fn put_all(samples: &[Self], out: &mut Vec<u8>) {
        put_le(samples, out, u16::to_le_bytes);
    }
}
impl Sample for i32 {
    const TYPE: SampleType = SampleType::I32;
    fn put_all(samples: &[Self], out: &mut Vec<u8>) {
        put_le(samples, out, i32::to_le_bytes);
    }
}
impl Sample for f64 {
    const TYPE: SampleType = SampleType::F64;
    fn put_all(samples: &[Self], out: &mut Vec<u8>) {
        put_le(samples, out, f64::to_le_bytes);
    }
}

/// Where a raster sits: the outer (top-left) corner and the pixel size in a projected CRS.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeoRef {
    pub epsg: u32,
    pub left_m: f64,
    pub top_m: f64,
    pub pixel_m: f64,
}

/// A GeoTIFF being written row by row, or tile by tile.
pub struct GeoTiffWriter {
    path: PathBuf,
    tmp: PathBuf,
    out: Option<BufWriter<File>>,
    row_bytes: u64,
    rows_left: u64,
    ty: SampleType,
    buf: Vec<u8>,
    tiles: Option<TileLayout>,
}

/// Where the tiles of a tiled file went.
struct TileLayout {
    size: u32,
    /// File offset of each tile's data, 0 until written.
    offsets: Vec<u32>,
    /// File offset of the TileOffsets array, patched by `finish`.
    offsets_at: u64,
    tile_bytes: u64,
    /// Where the next tile goes.
    end: u64,
}

/// How the pixel data are laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Layout {
    Strips,
    Tiles(u32),
}

const ROWS_PER_STRIP: u32 = 16;

struct Ifd {
    entries: Vec<(u16, u16, u32, Vec<u8>)>,
}

impl Ifd {
    fn short(&mut self, tag: u16, v: &[u16]) {
        self.entries.push((tag, 3, v.len() as u32, v.iter().flat_map(|x| x.to_le_bytes()).collect()));
    }
    fn long(&mut self, tag: u16, v: &[u32]) {
        self.entries.push((tag, 4, v.len() as u32, v.iter().flat_map(|x| x.to_le_bytes()).collect()));
    }
    fn double(&mut self, tag: u16, v: &[f64]) {
        self.entries.push((tag, 12, v.len() as u32, v.iter().flat_map(|x| x.to_le_bytes()).collect()));
    }
    fn ascii(&mut self, tag: u16, s: &str) {
        let mut b = s.as_bytes().to_vec();
        b.push(0);
        self.entries.push((tag, 2, b.len() as u32, b));
    }
}

/// The layout of a file: its shape, how its data are cut, and the sizes that follow.
struct Plan {
    shape: RasterShape,
    layout: Layout,
    row_bytes: u64,
    /// Width and height padded to whole tiles (the image size for strips).
    padded: (u32, u32),
    /// Strips of a stripped file.
    strips: u32,
}

impl Plan {
    /// The layout of `shape` cut as `layout`, if it fits a classic TIFF.
    fn of(path: &Path, shape: RasterShape, layout: Layout) -> Result<Self, StripsError> {
        let RasterShape { width, height, bands, ty } = shape;
        let row_bytes = u64::from(width) * u64::from(bands) * u64::from(ty.bytes());
        let (padded_w, padded_h) = match layout {
            Layout::Strips => (width, height),
            Layout::Tiles(t) => (width.div_ceil(t.max(1)) * t, height.div_ceil(t.max(1)) * t),
        };
        let total = u64::from(padded_w) * u64::from(padded_h) * u64::from(bands) * u64::from(ty.bytes());
        let bad_tile = matches!(layout, Layout::Tiles(t) if t == 0 || t % 16 != 0);
        if total + (1 << 20) > u64::from(u32::MAX) || width == 0 || height == 0 || bands == 0 || bad_tile {
            return Err(StripsError::Raster {
                path: path.to_path_buf(),
                detail: format!("{width} × {height} × {bands} samples do not fit a classic TIFF (or are empty)"),
            });
        }
        Ok(Plan { shape, layout, row_bytes, padded: (padded_w, padded_h), strips: height.div_ceil(ROWS_PER_STRIP) })
    }

    /// The offsets tag of the layout and how many pieces (strips or tiles) it has.
    fn pieces(&self) -> (u16, u32) {
        match self.layout {
            Layout::Strips => (273, self.strips),
            Layout::Tiles(t) => (324, (self.padded.0 / t) * (self.padded.1 / t)),
        }
    }

    /// The directory of the image's layout and sample format (the georeferencing is added by
    /// the caller); the offsets are zero, patched by [`Self::header`] or at the end.
    fn directory(&self) -> Ifd {
        let RasterShape { width, height, bands, ty } = self.shape;
        let mut ifd = Ifd { entries: Vec::new() };
        ifd.long(256, &[width]);
        ifd.long(257, &[height]);
        ifd.short(258, &vec![(ty.bytes() * 8) as u16; bands as usize]);
        ifd.short(259, &[1]);
        ifd.short(262, &[1]);
        ifd.short(277, &[bands]);
        let (_, pieces) = self.pieces();
        match self.layout {
            Layout::Strips => {
                ifd.long(273, &vec![0; pieces as usize]); // patched by `header`
                ifd.long(278, &[ROWS_PER_STRIP]);
                let counts: Vec<u32> = (0..pieces)
                    .map(|s| ((height - s * ROWS_PER_STRIP).min(ROWS_PER_STRIP) as u64 * self.row_bytes) as u32)
                    .collect();
                ifd.long(279, &counts);
            }
            Layout::Tiles(t) => {
                ifd.long(322, &[t]);
                ifd.long(323, &[t]);
                ifd.long(324, &vec![0; pieces as usize]); // patched by `finish`
                ifd.long(325, &vec![t * t * u32::from(bands) * ty.bytes(); pieces as usize]);
            }
        }
        ifd.short(284, &[1]);
        if bands > 1 {
            ifd.short(338, &vec![0; bands as usize - 1]);
        }
        ifd.short(339, &vec![ty.format(); bands as usize]);
        ifd
    }

    /// The bytes before the pixel data (header, IFD, out-of-line values, padding to 8 bytes),
    /// the strip offsets patched in; for a tiled file, where its tiles go.
    fn header(&self, mut ifd: Ifd) -> (Vec<u8>, Option<TileLayout>) {
        let RasterShape { bands, ty, .. } = self.shape;
        let (offsets_tag, pieces) = self.pieces();
        let n = ifd.entries.len() as u32;
        let ifd_end = 8 + 2 + 12 * n + 4;
        let mut extra = Vec::new();
        let mut offsets = Vec::new();
        for e in &ifd.entries {
            if e.3.len() > 4 {
                if extra.len() % 2 == 1 {
                    extra.push(0);
                }
                offsets.push(Some(ifd_end + extra.len() as u32));
                extra.extend_from_slice(&e.3);
            } else {
                offsets.push(None);
            }
        }
        let data_start = (ifd_end + extra.len() as u32).div_ceil(8) * 8;
        // Patch the strip offsets now that the data start is known (tiles: at the end).
        let pos = ifd.entries.iter().position(|e| e.0 == offsets_tag).unwrap_or(0);
        if self.layout == Layout::Strips {
            let strip_offsets: Vec<u8> = (0..self.strips)
                .flat_map(|s| (data_start + s * ROWS_PER_STRIP * self.row_bytes as u32).to_le_bytes())
                .collect();
            if let Some(off) = offsets[pos] {
                let at = (off - ifd_end) as usize;
                extra[at..at + strip_offsets.len()].copy_from_slice(&strip_offsets);
            } else {
                ifd.entries[pos].3 = strip_offsets;
            }
        }
        let tiles = match self.layout {
            Layout::Strips => None,
            Layout::Tiles(t) => Some(TileLayout {
                size: t,
                offsets: vec![0; pieces as usize],
                // Out of line, or (one tile) inline in the entry's value field.
                offsets_at: u64::from(offsets[pos].unwrap_or(8 + 2 + 12 * pos as u32 + 8)),
                tile_bytes: u64::from(t) * u64::from(t) * u64::from(bands) * u64::from(ty.bytes()),
                end: u64::from(data_start),
            }),
        };
        let mut head = Vec::with_capacity(data_start as usize);
        head.extend_from_slice(b"II*\0");
        head.extend_from_slice(&8u32.to_le_bytes());
        head.extend_from_slice(&(n as u16).to_le_bytes());
        for (e, off) in ifd.entries.iter().zip(&offsets) {
            head.extend_from_slice(&e.0.to_le_bytes());
            head.extend_from_slice(&e.1.to_le_bytes());
            head.extend_from_slice(&e.2.to_le_bytes());
            match off {
                Some(o) => head.extend_from_slice(&o.to_le_bytes()),
                None => {
                    let mut v = e.3.clone();
                    v.resize(4, 0);
                    head.extend_from_slice(&v);
                }
            }
        }
        head.extend_from_slice(&0u32.to_le_bytes());
        head.extend_from_slice(&extra);
        head.resize(data_start as usize, 0);
        (head, tiles)
    }
}

impl GeoTiffWriter {
    /// Starts `path` (written as a temporary file until [`finish`](Self::finish)) holding
    /// `shape`, georeferenced by `geo` when given.
    pub fn create(
        path: &Path,
        shape: RasterShape,
        geo: Option<&GeoRef>,
        nodata: Option<&str>,
    ) -> Result<Self, StripsError> {
        Self::start(path, shape, geo, None, nodata, Layout::Strips)
    }

    /// Starts a stripped `path` that names its projected CRS (GeoKeys with the EPSG code) but
    /// has no grid of its own (no tiepoint or pixel scale): an IGM, whose sample values are
    /// coordinates in that CRS.
    pub fn create_with_crs(path: &Path, shape: RasterShape, epsg: u32) -> Result<Self, StripsError> {
        Self::start(path, shape, None, Some(epsg), None, Layout::Strips)
    }

    /// Starts a tiled `path` of `tile` × `tile` pixel tiles (a multiple of 16), written in any
    /// order with [`write_tile`](Self::write_tile); tile t covers columns (t mod tiles_across)·tile
    /// and rows (t div tiles_across)·tile, tiles_across = ⌈width / tile⌉.
    pub fn create_tiled(
        path: &Path,
        shape: RasterShape,
        geo: Option<&GeoRef>,
        nodata: Option<&str>,
        tile: u32,
    ) -> Result<Self, StripsError> {
        Self::start(path, shape, geo, None, nodata, Layout::Tiles(tile))
    }

    /// The file's header and directory: georeferenced on `geo`'s grid, or (no grid) naming
    /// only the CRS `crs_epsg` in its GeoKeys, or neither.
    fn start(
        path: &Path,
        shape: RasterShape,
        geo: Option<&GeoRef>,
        crs_epsg: Option<u32>,
        nodata: Option<&str>,
        layout: Layout,
    ) -> Result<Self, StripsError> {
        let io = |e: std::io::Error| StripsError::Io { path: path.to_path_buf(), source: e };
        let plan = Plan::of(path, shape, layout)?;
        let mut ifd = plan.directory();
        if let Some(g) = geo {
            ifd.double(33550, &[g.pixel_m, g.pixel_m, 0.0]);
            ifd.double(33922, &[0.0, 0.0, 0.0, g.left_m, g.top_m, 0.0]);
        }
        if let Some(epsg) = geo.map(|g| g.epsg).or(crs_epsg) {
            let epsg = u16::try_from(epsg).map_err(|_| StripsError::Raster {
                path: path.to_path_buf(),
                detail: format!("EPSG {epsg} does not fit a GeoKey"),
            })?;
            // GTModelType projected, GTRasterType PixelIsArea, ProjectedCSType, linear unit metre.
            ifd.short(34735, &[1, 1, 0, 4, 1024, 0, 1, 1, 1025, 0, 1, 1, 3072, 0, 1, epsg, 3076, 0, 1, 9001]);
        }
        if let Some(nd) = nodata {
            ifd.ascii(42113, nd);
        }
        ifd.entries.sort_by_key(|e| e.0);
        let (head, tiles) = plan.header(ifd);
        let tmp = temp_path(path);
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let mut out = BufWriter::with_capacity(1 << 20, File::create(&tmp).map_err(io)?);
        out.write_all(&head).map_err(io)?;
        Ok(GeoTiffWriter {
            path: path.to_path_buf(),
            tmp,
            out: Some(out),
            row_bytes: plan.row_bytes,
            rows_left: if tiles.is_some() { 0 } else { u64::from(shape.height) },
            ty: shape.ty,
            buf: Vec::new(),
            tiles,
        })
    }

    /// Writes tile `index` (`tile` × `tile` pixel-interleaved samples, rows beyond the image
    /// padding) of a tiled file; each tile exactly once.
    pub fn write_tile<T: Sample>(&mut self, index: usize, samples: &[T]) -> Result<(), StripsError> {
        if T::TYPE != self.ty {
            return Err(StripsError::Raster { path: self.path.clone(), detail: "a tile of the wrong type".into() });
        }
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        T::put_all(samples, &mut buf);
        let written = self.write_tile_bytes(index, &buf);
        self.buf = buf;
        written
    }

    /// [`Self::write_tile`] from the tile's little-endian bytes.
    pub fn write_tile_bytes(&mut self, index: usize, bytes: &[u8]) -> Result<(), StripsError> {
        let path = self.path.clone();
        let bad = |detail: &str| StripsError::Raster { path: path.clone(), detail: detail.into() };
        let layout = self.tiles.as_mut().ok_or_else(|| bad("not a tiled file"))?;
        if bytes.len() as u64 != layout.tile_bytes {
            return Err(bad("a tile of the wrong size"));
        }
        match layout.offsets.get(index) {
            Some(0) => {}
            Some(_) => return Err(bad(&format!("tile {index} written twice"))),
            None => return Err(bad(&format!("tile {index} is outside the image"))),
        }
        layout.offsets[index] = layout.end as u32;
        layout.end += bytes.len() as u64;
        let out = self.out.as_mut().ok_or_else(|| bad("writer finished"))?;
        out.write_all(bytes).map_err(|e| StripsError::Io { path: path.clone(), source: e })
    }

    /// Appends whole rows (pixel-interleaved samples).
    pub fn write_rows<T: Sample>(&mut self, samples: &[T]) -> Result<(), StripsError> {
        let bytes = samples.len() as u64 * u64::from(self.ty.bytes());
        if T::TYPE != self.ty || !bytes.is_multiple_of(self.row_bytes) || bytes / self.row_bytes > self.rows_left {
            return Err(StripsError::Raster {
                path: self.path.clone(),
                detail: "rows of the wrong type or length, or more rows than the image holds".into(),
            });
        }
        self.buf.clear();
        T::put_all(samples, &mut self.buf);
        let path = self.path.clone();
        let out = self
            .out
            .as_mut()
            .ok_or_else(|| StripsError::Raster { path: path.clone(), detail: "writer finished".into() })?;
        out.write_all(&self.buf).map_err(|e| StripsError::Io { path, source: e })?;
        self.rows_left -= bytes / self.row_bytes;
        Ok(())
    }

    /// Checks that every row was written, flushes and renames the file into place.
    pub fn finish(mut self) -> Result<(), StripsError> {
        let io = |p: &Path, e: std::io::Error| StripsError::Io { path: p.to_path_buf(), source: e };
        if self.rows_left != 0 {
            return Err(StripsError::Raster {
                path: self.path.clone(),
                detail: format!("{} rows missing", self.rows_left),
            });
        }
        if let Some(t) = &self.tiles {
            if let Some(k) = t.offsets.iter().position(|&o| o == 0) {
                return Err(StripsError::Raster {
                    path: self.path.clone(),
                    detail: format!("tile {k} of {} (size {}) never written", t.offsets.len(), t.size),
                });
            }
        }
        if let Some(out) = self.out.take() {
            let mut file = out.into_inner().map_err(|e| io(&self.path, e.into_error()))?;
            if let Some(t) = &self.tiles {
                let bytes: Vec<u8> = t.offsets.iter().flat_map(|o| o.to_le_bytes()).collect();
                file.seek(SeekFrom::Start(t.offsets_at)).map_err(|e| io(&self.path, e))?;
                file.write_all(&bytes).map_err(|e| io(&self.path, e))?;
            }
            file.sync_all().map_err(|e| io(&self.path, e))?;
        }
        std::fs::rename(&self.tmp, &self.path).map_err(|e| io(&self.path, e))
    }
}

impl Drop for GeoTiffWriter {
    fn drop(&mut self) {
        if self.out.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Writes a whole single- or multi-band raster at once (the tests' reference writer).
#[cfg(test)]
pub fn write_raster<T: Sample>(
    path: &Path,
    width: u32,
    height: u32,
    bands: u16,
    samples: &[T],
    geo: Option<&GeoRef>,
    nodata: Option<&str>,
) -> Result<(), StripsError> {
    let mut w = GeoTiffWriter::create(path, RasterShape::new(width, height, bands, T::TYPE), geo, nodata)?;
    w.write_rows(samples)?;
    w.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_back_with_the_tiff_crate() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.tif");
        let geo = GeoRef { epsg: 32613, left_m: 382000.0, top_m: 3630000.0, pixel_m: 1.0 };
        let data: Vec<u16> = (0..(7 * 40)).map(|i| i as u16).collect();
        write_raster(&p, 7, 40, 1, &data, Some(&geo), Some("0")).unwrap();
        let mut dec = tiff::decoder::Decoder::new(std::fs::File::open(&p).unwrap()).unwrap();
        assert_eq!(dec.dimensions().unwrap(), (7, 40));
        let tie = dec.get_tag(tiff::tags::Tag::Unknown(33922)).unwrap().into_f64_vec().unwrap();
        assert_eq!(tie[3], 382000.0);
        match dec.read_image().unwrap() {
            tiff::decoder::DecodingResult::U16(v) => assert_eq!(v, data),
            _ => panic!("type"),
        }
        // Tiled, tiles written out of order: the same image.
        let pt = dir.path().join("t.tif");
        let (w, h, t) = (40usize, 70usize, 16usize);
        let image: Vec<u16> = (0..w * h).map(|i| (i % 65521) as u16 + 1).collect();
        let mut wr = GeoTiffWriter::create_tiled(
            &pt,
            RasterShape::new(w as u32, h as u32, 1, SampleType::U16),
            Some(&geo),
            Some("0"),
            16,
        )
        .unwrap();
        let (tx, ty) = (w.div_ceil(t), h.div_ceil(t));
        for k in (0..tx * ty).rev() {
            let (c0, r0) = ((k % tx) * t, (k / tx) * t);
            let tile: Vec<u16> = (0..t * t)
                .map(|o| {
                    let (r, c) = (r0 + o / t, c0 + o % t);
                    if r < h && c < w {
                        image[r * w + c]
                    } else {
                        0
                    }
                })
                .collect();
            wr.write_tile(k, &tile).unwrap();
        }
        assert!(wr.write_tile(0, &vec![0u16; t * t]).is_err(), "a tile twice");
        wr.finish().unwrap();
        let mut dec = tiff::decoder::Decoder::new(std::fs::File::open(&pt).unwrap()).unwrap();
        match dec.read_image().unwrap() {
            tiff::decoder::DecodingResult::U16(v) => assert_eq!(v, image),
            _ => panic!("type"),
        }
        let one = dir.path().join("one.tif");
        let mut wr =
            GeoTiffWriter::create_tiled(&one, RasterShape::new(5, 3, 1, SampleType::U16), None, None, 16).unwrap();
        wr.write_tile(0, &(1..=256u16).collect::<Vec<_>>()).unwrap();
        wr.finish().unwrap();
        let mut dec = tiff::decoder::Decoder::new(std::fs::File::open(&one).unwrap()).unwrap();
        match dec.read_image().unwrap() {
            tiff::decoder::DecodingResult::U16(v) => {
                assert_eq!(v, [1, 2, 3, 4, 5, 17, 18, 19, 20, 21, 33, 34, 35, 36, 37])
            }
            _ => panic!("type"),
        }
        let missing = GeoTiffWriter::create_tiled(
            &dir.path().join("m.tif"),
            RasterShape::new(40, 70, 1, SampleType::U16),
            None,
            None,
            16,
        )
        .unwrap();
        assert!(missing.finish().is_err(), "tiles never written");
        let p3 = dir.path().join("b.tif");
        let d3: Vec<f64> = (0..(5 * 3 * 3)).map(|i| i as f64 * 0.5).collect();
        write_raster(&p3, 5, 3, 3, &d3, None, None).unwrap();
        let mut dec = tiff::decoder::Decoder::new(std::fs::File::open(&p3).unwrap()).unwrap();
        match dec.read_image().unwrap() {
            tiff::decoder::DecodingResult::F64(v) => assert_eq!(v, d3),
            _ => panic!("type"),
        }
    }
}
