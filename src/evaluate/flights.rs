//! The short simulated flights of the measured questions, through the same library calls as
//! `dovetail simulate` and `dovetail process`: one scenario file per flight written beside the
//! plan under `DIR/work/` (so every command in the report reproduces it), the flights simulated
//! with one seed (the gust flights share truth, INS and scanner lines and differ only in the
//! GNSS receiver), then smoothed with each aiding, and the cross-track error of every
//! smoothed trajectory measured against the truth over the rows.
//!
//! Must not: change a stage's defaults (the smoother runs with `ProcessConfig::default()`, as
//! `dovetail process` does), or hold a tape in memory.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::config::{EvaluationConfig, WindSection};
use super::EvaluateError;
use crate::export::atomic::write_atomic;
use crate::export::trajectory;
use crate::georef::{PoseSource, TrajectoryTable};
use crate::ins::model::metres_per_rad;
use crate::sim::{simulate, Scenario};
use crate::smooth::{process, ProcessConfig, ProcessOptions, TrajectoryOutputs};

/// One simulated flight.
#[derive(Debug, Clone)]
pub struct Flight {
    /// Folder name under `work/`, e.g. `gusts-dgps-pp`.
    pub label: String,
    pub wind: WindSection,
    pub sim: PathBuf,
    /// Row windows, UTC s.
    pub rows_s: Vec<(f64, f64)>,
    pub gnss_correlation_time_s: f64,
    /// The `dovetail simulate` command that makes it.
    pub command: String,
}

/// The aiding of a smoother run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Aid {
    Gnss,
    None,
    Retro,
}

impl Aid {
    fn name(self) -> &'static str {
        match self {
            Aid::Gnss => "gnss",
            Aid::None => "none",
            Aid::Retro => "retro",
        }
    }
}

/// Cross-track error of a trajectory against the truth over the rows (1 Hz samples).
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct CrossTrack {
    pub rms_m: f64,
    pub max_abs_m: f64,
    pub samples: usize,
}

/// One smoothed trajectory.
#[derive(Debug, Clone)]
pub struct Smoothed {
    pub flight: usize,
    pub aid: Aid,
    pub out: PathBuf,
    pub cross_track: CrossTrack,
    pub command: String,
}

/// `flight.json` as far as the evaluation reads it.
#[derive(Deserialize)]
struct FlightJson {
    start_time_s: f64,
    segments: Vec<SegmentJson>,
    gnss: GnssJson,
}
#[derive(Deserialize)]
struct SegmentJson {
    t0_s: f64,
    t1_s: f64,
    segment: KindJson,
}
#[derive(Deserialize)]
struct KindJson {
    kind: String,
}
#[derive(Deserialize)]
struct GnssJson {
    correlation_time_s: Option<f64>,
}

/// A path under the output folder as the report's commands write it (`DIR/…`).
pub fn shown(out: &Path, path: &Path) -> String {
    match path.strip_prefix(out) {
        Ok(rel) => format!("DIR/{}", rel.display()),
        Err(_) => path.display().to_string(),
    }
}

fn write_error(path: &Path, e: impl std::fmt::Display) -> EvaluateError {
    EvaluateError::Write { path: path.to_path_buf(), detail: e.to_string() }
}

/// The scenario text of one flight.
fn scenario_text(c: &EvaluationConfig, label: &str, gnss_mode: &str, wind: &WindSection) -> String {
    let f = &c.flights;
    format!(
        "# dovetail evaluate: flight `{label}` (docs/evaluate.md)\nplan = \"plan.toml\"\nname = \"evaluate: {label}\"\n\n\
         [flight]\ntransit_in_s = {:?}\ntransit_out_s = {:?}\n\n[wind]\nspeed_mps = {:?}\ngust_sigma_mps = {:?}\n\
         gust_vertical_sigma_mps = {:?}\n\n[ins]\nrate_hz = {:?}\n\n[gnss]\nmode = \"{gnss_mode}\"\n\n[scanner]\n\
         pixels = {}\nline_rate_hz = {:?}\n",
        f.transit_in_s,
        f.transit_out_s,
        wind.wind_speed_mps,
        wind.gust_sigma_mps,
        wind.gust_vertical_sigma_mps,
        f.ins_rate_hz,
        f.pixels,
        f.line_rate_hz,
    )
}

/// Writes the scenario of a flight and simulates it.
pub fn fly(
    c: &EvaluationConfig,
    out: &Path,
    label: &str,
    gnss_mode: &'static str,
    wind: WindSection,
) -> Result<Flight, EvaluateError> {
    let work = out.join("work");
    std::fs::create_dir_all(&work).map_err(|e| write_error(&work, e))?;
    let plan = work.join("plan.toml");
    let plan_text = std::fs::read_to_string(&c.flights.plan).map_err(|e| write_error(&c.flights.plan, e))?;
    write_atomic(&plan, plan_text.as_bytes()).map_err(|e| write_error(&plan, e))?;
    let scenario = work.join(format!("{label}.toml"));
    write_atomic(&scenario, scenario_text(c, label, gnss_mode, &wind).as_bytes())
        .map_err(|e| write_error(&scenario, e))?;
    let sim = work.join(label);
    simulate(&Scenario::load(&scenario)?, c.flights.seed, &sim)?;
    let json_path = sim.join("flight.json");
    let text = std::fs::read_to_string(&json_path)
        .map_err(|e| EvaluateError::Measure(format!("{}: {e}", json_path.display())))?;
    let fj: FlightJson =
        serde_json::from_str(&text).map_err(|e| EvaluateError::Measure(format!("{}: {e}", json_path.display())))?;
    let rows_s = fj
        .segments
        .iter()
        .filter(|s| s.segment.kind == "row")
        .map(|s| (fj.start_time_s + s.t0_s, fj.start_time_s + s.t1_s))
        .collect();
    Ok(Flight {
        label: label.into(),
        wind,
        rows_s,
        gnss_correlation_time_s: fj.gnss.correlation_time_s.unwrap_or(0.0),
        command: format!(
            "dovetail simulate {} --seed {} --out {}",
            shown(out, &scenario),
            c.flights.seed,
            shown(out, &sim)
        ),
        sim,
    })
}

/// Smooths flight `index` with `aid` into `work/smoothed/<flight>-<aid>`.
pub fn smooth(out: &Path, flights: &[Flight], index: usize, aid: Aid) -> Result<Smoothed, EvaluateError> {
    let f = &flights[index];
    let dir = out.join("work").join("smoothed").join(format!("{}-{}", f.label, aid.name()));
    let config = ProcessConfig { use_gnss: aid == Aid::Gnss, use_retro: aid == Aid::Retro, ..ProcessConfig::default() };
    let options = ProcessOptions {
        tape: f.sim.join("tape.mcap"),
        out: dir.clone(),
        truth: None,
        outputs: TrajectoryOutputs { csv: false, sbet: false },
        config,
        survey: (aid == Aid::Retro).then(|| f.sim.join("retro.csv")),
        dem: None,
        reproducible: true,
        lever_arm_flu_m: None,
        topics: crate::tape::TopicNames::default(),
    };
    process(&options)?;
    let cross_track = cross_track(&dir.join("trajectory.parquet"), &f.sim.join("truth.parquet"), &f.rows_s)?;
    let mut command = format!(
        "dovetail process {} --out {} --truth {} --aid {}",
        shown(out, &options.tape),
        shown(out, &dir),
        shown(out, &f.sim.join("truth.parquet")),
        aid.name()
    );
    if aid == Aid::Retro {
        command.push_str(&format!(" --survey {}", shown(out, &f.sim.join("retro.csv"))));
    }
    Ok(Smoothed { flight: index, aid, out: dir, cross_track, command })
}

/// The cross-track error (horizontal error across the true velocity) of `traj` against
/// `truth`, sampled once a second inside the row windows.
pub fn cross_track(traj: &Path, truth: &Path, rows_s: &[(f64, f64)]) -> Result<CrossTrack, EvaluateError> {
    let estimate = TrajectoryTable::read(traj)?;
    let truth = trajectory::read(truth).map_err(EvaluateError::Table)?;
    let mut next_s = f64::NEG_INFINITY;
    let (mut sum2, mut max_abs, mut n) = (0.0, 0.0f64, 0usize);
    for r in &truth.rows {
        if r.time_s < next_s || !rows_s.iter().any(|(a, b)| r.time_s >= *a && r.time_s <= *b) {
            continue;
        }
        next_s = r.time_s + 1.0;
        let p = estimate.pose_at(r.time_s)?.position;
        let (m_lat, m_lon) = metres_per_rad(r.lat_deg.to_radians(), r.height_m);
        let de = (p.lon_deg - r.lon_deg).to_radians() * m_lon;
        let dn = (p.lat_deg - r.lat_deg).to_radians() * m_lat;
        let [ve, vn, _] = r.vel_enu_mps;
        let speed = ve.hypot(vn);
        if !(speed > 1.0) {
            continue;
        }
        let across = (-de * vn + dn * ve) / speed;
        sum2 += across * across;
        max_abs = max_abs.max(across.abs());
        n += 1;
    }
    if n == 0 {
        return Err(EvaluateError::Measure(format!("{}: no truth epoch on the rows", traj.display())));
    }
    Ok(CrossTrack { rms_m: (sum2 / n as f64).sqrt(), max_abs_m: max_abs, samples: n })
}
