//! The smoother on tapes from another simulator (`../shared/external-tapes/`, README there):
//! a strapdown navigator mechanized from an erroneous 200 Hz IMU, a third-order baro-damped
//! vertical channel, DGPS with white and correlated error, fixes off the INS epochs, and in two
//! of them a 60-second GNSS dropout. Their parameters are not given: the smoother meets the
//! targets of issue 14 with its defaults and no knowledge of them, or the test fails.

use std::path::{Path, PathBuf};

use super::support;

/// The external tapes' folder, or `None` (with a note) outside CI when it is missing.
fn external_dir() -> Option<PathBuf> {
    let dir = support::repo().join("../shared/external-tapes");
    if dir.join("README.md").is_file() {
        return Some(dir);
    }
    assert!(!support::in_ci(), "{} is missing: CI lays shared/ beside the clone", dir.display());
    eprintln!("NOTE: {} not found; external-tape tests skipped", dir.display());
    None
}

/// What one external tape gave: the report and the truth comparison of the smoothed and of
/// the unaided trajectory.
struct Outcome {
    report: serde_json::Value,
    unaided: serde_json::Value,
}

fn process(tape_dir: &Path, out: &Path, aid: &str) -> serde_json::Value {
    let o = support::run(&[
        "process",
        tape_dir.join("tape.mcap").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--truth",
        tape_dir.join("truth.parquet").to_str().unwrap(),
        "--aid",
        aid,
        "--json",
    ]);
    let code = o.status.code();
    assert!(
        matches!(code, Some(0) | Some(3)),
        "{}: exit {code:?}\n{}",
        tape_dir.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    support::json_stdout(&o)
}

fn run(name: &str) -> Option<Outcome> {
    let dir = external_dir()?.join(name);
    let tmp = tempfile::tempdir().unwrap();
    let report = process(&dir, &tmp.path().join("smoothed"), "gnss");
    let unaided = process(&dir, &tmp.path().join("unaided"), "none");
    Some(Outcome { report, unaided })
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// Checks every target of issue 14 on one external tape and prints the figures.
fn meets_the_targets(name: &str) {
    let Some(o) = run(name) else { return };
    let r = &o.report;
    let c = &r["truth"]["comparison"];
    let u = &o.unaided["truth"]["comparison"];
    let rms: Vec<f64> = (0..6).map(|k| f(&c["rms"][k])).collect();
    let rms_unaided: Vec<f64> = (0..6).map(|k| f(&u["rms"][k])).collect();
    let vel: Vec<f64> = (0..3).map(|k| f(&c["velocity_rms_mps"][k])).collect();
    let vel_unaided: Vec<f64> = (0..3).map(|k| f(&u["velocity_rms_mps"][k])).collect();
    let horizontal = f(&c["horizontal_rms_m"]);
    let nees_in_band = f(&r["truth"]["nees"]["fraction_in_band"]);
    let rejected = r["counts"]["fixes_rejected"].as_u64().unwrap();
    let applied = r["counts"]["fixes_applied"].as_u64().unwrap();
    eprintln!(
        "{name}: fixes applied {applied}, rejected {rejected}; horizontal {horizontal:.4} m, up {:.4} m; \
         roll/pitch/heading {:.5}/{:.5}/{:.5} deg (unaided {:.5}/{:.5}/{:.5}); velocity e/n/u {:.4}/{:.4}/{:.4} m/s \
         (unaided {:.4}/{:.4}/{:.4}); NEES in band {:.1} %; mismatches {}",
        rms[2],
        rms[3],
        rms[4],
        rms[5],
        rms_unaided[3],
        rms_unaided[4],
        rms_unaided[5],
        vel[0],
        vel[1],
        vel[2],
        vel_unaided[0],
        vel_unaided[1],
        vel_unaided[2],
        100.0 * nees_in_band,
        r["model_mismatch"].as_array().map_or(0, |a| a.len()),
    );
    assert_eq!(rejected, 0, "{name}: good fixes rejected: {}", r["gating"]["rejected"]);
    assert!(horizontal <= 0.05, "{name}: horizontal RMS {horizontal} m > 0.05 m");
    assert!(rms[2] <= 0.08, "{name}: vertical RMS {} m > 0.08 m", rms[2]);
    assert!(rms[3] <= 0.0025 && rms[4] <= 0.0025, "{name}: roll/pitch RMS {}/{} deg > 0.0025", rms[3], rms[4]);
    assert!(rms[5] <= 0.005, "{name}: heading RMS {} deg > 0.005", rms[5]);
    for k in 3..6 {
        assert!(
            rms[k] <= 0.5 * rms_unaided[k],
            "{name}: attitude {k} RMS {} not half the INS's {}",
            rms[k],
            rms_unaided[k]
        );
    }
    for k in 0..3 {
        assert!(vel[k] <= 0.02, "{name}: velocity {k} RMS {} m/s > 0.02", vel[k]);
        assert!(
            vel[k] <= vel_unaided[k],
            "{name}: velocity {k} RMS {} worse than the INS's {}",
            vel[k],
            vel_unaided[k]
        );
    }
    assert!(nees_in_band >= 0.9, "{name}: NEES in its band on {:.1} % of epochs < 90 %", 100.0 * nees_in_band);
}

#[test]
fn external_rows_15_meets_the_smoother_targets() {
    meets_the_targets("strapdown-rows-15");
}

#[test]
fn external_dropout_12_meets_the_smoother_targets() {
    meets_the_targets("strapdown-dropout-12");
}

#[test]
fn external_dropout_16_meets_the_smoother_targets() {
    meets_the_targets("strapdown-dropout-16");
}
