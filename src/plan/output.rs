//! The plan for people and for other programs: the human summary, the whole plan as JSON,
//! the CSV tables (waypoints, markers, the retroreflector survey of shared/contracts/tape.md)
//! and the output folder (plan.json, waypoints.csv, markers.csv, retro.csv, plan.geojson,
//! plan.kml), every file written atomically.
//! Must not: compute any part of the plan, or round numbers that go into JSON.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde_json::Value;

use super::file::{Compat, PlanError};
use super::map;
use super::markers::SURVEY_HEADER;
use super::waypoints::Store;
use super::Plan;
use crate::export::atomic::write_atomic;
use crate::export::text::sci;
use crate::geo::utm_zone;

/// Decimal places of degrees in the CSV files (1e-9° ≈ 0.1 mm).
const DEG_DECIMALS: usize = 9;
/// Decimal places of metres in the CSV files.
const M_DECIMALS: usize = 3;

/// The names of the files `write_outputs` writes, in order.
pub const OUTPUT_FILES: [&str; 6] =
    ["plan.json", "waypoints.csv", "markers.csv", "retro.csv", "plan.geojson", "plan.kml"];

fn hemisphere(x: f64, pos: char, neg: char) -> String {
    format!("{:.6}°{}", x.abs(), if x >= 0.0 { pos } else { neg })
}

/// The human summary printed by `dovetail plan`.
pub fn summary(plan: &Plan) -> String {
    let s = &plan.spec;
    let b = &plan.budget;
    let l = &plan.waypoint_load;
    let mut out = String::new();
    let _ = writeln!(out, "Plan: {}", plan.name);
    if plan.compat == Compat::Briefing {
        let _ = writeln!(out, "  mode: compat briefing (the briefing's rounding and counting; see notes)");
    }
    let grid = match utm_zone(plan.centre.lat_deg, plan.centre.lon_deg) {
        Some(z) => format!("UTM {z}, EPSG:{}", z.epsg()),
        None => "no UTM zone".to_string(),
    };
    let _ = writeln!(
        out,
        "  patch: {:.2} km along × {:.2} km across, centre {} {} ({grid}), terrain {:.1} m, first row heading {:.1}°",
        s.along_m / 1000.0,
        s.across_m / 1000.0,
        hemisphere(plan.centre.lat_deg, 'N', 'S'),
        hemisphere(plan.centre.lon_deg, 'E', 'W'),
        plan.terrain_height_m,
        s.row_heading_deg
    );
    let _ = writeln!(
        out,
        "  scanner: {:.1} m AGL, effective row width {:.1} m (swath {:.1} m, overlap {:.1} m at each border)",
        plan.altitude_agl_m, plan.effective_row_width_m, plan.swath_width_m, plan.overlap_m
    );
    let _ = writeln!(out, "Time budget:");
    let rows = format!("{} × {:.2} km at {:.1} m/s", b.rows, b.row_length_m / 1000.0, b.ground_speed_mps);
    let turns = format!("{} × {:.0} s", b.turns, b.turn_time_s);
    for (label, detail, hours) in [
        ("rows", rows, b.rows_h),
        ("turns", turns, b.turns_h),
        ("transit", String::new(), b.transit_h),
        ("total", String::new(), b.total_h),
    ] {
        let _ = writeln!(out, "  {label:<8} {detail:<30} {hours:>5.2} h  ({} s)", sci(hours * 3600.0));
    }
    let _ = writeln!(out, "Waypoints:");
    let _ = writeln!(
        out,
        "  {} rows × {} = {} waypoints, every {:.0} m ({:.1} s of flight); flight plans of up to {}",
        b.rows, l.per_row, l.total, s.waypoint_spacing_m, b.waypoint_interval_s, l.per_flight_plan
    );
    let _ = writeln!(
        out,
        "  LASERNAV II: {} of {} in {} flight plans; supplementary (GPS): {} needed in {} flight plans, capacity {}",
        l.ins_used,
        l.ins_capacity,
        l.ins_flight_plans,
        l.supplementary_needed,
        l.supplementary_flight_plans,
        l.supplementary_capacity
    );
    let _ = writeln!(out, "Markers:");
    let _ = writeln!(
        out,
        "  {} fiducial retroreflectors on {} row borders, every {:.0} m; {} end-of-row markers, balloons {}",
        plan.fiducials.len(),
        b.rows + 1,
        s.fiducial_spacing_m,
        plan.end_markers.len(),
        s.balloon_colours.join("/")
    );
    let _ = writeln!(out, "Verdict: {}", if plan.verdict.feasible { "FEASIBLE" } else { "INFEASIBLE" });
    for v in &plan.verdict.violations {
        let _ = writeln!(out, "  exceeded: {}", v.message);
        let _ = writeln!(out, "    fix: {}", v.fix);
    }
    for w in &plan.verdict.warnings {
        let _ = writeln!(out, "  warning: {w}");
    }
    let _ = writeln!(out, "Notes:");
    for n in &plan.notes {
        let _ = writeln!(out, "  {n}");
    }
    out
}

/// The whole plan as JSON.
pub fn to_json(plan: &Plan) -> Value {
    // Every field is a plain number, string, enum or list: serialization cannot fail.
    serde_json::to_value(plan).unwrap_or(Value::Null)
}

fn store_name(s: Store) -> &'static str {
    match s {
        Store::Ins => "ins",
        Store::Supplementary => "supplementary",
    }
}

/// waypoints.csv: one line per waypoint in flight order.
pub fn waypoints_csv(plan: &Plan) -> String {
    let mut out = String::from("id,flight_plan,index_in_plan,store,row,along_row_m,east_m,north_m,lat_deg,lon_deg\n");
    for w in &plan.waypoints {
        let p = &w.point;
        let _ = writeln!(
            out,
            "{},{},{},{},{},{:.m$},{:.m$},{:.m$},{:.d$},{:.d$}",
            w.id,
            w.flight_plan,
            w.index_in_plan,
            store_name(w.store),
            w.row,
            w.along_row_m,
            p.east_m,
            p.north_m,
            p.lat_deg,
            p.lon_deg,
            m = M_DECIMALS,
            d = DEG_DECIMALS
        );
    }
    out
}

/// markers.csv: fiducial retroreflectors (`kind` fiducial, `id` = survey id, `border`) then
/// end-of-row markers (`kind` end_of_row, `row`, `end`, `balloon_colour`).
pub fn markers_csv(plan: &Plan) -> String {
    let mut out = String::from("kind,id,border,row,end,balloon_colour,east_m,north_m,lat_deg,lon_deg,height_m\n");
    let h = plan.terrain_height_m;
    for f in &plan.fiducials {
        let p = &f.point;
        let _ = writeln!(
            out,
            "fiducial,{},{},,,,{:.m$},{:.m$},{:.d$},{:.d$},{:.m$}",
            f.id,
            f.border,
            p.east_m,
            p.north_m,
            p.lat_deg,
            p.lon_deg,
            h,
            m = M_DECIMALS,
            d = DEG_DECIMALS
        );
    }
    for e in &plan.end_markers {
        let p = &e.point;
        let end = match e.end {
            super::markers::RowEnd::Start => "start",
            super::markers::RowEnd::End => "end",
        };
        let _ = writeln!(
            out,
            "end_of_row,{},,{},{end},{},{:.m$},{:.m$},{:.d$},{:.d$},{:.m$}",
            e.id,
            e.row,
            e.balloon_colour,
            p.east_m,
            p.north_m,
            p.lat_deg,
            p.lon_deg,
            h,
            m = M_DECIMALS,
            d = DEG_DECIMALS
        );
    }
    out
}

/// retro.csv: the retroreflector survey, header `id,lat_deg,lon_deg,height_m,
/// sigma_horizontal_m,sigma_vertical_m` (shared/contracts/tape.md).
pub fn survey_csv(plan: &Plan) -> String {
    let mut out = format!("{SURVEY_HEADER}\n");
    for s in &plan.survey {
        let _ = writeln!(
            out,
            "{},{:.d$},{:.d$},{:.m$},{},{}",
            s.id,
            s.lat_deg,
            s.lon_deg,
            s.height_m,
            s.sigma_horizontal_m,
            s.sigma_vertical_m,
            m = M_DECIMALS,
            d = DEG_DECIMALS
        );
    }
    out
}

/// Writes the output folder (creating it); returns the paths written, in [`OUTPUT_FILES`]
/// order.
pub fn write_outputs(plan: &Plan, dir: &Path) -> Result<Vec<PathBuf>, PlanError> {
    let json = serde_json::to_string_pretty(&to_json(plan)).unwrap_or_default();
    let geojson = serde_json::to_string_pretty(&map::geojson(plan)).unwrap_or_default();
    let contents = [json, waypoints_csv(plan), markers_csv(plan), survey_csv(plan), geojson, map::kml(plan)];
    let mut written = Vec::with_capacity(OUTPUT_FILES.len());
    for (name, text) in OUTPUT_FILES.iter().zip(contents) {
        let path = dir.join(name);
        write_atomic(&path, text.as_bytes()).map_err(|source| PlanError::Write { path: path.clone(), source })?;
        written.push(path);
    }
    Ok(written)
}
