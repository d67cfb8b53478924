//! `dovetail evaluate`: the briefing's seven design questions (its GOALS slide) answered by
//! measurement in one report (docs/evaluate.md).
//!
//! The data path: [`config`] reads the evaluation file; [`study_facts`] runs the covariance
//! study (`study::run_study`) and the model's modes; [`designs`] plans the briefing's designs
//! (`plan::Plan`); [`flights`] simulates short flights (`sim::simulate`) and smooths them with
//! each aiding (`smooth::process`); [`georef_runs`] georeferences them with pose sources built
//! for questions 5 and 6 (`strips::georeference_tape`); [`covariance_questions`],
//! [`measured_questions`], [`designs`] and [`recommend`] turn the figures into sections
//! ([`report`]), and [`render`] writes evaluation.json, evaluation.md and evaluation.html.
//! Every stage is a library call, seeded, so the files are the same for any thread count.
//! Must not: print (the CLI shows the progress bar it is handed), or copy a number from the
//! briefing except beside ours as "briefing".

pub(crate) mod config;
pub(crate) mod covariance_questions;
pub(crate) mod designs;
pub(crate) mod flights;
pub(crate) mod georef_runs;
pub(crate) mod measured_questions;
pub(crate) mod recommend;
pub(crate) mod render;
pub mod report;
pub(crate) mod study_facts;

use std::path::Path;

pub use config::EvaluationConfig;
pub use render::write_all;
pub use report::{Evaluation, Requirement, Section};

use covariance_questions::CorrelatedGps;
use flights::{Aid, Flight, Smoothed};
use georef_runs::{GeorefFigures, GeorefInputs, Variant};
use measured_questions::NavaidRun;
use study_facts::StudyFacts;

use crate::study::Navaid;

/// Errors of an evaluation: the stage that failed, with its own error.
#[derive(Debug, thiserror::Error)]
pub enum EvaluateError {
    #[error(transparent)]
    File(#[from] crate::FileError),
    #[error("the study: {0}")]
    Study(#[from] crate::study::StudyError),
    #[error("the LASERNAV II model: {0}")]
    Ins(#[from] crate::ins::InsError),
    #[error(transparent)]
    Plan(#[from] crate::plan::PlanError),
    #[error("simulating a flight: {0}")]
    Sim(#[from] crate::sim::SimError),
    #[error("smoothing a flight: {0}")]
    Smooth(#[from] crate::smooth::SmoothError),
    #[error("georeferencing a flight: {0}")]
    Strips(#[from] crate::strips::StripsError),
    #[error("georeferencing a flight: {0}")]
    Georef(#[from] crate::georef::GeorefError),
    #[error("reading a tape: {0}")]
    Tape(#[from] crate::tape::TapeError),
    #[error(transparent)]
    Table(crate::export::trajectory::TableError),
    #[error(transparent)]
    Plot(#[from] crate::export::plot::PlotError),
    #[error("cannot write {}: {detail}", path.display())]
    Write { path: std::path::PathBuf, detail: String },
    #[error("measuring: {0}")]
    Measure(String),
}

/// The evaluation's progress: one tick per stage run.
pub const STEPS: u64 = 23;

/// The gust flights (same seed: the same truth, INS and scanner lines) and the smooth one.
const GUST_FLIGHTS: [(&str, &str); 3] =
    [("gusts-dgps-pp", "post_processed"), ("gusts-dgps-rt", "real_time"), ("gusts-gps", "standalone")];

/// Runs every stage of the evaluation of `c` (scratch files under `out/work/`); `shown` is
/// the evaluation file as the user named it (it appears in the report).
pub fn evaluate(
    c: &EvaluationConfig,
    out: &Path,
    shown: &str,
    progress: &indicatif::ProgressBar,
) -> Result<Evaluation, EvaluateError> {
    let tick = |what: &str| {
        progress.set_message(what.to_string());
        progress.inc(1);
    };
    let facts = StudyFacts::run(&c.inputs.study, &c.inputs.lasernav)?;
    tick("covariance study");
    let designs = designs::plan_all(&c.inputs.designs, &c.inputs.patch)?;
    let patch = crate::plan::Plan::from_file(&c.inputs.patch, None)?;
    let requirement = Requirement {
        patch: c.inputs.patch.display().to_string(),
        overlap_m: patch.overlap_m,
        sigma_factor: c.requirement.sigma_factor,
        cross_track_sigma_max_m: patch.overlap_m / c.requirement.sigma_factor,
    };
    tick("planner");
    let mut all: Vec<Flight> = Vec::new();
    for (label, mode) in GUST_FLIGHTS {
        all.push(flights::fly(c, out, label, mode, c.flights.gusts)?);
        tick(&format!("simulated {label}"));
    }
    all.push(flights::fly(c, out, "smooth-dgps-pp", "post_processed", c.flights.smooth)?);
    tick("simulated smooth-dgps-pp");
    let plan = [
        (0, Aid::Gnss),
        (0, Aid::None),
        (0, Aid::Retro),
        (1, Aid::Gnss),
        (2, Aid::Gnss),
        (3, Aid::Gnss),
        (3, Aid::None),
    ];
    let mut runs: Vec<Smoothed> = Vec::new();
    for (flight, aid) in plan {
        runs.push(flights::smooth(out, &all, flight, aid)?);
        tick(&format!("smoothed {}", all[flight].label));
    }
    let georefs = georeference(c, out, &all, &runs, requirement.overlap_m, &tick)?;
    let evaluation = sections(c, shown, &facts, requirement, &designs, &all, &runs, &georefs);
    tick("report");
    Ok(evaluation)
}

/// The georeferencing runs of questions 4–6: (flight, variant) → figures.
fn georeference(
    c: &EvaluationConfig,
    out: &Path,
    all: &[Flight],
    runs: &[Smoothed],
    overlap_m: f64,
    tick: &dyn Fn(&str),
) -> Result<Vec<GeorefFigures>, EvaluateError> {
    let path_of = |flight: usize, aid: Aid| {
        runs.iter().find(|r| r.flight == flight && r.aid == aid).map(|r| r.out.join("trajectory.parquet"))
    };
    let mut figures = Vec::new();
    let jobs: [(usize, &[Variant]); 2] = [
        (
            0,
            &[
                Variant::Smoothed,
                Variant::InsOnly,
                Variant::RowStarts,
                Variant::NoAttitude,
                Variant::RawAttitude,
                Variant::BaroHeight,
            ],
        ),
        (3, &[Variant::Smoothed, Variant::NoAttitude, Variant::RawAttitude]),
    ];
    for (flight, variants) in jobs {
        let (Some(smoothed), Some(ins)) = (path_of(flight, Aid::Gnss), path_of(flight, Aid::None)) else {
            return Err(EvaluateError::Measure(format!("flight {} was not smoothed", all[flight].label)));
        };
        let inputs = GeorefInputs {
            out,
            flight: &all[flight],
            smoothed: &smoothed,
            ins: &ins,
            pixel_m: c.flights.georef_pixel_m,
            gate_m: c.flights.georef_gate_m,
            planned_overlap_m: overlap_m,
        };
        for &v in variants {
            figures.push(georef_runs::run(&inputs, v)?);
            tick(&format!("georeferenced {} {}", all[flight].label, v.slug()));
        }
    }
    Ok(figures)
}

/// Every section from the figures.
#[allow(clippy::too_many_arguments)]
fn sections(
    c: &EvaluationConfig,
    shown: &str,
    facts: &StudyFacts,
    requirement: Requirement,
    designs: &[designs::Design],
    all: &[Flight],
    runs: &[Smoothed],
    georefs: &[GeorefFigures],
) -> Evaluation {
    let run = |flight: usize, aid: Aid| runs.iter().find(|r| r.flight == flight && r.aid == aid);
    let gnss_t = Some(facts.gnss_interval_s());
    let first = facts.intervals_s.first().copied();
    let navaids = [
        NavaidRun { navaid: Navaid::None, interval_s: None, run: run(0, Aid::None), not_simulated: None },
        NavaidRun {
            navaid: Navaid::VorDme,
            interval_s: first,
            run: None,
            not_simulated: Some("not simulated (no VOR/DME receiver in the simulator)"),
        },
        NavaidRun { navaid: Navaid::Retroreflector, interval_s: first, run: run(0, Aid::Retro), not_simulated: None },
        NavaidRun {
            navaid: Navaid::VorDmeAndRetroreflector,
            interval_s: first,
            run: None,
            not_simulated: Some("not simulated (VOR/DME)"),
        },
        NavaidRun { navaid: Navaid::Gps, interval_s: gnss_t, run: run(2, Aid::Gnss), not_simulated: None },
        NavaidRun { navaid: Navaid::DgpsRealtime, interval_s: gnss_t, run: run(1, Aid::Gnss), not_simulated: None },
        NavaidRun {
            navaid: Navaid::DgpsPostprocessed,
            interval_s: gnss_t,
            run: run(0, Aid::Gnss),
            not_simulated: None,
        },
    ];
    let find =
        |flight: usize, v: Variant| georefs.iter().find(|g| g.flight == all[flight].label && g.variant == v.slug());
    let gps = run(2, Aid::Gnss).map(|r| CorrelatedGps {
        cross_track_rms_m: r.cross_track.rms_m,
        correlation_time_s: all[2].gnss_correlation_time_s,
    });
    let mut q1 = measured_questions::navaids(facts, &requirement, &navaids, all);
    q1.commands.splice(0..0, all[..GUST_FLIGHTS.len()].iter().map(|f| f.command.clone()));
    let q4_checks: Vec<&GeorefFigures> =
        [find(0, Variant::BaroHeight), find(0, Variant::Smoothed)].into_iter().flatten().collect();
    let q5: Vec<(&str, &GeorefFigures)> = [
        ("recorded geodetic position (smoothed DGPS)", find(0, Variant::Smoothed)),
        ("INS relative motion only", find(0, Variant::InsOnly)),
        ("position at row starts + INS", find(0, Variant::RowStarts)),
    ]
    .into_iter()
    .filter_map(|(l, g)| g.map(|g| (l, g)))
    .collect();
    let q6: Vec<(&str, &GeorefFigures)> = [
        ("no attitude (nadir assumed)", find(0, Variant::NoAttitude)),
        ("raw INS attitude", find(0, Variant::RawAttitude)),
        ("smoothed attitude", find(0, Variant::Smoothed)),
        ("no attitude (nadir assumed)", find(3, Variant::NoAttitude)),
        ("raw INS attitude", find(3, Variant::RawAttitude)),
        ("smoothed attitude", find(3, Variant::Smoothed)),
    ]
    .into_iter()
    .filter_map(|(l, g)| g.map(|g| (l, g)))
    .collect();
    let px = c.flights.georef_pixel_m;
    let mut q5s = measured_questions::geodetic_position(&q5, px, &requirement);
    let mut q6s = measured_questions::motion_compensation(&q6, px, &all[3].label);
    q5s.commands.insert(0, all[0].command.clone());
    q6s.commands.splice(0..0, [all[0].command.clone(), all[3].command.clone()]);
    let measured = recommend::Measured {
        gps_cross_track_rms_m: run(2, Aid::Gnss).map(|r| r.cross_track.rms_m),
        dgps_pp_cross_track_rms_m: run(0, Aid::Gnss).map(|r| r.cross_track.rms_m),
        retro_cross_track_rms_m: run(0, Aid::Retro).map(|r| r.cross_track.rms_m),
        strips_smoothed: find(0, Variant::Smoothed),
        strips_no_attitude: find(0, Variant::NoAttitude),
        strips_raw_attitude: find(0, Variant::RawAttitude),
        recommended_design: designs.first(),
    };
    let recommendation = recommend::recommendation(facts, &requirement, &measured);
    let sections = vec![
        q1,
        covariance_questions::fix_rate(facts, &requirement, gps.as_ref()),
        covariance_questions::model(facts),
        measured_questions::navaid_models(facts, &q4_checks),
        q5s,
        q6s,
        designs::waypoints(designs, facts, requirement.sigma_factor),
    ];
    Evaluation {
        name: c.name.clone(),
        config: shown.to_string(),
        requirement,
        sections,
        recommendation,
        disagreements: covariance_questions::disagreements(facts),
        commands_note: "In the commands, DIR is the --out folder of `dovetail evaluate`: the scenario files, tapes, \
                        trajectories and georeferencing runs are under DIR/work/."
            .into(),
    }
}
