//! Question 7: the briefing's designs (and the user's patch) through the planner — the same
//! `Plan::from_file` as `dovetail plan` — in its own rules and in the briefing's counting:
//! waypoints and flight plans against LASERNAV II's 255 / 20, the time budget, the verdict, and
//! the navigation 1σ of each design's fix source from the study beside its planned overlap.
//!
//! Must not: plan anything itself.

use std::path::{Path, PathBuf};

use super::report::{m2, Cell, Section, Table};
use super::study_facts::StudyFacts;
use super::EvaluateError;
use crate::export::qc::Verdict;
use crate::plan::{Compat, FixSource, Plan, LASERNAV};
use crate::study::Navaid;

/// A design: its file and its plans in both rule sets.
pub struct Design {
    pub path: PathBuf,
    pub own: Plan,
    pub briefing: Plan,
}

/// Plans every design file (and the user's patch when it is not among them).
pub fn plan_all(designs: &[PathBuf], patch: &Path) -> Result<Vec<Design>, EvaluateError> {
    let mut files: Vec<PathBuf> = designs.to_vec();
    if !files.iter().any(|d| d == patch) {
        files.push(patch.to_path_buf());
    }
    files
        .into_iter()
        .map(|path| {
            let own = Plan::from_file(&path, Some(Compat::None))?;
            let briefing = Plan::from_file(&path, Some(Compat::Briefing))?;
            Ok(Design { path, own, briefing })
        })
        .collect()
}

/// The study's position 1σ for a design's fix source and interval (the nearest study
/// interval for periodic fixes), m.
fn navigation_sigma_m(s: &StudyFacts, plan: &Plan) -> Option<f64> {
    let (spec, _) = s.spec_and_briefing();
    match plan.spec.fix_source {
        FixSource::Gps => s.position_m(spec, Navaid::Gps, Some(s.gnss_interval_s())),
        source => {
            let navaid = if source == FixSource::Retroreflector { Navaid::Retroreflector } else { Navaid::VorDme };
            let t = s.intervals_s.iter().copied().min_by(|a, b| {
                (f64::from(*a) - plan.spec.fix_interval_s)
                    .abs()
                    .total_cmp(&(f64::from(*b) - plan.spec.fix_interval_s).abs())
            })?;
            s.position_m(spec, navaid, Some(t))
        }
    }
}

fn source_name(f: FixSource) -> &'static str {
    match f {
        FixSource::Gps => "GPS",
        FixSource::Retroreflector => "retroreflector",
        FixSource::VorDme => "VOR/DME",
    }
}

/// Question 7.
pub fn waypoints(designs: &[Design], s: &StudyFacts, sigma_factor: f64) -> Section {
    let mut sec = Section::new(
        7,
        "waypoints",
        "Waypoints for mission planning",
        "How LASERNAV II WAYPOINTS can be used for flight trajectory and MISSION PLANNING.",
    );
    let mut t = Table::new(
        &format!(
            "The designs through the planner (LASERNAV II: {} waypoints in at most {} flight plans of {}–{})",
            LASERNAV.max_waypoints,
            LASERNAV.max_flight_plans,
            LASERNAV.min_waypoints_per_flight_plan,
            LASERNAV.max_waypoints_per_flight_plan
        ),
        &[
            "design",
            "rules",
            "rows",
            "turns",
            "total, h",
            "waypoints",
            "in LASERNAV II",
            "flight plans (LASERNAV II + GPS)",
            "supplementary (GPS)",
            "fixes",
            "navigation 1σ (study), m",
            &format!("overlap / {sigma_factor}, m"),
            "verdict",
        ],
    );
    let mut sentences = Vec::new();
    for d in designs {
        let file = d.path.file_name().map_or(String::new(), |n| n.to_string_lossy().into_owned());
        for (rules, p) in [("planner", &d.own), ("briefing", &d.briefing)] {
            let w = &p.waypoint_load;
            let nav = navigation_sigma_m(s, p);
            let verdict = if !p.verdict.feasible {
                Verdict::Fail
            } else if !p.verdict.warnings.is_empty() {
                Verdict::Warning
            } else {
                Verdict::Pass
            };
            let key = format!("{}.{rules}", file.trim_end_matches(".toml"));
            sec.figure(format!("waypoints.{key}"), w.total as f64);
            sec.figure(format!("ins_waypoints.{key}"), w.ins_used as f64);
            sec.figure(format!("flight_plans.{key}"), p.flight_plans.len() as f64);
            sec.figure(format!("ins_flight_plans.{key}"), w.ins_flight_plans as f64);
            sec.figure(format!("total_h.{key}"), p.budget.total_h);
            sec.figure(format!("rows.{key}"), p.budget.rows as f64);
            t.rows.push(vec![
                Cell::text(file.as_str()),
                Cell::text(rules),
                Cell::Num(p.budget.rows as f64, 0),
                Cell::Num(p.budget.turns as f64, 0),
                Cell::Num(p.budget.total_h, 2),
                Cell::Num(w.total as f64, 0),
                Cell::Num(w.ins_used as f64, 0),
                Cell::text(format!("{} + {}", w.ins_flight_plans, w.supplementary_flight_plans)),
                Cell::Num(w.supplementary_needed as f64, 0),
                Cell::text(format!("{} every {} s", source_name(p.spec.fix_source), m2(Some(p.spec.fix_interval_s)))),
                Cell::num(nav, 2),
                Cell::Num(p.overlap_m / sigma_factor, 2),
                Cell::Verdict(verdict),
            ]);
            if rules == "planner" {
                let b = &d.briefing;
                let briefing_note = if p.verdict.feasible == b.verdict.feasible {
                    String::new()
                } else {
                    format!(
                        " ({} with the briefing's rounding: {} rows, {} waypoints)",
                        if b.verdict.feasible { "feasible" } else { "infeasible" },
                        b.budget.rows,
                        b.waypoint_load.total
                    )
                };
                sentences.push(format!(
                    "{} {} waypoints ({} in {} LASERNAV II plans, {} GPS), {:.2} h, {}{briefing_note}",
                    file,
                    w.total,
                    w.ins_used,
                    w.ins_flight_plans,
                    w.supplementary_needed,
                    p.budget.total_h,
                    if p.verdict.feasible { "feasible" } else { "infeasible" }
                ));
            }
            for v in &p.verdict.violations {
                sec.notes.push(format!("{file} ({rules}): {} — {}", v.message, v.fix));
            }
        }
        sec.commands.push(format!("dovetail plan {} --json", d.path.display()));
        sec.commands.push(format!("dovetail plan {} --compat briefing --json", d.path.display()));
    }
    let feasible = designs.iter().filter(|d| d.own.verdict.feasible).count();
    sec.answer = format!(
        "Waypoints at every row start, every waypoint spacing and row end point the aircraft down each row: {}; \
         {feasible} of {} designs fit LASERNAV II's {} waypoints / {} flight plans (with the GPS receiver's \
         waypoints where needed).",
        sentences.join("; "),
        designs.len(),
        LASERNAV.max_waypoints,
        LASERNAV.max_flight_plans,
    );
    sec.verdict = if feasible == designs.len() { Verdict::Pass } else { Verdict::Warning };
    sec.method = "`dovetail plan` (dovetail::plan) on each design file, in the planner's rules and with \
                  `--compat briefing`; the navigation 1σ is the study's (specification reading) for the design's fix \
                  source at the nearest studied interval."
        .into();
    sec.tables.push(t);
    sec
}
