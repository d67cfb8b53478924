//! The covariance trade study on the committed `pipelines/lasernav-study.toml`: the position
//! table against the briefing, its conclusions, the tilt property (a fix never increases the
//! covariance), the CLI's outputs and its errors on malformed study files.

use std::sync::OnceLock;

use dovetail::ins::LasernavParams;
use dovetail::study::report::BRIEFING_POSITION_M;
use dovetail::study::{run_study, Navaid, StudyConfig, StudyResults};

fn study() -> &'static StudyResults {
    static R: OnceLock<StudyResults> = OnceLock::new();
    R.get_or_init(|| {
        let c = StudyConfig::load(&crate::support::repo_file("pipelines/lasernav-study.toml")).unwrap();
        run_study(&c, &LasernavParams::builtin()).unwrap()
    })
}

fn position(variant: &str, navaid: Navaid, interval_s: u32) -> f64 {
    study()
        .cases
        .iter()
        .find(|c| c.variant == variant && c.navaid == navaid && c.interval_s == Some(interval_s))
        .unwrap()
        .summary
        .position_max_steady_m
}

const INTERVALS: [u32; 6] = [14, 35, 180, 900, 1800, 2700];

#[test]
fn retroreflector_row_matches_the_briefing_within_its_20_percent() {
    // Golden: the briefing's "Maximum Steady-State 1-sigma Position Error" table, retroreflector
    // row (2.5/3.2/6/12/17/22 m), reproduced by the `briefing` variant (ARW read as the
    // briefing evidently did, docs/study.md). Its own disclaimer: ±20%.
    let (_, want) = BRIEFING_POSITION_M.iter().find(|(n, _)| *n == Navaid::Retroreflector).unwrap();
    for (t, w) in INTERVALS.iter().zip(want) {
        let got = position("briefing", Navaid::Retroreflector, *t);
        assert!((got / w - 1.0).abs() <= 0.20, "retro every {t} s: {got:.2} m vs briefing {w} m");
    }
}

#[test]
fn briefing_conclusions_hold() {
    for variant in ["spec", "briefing"] {
        for t in INTERVALS {
            let retro = position(variant, Navaid::Retroreflector, t);
            let both = position(variant, Navaid::VorDmeAndRetroreflector, t);
            assert!((both / retro - 1.0).abs() <= 0.05, "{variant} {t} s: retro {retro} vs both {both}");
        }
    }
    let p = |t| position("briefing", Navaid::Retroreflector, t);
    let r15 = p(900) / p(180);
    assert!((1.6..=2.5).contains(&r15), "15 min / 3 min = {r15}");
    for t in [1800, 2700] {
        let r = p(t) / p(180);
        assert!((2.3..=4.0).contains(&r), "{t} s / 3 min = {r}");
    }
}

#[test]
fn a_fix_never_increases_the_tilt_covariance() {
    // For one model, P with fixes ≤ P without fixes at every time (each update only removes
    // covariance); so no case's tilt or azimuth 1σ may exceed the no-fix case's at any step.
    let s = study();
    for variant in ["spec", "briefing"] {
        let none = s.cases.iter().find(|c| c.variant == variant && c.navaid == Navaid::None).unwrap();
        for c in s.cases.iter().filter(|c| c.variant == variant) {
            for k in 0..none.tilt_rad.len() {
                let tol = 1e-9 * none.tilt_rad[k];
                assert!(
                    c.tilt_rad[k] <= none.tilt_rad[k] + tol,
                    "{} tilt at step {k}: {} > {}",
                    c.slug(),
                    c.tilt_rad[k],
                    none.tilt_rad[k]
                );
                assert!(c.azimuth_rad[k] <= none.azimuth_rad[k] * (1.0 + 1e-9), "{} azimuth at step {k}", c.slug());
            }
            for f in &c.fixes {
                assert!(f.tilt_updated_rad <= f.tilt_predicted_rad * (1.0 + 1e-12), "{} at {} s", c.slug(), f.time_s);
                assert!(
                    f.position_updated_m <= f.position_predicted_m * (1.0 + 1e-12),
                    "{} at {} s",
                    c.slug(),
                    f.time_s
                );
            }
            assert!(c.summary.tilt_max_rad <= none.summary.tilt_max_rad * (1.0 + 1e-9), "{}", c.slug());
        }
    }
}

#[test]
fn gnss_rows_order_by_accuracy() {
    let s = study();
    let get = |n| s.cases.iter().find(|c| c.variant == "spec" && c.navaid == n).unwrap().summary.position_max_steady_m;
    let (gps, rt, pp) = (get(Navaid::Gps), get(Navaid::DgpsRealtime), get(Navaid::DgpsPostprocessed));
    assert!(pp < rt && rt < gps && gps < 9.144, "{pp} {rt} {gps}");
}

#[test]
fn study_command_writes_tables_and_sawtooth_plots() {
    let dir = tempfile::tempdir().unwrap();
    let study = crate::support::repo_file("pipelines/lasernav-study.toml");
    let out = crate::support::run(&["study", study.to_str().unwrap(), "--out", dir.path().to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v = crate::support::json_stdout(&out);
    assert_eq!(v["cases"].as_array().unwrap().len(), 44);
    for f in [
        "tables.md",
        "study.json",
        "position-spec.csv",
        "tilt-briefing.csv",
        "plots/briefing-retro-900s-position.png",
        "plots/spec-none-tilt.png",
    ] {
        assert!(dir.path().join(f).is_file(), "{f} missing");
    }
    let png = std::fs::read(dir.path().join("plots/spec-vordme-180s-position.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}

#[test]
fn malformed_study_files_name_the_key() {
    let good = std::fs::read_to_string(crate::support::repo_file("pipelines/lasernav-study.toml")).unwrap();
    let cases = [
        (good.replace("turn_s = 180.0", "turn_seconds = 180.0"), "turn_seconds"),
        (good.replace("speed_mps = 70.0", "speed_mps = -70.0"), "mission.speed_mps"),
        (good.replace("speed_mps = 70.0", "speed_mps = \"fast\""), "speed_mps"),
        (
            good.replace("intervals_s = [14, 35, 180, 900, 1800, 2700]", "intervals_s = [14, 0.5]"),
            "cases.intervals_s[1]",
        ),
        (good.replace("latitude_deg = 35.0", ""), "latitude_deg"),
        (good.replace("arw_reading = \"per-root-hour\"", "arw_reading = \"per-minute\""), "per-minute"),
    ];
    let dir = tempfile::tempdir().unwrap();
    for (i, (text, key)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("bad{i}.toml"));
        std::fs::write(&path, text).unwrap();
        let out = crate::support::run(&["study", path.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{key}: {err}");
        assert!(err.contains(key) && err.contains(&format!("bad{i}.toml")), "{key} not named: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let out = crate::support::run(&["study", "/nonexistent/study.toml"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/study.toml"));
}
