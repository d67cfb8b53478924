//! Ground markers: fiducial retroreflectors every `fiducial_spacing_m` (1 km) on the upper and
//! lower borders of each row — a border between two rows is shared, so the strips on both
//! sides see the same targets — end-of-row markers at both ends of every row with the row's
//! balloon colour, and the retroreflector survey (the CSV of shared/contracts/tape.md).
//! Must not: place waypoints or judge feasibility.

use serde::{Deserialize, Serialize};

use super::rows::{border_across_m, stations_m, PatchAxes, PlanPoint, Row};
use super::validate::Spec;

/// A fiducial retroreflector on a row border.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FiducialMarker {
    /// Retroreflector id (the survey CSV's `id`).
    pub id: u64,
    /// Border index 0..=rows: border k is the upper border of row k − 1 and the lower border
    /// of row k (border 0 is the lower border of row 0, the last the upper border of the last
    /// row).
    pub border: usize,
    /// Distance along the border from the patch edge where row 0 starts, m.
    pub along_m: f64,
    pub point: PlanPoint,
}

/// Which end of a row an end-of-row marker stands at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RowEnd {
    /// Where the row is entered: "where to return to start the next row".
    Start,
    /// Where the turn begins.
    End,
}

/// An end-of-row marker with its balloons.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EndMarker {
    /// 1-based number (markers are numbered in flight order).
    pub id: usize,
    pub row: usize,
    pub end: RowEnd,
    pub point: PlanPoint,
    pub balloon_colour: String,
}

/// One line of the retroreflector survey (shared/contracts/tape.md): WGS-84, ellipsoidal
/// height.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurveyPoint {
    pub id: u64,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub height_m: f64,
    pub sigma_horizontal_m: f64,
    pub sigma_vertical_m: f64,
}

/// The header of the retroreflector survey CSV.
pub const SURVEY_HEADER: &str = "id,lat_deg,lon_deg,height_m,sigma_horizontal_m,sigma_vertical_m";

/// Fiducial retroreflectors on every row border, numbered from `survey.first_id` border by
/// border (lower to upper), along each border from row 0's starting edge.
pub fn place_fiducials(spec: &Spec, axes: &PatchAxes, rows: usize) -> Vec<FiducialMarker> {
    let stations = stations_m(spec.along_m, spec.fiducial_spacing_m);
    let mut out = Vec::with_capacity((rows + 1) * stations.len());
    for border in 0..=rows {
        let across_m = border_across_m(border, rows, spec.effective_row_width_m);
        for &along_m in &stations {
            out.push(FiducialMarker {
                id: spec.first_retro_id + out.len() as u64,
                border,
                along_m,
                point: axes.point(along_m - spec.along_m / 2.0, across_m),
            });
        }
    }
    out
}

/// End-of-row markers at the start and end of every row, `end_marker_offset_m` beyond the
/// patch edge on the row's centreline, in flight order.
pub fn place_end_markers(spec: &Spec, axes: &PatchAxes, rows: &[Row]) -> Vec<EndMarker> {
    let reach_m = spec.along_m / 2.0 + spec.end_marker_offset_m;
    let mut out = Vec::with_capacity(2 * rows.len());
    for row in rows {
        let sign = if row.index % 2 == 0 { 1.0 } else { -1.0 };
        for (end, along_m) in [(RowEnd::Start, -sign * reach_m), (RowEnd::End, sign * reach_m)] {
            out.push(EndMarker {
                id: out.len() + 1,
                row: row.index,
                end,
                point: axes.point(along_m, row.across_m),
                balloon_colour: row.balloon_colour.clone(),
            });
        }
    }
    out
}

/// The survey the field crew must deliver: every fiducial retroreflector on the terrain.
pub fn survey(spec: &Spec, fiducials: &[FiducialMarker]) -> Vec<SurveyPoint> {
    fiducials
        .iter()
        .map(|f| SurveyPoint {
            id: f.id,
            lat_deg: f.point.lat_deg,
            lon_deg: f.point.lon_deg,
            height_m: spec.centre.height_m,
            sigma_horizontal_m: spec.sigma_horizontal_m,
            sigma_vertical_m: spec.sigma_vertical_m,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::plan::Plan;

    /// 3 rows of 2 km, 200 m wide, fiducials every 1 km, end markers 50 m beyond the edges.
    const PLAN: &str = r#"
name = "markers"
[patch]
centre_lat_deg = -33.9
centre_lon_deg = 18.4
along_m = 2000.0
across_m = 600.0
row_heading_deg = 0.0
[scanner]
altitude_agl_m = 150.0
effective_row_width_m = 200.0
[flight]
ground_speed_mps = 70.0
turn_time_s = 180.0
transit_time_h = 1.0
[waypoints]
spacing_m = 1000.0
[markers]
end_marker_offset_m = 50.0
balloon_colours = ["blue", "orange", "white"]
[survey]
first_id = 100
sigma_horizontal_m = 0.25
sigma_vertical_m = 0.5
"#;

    fn plan() -> Plan {
        Plan::from_toml_str(PLAN, Path::new("markers.toml"), None).unwrap()
    }

    #[test]
    fn fiducials_line_the_shared_borders() {
        let p = plan();
        // 3 rows → 4 borders, 3 stations (0, 1, 2 km) each.
        assert_eq!(p.fiducials.len(), 12);
        assert_eq!(p.fiducials.iter().map(|f| f.id).collect::<Vec<_>>(), (100..112).collect::<Vec<_>>());
        // North-going rows are stacked east to west: border k sits at 300 − 200 k m east.
        for f in &p.fiducials {
            assert!((f.point.east_m - (300.0 - 200.0 * f.border as f64)).abs() < 1e-9, "{f:?}");
            assert!((f.point.north_m - (f.along_m - 1000.0)).abs() < 1e-9, "{f:?}");
        }
        let s = &p.survey[5];
        assert_eq!((s.id, s.sigma_horizontal_m, s.sigma_vertical_m, s.height_m), (105, 0.25, 0.5, 0.0));
    }

    #[test]
    fn end_markers_alternate_balloons_and_stand_beyond_the_edges() {
        let p = plan();
        assert_eq!(p.end_markers.len(), 6);
        let colours: Vec<&str> = p.end_markers.iter().map(|m| m.balloon_colour.as_str()).collect();
        assert_eq!(colours, ["blue", "blue", "orange", "orange", "white", "white"]);
        // Row 0 flies north: it starts 50 m south of the patch and ends 50 m north of it;
        // row 1 flies back south.
        let m = &p.end_markers;
        assert_eq!((m[0].end, m[1].end), (RowEnd::Start, RowEnd::End));
        assert!((m[0].point.north_m + 1050.0).abs() < 1e-9 && (m[1].point.north_m - 1050.0).abs() < 1e-9);
        assert!((m[2].point.north_m - 1050.0).abs() < 1e-9 && (m[3].point.north_m + 1050.0).abs() < 1e-9);
        // The end of one row and the start of the next are on the same side, a row apart.
        assert!((m[1].point.east_m - m[2].point.east_m - 200.0).abs() < 1e-9);
    }
}
