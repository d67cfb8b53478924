//! Georeferencing speed against GDAL, side by side:
//! `cargo run --release --example georef_vs_gdalwarp [-- ROW_KM]` (needs `gdalwarp` on PATH).
//!
//! Issue 7's figure: dovetail's georeferencing and rasterizing of one flight row against
//! `gdalwarp -geoloc -r near` resampling the same row's raw lines onto the same grid from the
//! IGM dovetail wrote; target: dovetail ≥ 10× faster. Both start from what each needs in hand
//! (dovetail: the decoded lines and the trajectory; gdalwarp: the raw lines and the IGM on
//! disk) and end with the strip GeoTIFF written; each runs seven times, the two taking turns, and the best time counts; dovetail's side includes the ray casting of
//! every sample, which gdalwarp's leaves out (it reads the IGM). The two strips are compared
//! (at least 99 % of the cells both define must be equal), and dovetail's strip must be
//! byte-identical to the one of the whole `georeference_tape` run, whose time (tape read
//! twice, retroreflectors, IGM, GLT, mosaic, coverage) is printed too.
//! One row of `ROW_KM` km (default 10) at 70 m/s, 256 pixels at 70 lines/s, 500 ft AGL,
//! simulated first (not timed), georeferenced with its true trajectory.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use dovetail::geo::Utm;
use dovetail::georef::{FlatTerrain, LineGeoreferencer, ScannerGeometry, TrajectoryTable};
use dovetail::sim::{simulate, Scenario};
use dovetail::strips::align::RowCorrection;
use dovetail::strips::outputs::geolocation_vrt;
use dovetail::strips::writer::{rasterize_row, RowRays};
use dovetail::strips::{georeference_tape, GeorefOptions, Grid};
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

/// Each side runs this many times and its best time counts (the least disturbed by other work).
const REPEATS: usize = 7;

const SCENARIO: &str = "plan = \"plan.toml\"\n[flight]\nrows = 1\ntransit_in_s = 5.0\ntransit_out_s = 5.0\n\
                        [scanner]\npixels = 256\nline_rate_hz = 70.0\n";

/// The stamps (UTC s) and DN of lines `first..end` of a tape.
fn read_lines(tape: &Path, first: usize, end: usize) -> anyhow::Result<(Vec<f64>, Vec<Vec<u16>>)> {
    let t = Tape::open(tape, &ReadOptions { required: vec![Stream::ScannerLine], ..ReadOptions::default() })?;
    let (mut stamps, mut dn) = (Vec::new(), Vec::new());
    for (k, m) in t.messages()?.filter(|m| matches!(m.body, Body::ScannerLine(_))).enumerate() {
        let Body::ScannerLine(line) = m.body else { continue };
        if (first..end).contains(&k) {
            stamps.push(m.stamp.as_secs_f64());
            dn.push(line.pixels);
        }
    }
    Ok((stamps, dn))
}

/// CPU time (user + system) of this process and of its waited-for children so far, s.
fn cpu_s() -> (f64, f64) {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // After the command name `(…)` the fields start at 3 (state): utime, stime, cutime, cstime
    // are fields 14–17, i.e. f[10..14] of the numbers that follow the state letter.
    let after = stat.rsplit_once(')').map_or("", |(_, rest)| rest);
    let f: Vec<f64> = after.split_whitespace().filter_map(|x| x.parse().ok()).collect();
    let tick = |i: usize| f.get(i).copied().unwrap_or(0.0) / 100.0;
    (tick(10) + tick(11), tick(12) + tick(13))
}

/// The samples of a single-band uint16 GeoTIFF.
fn read_u16(path: &Path) -> anyhow::Result<Vec<u16>> {
    let mut dec = tiff::decoder::Decoder::new(std::io::BufReader::new(std::fs::File::open(path)?))?;
    match dec.read_image()? {
        tiff::decoder::DecodingResult::U16(v) => Ok(v),
        _ => anyhow::bail!("{}: not uint16", path.display()),
    }
}

fn main() -> anyhow::Result<()> {
    let row_km: f64 = std::env::args().nth(1).map(|a| a.parse()).transpose()?.unwrap_or(10.0);
    let dir = tempfile::tempdir()?;
    let d = dir.path();
    std::fs::write(d.join("plan.toml"), plan(row_km * 1000.0))?;
    std::fs::write(d.join("row.toml"), SCENARIO)?;
    let sim = d.join("sim");
    simulate(&Scenario::load(&d.join("row.toml"))?, 1, &sim)?;
    let tape_path = sim.join("tape.mcap");
    let poses = TrajectoryTable::read(&sim.join("truth.parquet"))?;
    let tape = Tape::open(&tape_path, &ReadOptions::default())?;
    let terrain = FlatTerrain { height_m: tape.mission_config()?.terrain_height_m };
    let scanner = ScannerGeometry::new(tape.scanner_config()?);
    let opts = GeorefOptions::default();

    // The whole run: its strip is the reference, its IGM gdalwarp's input.
    let out = d.join("out");
    let started = Instant::now();
    let s = georeference_tape(&tape_path, &poses, &terrain, &[], &out, &opts)?;
    let whole_s = started.elapsed().as_secs_f64();
    let row = &s.rows[0];
    let (first, end) = (row.row.first_line, row.row.end_line);
    let (stamps, dn) = read_lines(&tape_path, first, end)?;
    let (lines, width) = (dn.len(), scanner.pixels);
    let raw = d.join("row.raw");
    std::fs::write(&raw, dn.iter().flatten().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>())?;
    let window = Grid {
        epsg: s.epsg,
        pixel_m: s.pixel_m,
        left_m: row.grid_left_m,
        top_m: row.grid_top_m,
        cols: row.cols,
        rows: row.rows,
    };

    // dovetail: rays of every sample, inverse mapping, resampling, strip GeoTIFF.
    let georef = LineGeoreferencer { scanner: &scanner, terrain: &terrain, utm: Utm::from_epsg(s.epsg)? };
    let strip = d.join("strip.tif");
    let centre = (window.left_m + 0.5 * window.cols as f64, window.top_m - 0.5 * window.rows as f64);
    let correction = RowCorrection::identity(1, centre.0, centre.1);
    let igm = out.join("strips/row_01.igm.tif");
    let vrt_path = d.join("row.vrt");
    std::fs::write(&vrt_path, geolocation_vrt(&raw, width, lines, &igm, s.epsg))?;
    let (left, top, cols, rows) = (window.left_m, window.top_m, window.cols as f64, window.rows as f64);
    let warped = d.join("warped.tif");
    // The two sides take turns, so that both meet the same disturbances of a shared machine.
    let (mut ours_s, mut gdal_s, mut ours_cpu_s, mut gdal_cpu_s) = (f64::INFINITY, f64::INFINITY, 0.0, 0.0);
    let mut peak_bytes = 0;
    for _ in 0..REPEATS {
        // dovetail: rays of every sample, inverse mapping, resampling, strip GeoTIFF.
        let lines = dn.clone();
        let (cpu0, started) = (cpu_s(), Instant::now());
        (_, peak_bytes) = rasterize_row(
            &RowRays { georef: &georef, poses: &poses, correction: &correction },
            &stamps,
            lines,
            window,
            &opts,
            &strip,
        )?;
        ours_s = ours_s.min(started.elapsed().as_secs_f64());
        ours_cpu_s += (cpu_s().0 - cpu0.0) / REPEATS as f64;
        // gdalwarp: the raw lines and the IGM to the same grid.
        let _ = std::fs::remove_file(&warped);
        let (cpu0, started) = (cpu_s(), Instant::now());
        let o = Command::new("gdalwarp")
            .args(["-q", "-geoloc", "-t_srs", &format!("EPSG:{}", s.epsg), "-r", "near", "-dstnodata", "0", "-te"])
            .args([left, top - rows, left + cols, top].map(|v| v.to_string()))
            .args(["-ts", &cols.to_string(), &rows.to_string()])
            .arg(&vrt_path)
            .arg(&warped)
            .output()?;
        gdal_s = gdal_s.min(started.elapsed().as_secs_f64());
        gdal_cpu_s += (cpu_s().1 - cpu0.1) / REPEATS as f64;
        anyhow::ensure!(o.status.success(), "gdalwarp: {}", String::from_utf8_lossy(&o.stderr));
    }
    let ours = read_u16(&strip)?;
    anyhow::ensure!(ours == read_u16(&out.join("strips/row_01.tif"))?, "the row's strip differs from the whole run's");
    let theirs = read_u16(&warped)?;
    let both: Vec<(u16, u16)> =
        ours.iter().zip(&theirs).filter(|(a, b)| **a != 0 && **b != 0).map(|(a, b)| (*a, *b)).collect();
    let equal = both.iter().filter(|(a, b)| a == b).count() as f64 / both.len().max(1) as f64;
    println!(
        "one {row_km} km row ({lines} lines × {width} samples onto {} × {} cells, {} threads):\n  \
         dovetail georeference + rasterize {ours_s:.3} s (best of {REPEATS};  rays of every sample, inverse mapping, resampling, strip GeoTIFF; CPU {ours_cpu_s:.3} s per run)\n  \
         gdalwarp -geoloc -r near {gdal_s:.3} s (best of {REPEATS}; resampling from the IGM, GeoTIFF; CPU {gdal_cpu_s:.3} s per run)\n  \
         raster memory at most {:.1} MB (tiles under the recent lines: flat with the row's length)\n  \
         speed-up {:.1}× in wall time (target ≥ 10×), {:.1}× in CPU time; {:.2} % of the {} cells both define are equal (≥ 99 %)\n  \
         whole georeference_tape run {whole_s:.3} s (tape read twice, retroreflectors, IGM, GLT, strip, mosaic, coverage)",
        row.cols,
        row.rows,
        rayon::current_num_threads(),
        peak_bytes as f64 / 1e6,
        gdal_s / ours_s,
        gdal_cpu_s / ours_cpu_s,
        100.0 * equal,
        both.len()
    );
    anyhow::ensure!(equal >= 0.99, "only {:.2} % equal", 100.0 * equal);
    Ok(())
}
