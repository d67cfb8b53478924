//! The outputs of a tape besides the strips: mosaic.tif (streamed row by row from the tiled
//! mosaic), mosaic.vrt, coverage.geojson and retro.csv, each written atomically; the VRT of a
//! row's raw lines with geolocation arrays for tools that resample themselves; and the
//! retroreflector figures of the run's summary.
//! Must not: compute what they hold (the strips, coverage and sightings come made), or write a
//! file in place.

use std::path::{Path, PathBuf};

use super::files::Mosaic;
use super::geotiff::{GeoTiffWriter, RasterShape, Sample};
use super::grid::Grid;
use super::tiled::Tiled;
use super::StripsError;
use crate::export::atomic::write_atomic;
use crate::georef::retro::{retro_csv, Sighting};

/// Writes mosaic.tif and mosaic.vrt (when the mosaic is among the outputs), coverage.geojson and
/// retro.csv into `out`.
pub fn write_outputs(
    out: &Path,
    mosaic: Option<&Mosaic>,
    coverage_geojson: &str,
    sightings: &[Sighting],
) -> Result<(), StripsError> {
    if let Some(mosaic) = mosaic {
        write_tiled(&out.join("mosaic.tif"), &mosaic.grid, &[&mosaic.dn], "0")?;
        write_vrt(&out.join("mosaic.vrt"), &mosaic.grid)?;
    }
    write_file(&out.join("coverage.geojson"), coverage_geojson)?;
    write_file(&out.join("retro.csv"), &retro_csv(sightings))
}

fn write_file(path: &Path, text: &str) -> Result<(), StripsError> {
    write_atomic(path, text.as_bytes()).map_err(|e| StripsError::Io { path: path.to_path_buf(), source: e })
}

/// The horizontal RMS distance of the sightings from the survey, m, and the RMS of their range
/// residuals normalized by their σ (`None` without a sighting).
pub fn retro_figures(sightings: &[Sighting]) -> (Option<f64>, Option<f64>) {
    let rms = (!sightings.is_empty()).then(|| {
        (sightings.iter().map(|s| s.residual_e_m.powi(2) + s.residual_n_m.powi(2)).sum::<f64>()
            / sightings.len() as f64)
            .sqrt()
    });
    let nrms = (!sightings.is_empty()).then(|| {
        (sightings.iter().map(|s| ((s.range_m - s.survey_range_m) / s.sigma_range_m.max(1e-9)).powi(2)).sum::<f64>()
            / sightings.len() as f64)
            .sqrt()
    });
    (rms, nrms)
}

/// A GeoTIFF on `grid` from tiled bands (pixel-interleaved), streamed row by row.
fn write_tiled<T: Sample + PartialEq>(
    path: &Path,
    grid: &Grid,
    bands: &[&Tiled<T>],
    nodata: &str,
) -> Result<(), StripsError> {
    let shape = RasterShape::new(grid.cols as u32, grid.rows as u32, bands.len() as u16, T::TYPE);
    let mut w = GeoTiffWriter::create(path, shape, Some(&grid.georef()), Some(nodata))?;
    let (mut one, mut row) = (Vec::new(), Vec::with_capacity(grid.cols * bands.len()));
    let mut per_band: Vec<Vec<T>> = vec![Vec::new(); bands.len()];
    for r in 0..grid.rows {
        if let [b] = bands {
            b.row_into(r, &mut one);
            w.write_rows(&one)?;
            continue;
        }
        for (b, buf) in bands.iter().zip(per_band.iter_mut()) {
            b.row_into(r, buf);
        }
        row.clear();
        for c in 0..grid.cols {
            row.extend(per_band.iter().map(|b| b[c]));
        }
        w.write_rows(&row)?;
    }
    w.finish()
}

/// A GDAL VRT over a row's raw lines (`raw`: `lines` × `width` little-endian uint16 DN) with
/// geolocation arrays pointing at the easting and northing bands of its IGM (sample centres,
/// PIXEL_CENTER), for tools that resample the raw lines themselves (`gdalwarp -geoloc`).
pub fn geolocation_vrt(raw: &Path, width: usize, lines: usize, igm: &Path, epsg: u32) -> String {
    format!(
        r#"<VRTDataset rasterXSize="{width}" rasterYSize="{lines}">
  <Metadata domain="GEOLOCATION">
    <MDI key="SRS">EPSG:{epsg}</MDI>
    <MDI key="X_DATASET">{igm}</MDI><MDI key="X_BAND">1</MDI>
    <MDI key="Y_DATASET">{igm}</MDI><MDI key="Y_BAND">2</MDI>
    <MDI key="PIXEL_OFFSET">0</MDI><MDI key="LINE_OFFSET">0</MDI>
    <MDI key="PIXEL_STEP">1</MDI><MDI key="LINE_STEP">1</MDI>
    <MDI key="GEOREFERENCING_CONVENTION">PIXEL_CENTER</MDI>
  </Metadata>
  <VRTRasterBand dataType="UInt16" band="1" subClass="VRTRawRasterBand">
    <SourceFilename relativetoVRT="0">{raw}</SourceFilename>
    <ImageOffset>0</ImageOffset><PixelOffset>2</PixelOffset><LineOffset>{lo}</LineOffset>
    <ByteOrder>LSB</ByteOrder>
  </VRTRasterBand>
</VRTDataset>
"#,
        igm = igm.display(),
        raw = raw.display(),
        lo = 2 * width
    )
}

/// mosaic.vrt: a GDAL VRT over mosaic.tif on the shared grid (the overlap rule, nadir-most
/// wins, is already applied in mosaic.tif; a VRT cannot express it).
fn write_vrt(path: &Path, grid: &Grid) -> Result<(), StripsError> {
    let text = format!(
        r#"<VRTDataset rasterXSize="{c}" rasterYSize="{r}">
  <SRS dataAxisToSRSAxisMapping="1,2">EPSG:{epsg}</SRS>
  <GeoTransform>{l:.6}, {p:.6}, 0.0, {t:.6}, 0.0, {np:.6}</GeoTransform>
  <Metadata><MDI key="AREA_OR_POINT">Area</MDI></Metadata>
  <VRTRasterBand dataType="UInt16" band="1">
    <NoDataValue>0</NoDataValue>
    <SimpleSource>
      <SourceFilename relativeToVRT="1">mosaic.tif</SourceFilename>
      <SourceBand>1</SourceBand>
      <SrcRect xOff="0" yOff="0" xSize="{c}" ySize="{r}"/>
      <DstRect xOff="0" yOff="0" xSize="{c}" ySize="{r}"/>
    </SimpleSource>
  </VRTRasterBand>
</VRTDataset>
"#,
        c = grid.cols,
        r = grid.rows,
        epsg = grid.epsg,
        l = grid.left_m,
        p = grid.pixel_m,
        t = grid.top_m,
        np = -grid.pixel_m
    );
    write_atomic(path, text.as_bytes()).map_err(|e| StripsError::Io { path: PathBuf::from(path), source: e })
}
