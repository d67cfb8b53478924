//! `dovetail run` / `dovetail slurm`: reproducible, idempotent, resumable batches over tapes,
//! with a lock per output folder and a summary; the whole chain (ingest → smooth → georef →
//! report) over short simulated flights (one 2-km row of the sample plan, a 64-pixel scanner),
//! one seed per tape.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use std::sync::{Mutex, OnceLock};

use crate::support::{dovetail, run};

/// The scenario of the test flights: the sample plan's first row with short transits.
fn scenario(dir: &Path) -> PathBuf {
    let path = dir.join("flight.toml");
    std::fs::write(
        &path,
        format!(
            "plan = {:?}\nname = \"pipeline test flight\"\nstart_time_s = 1717254000.0\n\
             [flight]\nrows = 1\ntransit_in_s = 10.0\ntransit_out_s = 5.0\n\
             [scanner]\npixels = 64\nline_rate_hz = 20.0\n",
            crate::support::repo_file("pipelines/plan-sample-2rows.toml")
        ),
    )
    .unwrap();
    path
}

/// The simulated flight of `seed` (tape.mcap, retro.csv, …), made once per test process.
fn sim_flight(seed: u64) -> PathBuf {
    static CACHE: OnceLock<(tempfile::TempDir, Mutex<BTreeMap<u64, PathBuf>>)> = OnceLock::new();
    let (root, made) = CACHE.get_or_init(|| (tempfile::tempdir().unwrap(), Mutex::new(BTreeMap::new())));
    let mut made = made.lock().unwrap();
    if let Some(p) = made.get(&seed) {
        return p.clone();
    }
    let out = root.path().join(format!("seed-{seed}"));
    let sc = scenario(root.path());
    let o = run(&["simulate", sc.to_str().unwrap(), "--seed", &seed.to_string(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "simulate: {}", String::from_utf8_lossy(&o.stderr));
    made.insert(seed, out.clone());
    out
}

/// Copies the tape of `seed` to `to`.
fn put_tape(seed: u64, to: &Path) {
    std::fs::copy(sim_flight(seed).join("tape.mcap"), to).unwrap();
}

/// Three tapes and a pipeline file in a scratch folder.
struct Batch {
    dir: tempfile::TempDir,
}

impl Batch {
    fn new(seeds: &[u64]) -> Batch {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join("tapes")).unwrap();
        for (i, &seed) in seeds.iter().enumerate() {
            put_tape(seed, &dir.path().join(format!("tapes/flight-{i}.mcap")));
        }
        std::fs::copy(sim_flight(seeds[0]).join("retro.csv"), dir.path().join("retro.csv")).unwrap();
        let b = Batch { dir };
        b.write_pipeline("out", 1.0);
        b
    }

    fn path(&self, rel: &str) -> PathBuf {
        self.dir.path().join(rel)
    }

    fn write_pipeline(&self, out: &str, pixel: f64) {
        let text = format!(
            "[pipeline]\nname = \"nightly test\"\nout = \"{out}\"\n\n[inputs]\ntapes = [\"tapes/*.mcap\"]\nsurvey = \"retro.csv\"\n\n[grid]\npixel_size_m = {pixel}\n"
        );
        std::fs::write(self.path("nightly.toml"), text).unwrap();
    }

    fn run(&self, extra: &[&str], env: &[(&str, &str)]) -> std::process::Output {
        let mut c = dovetail();
        c.arg("run").arg(self.path("nightly.toml")).arg("--no-progress").args(extra);
        c.env_remove("SLURM_ARRAY_TASK_ID").env_remove("JOB_COMPLETION_INDEX");
        for (k, v) in env {
            c.env(k, v);
        }
        c.output().unwrap()
    }
}

/// Every file under `dir` (relative path → bytes).
fn tree(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(p.strip_prefix(dir).unwrap().display().to_string(), std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// Output trees compared without the lock file (it records its holder's pid) and the log of
/// runs (`.history.jsonl`: when each run finished).
fn outputs(dir: &Path) -> Tree {
    let mut t = tree(dir);
    t.retain(|k, _| !k.ends_with(".lock") && k != dovetail::pipeline::history::FILE);
    Tree(t)
}

/// A folder's files, compared by name and bytes; a mismatch prints only the names that differ.
#[derive(PartialEq)]
struct Tree(BTreeMap<String, Vec<u8>>);

impl std::fmt::Debug for Tree {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let sizes: Vec<String> = self.0.iter().map(|(k, v)| format!("{k} ({} B, {:016x})", v.len(), fnv(v))).collect();
        write!(f, "{sizes:#?}")
    }
}

impl Tree {
    fn keys(&self) -> Vec<&String> {
        self.0.keys().collect()
    }
    fn contains_key(&self, k: &str) -> bool {
        self.0.contains_key(k)
    }
    fn retain(&mut self, f: impl FnMut(&String, &mut Vec<u8>) -> bool) {
        self.0.retain(f)
    }
}

fn fnv(b: &[u8]) -> u64 {
    b.iter().fold(0xcbf29ce484222325u64, |h, &x| (h ^ x as u64).wrapping_mul(0x100000001b3))
}

fn stdout(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn batch_is_reproducible_and_idempotent() {
    let b = Batch::new(&[1, 2, 3]);
    let first = b.run(&[], &[("RAYON_NUM_THREADS", "2")]);
    assert_eq!(first.status.code(), Some(0), "{}\n{}", stdout(&first), String::from_utf8_lossy(&first.stderr));
    assert_eq!(stdout(&first).matches("processed").count(), 3, "{}", stdout(&first));
    let out = outputs(&b.path("out"));
    for id in ["flight-0", "flight-1", "flight-2"] {
        assert!(
            ["manifest.json", "ingest.json", "trajectory.parquet", "trajectory.sbet", "report.json", "report.html"]
                .iter()
                .chain(&["georef.json", "retro.csv", "strips/row_01.tif", "strips/row_01.igm.tif", "mosaic.tif"])
                .all(|f| out.contains_key(&format!("{id}/{f}"))),
            "{:?}",
            out.keys()
        );
        let report: serde_json::Value = serde_json::from_slice(&out.0[&format!("{id}/report.json")]).unwrap();
        assert_eq!(report["georef"]["rows"].as_array().map(|r| r.len()), Some(1), "{id}: {}", report["georef"]);
        assert!(report["counts"]["fixes_applied"].as_u64().unwrap() > 30, "{id}: {}", report["counts"]);
    }
    assert!(out.contains_key("summary.json") && out.contains_key("index.html"));
    // Nothing changed: every tape up to date, and the folder byte-identical.
    let again = b.run(&[], &[]);
    assert_eq!(again.status.code(), Some(0));
    assert_eq!(stdout(&again).matches("up to date").count(), 3, "{}", stdout(&again));
    assert_eq!(outputs(&b.path("out")), out, "a rerun changed the outputs");
    // One thread or two: the same bytes.
    b.write_pipeline("out1", 1.0);
    assert_eq!(b.run(&[], &[("RAYON_NUM_THREADS", "1")]).status.code(), Some(0));
    assert_eq!(outputs(&b.path("out1")), out, "RAYON_NUM_THREADS=1 differs from =2");
    // --force redoes everything, still the same bytes.
    b.write_pipeline("out", 1.0);
    let forced = b.run(&["--force"], &[]);
    assert_eq!(stdout(&forced).matches("processed").count(), 3);
    assert_eq!(outputs(&b.path("out")), out);
    // No temporary names anywhere.
    assert!(
        out.keys().iter().all(|k| !k.contains(".tmp-") && !k.contains(".partial-") && !k.contains(".old-")),
        "{:?}",
        out.keys()
    );
}

#[test]
fn a_changed_parameter_redoes_every_tape_a_changed_tape_only_itself() {
    let b = Batch::new(&[1, 2, 3]);
    assert_eq!(b.run(&[], &[]).status.code(), Some(0));
    b.write_pipeline("out", 0.5);
    let o = b.run(&[], &[]);
    assert_eq!(stdout(&o).matches("processed").count(), 3, "parameter change: {}", stdout(&o));
    put_tape(99, &b.path("tapes/flight-1.mcap"));
    let o = b.run(&[], &[]);
    let s = stdout(&o);
    assert!(
        s.contains("flight-1") && s.lines().find(|l| l.starts_with("flight-1")).unwrap().contains("processed"),
        "{s}"
    );
    assert_eq!(s.matches("up to date").count(), 2, "{s}");
}

#[test]
fn a_changed_smoother_setting_redoes_the_tapes_an_unchanged_one_does_not() {
    // The [model] and [processing] tables change the trajectory as much as [grid] does, so they
    // are part of the parameter hash; a pipeline without them keeps the hash it had.
    let b = Batch::new(&[1]);
    assert_eq!(b.run(&[], &[]).status.code(), Some(0));
    let base = std::fs::read_to_string(b.path("nightly.toml")).unwrap();
    for (table, count) in
        [("", 0), ("\n[model]\ngnss_white_fraction = 0.5\n", 1), ("\n[processing]\nestimate_lever_arm = true\n", 1)]
    {
        std::fs::write(b.path("nightly.toml"), format!("{base}{table}")).unwrap();
        let o = b.run(&[], &[]);
        assert_eq!(o.status.code(), Some(0), "{table}: {}", String::from_utf8_lossy(&o.stderr));
        let s = stdout(&o);
        assert_eq!(s.matches("processed").count(), count, "{table:?}: {s}");
        let r: serde_json::Value =
            serde_json::from_slice(&std::fs::read(b.path("out/flight-0/report.json")).unwrap()).unwrap();
        assert_eq!(r.get("lever_arm").is_some(), table.contains("lever_arm"), "{table:?}: {}", r["lever_arm"]);
        // Back to the first pipeline: its own manifest matches again after one more run.
        std::fs::write(b.path("nightly.toml"), &base).unwrap();
        b.run(&[], &[]);
    }
}

#[test]
fn a_corrupt_tape_fails_alone_with_exit_3() {
    let b = Batch::new(&[1, 2, 3]);
    std::fs::write(b.path("tapes/flight-1.mcap"), b"this is not an MCAP file at all").unwrap();
    let o = b.run(&[], &[]);
    assert_eq!(o.status.code(), Some(3), "{}", stdout(&o));
    let s = stdout(&o);
    assert!(s.lines().find(|l| l.starts_with("flight-1")).unwrap().contains("FAILED"), "{s}");
    assert_eq!(s.matches("processed").count(), 2, "{s}");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(b.path("out/summary.json")).unwrap()).unwrap();
    assert_eq!(summary["failed"], 1);
    let bad = summary["tapes"].as_array().unwrap().iter().find(|t| t["id"] == "flight-1").unwrap();
    assert!(bad["reason"].as_str().unwrap().contains("flight-1.mcap"), "{bad}");
    assert!(!b.path("out/flight-1").exists(), "a failed tape leaves no output folder");
}

#[test]
fn killed_runs_resume_to_the_uninterrupted_result() {
    let b = Batch::new(&[1, 2, 3]);
    b.write_pipeline("reference", 1.0);
    assert_eq!(b.run(&[], &[]).status.code(), Some(0));
    let reference = outputs(&b.path("reference"));
    b.write_pipeline("out", 1.0);
    // Kill at several moments (fixed, so the test is repeatable), rerunning after each.
    for delay_ms in [5u64, 40, 120, 250, 600] {
        let mut child = dovetail()
            .arg("run")
            .arg(b.path("nightly.toml"))
            .args(["--no-progress", "--force"])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(delay_ms));
        let _ = Command::new("kill").args(["-9", &child.id().to_string()]).status();
        let _ = child.wait();
        let o = b.run(&[], &[]);
        assert_eq!(o.status.code(), Some(0), "rerun after kill at {delay_ms} ms: {}", stdout(&o));
        assert_eq!(outputs(&b.path("out")), reference, "after a kill at {delay_ms} ms the rerun differs");
        let left: Vec<String> = tree(&b.path("out"))
            .into_keys()
            .filter(|k| k.contains(".tmp-") || k.contains(".partial-") || k.contains(".old-"))
            .collect();
        assert!(left.is_empty(), "temporary files left: {left:?}");
    }
}

#[test]
fn a_second_run_on_the_same_folder_is_refused() {
    let b = Batch::new(&[1]);
    assert_eq!(b.run(&[], &[]).status.code(), Some(0));
    let _held = dovetail::pipeline::lock::acquire(&b.path("out"), ".dovetail.lock").unwrap();
    let o = b.run(&[], &[]);
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(e.contains("locked by another dovetail run"), "{e}");
    // The holder: this process, since an RFC 3339 UTC stamp (2026-12-19T21:20:00Z).
    let since = format!("pid {} since ", std::process::id());
    let stamp = &e[e.find(&since).unwrap_or_else(|| panic!("no {since:?} in {e}")) + since.len()..];
    let stamp: String = stamp.chars().take(20).collect();
    assert!(is_rfc3339_utc(&stamp), "{stamp:?} is not an RFC 3339 UTC stamp: {e}");
    assert!(!e.contains("SystemTime") && !e.contains("tv_sec"), "{e}");
}

/// `YYYY-MM-DDTHH:MM:SSZ`.
fn is_rfc3339_utc(s: &str) -> bool {
    let b = s.as_bytes();
    b.len() == 20
        && b.iter().enumerate().all(|(i, &c)| match i {
            4 | 7 => c == b'-',
            10 => c == b'T',
            13 | 16 => c == b':',
            19 => c == b'Z',
            _ => c.is_ascii_digit(),
        })
        && (1..=12).contains(&s[5..7].parse::<u32>().unwrap())
        && s[11..13].parse::<u32>().unwrap() < 24
}

#[test]
fn bad_pipeline_files_name_the_key_and_file() {
    let b = Batch::new(&[1]);
    std::fs::write(
        b.path("nightly.toml"),
        "[pipeline]\nname = \"x\"\nout = \"out\"\n[inputs]\ntapes = [\"tapes/*.mcap\"]\nsurvay = \"x.csv\"\n",
    )
    .unwrap();
    let e = String::from_utf8_lossy(&b.run(&[], &[]).stderr).into_owned();
    assert!(e.contains("nightly.toml") && e.contains("survay"), "{e}");
    std::fs::write(
        b.path("nightly.toml"),
        "[pipeline]\nname = \"x\"\nout = \"out\"\n[inputs]\ntapes = [\"none/*.mcap\"]\n",
    )
    .unwrap();
    let o = b.run(&[], &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("inputs.tapes"));
    std::fs::write(b.path("nightly.toml"), "[pipeline]\nname = \"x\"\nout = \"out\"\n[inputs]\ntapes = [\"tapes/*.mcap\"]\n[grid]\nresampling = \"lanczos\"\n").unwrap();
    assert!(String::from_utf8_lossy(&b.run(&[], &[]).stderr).contains("grid.resampling"));
}

#[test]
fn job_array_tasks_and_the_summary_job() {
    let b = Batch::new(&[1, 2, 3]);
    std::fs::write(
        b.path("tapes.txt"),
        "# three tapes\ntapes/flight-0.mcap\ntapes/flight-1.mcap\ntapes/flight-2.mcap\n",
    )
    .unwrap();
    let list = b.path("tapes.txt");
    let l = list.to_str().unwrap();
    // Slurm's and Kubernetes' index variables, and the explicit flag.
    assert_eq!(b.run(&["--tape-list", l], &[("SLURM_ARRAY_TASK_ID", "0")]).status.code(), Some(0));
    assert_eq!(b.run(&["--tape-list", l], &[("JOB_COMPLETION_INDEX", "1")]).status.code(), Some(0));
    assert_eq!(b.run(&["--tape-list", l, "--index", "2"], &[]).status.code(), Some(0));
    assert!(!b.path("out/summary.json").exists(), "tasks do not write the summary");
    let s = b.run(&["--tape-list", l, "--summary-only"], &[]);
    assert_eq!(s.status.code(), Some(0), "{}", stdout(&s));
    let array = outputs(&b.path("out"));
    // The same as a local run of the whole batch.
    b.write_pipeline("local", 1.0);
    assert_eq!(b.run(&[], &[]).status.code(), Some(0));
    assert_eq!(outputs(&b.path("local")), array, "job-array outputs differ from the local run");
    // An index past the end is an error, not a silent success.
    assert_eq!(b.run(&["--tape-list", l, "--index", "3"], &[]).status.code(), Some(1));
    // The scripts.
    let o = run(&["slurm", b.path("nightly.toml").to_str().unwrap(), "--tapes", l, "--max-parallel", "2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let script = std::fs::read_to_string(b.path("local/.slurm/array.sbatch")).unwrap();
    assert!(script.contains("#SBATCH --array=0-2%2"), "{script}");
    assert!(script.contains("task=\"$SLURM_ARRAY_TASK_ID\"") && script.contains("--tape-list"), "{script}");
    assert!(script.contains("--index \"$task\""), "{script}");
    // Today's resources when neither the options nor `[slurm]` say otherwise.
    assert!(script.contains("#SBATCH --cpus-per-task=2\n#SBATCH --mem=2G\n"), "{script}");
    assert!(!script.contains("--partition") && !script.contains("--time") && !script.contains("--account"));
    let submit = std::fs::read_to_string(b.path("local/.slurm/submit.sh")).unwrap();
    assert!(submit.contains("--dependency=afterany:"), "{submit}");
}

/// The same three tapes through a real single-node Slurm (scripts/slurm-localhost.sh), when
/// `.ci/run` could bring one up (it sets DOVETAIL_SLURM=1); says so when it cannot.
#[test]
fn slurm_array_on_a_single_node_cluster() {
    if std::env::var("DOVETAIL_SLURM").as_deref() != Ok("1") {
        eprintln!("NOTE: no local Slurm (DOVETAIL_SLURM unset): the job-array test against sbatch is skipped; scripts/slurm-localhost.sh brings one up");
        return;
    }
    let b = Batch::new(&[1, 2, 3]);
    std::fs::write(b.path("tapes.txt"), "tapes/flight-0.mcap\ntapes/flight-1.mcap\ntapes/flight-2.mcap\n").unwrap();
    let l = b.path("tapes.txt");
    let o = run(&["slurm", b.path("nightly.toml").to_str().unwrap(), "--tapes", l.to_str().unwrap(), "--submit"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Wait (bounded) for the summary the dependent job writes.
    let summary = b.path("out/summary.json");
    for _ in 0..240 {
        if summary.exists() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(500));
    }
    assert!(summary.exists(), "the Slurm summary job did not finish in 120 s");
    let slurm = outputs(&b.path("out"));
    b.write_pipeline("local", 1.0);
    assert_eq!(b.run(&[], &[]).status.code(), Some(0));
    let mut local = outputs(&b.path("local"));
    local.retain(|k, _| !k.starts_with(".slurm/"));
    let mut slurm = slurm;
    slurm.retain(|k, _| !k.starts_with(".slurm/"));
    assert_eq!(slurm, local, "Slurm outputs differ from the local run");
}

#[test]
fn the_sample_pipeline_names_the_committed_sample_tape() {
    let p = dovetail::pipeline::config::Pipeline::load(&crate::support::repo_file("pipelines/sample-nightly.toml"))
        .unwrap();
    assert_eq!(p.tapes.len(), 1, "{:?}", p.tapes);
    assert!(p.tapes[0].ends_with("sample-data/sim/tape.mcap"));
    assert_eq!(p.tape_ids().unwrap(), vec!["tape".to_string()]);
}

#[test]
fn damaged_outputs_are_redone_by_size_or_with_verify_by_hash() {
    let b = Batch::new(&[1]);
    assert_eq!(b.run(&[], &[]).status.code(), Some(0));
    let reference = outputs(&b.path("out"));
    // A truncated strip: the size check finds it and the tape is redone.
    let strip = b.path("out/flight-0/strips/row_01.tif");
    let bytes = std::fs::read(&strip).unwrap();
    std::fs::write(&strip, &bytes[..bytes.len() / 2]).unwrap();
    let o = b.run(&[], &[]);
    assert!(stdout(&o).contains("processed"), "{}", stdout(&o));
    assert_eq!(outputs(&b.path("out")), reference);
    // Same size, different bytes: only --verify re-hashes and finds it.
    let mut flipped = bytes.clone();
    let k = flipped.len() - 1;
    flipped[k] ^= 0xff;
    std::fs::write(&strip, &flipped).unwrap();
    assert!(stdout(&b.run(&[], &[])).contains("up to date"));
    let o = b.run(&["--verify"], &[]);
    assert!(stdout(&o).contains("processed"), "{}", stdout(&o));
    assert_eq!(outputs(&b.path("out")), reference);
}

/// A pipeline over placeholder tapes (`dovetail slurm` and the file checks never read them) and
/// a tape list naming them, for the script tests.
struct Scripted {
    dir: tempfile::TempDir,
}

impl Scripted {
    fn new(tapes: &[&str], extra: &str) -> Scripted {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join("tapes")).unwrap();
        let mut list = String::new();
        for t in tapes {
            std::fs::write(dir.path().join("tapes").join(t), b"placeholder").unwrap();
            list.push_str(&format!("tapes/{t}\n"));
        }
        std::fs::write(dir.path().join("tapes.txt"), list).unwrap();
        let s = Scripted { dir };
        s.pipeline(extra);
        s
    }

    fn path(&self, rel: &str) -> PathBuf {
        self.dir.path().join(rel)
    }

    fn pipeline(&self, extra: &str) {
        std::fs::write(
            self.path("nightly.toml"),
            format!("[pipeline]\nname = \"nightly\"\nout = \"out\"\n[inputs]\ntapes = [\"tapes/*.mcap\"]\n{extra}"),
        )
        .unwrap();
    }

    fn slurm(&self, extra: &[&str]) -> std::process::Output {
        let p = self.path("nightly.toml");
        let l = self.path("tapes.txt");
        let mut args = vec!["slurm", p.to_str().unwrap(), "--tapes", l.to_str().unwrap()];
        args.extend_from_slice(extra);
        run(&args)
    }

    fn array(&self) -> String {
        std::fs::read_to_string(self.path("out/.slurm/array.sbatch")).unwrap()
    }

    fn summary(&self) -> String {
        std::fs::read_to_string(self.path("out/.slurm/summary.sbatch")).unwrap()
    }
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The `#SBATCH` lines of a script.
fn sbatch_lines(script: &str) -> Vec<&str> {
    script.lines().filter(|l| l.starts_with("#SBATCH ")).collect()
}

#[test]
fn slurm_resources_from_the_options_and_the_slurm_table() {
    // From the options.
    let s = Scripted::new(&["a.mcap", "b.mcap"], "");
    let o = s.slurm(&[
        "--partition",
        "long",
        "--time",
        "1-12:00:00",
        "--account",
        "survey-ops",
        "--cpus-per-task",
        "8",
        "--mem",
        "12G",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let array = s.array();
    let lines = sbatch_lines(&array);
    for want in [
        "#SBATCH --array=0-1%4",
        "#SBATCH --partition=long",
        "#SBATCH --time=1-12:00:00",
        "#SBATCH --account=survey-ops",
        "#SBATCH --cpus-per-task=8",
        "#SBATCH --mem=12G",
    ] {
        assert!(lines.contains(&want), "no {want:?} in {lines:#?}");
    }
    assert_eq!(lines.iter().filter(|l| l.starts_with("#SBATCH --cpus-per-task")).count(), 1, "{array}");
    assert_eq!(lines.iter().filter(|l| l.starts_with("#SBATCH --mem")).count(), 1, "{array}");
    // The summary job runs in the same partition and account, within the time limit.
    let summary = s.summary();
    let sl = sbatch_lines(&summary);
    for want in ["#SBATCH --partition=long", "#SBATCH --account=survey-ops", "#SBATCH --time=1-12:00:00"] {
        assert!(sl.contains(&want), "no {want:?} in {summary}");
    }
    assert!(stdout(&o).contains("8 CPUs and 12G each"), "{}", stdout(&o));

    // From `[slurm]`, and the options over it.
    s.pipeline(
        "[slurm]\npartition = \"short\"\ntime = \"90\"\naccount = \"acct\"\ncpus_per_task = 4\nmem = \"512M\"\n",
    );
    let o = s.slurm(&[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let array = s.array();
    let lines = sbatch_lines(&array);
    for want in [
        "#SBATCH --partition=short",
        "#SBATCH --time=90",
        "#SBATCH --account=acct",
        "#SBATCH --cpus-per-task=4",
        "#SBATCH --mem=512M",
    ] {
        assert!(lines.contains(&want), "no {want:?} in {lines:#?}");
    }
    let o = s.slurm(&["--mem", "3G", "--partition", "gpu"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let array = s.array();
    let lines = sbatch_lines(&array);
    for want in ["#SBATCH --partition=gpu", "#SBATCH --mem=3G", "#SBATCH --cpus-per-task=4", "#SBATCH --time=90"] {
        assert!(lines.contains(&want), "no {want:?} in {lines:#?}");
    }
    assert!(!array.contains("--partition=short") && !array.contains("--mem=512M"), "{array}");

    // Bad values on the command line: a usage error naming the option.
    for (opt, v) in [("--cpus-per-task", "0"), ("--mem", "2GB"), ("--time", "2:75:00"), ("--partition", "a b")] {
        let o = s.slurm(&[opt, v]);
        assert_eq!(o.status.code(), Some(2), "{opt} {v}: {}", stderr(&o));
        assert!(stderr(&o).contains(opt), "{opt} {v}: {}", stderr(&o));
    }
}

#[test]
fn a_malformed_slurm_table_is_refused_naming_the_key_and_the_file() {
    let s = Scripted::new(&["a.mcap"], "");
    for (table, key) in [
        ("mem = \"2 GB\"", "slurm.mem"),
        ("mem = \"0G\"", "slurm.mem"),
        ("time = \"12:00:61\"", "slurm.time"),
        ("time = \"1-25:00:00\"", "slurm.time"),
        ("time = \"soon\"", "slurm.time"),
        ("cpus_per_task = 0", "slurm.cpus_per_task"),
        ("cpus_per_task = -2", "slurm.cpus_per_task"),
        ("partition = \"\"", "slurm.partition"),
        ("account = \"a;rm -rf\"", "slurm.account"),
    ] {
        s.pipeline(&format!("[slurm]\n{table}\n"));
        let o = s.slurm(&[]);
        assert_eq!(o.status.code(), Some(1), "{table}: {}", stderr(&o));
        let e = stderr(&o);
        assert!(e.contains(&format!("`{key}`")) && e.contains("nightly.toml"), "{table}: {e}");
        assert!(!s.path("out/.slurm/array.sbatch").exists(), "{table}: scripts written anyway");
        // `dovetail run` loads the same file and refuses it the same way.
        let o = dovetail().arg("run").arg(s.path("nightly.toml")).arg("--no-progress").output().unwrap();
        assert_eq!(o.status.code(), Some(1));
        assert!(stderr(&o).contains(&format!("`{key}`")), "{table}: {}", stderr(&o));
    }
    // An unknown key, like the other tables.
    s.pipeline("[slurm]\nmemory = \"2G\"\n");
    let o = s.slurm(&[]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("memory") && e.contains("nightly.toml"), "{e}");
    // Valid forms are accepted.
    for time in ["30", "30:00", "02:00:00", "1-00", "1-12:30", "3-00:00:00"] {
        s.pipeline(&format!("[slurm]\ntime = \"{time}\"\nmem = \"4096\"\n"));
        let o = s.slurm(&[]);
        assert!(o.status.success(), "time {time}: {}", stderr(&o));
        assert!(s.array().contains(&format!("#SBATCH --time={time}\n")), "{}", s.array());
    }
}

/// Writes a stand-in for the dovetail binary that prints `line` and exits with `$FAKE_RC`.
fn fake_dovetail(dir: &Path, line: &str) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let exe = dir.join("fake-dovetail");
    std::fs::write(&exe, format!("#!/bin/bash\necho '{line}'\necho \"args: $*\" >&2\nexit \"$FAKE_RC\"\n")).unwrap();
    std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).unwrap();
    exe
}

#[test]
fn an_array_task_with_data_loss_succeeds_and_records_it_a_failed_tape_fails() {
    use dovetail::pipeline::slurm::{scripts, write_scripts, Resources};
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path().join("logs dir");
    std::fs::create_dir_all(&logs).unwrap();
    let exe =
        fake_dovetail(dir.path(), "flight-1                 processed (data loss: smooth: GNSS gap of 12.0 s bridged)");
    let s = scripts(
        &exe,
        Path::new("/p/nightly.toml"),
        Path::new("/p/tapes.txt"),
        3,
        2,
        "nightly",
        &logs,
        &Resources::default(),
    );
    write_scripts(&logs, &s).unwrap();
    let task = |rc: i32, index: &str| {
        Command::new("bash")
            .arg(logs.join("array.sbatch"))
            .env("SLURM_ARRAY_TASK_ID", index)
            .env("FAKE_RC", rc.to_string())
            .output()
            .unwrap()
    };
    let marker = logs.join("tape-1.data-loss");
    // Exit 3: the task succeeds, the data loss is recorded with dovetail's line for the tape.
    let o = task(3, "1");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("--index 1"), "{}", stderr(&o));
    assert!(stdout(&o).contains("data loss: smooth: GNSS gap"), "the task's log keeps dovetail's line: {}", stdout(&o));
    let recorded = std::fs::read_to_string(&marker).expect("exit 3 leaves tape-1.data-loss");
    assert!(recorded.starts_with("task 1: flight-1") && recorded.contains("GNSS gap of 12.0 s"), "{recorded}");
    assert!(stderr(&o).contains("finished with data loss"), "{}", stderr(&o));
    // The summary job reports it, and ends COMPLETED on the batch's exit 3.
    let o = Command::new("bash").arg(logs.join("summary.sbatch")).env("FAKE_RC", "3").output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("--summary-only"), "{}", stderr(&o));
    assert!(stdout(&o).contains("data loss: task 1: flight-1") && stdout(&o).contains("GNSS gap"), "{}", stdout(&o));
    // Exit 1 (the tape failed) or anything unexpected fails the task, and a rerun clears the
    // old record.
    for rc in [1, 2, 101] {
        let o = task(rc, "1");
        assert_eq!(o.status.code(), Some(rc), "exit {rc}: {}", stderr(&o));
        assert!(!marker.exists(), "exit {rc} recorded as data loss");
    }
    let o = task(0, "1");
    assert_eq!(o.status.code(), Some(0));
    assert!(!marker.exists());
    // The summary job fails when no summary could be built.
    let o = Command::new("bash").arg(logs.join("summary.sbatch")).env("FAKE_RC", "1").output().unwrap();
    assert_eq!(o.status.code(), Some(1));
}

#[test]
fn a_job_array_task_exits_1_on_a_failed_tape_3_on_data_loss_only() {
    let b = Batch::new(&[1]);
    std::fs::write(b.path("tapes/flight-1.mcap"), b"this is not an MCAP file at all").unwrap();
    std::fs::write(b.path("tapes.txt"), "tapes/flight-0.mcap\ntapes/flight-1.mcap\n").unwrap();
    let l = b.path("tapes.txt");
    let l = l.to_str().unwrap();
    let o = b.run(&["--tape-list", l, "--index", "1"], &[]);
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    assert!(stdout(&o).contains("FAILED"), "{}", stdout(&o));
    let o = b.run(&["--tape-list", l, "--index", "0"], &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stdout(&o));
    // The batch as a whole still says 3 (a tape failed), as before.
    let o = b.run(&["--tape-list", l, "--summary-only"], &[]);
    assert_eq!(o.status.code(), Some(3), "{}", stdout(&o));
}

#[test]
fn the_scripts_folder_is_not_a_tape_output_folder() {
    use dovetail::pipeline::config::Pipeline;
    use dovetail::pipeline::slurm::SCRIPTS_DIR;
    // A tape named slurm.mcap writes to <out>/slurm; the scripts go to <out>/.slurm.
    assert_eq!(Pipeline::tape_id(Path::new("tapes/slurm.mcap")), "slurm");
    assert_ne!(Pipeline::tape_id(Path::new("tapes/slurm.mcap")), SCRIPTS_DIR);
    let s = Scripted::new(&["slurm.mcap", "other.mcap"], "");
    let o = s.slurm(&[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains(&format!("out/{SCRIPTS_DIR}/array.sbatch")), "{}", stdout(&o));
    assert!(s.path("out/.slurm/array.sbatch").is_file() && s.path("out/.slurm/submit.sh").is_file());
    assert!(!s.path("out/slurm").exists(), "the scripts went to the folder of the tape slurm.mcap");
    let array = s.array();
    assert!(array.contains("/out/.slurm/tape-%a.out"), "{array}");
    // The only name a tape could share with it, a hidden one, is refused (with the tape named).
    let s = Scripted::new(&[".slurm.mcap"], "");
    assert_eq!(Pipeline::tape_id(Path::new(".slurm.mcap")), SCRIPTS_DIR);
    let o = s.slurm(&[]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains(".slurm.mcap") && stderr(&o).contains("must not start with '.'"), "{}", stderr(&o));
    assert!(!s.path("out/.slurm/array.sbatch").exists());
}

#[test]
fn outputs_left_out_are_never_written_and_the_rest_is_unchanged() {
    // Issue 15: the selection of outputs is passed into the stages, so nothing is written only
    // to be deleted. The mosaic is built from the rows in memory whether or not their strips are
    // written, so every other output stays byte for byte.
    let b = Batch::new(&[1]);
    assert_eq!(b.run(&[], &[]).status.code(), Some(0));
    let all = outputs(&b.path("out"));
    let base = std::fs::read_to_string(b.path("nightly.toml")).unwrap();
    let cases: [(&str, &str, &[&str]); 2] = [
        ("no-strips", "strips = false\nsbet = false", &["strips/row_01.tif", "trajectory.sbet", "trajectory.smrmsg"]),
        ("no-mosaic", "mosaic = false", &["mosaic.tif", "mosaic.vrt"]),
    ];
    for (name, keys, gone) in cases {
        let text = format!("{}\n[outputs]\n{keys}\n", base.replace("\"out\"", &format!("\"{name}\"")));
        std::fs::write(b.path("nightly.toml"), text).unwrap();
        let o = b.run(&[], &[]);
        assert_eq!(o.status.code(), Some(0), "{name}: {}", String::from_utf8_lossy(&o.stderr));
        let lean = outputs(&b.path(name));
        let files: Vec<String> = lean.keys().into_iter().filter(|k| k.starts_with("flight-0/")).cloned().collect();
        for g in gone {
            assert!(!files.contains(&format!("flight-0/{g}")), "{name}: {g} written: {files:?}");
            assert!(all.contains_key(&format!("flight-0/{g}")), "{name}: {g} is not an output at all");
        }
        if name == "no-strips" {
            assert!(!b.path(&format!("{name}/flight-0/strips")).exists(), "{name}: {files:?}");
        }
        for f in &files {
            let kept = f.trim_start_matches("flight-0/");
            if ["manifest.json", "report.json", "report.html"].contains(&kept) {
                continue; // they list the outputs (and their hashes)
            }
            assert_eq!(lean.0.get(f), all.0.get(f), "{name}: {kept} differs when other outputs are left out");
        }
        assert!(files.iter().any(|f| f.ends_with("georef.json")), "{name}: {files:?}");
    }
}

/// The tape at `from` rewritten to `to`, message for message, under the topic `names` (a
/// recorder that names its topics its own way).
fn write_renamed(from: &Path, to: &Path, names: dovetail::tape::TopicNames) {
    use dovetail::tape::{ReadOptions, Tape, TapeWriter, WriterOptions};
    let tape = Tape::open(from, &ReadOptions { required: vec![], ..ReadOptions::default() }).unwrap();
    let mut w =
        TapeWriter::create(to, &WriterOptions { topics: names, ..WriterOptions::default() }, &tape.metadata).unwrap();
    for m in tape.messages().unwrap() {
        w.write(&m.body).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn a_pipeline_s_topic_renames_are_the_names_it_reads() {
    // A recorder that names every topic its own way, both NavSatFix channels among them: no
    // default name and no guess by type finds /ins/fix, so only the pipeline's [topics] reads
    // the tape — and it must then give the trajectory of the same tape under the contract's
    // names. (Until session 9 [topics] was parsed and hashed but never reached the reader.)
    use dovetail::tape::TopicNames;
    let b = Batch::new(&[4]);
    let tape_path = b.path("tapes/flight-0.mcap");
    assert_eq!(b.run(&[], &[]).status.code(), Some(0));
    let reference = std::fs::read(b.path("out/flight-0/trajectory.parquet")).unwrap();
    let names = TopicNames {
        imu: "/novatel/imu".into(),
        ins_fix: "/novatel/fix".into(),
        ins_velocity: "/novatel/velocity".into(),
        gnss_fix: "/ublox/fix".into(),
        scanner_line: "/cam/line".into(),
        ..TopicNames::default()
    };
    let renamed = b.path("renamed.mcap");
    write_renamed(&tape_path, &renamed, names);
    std::fs::rename(&renamed, &tape_path).unwrap();
    let o = b.run(&[], &[]);
    let s = stdout(&o);
    assert_eq!(o.status.code(), Some(3), "{s}");
    assert!(s.lines().find(|l| l.starts_with("flight-0")).unwrap().contains("FAILED"), "{s}");
    let base = std::fs::read_to_string(b.path("nightly.toml")).unwrap();
    std::fs::write(
        b.path("nightly.toml"),
        format!(
            "{base}\n[topics]\nins_imu = \"/novatel/imu\"\nins_fix = \"/novatel/fix\"\nins_velocity = \
             \"/novatel/velocity\"\ngnss_fix = \"/ublox/fix\"\nscanner_line = \"/cam/line\"\n"
        ),
    )
    .unwrap();
    let o = b.run(&[], &[]);
    assert_eq!(o.status.code(), Some(0), "{}\n{}", stdout(&o), String::from_utf8_lossy(&o.stderr));
    let again = std::fs::read(b.path("out/flight-0/trajectory.parquet")).unwrap();
    assert!(again == reference, "the renamed tape's trajectory differs from the original's");
    let georef: serde_json::Value =
        serde_json::from_slice(&std::fs::read(b.path("out/flight-0/georef.json")).unwrap()).unwrap();
    assert_eq!(georef["rows"].as_array().map(|r| r.len()), Some(1), "{georef}");
}

#[test]
fn process_reads_a_renamed_tape_with_topic_options_and_says_how_without() {
    use dovetail::tape::TopicNames;
    let dir = tempfile::tempdir().unwrap();
    let original = sim_flight(5).join("tape.mcap");
    let names = TopicNames { ins_fix: "/novatel/fix".into(), gnss_fix: "/ublox/fix".into(), ..TopicNames::default() };
    let renamed = dir.path().join("renamed.mcap");
    write_renamed(&original, &renamed, names);
    let process = |tape: &Path, out: &str, extra: &[&str]| {
        let mut args = vec!["process", tape.to_str().unwrap(), "--out"];
        let out = dir.path().join(out);
        args.push(out.to_str().unwrap());
        args.extend_from_slice(extra);
        (run(&args), out)
    };
    let (o, _) = process(&renamed, "without", &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("no channel for ins_fix") && err.contains("--topic STREAM=TOPIC"), "{err}");
    let (o, with) = process(&renamed, "with", &["--topic", "ins_fix=/novatel/fix", "--topic", "gnss_fix=/ublox/fix"]);
    assert!(matches!(o.status.code(), Some(0) | Some(3)), "{}", String::from_utf8_lossy(&o.stderr));
    let (o, reference) = process(&original, "reference", &[]);
    assert!(matches!(o.status.code(), Some(0) | Some(3)), "{}", String::from_utf8_lossy(&o.stderr));
    let read = |d: &Path| std::fs::read(d.join("trajectory.parquet")).unwrap();
    assert!(read(&with) == read(&reference), "the renamed tape's trajectory differs from the original's");
    // `inspect` takes the same renames.
    let o = run(&[
        "inspect",
        renamed.to_str().unwrap(),
        "--json",
        "--topic",
        "ins_fix=/novatel/fix",
        "--topic",
        "gnss_fix=/ublox/fix",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let inspected: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let topic_of = |stream: &str| {
        inspected["streams"].as_array().unwrap().iter().find(|s| s["stream"] == stream).map(|s| s["topic"].clone())
    };
    assert_eq!(topic_of("ins_fix"), Some(serde_json::json!("/novatel/fix")), "{}", inspected["streams"]);
    assert_eq!(topic_of("gnss_fix"), Some(serde_json::json!("/ublox/fix")), "{}", inspected["streams"]);
    let (o, _) = process(&renamed, "bad", &["--topic", "gps=/ublox/fix"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("\"gps\" is not a stream") && err.contains("gnss_fix"), "{err}");
}
