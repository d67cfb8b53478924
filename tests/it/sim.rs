//! The flight simulator (issue 4, `dovetail simulate`): byte-reproducibility from the seed (and
//! independence of the thread count), the committed sample tape, the tape read back by
//! dovetail's reader with the contract's truth columns, retroreflectors imaged where the
//! survey says, INS errors consistent with the LASERNAV II model over a GNSS-free hour (the
//! linear model), the strapdown INS's tape recording the navigator and the mean of its IMU
//! samples, and malformed scenario files.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use dovetail::geo::{Geodetic, LocalFrame};
use dovetail::ins::state::{HEIGHT, LAT, LON};
use dovetail::sim::ins_error::{predicted_covariance, sample, InsErrorModel, Propagation};
use dovetail::sim::ins_source::{knots, nav_point};
use dovetail::sim::run::{duration_s, motion, OUTPUT_FILES};
use dovetail::sim::scanner::body_from_scanner;
use dovetail::sim::scenario::InsErrorsKey;
use dovetail::sim::strapdown::{StrapdownConfig, StrapdownIns};
use dovetail::sim::{simulate, Scenario};
use dovetail::tape::{Body, ReadOptions, Stream, Tape};
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

use crate::support;

const SAMPLE_SCENARIO: &str = "pipelines/sim-sample.toml";

fn sample_scenario() -> Scenario {
    Scenario::load(&support::repo_file(SAMPLE_SCENARIO)).expect("committed sample scenario")
}

fn files(dir: &Path) -> BTreeMap<&'static str, Vec<u8>> {
    OUTPUT_FILES.iter().map(|n| (*n, std::fs::read(dir.join(n)).unwrap_or_else(|e| panic!("{n}: {e}")))).collect()
}

#[test]
fn same_seed_gives_identical_bytes_whatever_the_threads_and_another_seed_differs() {
    let s = sample_scenario();
    let dir = tempfile::tempdir().unwrap();
    let (a, b, c) = (dir.path().join("a"), dir.path().join("b"), dir.path().join("c"));
    simulate(&s, 7, &a).unwrap();
    let one_thread = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    one_thread.install(|| simulate(&s, 7, &b)).unwrap();
    simulate(&s, 8, &c).unwrap();
    let (fa, fb, fc) = (files(&a), files(&b), files(&c));
    for name in OUTPUT_FILES {
        assert!(fa[name] == fb[name], "{name} differs between runs with the same seed");
    }
    for name in ["tape.mcap", "truth.parquet", "truth.csv"] {
        assert!(fa[name] != fc[name], "{name} does not depend on the seed");
    }
}

#[test]
fn the_committed_sample_regenerates_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sim");
    let o = support::run(&["simulate", SAMPLE_SCENARIO, "--seed", "1", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let committed = support::repo_file("sample-data/sim");
    let size: u64 = OUTPUT_FILES.iter().map(|n| std::fs::metadata(committed.join(n)).unwrap().len()).sum();
    assert!(size <= 10 << 20, "the sample is {size} bytes");
    for (name, bytes) in files(&out) {
        assert!(
            bytes == std::fs::read(committed.join(name)).unwrap(),
            "sample-data/sim/{name} is stale: regenerate it (README)"
        );
    }
}

struct Truth {
    time_s: Vec<f64>,
    rows: Vec<[f64; 9]>,
}

fn read_truth_csv(path: &Path) -> Truth {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header, dovetail::export::trajectory::COLUMNS);
    let (mut time_s, mut rows) = (Vec::new(), Vec::new());
    for l in lines {
        let v: Vec<f64> = l.split(',').take(10).map(|x| x.parse().unwrap()).collect();
        time_s.push(v[0]);
        rows.push([v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9]]);
    }
    Truth { time_s, rows }
}

fn read_sample(dir: &Path) -> (Tape, Vec<(Stream, i64, Body)>) {
    let opts = ReadOptions { log_problems: false, ..ReadOptions::default() };
    let tape = Tape::open(&dir.join("tape.mcap"), &opts).unwrap();
    let mut stream = tape.messages().unwrap();
    let msgs: Vec<_> = stream.by_ref().map(|m| (m.body.stream(), m.stamp.0, m.body)).collect();
    assert!(stream.problems().is_empty(), "{:?}", stream.problems());
    (tape, msgs)
}

#[test]
fn the_tape_reads_back_and_the_truth_has_the_contract_columns() {
    // The linear error model's INS, to compare /ins/fix − truth with its sample function.
    let mut s = sample_scenario();
    s.ins.errors = InsErrorsKey::Linear;
    let dir = tempfile::tempdir().unwrap();
    let report = simulate(&s, 3, dir.path()).unwrap();
    let (tape, msgs) = read_sample(dir.path());
    let count = |st: Stream| msgs.iter().filter(|m| m.0 == st).count() as u64;
    assert_eq!(count(Stream::Imu), report.ins_epochs);
    assert_eq!(count(Stream::InsFix), report.ins_epochs);
    assert_eq!(count(Stream::ScannerLine), report.scan_lines);
    assert_eq!(count(Stream::GnssFix), report.gnss_fixes + report.gnss_no_fix);
    assert!(report.gnss_no_fix == 15 && report.gnss_outliers == 1, "{report:?}");
    let sc = tape.scanner_config().unwrap();
    assert_eq!((sc.pixels, sc.saturation_dn), (256, 60_000));
    assert!(tape.gnss_config().is_ok() && tape.mission_config().is_ok());

    use polars::prelude::SerReader;
    let file = std::fs::File::open(dir.path().join("truth.parquet")).unwrap();
    let df = polars::prelude::ParquetReader::new(file).finish().unwrap();
    let names: Vec<String> = df.get_column_names().iter().map(|n| n.to_string()).collect();
    assert_eq!(names, dovetail::export::trajectory::COLUMNS);
    assert_eq!(df.height() as u64, report.ins_epochs);

    // /ins/fix − truth is exactly the error model's sample function (no conversion slips).
    let truth = read_truth_csv(&dir.path().join("truth.csv"));
    assert_eq!(truth.time_s.len() as u64, report.ins_epochs);
    let m = motion(&s, 3).unwrap();
    let model = InsErrorModel::new(&s);
    let points = knots(&m, &model, report.ins_epochs);
    let errors = sample(&model, &Propagation::new(&model, &points).unwrap(), &nav_point(&m.state(0.0)), 3).unwrap();
    let fixes: Vec<_> = msgs.iter().filter(|m| m.0 == Stream::InsFix).collect();
    for k in [0usize, 1000, 7000, fixes.len() - 1] {
        let Body::InsFix(f) = &fixes[k].2 else { unreachable!() };
        let x = errors.at_epoch(&model, k);
        let r = truth.rows[k];
        assert!((f.latitude - r[0] - x[LAT].to_degrees()).abs() < 1e-12);
        assert!((f.longitude - r[1] - x[LON].to_degrees()).abs() < 1e-12);
        assert!((f.altitude - r[2] - x[HEIGHT]).abs() < 1e-6);
    }
    // Rows are flown at the planned height and speed; the turn between them takes the plan's 180 s.
    let row0 = &m.path.segments[1];
    assert!(
        (row0.t1_s - row0.t0_s - 2000.0 / 70.0).abs() < 1e-9
            && (m.path.segments[2].t1_s - row0.t1_s - 180.0).abs() < 1e-9
    );
    for (t, r) in truth.time_s.iter().zip(&truth.rows) {
        let since = t - s.start.as_secs_f64();
        if since > row0.t0_s && since < row0.t1_s {
            assert!((r[2] - s.plan.altitude_m).abs() < 5.0, "height {}", r[2]);
            assert!((r[3].hypot(r[4]) - 70.0).abs() < 3.0, "speed {}", r[3].hypot(r[4]));
            assert!(r[6].abs() < 10.0 && r[7].abs() < 10.0, "roll {} pitch {}", r[6], r[7]);
        }
    }
}

/// FLU → ENU from the trajectory table's aerospace angles (FRD relative to NED).
fn enu_from_body(roll_deg: f64, pitch_deg: f64, heading_deg: f64) -> Matrix3<f64> {
    let (sr, cr) = roll_deg.to_radians().sin_cos();
    let (sp, cp) = pitch_deg.to_radians().sin_cos();
    let (sy, cy) = heading_deg.to_radians().sin_cos();
    let rz = Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
    let ry = Matrix3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr);
    let t = Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0);
    let tp = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
    t * (rz * ry * rx) * tp
}

#[test]
fn retroreflectors_saturate_the_samples_the_survey_projects_to() {
    let dir = support::repo_file("sample-data/sim");
    let (tape, msgs) = read_sample(&dir);
    let sc = tape.scanner_config().unwrap().clone();
    let truth = read_truth_csv(&dir.join("truth.csv"));
    let survey: Vec<Geodetic> = std::fs::read_to_string(dir.join("retro.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            Geodetic::new(v[1], v[2], v[3])
        })
        .collect();
    let lines: Vec<(f64, Vec<u16>)> = msgs
        .iter()
        .filter_map(|(_, t, b)| match b {
            Body::ScannerLine(l) => Some((*t as f64 * 1e-9, l.pixels.clone())),
            _ => None,
        })
        .collect();
    let frame = LocalFrame::new(Geodetic::new(32.8, -106.25, 1175.0));
    let body_from_scanner = body_from_scanner(sc.boresight_roll_rad, sc.boresight_pitch_rad, sc.boresight_yaw_rad);
    // Each retroreflector in the scanner frame at every line (the true pose interpolated from truth).
    let in_scanner = |t: f64, p: &Geodetic| -> Vector3<f64> {
        let k = truth.time_s.partition_point(|&x| x <= t).clamp(1, truth.time_s.len() - 1) - 1;
        let f = (t - truth.time_s[k]) / (truth.time_s[k + 1] - truth.time_s[k]);
        let (a, b) = (truth.rows[k], truth.rows[k + 1]);
        let lerp = |i: usize| a[i] + (b[i] - a[i]) * f;
        let dh = ((b[8] - a[8] + 540.0) % 360.0) - 180.0;
        let imu = frame.enu_from_geodetic(&Geodetic::new(lerp(0), lerp(1), lerp(2)));
        let imu = Vector3::new(imu.east_m, imu.north_m, imu.up_m);
        let enu_from_body = enu_from_body(lerp(6), lerp(7), a[8] + dh * f);
        // The local level at the aircraft differs from the tangent frame's by < 1 mrad here;
        // map through ECEF to be exact.
        let local = LocalFrame::new(Geodetic::new(lerp(0), lerp(1), lerp(2)));
        let to_tan = |v_local: Vector3<f64>| {
            let o = local.ecef_from_enu(&dovetail::geo::Enu::new(0.0, 0.0, 0.0));
            let q = local.ecef_from_enu(&dovetail::geo::Enu::new(v_local.x, v_local.y, v_local.z));
            let (po, pq) = (frame.enu_from_ecef(&o), frame.enu_from_ecef(&q));
            Vector3::new(pq.east_m - po.east_m, pq.north_m - po.north_m, pq.up_m - po.up_m)
        };
        let tan_from_scanner =
            Matrix3::from_columns(&[to_tan(Vector3::x()), to_tan(Vector3::y()), to_tan(Vector3::z())])
                * enu_from_body
                * body_from_scanner;
        let origin = imu + to_tan(enu_from_body * Vector3::from(sc.lever_arm_m));
        let g = frame.enu_from_geodetic(p);
        tan_from_scanner.transpose() * (Vector3::new(g.east_m, g.north_m, g.up_m) - origin)
    };
    let n = sc.pixels as f64;
    let mut predicted = Vec::new();
    for p in &survey {
        for w in 0..lines.len() - 1 {
            let (a, b) = (in_scanner(lines[w].0, p), in_scanner(lines[w + 1].0, p));
            if a.x.signum() != b.x.signum() && lines[w + 1].0 - lines[w].0 < 0.1 {
                let line = w as f64 + a.x / (a.x - b.x) + 0.5;
                let theta = (-a.y).atan2(-a.z);
                let sample = theta / sc.ifov_rad + n / 2.0;
                if sample > 1.0 && sample < n - 1.0 {
                    predicted.push((line, sample));
                }
            }
        }
    }
    assert!(predicted.len() >= 4, "only {} retroreflector sightings", predicted.len());
    let sat = sc.saturation_dn;
    for &(line, sample) in &predicted {
        let (l0, s0) = (line.floor() as i64, sample.floor() as i64);
        let mut count = 0;
        for dl in -3..=3 {
            for ds in -3..=3 {
                let (l, s) = (l0 + dl, s0 + ds);
                if l >= 0
                    && (l as usize) < lines.len()
                    && s >= 0
                    && s < n as i64
                    && lines[l as usize].1[s as usize] >= sat
                {
                    count += 1;
                }
            }
        }
        assert!(lines[l0 as usize].1[s0 as usize] >= sat, "no saturation at line {line:.2} sample {sample:.2}");
        assert!(count >= 2, "blob of {count} samples at line {line:.2} sample {sample:.2}");
    }
    // And nothing else saturates: every saturated sample sees a surveyed disc (within its
    // radius plus a footprint of the scan plane, and a few samples of its direction).
    for (l, (t, px)) in lines.iter().enumerate() {
        for (s, &v) in px.iter().enumerate() {
            if v >= sat {
                let close = survey.iter().any(|p| {
                    let a = in_scanner(*t, p);
                    let sample = (-a.y).atan2(-a.z) / sc.ifov_rad + n / 2.0;
                    a.x.abs() < 3.5 && (sample - s as f64 - 0.5).abs() < 4.0
                });
                assert!(close, "saturated sample at line {l} sample {s} far from every retroreflector");
            }
        }
    }
}

#[test]
fn ins_position_error_grows_as_the_lasernav_model_predicts_over_a_gnss_free_hour() {
    // The recommended 10 km × 10 km design flown for one hour (transit, rows, turns), the INS
    // error part only: a seeded ensemble of the simulator's sample functions against the
    // covariance the src/ins/ model propagates (Van Loan Qd), at 30 and 60 minutes.
    let text = format!(
        "plan = {:?}\n[flight]\ntransit_in_s = 600.0\nduration_s = 3600.0\n[ins]\nrate_hz = 10.0\n",
        support::repo_file("pipelines/plan-approx-10x10-gps.toml")
    );
    let s = Scenario::from_toml_str(&text, Path::new("hour.toml")).unwrap();
    let m = motion(&s, 1).unwrap();
    assert_eq!(duration_s(&s, &m), 3600.0);
    let model = InsErrorModel::new(&s);
    let epochs = (3600.0 * s.ins.rate_hz) as u64 + 1;
    let points = knots(&m, &model, epochs);
    let prop = Propagation::new(&model, &points).unwrap();
    let lat0 = points[0].lat_rad;
    let start = nav_point(&m.state(0.0));
    let predicted = predicted_covariance(&model, &points, &start).unwrap();
    const RUNS: u64 = 400;
    let samples: Vec<_> = (0..RUNS).into_par_iter().map(|r| sample(&model, &prop, &start, 1000 + r).unwrap()).collect();
    let (m_lat, m_lon) = dovetail::ins::model::metres_per_rad(lat0, 0.0);
    for minutes in [30usize, 60] {
        let k = (minutes as f64 * 60.0 / model.step_s).round() as usize;
        let r2: Vec<f64> =
            samples.iter().map(|x| (x.knots[k][LAT] * m_lat).powi(2) + (x.knots[k][LON] * m_lon).powi(2)).collect();
        let mean = r2.iter().sum::<f64>() / RUNS as f64;
        let sd = (r2.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (RUNS - 1) as f64).sqrt();
        let se = sd / (RUNS as f64).sqrt();
        let p = &predicted[k];
        let want = p[(LAT, LAT)] * m_lat * m_lat + p[(LON, LON)] * m_lon * m_lon;
        eprintln!(
            "{minutes} min: ensemble radial RMS {:.1} m, model {:.1} m (2σ band on the mean square ±{:.1} %)",
            mean.sqrt(),
            want.sqrt(),
            200.0 * se / want
        );
        assert!(
            (mean - want).abs() <= 2.0 * se,
            "{minutes} min: ensemble {mean:.1} m² vs model {want:.1} m² ± {se:.1}"
        );
    }
    // The error grows: the unaided INS drifts by hundreds of metres in an hour.
    let p60 = &predicted[predicted.len() - 1];
    assert!(p60[(LAT, LAT)].sqrt() * m_lat > 50.0 && predicted[0][(LAT, LAT)].sqrt() * m_lat < 2.0);
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn malformed_scenarios_fail_naming_the_key_and_the_file() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(support::repo_file("pipelines/plan-sample-2rows.toml"), dir.path().join("plan.toml")).unwrap();
    let cases = [
        ("unknown.toml", "plan = \"plan.toml\"\n[scanner]\npixelz = 256\n", "pixelz"),
        ("type.toml", "plan = \"plan.toml\"\n[scanner]\npixels = \"many\"\n", "pixels"),
        ("rate.toml", "plan = \"plan.toml\"\n[ins]\nrate_hz = -5.0\n", "ins.rate_hz"),
        ("rows.toml", "plan = \"plan.toml\"\n[flight]\nrows = 3\n", "flight.rows"),
        ("dropout.toml", "plan = \"plan.toml\"\n[gnss]\ndropouts = [[10.0, 5.0]]\n", "gnss.dropouts"),
        ("mode.toml", "plan = \"plan.toml\"\n[gnss]\nmode = \"rtk\"\n", "rtk"),
        ("noplan.toml", "name = \"x\"\n", "plan"),
        ("missing.toml", "plan = \"nowhere.toml\"\n", "nowhere.toml"),
        ("bank.toml", "plan = \"plan.toml\"\n[flight]\nmax_bank_deg = 80.0\n", "flight.max_bank_deg"),
        ("imu_rate.toml", "plan = \"plan.toml\"\n[ins]\nimu_rate_hz = 150.0\n", "ins.imu_rate_hz"),
        ("ins_errors.toml", "plan = \"plan.toml\"\n[ins]\nerrors = \"quadratic\"\n", "quadratic"),
        ("baro_order.toml", "plan = \"plan.toml\"\n[ins]\nbaro_loop_order = 4\n", "ins.baro_loop_order"),
        ("gyro_scale.toml", "plan = \"plan.toml\"\n[ins]\ngyro_error_scale = -1.0\n", "ins.gyro_error_scale"),
        ("ins_key.toml", "plan = \"plan.toml\"\n[ins]\ngyro_scale = 2.0\n", "gyro_scale"),
        (
            "manoeuvre_key.toml",
            "plan = \"plan.toml\"\n[flight]\nmanoeuvres = [{ t_s = 5.0, duration_s = 1.0, rol_deg = 5.0 }]\n",
            "rol_deg",
        ),
        (
            "manoeuvre_value.toml",
            "plan = \"plan.toml\"\n[flight]\nmanoeuvres = [{ t_s = 5.0, duration_s = 0.0 }]\n",
            "flight.manoeuvres[0].duration_s",
        ),
    ];
    for (name, text, key) in cases {
        let path = write(dir.path(), name, text);
        let o = support::run(&["simulate", path.to_str().unwrap(), "--out", dir.path().join("out").to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{name}: {err}");
        assert!(err.contains(key) && err.contains(name), "{name}: the message should name `{key}` and the file: {err}");
    }
    // A turn too short for the bank limit is explained.
    let short = std::fs::read_to_string(dir.path().join("plan.toml"))
        .unwrap()
        .replace("turn_time_s = 180.0", "turn_time_s = 60.0");
    write(dir.path(), "plan.toml", &short);
    let path = write(dir.path(), "turn.toml", "plan = \"plan.toml\"\n");
    let e = Scenario::load(&path).and_then(|s| simulate(&s, 1, &dir.path().join("out")).map(|_| ())).unwrap_err();
    assert!(e.to_string().contains("max_bank_deg"), "{e}");
}

#[test]
fn the_strapdown_tape_records_the_navigator_and_the_mean_of_the_imu_samples() {
    // The default INS: /ins/imu rates and specific force are the means of the 200 Hz
    // erroneous IMU samples of each output interval, /ins/fix and the orientation are the
    // navigator's solution at the stamp.
    let s = sample_scenario();
    assert_eq!(s.ins.errors, InsErrorsKey::Strapdown);
    let dir = tempfile::tempdir().unwrap();
    let report = simulate(&s, 3, dir.path()).unwrap();
    let (_, msgs) = read_sample(dir.path());
    let imu: Vec<_> = msgs.iter().filter_map(|m| if let Body::Imu(i) = &m.2 { Some(i) } else { None }).collect();
    let fix: Vec<_> = msgs.iter().filter_map(|m| if let Body::InsFix(f) = &m.2 { Some(f) } else { None }).collect();
    assert_eq!(imu.len() as u64, report.ins_epochs);
    let m = motion(&s, 3).unwrap();
    let cfg = StrapdownConfig::new(&s);
    assert_eq!((cfg.sub_steps, cfg.dt_ns), (4, 20_000_000));
    let mut ins = StrapdownIns::new(&m, &cfg, 3);
    let mut checked = 0;
    let mut worst_h = 0.0f64;
    for k in 0..imu.len() {
        let e = ins.next_epoch();
        assert_eq!(e.samples.len(), 4);
        let n = e.samples.len() as f64;
        let rate = e.samples.iter().map(|x| x.rate_body_radps).sum::<Vector3<f64>>() / n;
        let force = e.samples.iter().map(|x| x.force_body_mps2).sum::<Vector3<f64>>() / n;
        // The samples tile the output interval centred on the stamp.
        let t = e.t_ns as f64 * 1e-9;
        assert!((e.samples[0].t0_s - (t - 0.01)).abs() < 1e-12 && (e.samples[2].t0_s - t).abs() < 1e-12);
        let i = imu[k];
        let w = Vector3::new(i.angular_velocity.x, i.angular_velocity.y, i.angular_velocity.z);
        let f = Vector3::new(i.linear_acceleration.x, i.linear_acceleration.y, i.linear_acceleration.z);
        assert!((w - rate).norm() <= 1e-15 && (f - force).norm() <= 1e-12, "epoch {k}: {w} vs {rate}");
        // Measured ≠ true: the errors are there.
        let true_rate = e.samples.iter().map(|x| x.true_rate_body_radps).sum::<Vector3<f64>>() / n;
        assert!((w - true_rate).norm() > 0.0);
        let q = e.nav.enu_from_body;
        assert!((i.orientation.w - q.w).abs() < 1e-15 && (i.orientation.x - q.i).abs() < 1e-15);
        assert!((fix[k].latitude - e.nav.lat_rad.to_degrees()).abs() < 1e-13);
        assert!((fix[k].altitude - e.nav.height_m).abs() < 1e-9);
        worst_h = worst_h.max((fix[k].altitude - e.truth.geodetic.height_m).abs());
        checked += 1;
    }
    eprintln!("{checked} epochs checked; largest |INS − true height| {worst_h:.2} m");
    assert!(worst_h < 4.0 * s.ins.baro_bias_sigma_m);
}
