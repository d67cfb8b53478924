//! The smoother on tapes from another simulator (`../shared/external-tapes/`, README there):
//! a strapdown navigator mechanized from an erroneous 200 Hz IMU, a third-order baro-damped
//! vertical channel, DGPS with white and correlated error, fixes off the INS epochs, and in two
//! of them a 60-second GNSS dropout. Their parameters are not given: the smoother meets the
//! targets of issue 14 with its defaults and no knowledge of them, or the test fails.

use std::path::PathBuf;

use super::robust::f;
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

/// Checks every target of issue 14 on one external tape (`robust::check`).
fn meets_the_targets(name: &str) {
    let Some(dir) = external_dir() else { return };
    let dir = dir.join(name);
    super::robust::check(name, &dir.join("tape.mcap"), &dir.join("truth.parquet"), None);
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

/// `--ins raw` on an external tape: the report's comparison against the truth.
fn raw_figures(name: &str) -> Option<serde_json::Value> {
    let dir = external_dir()?.join(name);
    let out = tempfile::tempdir().unwrap();
    let (tape, truth) = (dir.join("tape.mcap"), dir.join("truth.parquet"));
    let o = super::robust::process_output_with(&tape, &truth, out.path(), &["--ins", "raw"]);
    assert!(matches!(o.status.code(), Some(0) | Some(3)), "{name}: {}", String::from_utf8_lossy(&o.stderr));
    Some(support::json_stdout(&o))
}

#[test]
fn external_tapes_with_the_raw_imu_lose_no_fix_and_hold_centimetres() {
    // What `--ins raw` holds on the other simulator's IMU: every fix used, no mismatch, the
    // position within issue 14's 5 cm / 8 cm (its attitude and sigmas: the test below).
    for name in ["strapdown-rows-15", "strapdown-dropout-12", "strapdown-dropout-16"] {
        let Some(r) = raw_figures(name) else { return };
        let c = &r["truth"]["comparison"];
        eprintln!(
            "{name} --ins raw: horizontal {:.4} m, up {:.4} m, roll/pitch/heading {:.5}/{:.5}/{:.5}°, NEES in band {:.3}",
            f(&c["horizontal_rms_m"]),
            f(&c["rms"][2]),
            f(&c["rms"][3]),
            f(&c["rms"][4]),
            f(&c["rms"][5]),
            f(&r["truth"]["nees"]["fraction_in_band"])
        );
        assert_eq!(r["counts"]["fixes_rejected"], 0, "{name}: {}", r["gating"]["rejected"]);
        assert_eq!(r["model_mismatch"].as_array().map_or(0, |a| a.len()), 0, "{name}");
        assert!(f(&c["horizontal_rms_m"]) <= 0.05 && f(&c["rms"][2]) <= 0.08, "{name}: {c}");
    }
}

#[test]
fn external_tapes_with_the_raw_imu_meet_the_attitude_targets_with_honest_sigmas() {
    // Until session 9 rows-15 gave pitch 0.0054° and NEES in band on 10 % of epochs: that
    // simulator rotates each specific-force sample with the attitude at the start of its
    // 5 ms interval, which the raw IMU's frame-skew state now estimates (2.2–2.8 ms on these
    // three tapes; docs/smoother.md) — a value the test does not pin, since a tape need not
    // have one; it must be significant, and the same sign, on each of these.
    for name in ["strapdown-rows-15", "strapdown-dropout-12", "strapdown-dropout-16"] {
        let Some(r) = raw_figures(name) else { return };
        let c = &r["truth"]["comparison"];
        let skew =
            r["raw_imu"]["sensors"].as_array().unwrap().iter().find(|s| s["name"] == "accel_frame_skew").unwrap();
        assert!(f(&skew["value"]) > 3.0 * f(&skew["sigma"]), "{name}: frame skew {skew}");
        assert!(
            f(&c["rms"][3]) <= 0.002 && f(&c["rms"][4]) <= 0.002,
            "{name}: roll/pitch {} / {}",
            c["rms"][3],
            c["rms"][4]
        );
        assert!(f(&c["rms"][5]) <= 0.004, "{name}: heading {}", c["rms"][5]);
        assert!(f(&r["truth"]["nees"]["fraction_in_band"]) >= 0.9, "{name}: NEES {}", r["truth"]["nees"]);
    }
}
