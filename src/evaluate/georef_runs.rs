//! The georeferencing variants of questions 5 and 6: trajectory tables built from the smoothed
//! and the unaided-INS trajectories of a flight (the recorded geodetic position, only the INS's
//! relative motion, the position only at row starts; no attitude, the raw INS attitude, the
//! smoothed attitude), each written as a trajectory CSV under `DIR/work/georef/` and fed to
//! `strips::georeference_tape` as the pose source — exactly what `dovetail georef --trajectory
//! THAT.csv --no-align` does — and the figures of each: the retroreflector residuals (absolute
//! error), the misregistration of adjacent rows, the overlap left between them.
//!
//! The rows are not aligned (the question is what the navigation alone gives); the strips and
//! the mosaic are not written (only their figures are used). Must not: change the stage's
//! outputs for other callers.

use std::path::Path;

use super::flights::{shown, Flight};
use super::EvaluateError;
use crate::export::trajectory::{self, CsvNumbers, Row};
use crate::georef::retro::read_survey;
use crate::georef::terrain::tape_terrain;
use crate::georef::TrajectoryTable;
use crate::strips::align::tie_pairs;
use crate::strips::{georeference_tape, GeorefOptions};
use crate::tape::{ReadOptions, Stream, Tape};

/// How a variant's trajectory is made from the smoothed (S) and the unaided-INS (I) tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variant {
    /// S as it is: the recorded geodetic position and the smoothed attitude.
    Smoothed,
    /// I as it is: only the INS's own (relative, drifting) motion.
    InsOnly,
    /// I moved at each row start onto S: the geodetic position recorded once per row.
    RowStarts,
    /// S's position, level attitude and the course over ground as heading: no INS attitude.
    NoAttitude,
    /// S's position with I's attitude: the raw INS tilts.
    RawAttitude,
    /// S with I's (baro-inertial) height and its σ: the briefing's baro-altimeter range model.
    BaroHeight,
}

impl Variant {
    pub fn slug(self) -> &'static str {
        match self {
            Variant::Smoothed => "smoothed",
            Variant::InsOnly => "ins-relative",
            Variant::RowStarts => "position-at-row-starts",
            Variant::NoAttitude => "no-attitude",
            Variant::RawAttitude => "raw-ins-attitude",
            Variant::BaroHeight => "baro-height",
        }
    }
}

/// The figures of one georeferencing run.
#[derive(Debug, Clone, serde::Serialize)]
pub struct GeorefFigures {
    pub variant: &'static str,
    pub flight: String,
    pub sightings: usize,
    /// RMS horizontal distance of the sightings from their survey points, m.
    pub absolute_rms_m: Option<f64>,
    /// RMS over adjacent row pairs of the difference of their mean sighting residuals, pixels.
    pub row_misregistration_rms_px: Option<f64>,
    /// Targets seen from both rows of a pair: RMS distance between the two positions, pixels.
    pub ties: usize,
    pub tie_rms_px: Option<f64>,
    /// Smallest overlap width between adjacent rows, m (negative: a gap), and the gap area.
    pub min_overlap_m: Option<f64>,
    pub gap_area_m2: f64,
    /// RMS of (range − range to the survey point) / σ_R over the sightings.
    pub range_normalized_rms: Option<f64>,
    /// (depression °, range error m, σ_R m) of each sighting.
    #[serde(skip)]
    pub ranges: Vec<(f64, f64, f64)>,
    pub command: String,
}

fn rows_of(path: &Path) -> Result<Vec<Row>, EvaluateError> {
    Ok(trajectory::read(path).map_err(EvaluateError::Table)?.rows)
}

/// Builds a variant's table from the smoothed and INS-only tables (same epochs).
fn build(variant: Variant, smoothed: &[Row], ins: &[Row], row_starts_s: &[f64]) -> Result<Vec<Row>, EvaluateError> {
    if smoothed.len() != ins.len() || smoothed.iter().zip(ins).any(|(a, b)| a.time_s != b.time_s) {
        return Err(EvaluateError::Measure("the smoothed and INS-only trajectories have different epochs".into()));
    }
    let index_at = |t: f64| smoothed.partition_point(|r| r.time_s < t).min(smoothed.len() - 1);
    let out = match variant {
        Variant::Smoothed => smoothed.to_vec(),
        Variant::InsOnly => ins.to_vec(),
        Variant::RowStarts => {
            let starts: Vec<usize> = row_starts_s.iter().map(|&t| index_at(t)).collect();
            ins.iter()
                .enumerate()
                .map(|(k, r)| {
                    let start = starts.iter().rev().find(|&&s| s <= k).or(starts.first()).copied().unwrap_or(0);
                    let (s, i) = (&smoothed[start], &ins[start]);
                    Row {
                        lat_deg: r.lat_deg + (s.lat_deg - i.lat_deg),
                        lon_deg: r.lon_deg + (s.lon_deg - i.lon_deg),
                        height_m: r.height_m + (s.height_m - i.height_m),
                        ..*r
                    }
                })
                .collect()
        }
        Variant::NoAttitude => smoothed
            .iter()
            .map(|r| {
                let [ve, vn, _] = r.vel_enu_mps;
                let course_deg = crate::geo::heading_deg_of(ve, vn);
                Row { roll_deg: 0.0, pitch_deg: 0.0, heading_deg: course_deg, ..*r }
            })
            .collect(),
        Variant::RawAttitude => smoothed
            .iter()
            .zip(ins)
            .map(|(s, i)| Row { roll_deg: i.roll_deg, pitch_deg: i.pitch_deg, heading_deg: i.heading_deg, ..*s })
            .collect(),
        Variant::BaroHeight => smoothed
            .iter()
            .zip(ins)
            .map(|(s, i)| Row {
                height_m: i.height_m,
                sigma_enu_m: [s.sigma_enu_m[0], s.sigma_enu_m[1], i.sigma_enu_m[2]],
                ..*s
            })
            .collect(),
    };
    Ok(out)
}

/// What a run needs: the flight, the smoothed and INS-only trajectories, the grid and gate.
pub struct GeorefInputs<'a> {
    pub out: &'a Path,
    pub flight: &'a Flight,
    pub smoothed: &'a Path,
    pub ins: &'a Path,
    pub pixel_m: f64,
    pub gate_m: f64,
    pub planned_overlap_m: f64,
}

/// Writes the variant's trajectory and georeferences the flight's tape with it.
pub fn run(inp: &GeorefInputs, variant: Variant) -> Result<GeorefFigures, EvaluateError> {
    let dir = inp.out.join("work").join("georef").join(format!("{}-{}", inp.flight.label, variant.slug()));
    std::fs::create_dir_all(&dir).map_err(|e| EvaluateError::Write { path: dir.clone(), detail: e.to_string() })?;
    let traj_path = dir.join("trajectory.csv");
    let starts: Vec<f64> = inp.flight.rows_s.iter().map(|r| r.0).collect();
    let rows = build(variant, &rows_of(inp.smoothed)?, &rows_of(inp.ins)?, &starts)?;
    trajectory::write_csv(&traj_path, &rows, CsvNumbers::Shortest).map_err(EvaluateError::Table)?;
    let poses = TrajectoryTable::read(&traj_path)?;
    let tape_path = inp.flight.sim.join("tape.mcap");
    let tape = Tape::open(&tape_path, &ReadOptions { required: vec![Stream::ScannerLine], ..ReadOptions::default() })?;
    let terrain = tape_terrain(&tape, None)?;
    let survey_path = inp.flight.sim.join("retro.csv");
    let survey = read_survey(&survey_path)?;
    let opts = GeorefOptions {
        pixel_m: inp.pixel_m,
        gate_m: inp.gate_m,
        align: false,
        planned_overlap_m: Some(inp.planned_overlap_m),
        write_strips: false,
        write_mosaic: false,
        ..GeorefOptions::default()
    };
    let summary = georeference_tape(&tape_path, &poses, terrain.as_ref(), &survey, &dir, &opts)?;
    let s = &summary.sightings;
    let ties = tie_pairs(s);
    let tie_rms_px = (!ties.is_empty()).then(|| {
        let sum: f64 = ties
            .iter()
            .map(|&(a, b)| (s[a].east_m - s[b].east_m).powi(2) + (s[a].north_m - s[b].north_m).powi(2))
            .sum();
        (sum / ties.len() as f64).sqrt() / inp.pixel_m
    });
    let command = format!(
        "dovetail georef {} --trajectory {} --survey {} --out {} --no-align --pixel-size {} --gate-m {} \
         --planned-overlap-m {}",
        shown(inp.out, &tape_path),
        shown(inp.out, &traj_path),
        shown(inp.out, &survey_path),
        shown(inp.out, &dir),
        inp.pixel_m,
        inp.gate_m,
        inp.planned_overlap_m
    );
    Ok(GeorefFigures {
        variant: variant.slug(),
        flight: inp.flight.label.clone(),
        sightings: s.len(),
        absolute_rms_m: summary.retro_rms_horizontal_m,
        row_misregistration_rms_px: row_misregistration_m(s).map(|m| m / inp.pixel_m),
        ties: ties.len(),
        tie_rms_px,
        min_overlap_m: summary.coverage.iter().map(|c| c.min_width_m).reduce(f64::min),
        gap_area_m2: summary.coverage.iter().map(|c| c.gap_area_m2).sum(),
        range_normalized_rms: summary.retro_normalized_range_rms,
        ranges: s.iter().map(|x| (x.depression_deg, x.range_m - x.survey_range_m, x.sigma_range_m)).collect(),
        command,
    })
}

/// RMS over adjacent row pairs of |mean residual(row k+1) − mean residual(row k)|, m: how far
/// two neighbouring strips are displaced against each other.
fn row_misregistration_m(s: &[crate::georef::retro::Sighting]) -> Option<f64> {
    let mut rows: Vec<usize> = s.iter().map(|x| x.row).collect();
    rows.sort_unstable();
    rows.dedup();
    let mean = |row: usize| {
        let of: Vec<_> = s.iter().filter(|x| x.row == row).collect();
        let n = of.len() as f64;
        (of.iter().map(|x| x.residual_e_m).sum::<f64>() / n, of.iter().map(|x| x.residual_n_m).sum::<f64>() / n)
    };
    let d2: Vec<f64> = rows
        .windows(2)
        .filter(|w| w[1] == w[0] + 1)
        .map(|w| {
            let (a, b) = (mean(w[0]), mean(w[1]));
            (a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)
        })
        .collect();
    (!d2.is_empty()).then(|| (d2.iter().sum::<f64>() / d2.len() as f64).sqrt())
}
