//! Trajectory smoother throughput and memory (issue 8): one hour of 50 Hz INS with 1 Hz GNSS
//! through the forward filter and the RTS smoother (target ≤ 5 s on one core), and the peak
//! resident memory (VmHWM) after a 4-hour tape's worth of epochs (target ≤ 1.5 GB). Both
//! figures are printed before criterion times a 10-minute run. The configuration is the
//! product default (`ProcessConfig::default()`: error state propagated every 0.2 s, the epochs
//! between interpolated). Then `--ins raw` (issue 18): one hour of 200 Hz IMU through the
//! raw-IMU passes (target ≤ 10 s), four hours for the peak memory (target ≤ 2 GB).

use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use dovetail::geo::frames::enu_from_flu_of_euler_rad;
use dovetail::smooth::ingest::{GnssFix, GnssSetup, InsEpoch};
use dovetail::smooth::{smooth_epochs, ProcessConfig};
use dovetail::time::UtcNs;
use nalgebra::{UnitQuaternion, Vector3};

/// Rows east and west at 70 m/s joined by 60-s turns, 50 Hz; fixes 7 ms after each whole
/// second.
fn flight(hours: f64) -> (Vec<InsEpoch>, Vec<GnssFix>) {
    flight_at(hours, 50)
}

/// [`flight`] at `rate_hz` INS/IMU epochs per second.
fn flight_at(hours: f64, rate_hz: usize) -> (Vec<InsEpoch>, Vec<GnssFix>) {
    let n = (hours * 3600.0 * rate_hz as f64) as usize;
    let dt = 1.0 / rate_hz as f64;
    let (mut e, mut nn) = (0.0f64, 0.0f64);
    let mut epochs = Vec::with_capacity(n);
    let mut fixes = Vec::with_capacity(n / rate_hz);
    let (lat0, lon0) = (35f64.to_radians(), -117f64.to_radians());
    for k in 0..n {
        let t = k as f64 * dt;
        let u = t % 420.0;
        let (h, w) = if u < 150.0 {
            (90f64, 0.0)
        } else if u < 210.0 {
            (90.0 + 3.0 * (u - 150.0), 3f64)
        } else if u < 360.0 {
            (270.0, 0.0)
        } else {
            (270.0 + 3.0 * (u - 360.0), 3.0)
        };
        let (hr, wr) = (h.to_radians(), w.to_radians());
        let v = [70.0 * hr.sin(), 70.0 * hr.cos(), 0.0];
        e += v[0] * dt;
        nn += v[1] * dt;
        let roll = (70.0 * wr / 9.78).atan();
        let r = enu_from_flu_of_euler_rad(roll, 0.0, hr);
        let q = UnitQuaternion::from_matrix(&r);
        let f = r.transpose() * Vector3::new(70.0 * wr * hr.cos(), -70.0 * wr * hr.sin(), 9.78);
        let lat = lat0 + nn / 6_386_000.0;
        let lon = lon0 + e / (6_386_000.0 * lat0.cos());
        let stamp = UtcNs(1_700_000_000_000_000_000 + k as i64 * (1_000_000_000 / rate_hz as i64));
        epochs.push(InsEpoch {
            t: stamp,
            lat_rad: lat,
            lon_rad: lon,
            height_m: 1500.0,
            v_enu_mps: v,
            q_enu_from_flu: [q.i, q.j, q.k, q.w],
            gyro_flu_radps: [0.0, 0.0, -wr],
            accel_flu_mps2: [f.x, f.y, f.z],
        });
        if k % rate_hz == 0 {
            fixes.push(GnssFix {
                t: UtcNs(stamp.0 + 7_000_000),
                lat_deg: lat.to_degrees(),
                lon_deg: lon.to_degrees(),
                height_m: 1501.2,
                status: 2,
                cov_enu_m2: Some([0.0025, 0.0, 0.0, 0.0, 0.0025, 0.0, 0.0, 0.0, 0.0064]),
                index: k as u64,
            });
        }
    }
    (epochs, fixes)
}

fn vm_hwm_mb() -> f64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines()
        .find(|l| l.starts_with("VmHWM:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn bench(c: &mut Criterion) {
    let config = ProcessConfig::default();
    let gnss = GnssSetup { lever_arm_flu_m: [0.0, 0.0, 1.2], sigma_horizontal_m: 0.05, sigma_vertical_m: 0.08 };
    let (epochs, fixes) = flight(1.0);
    let t = Instant::now();
    let sm = smooth_epochs(&config, &gnss, &epochs, &fixes).expect("smoother");
    let one_hour_s = t.elapsed().as_secs_f64();
    println!(
        "smooth: one hour of 50 Hz INS ({} epochs, {} fixes), forward + RTS: {one_hour_s:.2} s (target ≤ 5 s)",
        epochs.len(),
        fixes.len()
    );
    drop((sm, epochs, fixes));
    let (epochs, fixes) = flight(4.0);
    let t = Instant::now();
    let sm = smooth_epochs(&config, &gnss, &epochs, &fixes).expect("smoother");
    println!(
        "smooth: four hours ({} epochs): {:.2} s, peak resident memory VmHWM {:.0} MB (target ≤ 1536 MB)",
        epochs.len(),
        t.elapsed().as_secs_f64(),
        vm_hwm_mb()
    );
    drop((sm, epochs, fixes));
    // `--ins raw` (issue 18): one hour of 200 Hz IMU, mechanized and smoothed in its passes
    // (target ≤ 10 s on one core), then four hours for the peak memory (target ≤ 2 GB).
    let mut raw_config = config.clone();
    raw_config.ins = dovetail::smooth::InsSource::Raw;
    for hours in [1.0, 4.0] {
        let (epochs, fixes) = flight_at(hours, 200);
        let t = Instant::now();
        let (sm, _, report) =
            dovetail::smooth::raw::smooth_raw(&raw_config, &gnss, epochs, None, &fixes, std::path::Path::new("bench"))
                .expect("raw smoother");
        println!(
            "smooth --ins raw: {hours} h of 200 Hz IMU ({} epochs, {} passes): {:.2} s, peak resident memory VmHWM \
             {:.0} MB (targets: 1 h ≤ 10 s, 4 h ≤ 2048 MB)",
            sm.estimates.len(),
            report.passes,
            t.elapsed().as_secs_f64(),
            vm_hwm_mb()
        );
        drop((sm, fixes));
    }
    let (epochs, fixes) = flight(10.0 / 60.0);
    let mut g = c.benchmark_group("smooth");
    g.sample_size(10);
    g.bench_function("ten_minutes_50hz_forward_rts", |b| {
        b.iter(|| smooth_epochs(&config, &gnss, &epochs, &fixes).expect("smoother"))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
