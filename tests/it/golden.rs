//! Output hashes: every file the sample pipeline writes, and every file `dovetail process`
//! writes for the external tapes, hashed and compared with `tests/golden/outputs.sha256`.
//!
//! A restructuring (issue 15) must leave every byte as it was; this test shows it. A change
//! that alters the outputs on purpose (a smoother fix, a new report table) re-blesses the file
//! in the same commit, so the commit log says which change moved which output:
//!
//! ```sh
//! DOVETAIL_BLESS=1 cargo test --release golden
//! ```
//!
//! The simulator's own outputs are held the same way by
//! `sim::the_committed_sample_regenerates_byte_for_byte`.

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;

use sha2::{Digest, Sha256};

use super::support;

/// Files that carry the run's pid or wall time, not its results: the lock, and the batch's log
/// of runs (pipeline::history).
const NOT_OUTPUTS: [&str; 2] = [".dovetail.lock", ".history.jsonl"];

/// The report's `timings_s` (wall-clock seconds of each step) taken out: the one part of an
/// output that is not a result.
fn without_timings(name: &str, bytes: Vec<u8>) -> Vec<u8> {
    match name {
        "report.json" => {
            let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
            if let Some(o) = v.as_object_mut() {
                o.remove("timings_s");
            }
            serde_json::to_vec(&v).unwrap()
        }
        "report.html" => {
            // The page's `<section id="timings">…</section>` (export::report), nothing else.
            let text = String::from_utf8(bytes).unwrap();
            let Some(start) = text.find("<section id=\"timings\">") else { return text.into_bytes() };
            let end = start + text[start..].find("</section>").expect("the timings section ends");
            format!("{}{}", &text[..start], &text[end..]).into_bytes()
        }
        _ => bytes,
    }
}

fn hash_tree(root: &Path, prefix: &str, into: &mut BTreeMap<String, String>) {
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            let name = path.file_name().unwrap().to_string_lossy().to_string();
            if NOT_OUTPUTS.contains(&name.as_str()) {
                continue;
            }
            let rel = path.strip_prefix(root).unwrap().to_string_lossy().replace('\\', "/");
            let digest = Sha256::digest(without_timings(&name, fs::read(&path).unwrap()));
            let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
            into.insert(format!("{prefix}/{rel}"), hex);
        }
    }
}

fn outputs() -> BTreeMap<String, String> {
    let tmp = tempfile::tempdir().unwrap();
    let mut hashes = BTreeMap::new();

    // The sample pipeline, as the README runs it, into a temporary folder.
    let text = fs::read_to_string(support::repo_file("pipelines/sample-nightly.toml")).unwrap();
    let out = tmp.path().join("sample");
    let text = text.replace("\"../out/sample\"", &format!("{:?}", out.to_str().unwrap()));
    assert!(text.contains(out.to_str().unwrap()), "the sample pipeline's `out` key moved");
    let pipeline = support::repo_file("pipelines/.golden-sample.toml");
    fs::write(&pipeline, text).unwrap();
    let run = support::run(&["run", pipeline.to_str().unwrap(), "--no-progress"]);
    fs::remove_file(&pipeline).unwrap();
    assert!(
        matches!(run.status.code(), Some(0) | Some(3)),
        "sample pipeline: {:?}\n{}",
        run.status,
        String::from_utf8_lossy(&run.stderr)
    );
    hash_tree(&out, "sample", &mut hashes);

    // The external tapes through `process` with every default.
    let external = support::repo().join("../shared/external-tapes");
    if external.join("README.md").is_file() {
        for name in ["strapdown-dropout-12", "strapdown-dropout-16", "strapdown-rows-15"] {
            let dir = tmp.path().join(name);
            // Run beside the tape, so the report names it `tape.mcap` wherever the clone is.
            let o = support::dovetail()
                .current_dir(external.join(name))
                .args(["process", "tape.mcap", "--out", dir.to_str().unwrap()])
                .output()
                .unwrap();
            assert!(
                matches!(o.status.code(), Some(0) | Some(3)),
                "{name}: {:?}\n{}",
                o.status,
                String::from_utf8_lossy(&o.stderr)
            );
            hash_tree(&dir, name, &mut hashes);
        }
    } else {
        assert!(!support::in_ci(), "../shared/external-tapes is missing: CI lays shared/ beside the clone");
        eprintln!("NOTE: ../shared/external-tapes not found; only the sample pipeline is hashed");
    }
    hashes
}

fn read_golden(text: &str) -> BTreeMap<String, String> {
    text.lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .map(|l| {
            let (hash, name) = l.split_once("  ").unwrap_or_else(|| panic!("bad golden line {l:?}"));
            (name.to_string(), hash.to_string())
        })
        .collect()
}

#[test]
fn golden_outputs_are_byte_identical() {
    let path = support::repo_file("tests/golden/outputs.sha256");
    let now = outputs();
    if std::env::var_os("DOVETAIL_BLESS").is_some() {
        let mut text = String::from(
            "# sha256 of every output of the sample pipeline and of `dovetail process` on the\n\
             # external tapes (tests/it/golden.rs); re-bless: DOVETAIL_BLESS=1 cargo test --release golden\n",
        );
        for (name, hash) in &now {
            text.push_str(&format!("{hash}  {name}\n"));
        }
        fs::create_dir_all(path.parent().unwrap()).unwrap();
        fs::write(&path, text).unwrap();
        eprintln!("blessed {} outputs into {}", now.len(), path.display());
        return;
    }
    let golden = read_golden(&fs::read_to_string(&path).unwrap());
    let mut wrong = Vec::new();
    for (name, hash) in &golden {
        match now.get(name) {
            None if name.starts_with("strapdown-") && !now.keys().any(|k| k.starts_with("strapdown-")) => {}
            None => wrong.push(format!("missing now: {name}")),
            Some(h) if h != hash => wrong.push(format!("changed: {name}")),
            Some(_) => {}
        }
    }
    for name in now.keys().filter(|k| !golden.contains_key(*k)) {
        wrong.push(format!("new output: {name}"));
    }
    assert!(
        wrong.is_empty(),
        "{} of {} outputs differ from tests/golden/outputs.sha256:\n  {}\n\
         (a change of results on purpose re-blesses: DOVETAIL_BLESS=1 cargo test --release golden)",
        wrong.len(),
        golden.len(),
        wrong.join("\n  ")
    );
    // The test can fail: the hashes are of real files, and there are many.
    assert!(golden.len() >= 30, "only {} golden outputs", golden.len());
}
