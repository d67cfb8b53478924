//! The smoother on tapes from another simulator (`../shared/external-tapes/`, README there):
//! a strapdown navigator mechanized from an erroneous 200 Hz IMU, a third-order baro-damped
//! vertical channel, DGPS with white and correlated error, fixes off the INS epochs, and in two
//! of them a 60-second GNSS dropout. Their parameters are not given: the smoother meets the
//! targets of issue 14 with its defaults and no knowledge of them, or the test fails.

use std::path::PathBuf;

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
