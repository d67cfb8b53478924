//! The time budget (rows, turns, transit, total) and the verdict: feasible, or which limit is
//! exceeded and what would fix it (extra supplementary GPS waypoints, a wider waypoint
//! spacing, a shorter mission), with warnings (mission time over target, fixes faster than a
//! navigator can enter them) and the notes of the briefing's compatibility mode.
//! Must not: lay out anything, or print.

use serde::{Deserialize, Serialize};

use super::file::{Compat, FixSource, TurnCount};
use super::rows::{row_count, Coverage};
use super::validate::Spec;
use super::waypoints::{spacing_to_fit, WaypointLoad, LASERNAV};

/// Seconds per hour.
const S_PER_H: f64 = 3600.0;

/// Where the mission's time goes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimeBudget {
    pub rows: usize,
    pub row_length_m: f64,
    pub ground_speed_mps: f64,
    /// Time on the rows: rows × length / speed, h.
    pub rows_h: f64,
    pub turns: usize,
    pub turn_time_s: f64,
    /// turns × turn time, h.
    pub turns_h: f64,
    /// Leaving and returning to the airport, h.
    pub transit_h: f64,
    pub total_h: f64,
    /// Flight time between consecutive waypoints on a row, s.
    pub waypoint_interval_s: f64,
}

/// A limit the plan exceeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Limit {
    /// More waypoints than LASERNAV II and the supplementary navaid hold together.
    WaypointCapacity {
        needed: usize,
        ins_capacity: usize,
        supplementary_capacity: usize,
        /// Supplementary (GPS) waypoint capacity the plan still lacks.
        extra_supplementary_needed: usize,
    },
    /// The mission takes longer than `limits.max_mission_h`.
    MissionTime { total_h: f64, max_h: f64 },
}

/// One exceeded limit, said in words, with what would fix it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Violation {
    pub limit: Limit,
    pub message: String,
    pub fix: String,
}

/// Whether the plan can be flown, and why not.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    pub feasible: bool,
    pub violations: Vec<Violation>,
    /// Soft constraints the plan strains (it stays feasible).
    pub warnings: Vec<String>,
}

/// Turns flown: rows − 1, or what the briefing's slide counts in compatibility mode.
pub fn turn_count(spec: &Spec, rows: usize) -> usize {
    match (spec.compat, spec.briefing_turns) {
        (Compat::Briefing, TurnCount::OnePerRow) => rows,
        _ => rows.saturating_sub(1),
    }
}

/// The time budget of a plan with `rows` rows.
pub fn time_budget(spec: &Spec, rows: usize) -> TimeBudget {
    let turns = turn_count(spec, rows);
    let rows_h = rows as f64 * spec.along_m / spec.ground_speed_mps / S_PER_H;
    let turns_h = turns as f64 * spec.turn_time_s / S_PER_H;
    TimeBudget {
        rows,
        row_length_m: spec.along_m,
        ground_speed_mps: spec.ground_speed_mps,
        rows_h,
        turns,
        turn_time_s: spec.turn_time_s,
        turns_h,
        transit_h: spec.transit_time_h,
        total_h: rows_h + turns_h + spec.transit_time_h,
        waypoint_interval_s: spec.waypoint_spacing_m.min(spec.along_m) / spec.ground_speed_mps,
    }
}

/// The verdict on a plan.
pub fn verdict(spec: &Spec, budget: &TimeBudget, load: &WaypointLoad) -> Verdict {
    let mut violations = Vec::new();
    let mut warnings = Vec::new();

    let beyond_ins = load.supplementary_needed;
    if beyond_ins > load.supplementary_capacity {
        let extra = beyond_ins - load.supplementary_capacity;
        let within = load.ins_capacity + load.supplementary_capacity;
        let spacing = match spacing_to_fit(within, budget.rows, spec.along_m) {
            Some((per_row, spacing_m)) => {
                format!("or widen waypoints.spacing_m to at least {spacing_m:.1} m ({per_row} per row)")
            }
            None => "no waypoint spacing fits: fly fewer rows per mission".to_string(),
        };
        violations.push(Violation {
            limit: Limit::WaypointCapacity {
                needed: load.total,
                ins_capacity: load.ins_capacity,
                supplementary_capacity: load.supplementary_capacity,
                extra_supplementary_needed: extra,
            },
            message: format!(
                "{} waypoints ({} rows × {}) exceed LASERNAV II's {} plus {} supplementary",
                load.total, budget.rows, load.per_row, load.ins_capacity, load.supplementary_capacity
            ),
            fix: if extra == beyond_ins {
                format!("add {extra} supplementary GPS waypoints, {spacing}")
            } else {
                format!("add {extra} supplementary GPS waypoints ({beyond_ins} beyond LASERNAV II in all), {spacing}")
            },
        });
    }
    if load.ins_capacity < LASERNAV.max_waypoints && load.total > load.ins_capacity {
        warnings.push(format!(
            "flight plans of {} waypoints limit LASERNAV II to {} waypoints ({} plans); plans of {} would hold {}",
            load.per_flight_plan,
            load.ins_capacity,
            LASERNAV.max_flight_plans,
            LASERNAV.max_waypoints_per_flight_plan,
            LASERNAV.max_waypoints
        ));
    }

    if let Some(max_h) = spec.max_mission_h {
        if budget.total_h > max_h {
            violations.push(Violation {
                limit: Limit::MissionTime { total_h: budget.total_h, max_h },
                message: format!("mission takes {:.2} h, more than limits.max_mission_h = {max_h} h", budget.total_h),
                fix: format!(
                    "save {:.2} h: a shorter patch, fewer rows, a closer airport or faster turns",
                    budget.total_h - max_h
                ),
            });
        }
    }
    if let Some(target_h) = spec.target_mission_h {
        if budget.total_h > target_h {
            warnings.push(format!(
                "mission takes {:.2} h, {:.2} h over the {target_h} h target",
                budget.total_h,
                budget.total_h - target_h
            ));
        }
    }
    match spec.fix_source {
        FixSource::Gps => warnings.push(format!(
            "GPS fixes every {} s must be entered automatically: LASERNAV II needs the GPS fix upgrade",
            spec.fix_interval_s
        )),
        FixSource::Retroreflector | FixSource::VorDme if spec.fix_interval_s < spec.min_manual_fix_interval_s => {
            warnings.push(format!(
                "a navigator would have to enter a fix every {:.1} s, faster than navaid.min_manual_fix_interval_s = {} s",
                spec.fix_interval_s, spec.min_manual_fix_interval_s
            ))
        }
        _ => {}
    }
    Verdict { feasible: violations.is_empty(), violations, warnings }
}

/// What the compatibility mode changes, said in words; also the coverage for every plan.
pub fn coverage_notes(spec: &Spec, coverage: &Coverage) -> Vec<String> {
    let mut notes = Vec::new();
    let margin = if coverage.under_covered() {
        format!("{:.0} m short of", -coverage.margin_m)
    } else {
        format!("{:.0} m beyond", coverage.margin_m)
    };
    notes.push(format!(
        "{:.1} km / {:.1} m = {:.2} → {} rows covering {:.2} km, {margin} the {:.2} km patch",
        coverage.patch_across_m / 1000.0,
        spec.effective_row_width_m,
        coverage.rows_exact,
        coverage.rows,
        coverage.covered_across_m / 1000.0,
        coverage.patch_across_m / 1000.0
    ));
    if spec.compat != Compat::Briefing {
        return notes;
    }
    let (_, default_rows) = row_count(spec.across_m, spec.effective_row_width_m, Compat::None);
    if default_rows == coverage.rows {
        notes.push(format!(
            "compat briefing: rows rounded to the nearest whole row, the same {} as the default plan",
            coverage.rows
        ));
    } else {
        notes.push(format!(
            "compat briefing: {} rows as the briefing rounds them leave the patch under-covered; the default plan flies {default_rows}",
            coverage.rows
        ));
    }
    let turns = turn_count(spec, coverage.rows);
    if turns != coverage.rows.saturating_sub(1) {
        notes.push(format!(
            "compat briefing: {turns} turns counted as the briefing's slide does (one per row); {} rows need {}",
            coverage.rows,
            coverage.rows.saturating_sub(1)
        ));
    }
    notes
}
