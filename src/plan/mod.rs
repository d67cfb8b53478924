//! The mission planner: from a plan file (patch, scanner, flight, waypoints, navaid, markers,
//! survey, limits) to a [`Plan`] — rows that dovetail across the patch, the INS waypoints
//! that point the aircraft down them grouped into LASERNAV II flight plans, fiducial
//! retroreflectors on the row borders, end-of-row markers with alternating balloon colours,
//! the retroreflector survey, the time budget and a verdict against LASERNAV II's limits.
//! The tape simulator flies a [`Plan`]: rows in flight order in local east/north metres about
//! the patch centre and in latitude/longitude, at `altitude_m`, `ground_speed_mps`, with
//! `turn_time_s` between rows.
//!
//! Files: `file.rs` (the TOML schema, errors), `validate.rs` (checks, resolved [`Spec`]),
//! `rows.rs`, `waypoints.rs`, `markers.rs`, `budget.rs` (the plan's parts), `output.rs`
//! (summary, JSON, CSV) and `map.rs` (GeoJSON, KML).
//! Must not: print or exit (the CLI does), or read anything but the plan file.

pub(crate) mod budget;
pub(crate) mod file;
pub(crate) mod map;
pub(crate) mod markers;
pub(crate) mod output;
pub(crate) mod rows;
pub(crate) mod validate;
pub(crate) mod waypoints;

use std::path::Path;

use serde::{Deserialize, Serialize};

pub use budget::{Limit, TimeBudget, Verdict, Violation};
pub use file::{Compat, FixSource, PlanError, PlanFile, TurnCount};
pub use markers::{EndMarker, FiducialMarker, RowEnd, SurveyPoint};
pub use rows::{Coverage, Direction, PlanPoint, Row};
pub use validate::Spec;
pub use waypoints::{FlightPlan, LasernavLimits, Store, Waypoint, WaypointLoad, LASERNAV};

use crate::geo::{utm_epsg, Geodetic, LocalFrame};

/// A complete mission plan. Distances in metres, angles in degrees, times as named.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    pub name: String,
    /// The rounding and counting rules used.
    pub compat: Compat,
    /// Patch centre on the terrain: the origin of every `east_m`/`north_m` (the local tangent
    /// frame, see [`Plan::local_frame`]).
    pub centre: Geodetic,
    /// EPSG code of the WGS 84 / UTM zone of the patch centre.
    pub utm_epsg: Option<u32>,
    pub terrain_height_m: f64,
    pub altitude_agl_m: f64,
    /// Flying height above the ellipsoid: terrain height + altitude AGL, m.
    pub altitude_m: f64,
    pub ground_speed_mps: f64,
    pub turn_time_s: f64,
    pub effective_row_width_m: f64,
    pub swath_width_m: f64,
    pub overlap_m: f64,
    pub coverage: Coverage,
    /// Rows in flight order; consecutive rows alternate in direction.
    pub rows: Vec<Row>,
    /// Waypoints in flight order.
    pub waypoints: Vec<Waypoint>,
    pub flight_plans: Vec<FlightPlan>,
    pub waypoint_load: WaypointLoad,
    pub fiducials: Vec<FiducialMarker>,
    pub end_markers: Vec<EndMarker>,
    /// The retroreflector survey (one line per fiducial retroreflector).
    pub survey: Vec<SurveyPoint>,
    pub budget: TimeBudget,
    pub verdict: Verdict,
    /// How the patch is covered and, in compatibility mode, where the briefing's figures
    /// differ from the default plan.
    pub notes: Vec<String>,
    /// The validated inputs the plan was computed from.
    pub spec: Spec,
}

impl Plan {
    /// Reads, validates and plans `path`; `compat` overrides the file's `compat` key.
    pub fn from_file(path: &Path, compat: Option<Compat>) -> Result<Plan, PlanError> {
        let file = PlanFile::load(path)?;
        Ok(Plan::build(validate::validate(&file, path, compat)?))
    }

    /// Plans TOML text; `origin` names it in error messages.
    pub fn from_toml_str(text: &str, origin: &Path, compat: Option<Compat>) -> Result<Plan, PlanError> {
        let file = PlanFile::from_toml_str(text, origin)?;
        Ok(Plan::build(validate::validate(&file, origin, compat)?))
    }

    /// Computes the plan of a validated specification.
    pub fn build(spec: Spec) -> Plan {
        let axes = rows::PatchAxes::new(&spec);
        let (coverage, rows) = rows::lay_out_rows(&spec, &axes);
        let (waypoints, flight_plans, waypoint_load) = waypoints::place_waypoints(&spec, &axes, &rows);
        let fiducials = markers::place_fiducials(&spec, &axes, rows.len());
        let end_markers = markers::place_end_markers(&spec, &axes, &rows);
        let survey = markers::survey(&spec, &fiducials);
        let budget = budget::time_budget(&spec, rows.len());
        let verdict = budget::verdict(&spec, &budget, &waypoint_load);
        let notes = budget::coverage_notes(&spec, &coverage);
        Plan {
            name: spec.name.clone(),
            compat: spec.compat,
            centre: spec.centre,
            utm_epsg: utm_epsg(spec.centre.lat_deg, spec.centre.lon_deg),
            terrain_height_m: spec.centre.height_m,
            altitude_agl_m: spec.altitude_agl_m,
            altitude_m: spec.centre.height_m + spec.altitude_agl_m,
            ground_speed_mps: spec.ground_speed_mps,
            turn_time_s: spec.turn_time_s,
            effective_row_width_m: spec.effective_row_width_m,
            swath_width_m: spec.swath_width_m,
            overlap_m: spec.overlap_m,
            coverage,
            rows,
            waypoints,
            flight_plans,
            waypoint_load,
            fiducials,
            end_markers,
            survey,
            budget,
            verdict,
            notes,
            spec,
        }
    }

    /// The local east/north/up frame about the patch centre that every `east_m`/`north_m` of
    /// the plan is given in (the terrain lies in its tangent plane's ground projection).
    pub fn local_frame(&self) -> LocalFrame {
        LocalFrame::new(self.centre)
    }

    /// The aircraft's planned position over a layout point: the point's latitude/longitude at
    /// the flying height `altitude_m` (terrain + AGL, along the ellipsoid normal).
    pub fn flying_point(&self, p: &PlanPoint) -> Geodetic {
        Geodetic::new(p.lat_deg, p.lon_deg, self.altitude_m)
    }

    /// The layout point `along_row_m` from the start of `row`, in the direction it is flown
    /// (0 is `row.start`, `row.length_m` is `row.end`; values outside extend the centreline).
    pub fn point_on_row(&self, row: &Row, along_row_m: f64) -> PlanPoint {
        let axes = rows::PatchAxes::new(&self.spec);
        let sign = match row.direction {
            Direction::Forward => 1.0,
            Direction::Reverse => -1.0,
        };
        axes.point(sign * (along_row_m - row.length_m / 2.0), row.across_m)
    }

    /// Time on one row, s.
    pub fn row_time_s(&self) -> f64 {
        self.budget.row_length_m / self.ground_speed_mps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PLAN: &str = r#"
name = "unit"
[patch]
centre_lat_deg = 32.8
centre_lon_deg = -106.25
terrain_height_m = 1190.0
along_m = 10000.0
across_m = 6500.0
row_heading_deg = 90.0
[scanner]
altitude_agl_m = 152.4
effective_row_width_m = 280.0
overlap_m = 12.0
[flight]
ground_speed_mps = 70.0
turn_time_s = 180.0
transit_time_h = 2.0
[waypoints]
spacing_m = 1000.0
"#;

    fn plan() -> Plan {
        Plan::from_toml_str(PLAN, Path::new("unit.toml"), None).unwrap()
    }

    #[test]
    fn rows_alternate_and_dovetail() {
        let p = plan();
        assert_eq!(p.rows.len(), 24);
        for pair in p.rows.windows(2) {
            assert_ne!(pair[0].direction, pair[1].direction);
            assert_ne!(pair[0].balloon_colour, pair[1].balloon_colour);
            assert!((pair[1].across_m - pair[0].across_m - 280.0).abs() < 1e-9);
            // A row ends where the next begins, one row width apart (east-going rows stack north).
            let (a, b) = (pair[0].end, pair[1].start);
            assert!((a.east_m - b.east_m).abs() < 1e-6 && (b.north_m - a.north_m - 280.0).abs() < 1e-6);
        }
        let first = &p.rows[0];
        assert!((first.heading_deg - 90.0).abs() < 1e-9 && (p.rows[1].heading_deg - 270.0).abs() < 1e-9);
        assert!((first.start.east_m + 5000.0).abs() < 1e-9 && (first.end.east_m - 5000.0).abs() < 1e-9);
        assert!((first.across_m + 23.0 * 140.0).abs() < 1e-9);
    }

    #[test]
    fn lat_lon_agree_with_local_frame() {
        let p = plan();
        let frame = p.local_frame();
        for w in p.waypoints.iter().step_by(17) {
            let back = frame.enu_from_geodetic(&Geodetic::new(w.point.lat_deg, w.point.lon_deg, p.terrain_height_m));
            assert!((back.east_m - w.point.east_m).abs() < 0.02 && (back.north_m - w.point.north_m).abs() < 0.02);
        }
        assert_eq!(p.utm_epsg, Some(32613));
        assert_eq!(p.altitude_m, 1190.0 + 152.4);
    }

    #[test]
    fn points_on_rows_run_from_start_to_end() {
        let p = plan();
        for row in &p.rows[..2] {
            assert_eq!(p.point_on_row(row, 0.0), row.start);
            assert_eq!(p.point_on_row(row, row.length_m), row.end);
            let mid = p.point_on_row(row, 2500.0);
            let want_east = if row.direction == Direction::Forward { -2500.0 } else { 2500.0 };
            assert!((mid.east_m - want_east).abs() < 1e-9, "{mid:?}");
        }
        assert!((p.row_time_s() - 10_000.0 / 70.0).abs() < 1e-12);
    }

    #[test]
    fn markers_on_every_border() {
        let p = plan();
        assert_eq!(p.fiducials.len(), 25 * 11);
        assert_eq!(p.end_markers.len(), 48);
        assert_eq!(p.survey.len(), p.fiducials.len());
        assert_eq!(p.survey[0].id, 1);
        // Border 0 lies half a row width below row 0's centreline.
        let f0 = &p.fiducials[0];
        assert!((f0.point.north_m - (p.rows[0].across_m - 140.0)).abs() < 1e-9);
    }
}
