//! The evaluation's three files — evaluation.json (the typed result), evaluation.md and the
//! self-contained evaluation.html (plots inlined as SVG, the pages' style sheet and image
//! check of `export::html`) — and each plot as `plots/<section>-<name>.svg`, every file written
//! under a temporary name and renamed.
//!
//! Must not: compute a figure, or put anything in the files that depends on the run (paths of
//! the output folder, timings): two runs of one evaluation file give the same bytes.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::report::{Cell, Evaluation, Section, Table};
use super::EvaluateError;
use crate::export::atomic::write_atomic;
use crate::export::html::{self, esc};
use crate::export::plot::svg;

const PLOT_WIDTH: u32 = 1000;
const PLOT_HEIGHT: u32 = 440;
const PLOT_POINTS: usize = 1000;

fn write(path: &Path, text: &str) -> Result<(), EvaluateError> {
    write_atomic(path, text.as_bytes())
        .map_err(|e| EvaluateError::Write { path: path.to_path_buf(), detail: e.to_string() })
}

/// Writes evaluation.json, evaluation.md, evaluation.html and the plots into `out`; returns
/// the files written.
pub fn write_all(evaluation: &Evaluation, out: &Path) -> Result<Vec<PathBuf>, EvaluateError> {
    let plots_dir = out.join("plots");
    std::fs::create_dir_all(&plots_dir)
        .map_err(|e| EvaluateError::Write { path: plots_dir.clone(), detail: e.to_string() })?;
    let mut files = Vec::new();
    let mut svgs = Vec::new();
    for s in all_sections(evaluation) {
        for p in &s.plots {
            let text = svg(&p.plot, PLOT_WIDTH, PLOT_HEIGHT, PLOT_POINTS)?;
            let path = plots_dir.join(&p.file);
            write(&path, &text)?;
            files.push(path);
            svgs.push((p.file.clone(), text));
        }
    }
    let json = serde_json::to_string_pretty(evaluation)
        .map_err(|e| EvaluateError::Write { path: out.join("evaluation.json"), detail: e.to_string() })?;
    for (name, text) in [
        ("evaluation.json", json + "\n"),
        ("evaluation.md", markdown(evaluation)),
        ("evaluation.html", page(evaluation, &svgs)),
    ] {
        let path = out.join(name);
        write(&path, &text)?;
        files.push(path);
    }
    Ok(files)
}

fn all_sections(e: &Evaluation) -> impl Iterator<Item = &Section> {
    e.sections.iter().chain([&e.recommendation, &e.disagreements])
}

fn heading(s: &Section) -> String {
    if s.number <= 7 {
        format!("{}. {}", s.number, s.title)
    } else {
        s.title.clone()
    }
}

/// evaluation.md.
pub fn markdown(e: &Evaluation) -> String {
    let mut out = format!("# {}\n\n", e.name);
    let r = &e.requirement;
    let _ = writeln!(
        out,
        "Evaluation file `{}`. Requirement (from `{}`): {} × cross-track 1σ ≤ the planned border overlap of {} m, \
         i.e. σ ≤ {:.2} m. {}\n",
        e.config, r.patch, r.sigma_factor, r.overlap_m, r.cross_track_sigma_max_m, e.commands_note
    );
    for s in all_sections(e) {
        let _ = writeln!(out, "## {}\n", heading(s));
        if !s.question.is_empty() {
            let _ = writeln!(out, "*Briefing goal:* {}\n", s.question);
        }
        let _ = writeln!(out, "**Answer ({}):** {}\n", s.verdict.name(), s.answer);
        if !s.method.is_empty() {
            let _ = writeln!(out, "*How:* {}\n", s.method);
        }
        for t in &s.tables {
            out.push_str(&markdown_table(t));
        }
        for p in &s.plots {
            let _ = writeln!(out, "![{}](plots/{})\n", p.caption, p.file);
        }
        for n in &s.notes {
            let _ = writeln!(out, "- {n}");
        }
        if !s.notes.is_empty() {
            out.push('\n');
        }
        if !s.commands.is_empty() {
            out.push_str("Reproduce:\n\n```sh\n");
            for c in &s.commands {
                let _ = writeln!(out, "{c}");
            }
            out.push_str("```\n\n");
        }
    }
    out
}

fn markdown_table(t: &Table) -> String {
    let mut out = format!("**{}**\n\n| {} |\n|{}\n", t.title, t.header.join(" | "), "---|".repeat(t.header.len()));
    for row in &t.rows {
        let cells: Vec<String> = row.iter().map(|c| c.shown().replace('|', "\\|")).collect();
        let _ = writeln!(out, "| {} |", cells.join(" | "));
    }
    out.push('\n');
    out
}

fn html_table(t: &Table) -> String {
    let rows = t
        .rows
        .iter()
        .map(|r| {
            r.iter()
                .map(|c| match c {
                    Cell::Text(s) => html::Cell::text(s),
                    Cell::Num(..) | Cell::Missing => html::Cell::Num(c.shown()),
                    Cell::Verdict(v) => html::Cell::Verdict(*v),
                })
                .collect()
        })
        .collect();
    let headers: Vec<&str> = t.header.iter().map(String::as_str).collect();
    format!("<h3>{}</h3>\n{}", esc(&t.title), html::table(None, &headers, rows))
}

/// evaluation.html: self-contained (no file, font or script from elsewhere).
pub fn page(e: &Evaluation, svgs: &[(String, String)]) -> String {
    let mut out = html::head(&e.name);
    let r = &e.requirement;
    let _ = writeln!(out, "<h1>{}</h1>", esc(&e.name));
    let _ = writeln!(
        out,
        "<p class=\"sub\">Evaluation file <code>{}</code>. Requirement (from <code>{}</code>): {} × cross-track 1σ ≤ \
         the planned border overlap of {} m, i.e. σ ≤ {:.2} m. {}</p>",
        esc(&e.config),
        esc(&r.patch),
        r.sigma_factor,
        r.overlap_m,
        r.cross_track_sigma_max_m,
        esc(&e.commands_note)
    );
    out.push_str("<nav>");
    for s in all_sections(e) {
        let _ = write!(out, "<a href=\"#{}\">{}</a>", esc(&s.id), esc(&heading(s)));
    }
    out.push_str("</nav>\n");
    let summary: Vec<Vec<html::Cell>> = all_sections(e)
        .map(|s| vec![html::Cell::text(heading(s)), html::Cell::Verdict(s.verdict), html::Cell::text(&s.answer)])
        .collect();
    out.push_str(&html::table(Some("answers"), &["question", "verdict", "answer"], summary));
    for s in all_sections(e) {
        out.push_str(&html_section(s, svgs));
    }
    out.push_str("</body></html>\n");
    out
}

fn html_section(s: &Section, svgs: &[(String, String)]) -> String {
    let mut out = format!("<section id=\"{}\" class=\"question\">\n<h2>{}</h2>\n", esc(&s.id), esc(&heading(s)));
    if !s.question.is_empty() {
        let _ = writeln!(out, "<p class=\"sub\">Briefing goal: {}</p>", esc(&s.question));
    }
    let _ = writeln!(
        out,
        "<p class=\"answer\"><span class=\"badge {0}\">{0}</span>{1}</p>",
        s.verdict.name(),
        esc(&s.answer)
    );
    if !s.method.is_empty() {
        let _ = writeln!(out, "<p class=\"sub\">How: {}</p>", esc(&s.method));
    }
    for t in &s.tables {
        out.push_str(&html_table(t));
    }
    for p in &s.plots {
        let drawing = svgs.iter().find(|(f, _)| *f == p.file).map_or("", |(_, t)| t.as_str());
        let _ = writeln!(out, "<figure>{drawing}<figcaption>{}</figcaption></figure>", esc(&p.caption));
    }
    if !s.notes.is_empty() {
        out.push_str("<ul>");
        for n in &s.notes {
            let _ = write!(out, "<li>{}</li>", esc(n));
        }
        out.push_str("</ul>\n");
    }
    if !s.commands.is_empty() {
        out.push_str(
            "<p class=\"sub\">Reproduce:</p><pre style=\"white-space:pre-wrap;overflow-wrap:anywhere\"><code>",
        );
        for c in &s.commands {
            let _ = writeln!(out, "{}", esc(c));
        }
        out.push_str("</code></pre>\n");
    }
    out.push_str("</section>\n");
    out
}
