//! `dovetail kf`: the briefing's four cases of known solution through the command line, the
//! contract's JSON, malformed input, and the laws the numerics must obey (proptest).
//!
//! Golden numbers and their provenance:
//! - case 1 (F idempotent, Δ = 0.405, Qc = I): Φ = I + F(e^Δ − 1) and
//!   Qd = ΔI + (2c₁ + c₂)F (the briefing's closed forms), evaluated to 20 digits with mpmath
//!   and quoted in issue 2;
//! - case 2 (F = [[−5, −1], [6, 0]], Δ = 0.5): Φ = e^(−2Δ)(F + 3I) − e^(−3Δ)(F + 2I) and the
//!   exact integral for Qd, 20 digits, issue 2; P∞ = [[7/60, −1/12], [−1/12, 67/60]] solves
//!   F P + P Fᵀ + I = 0 by hand;
//! - case 3 (double integrator, Qc = 1e-8·I): Qd = 1e-8·[[Δ + Δ³/3, Δ²/2], [Δ²/2, Δ]].

use std::path::{Path, PathBuf};

use dovetail::kf::expm::{expm, Method};
use dovetail::kf::filter::{forward, smooth};
use dovetail::kf::linalg::mul;
use dovetail::kf::model::{Discrete, Model};
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use serde_json::Value;

use crate::support::{json_stdout, repo_file, run};

fn case(k: usize) -> String {
    repo_file(&format!("sample-data/kf/case{k}.toml")).display().to_string()
}

fn matrix(v: &Value) -> Vec<Vec<f64>> {
    v.as_array()
        .expect("rows")
        .iter()
        .map(|r| r.as_array().expect("row").iter().map(|x| x.as_f64().expect("real number")).collect())
        .collect()
}

fn assert_close(got: &[Vec<f64>], want: &[Vec<f64>], rel: f64, what: &str) {
    let scale = want.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        for (j, (g, w)) in g.iter().zip(w).enumerate() {
            assert!((g - w).abs() <= rel * scale, "{what}[{i}][{j}] = {g:e}, want {w:e} (relative tolerance {rel:e})");
        }
    }
}

fn discretize(k: usize, method: &str) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let out = run(&["kf", "discretize", &case(k), "--method", method, "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v = json_stdout(&out);
    assert_eq!(v["method"], method);
    (matrix(&v["phi"]), matrix(&v["qd"]))
}

#[test]
// The closed form's digits as the briefing's package printed them (20 significant digits).
#[allow(clippy::excessive_precision)]
fn case1_three_methods_match_the_closed_form_digits() {
    let (d, o) = (1.1664341666855889566, 0.16643416668558895655);
    let phi = vec![vec![d, -o, o], vec![-o, d, -o], vec![o, -o, d]];
    let (qdd, qdo) = (0.47798466444607856986, 0.072984664446078569863);
    let qd = vec![vec![qdd, -qdo, qdo], vec![-qdo, qdd, -qdo], vec![qdo, -qdo, qdd]];
    for method in ["pade", "taylor", "closed-form"] {
        let (p, q) = discretize(1, method);
        assert_close(&p, &phi, 1e-13, &format!("case 1 Φ ({method})"));
        assert_close(&q, &qd, 1e-13, &format!("case 1 Qd ({method})"));
    }
}

#[test]
// The digits as the briefing's package printed them (20 significant digits).
#[allow(clippy::excessive_precision)]
fn case2_transition_and_process_noise_digits() {
    let phi = vec![
        vec![-0.066368401897595156391, -0.14474928102301249266],
        vec![0.86849568613807495597, 0.65737800321746730692],
    ];
    let qd = vec![
        vec![0.094357111488044189975, 0.015535882996219171680],
        vec![0.015535882996219171680, 0.64125891801718068851],
    ];
    for method in ["pade", "taylor"] {
        let (p, q) = discretize(2, method);
        assert_close(&p, &phi, 1e-13, &format!("case 2 Φ ({method})"));
        assert_close(&q, &qd, 1e-13, &format!("case 2 Qd ({method})"));
    }
    let out = run(&["kf", "discretize", &case(2), "--method", "closed-form", "--json"]);
    assert_eq!(out.status.code(), Some(1), "case 2's F is not idempotent: the closed form must refuse");
    assert!(String::from_utf8_lossy(&out.stderr).contains("idempotent"));
}

#[test]
fn case2_steady_state_from_both_lyapunov_equations() {
    let want = vec![vec![7.0 / 60.0, -1.0 / 12.0], vec![-1.0 / 12.0, 67.0 / 60.0]];
    let out = run(&["kf", "steady-state", &case(2), "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v = json_stdout(&out);
    assert_close(&matrix(&v["P"]), &want, 1e-12, "P∞ (continuous)");
    assert!(v["mean"].as_array().unwrap().iter().all(|m| m.as_f64() == Some(0.0)));
    // The discrete equation, from a model that gives Φ and Qd directly.
    let dir = tempfile::tempdir().unwrap();
    let (p, q) = discretize(2, "pade");
    let text = format!("phi = {p:?}\nQd = {q:?}\ndt = 0.5\n");
    let file = dir.path().join("case2-discrete.toml");
    std::fs::write(&file, text).unwrap();
    let v = json_stdout(&run(&["kf", "steady-state", file.to_str().unwrap(), "--json"]));
    assert_close(&matrix(&v["P"]), &want, 1e-12, "P∞ (discrete)");
    // An unstable model has no steady state.
    let out = run(&["kf", "steady-state", &case(3), "--json"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not asymptotically stable"));
}

#[test]
fn case3_double_integrator_with_tiny_covariances() {
    let (p, q) = discretize(3, "pade");
    assert_close(&p, &[vec![1.0, 0.5], vec![0.0, 1.0]], 1e-15, "case 3 Φ");
    let want: Vec<Vec<f64>> = vec![vec![13.0 / 24.0 * 1e-8, 1e-8 / 8.0], vec![1e-8 / 8.0, 0.5e-8]];
    assert_close(&q, &want, 1e-13, "case 3 Qd");
    let v = json_stdout(&run(&["kf", "check", &case(3), "--json"]));
    for key in ["P0", "Qd", "R"] {
        assert_eq!(v["positive_definite"][key], true, "1e-8 covariance {key} must be positive definite");
    }
    assert_eq!(v["stable"], false);
    assert_eq!(v["controllability_rank"], 2);
    assert_eq!(v["observability_rank"], 2);
}

#[test]
fn case4_complex_transition_runs_in_complex_arithmetic() {
    let v = json_stdout(&run(&["kf", "check", &case(4), "--json"]));
    assert_eq!(v["stable"], true);
    let eigs = v["eigenvalues"].as_array().unwrap();
    assert_eq!(eigs.len(), 2);
    assert!(eigs.iter().any(|l| l[1].as_f64().unwrap().abs() > 0.1), "Φ of case 4 has complex eigenvalues");
    let sim = json_stdout(&run(&["kf", "simulate", &case(4), "--steps", "400", "--seed", "7", "--json"]));
    assert_eq!(sim["stationarity"]["stationary"], true);
    assert_eq!(sim["stationarity"]["empirical_stationary"], true);
    let x1 = &sim["x"][10][0];
    assert!(x1.is_array() && x1.as_array().unwrap().len() == 2, "complex samples print as [re, im]: {x1}");
}

#[test]
fn stationarity_of_the_four_cases() {
    for (k, want) in [(1, false), (2, true), (3, false), (4, true)] {
        let v = json_stdout(&run(&["kf", "simulate", &case(k), "--steps", "200", "--seed", "3", "--json"]));
        assert_eq!(v["stationarity"]["stationary"], want, "case {k}");
        assert_eq!(v["stationarity"]["empirical_stationary"], want, "case {k} (from the sample functions)");
    }
}

/// All numbers of a JSON document, complex pairs taken as (re, im), real numbers as (x, 0).
fn numbers(v: &Value, out: &mut Vec<(u64, u64)>) {
    match v {
        Value::Number(n) => out.push((n.as_f64().unwrap().to_bits(), 0f64.to_bits())),
        Value::Array(a) if a.len() == 2 && a.iter().all(Value::is_number) && a[1].as_f64() == Some(0.0) => {
            // a [re, 0] pair from --complex, or a real row of two numbers: both flatten alike
            for x in a {
                numbers(x, out)
            }
        }
        Value::Array(a) => a.iter().for_each(|x| numbers(x, out)),
        Value::Object(o) => o.values().for_each(|x| numbers(x, out)),
        _ => {}
    }
}

#[test]
fn complex_mode_gives_identical_results_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    for k in 1..=3 {
        let sim = dir.path().join(format!("sim{k}"));
        let out = run(&["kf", "simulate", &case(k), "--steps", "60", "--seed", "11", "--out", sim.to_str().unwrap()]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let z = sim.join("z.csv");
        let args = ["kf", "run", &case(k), "--measurements", z.to_str().unwrap(), "--smooth", "--json"];
        let real = json_stdout(&run(&args));
        let cplx = json_stdout(&run(&[&args[..], &["--complex"]].concat()));
        // Every complex number must have a zero imaginary part and the real part's exact bits.
        let mut r = Vec::new();
        let mut c = Vec::new();
        for key in ["filtered", "predicted", "smoothed"] {
            numbers(&real[key], &mut r);
            strip_imaginary(&cplx[key], &mut c);
        }
        assert!(!r.is_empty());
        assert_eq!(r.len(), c.len(), "case {k}: same count of numbers");
        let differing = r.iter().zip(&c).filter(|(a, b)| a.0 != b.0).count();
        assert_eq!(differing, 0, "case {k}: {differing} of {} numbers differ between real and complex runs", r.len());
        for method in ["pade", "taylor"] {
            let a = json_stdout(&run(&["kf", "discretize", &case(k), "--method", method, "--json"]));
            let b = json_stdout(&run(&["kf", "discretize", &case(k), "--method", method, "--json", "--complex"]));
            let (mut r, mut c) = (Vec::new(), Vec::new());
            numbers(&a["phi"], &mut r);
            numbers(&a["qd"], &mut r);
            strip_imaginary(&b["phi"], &mut c);
            strip_imaginary(&b["qd"], &mut c);
            assert_eq!(r, c, "case {k} discretize ({method}) differs in complex mode");
        }
    }
}

/// Collects real parts of `[re, im]` pairs, asserting every imaginary part is zero.
fn strip_imaginary(v: &Value, out: &mut Vec<(u64, u64)>) {
    match v {
        Value::Array(a) if a.len() == 2 && a.iter().all(Value::is_number) => {
            assert_eq!(a[1].as_f64(), Some(0.0), "imaginary part must be exactly 0: {v}");
            out.push((a[0].as_f64().unwrap().to_bits(), 0f64.to_bits()));
        }
        Value::Array(a) => a.iter().for_each(|x| strip_imaginary(x, out)),
        Value::Object(o) => o.values().for_each(|x| strip_imaginary(x, out)),
        _ => {}
    }
}

#[test]
fn seeded_simulation_is_bit_identical_and_seed_sensitive() {
    let dir = tempfile::tempdir().unwrap();
    let go = |name: &str, seed: &str| -> PathBuf {
        let d = dir.path().join(name);
        let out = run(&["kf", "simulate", &case(2), "--steps", "500", "--seed", seed, "--out", d.to_str().unwrap()]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        d
    };
    let (a, b, c) = (go("a", "42"), go("b", "42"), go("c", "43"));
    for f in ["x.csv", "z.csv", "stationarity.json"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f} differs for the same seed"
        );
    }
    assert_ne!(std::fs::read(a.join("x.csv")).unwrap(), std::fs::read(c.join("x.csv")).unwrap());
    let header = std::fs::read_to_string(a.join("x.csv")).unwrap();
    assert!(header.starts_with("k,t_s,x1,x2\n"), "{}", &header[..40]);
    assert_eq!(header.lines().count(), 1 + 501, "x.csv holds k = 0..K");
}

#[test]
fn validate_passes_every_cell_of_the_coverage_matrix() {
    let out = run(&["kf", "validate", "--json"]);
    let v = json_stdout(&out);
    assert_eq!(out.status.code(), Some(0), "validate failed: {}", serde_json::to_string_pretty(&v).unwrap());
    assert_eq!(v["failed"], 0);
    // The briefing's matrix: 16 rows, its checkmarks in the same cells.
    let rows = v["matrix"].as_array().unwrap();
    assert_eq!(rows.len(), 16);
    let cases = |i: usize| -> Vec<u64> {
        rows[i]["cells"].as_array().unwrap().iter().map(|c| c["case"].as_u64().unwrap()).collect()
    };
    assert_eq!(cases(0), vec![1, 2]);
    assert_eq!(cases(6), vec![1, 2, 3, 4]);
    assert_eq!(cases(11), vec![2, 4]);
    assert_eq!(cases(12), vec![1, 3]);
    assert_eq!(cases(13), vec![3]);
    assert_eq!(cases(14), vec![1, 2, 3]);
    // The Monte Carlo and spectral figures the issue names.
    let ext = v["extensions"].as_array().unwrap();
    let mc = ext.iter().find(|r| r["function"].as_str().unwrap().starts_with("Monte Carlo")).unwrap();
    let n = &mc["cells"][0]["numbers"];
    assert_eq!(n["runs"], 10_000);
    assert!(n["state_relative"].as_f64().unwrap() <= 0.05 && n["filter_relative"].as_f64().unwrap() <= 0.05, "{n}");
    let psd = &rows[15]["cells"][0]["numbers"];
    assert!(psd["sampled_worst"].as_f64().unwrap() <= 0.10, "{psd}");
    assert!(psd["continuous_worst_fine_step"].as_f64().unwrap() <= 0.10);
    // Human form: the matrix with a pass in every checked cell.
    let text = String::from_utf8(run(&["kf", "validate"]).stdout).unwrap();
    assert!(text.contains("TESTABILITY COVERAGE MATRIX") && !text.contains("FAIL"), "{text}");
}

#[test]
fn missing_components_update_with_what_is_present() {
    // A row with z2 empty must equal a model that measures z1 only.
    let dir = tempfile::tempdir().unwrap();
    let z = dir.path().join("z.csv");
    std::fs::write(&z, "z1,z2\n0.5,\n0.25,-0.1\n,\n").unwrap();
    let full = json_stdout(&run(&["kf", "run", &case(2), "--measurements", z.to_str().unwrap(), "--json"]));
    let only1 = dir.path().join("m.toml");
    std::fs::write(
        &only1,
        "dt = 0.5\nF = [[-5, -1], [6, 0]]\nQc = [[1, 0], [0, 1]]\nH = [[1, 0]]\nR = [[1]]\nP0 = [[1, 0], [0, 1]]\n",
    )
    .unwrap();
    let z1 = dir.path().join("z1.csv");
    std::fs::write(&z1, "z1\n0.5\n").unwrap();
    let part =
        json_stdout(&run(&["kf", "run", only1.to_str().unwrap(), "--measurements", z1.to_str().unwrap(), "--json"]));
    assert_eq!(full["filtered"]["x"][0], part["filtered"]["x"][0]);
    assert_eq!(full["filtered"]["P"][0], part["filtered"]["P"][0]);
    // The empty third row only predicts.
    assert_eq!(full["filtered"]["P"][2], full["predicted"]["P"][2]);
    assert!(full["nis"][2].is_null());
}

#[test]
fn sawtooth_csv_and_png() {
    let dir = tempfile::tempdir().unwrap();
    let out = run(&[
        "kf",
        "covariance",
        &case(2),
        "--steps",
        "40",
        "--update-every",
        "10",
        "--sawtooth",
        dir.path().to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let csv = std::fs::read_to_string(dir.path().join("sawtooth.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "k,t_s,phase,var_x1,var_x2");
    assert_eq!(lines.len(), 1 + 2 * 40, "a predicted and an updated row per step");
    // At an update step the variance drops (the tooth); elsewhere predicted = updated.
    let var = |l: &str| l.split(',').nth(3).unwrap().parse::<f64>().unwrap();
    // step k sits on lines 2k − 1 (predicted) and 2k (updated)
    assert!(var(lines[20]) < var(lines[19]), "step 10: updated below predicted");
    assert_eq!(var(lines[18]), var(lines[17]), "step 9: no update");
    let png = std::fs::read(dir.path().join("sawtooth.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "sawtooth.png is a PNG");
    assert!(std::fs::read_dir(dir.path()).unwrap().all(|e| !e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .contains(".tmp-")));
}

#[test]
fn psd_command_reports_welch_beside_the_model() {
    let dir = tempfile::tempdir().unwrap();
    let out =
        run(&["kf", "simulate", &case(2), "--steps", "20000", "--seed", "5", "--out", dir.path().to_str().unwrap()]);
    assert!(out.status.success());
    let x = dir.path().join("x.csv");
    let png = dir.path().join("psd.png");
    let v = json_stdout(&run(&[
        "kf",
        "psd",
        x.to_str().unwrap(),
        "--dt",
        "0.5",
        "--model",
        &case(2),
        "--json",
        "--plot",
        png.to_str().unwrap(),
    ]));
    let cols = v["columns"].as_array().unwrap();
    assert_eq!(cols.len(), 2, "x1 and x2 (k and t_s skipped)");
    let c = &cols[0];
    let (psd, th) = (c["psd"].as_array().unwrap(), c["theory_sampled"].as_array().unwrap());
    assert_eq!(psd.len(), th.len());
    // Broad agreement over the middle of the band (the strict octave check is in validate).
    let mean = |a: &[Value]| a[10..100].iter().map(|x| x.as_f64().unwrap()).sum::<f64>() / 90.0;
    let ratio = mean(psd) / mean(th);
    assert!((ratio - 1.0).abs() < 0.1, "Welch/theory = {ratio}");
    assert!(png.is_file());
    let bad = run(&["kf", "psd", x.to_str().unwrap(), "--dt", "0.25", "--model", &case(2)]);
    assert_eq!(bad.status.code(), Some(1), "a --dt that contradicts the model is refused");
}

/// Writes `text` to a model file and runs `kf check` on it.
fn check_bad(dir: &Path, name: &str, text: &str) -> String {
    let f = dir.join(name);
    std::fs::write(&f, text).unwrap();
    let out = run(&["kf", "check", f.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1), "{name} must fail cleanly (exit 1), got {:?}", out.status.code());
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(err.contains(name), "the message names the file: {err}");
    err
}

#[test]
fn malformed_models_name_the_key_and_entry() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let base = "dt = 0.5\nF = [[-5, -1], [6, 0]]\nQc = [[1, 0], [0, 1]]\nH = [[1, 0], [0, 1]]\n";
    let e = check_bad(d, "unknown.toml", &format!("{base}R = [[1, 0], [0, 1]]\nQ = [[1]]\n"));
    assert!(e.contains("unknown field `Q`"), "{e}");
    let e = check_bad(d, "shape.toml", &format!("{base}R = [[1, 0], [0, 1, 2]]\n"));
    assert!(e.contains("`R`[1]") && e.contains("3 entries"), "{e}");
    let e = check_bad(d, "nan.toml", &format!("{base}R = [[1, 0], [0, nan]]\n"));
    assert!(e.contains("`R`[1][1]") && e.contains("not finite"), "{e}");
    let e = check_bad(d, "asym.toml", &format!("{base}R = [[1, 0.5], [0.3, 1]]\n"));
    assert!(e.contains("`R`[0][1]") && e.contains("symmetric"), "{e}");
    let e = check_bad(d, "indef.toml", &format!("{base}R = [[1, 2], [2, 1]]\n"));
    assert!(e.contains("`R`") && e.contains("not positive semidefinite"), "{e}");
    let e = check_bad(d, "both.toml", &format!("{base}phi = [[1, 0], [0, 1]]\nR = [[1, 0], [0, 1]]\n"));
    assert!(e.contains("`phi`") && e.contains("not both"), "{e}");
    let e = check_bad(d, "literal.toml", &format!("{base}R = [[1, \"one\"], [0, 1]]\n"));
    assert!(e.contains("`R`[0][1]"), "{e}");
    let e = check_bad(d, "negdt.toml", &base.replace("dt = 0.5", "dt = -1"));
    assert!(e.contains("`dt`"), "{e}");
    let e = check_bad(d, "syntax.toml", "dt = 0.5\nF = [[1, 2]\n");
    assert!(e.contains("line"), "TOML syntax errors carry the line: {e}");
    let e = check_bad(d, "bad.json", "{\"dt\": 0.5, \"F\": [[1]], \"P0\": [[NaN]]}");
    assert!(e.contains("line 1"), "{e}");
    let e = check_bad(d, "hnor.toml", "dt = 0.5\nF = [[-1]]\nQc = [[1]]\nH = [[1]]\n");
    assert!(e.contains("`R`"), "{e}");
}

#[test]
fn measurement_file_errors_name_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let z = dir.path().join("z.csv");
    std::fs::write(&z, "z1,z2\n0.1,0.2\n0.3,nan\n").unwrap();
    let out = run(&["kf", "run", &case(2), "--measurements", z.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("line 3") && e.contains("column 2"), "{e}");
    std::fs::write(&z, "z1\n0.1\n").unwrap();
    let e = String::from_utf8_lossy(&run(&["kf", "run", &case(2), "--measurements", z.to_str().unwrap()]).stderr)
        .to_string();
    assert!(e.contains("m = 2"), "{e}");
}

#[test]
fn usage_errors_exit_2() {
    let out = run(&["kf", "discretize"]);
    assert_eq!(out.status.code(), Some(2));
    let out = run(&["kf", "simulate", &case(2), "--steps", "ten", "--seed", "1"]);
    assert_eq!(out.status.code(), Some(2));
}

// ---- laws ---------------------------------------------------------------------------------

fn small_matrix(n: usize, scale: f64) -> impl Strategy<Value = DMatrix<f64>> {
    proptest::collection::vec(-1.0f64..1.0, n * n).prop_map(move |v| DMatrix::from_vec(n, n, v) * scale)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, .. ProptestConfig::default() })]

    /// exp(A)·exp(−A) = I for both methods, and they agree with each other.
    #[test]
    fn exp_times_exp_of_negative_is_identity(a in (1usize..7).prop_flat_map(|n| small_matrix(n, 3.0))) {
        let n = a.nrows();
        for method in [Method::Pade, Method::Taylor] {
            let (e, _) = expm(&a, method).unwrap();
            let (f, _) = expm(&(-&a), method).unwrap();
            let err = (mul(&e, &f) - DMatrix::identity(n, n)).amax();
            let scale = e.amax() * f.amax();
            prop_assert!(err <= 1e-12 * scale.max(1.0), "{method:?}: ‖e^A e^-A − I‖ = {err:e}");
        }
        let (p, _) = expm(&a, Method::Pade).unwrap();
        let (t, _) = expm(&a, Method::Taylor).unwrap();
        prop_assert!((&p - &t).amax() <= 1e-12 * p.amax().max(1.0));
    }

    /// The RTS covariance never exceeds the filter's, on random stable systems.
    #[test]
    fn smoothed_covariance_at_most_filtered(f in small_matrix(3, 1.0), h in proptest::collection::vec(-1.0f64..1.0, 3), zs in proptest::collection::vec(-5.0f64..5.0, 12)) {
        let phi = f * 0.5; // ‖Φ‖ ≤ 1.5 → possibly unstable; the law holds regardless
        let sys = Discrete { dt_s: 1.0, phi, qd: DMatrix::identity(3, 3) * 0.1, h: DMatrix::from_row_slice(1, 3, &h), r: DMatrix::identity(1, 1) };
        let z: Vec<Vec<Option<f64>>> = zs.iter().map(|v| vec![Some(*v)]).collect();
        let run = forward(&sys, &DVector::zeros(3), &DMatrix::identity(3, 3), &z).unwrap();
        let sm = smooth(&sys, &run).unwrap();
        for (fe, se) in run.filtered().iter().zip(&sm) {
            let min = (&fe.p - &se.p).symmetric_eigenvalues().min();
            prop_assert!(min >= -1e-10 * fe.p.amax(), "λmin(P_f − P_s) = {min:e}");
        }
    }

    /// Arbitrary text never panics the model parser.
    #[test]
    fn model_parser_never_panics(text in r#"[\[\]a-zA-Z0-9_=.,+\-" \n]{0,200}"#) {
        let _ = Model::parse(&text, false, Path::new("fuzz.toml"));
        let _ = Model::parse(&text, true, Path::new("fuzz.json"));
    }

    /// Well-formed but random models: parsing either succeeds or names a key; never panics.
    #[test]
    fn random_models_fail_cleanly(n in 1usize..4, vals in proptest::collection::vec(-2.0f64..2.0, 40)) {
        let m = |k: usize| -> String {
            let rows: Vec<String> = (0..n).map(|i| format!("[{}]", (0..n).map(|j| format!("{}", vals[(k * 9 + i * n + j) % 40])).collect::<Vec<_>>().join(", "))).collect();
            format!("[{}]", rows.join(", "))
        };
        let text = format!("dt = 0.1\nF = {}\nQc = {}\nH = {}\nR = {}\nP0 = {}\n", m(0), m(1), m(2), m(3), m(4));
        match Model::parse(&text, false, Path::new("random.toml")) {
            Ok(model) => { let _ = model.system::<f64>().and_then(|s| s.discrete(Method::Pade)); }
            Err(e) => prop_assert!(e.to_string().contains("random.toml") && e.to_string().contains('`'), "{e}"),
        }
    }
}

#[test]
fn committed_sample_measurements_regenerate_from_their_seed() {
    // sample-data/kf/README.md: `kf simulate case2.toml --steps 200 --seed 1991`.
    let dir = tempfile::tempdir().unwrap();
    let out =
        run(&["kf", "simulate", &case(2), "--steps", "200", "--seed", "1991", "--out", dir.path().to_str().unwrap()]);
    assert!(out.status.success());
    let made = std::fs::read(dir.path().join("z.csv")).unwrap();
    let committed = std::fs::read(repo_file("sample-data/kf/case2-z.csv")).unwrap();
    assert!(made == committed, "sample-data/kf/case2-z.csv no longer regenerates from seed 1991");
}

/// The `x_i = …  σ = …` lines under `heading` in a `kf run` summary.
fn summary_block(text: &str, heading: &str) -> Vec<(f64, f64)> {
    text.lines()
        .skip_while(|l| !l.starts_with(heading))
        .skip(1)
        .take_while(|l| l.starts_with("  x"))
        .map(|l| {
            let (x, s) = l.split_once("σ =").expect("σ on the line");
            let x = x.split_once('=').expect("x = …").1.trim().parse::<f64>().expect("x");
            (x, s.trim().parse::<f64>().expect("σ"))
        })
        .collect()
}

#[test]
fn the_summary_s_smoothed_first_step_is_the_json_s_rts_smoother_s() {
    // The summary comes from the adjoint (Bryson–Frazier) pass, the JSON from the stored RTS
    // pass: the same smoother, so they agree to the 8 digits printed; the filtered x(K|K) is
    // the same forward pass's and prints identically.
    let dir = tempfile::tempdir().unwrap();
    for k in 1..=3 {
        let sim = dir.path().join(format!("sim{k}"));
        let out = run(&["kf", "simulate", &case(k), "--steps", "400", "--seed", "5", "--out", sim.to_str().unwrap()]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let z = sim.join("z.csv");
        // Some rows and components missing, so steps without an update and partial ones occur.
        let text = std::fs::read_to_string(&z).unwrap();
        let thinned: Vec<String> = text
            .lines()
            .enumerate()
            .map(|(i, l)| match i {
                0 => l.to_string(),
                i if i % 9 == 4 => l.split(',').map(|_| "").collect::<Vec<_>>().join(","),
                i if i % 5 == 2 => {
                    let mut cells: Vec<&str> = l.split(',').collect();
                    cells[0] = "";
                    cells.join(",")
                }
                _ => l.to_string(),
            })
            .collect();
        std::fs::write(&z, thinned.join("\n") + "\n").unwrap();
        let base = ["kf", "run", &case(k), "--measurements", z.to_str().unwrap(), "--smooth"];
        let summary = run(&base);
        assert!(summary.status.success(), "{}", String::from_utf8_lossy(&summary.stderr));
        let summary = String::from_utf8_lossy(&summary.stdout).to_string();
        let json = json_stdout(&run(&[&base[..], &["--json"]].concat()));
        let first = summary_block(&summary, "smoothed x(1|K)");
        let x = json["smoothed"]["x"][0].as_array().unwrap();
        let p = matrix(&json["smoothed"]["P"][0]);
        assert_eq!(first.len(), x.len(), "case {k}: {summary}");
        for (i, (xs, ss)) in first.iter().enumerate() {
            let (xj, sj) = (x[i].as_f64().unwrap(), p[i][i].sqrt());
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-7 * b.abs().max(1e-300);
            assert!(
                close(*xs, xj) && close(*ss, sj),
                "case {k}, x{}: summary {xs:e} σ {ss:e}, RTS {xj:e} σ {sj:e}",
                i + 1
            );
        }
        let last = summary_block(&summary, "filtered x(K|K)");
        let xf = json["filtered"]["x"].as_array().unwrap().last().unwrap().as_array().unwrap();
        for (i, (xs, _)) in last.iter().enumerate() {
            assert_eq!(
                format!("{:.7E}", xs),
                format!("{:.7E}", xf[i].as_f64().unwrap()),
                "case {k}: filtered x{}",
                i + 1
            );
        }
    }
}
