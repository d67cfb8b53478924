//! `dovetail process --ins raw` (issue 18): the raw IMU of strapdown-simulated tapes (an
//! erroneous 200 Hz IMU whose means reach the tape at 50 Hz, a baro-damped recorded solution
//! the raw mode does not use past its first epoch, DGPS with correlated error, a 60-s dropout,
//! three 10 m outliers) mechanized by dovetail and smoothed, side by side with `--ins
//! solution` on the same tapes; the sensor errors recovered against the simulated ones
//! (flight.json `imu_errors`); the in-flight alignment from the GNSS alone, 5° of crab angle.

use std::path::Path;

use serde_json::Value;

use super::robust::{f, process_output_with, simulate_point, simulate_point_with, Point};
use super::support;

/// `dovetail process TAPE --ins INS --align ALIGN --truth … --json`.
fn process(sim: &Path, out: &Path, ins: &str, align: &str) -> Value {
    process_with(sim, out, &["--ins", ins, "--align", align])
}

/// `dovetail process TAPE OPTIONS --truth … --json`, which must finish (exit 0 or 3).
fn process_with(sim: &Path, out: &Path, options: &[&str]) -> Value {
    let (tape, truth) = (sim.join("tape.mcap"), sim.join("truth.parquet"));
    let o = process_output_with(&tape, &truth, out, options);
    assert!(matches!(o.status.code(), Some(0) | Some(3)), "{}", String::from_utf8_lossy(&o.stderr));
    support::json_stdout(&o)
}

/// One line of the side-by-side table: horizontal, up (cm), roll, pitch, heading (°), NEES.
fn figures(r: &Value) -> [f64; 6] {
    let c = &r["truth"]["comparison"];
    [
        100.0 * f(&c["horizontal_rms_m"]),
        100.0 * f(&c["rms"][2]),
        f(&c["rms"][3]),
        f(&c["rms"][4]),
        f(&c["rms"][5]),
        f(&r["truth"]["nees"]["fraction_in_band"]),
    ]
}

/// The sensor errors `--ins raw` estimated against the simulated ones: (name, estimate −
/// truth over the tolerance) for the gyro and accelerometer biases. The tolerance is 3σ of
/// the estimate and of the part the constant does not hold: the gyros' in-run drift (first-
/// order Gauss–Markov, 0.002 °/h × the gyro scale, τ 1 h: over an 8-minute flight it is a
/// second constant).
fn bias_recovery(r: &Value, flight: &Value, gyro_scale: f64) -> Vec<(String, f64)> {
    let truth = &flight["imu_errors"];
    let in_run_radps = 0.002f64.to_radians() / 3600.0 * gyro_scale;
    let sensors = r["raw_imu"]["sensors"].as_array().unwrap();
    let get = |name: &str| {
        let s = sensors.iter().find(|s| s["name"] == name).unwrap_or_else(|| panic!("{name} not in {sensors:?}"));
        (f(&s["value"]), f(&s["sigma"]))
    };
    let mut out = Vec::new();
    for (k, axis) in ["x", "y", "z"].iter().enumerate() {
        let (v, s) = get(&format!("gyro_bias_{axis}"));
        let t = f(&truth["gyro_bias_flu_radps"][k]);
        out.push((format!("gyro_bias_{axis}"), (v - t) / (3.0 * s.hypot(in_run_radps))));
        let (v, s) = get(&format!("accel_bias_{axis}"));
        let t = f(&truth["accel_bias_flu_mps2"][k]);
        out.push((format!("accel_bias_{axis}"), (v - t) / (3.0 * s)));
    }
    out
}

#[test]
fn raw_imu_side_by_side_with_the_recorded_solution_on_strapdown_tapes() {
    // Grid points of tests/it/robust.rs: fine white GNSS and good gyros; the middle of every
    // range; fine correlated GNSS with a 30 m datum offset and a short baro τ.
    let points = [
        ("raw-1", Point(2.0, 100.0, 0.0, 0.3, 0.02, 1.0, 101)),
        ("raw-3", Point(6.0, 300.0, 15.0, 1.0, 0.05, 0.5, 103)),
        ("raw-4", Point(10.0, 100.0, 30.0, 0.3, 0.02, 0.25, 104)),
    ];
    eprintln!("tape   | --ins solution: hor cm, up cm, roll°, pitch°, heading°, NEES | --ins raw: the same");
    for (name, p) in points {
        let dir = tempfile::tempdir().unwrap();
        let sim = simulate_point(dir.path(), name, &p);
        let solution = process(&sim, &dir.path().join("solution"), "solution", "recorded");
        let raw = process(&sim, &dir.path().join("raw"), "raw", "recorded");
        let (s, r) = (figures(&solution), figures(&raw));
        eprintln!(
            "{name} | {:.2} {:.2} {:.5} {:.5} {:.5} {:.3} | {:.2} {:.2} {:.5} {:.5} {:.5} {:.3}",
            s[0], s[1], s[2], s[3], s[4], s[5], r[0], r[1], r[2], r[3], r[4], r[5]
        );
        let flight: Value = serde_json::from_str(&std::fs::read_to_string(sim.join("flight.json")).unwrap()).unwrap();
        let recovery = bias_recovery(&raw, &flight, p.3);
        eprintln!("{name}: (estimate − simulated) / 3σ: {recovery:.2?}");
        // Only the planted outliers rejected; no lock-out.
        assert_eq!(raw["counts"]["fixes_rejected"], 3, "{name}: {}", raw["gating"]["rejected"]);
        // Issue 18's targets: 3 cm, 5 cm, 0.002°, 0.004° — the position bounds widened, as for
        // the recorded solution, to 1.5× the slow GNSS error's own RMS where that is larger
        // (no processing of these fixes averages it away).
        let slow = (1.0 - p.5).sqrt();
        let h_bound = 3.0f64.max(1.5 * std::f64::consts::SQRT_2 * 100.0 * p.4 * slow);
        let v_bound = 5.0f64.max(1.5 * 1.5 * 100.0 * p.4 * slow);
        assert!(r[0] <= h_bound, "{name}: horizontal {} cm > {h_bound}", r[0]);
        assert!(r[1] <= v_bound, "{name}: up {} cm > {v_bound}", r[1]);
        assert!(r[2] <= 0.002 && r[3] <= 0.002, "{name}: roll/pitch {} / {} deg", r[2], r[3]);
        assert!(r[4] <= 0.004, "{name}: heading {} deg", r[4]);
        // Never much worse than the recorded solution's smoothing of the same tape.
        assert!(r[0] <= 1.1 * s[0] + 0.2 && r[1] <= 1.1 * s[1] + 0.2, "{name}: raw {r:?} against solution {s:?}");
        assert!(r[5] >= 0.85, "{name}: NEES in band on {} of the epochs", r[5]);
        for (what, z) in &recovery {
            assert!(z.abs() <= 1.0, "{name}: {what} off by {z} × its 3σ");
        }
        // This simulator's accelerometers are physical: no frame skew.
        let (skew, sigma) = frame_skew(&raw);
        assert!(skew.abs() <= 3.0 * sigma, "{name}: frame skew {skew} ± {sigma} s, simulated 0");
    }
}

#[test]
fn raw_imu_recovers_poor_gyros_biases_with_their_sign() {
    // Grid point 2 of tests/it/robust.rs (gyros 3× the specification): the x gyro's drawn bias
    // (−1.04e-7 rad/s with seed 102) is five times the estimate's σ, so a correction applied
    // with the wrong sign — the model's drift states are minus the gyro errors — ends 1.4× the
    // tolerance off, where the right one lands at 0.6×.
    let dir = tempfile::tempdir().unwrap();
    let p = Point(10.0, 3600.0, 30.0, 3.0, 0.10, 0.25, 102);
    let sim = simulate_point(dir.path(), "raw-2", &p);
    let raw = process(&sim, &dir.path().join("raw"), "raw", "recorded");
    let flight: Value = serde_json::from_str(&std::fs::read_to_string(sim.join("flight.json")).unwrap()).unwrap();
    let recovery = bias_recovery(&raw, &flight, p.3);
    eprintln!("raw-2: (estimate − simulated) / 3σ: {recovery:.2?}");
    for (what, z) in &recovery {
        assert!(z.abs() <= 1.0, "raw-2: {what} off by {z} × its 3σ");
    }
    let sensors = raw["raw_imu"]["sensors"].as_array().unwrap();
    let x = sensors.iter().find(|s| s["name"] == "gyro_bias_x").unwrap();
    let truth = f(&flight["imu_errors"]["gyro_bias_flu_radps"][0]);
    assert!(f(&x["value"]) * truth > 0.0, "gyro_bias_x {} against the simulated {truth}", x["value"]);
}

#[test]
fn raw_imu_aligns_in_flight_from_the_gnss_alone_from_a_5_degree_crab() {
    // A 7.8 m/s wind from the north across the east–west rows: the aircraft crabs by ≈ 5°, so
    // a heading taken from the GNSS course is ≈ 5° off, and the roll levelled from the
    // accelerometers misses whatever bank the first second holds.
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(support::repo_file("pipelines/plan-approx-10x10-gps.toml"), dir.path().join("plan.toml")).unwrap();
    let scenario =
        "plan = \"plan.toml\"\nname = \"crab\"\n[flight]\nrows = 2\ntransit_in_s = 30.0\ntransit_out_s = 10.0\n\
                    [wind]\nspeed_mps = 7.8\nfrom_deg = 0.0\n\
                    [gnss]\nmode = \"post_processed\"\nsigma_horizontal_m = 0.03\nsigma_vertical_m = 0.045\n\
                    white_fraction = 0.75\n[scanner]\npixels = 2\nline_rate_hz = 1.0\n";
    std::fs::write(dir.path().join("scenario.toml"), scenario).unwrap();
    let sim = dir.path().join("sim");
    let o = support::run(&[
        "simulate",
        dir.path().join("scenario.toml").to_str().unwrap(),
        "--seed",
        "18",
        "--out",
        sim.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = dir.path().join("raw");
    let r = process(&sim, &out, "raw", "gnss");
    let first = &r["raw_imu"]["alignment"][0];
    let heading_off_deg = f(&first["azimuth_rad"]).to_degrees();
    eprintln!("crab: the first pass turned the start by {heading_off_deg:.2}° in heading; report {}", r["raw_imu"]);
    assert!(heading_off_deg > 4.0, "the start should be ≈ 5° off in heading: {heading_off_deg}°");
    assert_eq!(r["counts"]["fixes_rejected"], 0, "{}", r["gating"]["rejected"]);
    // From two minutes on, the heading within the 0.004° (RMS) and never off by 0.01°.
    let traj = dovetail::smooth::truth::read(&out.join("trajectory.parquet")).unwrap();
    let truth = dovetail::smooth::truth::read(&sim.join("truth.parquet")).unwrap();
    let cmp = dovetail::smooth::truth::compare(&traj, &truth);
    let t0 = cmp.errors.first().map(|(t, _)| *t).unwrap();
    let late: Vec<&[f64; 6]> = cmp.errors.iter().filter(|(t, _)| t - t0 >= 120.0).map(|(_, e)| e).collect();
    let rms = |k: usize| (late.iter().map(|e| e[k] * e[k]).sum::<f64>() / late.len() as f64).sqrt();
    let max_heading = late.iter().map(|e| e[5].abs()).fold(0.0, f64::max);
    eprintln!(
        "crab: after 120 s roll/pitch/heading RMS {:.5}/{:.5}/{:.5}°, heading max {max_heading:.5}°",
        rms(3),
        rms(4),
        rms(5)
    );
    assert!(rms(5) <= 0.004 && max_heading <= 0.01, "heading after 2 minutes: RMS {}°, max {max_heading}°", rms(5));
    assert!(rms(3) <= 0.002 && rms(4) <= 0.002, "roll/pitch after 2 minutes: {} / {}°", rms(3), rms(4));
}

#[test]
fn a_pipeline_with_processing_ins_raw_smooths_the_raw_imu_and_georeferences_with_it() {
    // The sample pipeline with `[processing] ins = "raw"`: the report says what was estimated,
    // and the strips are georeferenced with the raw-IMU trajectory, to within a pixel of the
    // survey as with the recorded solution's.
    let dir = tempfile::tempdir().unwrap();
    let out = super::browser::sample_into(dir.path(), "[processing]\nins = \"raw\"\n");
    let report: Value = serde_json::from_str(&std::fs::read_to_string(out.join("tape/report.json")).unwrap()).unwrap();
    assert_eq!(report["raw_imu"]["passes"], 3, "{}", report["raw_imu"]);
    assert_eq!(report["raw_imu"]["alignment_seed"], "recorded");
    let horizontal = f(&report["truth"]["comparison"]["horizontal_rms_m"]);
    let retro = report["qc"]
        .as_array()
        .unwrap()
        .iter()
        .find(|q| q["check"].as_str().unwrap().starts_with("retroreflector residual"))
        .unwrap_or_else(|| panic!("no retroreflector check in {}", report["qc"]))
        .clone();
    eprintln!("sample with --ins raw: horizontal {horizontal:.4} m; {retro}");
    assert!(horizontal < 0.1, "horizontal RMS {horizontal} m");
    assert_eq!(retro["verdict"], "pass", "{retro}");
    // report.html shows the alignment and the sensor errors as tables.
    let html = std::fs::read_to_string(out.join("tape/report.html")).unwrap();
    for title in ["Raw IMU: in-flight alignment", "Raw IMU: sensor errors estimated", "gyro_bias_x"] {
        assert!(html.contains(title), "report.html has no {title:?}");
    }
}

#[test]
fn a_wrong_lever_arm_is_estimated_back_from_the_turns_and_banks() {
    // Fine white GNSS (2 cm), the specified gyros; the antenna truly at (0.5, −0.3, 1.2) m
    // (simulated), the processing told (0.2, 0.0, 1.0) — 30, 30 and 20 cm off, as a wrong sign
    // or a forgotten offset would be. Without the estimate the antenna's error lands in the
    // trajectory; with it, each axis comes back within 3σ (and 3 cm) of the simulated arm.
    let dir = tempfile::tempdir().unwrap();
    let p = Point(2.0, 100.0, 0.0, 1.0, 0.02, 1.0, 111);
    let sim = super::robust::simulate_point_with_gnss(dir.path(), "lever-arm", &p, "lever_arm_m = [0.5, -0.3, 1.2]\n");
    let (tape, truth) = (sim.join("tape.mcap"), sim.join("truth.parquet"));
    let wrong = ["--lever-arm", "0.2,0.0,1.0"];
    let run = |name: &str, extra: &[&str]| {
        let mut args: Vec<&str> = wrong.to_vec();
        args.extend_from_slice(extra);
        let o = process_output_with(&tape, &truth, &dir.path().join(name), &args);
        assert!(matches!(o.status.code(), Some(0) | Some(3)), "{}", String::from_utf8_lossy(&o.stderr));
        support::json_stdout(&o)
    };
    let fixed = run("fixed", &[]);
    let fixed_h = f(&fixed["truth"]["comparison"]["horizontal_rms_m"]);
    assert!(fixed.get("lever_arm").is_none(), "no estimate asked for: {}", fixed["lever_arm"]);
    assert!(fixed_h > 0.1, "the wrong arm should cost decimetres: horizontal {fixed_h} m");
    for ins in ["solution", "raw"] {
        let r = run(ins, &["--estimate-lever-arm", "--ins", ins]);
        let la = &r["lever_arm"];
        let h = f(&r["truth"]["comparison"]["horizontal_rms_m"]);
        let up = f(&r["truth"]["comparison"]["rms"][2]);
        eprintln!(
            "--ins {ins}: lever arm {} ± {}; horizontal {h:.4} m, up {up:.4} m",
            la["estimated_flu_m"], la["sigma_flu_m"]
        );
        // 25 + the lever arm (+ the raw IMU's frame skew).
        assert_eq!(r["config"]["states"], if ins == "raw" { 29 } else { 28 }, "{}", r["config"]);
        for (k, want) in [0.5, -0.3, 1.2].into_iter().enumerate() {
            let (got, sigma) = (f(&la["estimated_flu_m"][k]), f(&la["sigma_flu_m"][k]));
            assert!(
                (got - want).abs() <= (3.0 * sigma).min(0.03),
                "--ins {ins}: lever arm axis {k}: {got} ± {sigma} m, simulated {want}"
            );
            assert_eq!(f(&la["configured_flu_m"][k]), [0.2, 0.0, 1.0][k]);
        }
        assert!(h <= 0.03 && up <= 0.03, "--ins {ins}: horizontal {h} m, up {up} m with the arm estimated");
        assert_eq!(r["counts"]["fixes_rejected"], 3, "--ins {ins}: {}", r["gating"]["rejected"]);
        let warnings = r["warnings"].to_string();
        assert!(warnings.contains("estimated GNSS lever arm is"), "--ins {ins}: {warnings}");
    }
}

/// The `--ins raw` estimate of the specific force's frame skew and its 1σ, s.
fn frame_skew(r: &Value) -> (f64, f64) {
    let sensors = r["raw_imu"]["sensors"].as_array().unwrap();
    let s = sensors.iter().find(|s| s["name"] == "accel_frame_skew").unwrap_or_else(|| panic!("{sensors:?}"));
    (f(&s["value"]), f(&s["sigma"]))
}

#[test]
fn a_specific_force_rotated_with_the_interval_s_start_attitude_is_found_and_removed() {
    // The other simulator's tapes express each specific-force sample in the body frame of
    // the start of its 5 ms interval (f += ½·5 ms·(ω × f): in a 25° bank at 3.7°/s, 0.8 mg
    // along body x). Simulated here with 2.5 ms (and 0 ms, a physical accelerometer): the
    // raw IMU's frame-skew state must find it within 3σ and keep the attitude targets.
    for (skew_ms, seed) in [(2.5, 121u64), (0.0, 122)] {
        let dir = tempfile::tempdir().unwrap();
        let p = Point(4.0, 300.0, 5.0, 1.0, 0.03, 0.75, seed);
        let extra = format!("accel_frame_skew_ms = {skew_ms:?}\n");
        let sim = super::robust::simulate_point_with(dir.path(), "frame-skew", &p, &extra);
        let r = process(&sim, &dir.path().join("raw"), "raw", "recorded");
        let (skew_s, sigma_s) = frame_skew(&r);
        let fig = figures(&r);
        eprintln!("simulated {skew_ms} ms: estimated {:.3} ± {:.3} ms; {fig:.5?}", 1e3 * skew_s, 1e3 * sigma_s);
        assert!(
            (skew_s - 1e-3 * skew_ms).abs() <= 3.0 * sigma_s && sigma_s < 0.5e-3,
            "simulated {skew_ms} ms: estimated {skew_s} ± {sigma_s} s"
        );
        assert!(fig[2] <= 0.002 && fig[3] <= 0.002 && fig[4] <= 0.004, "simulated {skew_ms} ms: {fig:?}");
    }
}

#[test]
fn raw_imu_topic_at_200_hz_is_mechanized_and_at_least_as_accurate_as_the_50_hz_means() {
    // Grid point 3 of tests/it/robust.rs (the middle of every range), with the simulator's
    // 200 Hz IMU samples on /ins/imu_raw; the same tape processed from the raw topic and from
    // the /ins/imu means alone (`--imu ins-imu`).
    let dir = tempfile::tempdir().unwrap();
    let p = Point(6.0, 300.0, 15.0, 1.0, 0.05, 0.5, 103);
    let sim = simulate_point_with(dir.path(), "raw-topic", &p, "raw_topic = true\n");
    let raw = process_with(&sim, &dir.path().join("raw"), &["--ins", "raw"]);
    let means = process_with(&sim, &dir.path().join("means"), &["--ins", "raw", "--imu", "ins-imu"]);
    let (r, m) = (&raw["raw_imu"], &means["raw_imu"]);
    eprintln!(
        "raw topic: {} at {:.1} Hz ({} samples), epochs {:.1} Hz; means: {} at {:.1} Hz",
        r["imu_topic"],
        f(&r["imu_rate_hz"]),
        r["imu_samples"],
        f(&r["epoch_rate_hz"]),
        m["imu_topic"],
        f(&m["imu_rate_hz"])
    );
    assert_eq!(r["imu_topic"], "/ins/imu_raw");
    assert!((f(&r["imu_rate_hz"]) - 200.0).abs() < 1e-6, "{r}");
    assert!((f(&r["epoch_rate_hz"]) - 50.0).abs() < 1e-6, "{r}");
    assert_eq!(m["imu_topic"], "/ins/imu");
    assert!((f(&m["imu_rate_hz"]) - 50.0).abs() < 1e-6, "{m}");
    // The smoother ran on the /ins/imu epochs either way.
    assert_eq!(raw["counts"]["epochs"], means["counts"]["epochs"]);
    assert_eq!(raw["counts"]["messages"]["imu_raw"].as_u64(), Some(4 * raw["counts"]["epochs"].as_u64().unwrap()));
    let (a, b) = (figures(&raw), figures(&means));
    eprintln!(
        "hor cm, up cm, roll°, pitch°, heading°, NEES: raw topic {:.3} {:.3} {:.5} {:.5} {:.5} {:.3} | means {:.3} {:.3} \
         {:.5} {:.5} {:.5} {:.3}",
        a[0], a[1], a[2], a[3], a[4], a[5], b[0], b[1], b[2], b[3], b[4], b[5]
    );
    // At least as good, within 5 % and 0.1 cm / 0.0001°: this flight's coning is small, the
    // gain is in the attitude's sub-20-ms motion and need not show at this level.
    for k in 0..2 {
        assert!(a[k] <= 1.05 * b[k] + 0.1, "component {k}: raw topic {a:?} against the means {b:?}");
    }
    for k in 2..5 {
        assert!(a[k] <= 1.05 * b[k] + 1e-4, "component {k}: raw topic {a:?} against the means {b:?}");
    }
    // `--ins solution` reads past the raw topic: no count of it.
    let solution = process_with(&sim, &dir.path().join("solution"), &["--ins", "solution"]);
    assert!(solution["counts"]["messages"].get("imu_raw").is_none(), "{}", solution["counts"]);
    assert!(solution["raw_imu"].is_null());
}

#[test]
fn a_raw_imu_topic_with_a_gap_is_refused_naming_the_tape_and_what_to_do() {
    use dovetail::tape::{Body, ReadOptions, Stream, Tape, TapeWriter, WriterOptions};
    let dir = tempfile::tempdir().unwrap();
    let p = Point(6.0, 300.0, 15.0, 1.0, 0.05, 0.5, 103);
    let sim = simulate_point_with(dir.path(), "raw-gap", &p, "raw_topic = true\n");
    // The same tape with 0.1 s of raw samples cut out 30 s in.
    let tape =
        Tape::open(&sim.join("tape.mcap"), &ReadOptions { extensions: vec![Stream::ImuRaw], ..ReadOptions::default() })
            .unwrap();
    let mut streams = Stream::ALL.to_vec();
    streams.push(Stream::ImuRaw);
    let cut = dir.path().join("cut");
    std::fs::create_dir_all(&cut).unwrap();
    std::fs::copy(sim.join("truth.parquet"), cut.join("truth.parquet")).unwrap();
    let mut w = TapeWriter::create(
        &cut.join("tape.mcap"),
        &WriterOptions { streams, ..WriterOptions::default() },
        &tape.metadata,
    )
    .unwrap();
    let mut first = None;
    for m in tape.messages().unwrap() {
        let t0 = *first.get_or_insert(m.stamp);
        let at_s = m.stamp.seconds_since(t0);
        if matches!(m.body, Body::ImuRaw(_)) && (30.0..30.1).contains(&at_s) {
            continue;
        }
        w.write(&m.body).unwrap();
    }
    w.finish().unwrap();
    let (tape_path, truth) = (cut.join("tape.mcap"), cut.join("truth.parquet"));
    let o = process_output_with(&tape_path, &truth, &dir.path().join("out"), &["--ins", "raw"]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    for what in [tape_path.to_str().unwrap(), "/ins/imu_raw", "gap", "--imu ins-imu"] {
        assert!(stderr.contains(what), "the error should name {what:?}: {stderr}");
    }
    // And the way out it names works.
    let o = process_output_with(&tape_path, &truth, &dir.path().join("out"), &["--ins", "raw", "--imu", "ins-imu"]);
    assert!(matches!(o.status.code(), Some(0) | Some(3)), "{}", String::from_utf8_lossy(&o.stderr));
}
