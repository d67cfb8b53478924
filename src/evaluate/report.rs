//! The evaluation's typed result: one [`Section`] per question of the briefing's GOALS slide,
//! then the recommended solution and the disagreements with the briefing — each with its
//! answer (formatted from the measured figures), its verdict, the key figures by name (units
//! in the names), tables, plots and the commands that reproduce it.
//!
//! Must not: compute a figure (the question modules do) or write a file (`render` does).

use std::collections::BTreeMap;

use serde::{Serialize, Serializer};

use crate::export::plot::LinePlot;
use crate::export::qc::Verdict;

/// The whole evaluation, as evaluation.json holds it.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    pub name: String,
    /// The evaluation file as given on the command line.
    pub config: String,
    pub requirement: Requirement,
    /// The seven questions, in the briefing's order.
    pub sections: Vec<Section>,
    /// The briefing's recommended solution, restated from the measurements.
    pub recommendation: Section,
    /// Where our numbers disagree with the briefing's, and why.
    pub disagreements: Section,
    /// What `DIR` in the commands stands for.
    pub commands_note: String,
}

/// The dovetailing requirement every navigation figure is judged against.
#[derive(Debug, Clone, Serialize)]
pub struct Requirement {
    /// The user's patch (plan file name).
    pub patch: String,
    /// Planned overlap at each row border, m.
    pub overlap_m: f64,
    pub sigma_factor: f64,
    /// overlap / sigma_factor: the largest cross-track 1σ that keeps rows from gapping, m.
    pub cross_track_sigma_max_m: f64,
}

impl Requirement {
    /// Pass when `sigma_m` is within the requirement, warning within 1.5× of it, else fail.
    pub fn verdict(&self, sigma_m: f64) -> Verdict {
        if !sigma_m.is_finite() {
            Verdict::Fail
        } else if sigma_m <= self.cross_track_sigma_max_m {
            Verdict::Pass
        } else if sigma_m <= 1.5 * self.cross_track_sigma_max_m {
            Verdict::Warning
        } else {
            Verdict::Fail
        }
    }
}

/// One question answered.
#[derive(Debug, Clone, Serialize)]
pub struct Section {
    /// 1–7 for the questions; 8 the recommendation, 9 the disagreements.
    pub number: u8,
    /// Anchor and plot-file stem, e.g. `navaids`.
    pub id: String,
    pub title: String,
    /// The briefing's goal, as its GOALS slide words it.
    pub question: String,
    /// One or two sentences, formatted from the figures.
    pub answer: String,
    #[serde(serialize_with = "verdict_name")]
    pub verdict: Verdict,
    /// How the figures were obtained (and what could not be measured, and why).
    pub method: String,
    /// The key figures by name, units in the names.
    pub figures: BTreeMap<String, f64>,
    pub tables: Vec<Table>,
    #[serde(skip)]
    pub plots: Vec<Plot>,
    /// The plots' captions (the plots themselves are in the HTML and `plots/`).
    pub plot_captions: Vec<String>,
    pub notes: Vec<String>,
    /// Commands that reproduce the figures (`DIR` is the `--out` folder).
    pub commands: Vec<String>,
}

fn verdict_name<S: Serializer>(v: &Verdict, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(v.name())
}

impl Section {
    /// An empty section: number, id, title and question.
    pub fn new(number: u8, id: &str, title: &str, question: &str) -> Section {
        Section {
            number,
            id: id.into(),
            title: title.into(),
            question: question.into(),
            answer: String::new(),
            verdict: Verdict::Pass,
            method: String::new(),
            figures: BTreeMap::new(),
            tables: Vec::new(),
            plots: Vec::new(),
            plot_captions: Vec::new(),
            notes: Vec::new(),
            commands: Vec::new(),
        }
    }

    /// Records a key figure.
    pub fn figure(&mut self, name: impl Into<String>, value: f64) {
        self.figures.insert(name.into(), value);
    }

    /// Adds a plot and its caption.
    pub fn plot(&mut self, file: &str, caption: String, plot: LinePlot) {
        self.plot_captions.push(caption.clone());
        self.plots.push(Plot { file: format!("{}-{file}.svg", self.id), caption, plot });
    }
}

/// A plot of a section: its file under `plots/`, caption and drawing.
#[derive(Debug, Clone)]
pub struct Plot {
    pub file: String,
    pub caption: String,
    pub plot: LinePlot,
}

/// A table: title, header, rows of cells.
#[derive(Debug, Clone, Serialize)]
pub struct Table {
    pub title: String,
    pub header: Vec<String>,
    pub rows: Vec<Vec<Cell>>,
}

impl Table {
    pub fn new(title: &str, header: &[&str]) -> Table {
        Table { title: title.into(), header: header.iter().map(|h| h.to_string()).collect(), rows: Vec::new() }
    }
}

/// One cell: text, a number shown with `digits` decimals (JSON keeps it whole), a verdict, or
/// nothing (`–`).
#[derive(Debug, Clone)]
pub enum Cell {
    Text(String),
    Num(f64, usize),
    Verdict(Verdict),
    Missing,
}

impl Cell {
    pub fn text(s: impl Into<String>) -> Cell {
        Cell::Text(s.into())
    }

    /// A number with `digits` decimals, or `–` when absent or not finite.
    pub fn num(v: Option<f64>, digits: usize) -> Cell {
        match v {
            Some(x) if x.is_finite() => Cell::Num(x, digits),
            _ => Cell::Missing,
        }
    }

    /// The cell as Markdown or HTML text shows it.
    pub fn shown(&self) -> String {
        match self {
            Cell::Text(s) => s.clone(),
            Cell::Num(v, d) => format!("{v:.d$}"),
            Cell::Verdict(v) => v.name().to_string(),
            Cell::Missing => "–".into(),
        }
    }
}

impl Serialize for Cell {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Cell::Text(t) => s.serialize_str(t),
            Cell::Num(v, _) => s.serialize_f64(*v),
            Cell::Verdict(v) => s.serialize_str(v.name()),
            Cell::Missing => s.serialize_none(),
        }
    }
}

/// `v` with one decimal, or a dash.
pub fn m1(v: Option<f64>) -> String {
    v.filter(|x| x.is_finite()).map_or("–".into(), |x| format!("{x:.1}"))
}

/// `v` with two decimals, or a dash.
pub fn m2(v: Option<f64>) -> String {
    v.filter(|x| x.is_finite()).map_or("–".into(), |x| format!("{x:.2}"))
}

/// An interval in seconds as the briefing labels it: `14 s`, `3 min`.
pub fn interval_label(t_s: u32) -> String {
    if t_s >= 60 && t_s.is_multiple_of(60) {
        format!("{} min", t_s / 60)
    } else {
        format!("{t_s} s")
    }
}
