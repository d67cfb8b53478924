//! The batch's `index.html`: per tape its status, key figures read back from its report.json
//! (smoothed horizontal σ RMS, fixes rejected, the checks' verdicts counted), the track's
//! thumbnail (the tape folder's track.svg, inline) and a link to its report; then the batch
//! against earlier runs (the trend of `pipeline::history`).
//! Must not: put anything non-reproducible on the page (no time of this run): two runs of the
//! same inputs give the same bytes.

use std::fmt::Write;
use std::path::Path;

use serde::Deserialize;

use super::batch::{BatchResult, Status};
use super::history::{RunRecord, TrendRow};
use crate::export::html::{badge, esc, head, table, Cell};
use crate::export::qc::{Verdict, VerdictCounts};

/// The figures of one tape the index shows, read back from its folder.
#[derive(Debug, Clone, Default)]
pub struct TapeFigures {
    pub sigma_horizontal_rms_m: Option<f64>,
    pub fixes_rejected: Option<u64>,
    pub verdicts: Option<VerdictCounts>,
    pub thumbnail: Option<String>,
}

/// The parts of report.json the index reads.
#[derive(Deserialize)]
struct ReportFigures {
    smoothed_sigma: Option<SigmaPart>,
    counts: Option<CountsPart>,
    #[serde(default)]
    qc: Vec<CheckPart>,
}

#[derive(Deserialize)]
struct SigmaPart {
    horizontal_rms_m: Option<f64>,
}

#[derive(Deserialize)]
struct CountsPart {
    fixes_rejected: u64,
}

#[derive(Deserialize)]
struct CheckPart {
    verdict: Verdict,
}

impl TapeFigures {
    /// The figures in a tape's folder; whatever is missing (no report, an older report) is
    /// `None`.
    pub fn read(dir: &Path) -> TapeFigures {
        let report: Option<ReportFigures> =
            std::fs::read_to_string(dir.join("report.json")).ok().and_then(|t| serde_json::from_str(&t).ok());
        let thumbnail = std::fs::read_to_string(dir.join(crate::export::report::THUMBNAIL))
            .ok()
            .filter(|s| s.starts_with("<svg") && s.trim_end().ends_with("</svg>"));
        let Some(r) = report else { return TapeFigures { thumbnail, ..TapeFigures::default() } };
        let mut verdicts = VerdictCounts::default();
        for c in &r.qc {
            match c.verdict {
                Verdict::Pass => verdicts.pass += 1,
                Verdict::Warning => verdicts.warning += 1,
                Verdict::Fail => verdicts.fail += 1,
            }
        }
        TapeFigures {
            sigma_horizontal_rms_m: r.smoothed_sigma.and_then(|s| s.horizontal_rms_m),
            fixes_rejected: r.counts.map(|c| c.fixes_rejected),
            verdicts: (!r.qc.is_empty()).then_some(verdicts),
            thumbnail,
        }
    }
}

fn opt_num(v: Option<f64>) -> Cell {
    v.map_or(Cell::text("–"), Cell::num)
}

fn verdict_badges(v: &VerdictCounts) -> String {
    format!("{}{}{}", badge(Verdict::Pass, v.pass), badge(Verdict::Warning, v.warning), badge(Verdict::Fail, v.fail))
}

/// The page. `report` is the file each tape's link opens.
pub fn page(b: &BatchResult, figures: &[TapeFigures], current: &RunRecord, trend: &[TrendRow], report: &str) -> String {
    let mut out = head(&b.pipeline);
    let _ = writeln!(out, "<h1>{}</h1>", esc(&b.pipeline));
    let _ = writeln!(
        out,
        "<p class=\"sub\">{} tape{}, {} failed, {} with data loss; median horizontal σ (RMS) {} m. Stages: {}. dovetail {}.</p>",
        current.tapes,
        if current.tapes == 1 { "" } else { "s" },
        current.failed,
        current.with_data_loss,
        current.median_sigma_horizontal_rms_m.map_or("–".to_string(), crate::export::qc::number),
        esc(&b.stages.join(" → ")),
        esc(&current.dovetail_version)
    );
    let mut all = VerdictCounts::default();
    for v in figures.iter().filter_map(|f| f.verdicts.as_ref()) {
        all.pass += v.pass;
        all.warning += v.warning;
        all.fail += v.fail;
    }
    let _ = writeln!(out, "<p id=\"verdicts\">Checks of all tapes: {}</p>", verdict_badges(&all));
    out.push_str("<h2>Tapes</h2>\n");
    let rows = b
        .tapes
        .iter()
        .zip(figures)
        .map(|(t, f)| {
            let ok = t.status != Status::Failed;
            let status = if ok {
                "<span class=\"badge pass\">ok</span>".to_string()
            } else {
                format!("<span class=\"badge fail\">failed</span> {}", esc(t.reason.as_deref().unwrap_or("")))
            };
            let link =
                if ok { format!("<a href=\"{0}/{1}\">{0}/{1}</a>", esc(&t.id), esc(report)) } else { String::new() };
            vec![
                Cell::Raw(f.thumbnail.clone().unwrap_or_default()),
                Cell::text(&t.id),
                Cell::Raw(status),
                opt_num(f.sigma_horizontal_rms_m),
                f.fixes_rejected.map_or(Cell::text("–"), Cell::int),
                Cell::Raw(f.verdicts.as_ref().map_or("–".to_string(), verdict_badges)),
                Cell::text(if t.data_loss.is_empty() { "none".to_string() } else { t.data_loss.join("; ") }),
                Cell::Raw(link),
            ]
        })
        .collect();
    out.push_str(&table(
        Some("tapes"),
        &["track", "tape", "status", "horizontal σ RMS, m", "fixes rejected", "checks", "data loss", "report"],
        rows,
    ));
    out.push_str("<h2>Against earlier runs</h2>\n");
    let row = |when: String, runs: String, r: &RunRecord| {
        vec![
            Cell::text(when),
            Cell::Num(runs),
            Cell::int(r.tapes),
            Cell::int(r.failed),
            Cell::int(r.with_data_loss),
            opt_num(r.median_sigma_horizontal_rms_m),
        ]
    };
    let mut rows = vec![row("this run".into(), String::new(), current)];
    rows.extend(trend.iter().map(|g| row(g.first.finished_utc.clone(), g.runs.to_string(), &g.first)));
    out.push_str(&table(
        Some("trend"),
        &["run (UTC)", "runs with these results", "tapes", "failed", "with data loss", "median horizontal σ RMS, m"],
        rows,
    ));
    let _ = writeln!(
        out,
        "<p class=\"sub\">Earlier runs of this output folder with other results, newest first (at most {}; from {}). \
         Reruns with the same results are one row, dated by the first.</p>",
        super::history::TREND_RUNS,
        super::history::FILE
    );
    out.push_str("</body></html>\n");
    out
}
