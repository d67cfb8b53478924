//! Georeferencing speed against GDAL, side by side:
//! `cargo run --release --example georef_vs_gdalwarp [-- ROW_KM]` (needs `gdalwarp` on PATH).
//!
//! Issue 7's figure: dovetail's georeferencing and rasterizing of one flight row (ray casting
//! every sample onto the terrain, IGM, GLT, strip, mosaic, retroreflectors) against
//! `gdalwarp -geoloc -r near` resampling the same row's raw lines onto the same grid from the
//! IGM dovetail wrote (which leaves out all the ray casting); target: dovetail ≥ 10× faster.
//! One row of `ROW_KM` km (default 10) at 70 m/s, 256 pixels at 70 lines/s, 500 ft AGL,
//! simulated first (not timed), georeferenced with its true trajectory.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use dovetail::georef::{FlatTerrain, TrajectoryTable};
use dovetail::sim::{simulate, Scenario};
use dovetail::strips::run::geolocation_vrt;
use dovetail::strips::{georeference_tape, GeorefOptions};
use dovetail::tape::{Body, ReadOptions, Stream, Tape};

fn plan(row_m: f64) -> String {
    format!(
        "name = \"georef benchmark row\"\n[patch]\ncentre_lat_deg = 32.80\ncentre_lon_deg = -106.25\n\
         terrain_height_m = 1175.0\nalong_m = {row_m}\nacross_m = 280.0\nrow_heading_deg = 90.0\n\
         [scanner]\naltitude_agl_m = 152.4\neffective_row_width_m = 280.0\noverlap_m = 12.0\n\
         [flight]\nground_speed_mps = 70.0\nturn_time_s = 180.0\ntransit_time_h = 0.0\n\
         [waypoints]\nspacing_m = 1000.0\n"
    )
}

const SCENARIO: &str = "plan = \"plan.toml\"\n[flight]\nrows = 1\ntransit_in_s = 5.0\ntransit_out_s = 5.0\n\
                        [scanner]\npixels = 256\nline_rate_hz = 70.0\n";

/// The raw DN of lines `first..end` as one little-endian uint16 file; returns the width.
fn write_raw(tape: &Path, first: usize, end: usize, out: &Path) -> anyhow::Result<usize> {
    let t = Tape::open(tape, &ReadOptions { required: vec![Stream::ScannerLine], ..ReadOptions::default() })?;
    let (mut bytes, mut width, mut k) = (Vec::new(), 0, 0);
    for m in t.messages()? {
        let Body::ScannerLine(line) = m.body else { continue };
        if (first..end).contains(&k) {
            width = line.pixels.len();
            bytes.extend(line.pixels.iter().flat_map(|d| d.to_le_bytes()));
        }
        k += 1;
    }
    std::fs::write(out, bytes)?;
    Ok(width)
}

fn main() -> anyhow::Result<()> {
    let row_km: f64 = std::env::args().nth(1).map(|a| a.parse()).transpose()?.unwrap_or(10.0);
    let dir = tempfile::tempdir()?;
    let d = dir.path();
    std::fs::write(d.join("plan.toml"), plan(row_km * 1000.0))?;
    std::fs::write(d.join("row.toml"), SCENARIO)?;
    let sim = d.join("sim");
    simulate(&Scenario::load(&d.join("row.toml"))?, 1, &sim)?;
    let tape = sim.join("tape.mcap");
    let poses = TrajectoryTable::read(&sim.join("truth.parquet"))?;
    let height_m = Tape::open(&tape, &ReadOptions::default())?.mission_config()?.terrain_height_m;
    let out = d.join("out");
    let started = Instant::now();
    let s = georeference_tape(&tape, &poses, &FlatTerrain { height_m }, &[], &out, &GeorefOptions::default())?;
    let ours_s = started.elapsed().as_secs_f64();
    let row = &s.rows[0];
    let lines = row.row.end_line - row.row.first_line;
    let raw = d.join("row.raw");
    let width = write_raw(&tape, row.row.first_line, row.row.end_line, &raw)?;
    let igm = out.join("strips/row_01.igm.tif");
    let vrt = geolocation_vrt(&raw, width, lines, &igm, s.epsg);
    let vrt_path = d.join("row.vrt");
    std::fs::write(&vrt_path, vrt)?;
    let (left, top, cols, rows) = (row.grid_left_m, row.grid_top_m, row.cols as f64, row.rows as f64);
    let started = Instant::now();
    let o = Command::new("gdalwarp")
        .args(["-q", "-geoloc", "-t_srs", &format!("EPSG:{}", s.epsg), "-r", "near", "-dstnodata", "0", "-te"])
        .args([left, top - rows, left + cols, top].map(|v| v.to_string()))
        .args(["-ts", &cols.to_string(), &rows.to_string()])
        .arg(&vrt_path)
        .arg(d.join("warped.tif"))
        .output()?;
    let gdal_s = started.elapsed().as_secs_f64();
    anyhow::ensure!(o.status.success(), "gdalwarp: {}", String::from_utf8_lossy(&o.stderr));
    println!(
        "georef, one {row_km} km row ({lines} lines × {width} samples, {} × {} cells): dovetail {ours_s:.2} s \
         (rays, IGM, GLT, strip, mosaic; {} threads), gdalwarp -geoloc -r near {gdal_s:.2} s (resampling only): \
         {:.1}× (target ≥ 10×)",
        row.cols,
        row.rows,
        rayon::current_num_threads(),
        gdal_s / ours_s
    );
    Ok(())
}
