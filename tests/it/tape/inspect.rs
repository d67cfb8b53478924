//! `dovetail inspect`: channels, counts, rates, span, gaps (INS, GNSS dropouts and no-fix runs,
//! scanner), metadata and problems, as JSON and as a human summary; exit 0 when clean, 3 when
//! something was lost, 1 when the tape cannot be read.

use dovetail::tape::{Body, TapeWriter, WriterOptions};

use super::fixtures::{gnss, metadata, Flight, T0};
use crate::support::{json_stdout, run};

/// A 20 s flight with a GNSS dropout (fixes 5–9 missing), a no-fix run (fixes 12–14), the
/// scanner off from 8 s to 11 s and one INS epoch (t = 15 s) missing.
fn gappy(path: &std::path::Path) {
    let mut w = TapeWriter::create(path, &WriterOptions::default(), &metadata()).unwrap();
    Flight { seconds: 20.0, ..Flight::default() }.for_each(|b, log| {
        let t = (b.stamp().0 - T0) as f64 * 1e-9;
        let skip = match &b {
            Body::GnssFix(_) => (4.5..9.5).contains(&t),
            Body::ScannerLine(_) => (8.0..11.0).contains(&t),
            _ => (t - 15.0).abs() < 1e-6,
        };
        let b = match b {
            Body::GnssFix(_) if (11.5..14.5).contains(&t) => gnss(t as i64, 1, -1),
            b => b,
        };
        if !skip {
            w.write_recorded_at(&b, log).unwrap();
        }
    });
    w.finish().unwrap();
}

#[test]
fn a_clean_tape_is_summarized_with_exit_0() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("clean.mcap");
    Flight { seconds: 10.0, ..Flight::default() }.write(&path, &WriterOptions::default());
    let out = run(&["inspect", path.to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json_stdout(&out);
    assert_eq!(j["channels"].as_array().unwrap().len(), 5);
    let stream = |name: &str| j["streams"].as_array().unwrap().iter().find(|s| s["stream"] == name).unwrap().clone();
    assert_eq!(stream("imu")["count"], 500);
    assert_eq!(stream("scanner_line")["count"], 700);
    assert_eq!(stream("gnss_fix")["count"], 10);
    // 50 Hz: 499 steps over 9.98 s.
    assert!((stream("imu")["mean_rate_hz"].as_f64().unwrap() - 50.0).abs() < 1e-9);
    assert!((stream("scanner_line")["nominal_period_s"].as_f64().unwrap() - 1.0 / 70.0).abs() < 1e-6);
    assert_eq!(stream("imu")["gap_count"], 0);
    assert_eq!(j["metadata"]["dovetail.scanner"]["pixels"], "256");
    assert!(j["problems"].as_array().unwrap().is_empty());
    assert!((j["span"]["duration_s"].as_f64().unwrap() - 9.987).abs() < 0.01);
    let human = run(&["inspect", path.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&human.stdout);
    assert!(
        text.contains("no problems found") && text.contains("/scanner/line") && text.contains("2023-11-14T22:13:20"),
        "{text}"
    );
}

#[test]
fn gaps_dropouts_and_no_fix_runs_are_found() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("gappy.mcap");
    gappy(&path);
    let out = run(&["inspect", path.to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(0), "gaps are findings, not data loss");
    let j = json_stdout(&out);
    let stream = |name: &str| j["streams"].as_array().unwrap().iter().find(|s| s["stream"] == name).unwrap().clone();
    let g = stream("gnss_fix");
    assert_eq!(g["gap_count"], 1);
    assert!((g["gaps"][0]["duration_s"].as_f64().unwrap() - 6.0).abs() < 1e-9, "{g}");
    assert_eq!(g["no_fix_run_count"], 1);
    assert_eq!(g["no_fix_runs"][0]["count"], 3);
    assert_eq!(g["status_counts"]["-1"], 3);
    let s = stream("scanner_line");
    assert_eq!(s["gap_count"], 1);
    assert!((s["gaps"][0]["duration_s"].as_f64().unwrap() - (3.0 + 1.0 / 70.0)).abs() < 1e-3, "{s}");
    for ins in ["imu", "ins_fix", "ins_velocity"] {
        let i = stream(ins);
        assert_eq!(i["gap_count"], 1, "{ins}");
        assert!((i["gaps"][0]["from_s"].as_f64().unwrap() - (T0 as f64 * 1e-9 + 14.98)).abs() < 1e-6);
    }
    let text = String::from_utf8_lossy(&run(&["inspect", path.to_str().unwrap()]).stdout).into_owned();
    assert!(text.contains("1 dropouts") && text.contains("1 no-fix runs") && text.contains("1 scanner gaps"), "{text}");
}

#[test]
fn a_truncated_tape_exits_3_and_an_unreadable_one_1() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cut.mcap");
    Flight { seconds: 10.0, ..Flight::default() }.write(&path, &WriterOptions::default());
    let b = std::fs::read(&path).unwrap();
    std::fs::write(&path, &b[..b.len() * 2 / 3]).unwrap();
    let out = run(&["inspect", path.to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(3));
    let j = json_stdout(&out);
    assert_eq!(j["problems"][0]["kind"], "truncated");
    assert!(j["problems"][0]["offset"].as_u64().unwrap() > 0);
    assert!(j["messages"].as_u64().unwrap() > 1000);
    std::fs::write(&path, b"").unwrap();
    let out = run(&["inspect", path.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("empty"));
}
