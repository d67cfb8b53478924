//! `dovetail evaluate` on the committed `pipelines/evaluation.toml`: every one of the seven
//! sections answered, its figures the same as `dovetail study`, `dovetail plan` and
//! `dovetail ins modes` print on the same inputs; two runs byte-identical, and one thread the
//! same as two; evaluation.html in headless Chromium (no console error, every section there,
//! a screenshot like docs/evaluation.png); a malformed evaluation file refused naming the file and
//! the key.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use serde_json::Value;

use crate::support;

const FILES: [&str; 3] = ["evaluation.json", "evaluation.md", "evaluation.html"];

/// `dovetail evaluate pipelines/evaluation.toml --out DIR` with `threads` rayon threads.
fn evaluate_into(dir: &Path, threads: &str) {
    let o = support::dovetail()
        .env("RAYON_NUM_THREADS", threads)
        .current_dir(support::repo())
        .args(["evaluate", "pipelines/evaluation.toml", "--out", dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "evaluate: {}\n{}",
        String::from_utf8_lossy(&o.stderr),
        String::from_utf8_lossy(&o.stdout)
    );
}

/// One evaluation with two threads, shared by the tests.
fn evaluated() -> &'static (tempfile::TempDir, Value) {
    static E: OnceLock<(tempfile::TempDir, Value)> = OnceLock::new();
    E.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        evaluate_into(dir.path(), "2");
        let json = serde_json::from_slice(&std::fs::read(dir.path().join("evaluation.json")).unwrap()).unwrap();
        (dir, json)
    })
}

fn section<'a>(e: &'a Value, id: &str) -> &'a Value {
    e["sections"]
        .as_array()
        .unwrap()
        .iter()
        .chain([&e["recommendation"], &e["disagreements"]])
        .find(|s| s["id"] == id)
        .unwrap_or_else(|| panic!("no section {id}"))
}

fn figure(s: &Value, name: &str) -> f64 {
    s["figures"][name].as_f64().unwrap_or_else(|| panic!("section {}: no figure {name} in {}", s["id"], s["figures"]))
}

fn close(a: f64, b: f64, what: &str) {
    assert!((a - b).abs() <= 1e-9 * b.abs().max(1e-9), "{what}: evaluate {a} vs {b}");
}

#[test]
fn each_of_the_seven_questions_is_answered_with_figures_tables_and_commands() {
    let (_, e) = evaluated();
    let sections = e["sections"].as_array().unwrap();
    assert_eq!(sections.len(), 7);
    for (i, s) in sections.iter().chain([&e["recommendation"], &e["disagreements"]]).enumerate() {
        assert_eq!(s["number"], i + 1, "{}", s["id"]);
        let answer = s["answer"].as_str().unwrap();
        assert!(answer.len() > 60 && answer.chars().any(|c| c.is_ascii_digit()), "{}: answer {answer:?}", s["id"]);
        assert!(["pass", "warning", "fail"].contains(&s["verdict"].as_str().unwrap()), "{}", s["id"]);
        assert!(!s["tables"].as_array().unwrap().is_empty(), "{}: no table", s["id"]);
        if i < 7 {
            assert!(!s["commands"].as_array().unwrap().is_empty(), "{}: no command", s["id"]);
            assert!(!s["figures"].as_object().unwrap().is_empty(), "{}: no figure", s["id"]);
        }
    }
    // The requirement: the recommended patch's 12 m border overlap at 3σ.
    assert_eq!(e["requirement"]["overlap_m"], 12.0);
    close(e["requirement"]["cross_track_sigma_max_m"].as_f64().unwrap(), 4.0, "requirement");
    // VOR/DME is answered from the study, and the report says why it is not simulated.
    let q1 = section(e, "navaids");
    assert!(q1["method"].as_str().unwrap().contains("VOR/DME is not simulated"), "{}", q1["method"]);
    // The measured questions: the recorded position and the INS attitude each help, by a lot.
    let q5 = section(e, "geodetic-position");
    let with = figure(q5, "absolute_rms_m.gusts-dgps-pp.smoothed");
    let without = figure(q5, "absolute_rms_m.gusts-dgps-pp.ins-relative");
    assert!(with < 0.5 && without > 5.0 * with, "recorded position {with} m vs INS only {without} m");
    let q6 = section(e, "motion-compensation");
    let none = figure(q6, "absolute_rms_m.gusts-dgps-pp.no-attitude");
    let raw = figure(q6, "absolute_rms_m.gusts-dgps-pp.raw-ins-attitude");
    assert!(raw < 0.5 * none, "raw INS attitude {raw} m vs no attitude {none} m");
    assert!(q6["figures"].as_object().unwrap().keys().any(|k| k.contains("smooth-dgps-pp")), "no smooth flight");
}

#[test]
fn the_figures_are_those_of_study_plan_and_ins_modes_on_the_same_inputs() {
    let (_, e) = evaluated();
    let study = support::json_stdout(&support::run(&[
        "study",
        support::repo_file("pipelines/lasernav-study.toml").to_str().unwrap(),
        "--json",
    ]));
    let case = |variant: &str, navaid: &str, t: Option<u64>| -> &Value {
        study["cases"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| {
                c["variant"] == variant && c["navaid"] == navaid && (t.is_none() || c["interval_s"] == t.unwrap())
            })
            .unwrap_or_else(|| panic!("no study case {variant} {navaid} {t:?}"))
    };
    let q2 = section(e, "fix-rate");
    let mut checked = 0;
    for (name, v) in q2["figures"].as_object().unwrap() {
        let Some(rest) = name.strip_prefix("position_m.") else { continue };
        let parts: Vec<&str> = rest.split('.').collect();
        let navaid = match parts[1] {
            "vordme" => "vor-dme",
            "vordme-retro" => "vor-dme-and-retroreflector",
            "retro" => "retroreflector",
            "gps" => "gps",
            other => panic!("unexpected navaid {other}"),
        };
        let t: u64 = parts[2].trim_end_matches('s').parse().unwrap();
        close(v.as_f64().unwrap(), case(parts[0], navaid, Some(t))["position_max_steady_m"].as_f64().unwrap(), name);
        checked += 1;
    }
    assert!(checked >= 37, "{checked} study figures checked in question 2");
    let q1 = section(e, "navaids");
    close(
        figure(q1, "study_position_m.spec.dgps-pp.1s"),
        case("spec", "dgps-postprocessed", Some(1))["position_max_steady_m"].as_f64().unwrap(),
        "DGPS-PP",
    );
    close(
        figure(q1, "study_position_m.spec.none"),
        case("spec", "none", None)["position_max_steady_m"].as_f64().unwrap(),
        "no fixes",
    );
    let q4 = section(e, "navaid-models");
    close(figure(q4, "retro_sigma_range_m.500ft.45deg"), study["retro_fix_sigma_m"].as_f64().unwrap(), "retro σ_R");
    let q9 = section(e, "disagreements");
    let vor = case("briefing", "vor-dme", Some(2700));
    let want =
        100.0 * (vor["position_max_steady_m"].as_f64().unwrap() / vor["briefing_position_m"].as_f64().unwrap() - 1.0);
    close(figure(q9, "vordme_difference_percent.2700s"), want, "VOR/DME 45 min");
    close(
        figure(q9, "tilt_no_fix_arcmin"),
        case("spec", "none", None)["tilt_max_arcmin"].as_f64().unwrap(),
        "no-fix tilt",
    );
    // Question 3: the periods of `dovetail ins modes` at the study's latitude and speed.
    let modes =
        support::json_stdout(&support::run(&["ins", "modes", "--lat-deg", "35", "--speed-mps", "70", "--json"]));
    let q3 = section(e, "model");
    close(figure(q3, "schuler_period_min"), modes[0]["summary"]["schuler_period_min"].as_f64().unwrap(), "Schuler");
    close(
        figure(q3, "earth_rate_period_h"),
        modes[0]["summary"]["earth_rate_period_h"].as_f64().unwrap(),
        "Earth rate",
    );
    // Question 7: every design as `dovetail plan` plans it, in both rule sets.
    let q7 = section(e, "waypoints");
    for design in ["plan-approx-10x10-gps", "plan-exact-10x10-retro", "plan-approx-6.5x10-retro"] {
        for (rules, extra) in [("planner", None), ("briefing", Some("briefing"))] {
            let file = support::repo_file(&format!("pipelines/{design}.toml"));
            let mut args = vec!["plan", file.to_str().unwrap(), "--json"];
            if let Some(c) = extra {
                args.extend(["--compat", c]);
            }
            let plan = support::json_stdout(&support::run(&args));
            let key = format!("{design}.{rules}");
            close(figure(q7, &format!("waypoints.{key}")), plan["waypoint_load"]["total"].as_f64().unwrap(), &key);
            close(
                figure(q7, &format!("ins_waypoints.{key}")),
                plan["waypoint_load"]["ins_used"].as_f64().unwrap(),
                &key,
            );
            close(figure(q7, &format!("total_h.{key}")), plan["budget"]["total_h"].as_f64().unwrap(), &key);
            close(figure(q7, &format!("rows.{key}")), plan["budget"]["rows"].as_f64().unwrap(), &key);
            close(
                figure(q7, &format!("flight_plans.{key}")),
                plan["flight_plans"].as_array().unwrap().len() as f64,
                &key,
            );
        }
    }
    // The briefing's figures for the recommended design: 396 waypoints, 141 beyond LASERNAV II.
    assert_eq!(figure(q7, "waypoints.plan-approx-10x10-gps.briefing"), 396.0);
}

fn files_of(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out: Vec<(PathBuf, Vec<u8>)> =
        FILES.iter().map(|f| (PathBuf::from(f), std::fs::read(dir.join(f)).unwrap())).collect();
    let mut plots: Vec<_> = std::fs::read_dir(dir.join("plots")).unwrap().map(|e| e.unwrap().path()).collect();
    plots.sort();
    for p in plots {
        out.push((PathBuf::from(p.file_name().unwrap()), std::fs::read(&p).unwrap()));
    }
    out
}

#[test]
fn two_runs_are_byte_identical_and_one_thread_gives_the_same_bytes_as_two() {
    let (dir, _) = evaluated();
    let again = tempfile::tempdir().unwrap();
    evaluate_into(again.path(), "2");
    let one = tempfile::tempdir().unwrap();
    evaluate_into(one.path(), "1");
    let reference = files_of(dir.path());
    assert!(reference.len() > FILES.len(), "no plots written");
    for (what, other) in [("second run", again.path()), ("one thread", one.path())] {
        let got = files_of(other);
        assert_eq!(got.len(), reference.len(), "{what}: files");
        for ((name, a), (_, b)) in reference.iter().zip(&got) {
            assert!(a == b, "{what}: {} differs", name.display());
        }
    }
    let html = String::from_utf8(reference[2].1.clone()).unwrap();
    assert!(!html.contains(dir.path().to_str().unwrap()), "the page names the output folder");
}

#[test]
fn evaluation_html_loads_in_a_browser_with_every_section() {
    let Some(exe) = support::external_tool("chromium") else { return };
    let (dir, e) = evaluated();
    let scratch = tempfile::tempdir().unwrap();
    let shots = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("browser");
    std::fs::create_dir_all(&shots).unwrap();
    let shot = shots.join("evaluation.png");
    let page = super::browser::open(&exe, scratch.path(), &dir.path().join("evaluation.html"), &shot);
    let bad = super::browser::errors(&page.log);
    assert!(bad.is_empty(), "evaluation.html: console errors or failed loads:\n{}", bad.join("\n"));
    assert!(page.dom.contains("data-images=\"ok\""), "the page's check did not run");
    assert!(!page.dom.contains("src=\"") && !page.dom.contains("href=\"http"), "evaluation.html refers to other files");
    for s in e["sections"].as_array().unwrap().iter().chain([&e["recommendation"], &e["disagreements"]]) {
        let id = s["id"].as_str().unwrap();
        let at = page.dom.find(&format!("<section id=\"{id}\"")).unwrap_or_else(|| panic!("section {id} missing"));
        assert!(page.dom[at..].contains("class=\"answer\""), "section {id} has no answer");
    }
    assert!(page.dom.matches("<svg").count() >= 2, "the plots are inline SVG");
    // docs/evaluation.png is this screenshot, copied by hand when the page changes (a test
    // does not write into the source tree).
    eprintln!("screenshot: {}", shot.display());
}

#[test]
fn a_malformed_evaluation_file_is_refused_naming_the_file_and_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read_to_string(support::repo_file("pipelines/evaluation.toml")).unwrap();
    let good = good
        .replace("= \"lasernav", &format!("= \"{}/pipelines/lasernav", support::repo().display()))
        .replace("\"plan-", &format!("\"{}/pipelines/plan-", support::repo().display()));
    for (name, text, key) in [
        ("unknown.toml", good.replace("[requirement]", "[requirement]\nsigma_factr = 3.0"), "sigma_factr"),
        ("range.toml", good.replace("sigma_factor = 3.0", "sigma_factor = -1.0"), "requirement.sigma_factor"),
        ("missing.toml", good.replace("lasernav-ii.toml", "no-such-file.toml"), "inputs.lasernav"),
        ("type.toml", good.replace("seed = 3", "seed = \"three\""), "seed"),
    ] {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        let o = support::run(&["evaluate", path.to_str().unwrap(), "--out", dir.path().join("out").to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{name}: {err}");
        assert!(err.contains("evaluation file") && err.contains(path.to_str().unwrap()), "{name}: {err}");
        assert!(err.contains(key), "{name}: the message does not name `{key}`: {err}");
    }
}
