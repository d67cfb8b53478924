//! One simulated hour, timed: `cargo run --release --example simulate_hour [-- OUT_DIR]`.
//!
//! The figure: a one-hour flight (50 Hz INS, 1 Hz GNSS, 70 lines/s of 256 pixels)
//! simulates in at most 60 s on 2 cores (run it as `RAYON_NUM_THREADS=2 taskset -c 0,1 …`).
//! The scenario keeps the scanner busy for 90 % of the hour: three 100 km rows at 70 m/s with
//! the planned 3-minute turns, cut at 3600 s. It also checks that the tape is the same with
//! one thread (byte-reproducibility does not depend on the thread count) when given `--check`.

use std::path::PathBuf;

use dovetail::sim::{simulate, Scenario};

#[path = "common/hour_flight.rs"]
mod hour_flight;
use hour_flight::{PLAN, SCENARIO};

// The library's errors are large values on purpose (see src/lib.rs).
#[allow(clippy::result_large_err)]
fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let check = args.iter().any(|a| a == "--check");
    let work = tempfile::tempdir()?;
    let out = args.iter().find(|a| !a.starts_with("--")).map(PathBuf::from).unwrap_or_else(|| work.path().join("hour"));
    std::fs::write(work.path().join("plan.toml"), PLAN)?;
    std::fs::write(work.path().join("hour.toml"), SCENARIO)?;
    let scenario = Scenario::load(&work.path().join("hour.toml"))?;
    let r = simulate(&scenario, 1, &out)?;
    let tape_mb = std::fs::metadata(out.join("tape.mcap"))?.len() as f64 / 1e6;
    println!(
        "one-hour flight: {:.0} s simulated, {} INS epochs, {} GNSS fixes, {} scan lines of 256 pixels, \
         {tape_mb:.0} MB tape, in {:.1} s on {} threads",
        r.duration_s,
        r.ins_epochs,
        r.gnss_fixes,
        r.scan_lines,
        r.elapsed_s,
        rayon::current_num_threads()
    );
    if check {
        let again = work.path().join("again");
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
        pool.install(|| simulate(&scenario, 1, &again))?;
        let same = std::fs::read(out.join("tape.mcap"))? == std::fs::read(again.join("tape.mcap"))?;
        println!("same tape with 1 thread: {same}");
        anyhow::ensure!(same, "the tape depends on the thread count");
    }
    Ok(())
}
