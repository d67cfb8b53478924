//! The HTML pages in a real browser: the sample pipeline into a scratch folder, then its
//! `tape/report.html` and `index.html` opened by headless Chromium (Debian's `chromium`,
//! installed by `.ci/setup`; skipped with a note outside CI when it is missing). A page fails on
//! a console error, a file it cannot load, an image that does not decode (the pages' own check
//! sets `data-images` on `<html>`), a missing summary table; each is also screenshotted into
//! `target/tmp/browser/` (the README's pictures are these, copied to docs/).

use std::path::{Path, PathBuf};
use std::process::Command;

use super::support;

/// Runs the sample pipeline into `dir/sample`, with `extra` appended to the pipeline file.
pub(crate) fn sample_into(dir: &Path, extra: &str) -> PathBuf {
    let out = dir.join("sample");
    let text = std::fs::read_to_string(support::repo_file("pipelines/sample-nightly.toml")).unwrap();
    let text = text
        .replace("\"../out/sample\"", &format!("{:?}", out.to_str().unwrap()))
        .replace("\"../sample-data/", &format!("\"{}/sample-data/", support::repo().display()));
    let pipeline = dir.join("sample.toml");
    std::fs::write(&pipeline, format!("{text}\n{extra}")).unwrap();
    let run = support::run(&["run", pipeline.to_str().unwrap(), "--no-progress"]);
    assert!(matches!(run.status.code(), Some(0) | Some(3)), "{}", String::from_utf8_lossy(&run.stderr));
    out
}

/// What Chromium made of a page: the DOM after the load event, and its log (also used by the
/// evaluation's page test, `evaluate.rs`).
pub(crate) struct Loaded {
    pub(crate) dom: String,
    pub(crate) log: String,
}

fn chromium(exe: &Path, profile: &Path, args: &[&str], page: &Path) -> std::process::Output {
    Command::new(exe)
        .args(["--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run", "--hide-scrollbars"])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(["--enable-logging=stderr", "--v=0", "--virtual-time-budget=5000"])
        .args(args)
        .arg(format!("file://{}", page.display()))
        .output()
        .expect("run chromium")
}

pub(crate) fn open(exe: &Path, scratch: &Path, page: &Path, screenshot: &Path) -> Loaded {
    let profile = scratch.join(format!("profile-{}", page.file_stem().unwrap().to_string_lossy()));
    let o = chromium(exe, &profile, &["--dump-dom"], page);
    assert!(o.status.success(), "chromium on {}: {}", page.display(), String::from_utf8_lossy(&o.stderr));
    let shot =
        chromium(exe, &profile, &[&format!("--screenshot={}", screenshot.display()), "--window-size=1280,2000"], page);
    assert!(shot.status.success(), "screenshot of {}: {}", page.display(), String::from_utf8_lossy(&shot.stderr));
    let png = std::fs::read(screenshot).unwrap();
    assert!(png.starts_with(b"\x89PNG") && png.len() > 10_000, "{} is no screenshot", screenshot.display());
    Loaded {
        dom: String::from_utf8_lossy(&o.stdout).into_owned(),
        log: format!("{}{}", String::from_utf8_lossy(&o.stderr), String::from_utf8_lossy(&shot.stderr)),
    }
}

/// The console errors and failed loads in a Chromium log.
pub(crate) fn errors(log: &str) -> Vec<&str> {
    log.lines()
        .filter(|l| {
            l.contains("Uncaught")
                || l.contains("ERR_FILE_NOT_FOUND")
                || l.contains("Failed to load")
                || l.contains(":CONSOLE(") // the pages log nothing: any console message is a fault
        })
        .collect()
}

#[test]
fn errors_are_found_in_a_log() {
    let log = "[1:2:INFO:CONSOLE(1)] \"Uncaught ReferenceError: x is not defined\", source: file:///a.html (1)\n\
               [1:2:ERROR:dbus/bus.cc:405] Failed to connect to the bus\n";
    assert_eq!(errors(log).len(), 1, "{:?}", errors(log));
}

#[test]
fn the_reports_load_in_a_browser_without_errors() {
    let Some(exe) = support::external_tool("chromium") else { return };
    let tmp = tempfile::tempdir().unwrap();
    // An earlier run with other results (the unaided INS) for the index's trend, then the
    // sample as the README runs it.
    sample_into(tmp.path(), "[aiding]\ngnss = false\n");
    let out = sample_into(tmp.path(), "");
    let shots = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("browser");
    std::fs::create_dir_all(&shots).unwrap();
    let report = open(&exe, tmp.path(), &out.join("tape/report.html"), &shots.join("report.png"));
    let index = open(&exe, tmp.path(), &out.join("index.html"), &shots.join("index.png"));
    for (name, page) in [("report.html", &report), ("index.html", &index)] {
        let bad = errors(&page.log);
        assert!(bad.is_empty(), "{name}: console errors or failed loads:\n{}", bad.join("\n"));
        // The page's own check ran (the load event fired) and every image decoded.
        assert!(
            page.dom.contains("data-images=\"ok\""),
            "{name}: images not all loaded: {}",
            &page.dom[..page.dom.len().min(400)]
        );
        assert!(!page.dom.contains("src=\"http") && !page.dom.contains("href=\"http"), "{name} refers to the network");
    }
    // The summary table, with a verdict in every row, before the map and the plots.
    let d = &report.dom;
    let table = d.find("id=\"qc-summary\"").expect("the summary table is in the DOM");
    let rows = d[table..].split("</table>").next().unwrap();
    let verdicts = rows.matches("class=\"verdict ").count();
    assert!(verdicts >= 15, "{verdicts} verdict cells");
    assert_eq!(rows.matches("<tr>").count(), verdicts + 1, "a row without a verdict");
    let map = d.find("class=\"map\"").expect("the map");
    assert!(table < map, "the summary comes first");
    assert!(d.matches("<svg").count() >= 6, "the map and the plots are inline SVG");
    // Self-contained: no image or link to a file beside it.
    assert!(!d.contains("<img") && !d.contains("src=\""), "report.html refers to other files");
    // The index: the tape's row with its thumbnail and a link that resolves.
    assert!(index.dom.contains("href=\"tape/report.html\""), "{}", index.dom);
    let tapes = index.dom.find("id=\"tapes\"").expect("the tapes table");
    assert!(index.dom[tapes..].split("</table>").next().unwrap().contains("<svg class=\"thumb\""), "no thumbnail");
    let trend = index.dom.find("id=\"trend\"").expect("the trend table");
    let trend = index.dom[trend..].split("</table>").next().unwrap();
    assert_eq!(trend.matches("<tr>").count(), 3, "header, this run, the earlier run: {trend}");
    eprintln!("screenshots: {} and {}", shots.join("report.png").display(), shots.join("index.png").display());
}
