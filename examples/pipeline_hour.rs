//! One hour end to end, timed: `cargo run --release --example pipeline_hour [-- WORK_DIR]`.
//!
//! Issue 5's figures: a one-hour simulated tape (the flight of `simulate_hour`) runs through the
//! whole pipeline chain (ingest → smooth → georef → report) in ≤ 60 s on 2 cores with peak
//! memory ≤ 1.5 GB, and a rerun with nothing changed takes under 5 % of that. The tape is
//! simulated first (not timed); each pipeline run is a fresh process (this program again, with
//! `--run PIPELINE`) so its peak resident memory (VmHWM) is the pipeline's alone. Run it as
//! `RAYON_NUM_THREADS=2 taskset -c 0,1 cargo run --release --example pipeline_hour`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use dovetail::pipeline::batch::{run, BatchOptions};
use dovetail::pipeline::config::Pipeline;
use dovetail::sim::{simulate, Scenario};

#[path = "common/hour_flight.rs"]
mod hour_flight;
use hour_flight::{PLAN, SCENARIO};

/// Peak resident memory of this process, MB.
fn vm_hwm_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let kb = status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .unwrap_or(f64::NAN);
    kb / 1024.0
}

/// Child mode: one run of the pipeline; prints "seconds peak_mb exit".
fn run_once(pipeline: &Path, force: bool) -> anyhow::Result<()> {
    let started = Instant::now();
    let p = Pipeline::load(pipeline)?;
    let r = run(&p, &BatchOptions { force, ..BatchOptions::default() })?;
    println!("{} {} {}", started.elapsed().as_secs_f64(), vm_hwm_mb(), r.exit_code());
    Ok(())
}

/// Runs the pipeline in a fresh process: (seconds, peak MB, exit code).
fn child(pipeline: &Path, force: bool) -> anyhow::Result<(f64, f64, i32)> {
    let mut c = std::process::Command::new(std::env::current_exe()?);
    c.arg("--run").arg(pipeline);
    if force {
        c.arg("--force");
    }
    let o = c.output()?;
    anyhow::ensure!(o.status.success(), "pipeline run failed: {}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout)?;
    let v: Vec<&str> = text.split_whitespace().collect();
    anyhow::ensure!(v.len() == 3, "unexpected child output {text:?}");
    Ok((v[0].parse()?, v[1].parse()?, v[2].parse()?))
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("--run") {
        return run_once(Path::new(&args[1]), args.iter().any(|a| a == "--force"));
    }
    let scratch = tempfile::tempdir()?;
    let work = args.first().map(PathBuf::from).unwrap_or_else(|| scratch.path().to_path_buf());
    std::fs::create_dir_all(work.join("tapes/hour"))?;
    let tape = work.join("tapes/hour/tape.mcap");
    if !tape.is_file() {
        std::fs::write(work.join("plan.toml"), PLAN)?;
        std::fs::write(work.join("hour.toml"), SCENARIO)?;
        let r = simulate(&Scenario::load(&work.join("hour.toml"))?, 1, &work.join("tapes/hour"))?;
        println!("simulated the one-hour tape in {:.1} s ({} scan lines)", r.elapsed_s, r.scan_lines);
    }
    let pipeline = work.join("hour-pipeline.toml");
    std::fs::write(
        &pipeline,
        "[pipeline]\nname = \"one hour\"\nout = \"out\"\n[inputs]\ntapes = [\"tapes/hour/tape.mcap\"]\n\
         survey = \"tapes/hour/retro.csv\"\ntruth = \"truth.parquet\"\n",
    )?;
    let (first_s, first_mb, code) = child(&pipeline, true)?;
    println!(
        "pipeline, one-hour tape end to end: {first_s:.1} s, peak resident memory {first_mb:.0} MB \
         (targets ≤ 60 s on 2 cores, ≤ 1536 MB; {} threads; exit {code})",
        rayon::current_num_threads()
    );
    let (again_s, again_mb, _) = child(&pipeline, false)?;
    println!(
        "rerun with nothing changed: {again_s:.3} s = {:.2} % of the first run (target < 5 %), peak {again_mb:.0} MB",
        100.0 * again_s / first_s
    );
    Ok(())
}
