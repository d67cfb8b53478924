//! Georeferencing closed loop on the committed simulated tape (sample-data/sim, seed 1: two
//! 2 km rows at 500 ft, 256 pixels, 9 surveyed retroreflectors) with its true trajectory:
//! strips, GLT, IGM and mosaic open in GDAL with the expected CRS, transform and nodata; a
//! smooth flight leaves no hole; retroreflector sightings land on their survey. And on a
//! four-row tape simulated here (seed 3, post-processed DGPS, smoothed by `dovetail process`):
//! the issue's retroreflector and alignment targets. A one-row flight with a foldover manoeuvre
//! leaves counted nodata holes; every sample GeoTIFF opens in rasterio with its grid and nodata.

use std::process::Command;

use crate::support;

fn georef_sample(out: &std::path::Path) -> serde_json::Value {
    let sim = support::repo_file("sample-data/sim");
    let o = support::run(&[
        "georef",
        sim.join("tape.mcap").to_str().unwrap(),
        "--trajectory",
        sim.join("truth.parquet").to_str().unwrap(),
        "--survey",
        sim.join("retro.csv").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "stderr: {}", String::from_utf8_lossy(&o.stderr));
    support::json_stdout(&o)
}

#[test]
fn sample_tape_strips_open_in_gdal_with_grid_and_nodata() {
    let dir = tempfile::tempdir().unwrap();
    let s = georef_sample(dir.path());
    assert_eq!(s["epsg"], 32613);
    let rows = s["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for r in rows {
        // A smooth flight: no hole inside the footprint, no ray missing the ground.
        assert_eq!(r["hole_cells"], 0, "{r}");
        assert_eq!(r["missed_samples"], 0, "{r}");
        assert!(r["defined_cells"].as_u64().unwrap() > 500_000, "{r}");
    }
    let Some(gdalinfo) = support::external_tool("gdalinfo") else { return };
    let strips = dir.path().join("strips");
    let mut files = vec![(dir.path().join("mosaic.tif"), Some("0")), (dir.path().join("mosaic.vrt"), Some("0"))];
    for n in ["row_01", "row_02"] {
        files.push((strips.join(format!("{n}.tif")), Some("0")));
        files.push((strips.join(format!("{n}.glt.tif")), Some("-1")));
        files.push((strips.join(format!("{n}.igm.tif")), None));
    }
    for (f, nodata) in files {
        let o = Command::new(&gdalinfo).arg("-checksum").arg("-json").arg(&f).output().unwrap();
        assert!(o.status.success(), "{}: {}", f.display(), String::from_utf8_lossy(&o.stderr));
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let bands = j["bands"].as_array().unwrap();
        assert!(bands.iter().all(|b| b["checksum"].is_number()), "{}", f.display());
        let Some(nd) = nodata else {
            assert_eq!(bands.len(), 3, "IGM has E, N, h");
            continue;
        };
        let wkt = j["coordinateSystem"]["wkt"].as_str().unwrap_or("");
        assert!(wkt.contains("ID[\"EPSG\",32613]]") || wkt.ends_with("ID[\"EPSG\",32613]]"), "{}: {wkt}", f.display());
        let gt: Vec<f64> = j["geoTransform"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        assert_eq!((gt[1], gt[2], gt[4], gt[5]), (1.0, 0.0, 0.0, -1.0), "{}", f.display());
        assert_eq!(gt[0].fract(), 0.0, "origin a multiple of the pixel size");
        assert_eq!(gt[3].fract(), 0.0);
        assert_eq!(j["metadata"][""]["AREA_OR_POINT"], "Area", "{}", f.display());
        for b in bands {
            assert_eq!(b["noDataValue"].as_f64().unwrap(), nd.parse::<f64>().unwrap(), "{}", f.display());
        }
    }
}

#[test]
fn retroreflectors_land_on_the_survey_with_consistent_sigma() {
    let dir = tempfile::tempdir().unwrap();
    let s = georef_sample(dir.path());
    let n = s["retro_count"].as_u64().unwrap();
    let rms = s["retro_rms_horizontal_m"].as_f64().unwrap();
    let nrms = s["retro_normalized_range_rms"].as_f64().unwrap();
    eprintln!("retro: {n} sightings, horizontal RMS {rms:.3} m, normalized range RMS {nrms:.2}");
    assert!(n >= 4, "{s}");
    // Measured on this sample with the disc fit: 0.043 m and 0.51 (4 whole-disc sightings; the
    // chord-end circle fit gave 0.110 m and 0.44).
    assert!(rms <= 0.10, "horizontal RMS {rms}");
    assert!((0.4..=2.0).contains(&nrms), "normalized RMS {nrms}");
    let csv = std::fs::read_to_string(dir.path().join("retro.csv")).unwrap();
    assert!(csv.starts_with(
        "id,row,time_s,line,sample,depression_deg,range_m,sigma_range_m,east_m,north_m,residual_e_m,residual_n_m\n"
    ));
    assert_eq!(csv.lines().count() as u64, n + 1);
}

#[test]
fn utm_matches_gdaltransform() {
    let Some(gt) = support::external_tool("gdaltransform") else { return };
    let utm = dovetail::geo::Utm::from_epsg(32613).unwrap();
    let pts: Vec<(f64, f64)> = (0..25).map(|k| (31.0 + (k % 5) as f64 * 0.9, -110.5 + (k / 5) as f64 * 2.6)).collect();
    let input: String = pts.iter().map(|(lat, lon)| format!("{lon} {lat}\n")).collect();
    let mut child = Command::new(gt)
        .args(["-s_srs", "EPSG:4326", "-t_srs", "EPSG:32613"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    child.stdin.take().unwrap().write_all(input.as_bytes()).unwrap();
    let out = String::from_utf8(child.wait_with_output().unwrap().stdout).unwrap();
    for ((lat, lon), line) in pts.iter().zip(out.lines()) {
        let v: Vec<f64> = line.split_whitespace().map(|x| x.parse().unwrap()).collect();
        let (e, n) = utm.forward(*lat, *lon);
        assert!((e - v[0]).abs() < 1e-5 && (n - v[1]).abs() < 1e-5, "{lat} {lon}: {e} {n} vs {v:?}");
    }
}

/// The four-row tape: simulated (seed 3), smoothed, georeferenced once for every test below.
struct FourRows {
    _dir: tempfile::TempDir,
    sim: std::path::PathBuf,
    out: std::path::PathBuf,
    summary: serde_json::Value,
}

/// Simulates the sample plan widened to four 3 km rows with 2-minute turns (retroreflectors
/// every 1 km on the five row borders, 20, the inner ones seen from both neighbouring rows) into
/// `dir/sim`, the scenario's own lines `extra` added.
fn simulate_four_rows(dir: &std::path::Path, extra: &str, seed: u64) -> std::path::PathBuf {
    let plan = std::fs::read_to_string(support::repo_file("pipelines/plan-sample-2rows.toml"))
        .unwrap()
        .replace("along_m = 2000.0", "along_m = 3000.0")
        .replace("across_m = 560.0", "across_m = 1120.0")
        .replace("turn_time_s = 180.0", "turn_time_s = 120.0");
    std::fs::write(dir.join("plan.toml"), plan).unwrap();
    let scenario = dir.join("scenario.toml");
    let text = format!("plan = \"plan.toml\"\n{extra}[flight]\ntransit_in_s = 20.0\ntransit_out_s = 10.0\n");
    std::fs::write(&scenario, text).unwrap();
    let sim = dir.join("sim");
    let seed = seed.to_string();
    let o = support::run(&["simulate", scenario.to_str().unwrap(), "--seed", &seed, "--out", sim.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    sim
}

/// `dovetail georef` of a simulated tape with a trajectory and the survey into `out`, options
/// `more` added; its summary.
fn georef_tape(
    sim: &std::path::Path,
    trajectory: &std::path::Path,
    out: &std::path::Path,
    more: &[&str],
) -> serde_json::Value {
    let (tape, survey) = (sim.join("tape.mcap"), sim.join("retro.csv"));
    let mut args = vec!["georef", tape.to_str().unwrap(), "--trajectory", trajectory.to_str().unwrap()];
    args.extend(["--survey", survey.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    args.extend(more);
    let o = support::run(&args);
    assert_eq!(o.status.code(), Some(0), "stderr: {}", String::from_utf8_lossy(&o.stderr));
    support::json_stdout(&o)
}

fn four_rows() -> &'static FourRows {
    static FIXTURE: std::sync::OnceLock<FourRows> = std::sync::OnceLock::new();
    FIXTURE.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let sim = simulate_four_rows(dir.path(), "name = \"Four 3 km rows\"\n", 3);
        let smoothed = dir.path().join("smoothed");
        let o =
            support::run(&["process", sim.join("tape.mcap").to_str().unwrap(), "--out", smoothed.to_str().unwrap()]);
        assert!(o.status.code().is_some_and(|c| c == 0 || c == 3), "{}", String::from_utf8_lossy(&o.stderr));
        let out = dir.path().join("georef");
        let summary = georef_tape(&sim, &smoothed.join("trajectory.parquet"), &out, &[]);
        FourRows { _dir: dir, sim, out, summary }
    })
}

#[test]
fn smoothed_four_rows_retroreflectors_meet_the_issue_targets_against_the_true_range() {
    use dovetail::geo::Utm;
    use dovetail::georef::{FlatTerrain, LineGeoreferencer, PoseSource, ScannerGeometry, TrajectoryTable};
    let f = four_rows();
    let s = &f.summary;
    let n = s["retro_count"].as_u64().unwrap();
    let rms = s["retro_rms_horizontal_m"].as_f64().unwrap();
    // The honest range check: the reported range against the TRUE slant range (scanner origin
    // from truth.parquet at the sighting's stamp to the surveyed point), normalized by σ_R.
    let tape = dovetail::tape::Tape::open(&f.sim.join("tape.mcap"), &Default::default()).unwrap();
    let scanner = ScannerGeometry::new(tape.scanner_config().unwrap());
    let truth = TrajectoryTable::read(&f.sim.join("truth.parquet")).unwrap();
    let terrain = FlatTerrain { height_m: tape.mission_config().unwrap().terrain_height_m };
    let g = LineGeoreferencer { scanner: &scanner, terrain: &terrain, utm: Utm::from_epsg(32613).unwrap() };
    let survey = dovetail::georef::retro::read_survey(&f.sim.join("retro.csv")).unwrap();
    let csv = std::fs::read_to_string(f.out.join("retro.csv")).unwrap();
    let mut z2 = Vec::new();
    for line in csv.lines().skip(1) {
        let v: Vec<&str> = line.split(',').collect();
        let id: i64 = v[0].parse().unwrap();
        let (t, sample, range, sigma): (f64, f64, f64, f64) =
            (v[2].parse().unwrap(), v[4].parse().unwrap(), v[6].parse().unwrap(), v[7].parse().unwrap());
        let origin = g.ray(&truth.pose_at(t).unwrap(), sample).origin_ecef_m;
        let p = survey.iter().find(|p| p.id == id).unwrap().position.to_ecef();
        let true_range = (nalgebra::Vector3::new(p.x_m, p.y_m, p.z_m) - origin).norm();
        z2.push(((range - true_range) / sigma).powi(2));
    }
    let nrms_true = (z2.iter().sum::<f64>() / z2.len() as f64).sqrt();
    eprintln!(
        "four rows, smoothed: {n} sightings, horizontal RMS {rms:.3} m, normalized range RMS {nrms_true:.2} \
         (against the survey from the smoothed origin: {:.2})",
        s["retro_normalized_range_rms"].as_f64().unwrap()
    );
    // Measured (seed 3): 22 sightings, 0.085 m, normalized RMS against the true range 0.93.
    assert!(n >= 15, "{s}");
    assert!(rms <= 0.10, "horizontal RMS {rms}");
    assert!((0.5..=2.0).contains(&nrms_true), "normalized range RMS {nrms_true}");
}

#[test]
fn smoothed_four_rows_align_to_a_quarter_pixel_at_the_tie_points() {
    let a = &four_rows().summary["alignment"];
    let before = a["tie_rms_before_px"].as_f64().unwrap();
    let after = a["tie_rms_after_px"].as_f64().unwrap();
    let max_after = a["tie_max_after_px"].as_f64().unwrap();
    let ties = a["ties"].as_array().unwrap();
    eprintln!(
        "tie points: {} ; misregistration RMS before {before:.3} px, after {after:.3} px (max {max_after:.3})",
        ties.len()
    );
    // Measured (seed 3): 6 ties, 0.077 px before, 0.047 px after (max 0.077).
    assert!(ties.len() >= 5, "{a}");
    assert!(max_after <= 0.25 && after <= before, "{a}");
    assert_eq!(a["corrections"].as_array().unwrap().len(), 4);
}

#[test]
fn smoothed_four_rows_coverage_reports_overlaps_and_gaps_and_opens_in_ogr() {
    let f = four_rows();
    let c = f.summary["coverage"].as_array().unwrap();
    // Four rows side by side: three adjacent pairs, each overlapping on average (the plan's
    // 280 m row spacing under a ≈304 m swath); the gusts' track wander may open gaps.
    assert_eq!(c.len(), 3, "{c:?}");
    for p in c {
        let (min, mean, max) = (
            p["min_width_m"].as_f64().unwrap(),
            p["mean_width_m"].as_f64().unwrap(),
            p["max_width_m"].as_f64().unwrap(),
        );
        eprintln!(
            "rows {}: overlap width {min:.1} / {mean:.1} / {max:.1} m, gap {:.0} m²",
            p["rows"], p["gap_area_m2"]
        );
        assert!(min <= mean && mean <= max && mean > 5.0 && mean < 50.0, "{p}");
        assert!(p["length_m"].as_f64().unwrap() > 2900.0, "{p}");
        assert_eq!(p["gap_area_m2"].as_f64().unwrap() > 0.0, min < 0.0, "{p}");
    }
    let text = std::fs::read_to_string(f.out.join("coverage.geojson")).unwrap();
    let j: serde_json::Value = serde_json::from_str(&text).unwrap();
    let features = j["features"].as_array().unwrap();
    let kind = |k: &str| features.iter().filter(|x| x["properties"]["kind"] == k).count();
    assert_eq!(kind("footprint"), 4);
    assert!(kind("overlap") >= 3);
    let Some(ogrinfo) = support::external_tool("ogrinfo") else { return };
    let o = Command::new(ogrinfo).args(["-ro", "-al", "-so"]).arg(f.out.join("coverage.geojson")).output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains(&format!("Feature Count: {}", features.len())), "{stdout}");
    assert!(stdout.contains("WGS 84"), "{stdout}");
}

/// The raw DN of one row's lines as a little-endian uint16 file (lines × pixels).
fn write_raw_row(tape: &std::path::Path, first: usize, end: usize, path: &std::path::Path) -> usize {
    use dovetail::tape::{Body, ReadOptions, Stream, Tape};
    let t = Tape::open(tape, &ReadOptions { required: vec![Stream::ScannerLine], ..ReadOptions::default() }).unwrap();
    let mut bytes = Vec::new();
    let mut width = 0;
    let mut k = 0;
    for m in t.messages().unwrap() {
        let Body::ScannerLine(line) = m.body else { continue };
        if (first..end).contains(&k) {
            width = line.pixels.len();
            bytes.extend(line.pixels.iter().flat_map(|d| d.to_le_bytes()));
        }
        k += 1;
    }
    std::fs::write(path, bytes).unwrap();
    width
}

fn read_envi_u16(path: &std::path::Path) -> Vec<u16> {
    std::fs::read(path).unwrap().chunks_exact(2).map(|b| u16::from_le_bytes([b[0], b[1]])).collect()
}

#[test]
fn gdalwarp_geoloc_on_the_igm_agrees_with_the_strip_at_99_percent() {
    let (Some(gdalwarp), Some(translate)) =
        (support::external_tool("gdalwarp"), support::external_tool("gdal_translate"))
    else {
        return;
    };
    let f = four_rows();
    let row = &f.summary["rows"][0];
    let (first, end) =
        (row["row"]["first_line"].as_u64().unwrap() as usize, row["row"]["end_line"].as_u64().unwrap() as usize);
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("row_01.raw");
    let width = write_raw_row(&f.sim.join("tape.mcap"), first, end, &raw);
    let lines = end - first;
    // The raw lines with GDAL geolocation arrays pointing at the IGM's easting and northing
    // bands (sample centres: PIXEL_CENTER).
    let igm = f.out.join("strips/row_01.igm.tif");
    let vrt = dovetail::strips::outputs::geolocation_vrt(&raw, width, lines, &igm, 32613);
    let vrt_path = dir.path().join("row_01.geoloc.vrt");
    std::fs::write(&vrt_path, vrt).unwrap();
    let (left, top) = (row["grid_left_m"].as_f64().unwrap(), row["grid_top_m"].as_f64().unwrap());
    let (cols, rows) = (row["cols"].as_u64().unwrap() as f64, row["rows"].as_u64().unwrap() as f64);
    let warped = dir.path().join("warped.envi");
    let o = Command::new(gdalwarp)
        .args(["-q", "-geoloc", "-t_srs", "EPSG:32613", "-r", "near", "-dstnodata", "0", "-of", "ENVI", "-te"])
        .args([left, top - rows, left + cols, top].map(|v| v.to_string()))
        .args(["-ts", &cols.to_string(), &rows.to_string()])
        .arg(&vrt_path)
        .arg(&warped)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ours = dir.path().join("ours.envi");
    let o = Command::new(translate)
        .args(["-q", "-of", "ENVI"])
        .arg(f.out.join("strips/row_01.tif"))
        .arg(&ours)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (a, b) = (read_envi_u16(&warped), read_envi_u16(&ours));
    assert_eq!(a.len(), b.len());
    let both: Vec<(u16, u16)> = a.iter().zip(&b).filter(|(x, y)| **x != 0 && **y != 0).map(|(x, y)| (*x, *y)).collect();
    let equal = both.iter().filter(|(x, y)| x == y).count() as f64 / both.len() as f64;
    eprintln!("gdalwarp -geoloc vs strip: {} cells both define, {:.6} equal", both.len(), equal);
    assert!(both.len() as f64 > 0.8 * b.iter().filter(|v| **v != 0).count() as f64);
    assert!(equal >= 0.99, "{equal}");
}

#[test]
fn sample_tape_geotiffs_open_in_rasterio_with_epsg_transform_and_nodata() {
    let dir = tempfile::tempdir().unwrap();
    let s = georef_sample(dir.path());
    let Some(py) = support::python() else { return };
    let code = r#"
import json, sys, warnings
import rasterio
warnings.simplefilter("ignore")
out = {}
for f in sys.argv[1:]:
    with rasterio.open(f) as d:
        r = {"epsg": d.crs.to_epsg() if d.crs else None, "count": d.count, "dtypes": list(d.dtypes),
             "nodata": list(d.nodatavals), "transform": list(d.transform)[:6], "width": d.width,
             "height": d.height}
        if f.endswith(".igm.tif"):
            r["range"] = [[float(b.min()), float(b.max())] for b in d.read()]
        out[f] = r
print(json.dumps(out))
"#;
    let strips = dir.path().join("strips");
    let mut files: Vec<(std::path::PathBuf, &str, Option<usize>)> =
        vec![(dir.path().join("mosaic.tif"), "mosaic", None), (dir.path().join("mosaic.vrt"), "mosaic", None)];
    for k in 0..2 {
        for kind in ["strip", "glt", "igm"] {
            let suffix = if kind == "strip" { String::new() } else { format!(".{kind}") };
            files.push((strips.join(format!("row_{:02}{suffix}.tif", k + 1)), kind, Some(k)));
        }
    }
    let args: Vec<&str> = files.iter().map(|(f, _, _)| f.to_str().unwrap()).collect();
    let j: serde_json::Value = serde_json::from_str(&support::run_python(&py, code, &args)).unwrap();
    for (f, kind, row) in &files {
        let d = &j[f.to_str().unwrap()];
        let name = f.display();
        let dtypes: Vec<&str> = d["dtypes"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
        let nodata: Vec<Option<f64>> = d["nodata"].as_array().unwrap().iter().map(|v| v.as_f64()).collect();
        let t: Vec<f64> = d["transform"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        if *kind == "igm" {
            // Raw geometry (outputs.md): lines × pixels, float64 E, N, h; no grid of its own, its
            // coordinates on the strip's EPSG:32613 grid, which its GeoKeys name.
            assert_eq!(d["epsg"], 32613, "{name}");
            assert_eq!(t, [1.0, 0.0, 0.0, 0.0, 1.0, 0.0], "{name}: no grid");
            let r = &s["rows"][row.unwrap()];
            let lines = r["row"]["end_line"].as_u64().unwrap() - r["row"]["first_line"].as_u64().unwrap();
            assert_eq!(
                (d["count"].as_u64(), d["width"].as_u64(), d["height"].as_u64()),
                (Some(3), Some(256), Some(lines))
            );
            assert_eq!(dtypes, ["float64"; 3], "{name}");
            let range = &d["range"];
            let (left, top) = (r["grid_left_m"].as_f64().unwrap(), r["grid_top_m"].as_f64().unwrap());
            let (right, bottom) = (left + r["cols"].as_f64().unwrap(), top - r["rows"].as_f64().unwrap());
            assert!(range[0][0].as_f64().unwrap() >= left && range[0][1].as_f64().unwrap() <= right, "{name}: {d}");
            assert!(range[1][0].as_f64().unwrap() >= bottom && range[1][1].as_f64().unwrap() <= top, "{name}: {d}");
            continue;
        }
        assert_eq!(d["epsg"], 32613, "{name}");
        // North-up, 1 m pixels, origin a multiple of the pixel size.
        assert_eq!((t[0], t[1], t[3], t[4]), (1.0, 0.0, 0.0, -1.0), "{name}: {t:?}");
        assert_eq!((t[2].fract(), t[5].fract()), (0.0, 0.0), "{name}: {t:?}");
        if let Some(k) = row {
            let r = &s["rows"][*k];
            assert_eq!((t[2], t[5]), (r["grid_left_m"].as_f64().unwrap(), r["grid_top_m"].as_f64().unwrap()), "{name}");
            assert_eq!((d["width"].as_u64(), d["height"].as_u64()), (r["cols"].as_u64(), r["rows"].as_u64()), "{name}");
        }
        let (count, dtype, nd) = if *kind == "glt" { (2, "int32", -1.0) } else { (1, "uint16", 0.0) };
        assert_eq!(d["count"].as_u64(), Some(count), "{name}");
        assert!(dtypes.iter().all(|t| *t == dtype), "{name}: {dtypes:?}");
        assert!(nodata.iter().all(|v| *v == Some(nd)), "{name}: {nodata:?}");
    }
}

/// Simulates one row of the sample plan (seed 5, 12 s of scanning) with `manoeuvres` and
/// georeferences it with its truth: (exit code, summary, strip DN, strip width).
fn one_row_flight(dir: &std::path::Path, manoeuvres: &str) -> (Option<i32>, serde_json::Value, Vec<u16>, usize) {
    std::fs::copy(support::repo_file("pipelines/plan-sample-2rows.toml"), dir.join("plan.toml")).unwrap();
    let scenario = dir.join("scenario.toml");
    std::fs::write(
        &scenario,
        format!(
            "plan = \"plan.toml\"\n[flight]\nrows = 1\ntransit_in_s = 2.0\ntransit_out_s = 0.0\nduration_s = 14.0\n\
             {manoeuvres}\n"
        ),
    )
    .unwrap();
    let sim = dir.join("sim");
    let o = support::run(&["simulate", scenario.to_str().unwrap(), "--seed", "5", "--out", sim.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = dir.join("georef");
    let o = support::run(&[
        "georef",
        sim.join("tape.mcap").to_str().unwrap(),
        "--trajectory",
        sim.join("truth.parquet").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let summary = support::json_stdout(&o);
    let mut dec = tiff::decoder::Decoder::new(std::fs::File::open(out.join("strips/row_01.tif")).unwrap()).unwrap();
    let (width, _) = dec.dimensions().unwrap();
    let tiff::decoder::DecodingResult::U16(dn) = dec.read_image().unwrap() else { panic!("strip is not uint16") };
    (o.status.code(), summary, dn, width as usize)
}

/// Nodata cells strictly between defined cells along each grid row (east, along track) of the
/// band of grid rows `rows`: holes inside the footprint, wherever the swath edges wander.
fn interior_zeros(dn: &[u16], width: usize, rows: std::ops::Range<usize>) -> Vec<(usize, usize)> {
    let mut holes = Vec::new();
    for r in rows {
        let line = &dn[r * width..(r + 1) * width];
        let (Some(first), Some(last)) = (line.iter().position(|v| *v != 0), line.iter().rposition(|v| *v != 0)) else {
            continue;
        };
        holes.extend((first..last).filter(|c| line[*c] == 0).map(|c| (r, c)));
    }
    holes
}

#[test]
fn a_foldover_manoeuvre_leaves_counted_nodata_holes_a_smooth_flight_none() {
    let (smooth_dir, fold_dir) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let (code0, s0, dn0, w0) = one_row_flight(smooth_dir.path(), "");
    // 6 s into the row: a 1.5 s roll-pitch-yaw manoeuvre (peak rates ≈ 0.4, 0.24, 0.32 rad/s).
    let (code1, s1, dn1, w1) = one_row_flight(
        fold_dir.path(),
        "manoeuvres = [{ t_s = 8.0, duration_s = 1.5, roll_deg = 10.0, pitch_deg = 6.0, yaw_deg = 8.0 }]",
    );
    let (r0, r1) = (&s0["rows"][0], &s1["rows"][0]);
    let (holes0, holes1) = (r0["hole_cells"].as_u64().unwrap(), r1["hole_cells"].as_u64().unwrap());
    assert_eq!((code0, holes0), (Some(0), 0), "{r0}");
    assert_eq!(code1, Some(3), "holes are data loss: {r1}");
    assert!(holes1 > 0, "{r1}");
    // Inside the footprint = between defined cells along track, in a band ±60 m about the
    // smooth flight's swath centre (the swath is ≈ 304 m wide; the roll moves it by ≈ 27 m).
    let defined_rows = |dn: &[u16], w: usize| -> (usize, usize) {
        let rows: Vec<usize> = (0..dn.len() / w).filter(|r| dn[r * w..(r + 1) * w].iter().any(|v| *v != 0)).collect();
        (rows[0], rows[rows.len() - 1])
    };
    let (a, b) = defined_rows(&dn0, w0);
    let centre_north_m = r0["grid_top_m"].as_f64().unwrap() - 0.5 * (a + b + 1) as f64;
    let band = |r: &serde_json::Value| {
        let c = (r["grid_top_m"].as_f64().unwrap() - centre_north_m) as usize;
        c - 60..c + 60
    };
    let zeros0 = interior_zeros(&dn0, w0, band(r0));
    let zeros1 = interior_zeros(&dn1, w1, band(r1));
    let cols: Vec<usize> = zeros1.iter().map(|z| z.1).collect();
    let (c_min, c_max) = (cols.iter().min().copied().unwrap_or(0), cols.iter().max().copied().unwrap_or(0));
    eprintln!(
        "foldover: hole_cells {holes1} (smooth {holes0}); nodata inside the footprint in the central 120 m: \
         {} cells over columns {c_min}..{c_max} (smooth {}); defined cells {} vs {}",
        zeros1.len(),
        zeros0.len(),
        r1["defined_cells"],
        r0["defined_cells"]
    );
    assert!(zeros0.is_empty(), "smooth flight: {zeros0:?}");
    // The holes are really nodata in the file (not filled), and no more than were counted.
    assert!(!zeros1.is_empty() && zeros1.len() as u64 <= holes1, "{} vs {holes1}", zeros1.len());
    // They lie where the manoeuvre was flown (1.5 s ≈ 105 m along track), not along the strip.
    assert!(c_max - c_min < 250, "{c_min}..{c_max}");
}

/// The four-row plan of [`four_rows`] flown with a scanner mounted (2, −1, 3) mrad (roll,
/// pitch, yaw) off the boresight the tape records and stamping its lines 10 ms late (seed 5),
/// georeferenced with the true trajectory: the per-row offsets and rotations cannot take the
/// yaw's shear across the swath out, one global calibration can, and the evidence chooses it.
/// The IGM written with the calibration puts the retroreflectors on their survey, and a clean
/// tape (the [`four_rows`] fixture) keeps its per-row corrections.
#[test]
fn boresight_and_stamp_errors_are_calibrated_globally_when_the_evidence_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let errors = "[scanner]\nboresight_error_rad = [0.002, -0.001, 0.003]\nstamp_delay_s = 0.01\n";
    let sim = simulate_four_rows(dir.path(), errors, 5);
    let out = dir.path().join("georef");
    let s = georef_tape(&sim, &sim.join("truth.parquet"), &out, &[]);
    let (a, c) = (&s["alignment"], &s["calibration"]);
    let k = &c["calibration"];
    let f = |v: &serde_json::Value| v.as_f64().unwrap();
    // Pitch and delay both move points along track (h·δpitch + v·delay, 152.4 m, 70 m/s).
    let along_m = 152.4 * f(&k["pitch_rad"]) + 70.0 * f(&k["stamp_delay_s"]);
    eprintln!(
        "calibration: roll {:.3} mrad, pitch {:.3} mrad, yaw {:.3} mrad, delay {:.1} ms (along track {along_m:.3} m); \
         ties per row {:.3} → {:.3} px, global {:.3} px; BIC global {:.1}, rows {:.1}",
        1e3 * f(&k["roll_rad"]),
        1e3 * f(&k["pitch_rad"]),
        1e3 * f(&k["yaw_rad"]),
        1e3 * f(&k["stamp_delay_s"]),
        f(&a["tie_rms_before_px"]),
        f(&a["tie_rms_after_px"]),
        f(&c["tie_rms_after_px"]),
        f(&c["bic_global"]),
        f(&c["bic_rows"]),
    );
    // Measured: roll 1.969, pitch −1.273, yaw 2.998 mrad, delay 10.3 ms after 2 refinements
    // (along 0.529 m against 0.548 m true); ties per row 2.12 → 1.02 px; measured again with
    // the calibration 0.048 px RMS (max 0.062), anchors 0.054 m, 2 of 21 beyond the outlier
    // limit; BIC 27 vs 250.
    assert_eq!(c["chosen"], true, "{c}");
    assert!((f(&k["roll_rad"]) - 0.002).abs() < 2e-4 && (f(&k["yaw_rad"]) - 0.003).abs() < 2e-4, "{c}");
    assert!((along_m - (152.4 * -0.001 + 70.0 * 0.01)).abs() < 0.1, "{c}");
    let again = &c["remeasured"];
    assert!(f(&again["tie_max_px"]) <= 0.25 && f(&a["tie_rms_after_px"]) > 0.5, "{s}");
    assert!(f(&again["anchor_rms_m"]) <= 0.10 && again["rejected"].as_u64().unwrap() <= 3, "{again}");
    // The IGM of each sighting's row, interpolated at its image coordinate, against the survey.
    let csv = std::fs::read_to_string(out.join("retro.csv")).unwrap();
    let mut d2 = Vec::new();
    for line in csv.lines().skip(1) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        let (row, l, smp) = (v[1] as usize, v[3], v[4]);
        let survey = (v[8] - v[10], v[9] - v[11]);
        let r = s["rows"].as_array().unwrap().iter().find(|r| r["row"]["number"] == row).unwrap();
        let first = r["row"]["first_line"].as_u64().unwrap() as f64;
        let igm = out.join(format!("strips/row_{row:02}.igm.tif"));
        let mut dec = tiff::decoder::Decoder::new(std::fs::File::open(&igm).unwrap()).unwrap();
        let (w, _) = dec.dimensions().unwrap();
        let tiff::decoder::DecodingResult::F64(p) = dec.read_image().unwrap() else { panic!("IGM not f64") };
        let at = |li: usize, si: usize, b: usize| p[(li * w as usize + si) * 3 + b];
        let (y, x) = (l - first, smp - 0.5);
        let (l0, s0) = (y.floor() as usize, x.floor() as usize);
        let (ty, tx) = (y - l0 as f64, x - s0 as f64);
        let bilinear = |b: usize| {
            (at(l0, s0, b) * (1.0 - tx) + at(l0, s0 + 1, b) * tx) * (1.0 - ty)
                + (at(l0 + 1, s0, b) * (1.0 - tx) + at(l0 + 1, s0 + 1, b) * tx) * ty
        };
        d2.push((bilinear(0) - survey.0).powi(2) + (bilinear(1) - survey.1).powi(2));
    }
    let rms = (d2.iter().sum::<f64>() / d2.len() as f64).sqrt();
    let before = f(&s["retro_rms_horizontal_m"]);
    eprintln!("IGM at the {} sightings against the survey: RMS {rms:.3} m (sightings before: {before:.3} m)", d2.len());
    // Measured: 0.141 m over all 18, edge discs included (the same check on the clean four-row
    // tape with its true trajectory: 0.072 m); the uncalibrated sightings 0.93 m.
    assert!(d2.len() >= 10 && rms <= 0.2 && before > 0.5, "IGM RMS {rms} m over {} sightings", d2.len());
    let clean = &four_rows().summary["calibration"];
    assert_eq!(clean["chosen"], false, "{clean}");
    // `--model rows` keeps the per-row corrections whatever the evidence.
    let rows = georef_tape(&sim, &sim.join("truth.parquet"), &dir.path().join("rows"), &["--model", "rows"]);
    assert!(rows["calibration"].is_null() && rows["alignment"]["tie_rms_after_px"] == a["tie_rms_after_px"], "{rows}");
    // Image correlation in the overlaps (each row's tiles against the rows before it) sees the
    // same: the calibrated strips dovetail, the per-row corrected ones are off by about a pixel.
    let medians = |s: &serde_json::Value| -> Vec<f64> {
        s["rows"].as_array().unwrap()[1..]
            .iter()
            .map(|r| {
                r["overlap_correlation"]["median_dx_px"]
                    .as_f64()
                    .unwrap()
                    .hypot(f(&r["overlap_correlation"]["median_dy_px"]))
            })
            .collect()
    };
    let (calibrated, per_row, smoothed_clean) = (medians(&s), medians(&rows), medians(&four_rows().summary));
    eprintln!("overlap correlation, median shift per row: calibrated {calibrated:.3?} px, per row {per_row:.3?} px, clean {smoothed_clean:.3?} px");
    // Measured: calibrated [0.017, 0.025, 0.041], per row [1.093, 0.706, 0.826], clean
    // (smoothed) [0.004, 0.092, 0.052] px.
    assert!(calibrated.iter().chain(&smoothed_clean).all(|m| *m < 0.15), "{calibrated:?} {smoothed_clean:?}");
    assert!(per_row.iter().all(|m| *m > 0.5), "{per_row:?}");
}
