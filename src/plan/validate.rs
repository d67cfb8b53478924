//! Validation: turns a parsed [`PlanFile`] into a [`Spec`] whose every value is finite, in
//! range and consistent with the others (row width versus overlap, flight-plan size versus
//! LASERNAV II's limits), resolving defaults that depend on other keys. Each error names the
//! key and the file and says what would be valid.
//! Must not: lay out rows or count anything (the rest of `plan/` does), or print.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::file::{
    Compat, FixSource, MarkerSection, NavaidSection, PatchSection, PlanError, PlanFile, ScannerSection, TurnCount,
    WaypointSection,
};
use super::waypoints::LASERNAV;
use crate::geo::Geodetic;
use crate::FileError;

/// Balloon colours the outputs know how to draw, with their KML colour (aabbggrr).
pub const BALLOON_COLOURS: [(&str, &str); 9] = [
    ("red", "ff0000ff"),
    ("yellow", "ff00ffff"),
    ("orange", "ff00a5ff"),
    ("green", "ff00c000"),
    ("blue", "ffff0000"),
    ("white", "ffffffff"),
    ("black", "ff000000"),
    ("purple", "ff800080"),
    ("pink", "ffcbc0ff"),
];

/// Largest patch side the tangent-plane layout is used for, m.
pub const MAX_PATCH_SIDE_M: f64 = 100_000.0;

/// A validated plan specification: what the planner computes from. Units are in the names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Spec {
    pub name: String,
    pub compat: Compat,
    pub briefing_turns: TurnCount,
    /// Patch centre on the terrain (ellipsoidal height = terrain height).
    pub centre: Geodetic,
    pub along_m: f64,
    pub across_m: f64,
    /// Heading of the first row, degrees clockwise from true north, in [0, 360).
    pub row_heading_deg: f64,
    pub altitude_agl_m: f64,
    pub effective_row_width_m: f64,
    /// Width imaged by one pass: effective width plus the overlap at both borders.
    pub swath_width_m: f64,
    pub overlap_m: f64,
    pub ground_speed_mps: f64,
    pub turn_time_s: f64,
    pub transit_time_h: f64,
    pub waypoint_spacing_m: f64,
    pub waypoints_per_flight_plan: usize,
    pub fix_source: FixSource,
    pub fix_interval_s: f64,
    pub supplementary_waypoint_capacity: usize,
    pub min_manual_fix_interval_s: f64,
    pub fiducial_spacing_m: f64,
    pub end_marker_offset_m: f64,
    pub balloon_colours: Vec<String>,
    pub sigma_horizontal_m: f64,
    pub sigma_vertical_m: f64,
    pub first_retro_id: u64,
    pub max_mission_h: Option<f64>,
    pub target_mission_h: Option<f64>,
}

/// Checks values against the file they came from.
struct Checker {
    path: PathBuf,
}

impl Checker {
    fn invalid(&self, key: &str, message: impl Into<String>) -> PlanError {
        PlanError::File(FileError::invalid("plan file", &self.path, format!("`{key}`: {}", message.into())))
    }

    fn finite(&self, key: &str, v: f64) -> Result<f64, PlanError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.invalid(key, format!("must be a finite number, not {v}")))
        }
    }

    fn positive(&self, key: &str, v: f64) -> Result<f64, PlanError> {
        if self.finite(key, v)? > 0.0 {
            Ok(v)
        } else {
            Err(self.invalid(key, format!("must be greater than zero, not {v}")))
        }
    }

    fn non_negative(&self, key: &str, v: f64) -> Result<f64, PlanError> {
        if self.finite(key, v)? >= 0.0 {
            Ok(v)
        } else {
            Err(self.invalid(key, format!("must not be negative, not {v}")))
        }
    }

    fn within(&self, key: &str, v: f64, lo: f64, hi: f64) -> Result<f64, PlanError> {
        if (lo..=hi).contains(&self.finite(key, v)?) {
            Ok(v)
        } else {
            Err(self.invalid(key, format!("must be between {lo} and {hi}, not {v}")))
        }
    }
}

/// `[patch]`, checked: centre on the terrain, sides, first row's heading in [0, 360).
struct Patch {
    centre: Geodetic,
    along_m: f64,
    across_m: f64,
    row_heading_deg: f64,
}

/// `[scanner]`, checked and resolved: the row width from the field of view, or the reverse.
struct Swath {
    altitude_agl_m: f64,
    overlap_m: f64,
    effective_row_width_m: f64,
    swath_width_m: f64,
}

/// `[navaid]`, checked, with the fix interval's default of its source.
struct Fixes {
    fix_interval_s: f64,
    supplementary_waypoint_capacity: usize,
    min_manual_fix_interval_s: f64,
}

impl Checker {
    fn patch(&self, p: &PatchSection) -> Result<Patch, PlanError> {
        let lat_deg = self.within("patch.centre_lat_deg", p.centre_lat_deg, -89.0, 89.0)?;
        let lon_deg = self.within("patch.centre_lon_deg", p.centre_lon_deg, -180.0, 180.0)?;
        let terrain_m = self.within("patch.terrain_height_m", p.terrain_height_m, -500.0, 9000.0)?;
        let along_m = self.positive("patch.along_m", p.along_m)?;
        let across_m = self.positive("patch.across_m", p.across_m)?;
        for (key, v) in [("patch.along_m", along_m), ("patch.across_m", across_m)] {
            if v > MAX_PATCH_SIDE_M {
                let message = format!("{v} m is more than the {MAX_PATCH_SIDE_M} m a flat layout allows");
                return Err(self.invalid(key, message));
            }
        }
        let row_heading_deg = self.finite("patch.row_heading_deg", p.row_heading_deg)?.rem_euclid(360.0);
        Ok(Patch { centre: Geodetic::new(lat_deg, lon_deg, terrain_m), along_m, across_m, row_heading_deg })
    }

    fn swath(&self, s: &ScannerSection) -> Result<Swath, PlanError> {
        let altitude_agl_m = self.positive("scanner.altitude_agl_m", s.altitude_agl_m)?;
        let overlap_m = self.non_negative("scanner.overlap_m", s.overlap_m)?;
        let (effective_row_width_m, swath_width_m) = match (s.effective_row_width_m, s.fov_deg) {
            (Some(w), None) => {
                let w = self.positive("scanner.effective_row_width_m", w)?;
                (w, w + 2.0 * overlap_m)
            }
            (None, Some(fov)) => {
                let fov = self.positive("scanner.fov_deg", fov)?;
                if fov >= 180.0 {
                    return Err(self.invalid("scanner.fov_deg", format!("must be less than 180 degrees, not {fov}")));
                }
                let swath = 2.0 * altitude_agl_m * (fov.to_radians() / 2.0).tan();
                (swath - 2.0 * overlap_m, swath)
            }
            (Some(_), Some(_)) => {
                let message = "give either scanner.effective_row_width_m or scanner.fov_deg, not both";
                return Err(self.invalid("scanner.fov_deg", message));
            }
            (None, None) => {
                return Err(self.invalid("scanner.effective_row_width_m", "missing: give it or scanner.fov_deg"));
            }
        };
        if overlap_m >= effective_row_width_m {
            return Err(self.invalid(
                "scanner.overlap_m",
                format!(
                    "{overlap_m} m must be less than the effective row width ({:.1} m; swath {:.1} m)",
                    effective_row_width_m.max(0.0),
                    swath_width_m
                ),
            ));
        }
        Ok(Swath { altitude_agl_m, overlap_m, effective_row_width_m, swath_width_m })
    }

    /// `[waypoints] per_flight_plan`, within what a LASERNAV II flight plan holds.
    fn per_flight_plan(&self, w: &WaypointSection) -> Result<usize, PlanError> {
        let (lo, hi) = (LASERNAV.min_waypoints_per_flight_plan, LASERNAV.max_waypoints_per_flight_plan);
        if w.per_flight_plan < lo as i64 || w.per_flight_plan > hi as i64 {
            let why =
                if w.per_flight_plan > hi as i64 { format!("more than {hi}") } else { format!("fewer than {lo}") };
            return Err(self.invalid(
                "waypoints.per_flight_plan",
                format!("a LASERNAV II flight plan holds {lo} to {hi} waypoints; {} is {why}", w.per_flight_plan),
            ));
        }
        Ok(w.per_flight_plan as usize)
    }

    /// `[navaid]`; a retroreflector fix comes every `fiducial_spacing_m` of flight.
    fn fixes(&self, n: &NavaidSection, fiducial_spacing_m: f64, ground_speed_mps: f64) -> Result<Fixes, PlanError> {
        let fix_interval_s = match n.fix_interval_s {
            Some(v) => self.positive("navaid.fix_interval_s", v)?,
            None => match n.fix_source {
                FixSource::Gps => 1.0,
                FixSource::Retroreflector => fiducial_spacing_m / ground_speed_mps,
                FixSource::VorDme => 180.0,
            },
        };
        if n.supplementary_waypoint_capacity < 0 {
            return Err(self.invalid("navaid.supplementary_waypoint_capacity", "must not be negative"));
        }
        let min_manual_fix_interval_s =
            self.positive("navaid.min_manual_fix_interval_s", n.min_manual_fix_interval_s)?;
        let supplementary_waypoint_capacity = n.supplementary_waypoint_capacity as usize;
        Ok(Fixes { fix_interval_s, supplementary_waypoint_capacity, min_manual_fix_interval_s })
    }

    /// `[markers] balloon_colours`: at least one, each a colour the outputs can draw, lower case.
    fn balloon_colours(&self, m: &MarkerSection) -> Result<Vec<String>, PlanError> {
        if m.balloon_colours.is_empty() {
            return Err(self.invalid("markers.balloon_colours", "give at least one colour, e.g. [\"red\", \"yellow\"]"));
        }
        let mut balloon_colours = Vec::with_capacity(m.balloon_colours.len());
        for colour in &m.balloon_colours {
            let lower = colour.trim().to_ascii_lowercase();
            if !BALLOON_COLOURS.iter().any(|(name, _)| *name == lower) {
                let known: Vec<&str> = BALLOON_COLOURS.iter().map(|(n, _)| *n).collect();
                let message = format!("unknown colour {colour:?}; use one of {known:?}");
                return Err(self.invalid("markers.balloon_colours", message));
            }
            balloon_colours.push(lower);
        }
        Ok(balloon_colours)
    }
}

/// Validates `file` (read from `origin`) section by section, in the file's order (so the first
/// error reported is always the same); `compat` overrides the file's `compat` key.
pub fn validate(file: &PlanFile, origin: &Path, compat: Option<Compat>) -> Result<Spec, PlanError> {
    let c = Checker { path: origin.to_path_buf() };
    let patch = c.patch(&file.patch)?;
    let swath = c.swath(&file.scanner)?;

    let f = &file.flight;
    let ground_speed_mps = c.positive("flight.ground_speed_mps", f.ground_speed_mps)?;
    let turn_time_s = c.non_negative("flight.turn_time_s", f.turn_time_s)?;
    let transit_time_h = c.non_negative("flight.transit_time_h", f.transit_time_h)?;

    let waypoint_spacing_m = c.positive("waypoints.spacing_m", file.waypoints.spacing_m)?;
    let waypoints_per_flight_plan = c.per_flight_plan(&file.waypoints)?;

    let fiducial_spacing_m = c.positive("markers.fiducial_spacing_m", file.markers.fiducial_spacing_m)?;
    let fixes = c.fixes(&file.navaid, fiducial_spacing_m, ground_speed_mps)?;
    let end_marker_offset_m = c.non_negative("markers.end_marker_offset_m", file.markers.end_marker_offset_m)?;
    let balloon_colours = c.balloon_colours(&file.markers)?;

    let v = &file.survey;
    let sigma_horizontal_m = c.non_negative("survey.sigma_horizontal_m", v.sigma_horizontal_m)?;
    let sigma_vertical_m = c.non_negative("survey.sigma_vertical_m", v.sigma_vertical_m)?;
    if v.first_id < 0 {
        return Err(c.invalid("survey.first_id", format!("must not be negative, not {}", v.first_id)));
    }

    let l = &file.limits;
    let max_mission_h = l.max_mission_h.map(|h| c.positive("limits.max_mission_h", h)).transpose()?;
    let target_mission_h = l.target_mission_h.map(|h| c.positive("limits.target_mission_h", h)).transpose()?;

    Ok(Spec {
        name: file.name.clone(),
        compat: compat.unwrap_or(file.compat),
        briefing_turns: file.briefing.turns,
        centre: patch.centre,
        along_m: patch.along_m,
        across_m: patch.across_m,
        row_heading_deg: patch.row_heading_deg,
        altitude_agl_m: swath.altitude_agl_m,
        effective_row_width_m: swath.effective_row_width_m,
        swath_width_m: swath.swath_width_m,
        overlap_m: swath.overlap_m,
        ground_speed_mps,
        turn_time_s,
        transit_time_h,
        waypoint_spacing_m,
        waypoints_per_flight_plan,
        fix_source: file.navaid.fix_source,
        fix_interval_s: fixes.fix_interval_s,
        supplementary_waypoint_capacity: fixes.supplementary_waypoint_capacity,
        min_manual_fix_interval_s: fixes.min_manual_fix_interval_s,
        fiducial_spacing_m,
        end_marker_offset_m,
        balloon_colours,
        sigma_horizontal_m,
        sigma_vertical_m,
        first_retro_id: v.first_id as u64,
        max_mission_h,
        target_mission_h,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = r#"
name = "v"
[patch]
centre_lat_deg = 32.8
centre_lon_deg = -106.25
along_m = 10000.0
across_m = 10000.0
row_heading_deg = -90.0
[scanner]
altitude_agl_m = 152.4
fov_deg = 90.0
overlap_m = 12.0
[flight]
ground_speed_mps = 70.0
turn_time_s = 180.0
transit_time_h = 1.0
[waypoints]
spacing_m = 1000.0
[navaid]
fix_source = "retroreflector"
"#;

    fn check(text: &str) -> Result<Spec, PlanError> {
        let file = PlanFile::from_toml_str(text, Path::new("v.toml"))?;
        validate(&file, Path::new("v.toml"), None)
    }

    fn invalid_key(text: &str) -> String {
        match check(text) {
            Err(PlanError::File(FileError::Invalid { detail, .. })) => {
                detail.split('`').nth(1).unwrap_or("").to_string()
            }
            other => panic!("expected an invalid key, got {other:?}"),
        }
    }

    #[test]
    fn field_of_view_gives_the_swath() {
        // 500 ft at a 90° field of view images 1000 ft = 304.8 m; 12 m overlap each side.
        let s = check(BASE).unwrap();
        assert!((s.swath_width_m - 304.8).abs() < 1e-9);
        assert!((s.effective_row_width_m - 280.8).abs() < 1e-9);
        assert_eq!(s.row_heading_deg, 270.0);
        // Retroreflector fixes every fiducial spacing of flight: 1000 m / 70 m/s.
        assert!((s.fix_interval_s - 1000.0 / 70.0).abs() < 1e-12);
    }

    #[test]
    fn inconsistent_scanners_are_refused() {
        let both = BASE.replace("fov_deg = 90.0", "fov_deg = 90.0\neffective_row_width_m = 280.0");
        assert_eq!(invalid_key(&both), "scanner.fov_deg");
        let neither = BASE.replace("fov_deg = 90.0", "");
        assert_eq!(invalid_key(&neither), "scanner.effective_row_width_m");
        // overlap < swath − 2 overlap fails from 101.6 m on.
        assert_eq!(invalid_key(&BASE.replace("overlap_m = 12.0", "overlap_m = 101.6")), "scanner.overlap_m");
        assert!(check(&BASE.replace("overlap_m = 12.0", "overlap_m = 101.5")).is_ok());
        assert_eq!(invalid_key(&BASE.replace("fov_deg = 90.0", "fov_deg = 180.0")), "scanner.fov_deg");
        assert_eq!(invalid_key(&BASE.replace("along_m = 10000.0", "along_m = nan")), "patch.along_m");
        assert_eq!(invalid_key(&BASE.replace("across_m = 10000.0", "across_m = 200000.0")), "patch.across_m");
        assert_eq!(
            invalid_key(&BASE.replace("centre_lat_deg = 32.8", "centre_lat_deg = 95.0")),
            "patch.centre_lat_deg"
        );
    }
}
