//! `dovetail import` (issue 18, item 4): a simulated tape exported to the CSV files a logger
//! leaves (by [`export`], reading the tape through the library's reader) and imported back
//! gives the same tape content and, processed, the same trajectory within 1 mm / 1e-6°; an IMU
//! CSV in FRD, deg/s and g with permuted axes, and one of increments, give the tape of the
//! FLU, rad/s, m/s² rates; NMEA GGA sentences give the GNSS fixes; and every bad input is an
//! error naming the file, the line, the column and what to do.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use dovetail::geo::frames::euler_rad_of_enu_from_flu as euler_rad;
use dovetail::tape::{Body, ReadOptions, Tape};
use nalgebra::{Quaternion, UnitQuaternion};

use crate::support;

/// The simulated flight (the robust suite's two rows of the 10 × 10 km GPS plan, a 2-pixel
/// scanner, a 60 s dropout), made once per test process: the folder with tape.mcap.
fn flight() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        std::fs::copy(support::repo_file("pipelines/plan-approx-10x10-gps.toml"), dir.path().join("plan.toml"))
            .unwrap();
        let scenario = dir.path().join("scenario.toml");
        std::fs::write(
            &scenario,
            "plan = \"plan.toml\"\nname = \"import round trip\"\nstart_time_s = 1717254000.25\n\
             [flight]\nrows = 2\ntransit_in_s = 30.0\ntransit_out_s = 10.0\n\
             [gnss]\nmode = \"post_processed\"\ndropouts = [[70.0, 130.0]]\n\
             [scanner]\npixels = 2\nline_rate_hz = 1.0\n",
        )
        .unwrap();
        let sim = dir.path().join("sim");
        let o = support::run(&["simulate", scenario.to_str().unwrap(), "--seed", "18", "--out", sim.to_str().unwrap()]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        dir
    })
    .path()
}

/// ns since 1970 as decimal seconds with nine digits (exact both ways).
fn seconds(t_ns: i64) -> String {
    format!("{}.{:09}", t_ns.div_euclid(1_000_000_000), t_ns.rem_euclid(1_000_000_000))
}

/// Every message of a tape in stamp order (scan lines left out).
fn bodies(tape: &Path) -> Vec<Body> {
    let t = Tape::open(tape, &ReadOptions::default()).unwrap();
    t.messages().unwrap().map(|m| m.body).filter(|b| !matches!(b, Body::ScannerLine(_))).collect()
}

/// Writes the tape's streams as the CSVs and the import file `dovetail import` reads:
/// imu.csv (FLU, rad/s, m/s²), gnss.csv (with sigmas and status), ins.csv (ENU velocity,
/// roll/pitch/heading in degrees) and import.toml; returns the import file.
fn export(tape: &Path, dir: &Path) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let t = Tape::open(tape, &ReadOptions::default()).unwrap();
    let (g, m) = (t.gnss_config().unwrap().clone(), t.mission_config().unwrap().clone());
    let mut imu = String::from("time_s,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z\n");
    let mut ins =
        String::from("time_s,lat_deg,lon_deg,height_m,vel_e_mps,vel_n_mps,vel_u_mps,roll_deg,pitch_deg,heading_deg\n");
    let mut gnss = String::from("time_s,lat_deg,lon_deg,height_m,sigma_east_m,sigma_north_m,sigma_up_m,status\n");
    // Per stamp: the INS fix, velocity and Euler angles, until all three are there.
    type Parts = (Option<[f64; 3]>, Option<[f64; 3]>, Option<[f64; 3]>);
    let mut pending: BTreeMap<i64, Parts> = BTreeMap::new();
    for msg in t.messages().unwrap() {
        let s = msg.stamp.0;
        match &msg.body {
            Body::Imu(i) => {
                let (w, f, q) = (i.angular_velocity, i.linear_acceleration, i.orientation);
                writeln!(imu, "{},{},{},{},{},{},{}", seconds(s), w.x, w.y, w.z, f.x, f.y, f.z).unwrap();
                let rot = UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z));
                let e = euler_rad(rot.to_rotation_matrix().matrix()).map(f64::to_degrees);
                pending.entry(s).or_default().2 = Some(e);
            }
            Body::InsFix(f) => pending.entry(s).or_default().0 = Some([f.latitude, f.longitude, f.altitude]),
            Body::InsVelocity(v) => {
                let l = v.twist.linear;
                pending.entry(s).or_default().1 = Some([l.x, l.y, l.z]);
            }
            Body::GnssFix(f) => {
                let c = f.position_covariance;
                writeln!(
                    gnss,
                    "{},{},{},{},{},{},{},{}",
                    seconds(s),
                    f.latitude,
                    f.longitude,
                    f.altitude,
                    c[0].sqrt(),
                    c[4].sqrt(),
                    c[8].sqrt(),
                    f.status.status
                )
                .unwrap();
            }
            Body::ScannerLine(_) | Body::ImuRaw(_) => {}
        }
        if let Some((Some(p), Some(v), Some(e))) = pending.get(&s).copied() {
            pending.remove(&s);
            writeln!(
                ins,
                "{},{},{},{},{},{},{},{},{},{}",
                seconds(s),
                p[0],
                p[1],
                p[2],
                v[0],
                v[1],
                v[2],
                e[0],
                e[1],
                e[2]
            )
            .unwrap();
        }
    }
    assert!(pending.is_empty(), "every INS epoch has its three messages");
    for (name, text) in [("imu.csv", &imu), ("ins.csv", &ins), ("gnss.csv", &gnss)] {
        std::fs::write(dir.join(name), text).unwrap();
    }
    let a = g.lever_arm_m;
    let toml = format!(
        "[imu]\nfile = \"imu.csv\"\ngyro_unit = \"rad/s\"\naccel_unit = \"m/s2\"\n\
         [gnss]\nfile = \"gnss.csv\"\nlever_arm_m = [{:?}, {:?}, {:?}]\nsigma_horizontal_m = {:?}\nsigma_vertical_m = {:?}\n\
         [ins]\nfile = \"ins.csv\"\n\
         [mission]\nname = {:?}\nterrain_height_m = {:?}\n",
        a[0], a[1], a[2], g.sigma_horizontal_m, g.sigma_vertical_m, m.name, m.terrain_height_m
    );
    std::fs::write(dir.join("import.toml"), toml).unwrap();
    dir.join("import.toml")
}

/// `dovetail import --config CONFIG --out TAPE --json`, which must succeed.
fn import(config: &Path, tape: &Path) -> serde_json::Value {
    let o = support::run(&["import", "--config", config.to_str().unwrap(), "--out", tape.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    support::json_stdout(&o)
}

/// `dovetail import` that must fail with exit code 1; its stderr.
fn import_error(config: &Path) -> String {
    let out = config.with_file_name("out.mcap");
    let o = support::run(&["import", "--config", config.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(!out.exists(), "a failed import leaves no tape");
    stderr
}

/// The IMU messages of a tape: stamp ns, rate, specific force.
fn imu_of(tape: &Path) -> Vec<(i64, [f64; 3], [f64; 3])> {
    bodies(tape)
        .into_iter()
        .filter_map(|b| match b {
            Body::Imu(i) => {
                let (w, f) = (i.angular_velocity, i.linear_acceleration);
                Some((i.header.stamp.utc().0, [w.x, w.y, w.z], [f.x, f.y, f.z]))
            }
            _ => None,
        })
        .collect()
}

/// The largest |a − b| / max(|b|, floor) over the IMU messages of two tapes (same stamps).
fn imu_difference(a: &Path, b: &Path) -> f64 {
    let (a, b) = (imu_of(a), imu_of(b));
    assert_eq!(a.len(), b.len());
    let mut worst = 0.0f64;
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.0, y.0, "stamps");
        for k in 0..3 {
            worst = worst.max((x.1[k] - y.1[k]).abs() / y.1[k].abs().max(1e-3));
            worst = worst.max((x.2[k] - y.2[k]).abs() / y.2[k].abs().max(1e-3));
        }
    }
    worst
}

#[test]
fn a_simulated_tape_exported_and_imported_gives_the_same_trajectory() {
    let sim = flight().join("sim");
    let dir = tempfile::tempdir().unwrap();
    let config = export(&sim.join("tape.mcap"), &dir.path().join("csv"));
    let tape = dir.path().join("imported.mcap");
    let report = import(&config, &tape);
    assert_eq!(report["orientation"], "ins_solution");
    assert_eq!(report["ins_rows_without_imu"], 0);

    // The tape content: every stamp, position, velocity, rate and force bit for bit; the
    // attitude through Euler angles in degrees within 1e-12 rad.
    let (original, imported) = (bodies(&sim.join("tape.mcap")), bodies(&tape));
    assert_eq!(original.len(), imported.len());
    let mut attitude_rad = 0.0f64;
    for (o, i) in original.iter().zip(&imported) {
        assert_eq!(o.stamp(), i.stamp());
        match (o, i) {
            (Body::Imu(o), Body::Imu(i)) => {
                assert_eq!((o.angular_velocity, o.linear_acceleration), (i.angular_velocity, i.linear_acceleration));
                let q = |m: &dovetail::tape::Imu| {
                    let q = m.orientation;
                    UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z))
                };
                attitude_rad = attitude_rad.max(q(o).angle_to(&q(i)));
            }
            (Body::InsFix(o), Body::InsFix(i)) => {
                assert_eq!((o.latitude, o.longitude, o.altitude), (i.latitude, i.longitude, i.altitude))
            }
            (Body::InsVelocity(o), Body::InsVelocity(i)) => assert_eq!(o.twist.linear, i.twist.linear),
            (Body::GnssFix(o), Body::GnssFix(i)) => {
                assert_eq!(o.status, i.status);
                if o.status.status >= 0 {
                    assert_eq!((o.latitude, o.longitude, o.altitude), (i.latitude, i.longitude, i.altitude));
                    assert_eq!(o.position_covariance_type, i.position_covariance_type);
                    for (a, b) in o.position_covariance.iter().zip(&i.position_covariance) {
                        assert!((a - b).abs() <= 1e-15 * a.abs(), "{a} vs {b}");
                    }
                }
            }
            _ => panic!("message order differs: {:?} vs {:?}", o.stream(), i.stream()),
        }
    }
    assert!(attitude_rad < 1e-12, "attitude {attitude_rad} rad");

    // Processed, both give the same trajectory.
    for (name, t) in [("original", sim.join("tape.mcap")), ("imported", tape.clone())] {
        let o = support::run(&["process", t.to_str().unwrap(), "--out", dir.path().join(name).to_str().unwrap()]);
        assert!(matches!(o.status.code(), Some(0) | Some(3)), "{name}: {}", String::from_utf8_lossy(&o.stderr));
    }
    use dovetail::smooth::truth::{compare, read};
    let a = read(&dir.path().join("original/trajectory.parquet")).unwrap();
    let b = read(&dir.path().join("imported/trajectory.parquet")).unwrap();
    let c = compare(&b, &a);
    assert_eq!((c.matched, c.unmatched), (report["ins_epochs"].as_u64().unwrap() as usize, 0));
    eprintln!(
        "import round trip: {} epochs, max |difference| east {:.3e} north {:.3e} up {:.3e} m, roll {:.3e} pitch {:.3e} \
         heading {:.3e} deg; attitude on the tape {attitude_rad:.3e} rad",
        c.matched, c.max_abs[0], c.max_abs[1], c.max_abs[2], c.max_abs[3], c.max_abs[4], c.max_abs[5]
    );
    for k in 0..3 {
        assert!(c.max_abs[k] <= 1e-3, "{}: {} m", dovetail::smooth::truth::COMPONENTS[k], c.max_abs[k]);
        assert!(c.max_abs[k + 3] <= 1e-6, "{}: {} deg", dovetail::smooth::truth::COMPONENTS[k + 3], c.max_abs[k + 3]);
    }
}

/// Rewrites imu.csv of `dir` with `f(time, gyro FLU rad/s, accel FLU m/s²)` per row under
/// `header`, into `name`.
fn rewrite_imu(dir: &Path, name: &str, header: &str, f: impl Fn(&str, [f64; 3], [f64; 3]) -> String) {
    let text = std::fs::read_to_string(dir.join("imu.csv")).unwrap();
    let mut out = format!("{header}\n");
    for line in text.lines().skip(1) {
        let v: Vec<&str> = line.split(',').collect();
        let n = |k: usize| v[k].parse::<f64>().unwrap();
        out.push_str(&f(v[0], [n(1), n(2), n(3)], [n(4), n(5), n(6)]));
        out.push('\n');
    }
    std::fs::write(dir.join(name), out).unwrap();
}

#[test]
fn an_frd_degree_per_second_g_csv_and_one_of_increments_give_the_tape_of_flu_si_rates() {
    let sim = flight().join("sim");
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("csv");
    let config = export(&sim.join("tape.mcap"), &csv);
    let reference = dir.path().join("flu.mcap");
    import(&config, &reference);
    let base = std::fs::read_to_string(&config).unwrap();

    // FRD, deg/s, g, columns in the order y, x, z with other names: body FRD (x, y, z) =
    // (csv b, csv a, csv c) → csv a = FRD y = −FLU y, csv b = FLU x, csv c = FRD z = −FLU z.
    let g = 9.80665;
    rewrite_imu(&csv, "imu-frd.csv", "t,a_dps,b_dps,c_dps,a_g,b_g,c_g", |t, w, f| {
        let w = w.map(f64::to_degrees);
        format!("{t},{},{},{},{},{},{}", -w[1], w[0], -w[2], -f[1] / g, f[0] / g, -f[2] / g)
    });
    let frd = base.replace(
        "[imu]\nfile = \"imu.csv\"\ngyro_unit = \"rad/s\"\naccel_unit = \"m/s2\"\n",
        "[imu]\nfile = \"imu-frd.csv\"\ngyro_unit = \"deg/s\"\naccel_unit = \"g\"\nframe = \"FRD\"\naxes = [\"y\", \"x\", \"z\"]\n\
         [imu.columns]\ntime = \"t\"\ngyro = [\"a_dps\", \"b_dps\", \"c_dps\"]\naccel = [\"a_g\", \"b_g\", \"c_g\"]\n",
    );
    std::fs::write(csv.join("frd.toml"), frd).unwrap();
    let frd_tape = dir.path().join("frd.mcap");
    import(&csv.join("frd.toml"), &frd_tape);
    let d = imu_difference(&frd_tape, &reference);
    eprintln!("FRD, deg/s, g vs FLU, rad/s, m/s²: largest relative difference {d:.2e}");
    assert!(d < 1e-12, "{d}");

    // Increments over the same intervals: rows at the cells' ends (half a step either side of
    // the INS stamps), the first a start marker, in deg and m/s.
    let text = std::fs::read_to_string(csv.join("imu.csv")).unwrap();
    let stamp_ns = |line: &str| {
        let (s, ns) = line.split(',').next().unwrap().split_once('.').unwrap();
        s.parse::<i64>().unwrap() * 1_000_000_000 + ns.parse::<i64>().unwrap()
    };
    let lines: Vec<&str> = text.lines().skip(1).collect();
    let step_ns = stamp_ns(lines[1]) - stamp_ns(lines[0]);
    let mut inc = String::from("time_s,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z\n");
    writeln!(inc, "{},0,0,0,0,0,0", seconds(stamp_ns(lines[0]) - step_ns / 2)).unwrap();
    for line in lines {
        let v: Vec<&str> = line.split(',').collect();
        let n = |k: usize| v[k].parse::<f64>().unwrap() * (step_ns as f64 * 1e-9);
        let (w, f) = ([n(1), n(2), n(3)].map(f64::to_degrees), [n(4), n(5), n(6)]);
        writeln!(
            inc,
            "{},{},{},{},{},{},{}",
            seconds(stamp_ns(line) + step_ns / 2),
            w[0],
            w[1],
            w[2],
            f[0],
            f[1],
            f[2]
        )
        .unwrap();
    }
    std::fs::write(csv.join("imu-inc.csv"), inc).unwrap();
    let inc = base.replace(
        "[imu]\nfile = \"imu.csv\"\ngyro_unit = \"rad/s\"\naccel_unit = \"m/s2\"\n",
        "[imu]\nfile = \"imu-inc.csv\"\nquantity = \"increments\"\ngyro_unit = \"deg\"\naccel_unit = \"m/s\"\n",
    );
    std::fs::write(csv.join("inc.toml"), inc).unwrap();
    let inc_tape = dir.path().join("inc.mcap");
    import(&csv.join("inc.toml"), &inc_tape);
    let d = imu_difference(&inc_tape, &reference);
    eprintln!("increments (deg, m/s) vs rates: largest relative difference {d:.2e}");
    assert!(d < 1e-12, "{d}");
}

/// A GGA sentence with its checksum; the time of day to the nanosecond (receivers give two or
/// three decimals, the parser takes any).
fn gga(time_of_day_ns: i64, lat_deg: f64, lon_deg: f64, height_m: f64, quality: u8, hdop: f64) -> String {
    let (sod, ns) = (time_of_day_ns / 1_000_000_000, time_of_day_ns % 1_000_000_000);
    let (h, m, s) = (sod / 3600, sod % 3600 / 60, sod % 60);
    let dm = |v: f64, width: usize| {
        let d = v.abs().floor();
        format!("{:0width$}{:011.8}", d as i64, (v.abs() - d) * 60.0)
    };
    let separation_m = 42.5;
    let body = format!(
        "GNGGA,{h:02}{m:02}{s:02}.{ns:09},{},{},{},{},{quality},12,{hdop:.1},{:.4},M,{separation_m},M,,",
        dm(lat_deg, 2),
        if lat_deg >= 0.0 { "N" } else { "S" },
        dm(lon_deg, 3),
        if lon_deg >= 0.0 { "E" } else { "W" },
        height_m - separation_m
    );
    format!("${body}*{:02X}", dovetail::import::nmea::checksum(&body))
}

#[test]
fn nmea_gga_sentences_give_the_fixes_with_the_date_and_hdop_sigmas() {
    let sim = flight().join("sim");
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("csv");
    let config = export(&sim.join("tape.mcap"), &csv);
    let fixes: Vec<_> = bodies(&sim.join("tape.mcap"))
        .into_iter()
        .filter_map(|b| match b {
            Body::GnssFix(f) if f.status.status >= 0 => Some(f),
            _ => None,
        })
        .collect();
    // 2024-06-01 (the simulated start, 1717254000.25 s); a logger's prefix and an RMC line.
    let midnight_ns = 1_717_200_000 * 1_000_000_000;
    let mut log = String::from("$GPRMC,junk*00\n");
    for f in &fixes {
        let t = f.header.stamp.utc().0 - midnight_ns;
        writeln!(log, "12:00:00.000 {}", gga(t, f.latitude, f.longitude, f.altitude, 2, 0.8)).unwrap();
    }
    std::fs::write(csv.join("gnss.nmea"), log).unwrap();
    let text = std::fs::read_to_string(&config).unwrap().replace(
        "file = \"gnss.csv\"\n",
        "file = \"gnss.nmea\"\ndate = \"2024-06-01\"\nuere_m = 0.05\nrequire_checksum = true\n",
    );
    std::fs::write(csv.join("nmea.toml"), text).unwrap();
    let tape = dir.path().join("nmea.mcap");
    let r = import(&csv.join("nmea.toml"), &tape);
    assert_eq!(r["gnss_fixes"].as_u64().unwrap() as usize, fixes.len());
    assert_eq!(r["nmea_skipped_lines"], 1);
    let imported: Vec<_> =
        bodies(&tape).into_iter().filter_map(|b| if let Body::GnssFix(f) = b { Some(f) } else { None }).collect();
    assert_eq!(imported.len(), fixes.len());
    for (a, b) in imported.iter().zip(&fixes) {
        assert_eq!(a.header.stamp, b.header.stamp, "the GGA time of day on the configured date");
        assert_eq!(a.status.status, 2, "quality 2 (DGPS) is differential");
        assert!((a.latitude - b.latitude).abs() < 1e-9 && (a.longitude - b.longitude).abs() < 1e-9);
        assert!((a.altitude - b.altitude).abs() < 1e-4, "{} vs {}", a.altitude, b.altitude);
        let sigma_h = 0.8 * 0.05 / std::f64::consts::SQRT_2;
        assert_eq!(a.position_covariance_type, 1, "HDOP × UERE is approximated");
        assert!((a.position_covariance[0] - sigma_h * sigma_h).abs() < 1e-15);
        assert!((a.position_covariance[8] - (0.8 * 0.05 * 1.5f64).powi(2)).abs() < 1e-15);
    }
}

/// A small import: 10 IMU rows at 50 Hz, 10 INS rows, 1 GNSS fix, and its import file.
fn small(dir: &Path) -> PathBuf {
    let t0 = 1_717_254_000.0;
    let mut imu = String::from("time_s,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z\n");
    let mut ins =
        String::from("time_s,lat_deg,lon_deg,height_m,vel_e_mps,vel_n_mps,vel_u_mps,roll_deg,pitch_deg,heading_deg\n");
    for k in 0..10 {
        let t = t0 + 0.02 * k as f64;
        writeln!(imu, "{t:.2},0.001,0.002,0.003,0.1,0.2,9.8").unwrap();
        writeln!(ins, "{t:.2},60.1,10.2,500,50,0,0,1,2,90").unwrap();
    }
    std::fs::write(dir.join("imu.csv"), imu).unwrap();
    std::fs::write(dir.join("ins.csv"), ins).unwrap();
    std::fs::write(dir.join("gnss.csv"), format!("time_s,lat_deg,lon_deg,height_m\n{t0:.2},60.1,10.2,501.2\n"))
        .unwrap();
    let toml = "[imu]\nfile = \"imu.csv\"\ngyro_unit = \"rad/s\"\naccel_unit = \"m/s2\"\n\
        [gnss]\nfile = \"gnss.csv\"\nlever_arm_m = [0.0, 0.0, 1.2]\nsigma_horizontal_m = 0.05\nsigma_vertical_m = 0.1\n\
        [ins]\nfile = \"ins.csv\"\n";
    std::fs::write(dir.join("import.toml"), toml).unwrap();
    dir.join("import.toml")
}

/// Replaces line `line` (1-based) of `file` by `text`.
fn replace_line(file: &Path, line: usize, text: &str) {
    let mut lines: Vec<String> = std::fs::read_to_string(file).unwrap().lines().map(str::to_string).collect();
    lines[line - 1] = text.to_string();
    std::fs::write(file, lines.join("\n") + "\n").unwrap();
}

#[test]
fn a_small_import_reads_back_clean_and_without_a_solution_the_imu_rows_are_the_epochs() {
    let dir = tempfile::tempdir().unwrap();
    let config = small(dir.path());
    let tape = dir.path().join("tape.mcap");
    let r = import(&config, &tape);
    assert_eq!((r["ins_epochs"].as_u64(), r["gnss_fixes"].as_u64()), (Some(10), Some(1)));
    let o = support::run(&["inspect", tape.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stdout));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("dovetail.import") && text.contains("dovetail.gnss"), "{text}");
    let frame = bodies(&tape);
    let Body::Imu(first) = &frame[0] else { panic!("the INS epoch comes first at a shared stamp") };
    // roll 1°, pitch 2°, heading 90° back through the contract's Euler angles.
    let q = first.orientation;
    let rot = UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z));
    let e = euler_rad(rot.to_rotation_matrix().matrix()).map(f64::to_degrees);
    assert!((e[0] - 1.0).abs() < 1e-12 && (e[1] - 2.0).abs() < 1e-12 && (e[2] - 90.0).abs() < 1e-12, "{e:?}");

    let text = std::fs::read_to_string(&config).unwrap().replace("[ins]\nfile = \"ins.csv\"\n", "");
    std::fs::write(&config, text).unwrap();
    let r = import(&config, &tape);
    assert_eq!((r["ins_epochs"].as_u64(), r["orientation"].as_str()), (Some(10), Some("none")));
    assert!(bodies(&tape).iter().all(|b| matches!(b, Body::Imu(_) | Body::GnssFix(_))));
}

#[test]
fn bad_inputs_are_errors_naming_the_file_line_column_and_what_to_do() {
    /// A case: its name, how it spoils the small import, what the message must contain.
    type Case<'a> = (&'a str, &'a dyn Fn(&Path), &'a [&'a str]);
    let cases: [Case; 7] = [
        (
            "unknown unit",
            &|d| {
                let t = std::fs::read_to_string(d.join("import.toml")).unwrap().replace("\"rad/s\"", "\"dps\"");
                std::fs::write(d.join("import.toml"), t).unwrap();
            },
            &["import.toml", "imu.gyro_unit", "\"dps\"", "deg/s"],
        ),
        (
            "time goes back",
            &|d| replace_line(&d.join("imu.csv"), 5, "1717254000.01,0,0,0,0,0,9.8"),
            &["imu.csv", "line 5", "column `time_s`", "increase", "sort the file"],
        ),
        (
            "missing column",
            &|d| {
                let t = std::fs::read_to_string(d.join("imu.csv")).unwrap().replacen("accel_z", "acc_z", 1);
                std::fs::write(d.join("imu.csv"), t).unwrap();
            },
            &["imu.csv", "no column `accel_z`", "acc_z", "columns"],
        ),
        (
            "NaN",
            &|d| replace_line(&d.join("ins.csv"), 4, "1717254000.06,60.1,10.2,NaN,50,0,0,1,2,90"),
            &["ins.csv", "line 4", "column `height_m`", "not a finite number"],
        ),
        (
            "not a number",
            &|d| replace_line(&d.join("gnss.csv"), 2, "1717254000.00,60.1,x,501.2"),
            &["gnss.csv", "line 2", "column `lon_deg`", "\"x\""],
        ),
        (
            "short row",
            &|d| replace_line(&d.join("imu.csv"), 3, "1717254000.02,0,0"),
            &["imu.csv", "line 3", "one value per header column"],
        ),
        (
            "bad NMEA checksum",
            &|d| {
                let body = "GPGGA,120000.00,6006.000,N,01012.000,E,2,10,0.9,450.0,M,40.0,M,,";
                let good = format!("${body}*{:02X}\n", dovetail::import::nmea::checksum(body));
                let bad = good.replace("450.0", "451.0");
                std::fs::write(d.join("gnss.nmea"), good + &bad).unwrap();
                let t = std::fs::read_to_string(d.join("import.toml"))
                    .unwrap()
                    .replace("file = \"gnss.csv\"\n", "file = \"gnss.nmea\"\ndate = \"2024-06-01\"\n");
                std::fs::write(d.join("import.toml"), t).unwrap();
            },
            &["gnss.nmea", "line 2", "checksum", "does not match", "repair"],
        ),
    ];
    for (name, spoil, expected) in cases {
        let dir = tempfile::tempdir().unwrap();
        let config = small(dir.path());
        spoil(dir.path());
        let e = import_error(&config);
        for s in expected {
            assert!(e.contains(s), "{name}: `{s}` not in: {e}");
        }
    }
    // An NMEA log needs its date.
    let dir = tempfile::tempdir().unwrap();
    let config = small(dir.path());
    let t = std::fs::read_to_string(&config).unwrap().replace("file = \"gnss.csv\"\n", "file = \"gnss.nmea\"\n");
    std::fs::write(&config, t).unwrap();
    assert!(import_error(&config).contains("gnss.date"));
}

#[test]
fn nmea_past_midnight_is_the_next_day_and_an_invalid_fix_is_a_no_fix() {
    let dir = tempfile::tempdir().unwrap();
    let config = small(dir.path());
    let day_ns: i64 = 86_400 * 1_000_000_000;
    let log = [
        gga(day_ns - 500_000_000, 60.1, 10.2, 501.0, 4, 0.7),
        gga(500_000_000, 60.1, 10.2, 501.0, 0, 0.7),
        gga(1_500_000_000, -33.5, -70.25, 501.0, 1, 0.7),
    ]
    .join("\r\n");
    std::fs::write(dir.path().join("gnss.nmea"), log).unwrap();
    let t = std::fs::read_to_string(&config)
        .unwrap()
        .replace("file = \"gnss.csv\"\n", "file = \"gnss.nmea\"\ndate = \"2024-05-31\"\n");
    std::fs::write(&config, t).unwrap();
    let tape = dir.path().join("tape.mcap");
    let r = import(&config, &tape);
    assert_eq!((r["gnss_fixes"].as_u64(), r["gnss_no_fix"].as_u64()), (Some(2), Some(1)));
    let fixes: Vec<_> =
        bodies(&tape).into_iter().filter_map(|b| if let Body::GnssFix(f) = b { Some(f) } else { None }).collect();
    let midnight_s = 1_717_200_000; // 2024-06-01T00:00:00Z
    assert_eq!(fixes[0].header.stamp.utc().0, midnight_s * 1_000_000_000 - 500_000_000);
    assert_eq!(fixes[1].header.stamp.utc().0, midnight_s * 1_000_000_000 + 500_000_000);
    assert_eq!(fixes.iter().map(|f| f.status.status).collect::<Vec<_>>(), [2, -1, 0]);
    assert!((fixes[2].latitude + 33.5).abs() < 1e-12 && (fixes[2].longitude + 70.25).abs() < 1e-12);
    assert_eq!(fixes[0].position_covariance_type, 0, "no uere_m: the configured sigmas apply");
}

#[test]
fn a_logger_s_imu_and_gnss_alone_are_processed_with_the_raw_imu_and_an_alignment_from_the_gnss() {
    // The raw IMU and the GNSS fixes of the simulated flight, no INS solution: the tape has
    // nothing to start from but the fixes, and `--ins raw --align gnss` must still give the
    // flight to centimetres.
    let sim = flight().join("sim");
    let dir = tempfile::tempdir().unwrap();
    let config = export(&sim.join("tape.mcap"), &dir.path().join("csv"));
    let text = std::fs::read_to_string(&config).unwrap().replace("[ins]\nfile = \"ins.csv\"\n", "");
    std::fs::write(&config, text).unwrap();
    let tape = dir.path().join("imu-gnss.mcap");
    let report = import(&config, &tape);
    assert_eq!(report["orientation"], "none", "{report}");
    let out = dir.path().join("raw");
    let truth = sim.join("truth.parquet");
    let args =
        |align: &str| super::robust::process_output_with(&tape, &truth, &out, &["--ins", "raw", "--align", align]);
    // Without a recorded solution there is nothing to start from but the GNSS: said so.
    let o = args("recorded");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("imu-gnss.mcap") && stderr.contains("--align gnss"), "{stderr}");
    let o = args("gnss");
    assert!(matches!(o.status.code(), Some(0) | Some(3)), "{}", String::from_utf8_lossy(&o.stderr));
    let r = support::json_stdout(&o);
    let c = &r["truth"]["comparison"];
    let f = super::robust::f;
    eprintln!(
        "IMU + GNSS alone, --ins raw --align gnss: horizontal {:.4} m, up {:.4} m, roll/pitch/heading {:.5}/{:.5}/{:.5}°",
        f(&c["horizontal_rms_m"]),
        f(&c["rms"][2]),
        f(&c["rms"][3]),
        f(&c["rms"][4]),
        f(&c["rms"][5])
    );
    assert_eq!(r["counts"]["fixes_rejected"], 0, "{}", r["gating"]["rejected"]);
    assert!(f(&c["horizontal_rms_m"]) <= 0.08 && f(&c["rms"][2]) <= 0.1, "{c}");
    assert!(f(&c["rms"][3]) <= 0.0025 && f(&c["rms"][4]) <= 0.0025 && f(&c["rms"][5]) <= 0.005, "{c}");
}
