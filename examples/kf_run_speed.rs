//! `dovetail kf run` timed as a whole process (issue 16's figure):
//! `cargo run --release --example kf_run_speed` (or run the built example,
//! `$CARGO_TARGET_DIR/release/examples/kf_run_speed`, after `cargo test --release`).
//!
//! A 12-state model (six position/velocity pairs, each a random walk in velocity, dt 0.1 s)
//! with 2 measured components, and a measurement CSV of K rows (a fixed pseudo-random walk,
//! no seed to vary). For K = 20,000 and 100,000 it runs the binary three ways, best of five:
//! `--smooth` with the readable summary (target ≥ 300k epochs/s), `--smooth --out FILE`
//! (JSON streamed: target ≥ 100 MB/s written) and `--out FILE` without the smoother (memory
//! flat in K: peak resident memory printed, from `/proc/PID/status` VmHWM polled until exit).
//! The epochs/s of 100k over 20k show whether the command is linear in K.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

const STATES: usize = 12;

/// The model file: six (position, velocity) pairs, positions 0 and 6 measured.
fn model() -> String {
    let n = STATES;
    let mut f = vec![vec![0.0; n]; n];
    let mut qc = vec![vec![0.0; n]; n];
    let mut p0 = vec![vec![0.0; n]; n];
    for pair in 0..n / 2 {
        let (p, v) = (2 * pair, 2 * pair + 1);
        f[p][v] = 1.0;
        f[v][v] = -0.01 * (pair + 1) as f64;
        qc[v][v] = 0.1;
        p0[p][p] = 10.0;
        p0[v][v] = 1.0;
    }
    let mut h = vec![vec![0.0; n]; 2];
    h[0][0] = 1.0;
    h[1][6] = 1.0;
    let m = |a: &[Vec<f64>]| format!("{a:?}");
    format!(
        "dt = 0.1\nF = {}\nQc = {}\nH = {}\nR = [[0.25, 0.0], [0.0, 0.25]]\nx0 = {:?}\nP0 = {}\n",
        m(&f),
        m(&qc),
        m(&h),
        vec![0.0; n],
        m(&p0)
    )
}

/// K rows of two measured positions (a deterministic walk).
fn measurements(k: usize) -> String {
    let mut out = String::from("z1,z2\n");
    let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = || {
        state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let (mut a, mut b) = (0.0, 0.0);
    for _ in 0..k {
        a += next();
        b += next();
        out.push_str(&format!("{a},{b}\n"));
    }
    out
}

/// The dovetail binary beside this example (target/release/examples/.. → target/release).
fn binary() -> PathBuf {
    if let Some(p) = std::env::var_os("DOVETAIL_BIN") {
        return p.into();
    }
    let exe = std::env::current_exe().expect("current exe");
    exe.parent().and_then(Path::parent).expect("target folder").join("dovetail")
}

/// Runs `dovetail` with `args`: wall time and peak resident memory (MB).
fn timed(args: &[&str]) -> (Duration, f64) {
    let start = Instant::now();
    let mut child =
        Command::new(binary()).args(args).stdout(std::process::Stdio::null()).spawn().expect("dovetail runs");
    let status_path = format!("/proc/{}/status", child.id());
    let mut peak_kb = 0.0f64;
    loop {
        if let Ok(text) = std::fs::read_to_string(&status_path) {
            if let Some(kb) = text
                .lines()
                .find_map(|l| l.strip_prefix("VmHWM:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
            {
                peak_kb = peak_kb.max(kb);
            }
        }
        if let Some(status) = child.try_wait().expect("wait") {
            assert!(status.success(), "dovetail {args:?}: {status}");
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    (start.elapsed(), peak_kb / 1024.0)
}

/// The least disturbed of five runs (this 2-core VM's neighbours can halve a single run).
fn best_of_five(args: &[&str]) -> (Duration, f64) {
    (0..5).map(|_| timed(args)).min_by_key(|r| r.0).expect("five runs")
}

fn main() {
    let dir = tempfile_dir();
    let model_path = dir.join("model.toml");
    std::fs::write(&model_path, model()).expect("model written");
    println!("dovetail kf run, {STATES} states, 2 measurements, binary {}", binary().display());
    println!(
        "{:>8}  {:>28}  {:>34}  {:>28}",
        "steps", "--smooth (summary)", "--smooth --out (JSON)", "--out, no smoother"
    );
    let mut rates = Vec::new();
    for k in [20_000usize, 100_000] {
        let z = dir.join(format!("z{k}.csv"));
        std::fs::write(&z, measurements(k)).expect("measurements written");
        let out = dir.join("out.json");
        let (m, z, o) = (model_path.to_str().unwrap(), z.to_str().unwrap(), out.to_str().unwrap());
        let (t_sum, mem_sum) = best_of_five(&["kf", "run", m, "--measurements", z, "--smooth"]);
        let (t_json, mem_json) = best_of_five(&["kf", "run", m, "--measurements", z, "--smooth", "--out", o]);
        let bytes = std::fs::metadata(&out).map(|m| m.len()).unwrap_or(0) as f64;
        let (t_flat, mem_flat) = best_of_five(&["kf", "run", m, "--measurements", z, "--out", o]);
        let rate = k as f64 / t_sum.as_secs_f64();
        rates.push(rate);
        println!(
            "{k:>8}  {:>9.0} epochs/s {:>6.0} MB  {:>9.0} epochs/s {:>5.0} MB/s {:>5.0} MB  {:>9.0} epochs/s {:>6.0} MB",
            rate,
            mem_sum,
            k as f64 / t_json.as_secs_f64(),
            bytes / 1e6 / t_json.as_secs_f64(),
            mem_json,
            k as f64 / t_flat.as_secs_f64(),
            mem_flat
        );
    }
    println!(
        "summary at 100k over 20k: {:.2} of the epochs/s (1 = linear in the step count); target ≥ 300k epochs/s",
        rates[1] / rates[0]
    );
    let _ = std::fs::remove_dir_all(&dir);
}

fn tempfile_dir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dovetail-kf-run-speed-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch folder");
    dir
}
