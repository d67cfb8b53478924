//! `dovetail plan`: the briefing's three designs, the compatibility mode, invalid plans, and
//! the output folder (GeoJSON and KML checked with GDAL's ogrinfo).
//!
//! Golden figures come from the briefing's slides (seed 000_a40fcf6ab713cbf8, "RECOMMENDED
//! DATA COLLECTION DESIGN" and "ALTERNATIVE DATA COLLECTION DESIGNS"), which print hours to
//! two decimals: times are compared within 0.02 h.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

use crate::support::{external_tool, json_stdout, repo_file, run};

const APPROX_10X10: &str = "pipelines/plan-approx-10x10-gps.toml";
const EXACT_10X10: &str = "pipelines/plan-exact-10x10-retro.toml";
const APPROX_6_5X10: &str = "pipelines/plan-approx-6.5x10-retro.toml";

/// The briefing prints hours to two decimals.
const HOURS_TOL: f64 = 0.02;

fn plan_json(file: &str, extra: &[&str]) -> Value {
    let path = repo_file(file);
    let mut args = vec!["plan", path.to_str().expect("utf-8 path"), "--json"];
    args.extend_from_slice(extra);
    let out = run(&args);
    assert!(out.status.success(), "dovetail plan failed: {}", String::from_utf8_lossy(&out.stderr));
    json_stdout(&out)
}

fn f(v: &Value, pointer: &str) -> f64 {
    v.pointer(pointer).and_then(Value::as_f64).unwrap_or_else(|| panic!("no number at {pointer}"))
}

fn u(v: &Value, pointer: &str) -> u64 {
    v.pointer(pointer).and_then(Value::as_u64).unwrap_or_else(|| panic!("no integer at {pointer}"))
}

fn assert_hours(v: &Value, pointer: &str, briefing_h: f64) {
    let got = f(v, pointer);
    assert!((got - briefing_h).abs() <= HOURS_TOL, "{pointer}: {got:.4} h, the briefing says {briefing_h} h");
}

fn notes(v: &Value) -> String {
    v["notes"].as_array().expect("notes").iter().filter_map(Value::as_str).collect::<Vec<_>>().join("\n")
}

#[test]
fn approximate_10x10_gps_reproduces_the_recommended_design() {
    // Slide "RECOMMENDED DATA COLLECTION DESIGN": 36 rows = 1.43 h, 35 turns = 1.75 h, 1 h
    // transit, 4.18 h; 36 × 11 = 396 waypoints > 255, so 141 GPS waypoints; 13 mission plans.
    for compat in [&[][..], &["--compat", "briefing"][..]] {
        let p = plan_json(APPROX_10X10, compat);
        assert_eq!(u(&p, "/budget/rows"), 36);
        assert_hours(&p, "/budget/rows_h", 1.43);
        assert_eq!(u(&p, "/budget/turns"), 35);
        assert_hours(&p, "/budget/turns_h", 1.75);
        assert_hours(&p, "/budget/transit_h", 1.00);
        assert_hours(&p, "/budget/total_h", 4.18);
        assert_eq!(u(&p, "/waypoint_load/per_row"), 11);
        assert_eq!(u(&p, "/waypoint_load/total"), 396);
        assert_eq!(u(&p, "/waypoint_load/ins_used"), 255);
        assert_eq!(u(&p, "/waypoint_load/ins_flight_plans"), 13);
        assert_eq!(u(&p, "/waypoint_load/supplementary_needed"), 141);
        assert_eq!(p["waypoints"].as_array().map(Vec::len), Some(396));
        // With the GPS receiver's capacity (250, an assumption of the plan file) it is feasible.
        assert_eq!(p["verdict"]["feasible"], true);
        assert!(f(&p, "/coverage/margin_m") >= 0.0);
    }
}

#[test]
fn approximate_10x10_without_gps_capacity_names_the_141_waypoints() {
    let text = std::fs::read_to_string(repo_file(APPROX_10X10)).unwrap();
    let text = text.replace("supplementary_waypoint_capacity = 250", "supplementary_waypoint_capacity = 0");
    let dir = tempfile::tempdir().unwrap();
    let path = write_plan(dir.path(), "nogps.toml", &text);
    let out = run(&["plan", path.to_str().unwrap(), "--json"]);
    assert!(out.status.success());
    let p = json_stdout(&out);
    assert_eq!(p["verdict"]["feasible"], false);
    let v = &p["verdict"]["violations"][0];
    assert_eq!(v["limit"]["kind"], "waypoint_capacity");
    assert_eq!(v["limit"]["extra_supplementary_needed"], 141);
    assert!(v["fix"].as_str().unwrap().contains("add 141 supplementary GPS waypoints"), "{v}");
    // --strict turns the infeasible verdict into exit status 1; the summary still prints.
    let out = run(&["plan", path.to_str().unwrap(), "--strict"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stdout).contains("INFEASIBLE"));
}

#[test]
fn exact_10x10_reproduces_the_briefing_in_compat_mode() {
    // Slide "ALTERNATIVE DATA COLLECTION DESIGNS", exact dovetailing: 10 km / 304.8 m = 32.8
    // → 33 rows = 1.31 h; "33 aircraft turns" = 1.65 h; 3.96 h; 33 × 5 = 165 waypoints in 9
    // mission plans.
    let p = plan_json(EXACT_10X10, &["--compat", "briefing"]);
    assert_eq!(u(&p, "/budget/rows"), 33);
    assert_hours(&p, "/budget/rows_h", 1.31);
    assert_eq!(u(&p, "/budget/turns"), 33);
    assert_hours(&p, "/budget/turns_h", 1.65);
    assert_hours(&p, "/budget/total_h", 3.96);
    assert_eq!(u(&p, "/waypoint_load/per_row"), 5);
    assert_eq!(u(&p, "/waypoint_load/total"), 165);
    assert_eq!(u(&p, "/waypoint_load/ins_flight_plans"), 9);
    assert_eq!(p["verdict"]["feasible"], true);
    assert!(notes(&p).contains("33 turns counted as the briefing's slide does"), "{}", notes(&p));
    let along: Vec<f64> =
        p["waypoints"].as_array().unwrap()[..5].iter().map(|w| w["along_row_m"].as_f64().unwrap()).collect();
    assert_eq!(along, vec![0.0, 2500.0, 5000.0, 7500.0, 10_000.0]);
    // 33 × 304.8 m = 10.06 km: the slide's rows cover the patch (58 m to spare).
    assert!((f(&p, "/coverage/margin_m") - 58.4).abs() < 1e-6);

    // The default plan counts the turns the 33 rows need: 32 (1.60 h, 3.91 h in all).
    let d = plan_json(EXACT_10X10, &[]);
    assert_eq!(u(&d, "/budget/rows"), 33);
    assert_eq!(u(&d, "/budget/turns"), 32);
    assert_hours(&d, "/budget/turns_h", 1.60);
    assert_hours(&d, "/budget/total_h", 3.91);
}

#[test]
fn approximate_6_5x10_reproduces_the_briefing_in_compat_mode_and_covers_the_patch_by_default() {
    // Slide "ALTERNATIVE DATA COLLECTION DESIGNS", 6.5 km × 10 km: 23 rows = 0.90 h, 22 turns
    // = 1.10 h, 2 h transit, 4.00 h; 23 × 11 = 253 waypoints (within 255) in 13 plans.
    let p = plan_json(APPROX_6_5X10, &["--compat", "briefing"]);
    assert_eq!(u(&p, "/budget/rows"), 23);
    assert_hours(&p, "/budget/rows_h", 0.90);
    assert_eq!(u(&p, "/budget/turns"), 22);
    assert_hours(&p, "/budget/turns_h", 1.10);
    assert_hours(&p, "/budget/transit_h", 2.00);
    assert_hours(&p, "/budget/total_h", 4.00);
    assert_eq!(u(&p, "/waypoint_load/total"), 253);
    assert_eq!(u(&p, "/waypoint_load/ins_flight_plans"), 13);
    assert_eq!(p["verdict"]["feasible"], true);
    // 23 × 280 m = 6.44 km < 6.5 km: the output says the patch is under-covered.
    assert!((f(&p, "/coverage/margin_m") + 60.0).abs() < 1e-6);
    let n = notes(&p);
    assert!(n.contains("60 m short of the 6.50 km patch") && n.contains("under-covered"), "{n}");

    // The default plan covers the patch: 24 rows, 23 turns, and 264 waypoints, 9 more than
    // LASERNAV II holds with no supplementary navaid: infeasible, and the verdict says so.
    let d = plan_json(APPROX_6_5X10, &[]);
    assert_eq!(u(&d, "/budget/rows"), 24);
    assert_eq!(u(&d, "/budget/turns"), 23);
    assert!(f(&d, "/coverage/margin_m") >= 0.0);
    assert_eq!(u(&d, "/waypoint_load/total"), 264);
    assert_eq!(d["verdict"]["feasible"], false);
    assert_eq!(d["verdict"]["violations"][0]["limit"]["extra_supplementary_needed"], 9);
}

#[test]
fn compat_key_in_the_plan_file_and_the_summary_says_so() {
    let text = std::fs::read_to_string(repo_file(APPROX_6_5X10)).unwrap();
    let text = text.replacen("[patch]", "compat = \"briefing\"\n\n[patch]", 1);
    let dir = tempfile::tempdir().unwrap();
    let path = write_plan(dir.path(), "compat.toml", &text);
    let out = run(&["plan", path.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(summary.contains("mode: compat briefing"), "{summary}");
    assert!(summary.contains("23 rows as the briefing rounds them leave the patch under-covered"), "{summary}");
    // The command line overrides the file.
    let out = run(&["plan", path.to_str().unwrap(), "--compat", "none", "--json"]);
    assert_eq!(u(&json_stdout(&out), "/budget/rows"), 24);
}

fn write_plan(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn invalid_plans_fail_with_the_key_and_the_file() {
    let base = std::fs::read_to_string(repo_file(APPROX_6_5X10)).unwrap();
    let cases: &[(&str, &str, &str, &[&str])] = &[
        ("zero_size", "across_m = 6500.0", "across_m = 0.0", &["patch.across_m", "greater than zero"]),
        ("negative_size", "along_m = 10000.0", "along_m = -10000.0", &["patch.along_m", "greater than zero"]),
        (
            "negative_width",
            "effective_row_width_m = 280.0",
            "effective_row_width_m = -280.0",
            &["scanner.effective_row_width_m"],
        ),
        ("zero_speed", "ground_speed_mps = 70.0", "ground_speed_mps = 0.0", &["flight.ground_speed_mps"]),
        (
            "overlap_too_big",
            "overlap_m = 12.0",
            "overlap_m = 280.0",
            &["scanner.overlap_m", "less than the effective row width"],
        ),
        (
            "plan_too_long",
            "per_flight_plan = 20",
            "per_flight_plan = 21",
            &["waypoints.per_flight_plan", "more than 20"],
        ),
        (
            "plan_too_short",
            "per_flight_plan = 20",
            "per_flight_plan = 1",
            &["waypoints.per_flight_plan", "fewer than 2"],
        ),
        ("unknown_key", "[flight]", "[flight]\ncruise_kt = 140", &["unknown field `cruise_kt`", "line"]),
        ("wrong_type", "transit_time_h = 2.0", "transit_time_h = \"two\"", &["transit_time_h", "line"]),
        ("malformed", "[scanner]", "[scanner", &["line"]),
        ("bad_colour", "[\"red\", \"yellow\"]", "[\"red\", \"mauve\"]", &["markers.balloon_colours", "mauve"]),
    ];
    let dir = tempfile::tempdir().unwrap();
    for (name, from, to, wants) in cases {
        assert!(base.contains(from), "{name}: base plan lacks {from:?}");
        let path = write_plan(dir.path(), &format!("{name}.toml"), &base.replacen(from, to, 1));
        let out = run(&["plan", path.to_str().unwrap()]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{name}: {stderr}");
        assert!(!stderr.contains("panicked"), "{name}: {stderr}");
        assert!(stderr.contains(&format!("{name}.toml")), "{name}: the message must name the file: {stderr}");
        for want in *wants {
            assert!(stderr.contains(want), "{name}: expected {want:?} in: {stderr}");
        }
    }
    let out = run(&["plan", dir.path().join("missing.toml").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing.toml"));
}

#[test]
fn help_explains_every_option() {
    let out = run(&["plan", "--help"]);
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for want in
        ["--out", "--json", "--compat", "briefing", "--strict", "Exit codes", "docs/plan.md", "retro.csv", "plan.kml"]
    {
        assert!(help.contains(want), "--help lacks {want:?}:\n{help}");
    }
}

/// `ogrinfo -ro -al -so FILE`: layer name → feature count.
fn ogr_layers(ogrinfo: &Path, file: &Path) -> BTreeMap<String, u64> {
    let out: Output = Command::new(ogrinfo).args(["-ro", "-al", "-so"]).arg(file).output().expect("run ogrinfo");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "ogrinfo failed on {}: {}", file.display(), String::from_utf8_lossy(&out.stderr));
    let mut layers = BTreeMap::new();
    let mut name = None;
    for line in text.lines() {
        if let Some(n) = line.strip_prefix("Layer name: ") {
            name = Some(n.trim().to_string());
        } else if let Some(c) = line.strip_prefix("Feature Count: ") {
            let count = c.trim().parse().expect("feature count");
            layers.insert(name.take().expect("layer before count"), count);
        }
    }
    layers
}

#[test]
fn output_folder_has_the_survey_and_maps_that_gdal_opens() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("plan-out");
    let file = repo_file(APPROX_10X10);
    let out = run(&["plan", file.to_str().unwrap(), "--out", out_dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for name in ["plan.json", "waypoints.csv", "markers.csv", "retro.csv", "plan.geojson", "plan.kml"] {
        assert!(out_dir.join(name).is_file(), "{name} missing");
    }
    // No temporary files are left behind.
    assert_eq!(std::fs::read_dir(&out_dir).unwrap().count(), 6);

    // 36 rows have 37 borders with 11 fiducials each (every 1 km, both ends included).
    let (rows, waypoints, fiducials, end_markers) = (36u64, 396u64, 37u64 * 11, 72u64);
    let retro = std::fs::read_to_string(out_dir.join("retro.csv")).unwrap();
    let mut lines = retro.lines();
    assert_eq!(lines.next(), Some("id,lat_deg,lon_deg,height_m,sigma_horizontal_m,sigma_vertical_m"));
    let survey: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|x| x.parse().expect("number")).collect()).collect();
    assert_eq!(survey.len() as u64, fiducials);
    for s in &survey {
        assert_eq!(s.len(), 6);
        // Within ~6 km of the patch centre (32.8N, 106.25W) and on the 1175 m terrain.
        assert!((s[1] - 32.8).abs() < 0.06 && (s[2] + 106.25).abs() < 0.07 && s[3] == 1175.0, "{s:?}");
    }
    let waypoint_lines = std::fs::read_to_string(out_dir.join("waypoints.csv")).unwrap().lines().count() as u64;
    assert_eq!(waypoint_lines, waypoints + 1);
    let plan: Value = serde_json::from_str(&std::fs::read_to_string(out_dir.join("plan.json")).unwrap()).unwrap();
    assert_eq!(u(&plan, "/budget/rows"), rows);

    let Some(ogrinfo) = external_tool("ogrinfo") else { return };
    let geojson = ogr_layers(&ogrinfo, &out_dir.join("plan.geojson"));
    assert_eq!(geojson.len(), 1, "{geojson:?}");
    assert_eq!(geojson.values().next(), Some(&(1 + rows + waypoints + fiducials + end_markers)));
    let kml = ogr_layers(&ogrinfo, &out_dir.join("plan.kml"));
    let want: BTreeMap<String, u64> = [
        ("Patch", 1),
        ("Rows", rows),
        ("Waypoints", waypoints),
        ("Fiducial retroreflectors", fiducials),
        ("End-of-row markers", end_markers),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    assert_eq!(kml, want);
}
