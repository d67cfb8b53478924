//! The report of one tape, written once: `report.json` (the smoother's [`ProcessReport`], under
//! `georef` the georeferencing summary when that stage ran, under `qc` the quality checks), its
//! PNG plots, `track.svg` (the track's thumbnail, for the batch's index) and `report.html` — a
//! QC report in one self-contained file (every figure inline SVG; it can be mailed): a summary
//! table with a verdict per check (`export::qc`), the map, the plots, then tables of the rest.
//!
//! JSON objects are written with their keys in alphabetical order (serde_json's map), the
//! order report.json has always had.
//! Must not: compute results; it lays out what the stages returned.

use std::fmt::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::html::{badge, esc, head, table, Cell};
use super::qc::{checks, Check, Verdict, VerdictCounts};
use crate::export::atomic::write_atomic;
use crate::export::plot::{svg, write_png, Figure};
use crate::smooth::report::ProcessReport;
use crate::strips::GeorefSummary;

/// A report file could not be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {path}: {detail}")]
pub struct ReportError {
    pub path: PathBuf,
    pub detail: String,
}

/// What one tape's report holds: the trajectory stage's report, and the georeferencing
/// summary beside it (key `georef`) when the pipeline ran that stage.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TapeReport<'a> {
    #[serde(flatten)]
    pub trajectory: &'a ProcessReport,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub georef: Option<&'a GeorefSummary>,
}

impl TapeReport<'_> {
    /// The quality checks of this report.
    pub fn checks(&self) -> Vec<Check> {
        checks(self.trajectory, self.georef)
    }
}

/// The thumbnail of the track beside report.html (the batch's index shows it).
pub const THUMBNAIL: &str = "track.svg";

/// Size of a plot, SVG user units and PNG pixels.
const PLOT_SIZE: (u32, u32) = (1100, 480);
/// Points per series in an inline SVG plot (more than a line of the page can show).
const SVG_POINTS: usize = 1500;

/// report.json's value: the report, with the quality checks under `qc`.
pub fn report_json(report: &TapeReport) -> Result<serde_json::Value, serde_json::Error> {
    let mut v = serde_json::to_value(report)?;
    if let Some(o) = v.as_object_mut() {
        o.insert("qc".into(), serde_json::to_value(report.checks())?);
    }
    Ok(v)
}

/// Writes the figures as PNG into `dir` (kept beside report.html for tools that look for them;
/// the page itself shows the same plots as inline SVG).
pub fn write_figures(dir: &Path, figures: &[Figure]) -> Result<(), ReportError> {
    for f in figures {
        let path = dir.join(f.file);
        write_png(&path, &f.plot, PLOT_SIZE.0, PLOT_SIZE.1)
            .map_err(|e| ReportError { path: path.clone(), detail: e.to_string() })?;
    }
    Ok(())
}

/// Writes `report.json`, `report.html` and `track.svg` into `dir` (the figures' PNGs beside
/// them are [`write_figures`]'s).
pub fn write(dir: &Path, report: &TapeReport, figures: &[Figure]) -> Result<(), ReportError> {
    let json_path = dir.join("report.json");
    let fail = |path: &Path, detail: String| ReportError { path: path.to_path_buf(), detail };
    let value = report_json(report).map_err(|e| fail(&json_path, e.to_string()))?;
    let mut text = serde_json::to_string_pretty(&value).map_err(|e| fail(&json_path, e.to_string()))?;
    if report.georef.is_some() {
        text.push('\n'); // the pipeline's JSON files end with a newline
    }
    write_atomic(&json_path, text.as_bytes()).map_err(|e| fail(&json_path, e.to_string()))?;
    let thumb_path = dir.join(THUMBNAIL);
    let thumb = super::map::thumbnail_svg(&report.trajectory.track);
    write_atomic(&thumb_path, thumb.as_bytes()).map_err(|e| fail(&thumb_path, e.to_string()))?;
    let html_path = dir.join("report.html");
    let page = html(report, figures).map_err(|e| fail(&html_path, e))?;
    write_atomic(&html_path, page.as_bytes()).map_err(|e| fail(&html_path, e.to_string()))
}

/// The page.
fn html(report: &TapeReport, figures: &[Figure]) -> Result<String, String> {
    let r = report.trajectory;
    let checks = report.checks();
    let counts = VerdictCounts::of(&checks);
    let tape = &r.inputs.tape.path;
    let mut out = head(&format!("{tape}: processing report"));
    let _ = writeln!(out, "<h1>Processing report: {}</h1>", esc(tape));
    let span = match (r.track.first(), r.track.last()) {
        (Some(a), Some(b)) => format!(
            "from {} for {:.1} min",
            crate::time::UtcNs::from_secs_f64(a.time_s).to_rfc3339(),
            (b.time_s - a.time_s) / 60.0
        ),
        _ => String::new(),
    };
    let _ = writeln!(
        out,
        "<p class=\"sub\">{} epochs {span}; {} GNSS fixes; {}dovetail {}</p>",
        r.counts.epochs,
        r.counts.fixes,
        if report.georef.is_some() { "trajectory and georeferencing; " } else { "trajectory; " },
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(
        out,
        "<p id=\"verdicts\" data-worst=\"{}\">{}{}{}</p>",
        counts.worst().name(),
        badge(Verdict::Pass, counts.pass),
        badge(Verdict::Warning, counts.warning),
        badge(Verdict::Fail, counts.fail)
    );
    out.push_str(
        "<nav><a href=\"#checks\">Checks</a><a href=\"#map\">Map</a><a href=\"#plots\">Plots</a><a href=\"#details\">Details</a></nav>\n",
    );
    if !r.warnings.is_empty() {
        out.push_str("<h2>Warnings</h2><ul class=\"warnings\">");
        for x in &r.warnings {
            let _ = write!(out, "<li>{}</li>", esc(x));
        }
        out.push_str("</ul>\n");
    }
    out.push_str("<h2 id=\"checks\">Quality checks</h2>\n");
    out.push_str(&summary_table(&checks));
    out.push_str(
        "<p class=\"sub\">Limits and why they have their values: docs/smoother.md, “Quality checks” \
         (constants in <code>dovetail::export::qc</code>).</p>\n",
    );
    out.push_str("<h2 id=\"map\">Map</h2>\n<figure>");
    out.push_str(&super::map::map_svg(&r.track, report.georef));
    out.push_str("<figcaption>The smoothed track");
    if report.georef.is_some() {
        out.push_str(", the rows' footprints (grid boxes of the strips) and the retroreflectors with their residuals (measured − surveyed), exaggerated");
    }
    out.push_str(".</figcaption></figure>\n<h2 id=\"plots\">Plots</h2>\n");
    for f in figures {
        let drawing = svg(&f.plot, PLOT_SIZE.0, PLOT_SIZE.1, SVG_POINTS).map_err(|e| e.to_string())?;
        let _ = writeln!(
            out,
            "<figure>{drawing}<figcaption>{} (also {}).</figcaption></figure>",
            esc(&f.caption),
            esc(f.file)
        );
    }
    out.push_str("<h2 id=\"details\">Details</h2>\n");
    out.push_str(&super::report_tables::trajectory(r));
    if let Some(g) = report.georef {
        out.push_str(&super::report_tables::georef(g));
    }
    if let Some(t) = &r.timings_s {
        // Wall-clock figures: the one part of the page that is not a result (the golden test
        // takes this section out).
        out.push_str("<section id=\"timings\"><h2>Timings</h2>\n");
        out.push_str(&super::html::pairs(vec![
            ("read, s", Cell::num(t.read)),
            ("filter and smoother, s", Cell::num(t.filter_and_smoother)),
            ("total, s", Cell::num(t.total)),
        ]));
        out.push_str("</section>\n");
    }
    out.push_str("</body></html>\n");
    Ok(out)
}

/// The summary table: one row per check, its verdict colour-coded.
fn summary_table(checks: &[Check]) -> String {
    let rows = checks
        .iter()
        .map(|c| {
            vec![
                Cell::Raw(format!("<span class=\"area\">{}</span>", esc(c.area))),
                Cell::text(&c.check),
                Cell::text(&c.figure),
                Cell::Raw(format!("<span class=\"limit\">{}</span>", esc(&c.limit))),
                Cell::Verdict(c.verdict),
            ]
        })
        .collect();
    table(Some("qc-summary"), &["area", "check", "figure", "limits", "verdict"], rows)
}
