//! The plan file: a TOML description of one survey mission (patch, scanner, flight, waypoints,
//! navaid, markers, survey, limits), parsed strictly — an unknown key or a malformed value is
//! an error naming the key and the file — and the planner's error type.
//! Must not: check that values make sense together (that is `validate.rs`), or compute any
//! part of the plan. docs/plan.md documents every key here; keep the two in step.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::FileError;

/// Everything that can go wrong when reading, checking or writing a plan.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The plan file could not be read, is not valid TOML (an unknown key, a value of the
    /// wrong type), or a value is out of range or contradicts another one. Rendered with the
    /// kind ("plan file …"), not wrapped as a source, so a printed chain says it once.
    #[error(transparent)]
    File(#[from] crate::FileError),
    /// An output file could not be written.
    #[error("cannot write {path}: {source}")]
    Write { path: PathBuf, source: std::io::Error },
}

/// How figures are rounded and counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Compat {
    /// The planner's own rules: enough rows to cover the patch (rounded up), one turn between
    /// consecutive rows.
    #[default]
    None,
    /// The briefing's slides: rows = patch width / row width rounded to the nearest whole
    /// number (which may leave the patch under-covered), turns counted as `[briefing] turns`
    /// says. The output says where this differs from the default plan.
    Briefing,
}

/// How the briefing's slide counted the turns of a design (used only with `compat = "briefing"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TurnCount {
    /// One turn between consecutive rows: rows − 1.
    #[default]
    BetweenRows,
    /// One turn per row (the exact-dovetailing slide counts 33 turns for 33 rows).
    OnePerRow,
}

/// The source of the navaid fixes fed to LASERNAV II.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FixSource {
    /// GPS position fixes entered automatically (needs the LASERNAV II GPS upgrade).
    Gps,
    /// Pre-surveyed retroreflectors, entered by the navigator.
    Retroreflector,
    /// VOR/DME fixes.
    VorDme,
}

/// A plan file as written, before validation. Field docs give units and defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanFile {
    /// A name for the mission, shown in every output.
    pub name: String,
    /// Rounding and counting rules (default `none`).
    #[serde(default)]
    pub compat: Compat,
    pub patch: PatchSection,
    pub scanner: ScannerSection,
    pub flight: FlightSection,
    pub waypoints: WaypointSection,
    #[serde(default)]
    pub navaid: NavaidSection,
    #[serde(default)]
    pub markers: MarkerSection,
    #[serde(default)]
    pub survey: SurveySection,
    #[serde(default)]
    pub limits: LimitSection,
    #[serde(default)]
    pub briefing: BriefingSection,
}

/// `[patch]`: where the patch is and how big.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PatchSection {
    /// Patch centre latitude, degrees (WGS-84).
    pub centre_lat_deg: f64,
    /// Patch centre longitude, degrees east (WGS-84).
    pub centre_lon_deg: f64,
    /// Ellipsoidal height of the (flat) terrain, m. Default 0.
    #[serde(default)]
    pub terrain_height_m: f64,
    /// Row length: the patch's extent along the rows, m.
    pub along_m: f64,
    /// The patch's extent across the rows (the rows are stacked across it), m.
    pub across_m: f64,
    /// Heading of the first row, degrees clockwise from true north. Default 90 (east).
    #[serde(default = "default_heading_deg")]
    pub row_heading_deg: f64,
}

/// `[scanner]`: the line scanner's footprint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScannerSection {
    /// Flying height above the terrain, m.
    pub altitude_agl_m: f64,
    /// Effective row width (spacing of adjacent row centrelines), m. Give this or `fov_deg`.
    pub effective_row_width_m: Option<f64>,
    /// Full across-track field of view, degrees; swath = 2 · altitude · tan(fov / 2).
    pub fov_deg: Option<f64>,
    /// Planned overlap at each border (top and bottom) of a row, m. Default 0.
    #[serde(default)]
    pub overlap_m: f64,
}

/// `[flight]`: how the aircraft flies the rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightSection {
    /// Ground speed along the rows, m/s.
    pub ground_speed_mps: f64,
    /// Time of one end-of-row turn, s.
    pub turn_time_s: f64,
    /// Time to leave and return to the airport from being on station, h.
    pub transit_time_h: f64,
}

/// `[waypoints]`: the INS waypoints that point the aircraft down each row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaypointSection {
    /// Spacing of waypoints along a row, m; the row start and end are always waypoints.
    pub spacing_m: f64,
    /// Waypoints per LASERNAV II flight plan (2–20). Default 20.
    #[serde(default = "default_per_flight_plan")]
    pub per_flight_plan: i64,
}

/// `[navaid]`: the fix source and a supplementary navaid's waypoint capacity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NavaidSection {
    /// Fix source. Default `gps`.
    #[serde(default = "default_fix_source")]
    pub fix_source: FixSource,
    /// Interval between fixes, s. Default: 1 s for GPS, one fiducial spacing of flight for
    /// retroreflectors, 180 s for VOR/DME.
    pub fix_interval_s: Option<f64>,
    /// Waypoints a supplementary navaid (the GPS receiver) can hold beyond LASERNAV II's 255.
    /// Default 0.
    #[serde(default)]
    pub supplementary_waypoint_capacity: i64,
    /// Shortest interval at which a navigator can enter fixes by hand, s. Default 180 (the
    /// briefing: 3-min fixes already "represent a high workload").
    #[serde(default = "default_manual_fix_interval_s")]
    pub min_manual_fix_interval_s: f64,
}

/// `[markers]`: fiducial retroreflectors and end-of-row markers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkerSection {
    /// Spacing of fiducial retroreflectors along the row borders, m. Default 1000.
    #[serde(default = "default_fiducial_spacing_m")]
    pub fiducial_spacing_m: f64,
    /// Distance of the end-of-row markers beyond the patch edge, m. Default 0.
    #[serde(default)]
    pub end_marker_offset_m: f64,
    /// Balloon colours, alternating from row to row. Default `["red", "yellow"]`.
    #[serde(default = "default_balloon_colours")]
    pub balloon_colours: Vec<String>,
}

/// `[survey]`: the retroreflector survey's accuracy and numbering.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurveySection {
    /// One-sigma horizontal survey error per axis, m. Default 1.
    #[serde(default = "default_sigma_horizontal_m")]
    pub sigma_horizontal_m: f64,
    /// One-sigma vertical survey error, m. Default 3.
    #[serde(default = "default_sigma_vertical_m")]
    pub sigma_vertical_m: f64,
    /// Id of the first retroreflector. Default 1.
    #[serde(default = "default_first_id")]
    pub first_id: i64,
}

/// `[limits]`: mission time limits.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitSection {
    /// Hard limit on total mission time (fuel, crew), h: exceeding it makes the plan infeasible.
    pub max_mission_h: Option<f64>,
    /// Target mission time, h: exceeding it is a warning.
    pub target_mission_h: Option<f64>,
}

/// `[briefing]`: how the briefing's slide counted this design (only with `compat = "briefing"`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BriefingSection {
    /// How the slide counts turns. Default `between_rows`.
    #[serde(default)]
    pub turns: TurnCount,
}

fn default_heading_deg() -> f64 {
    90.0
}
fn default_per_flight_plan() -> i64 {
    20
}
fn default_fix_source() -> FixSource {
    FixSource::Gps
}
fn default_manual_fix_interval_s() -> f64 {
    180.0
}
fn default_fiducial_spacing_m() -> f64 {
    1000.0
}
fn default_balloon_colours() -> Vec<String> {
    vec!["red".to_string(), "yellow".to_string()]
}
fn default_sigma_horizontal_m() -> f64 {
    1.0
}
fn default_sigma_vertical_m() -> f64 {
    3.0
}
fn default_first_id() -> i64 {
    1
}

impl Default for NavaidSection {
    fn default() -> Self {
        Self {
            fix_source: default_fix_source(),
            fix_interval_s: None,
            supplementary_waypoint_capacity: 0,
            min_manual_fix_interval_s: default_manual_fix_interval_s(),
        }
    }
}

impl Default for MarkerSection {
    fn default() -> Self {
        Self {
            fiducial_spacing_m: default_fiducial_spacing_m(),
            end_marker_offset_m: 0.0,
            balloon_colours: default_balloon_colours(),
        }
    }
}

impl Default for SurveySection {
    fn default() -> Self {
        Self {
            sigma_horizontal_m: default_sigma_horizontal_m(),
            sigma_vertical_m: default_sigma_vertical_m(),
            first_id: default_first_id(),
        }
    }
}

impl PlanFile {
    /// Parses plan TOML; `origin` names the file in error messages.
    pub fn from_toml_str(text: &str, origin: &Path) -> Result<Self, PlanError> {
        toml::from_str(text)
            .map_err(|e| PlanError::File(FileError::syntax("plan file", origin, syntax_message(&e, text))))
    }

    /// Reads and parses a plan file.
    pub fn load(path: &Path) -> Result<Self, PlanError> {
        let text = std::fs::read_to_string(path).map_err(|e| PlanError::File(FileError::read("plan file", path, e)))?;
        Self::from_toml_str(&text, path)
    }
}

/// toml's message on one line with the line it points at, e.g.
/// "line 12 (`overlap = 3`): unknown field `overlap`, expected one of …".
fn syntax_message(e: &toml::de::Error, text: &str) -> String {
    let message = e.message().trim().replace('\n', " ");
    let Some(span) = e.span() else { return message };
    let start = span.start.min(text.len());
    let line_no = text[..start].matches('\n').count() + 1;
    let line = text.lines().nth(line_no - 1).unwrap_or("").trim();
    let table = text.lines().take(line_no).filter(|l| l.trim_start().starts_with('[')).last().map(str::trim);
    match table {
        Some(t) if t != line => format!("line {line_no} (`{line}` in {t}): {message}"),
        _ => format!("line {line_no} (`{line}`): {message}"),
    }
}
