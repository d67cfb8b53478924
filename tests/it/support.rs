//! Shared helpers of the integration tests: running the binary, finding external tools.
// Each test module uses some of the helpers, none uses all of them.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `dovetail` binary Cargo built for these tests.
pub fn dovetail() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dovetail"))
}

/// Runs `dovetail ARGS…` and returns its output.
pub fn run(args: &[&str]) -> Output {
    dovetail().args(args).output().expect("run dovetail")
}

/// The repository root (where Cargo.toml is).
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A file under the repository root.
pub fn repo_file(rel: &str) -> PathBuf {
    repo().join(rel)
}

/// True under CI (`CI=true`), where every cross-check must really run.
pub fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true" || v == "1")
}

/// An external command-line tool (e.g. `ogrinfo`): its path, or `None` with a loud note
/// when it is missing outside CI. Under CI a missing tool fails the test: `.ci/setup`
/// installs it.
pub fn external_tool(name: &str) -> Option<PathBuf> {
    let found = std::env::var_os("PATH")
        .and_then(|paths| std::env::split_paths(&paths).map(|p| p.join(name)).find(|p| p.is_file()));
    match found {
        Some(p) => Some(p),
        None if in_ci() => panic!("{name} is not installed; .ci/setup installs it"),
        None => {
            eprintln!("NOTE: {name} not found; cross-check skipped (run .ci/setup to install it)");
            None
        }
    }
}

/// The Python of the test environment (`$DOVETAIL_PYTHON`, made by `.ci/setup`), if it
/// exists; under CI its absence fails the test.
pub fn python() -> Option<PathBuf> {
    let p = std::env::var_os("DOVETAIL_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/root/.cache/dovetail/venv/bin/python"));
    if p.is_file() {
        Some(p)
    } else if in_ci() {
        panic!("the Python test environment {} is missing; .ci/setup makes it", p.display());
    } else {
        eprintln!("NOTE: Python test environment {} not found; cross-check skipped (run .ci/setup)", p.display());
        None
    }
}

/// Runs a Python snippet with the test environment's interpreter; returns stdout.
pub fn run_python(py: &Path, code: &str, args: &[&str]) -> String {
    let out = Command::new(py).arg("-c").arg(code).args(args).output().expect("run python");
    assert!(out.status.success(), "python failed:\n{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).expect("utf-8")
}

/// Parses a command's stdout as JSON, failing with its stderr when it is not.
pub fn json_stdout(out: &Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "stdout is not JSON ({e}); status {:?}\nstdout: {}\nstderr: {}",
            out.status.code(),
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    })
}
