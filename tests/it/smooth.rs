//! The trajectory stage (issue 8) on synthetic survey tapes built here from a known truth:
//! rows and 180° turns at 70 m/s, 50 Hz INS carrying a sample of the LASERNAV II extended
//! error model in its strapdown form (the same model and baro-inertial loop `dovetail::sim`
//! uses, propagated knot to knot every second with Φ = e^(FΔ), F at mid-step), 1 Hz
//! post-processed DGPS fixes (5 cm / 8 cm per axis, 25% of the variance a 300-s Gauss–Markov
//! process, 75% white) stamped 7 ms off the INS grid, a 60-s dropout of no-fix messages and
//! three 10-m outliers; and a 30-minute survey from the simulator itself. Seeds are fixed.

use std::path::Path;

use dovetail::geo::frames::{enu_from_flu_of_euler_rad, euler_rad_of_enu_from_flu, metres_per_rad};
use dovetail::ins::extended::{ExtendedModel, NavPoint3, VerticalConfig};
use dovetail::ins::params::LasernavParams;
use dovetail::ins::state::*;
use dovetail::ins::{EARTH_RADIUS_M, GRAVITY_MPS2};
use dovetail::kf::expm::Method;
use dovetail::tape::metadata::GnssConfig;
use dovetail::tape::{
    Body, Header, Imu, NavSatFix, NavSatStatus, Quaternion, TapeMetadata, TapeWriter, Twist, TwistStamped, Vector3,
    WriterOptions,
};
use dovetail::time::UtcNs;
use nalgebra::{DMatrix, DVector, Rotation3, UnitQuaternion, Vector3 as V3};
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use rand_pcg::Pcg64;

use crate::support;

const RATE_HZ: f64 = 50.0;
const SPEED_MPS: f64 = 70.0;
const LAT0_DEG: f64 = 35.0;
const LON0_DEG: f64 = -117.0;
const H0_M: f64 = 1500.0;
const START_NS: i64 = 1_700_000_000_000_000_000;

struct Flight {
    duration_s: f64,
    gnss: bool,
    dropout_s: Option<(f64, f64)>,
    outliers_s: Vec<f64>,
    seed: u64,
}

/// Heading (rad, clockwise from north) and turn rate at time t: 150-s rows east and west
/// joined by 60-s right-hand 180° turns.
fn heading_at(t: f64) -> (f64, f64) {
    let (row, turn) = (150.0, 60.0);
    let period = 2.0 * (row + turn);
    let k = (t / period).floor();
    let u = t - k * period;
    let rate = std::f64::consts::PI / turn;
    let h0 = std::f64::consts::FRAC_PI_2;
    if u < row {
        (h0, 0.0)
    } else if u < row + turn {
        (h0 + rate * (u - row), rate)
    } else if u < 2.0 * row + turn {
        (h0 + std::f64::consts::PI, 0.0)
    } else {
        (h0 + std::f64::consts::PI + rate * (u - 2.0 * row - turn), rate)
    }
}

struct Epoch {
    lat: f64,
    lon: f64,
    h: f64,
    v: V3<f64>,
    r: nalgebra::Matrix3<f64>,
    f_enu: V3<f64>,
    roll: f64,
    heading: f64,
}

fn truth(n: usize) -> Vec<Epoch> {
    let dt = 1.0 / RATE_HZ;
    let (mut e, mut nn) = (0.0, 0.0);
    let (m_lat, m_lon) = metres_per_rad(LAT0_DEG.to_radians(), H0_M);
    (0..n)
        .map(|k| {
            let t = k as f64 * dt;
            let (h, w) = heading_at(t);
            let v = V3::new(SPEED_MPS * h.sin(), SPEED_MPS * h.cos(), 0.0);
            if k > 0 {
                let (hp, _) = heading_at(t - dt);
                e += 0.5 * dt * SPEED_MPS * (h.sin() + hp.sin());
                nn += 0.5 * dt * SPEED_MPS * (h.cos() + hp.cos());
            }
            let roll = (SPEED_MPS * w / GRAVITY_MPS2).atan();
            // Centripetal acceleration points right of the track (w > 0: turning right). The
            // specific force is the physics of a flight over the rotating Earth: f = a +
            // (2ω_ie + ω_en) × v − g, with normal gravity, so that the vertical channel of the
            // tape is kinematically consistent (the smoother reads the INS's loop from it).
            let right = V3::new(h.cos(), -h.sin(), 0.0);
            let lat = LAT0_DEG.to_radians() + nn / m_lat;
            let omega = 7.292_115e-5;
            let w_ie = V3::new(0.0, omega * lat.cos(), omega * lat.sin());
            let n_h = m_lon / LAT0_DEG.to_radians().cos();
            let w_en = V3::new(-v.y / m_lat, v.x / n_h, v.x * lat.tan() / n_h);
            let g = dovetail::geo::normal_gravity_mps2(lat, H0_M);
            let f_enu = right * (SPEED_MPS * w) + (2.0 * w_ie + w_en).cross(&v) + V3::new(0.0, 0.0, g);
            Epoch {
                lat: LAT0_DEG.to_radians() + nn / m_lat,
                lon: LON0_DEG.to_radians() + e / m_lon,
                h: H0_M,
                v,
                r: enu_from_flu_of_euler_rad(roll, 0.0, h),
                f_enu,
                roll,
                heading: h,
            }
        })
        .collect()
}

/// INS error states at every epoch: the simulator's model (extended + baro loop), knots 1 s.
fn ins_errors(tr: &[Epoch], rng: &mut Pcg64) -> Vec<DVector<f64>> {
    let params = LasernavParams::builtin();
    let model =
        ExtendedModel::new(&params, VerticalConfig { height_p0_m: 1.0, v_up_p0_mps: 0.01, ..Default::default() });
    let (w, zeta) = (0.05, 0.7);
    let (k1, k2) = (2.0 * zeta * w, w * w + 2.0 * GRAVITY_MPS2 / EARTH_RADIUS_M);
    let point = |e: &Epoch| NavPoint3 {
        lat_rad: e.lat,
        lon_rad: e.lon,
        height_m: e.h,
        v_enu_mps: e.v.into(),
        f_enu_mps2: e.f_enu.into(),
        enu_from_body: Some(e.r),
    };
    // A strapdown INS after a levelling alignment: body-fixed biases, tilts correlated with them.
    let p0 = model.p0_levelled(&point(&tr[0]), 1.0, 0.01, 0.06e-3, 0.3e-3);
    let l = p0.clone().cholesky().unwrap().l();
    let mut x = &l * DVector::from_fn(N16, |_, _| rng.sample::<f64, _>(StandardNormal));
    let (g, qc) = model.noise();
    // Knots every second, F at the middle of each step (F at its start lags the turning
    // specific force by half a step and biases the heading the smoother recovers by ~0.002°).
    let per = RATE_HZ as usize;
    let dt = per as f64 / RATE_HZ;
    let mut knots = vec![x.clone()];
    for k in (0..tr.len()).step_by(per) {
        let mut f = model.f(&point(&tr[(k + per / 2).min(tr.len() - 1)])).unwrap();
        f[(HEIGHT, HEIGHT)] -= k1;
        f[(HEIGHT, BARO_BIAS)] += k1;
        f[(VU, HEIGHT)] -= k2;
        f[(VU, BARO_BIAS)] += k2;
        let phi = dovetail::kf::discretize::transition(&f, dt, Method::Pade).unwrap();
        let wv = DVector::from_fn(qc.nrows(), |i, _| (qc[(i, i)] * dt).sqrt() * rng.sample::<f64, _>(StandardNormal));
        x = &phi * &x + (DMatrix::identity(N16, N16) + &f * (0.5 * dt)) * &g * wv;
        knots.push(x.clone());
    }
    (0..tr.len())
        .map(|m| {
            let (k, u) = (m / per, (m % per) as f64 / per as f64);
            &knots[k] * (1.0 - u) + &knots[k + 1] * u
        })
        .collect()
}

fn v(a: V3<f64>) -> Vector3 {
    Vector3 { x: a.x, y: a.y, z: a.z }
}

/// Writes tape.mcap and truth.csv into `dir`; returns the unaided INS's attitude RMS (deg).
fn write_flight(dir: &Path, fl: &Flight) -> [f64; 3] {
    let n = (fl.duration_s * RATE_HZ) as usize + 1;
    let tr = truth(n);
    let mut rng = Pcg64::seed_from_u64(fl.seed);
    let xs = ins_errors(&tr, &mut rng);
    let lever = V3::new(0.0, 0.0, 1.2);
    let (sh, sv) = (0.05, 0.08);
    let meta = TapeMetadata {
        gnss: Some(GnssConfig { lever_arm_m: lever.into(), sigma_horizontal_m: sh, sigma_vertical_m: sv }),
        ..Default::default()
    };
    let mut w = TapeWriter::create(&dir.join("tape.mcap"), &WriterOptions::default(), &meta).unwrap();
    let mut csv = String::from(
        "time_s,lat_deg,lon_deg,height_m,vel_e_mps,vel_n_mps,vel_u_mps,roll_deg,pitch_deg,heading_deg,\
         sigma_e_m,sigma_n_m,sigma_u_m,sigma_roll_deg,sigma_pitch_deg,sigma_heading_deg,gnss_used\n",
    );
    let dt_ns = (1e9 / RATE_HZ) as i64;
    let tau = 300.0;
    let mut gm = [0.0f64; 3];
    let sig = [sh, sh, sv];
    for (k, gmk) in gm.iter_mut().enumerate() {
        *gmk = sig[k] * 0.25f64.sqrt() * rng.sample::<f64, _>(StandardNormal);
    }
    let mut ins_err = [0.0f64; 3];
    for (m, (e, x)) in tr.iter().zip(&xs).enumerate() {
        let t = UtcNs(START_NS + m as i64 * dt_ns);
        let psi = V3::new(x[PSI_E], x[PSI_N], x[PSI_A]);
        let r_ins = Rotation3::new(-psi).matrix() * e.r;
        let q = UnitQuaternion::from_matrix(&r_ins);
        let f_body = e.r.transpose() * e.f_enu + V3::new(x[ACC_E], x[ACC_N], x[ACC_U]);
        let imu = Imu {
            header: Header::at(t, "imu"),
            orientation: Quaternion { x: q.i, y: q.j, z: q.k, w: q.w },
            angular_velocity: v(e.r.transpose() * V3::new(0.0, 0.0, -heading_at(m as f64 / RATE_HZ).1)),
            linear_acceleration: v(f_body),
            ..Default::default()
        };
        w.write(&Body::Imu(imu)).unwrap();
        let fix = NavSatFix {
            header: Header::at(t, "imu"),
            latitude: (e.lat + x[LAT]).to_degrees(),
            longitude: (e.lon + x[LON]).to_degrees(),
            altitude: e.h + x[HEIGHT],
            ..Default::default()
        };
        w.write(&Body::InsFix(fix)).unwrap();
        let vel = TwistStamped {
            header: Header::at(t, "enu"),
            twist: Twist { linear: v(e.v + V3::new(x[VE], x[VN], x[VU])), ..Default::default() },
        };
        w.write(&Body::InsVelocity(vel)).unwrap();
        let [r0, p0, h0] = euler_rad_of_enu_from_flu(&r_ins);
        let d = |a: f64, b: f64| ((a - b).to_degrees() + 180.0).rem_euclid(360.0) - 180.0;
        for (s, dv) in ins_err.iter_mut().zip([d(r0, e.roll), d(p0, 0.0), d(h0, e.heading)]) {
            *s += dv * dv;
        }
        csv.push_str(&format!(
            "{:.9},{:.12},{:.12},{:.6},{},{},{},{:.12},0,{:.12},0,0,0,0,0,0,false\n",
            t.as_secs_f64(),
            e.lat.to_degrees(),
            e.lon.to_degrees(),
            e.h,
            e.v.x,
            e.v.y,
            e.v.z,
            e.roll.to_degrees(),
            e.heading.to_degrees().rem_euclid(360.0)
        ));
        // GNSS at 1 Hz, 7 ms after the INS epoch at each whole second.
        if fl.gnss && m % RATE_HZ as usize == 0 && m + 1 < tr.len() {
            let ts = m as f64 / RATE_HZ + 0.007;
            let a = &tr[m];
            let b = &tr[m + 1];
            let u = 0.007 * RATE_HZ;
            let lat = a.lat + (b.lat - a.lat) * u;
            let lon = a.lon + (b.lon - a.lon) * u;
            let arm = a.r * lever;
            let phi = (-1.0f64 / tau).exp();
            let mut err = [0.0; 3];
            for k in 0..3 {
                let s_gm = sig[k] * 0.25f64.sqrt();
                gm[k] = phi * gm[k] + s_gm * (1.0 - phi * phi).sqrt() * rng.sample::<f64, _>(StandardNormal);
                err[k] = gm[k] + sig[k] * 0.75f64.sqrt() * rng.sample::<f64, _>(StandardNormal);
            }
            if fl.outliers_s.iter().any(|o| (o - ts).abs() < 0.5) {
                err[0] += 10.0;
                err[1] -= 10.0;
            }
            let (m_lat, m_lon) = metres_per_rad(lat, a.h);
            let dropped = fl.dropout_s.is_some_and(|(s, e)| ts >= s && ts < e);
            let mut cov = [0.0; 9];
            cov[0] = sh * sh;
            cov[4] = sh * sh;
            cov[8] = sv * sv;
            let fix = NavSatFix {
                header: Header::at(UtcNs(START_NS + (ts * 1e9).round() as i64), "gnss"),
                status: NavSatStatus {
                    status: if dropped { NavSatStatus::STATUS_NO_FIX } else { NavSatStatus::STATUS_GBAS_FIX },
                    service: 1,
                },
                latitude: if dropped { 0.0 } else { (lat + (arm.y + err[1]) / m_lat).to_degrees() },
                longitude: if dropped { 0.0 } else { (lon + (arm.x + err[0]) / m_lon).to_degrees() },
                altitude: if dropped { 0.0 } else { a.h + arm.z + err[2] },
                position_covariance: cov,
                position_covariance_type: 2,
            };
            w.write(&Body::GnssFix(fix)).unwrap();
        }
    }
    w.finish().unwrap();
    std::fs::write(dir.join("truth.csv"), csv).unwrap();
    ins_err.map(|s| (s / tr.len() as f64).sqrt())
}

#[test]
fn a_30_minute_survey_is_smoothed_to_centimetres_and_honest_sigmas() {
    let dir = tempfile::tempdir().unwrap();
    let fl = Flight {
        duration_s: 1800.0,
        gnss: true,
        dropout_s: Some((700.0, 760.0)),
        outliers_s: vec![300.0, 901.0, 1500.0],
        seed: 8,
    };
    let ins_rms = write_flight(dir.path(), &fl);
    let out = dir.path().join("out");
    let (tape, truth) = (dir.path().join("tape.mcap"), dir.path().join("truth.csv"));
    let (o, r) = process_with_truth(&tape, &truth, &out);
    assert_eq!(
        o.status.code(),
        Some(3),
        "gap bridged and outliers rejected are data loss: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let (rms, hor, nees) = truth_figures(&r);
    eprintln!("rms e/n/u m {:?} horizontal {hor:.4}; r/p/h deg {:?}; unaided INS r/p/h deg {ins_rms:?}; NEES in band {nees:.3}",
        &rms[..3], &rms[3..]);
    eprintln!("consistency {}; innovations {}", r["consistency"], r["innovations"]);
    // The issue's bounds. Measured (seeds 1–4 and 8): horizontal 2.5–3.4 cm, vertical 6.1–6.4 cm,
    // roll/pitch ≈ 0.00012°, heading 0.0005–0.0008°, NEES in band 94.5–97.7 %. The fixes are
    // 5 cm / 8 cm per axis, a quarter of the variance a 300-s Gauss–Markov process (the
    // simulator's post-processed DGPS), which bounds what any smoother can reach.
    assert!(hor <= 0.05, "horizontal RMS {hor} m");
    assert!(rms[2] <= 0.08, "vertical RMS {} m", rms[2]);
    assert!(rms[3] <= 0.0025 && rms[4] <= 0.0025, "roll/pitch RMS {:?} deg", &rms[3..5]);
    assert!(rms[5] <= 0.005, "heading RMS {} deg", rms[5]);
    // The smoother improves the attitude, not only the position: every angle at most half of
    // the unaided INS's own error on this tape (the biases are body-fixed, so the turns separate
    // tilt from accelerometer bias and make the azimuth observable).
    for k in 0..3 {
        assert!(rms[3 + k] <= 0.5 * ins_rms[k], "attitude {k}: smoothed {} vs unaided {}", rms[3 + k], ins_rms[k]);
    }
    assert!(nees >= 0.9, "NEES in band on {nees} of epochs");
    assert_eq!(r["consistency"]["smoothed_variance_above_filtered_nodes"], 0);
    // The gap is listed, and the error inside it stays within 3σ.
    let gaps = r["gaps"].as_array().unwrap();
    assert!(gaps.iter().any(|g| (g["duration_s"].as_f64().unwrap() - 61.0).abs() < 1.5), "{gaps:?}");
    // The outliers are rejected and listed.
    let rej = r["gating"]["rejected"].as_array().unwrap();
    assert_eq!(rej.len(), 3, "{rej:?}");
    for (o, t) in rej.iter().zip(&fl.outliers_s) {
        let ts = o["time_s"].as_f64().unwrap() - START_NS as f64 * 1e-9;
        assert!((ts - t.round()).abs() < 0.5, "rejected at {ts}, outlier at {t}");
    }
    // Inside the gap: |error| ≤ 3σ for every position component (from the CSV table).
    let traj = dovetail::smooth::truth::read(&out.join("trajectory.parquet")).unwrap();
    let truth_t = dovetail::smooth::truth::read(&truth).unwrap();
    let cmp = dovetail::smooth::truth::compare(&traj, &truth_t);
    let sig = super::robust::sigmas(&out.join("trajectory.parquet"));
    let mut inside = 0;
    for (&i, (t, e)) in cmp.rows.iter().zip(&cmp.errors) {
        let ts = t - START_NS as f64 * 1e-9;
        if (700.0..760.0).contains(&ts) {
            inside += 1;
            for k in 0..3 {
                assert!(e[k].abs() <= 3.0 * sig[k][i], "at {ts:.2} s component {k}: {} > 3·{}", e[k], sig[k][i]);
            }
        }
    }
    assert!(inside > 2000);
    for f in [
        "trajectory.sbet",
        "trajectory.smrmsg",
        "trajectory.sbet.json",
        "report.json",
        "report.html",
        "sigma_position.png",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    check_sbet_with_numpy(&out, traj.len());
    // compare: the same figures from the CLI.
    let o =
        support::run(&["compare", out.join("trajectory.parquet").to_str().unwrap(), truth.to_str().unwrap(), "--json"]);
    let j = support::json_stdout(&o);
    assert!((j["heading_deg"]["rms"].as_f64().unwrap() - rms[5]).abs() < 1e-9);
}

/// `dovetail process TAPE --out OUT --truth TRUTH --json`: the output and the report.
fn process_with_truth(tape: &Path, truth: &Path, out: &Path) -> (std::process::Output, serde_json::Value) {
    let o = super::robust::process_output(tape, truth, out, "gnss");
    let r = support::json_stdout(&o);
    (o, r)
}

/// From a report against truth: RMS per component (e, n, u m; roll, pitch, heading deg),
/// horizontal RMS (m) and the fraction of epochs with NEES inside its 95 % band.
fn truth_figures(r: &serde_json::Value) -> (Vec<f64>, f64, f64) {
    let c = &r["truth"]["comparison"];
    let rms = (0..6).map(|i| c["rms"][i].as_f64().unwrap()).collect();
    (rms, c["horizontal_rms_m"].as_f64().unwrap(), r["truth"]["nees"]["fraction_in_band"].as_f64().unwrap())
}

/// Reads the SBET and smrmsg back with numpy and PDAL readers.sbet's dtype (17 named
/// little-endian doubles: time, lat, lon, alt, x/y/z velocity, roll, pitch, heading, wander,
/// x/y/z acceleration, x/y/z body angular rate) and checks them against the parquet table.
fn check_sbet_with_numpy(out: &Path, rows: usize) {
    let Some(py) = support::python() else { return };
    let code = r#"
import sys, json, numpy as np
d = sys.argv[1]
names = ['GpsTime','Y','X','Z','XVelocity','YVelocity','ZVelocity','Roll','Pitch','Azimuth','WanderAngle',
         'XBodyAccel','YBodyAccel','ZBodyAccel','XBodyAngRate','YBodyAngRate','ZBodyAngRate']
sbet = np.fromfile(d + '/trajectory.sbet', dtype=np.dtype([(n, '<f8') for n in names]))
rms = np.fromfile(d + '/trajectory.smrmsg', dtype=np.dtype([(n, '<f8') for n in
      ['time','north','east','down','vnorth','veast','vdown','roll','pitch','heading']]))
print(json.dumps({'n': int(sbet.size), 'nr': int(rms.size), 'lat0': float(np.degrees(sbet['Y'][0])),
  'lon0': float(np.degrees(sbet['X'][0])), 'h0': float(sbet['Z'][0]), 'dt': float(np.median(np.diff(sbet['GpsTime']))),
  'heading0': float(np.degrees(sbet['Azimuth'][0])), 'sig_n0': float(rms['north'][0]), 'same_t': bool(np.all(sbet['GpsTime']==rms['time'])),
  'wander': float(np.abs(sbet['WanderAngle']).max())}))
"#;
    let s = support::run_python(&py, code, &[out.to_str().unwrap()]);
    let j: serde_json::Value = serde_json::from_str(s.trim()).unwrap();
    assert_eq!(j["n"].as_u64().unwrap() as usize, rows);
    assert_eq!(j["nr"].as_u64().unwrap() as usize, rows);
    assert!(
        (j["lat0"].as_f64().unwrap() - LAT0_DEG).abs() < 1e-4 && (j["lon0"].as_f64().unwrap() - LON0_DEG).abs() < 1e-4
    );
    assert!((j["h0"].as_f64().unwrap() - H0_M).abs() < 5.0);
    assert!((j["dt"].as_f64().unwrap() - 0.02).abs() < 1e-6);
    assert!((j["heading0"].as_f64().unwrap() - 90.0).abs() < 0.1);
    assert!(j["same_t"].as_bool().unwrap() && j["wander"].as_f64().unwrap() == 0.0);
    assert!(j["sig_n0"].as_f64().unwrap() > 0.0);
}

#[test]
fn a_tape_without_gnss_processes_with_a_warning_growing_sigmas_and_exit_3() {
    let dir = tempfile::tempdir().unwrap();
    let fl = Flight { duration_s: 300.0, gnss: false, dropout_s: None, outliers_s: vec![], seed: 3 };
    write_flight(dir.path(), &fl);
    let out = dir.path().join("out");
    let o = support::run(&[
        "process",
        dir.path().join("tape.mcap").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(3), "{}", String::from_utf8_lossy(&o.stderr));
    let r = support::json_stdout(&o);
    assert!(
        r["warnings"].as_array().unwrap().iter().any(|w| w.as_str().unwrap().contains("no GNSS")),
        "{}",
        r["warnings"]
    );
    let s = super::robust::sigmas(&out.join("trajectory.parquet"));
    let n = s[0].len();
    assert!(
        s[0][n - 1] > 1.5 * s[0][n / 10] && s[1][n - 1] > s[1][n / 10],
        "sigmas must grow: {} {}",
        s[0][n / 10],
        s[0][n - 1]
    );
}

/// RMS roll, pitch, heading error (deg) of the tape's own INS attitude against the truth table,
/// epoch by epoch (the simulator writes one truth row per INS epoch).
fn unaided_attitude_rms(tape: &Path, truth: &Path) -> [f64; 3] {
    let ing = dovetail::smooth::ingest::Ingested::read(tape).unwrap();
    let t = dovetail::smooth::truth::read(truth).unwrap();
    assert_eq!(ing.epochs.len(), t.len());
    let mut sum = [0.0; 3];
    for (k, e) in ing.epochs.iter().enumerate() {
        let row = &t.rows[k];
        assert!((e.t.as_secs_f64() - row.time_s).abs() < 1e-6);
        let got = euler_rad_of_enu_from_flu(&dovetail::smooth::model::enu_from_flu(e));
        for j in 0..3 {
            let want = [row.roll_deg, row.pitch_deg, row.heading_deg][j];
            let d = (got[j].to_degrees() - want + 180.0).rem_euclid(360.0) - 180.0;
            sum[j] += d * d;
        }
    }
    sum.map(|s| (s / t.len() as f64).sqrt())
}

#[test]
fn the_simulators_30_minute_survey_meets_the_accuracy_targets_with_honest_sigmas() {
    // The real simulator (`dovetail simulate`): the recommended 10 km design's first rows and
    // 3-minute turns after a minute of transit, post-processed DGPS (5 cm / 8 cm per axis) with a
    // 60-s no-fix dropout, a LASERNAV II strapdown INS; a token scanner keeps the tape small.
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("survey.toml");
    std::fs::write(
        &scenario,
        format!(
            "plan = {:?}\nname = \"30-minute survey\"\n[flight]\ntransit_in_s = 60.0\nduration_s = 1800.0\n\
             [gnss]\ndropouts = [[700.0, 760.0]]\n[scanner]\npixels = 8\nline_rate_hz = 1.0\n",
            support::repo_file("pipelines/plan-approx-10x10-gps.toml")
        ),
    )
    .unwrap();
    let sim = dir.path().join("sim");
    let o = support::run(&["simulate", scenario.to_str().unwrap(), "--seed", "7", "--out", sim.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (tape, truth) = (sim.join("tape.mcap"), sim.join("truth.parquet"));
    let out = dir.path().join("out");
    let (o, r) = process_with_truth(&tape, &truth, &out);
    assert_eq!(o.status.code(), Some(3), "the dropout is data loss: {}", String::from_utf8_lossy(&o.stderr));
    let (rms, hor, nees) = truth_figures(&r);
    let ins = unaided_attitude_rms(&tape, &truth);
    eprintln!(
        "simulator tape: horizontal {hor:.4} m, up {:.4} m, r/p/h {:?} deg; unaided {ins:?}; NEES {nees:.3}; velocity {}",
        rms[2],
        &rms[3..],
        r["truth"]["comparison"]["velocity_rms_mps"]
    );
    // Measured on seed 7 (strapdown INS since issue 14): see the closing note of issue 14.
    assert!(hor <= 0.05 && rms[2] <= 0.08, "position RMS horizontal {hor} m, vertical {} m", rms[2]);
    assert!(rms[3] <= 0.0025 && rms[4] <= 0.0025 && rms[5] <= 0.005, "attitude RMS {:?} deg", &rms[3..]);
    // Half the unaided INS's error, or within 3σ of what the smoother reports it cannot tell
    // (a body-fixed tilt against the accelerometer bias and misalignment; `robust::check`).
    let sigma = super::robust::attitude_sigmas(&out.join("trajectory.parquet"));
    for k in 0..3 {
        let bound = (0.5 * ins[k]).max(3.0 * sigma[k]);
        assert!(rms[3 + k] <= bound, "attitude {k}: smoothed {} vs unaided {}, σ {}", rms[3 + k], ins[k], sigma[k]);
    }
    assert!(nees >= 0.9, "NEES in band on {nees} of epochs");
    let gaps = r["gaps"].as_array().unwrap();
    assert!(gaps.iter().any(|g| (g["duration_s"].as_f64().unwrap() - 61.0).abs() < 1.5), "{gaps:?}");
}

/// The simulator's sample plan (two 2 km rows at 500 ft, 3-minute turn, 9 surveyed
/// retroreflectors on the row borders) flown WITHOUT GNSS (seed 3, `[gnss] mode = "none"`):
/// the tape, truth and survey, simulated once for the retroreflector-aiding tests.
fn no_gnss_two_rows() -> &'static (tempfile::TempDir, std::path::PathBuf) {
    static FIXTURE: std::sync::OnceLock<(tempfile::TempDir, std::path::PathBuf)> = std::sync::OnceLock::new();
    FIXTURE.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        std::fs::copy(support::repo_file("pipelines/plan-sample-2rows.toml"), dir.path().join("plan.toml")).unwrap();
        let scenario = dir.path().join("scenario.toml");
        std::fs::write(
            &scenario,
            "plan = \"plan.toml\"\nname = \"Two rows, no GNSS\"\n[flight]\ntransit_in_s = 20.0\ntransit_out_s = 10.0\n\
             [gnss]\nmode = \"none\"\n",
        )
        .unwrap();
        let sim = dir.path().join("sim");
        let o = support::run(&["simulate", scenario.to_str().unwrap(), "--seed", "3", "--out", sim.to_str().unwrap()]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        (dir, sim)
    })
}

/// `dovetail process` of the no-GNSS tape with `aid` (and `--survey SURVEY` when given), against
/// truth: exit code and report.
fn process_aided(sim: &Path, out: &Path, aid: &str, survey: Option<&Path>) -> (Option<i32>, serde_json::Value) {
    let mut args = vec![
        "process".to_string(),
        sim.join("tape.mcap").display().to_string(),
        "--out".into(),
        out.display().to_string(),
        "--truth".into(),
        sim.join("truth.parquet").display().to_string(),
        "--aid".into(),
        aid.into(),
        "--json".into(),
    ];
    if let Some(s) = survey {
        args.extend(["--survey".to_string(), s.display().to_string()]);
    }
    let o = support::dovetail().args(&args).output().unwrap();
    (o.status.code(), support::json_stdout(&o))
}

/// Horizontal error (m) and its normalized square (e_E/σ_E)² + (e_N/σ_N)² of a trajectory
/// against truth at stamp `t`.
fn horizontal_error_at(
    traj: &dovetail::georef::TrajectoryTable,
    sig: &[Vec<f64>; 3],
    truth: &dovetail::georef::TrajectoryTable,
    t: f64,
) -> (f64, f64) {
    use dovetail::georef::PoseSource;
    let (a, b) = (traj.pose_at(t).unwrap().position, truth.pose_at(t).unwrap().position);
    let (m_lat, m_lon) = metres_per_rad(b.lat_deg.to_radians(), b.height_m);
    let (de, dn) = ((a.lon_deg - b.lon_deg).to_radians() * m_lon, (a.lat_deg - b.lat_deg).to_radians() * m_lat);
    let k = traj.time_s.partition_point(|&x| x <= t).saturating_sub(1);
    (de.hypot(dn), (de / sig[0][k]).powi(2) + (dn / sig[1][k]).powi(2))
}

#[test]
fn retroreflector_aiding_without_gnss_pins_the_trajectory_with_honest_sigmas() {
    use dovetail::georef::TrajectoryTable;
    let (_dir, sim) = no_gnss_two_rows();
    let work = tempfile::tempdir().unwrap();
    let (ins_dir, retro_dir) = (work.path().join("ins"), work.path().join("retro"));
    let (code_ins, r_ins) = process_aided(sim, &ins_dir, "none", None);
    assert_eq!(code_ins, Some(0), "{r_ins}");
    let (code, r) = process_aided(sim, &retro_dir, "retro", Some(&sim.join("retro.csv")));
    assert_eq!(code, Some(0), "{}", r["warnings"]);
    let a = &r["retro_aiding"];
    let applied = a["applied"].as_u64().unwrap();
    let times: Vec<f64> = a["fixes"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["accepted"].as_bool().unwrap())
        .map(|f| f["time_s"].as_f64().unwrap())
        .collect();
    let truth = TrajectoryTable::read(&sim.join("truth.parquet")).unwrap();
    let (t_ins, t_retro) = (
        TrajectoryTable::read(&ins_dir.join("trajectory.parquet")).unwrap(),
        TrajectoryTable::read(&retro_dir.join("trajectory.parquet")).unwrap(),
    );
    let (s_ins, s_retro) = (
        super::robust::sigmas(&ins_dir.join("trajectory.parquet")),
        super::robust::sigmas(&retro_dir.join("trajectory.parquet")),
    );
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let at = |traj, sig, ts: &[f64]| -> (Vec<f64>, Vec<f64>) {
        ts.iter().map(|&t| horizontal_error_at(traj, sig, &truth, t)).unzip()
    };
    // Over the rows: every 70th scanner line (one a second) of the tape.
    let tape = dovetail::tape::Tape::open(&sim.join("tape.mcap"), &Default::default()).unwrap();
    let lines: Vec<f64> = tape
        .messages()
        .unwrap()
        .filter(|m| matches!(m.body, Body::ScannerLine(_)))
        .map(|m| m.stamp.as_secs_f64())
        .step_by(70)
        .collect();
    let (e_ins_fix, _) = at(&t_ins, &s_ins, &times);
    let (e_fix, q_fix) = at(&t_retro, &s_retro, &times);
    let (e_ins_rows, _) = at(&t_ins, &s_ins, &lines);
    let (e_rows, q_rows) = at(&t_retro, &s_retro, &lines);
    let nees_fix = q_fix.iter().sum::<f64>() / q_fix.len() as f64;
    let nees_rows = q_rows.iter().sum::<f64>() / q_rows.len() as f64;
    let (rms_ins, _, _) = truth_figures(&r_ins);
    let (rms_retro, _, nees_band) = truth_figures(&r);
    eprintln!(
        "no GNSS, --aid retro: {applied} sightings applied (passes {}), NIS mean {:.2}; horizontal error at the \
         sightings {:.3} m RMS (INS only {:.2} m), over the rows {:.3} m (INS only {:.2} m); normalized horizontal \
         error² (2 dof) at the sightings {nees_fix:.2}, over the rows {nees_rows:.2}; whole tape RMS e/n/u \
         {:.3}/{:.3}/{:.3} m (INS only {:.2}/{:.2}/{:.2} m), NEES in band {nees_band:.3}",
        a["passes"],
        a["nis_mean"].as_f64().unwrap(),
        rms(&e_fix),
        rms(&e_ins_fix),
        rms(&e_rows),
        rms(&e_ins_rows),
        rms_retro[0],
        rms_retro[1],
        rms_retro[2],
        rms_ins[0],
        rms_ins[1],
        rms_ins[2],
    );
    // Measured (seed 3, 2026-12-14): 5 sightings applied in both passes (association gate 121 m
    // from the INS-only σ, then 14 m), NIS mean 1.29; horizontal error at the sightings 0.086 m
    // RMS (INS only 27.5 m), over the rows 0.072 m (INS only 24.1 m); normalized error² 0.40 at
    // the sightings and 0.38 over the rows (2 dof: the sigmas are conservative, about 2× the
    // error, never optimistic); whole tape e/n/u 0.18/0.19/0.83 m (INS only 17.0/5.3/4.9 m).
    assert!(applied >= 4, "{a}");
    assert!(rms(&e_fix) < 0.1 * rms(&e_ins_fix) && rms(&e_fix) < 0.5, "{e_fix:?} vs {e_ins_fix:?}");
    assert!(rms(&e_rows) < 0.1 * rms(&e_ins_rows) && rms(&e_rows) < 1.0, "{e_rows:?}");
    assert!((0.2..=6.0).contains(&nees_fix), "normalized error² at the sightings {nees_fix} ({q_fix:?})");
    assert!((0.2..=6.0).contains(&nees_rows), "normalized error² over the rows {nees_rows}");
    let nis = a["nis_mean"].as_f64().unwrap();
    assert!((0.3..=5.0).contains(&nis), "sighting NIS mean {nis} (2 dof)");
}

#[test]
fn retroreflector_aiding_with_no_sighting_warns_and_still_processes() {
    let (_dir, sim) = no_gnss_two_rows();
    let work = tempfile::tempdir().unwrap();
    // The same survey moved 0.05° (≈ 5.5 km) north: nothing on the tape is near it.
    let csv = std::fs::read_to_string(sim.join("retro.csv")).unwrap();
    let mut lines = csv.lines();
    let header = lines.next().unwrap();
    let lat = header.split(',').position(|h| h.trim() == "lat_deg").unwrap();
    let mut moved = format!("{header}\n");
    for l in lines {
        let mut v: Vec<String> = l.split(',').map(String::from).collect();
        v[lat] = format!("{:.9}", v[lat].parse::<f64>().unwrap() + 0.05);
        moved.push_str(&(v.join(",") + "\n"));
    }
    let far = work.path().join("far.csv");
    std::fs::write(&far, moved).unwrap();
    let (code, r) = process_aided(sim, &work.path().join("out"), "retro", Some(&far));
    assert_eq!(code, Some(3), "no retroreflector fix is data loss, not a failure: {r}");
    assert!(
        r["warnings"].as_array().unwrap().iter().any(|w| w.as_str().unwrap().contains("no sighting")),
        "{}",
        r["warnings"]
    );
    assert_eq!(r["retro_aiding"]["applied"].as_u64(), Some(0));
    assert!(work.path().join("out/trajectory.parquet").is_file());
    // Without a survey: a clear error naming what to give.
    let o = support::run(&[
        "process",
        sim.join("tape.mcap").to_str().unwrap(),
        "--out",
        work.path().join("none").to_str().unwrap(),
        "--aid",
        "gnss,retro",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--survey retro.csv"), "{err}");
}

/// A synthetic tape (`tape::fixtures`) whose `dovetail.gnss` record is `gnss_record`
/// (`None`: no record at all).
fn tape_with_gnss_record(path: &Path, gnss_record: Option<&[(&str, &str)]>) {
    use crate::tape::fixtures::{metadata, Flight};
    let mut meta = metadata();
    meta.gnss = None;
    match gnss_record {
        None => {
            meta.records.remove("dovetail.gnss");
        }
        Some(kv) => {
            meta.records
                .insert("dovetail.gnss".into(), kv.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect());
        }
    }
    let flight = Flight { seconds: 20.0, line_hz: 1, pixels: 4, ..Default::default() };
    let mut w = TapeWriter::create(path, &WriterOptions::default(), &meta).unwrap();
    flight.for_each(|b, log| w.write_recorded_at(&b, log).unwrap());
    w.finish().unwrap();
}

#[test]
fn a_tape_without_a_valid_lever_arm_is_refused_unless_the_user_gives_one() {
    // Issue 16 item 4: taking a missing lever arm as 0 moves every position by it.
    let dir = tempfile::tempdir().unwrap();
    type Record<'a> = Option<&'a [(&'a str, &'a str)]>;
    let cases: [(&str, Record); 2] = [
        ("none.mcap", None),
        (
            "malformed.mcap",
            Some(&[("lever_arm_m", "0.1,zero"), ("sigma_horizontal_m", "0.05"), ("sigma_vertical_m", "0.1")]),
        ),
    ];
    for (name, record) in cases {
        let tape = dir.path().join(name);
        tape_with_gnss_record(&tape, record);
        let out = dir.path().join(format!("{name}.out"));
        let o = support::run(&["process", tape.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{name}: {err}");
        assert!(err.contains(name) && err.contains("dovetail.gnss") && err.contains("--lever-arm"), "{name}: {err}");
        assert!(!out.join("trajectory.parquet").exists(), "{name}: nothing is written");
        // `inspect` says the same before anything is processed.
        let o = support::run(&["inspect", tape.to_str().unwrap(), "--json"]);
        let notes = support::json_stdout(&o)["notes"].to_string();
        assert!(notes.contains("dovetail.gnss") && notes.contains("--lever-arm"), "{name}: inspect notes {notes}");
        let o = support::run(&[
            "process",
            tape.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--lever-arm",
            "0.1,0,1.35",
            "--json",
        ]);
        assert!(matches!(o.status.code(), Some(0) | Some(3)), "{name}: {}", String::from_utf8_lossy(&o.stderr));
        let r = support::json_stdout(&o);
        assert_eq!(r["config"]["lever_arm_flu_m"], serde_json::json!([0.1, 0.0, 1.35]), "{name}");
    }
    let o = support::run(&["process", "x.mcap", "--out", "y", "--lever-arm", "1,2"]);
    assert_eq!(o.status.code(), Some(2), "a malformed --lever-arm is a usage error");
}
