//! One tape through the trajectory stage: ingest, forward filter, RTS smoother, corrected
//! trajectory, outputs and report ([`process`]); and the in-memory core the benchmark and the
//! tests call without a tape ([`smooth_epochs`]).
//!
//! Data loss (exit code 3 in the CLI) is: no GNSS fix at all, a GNSS gap longer than the
//! threshold bridged, fixes rejected by the gate, or messages the tape reader lost.
//! Must not: print; the CLI decides what the user sees.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde_json::{json, Value};

use super::aid::RetroFix;
use super::backward::{self, BackwardStats, EpochEstimate};
use super::forward::{self, ForwardRun};
use super::ingest::{GnssFix, GnssSetup, Ingested, InsEpoch};
use super::model::System;
use super::report::{figure, innovation_stats, sha256_file, Figure};
use super::solution::{correct, Solution};
use super::truth::{compare, nees, Table};
use super::{chi2_quantile, output, ProcessConfig, SmoothError};

/// What `dovetail process` was asked to do.
#[derive(Debug, Clone)]
pub struct ProcessOptions {
    pub tape: PathBuf,
    pub out: PathBuf,
    pub truth: Option<PathBuf>,
    pub csv: bool,
    pub config: ProcessConfig,
    /// The retroreflector survey (retro.csv of the tape contract) for `config.use_retro`.
    pub survey: Option<PathBuf>,
    /// A DEM GeoTIFF for finding the sightings (else the tape's flat terrain height).
    pub dem: Option<PathBuf>,
    /// Byte-reproducible outputs (pipelines): the report names inputs by file name, not path,
    /// and leaves out the timings.
    pub reproducible: bool,
    /// The GNSS antenna's lever arm, body FLU, m, when the user gives it (instead of the tape's
    /// `dovetail.gnss` record, or where it is missing).
    pub lever_arm_flu_m: Option<[f64; 3]>,
}

/// The smoother's result over a set of epochs.
#[derive(Debug, Clone)]
pub struct Smoothed {
    /// The configuration the final pass ran with (the tuned one, `self_tune` then off).
    pub config: ProcessConfig,
    /// What the self-tuning found (`smooth::tune`), when it ran.
    pub tuning: Option<super::tune::Tuning>,
    pub forward: ForwardRun,
    pub estimates: Vec<EpochEstimate>,
    pub stats: BackwardStats,
    pub solution: Solution,
}

/// Forward filter + RTS smoother + correction over epochs and fixes held in memory.
pub fn smooth_epochs(
    config: &ProcessConfig,
    gnss: &GnssSetup,
    epochs: &[InsEpoch],
    fixes: &[GnssFix],
) -> Result<Smoothed, SmoothError> {
    smooth_epochs_aided(config, gnss, epochs, fixes, &[])
}

/// [`smooth_epochs`] with retroreflector sightings as fixes too (`smooth::aid`).
pub fn smooth_epochs_aided(
    config: &ProcessConfig,
    gnss: &GnssSetup,
    epochs: &[InsEpoch],
    fixes: &[GnssFix],
    retro: &[RetroFix],
) -> Result<Smoothed, SmoothError> {
    let (config, tuning) = if config.self_tune && !fixes.is_empty() {
        let (mut tuned, tuning) = super::tune::tune(config, gnss, epochs, fixes)?;
        tuned.self_tune = false;
        (tuned, Some(tuning))
    } else {
        (config.clone(), None)
    };
    let system = System::new(&config, gnss, epochs);
    let fwd = forward::run(&config, &system, epochs, fixes, retro)?;
    let (estimates, stats) = backward::run(&system, epochs, &fwd)?;
    let poses = epochs.iter().zip(&estimates).zip(&fwd.gnss_used).map(|((e, s), &u)| correct(e, s, u)).collect();
    Ok(Smoothed { config, tuning, forward: fwd, estimates, stats, solution: Solution { poses } })
}

/// A GNSS gap: no fix for longer than the threshold (from the INS start / to the INS end too).
fn gaps(epochs: &[InsEpoch], fixes: &[GnssFix], threshold_s: f64) -> Vec<(f64, f64)> {
    let t0 = epochs[0].t.as_secs_f64();
    let t1 = epochs[epochs.len() - 1].t.as_secs_f64();
    let mut times: Vec<f64> = vec![t0];
    times.extend(fixes.iter().map(|f| f.t.as_secs_f64()).filter(|t| *t >= t0 && *t <= t1));
    times.push(t1);
    times.windows(2).filter(|w| w[1] - w[0] > threshold_s).map(|w| (w[0], w[1])).collect()
}

/// The outcome of [`process`].
#[derive(Debug, Clone)]
pub struct Outcome {
    pub report: Value,
    pub warnings: Vec<String>,
    pub data_loss: bool,
}

/// The receiver's lever arm and sigmas: the tape's `dovetail.gnss` record, with the user's
/// `lever_arm_flu_m` in its place when given. A tape whose fixes would be applied without a
/// known lever arm is refused: taking it as 0 would move every position by the lever arm.
fn receiver(options: &ProcessOptions, ing: &Ingested, warnings: &mut Vec<String>) -> Result<GnssSetup, SmoothError> {
    let configured_sigmas = || {
        ing.fixes.iter().find_map(|f| f.cov_enu_m2.map(|c| (c[0].max(c[4]).sqrt(), c[8].sqrt()))).unwrap_or((1.0, 1.5))
    };
    match (ing.gnss, options.lever_arm_flu_m) {
        (Some(mut g), Some(arm)) => {
            if g.lever_arm_flu_m != arm {
                warnings
                    .push(format!("lever arm {arm:?} m (given) used instead of the tape's {:?} m", g.lever_arm_flu_m));
            }
            g.lever_arm_flu_m = arm;
            Ok(g)
        }
        (Some(g), None) => Ok(g),
        (None, Some(arm)) => {
            let (sh, sv) = configured_sigmas();
            warnings.push(format!(
                "the tape has no valid `dovetail.gnss` record: lever arm {arm:?} m as given, sigmas {sh} m / {sv} m \
                 from the fixes"
            ));
            Ok(GnssSetup { lever_arm_flu_m: arm, sigma_horizontal_m: sh, sigma_vertical_m: sv })
        }
        (None, None) if ing.fixes.is_empty() || !options.config.use_gnss => {
            Ok(GnssSetup { lever_arm_flu_m: [0.0; 3], sigma_horizontal_m: 1.0, sigma_vertical_m: 1.5 })
        }
        (None, None) => Err(SmoothError::Input {
            path: options.tape.clone(),
            detail: format!(
                "{}; the GNSS antenna's lever arm is needed to apply the {} fixes: give it with \
                 `--lever-arm x,y,z` (m, body FLU; pipelines: `[tape] lever_arm_m`) or fix the record",
                ing.gnss_problem.as_deref().unwrap_or("no `dovetail.gnss` metadata record"),
                ing.fixes.len()
            ),
        }),
    }
}

/// Processes one tape into `options.out`.
pub fn process(options: &ProcessOptions) -> Result<Outcome, SmoothError> {
    let start = Instant::now();
    let config = &options.config;
    let mut warnings = Vec::new();
    let survey = match (&options.survey, config.use_retro) {
        (Some(p), true) => {
            Some(crate::georef::retro::read_survey(p).map_err(|e| SmoothError::Retro(format!("the survey: {e}")))?)
        }
        (None, true) => {
            return Err(SmoothError::Retro(
                "needs the retroreflector survey: give `--survey retro.csv` (the survey CSV of the tape \
                 contract, as `dovetail georef --survey` takes; pipelines: `[inputs] survey`)"
                    .into(),
            ))
        }
        _ => None,
    };
    let mut ing = Ingested::read(&options.tape)?;
    if !config.use_gnss && !ing.fixes.is_empty() {
        warnings.push(format!("GNSS aiding is off: {} fixes on the tape are not used", ing.fixes.len()));
        ing.fixes.clear();
    }
    let t_read = start.elapsed().as_secs_f64();
    let gnss = receiver(options, &ing, &mut warnings)?;
    if ing.fixes.is_empty() && config.use_gnss {
        warnings.push("the tape holds no GNSS fix: the trajectory is the unaided INS, sigmas grow with time".into());
    }
    let mut sm = smooth_epochs(config, &gnss, &ing.epochs, &ing.fixes)?;
    let mut retro_json = Value::Null;
    let mut retro_lost = false;
    if let Some(survey) = &survey {
        let (next, v, warn) = retro_passes(options, &gnss, &ing, survey, sm)?;
        sm = next;
        retro_lost = warn.is_some();
        warnings.extend(warn);
        retro_json = v;
    }
    let t_smooth = start.elapsed().as_secs_f64() - t_read;
    let poses = &sm.solution.poses;
    std::fs::create_dir_all(&options.out)
        .map_err(|e| SmoothError::Write { path: options.out.clone(), detail: e.to_string() })?;
    output::write_parquet(&options.out.join("trajectory.parquet"), poses)?;
    if options.csv {
        output::write_csv(&options.out.join("trajectory.csv"), poses)?;
    }
    output::write_sbet(&options.out, poses)?;
    let gap_list = gaps(&ing.epochs, &ing.fixes, config.gap_threshold_s);
    let rejected: Vec<Value> = sm
        .forward
        .innovations
        .iter()
        .filter(|i| !i.accepted)
        .map(|i| {
            json!({"time_s": i.time_s, "nis": i.nis, "innovation_north_east_up_m": i.innovation_m,
            "tape_index": ing.fixes[i.fix as usize].index})
        })
        .collect();
    if !rejected.is_empty() {
        warnings.push(format!("{} GNSS fixes rejected by the χ² gate", rejected.len()));
    }
    let t0 = ing.epochs[0].t.as_secs_f64();
    let mismatches = &sm.forward.mismatches;
    if !mismatches.is_empty() {
        let list: Vec<String> = mismatches
            .iter()
            .map(|m| format!("{:.1}–{:.1} s ({} fixes)", m.start_s - t0, m.end_s - t0, m.fixes))
            .collect();
        warnings.push(format!(
            "model mismatch: fixes rejected in a row at {} from the first epoch; the position and velocity \
             uncertainty was widened there and the fixes applied again (report: model_mismatch)",
            list.join(", ")
        ));
    }
    let long: Vec<_> = gap_list.iter().filter(|g| !ing.fixes.is_empty() || g.1 > g.0).collect();
    if !ing.fixes.is_empty() && !long.is_empty() {
        warnings.push(format!("{} GNSS gaps longer than {} s bridged by the INS", long.len(), config.gap_threshold_s));
    }
    let mut report = json!({
        "inputs": inputs(options)?,
        "config": {
            "states": super::model::N,
            "gate_probability": config.gate_probability,
            "gate_nis": sm.forward.gate,
            "gnss_correlation_time_s": sm.config.gnss_correlation_time_s,
            "gnss_white_fraction": sm.config.gnss_white_fraction,
            "gnss_variance_scale": sm.config.gnss_variance_scale,
            "gyro_noise_scale": sm.config.gyro_noise_scale,
            "accel_noise_scale": sm.config.accel_noise_scale,
            "baro_loop_radps_damping": if sm.forward.vertical_inputs.is_some() { None } else { config.baro_loop },
            "lever_arm_flu_m": gnss.lever_arm_flu_m,
            "sigma_horizontal_m": gnss.sigma_horizontal_m,
            "sigma_vertical_m": gnss.sigma_vertical_m,
        },
        "counts": {
            "messages": ing.counts,
            "epochs": ing.epochs.len(),
            "fixes": ing.fixes.len(),
            "fixes_outside_ins_span": sm.forward.fixes_outside,
            "fixes_applied": sm.forward.innovations.iter().filter(|i| i.accepted).count(),
            "fixes_rejected": rejected.len(),
            "retro_fixes_applied": sm.forward.retro_innovations.iter().filter(|i| i.accepted).count(),
            "nodes": sm.forward.nodes.len(),
            "checkpoints": sm.forward.checkpoints.len(),
        },
        "gaps": gap_list.iter().map(|g| json!({"start_s": g.0, "end_s": g.1, "duration_s": g.1 - g.0,
            "start_from_first_epoch_s": g.0 - t0})).collect::<Vec<_>>(),
        "gating": {"gate_nis": sm.forward.gate, "rejected": rejected},
        "model_mismatch": mismatches,
        "self_tuning": sm.tuning,
        "initial_sigma": initial_sigma_json(&sm.forward.initial_sigma, &ing.epochs[0]),
        "vertical_inputs": sm.forward.vertical_inputs.map(|(h, v, trend)| json!({
            "max_abs_height_m": h, "max_abs_vertical_velocity_mps": v, "vertical_velocity_trend_mps2": trend,
            "note": "the INS's own vertical-channel corrections (baro loop), read from the tape: height change minus the integral of vertical velocity, vertical-velocity change minus the integral of the inertial vertical acceleration (docs/smoother.md)",
        })),
        "consistency": {
            "nodes_checked": sm.stats.nodes,
            "smoothed_variance_above_filtered_nodes": sm.stats.consistency_violations,
            "worst_smoothed_over_filtered_variance": sm.stats.worst_variance_ratio,
            "forward_smoother_separation_over_3sigma_nodes": sm.stats.separation_exceed,
            "max_forward_smoother_separation_sigma": sm.stats.max_separation_sigma,
            "note": "separation: |x_filtered - x_smoothed| against sqrt(P_filtered - P_smoothed), position and psi states",
        },
        "innovations": innovation_stats(&sm.forward.innovations),
        "retro_aiding": retro_json,
        "tape_problems": ing.problems,
        "tape_data_loss": ing.data_loss,
    });
    let mut figures = plots(&sm, t0);
    if let Some(truth_path) = &options.truth {
        let truth = Table::read(truth_path)?;
        let traj = table_of(&sm.solution);
        let cmp = compare(&traj, &truth);
        let ne = nees(&traj, &truth, &cmp, &sm.estimates);
        let (lo, hi) = (chi2_quantile(6, 0.025), chi2_quantile(6, 0.975));
        let inside = ne.iter().filter(|(_, q)| *q >= lo && *q <= hi).count() as f64 / ne.len().max(1) as f64;
        let mean = ne.iter().map(|x| x.1).sum::<f64>() / ne.len().max(1) as f64;
        report["truth"] = json!({
            "comparison": cmp,
            "components": super::truth::COMPONENTS,
            "nees": {"dof": 6, "band_95": [lo, hi], "fraction_in_band": inside, "mean": mean, "epochs": ne.len()},
        });
        figures.extend(truth_plots(&cmp, &sm, t0, &ne));
    }
    report["warnings"] = json!(warnings);
    let data_loss = retro_lost
        || (ing.fixes.is_empty() && config.use_gnss)
        || !rejected.is_empty()
        || gap_list.iter().any(|_| !ing.fixes.is_empty())
        || ing.data_loss;
    report["data_loss"] = json!(data_loss);
    if !options.reproducible {
        report["timings_s"] =
            json!({"read": t_read, "filter_and_smoother": t_smooth, "total": start.elapsed().as_secs_f64()});
    }
    super::report::write(&options.out, &report, &figures)?;
    Ok(Outcome { report, warnings, data_loss })
}

/// The initial 1σ the filter started from, in the report's units.
fn initial_sigma_json(sigma: &[f64], first: &InsEpoch) -> Value {
    use crate::ins::state::*;
    let (m_lat, m_lon) = super::model::wgs84_metres_per_rad(first.lat_rad, first.height_m);
    json!({
        "north_m": sigma[LAT] * m_lat, "east_m": sigma[LON] * m_lon, "up_m": sigma[HEIGHT],
        "velocity_north_mps": sigma[VN], "velocity_east_mps": sigma[VE], "velocity_up_mps": sigma[VU],
        "tilt_east_rad": sigma[PSI_E], "tilt_north_rad": sigma[PSI_N], "azimuth_rad": sigma[PSI_A],
        "note": "configured figures, widened to what the first GNSS fixes say of the INS (initial_from_data)",
    })
}

fn inputs(options: &ProcessOptions) -> Result<Value, SmoothError> {
    let one = |p: &Path| -> Result<Value, SmoothError> {
        let bytes = std::fs::metadata(p).map(|m| m.len()).unwrap_or(0);
        let path = match (options.reproducible, p.file_name()) {
            (true, Some(name)) => name.to_string_lossy().into_owned(),
            _ => p.display().to_string(),
        };
        Ok(json!({"path": path, "bytes": bytes, "sha256": sha256_file(p)?}))
    };
    let mut v = json!({"tape": one(&options.tape)?, "truth": options.truth.as_deref().map(one).transpose()?});
    if options.config.use_retro {
        v["survey"] = options.survey.as_deref().map(one).transpose()?.unwrap_or(Value::Null);
        v["dem"] = options.dem.as_deref().map(one).transpose()?.unwrap_or(Value::Null);
    }
    Ok(v)
}

/// The smoothed solution as a pose source for georeferencing (vertical and tilt sigmas too).
pub fn trajectory_table(s: &Solution) -> crate::georef::TrajectoryTable {
    use nalgebra::{Quaternion, UnitQuaternion};
    let p = &s.poses;
    crate::georef::TrajectoryTable {
        time_s: p.iter().map(|x| x.t.as_secs_f64()).collect(),
        position: p
            .iter()
            .map(|x| crate::geo::Geodetic::new(x.lat_rad.to_degrees(), x.lon_rad.to_degrees(), x.height_m))
            .collect(),
        enu_from_body: p
            .iter()
            .map(|x| {
                let [i, j, k, w] = x.q_enu_from_flu;
                UnitQuaternion::from_quaternion(Quaternion::new(w, i, j, k))
            })
            .collect(),
        sigma_up_m: p.iter().map(|x| x.sigma_enu_m[2]).collect(),
        sigma_tilt_rad: p.iter().map(|x| x.sigma_rph_rad[0].hypot(x.sigma_rph_rad[1])).collect(),
    }
}

/// Association gate of a detection pass, m: 10 m (the georef default) plus 3× the largest
/// horizontal 1σ of the trajectory, but below 0.45× the closest spacing of two surveyed points
/// (so a sighting cannot be given to the wrong one) and never below 10 m.
fn retro_gate_m(s: &Solution, survey: &[crate::georef::retro::SurveyPoint]) -> f64 {
    let sigma = s.poses.iter().map(|p| p.sigma_enu_m[0].hypot(p.sigma_enu_m[1])).fold(0.0, f64::max);
    let ecef: Vec<_> = survey.iter().map(|p| p.position.to_ecef()).collect();
    let mut spacing = f64::INFINITY;
    for (i, a) in ecef.iter().enumerate() {
        for b in &ecef[i + 1..] {
            spacing = spacing.min(((a.x_m - b.x_m).powi(2) + (a.y_m - b.y_m).powi(2) + (a.z_m - b.z_m).powi(2)).sqrt());
        }
    }
    (10.0 + 3.0 * sigma).min(0.45 * spacing).max(10.0)
}

/// The sightings as fixes: the survey point by id, the ray of the fractional sample.
pub fn retro_fixes(
    sightings: &[crate::georef::retro::Sighting],
    survey: &[crate::georef::retro::SurveyPoint],
    scanner: &crate::georef::ScannerGeometry,
) -> Vec<RetroFix> {
    sightings
        .iter()
        .filter_map(|s| {
            let sp = survey.iter().find(|p| p.id == s.id)?;
            let ray = scanner.ray_in_body(s.sample);
            Some(RetroFix {
                t: crate::time::UtcNs::from_secs_f64(s.time_s),
                id: s.id,
                survey_lat_rad: sp.position.lat_deg.to_radians(),
                survey_lon_rad: sp.position.lon_deg.to_radians(),
                survey_height_m: sp.position.height_m,
                survey_sigma_horizontal_m: sp.sigma_horizontal_m,
                survey_sigma_vertical_m: sp.sigma_vertical_m,
                ray_flu: [ray.x, ray.y, ray.z],
                scanner_lever_arm_flu_m: [
                    scanner.lever_arm_in_body_m.x,
                    scanner.lever_arm_in_body_m.y,
                    scanner.lever_arm_in_body_m.z,
                ],
                sigma_ground_en_m: [s.sigma_e_m, s.sigma_n_m],
            })
        })
        .collect()
}

/// The retroreflector aiding: `config.retro_passes` times, detect the sightings with the
/// current trajectory (`georef::find_sightings`), then smooth again with them as fixes. Returns
/// the last smoothing, the report section, and a warning when no sighting could be applied.
fn retro_passes(
    options: &ProcessOptions,
    gnss: &GnssSetup,
    ing: &Ingested,
    survey: &[crate::georef::retro::SurveyPoint],
    first: Smoothed,
) -> Result<(Smoothed, Value, Option<String>), SmoothError> {
    let config = &options.config;
    let err = |e: String| SmoothError::Retro(e);
    let tape = crate::tape::Tape::open(&options.tape, &crate::tape::ReadOptions::default())?;
    let terrain =
        crate::georef::terrain::tape_terrain(&tape, options.dem.as_deref()).map_err(|e| err(e.to_string()))?;
    drop(tape);
    let mut sm = first;
    let mut passes = Vec::new();
    let mut used: Vec<RetroFix> = Vec::new();
    for pass in 1..=config.retro_passes.max(1) {
        let table = trajectory_table(&sm.solution);
        let gate_m = retro_gate_m(&sm.solution, survey);
        let opts = crate::georef::SightingOptions { gate_m, has_sigmas: true, ..Default::default() };
        let (sightings, scanner) =
            crate::georef::find_sightings(&options.tape, &table, terrain.as_ref(), survey, &opts)
                .map_err(|e| err(format!("finding the sightings: {e}")))?;
        let fixes = retro_fixes(&sightings, survey, &scanner);
        passes.push(json!({"pass": pass, "association_gate_m": gate_m, "sightings": fixes.len()}));
        if fixes.is_empty() {
            break;
        }
        sm = smooth_epochs_aided(&sm.config.clone(), gnss, &ing.epochs, &ing.fixes, &fixes)?;
        used = fixes;
    }
    let fixes = used;
    let inn = &sm.forward.retro_innovations;
    let applied = inn.iter().filter(|i| i.accepted).count();
    let warning = if fixes.is_empty() {
        Some(format!(
            "retroreflector aiding: no sighting of the {} surveyed retroreflectors on the tape; the trajectory \
             has no retroreflector fix",
            survey.len()
        ))
    } else if applied == 0 {
        Some(format!("retroreflector aiding: all {} sightings were rejected by the χ² gate", fixes.len()))
    } else {
        None
    };
    let list: Vec<Value> = inn
        .iter()
        .map(|i| {
            json!({"id": fixes[i.fix as usize].id, "time_s": i.time_s, "innovation_north_east_m": [i.innovation_m[0], i.innovation_m[1]],
            "sigma_north_east_m": [i.sigma_m[0], i.sigma_m[1]], "nis": i.nis, "accepted": i.accepted})
        })
        .collect();
    let nis_mean = (!inn.is_empty()).then(|| inn.iter().map(|i| i.nis).sum::<f64>() / inn.len() as f64);
    let v = json!({
        "passes": passes,
        "gate_nis": sm.forward.retro_gate,
        "sightings": fixes.len(),
        "applied": applied,
        "rejected": inn.iter().filter(|i| !i.accepted).count(),
        "unusable": sm.forward.retro_unusable,
        "nis_mean": nis_mean,
        "note": "each sighting: the ground point of its ray with the INS pose minus the surveyed point, north and east (docs/smoother.md)",
        "fixes": list,
    });
    Ok((sm, v, warning))
}

/// The solution as a comparison table.
pub fn table_of(s: &Solution) -> Table {
    let p = &s.poses;
    Table {
        cols: vec![
            p.iter().map(|x| x.t.as_secs_f64()).collect(),
            p.iter().map(|x| x.lat_rad.to_degrees()).collect(),
            p.iter().map(|x| x.lon_rad.to_degrees()).collect(),
            p.iter().map(|x| x.height_m).collect(),
            p.iter().map(|x| x.roll_rad.to_degrees()).collect(),
            p.iter().map(|x| x.pitch_rad.to_degrees()).collect(),
            p.iter().map(|x| x.heading_rad.to_degrees()).collect(),
        ],
        velocity: Some([0, 1, 2].map(|k| p.iter().map(|x| x.vel_enu_mps[k]).collect())),
    }
}

fn plots(sm: &Smoothed, t0: f64) -> Vec<Figure> {
    let poses = &sm.solution.poses;
    let ts = |i: usize| poses[i].t.as_secs_f64() - t0;
    let n = poses.len();
    let (m_lat, m_lon) = super::model::wgs84_metres_per_rad(poses[0].lat_rad, poses[0].height_m);
    let pos = ["east", "north", "up"];
    let fsig = |i: usize, k: usize| {
        let f = &sm.estimates[i].filtered_sigma;
        match k {
            0 => f[1] as f64 * m_lon,
            1 => f[0] as f64 * m_lat,
            _ => f[2] as f64,
        }
    };
    let mut s = Vec::new();
    for (k, name) in pos.iter().enumerate() {
        s.push((format!("filtered {name}"), (0..n).map(|i| (ts(i), fsig(i, k))).collect()));
        s.push((format!("smoothed {name}"), (0..n).map(|i| (ts(i), poses[i].sigma_enu_m[k])).collect()));
    }
    let mut a = Vec::new();
    for (k, name) in ["psi east", "psi north", "psi up"].iter().enumerate() {
        a.push((
            format!("filtered {name}"),
            (0..n).map(|i| (ts(i), (sm.estimates[i].filtered_sigma[3 + k] as f64).to_degrees())).collect(),
        ));
    }
    for (k, name) in ["roll", "pitch", "heading"].iter().enumerate() {
        a.push((format!("smoothed {name}"), (0..n).map(|i| (ts(i), poses[i].sigma_rph_rad[k].to_degrees())).collect()));
    }
    let inn = &sm.forward.innovations;
    let mut iv = Vec::new();
    for (k, name) in ["north", "east", "up"].iter().enumerate() {
        iv.push((format!("innovation {name}"), inn.iter().map(|i| (i.time_s - t0, i.innovation_m[k])).collect()));
    }
    iv.push(("+3 sigma (up)".into(), inn.iter().map(|i| (i.time_s - t0, 3.0 * i.sigma_m[2])).collect()));
    iv.push(("-3 sigma (up)".into(), inn.iter().map(|i| (i.time_s - t0, -3.0 * i.sigma_m[2])).collect()));
    let nis = vec![
        ("NIS".to_string(), inn.iter().map(|i| (i.time_s - t0, i.nis.max(1e-6))).collect()),
        ("gate".to_string(), inn.iter().map(|i| (i.time_s - t0, sm.forward.gate)).collect::<Vec<_>>()),
    ];
    let (lat0, lon0) = (poses[0].lat_rad, poses[0].lon_rad);
    let track = vec![(
        "smoothed track".to_string(),
        poses.iter().map(|p| ((p.lon_rad - lon0) * m_lon, (p.lat_rad - lat0) * m_lat)).collect(),
    )];
    vec![
        figure(
            "sigma_position.png",
            "Position 1-sigma: filtered (sawtooth) and smoothed",
            "time since start, s",
            "m",
            s,
            true,
        ),
        figure("sigma_attitude.png", "Attitude 1-sigma", "time since start, s", "deg", a, true),
        figure(
            "innovations.png",
            "GNSS innovations (z - Hx) with the up 3-sigma bound",
            "time since start, s",
            "m",
            iv,
            false,
        ),
        figure(
            "nis.png",
            "Normalized innovation squared and the chi-square gate",
            "time since start, s",
            "NIS",
            nis,
            true,
        ),
        figure("track.png", "Track (east, north from the first epoch)", "east, m", "north, m", track, false),
    ]
}

fn truth_plots(cmp: &super::truth::Comparison, sm: &Smoothed, t0: f64, ne: &[(f64, f64)]) -> Vec<Figure> {
    let poses = &sm.solution.poses;
    let mut p = Vec::new();
    let mut a = Vec::new();
    for (k, name) in super::truth::COMPONENTS.iter().enumerate() {
        let series: Vec<(f64, f64)> = cmp.errors.iter().map(|(t, e)| (t - t0, e[k])).collect();
        if k < 3 {
            p.push((format!("error {name}"), series));
        } else {
            a.push((format!("error {name}"), series));
        }
    }
    let sig = |k: usize, deg: bool| -> Vec<(f64, f64)> {
        cmp.rows
            .iter()
            .map(|&i| {
                let q = &poses[i];
                let s = if deg { q.sigma_rph_rad[k].to_degrees() } else { q.sigma_enu_m[k] };
                (q.t.as_secs_f64() - t0, 3.0 * s)
            })
            .collect()
    };
    p.push(("3 sigma up".into(), sig(2, false)));
    a.push(("3 sigma heading".into(), sig(2, true)));
    vec![
        figure("errors_position.png", "Position error vs truth", "time since start, s", "m", p, false),
        figure("errors_attitude.png", "Attitude error vs truth", "time since start, s", "deg", a, false),
        figure(
            "nees.png",
            "NEES (6 dof) vs truth",
            "time since start, s",
            "NEES",
            vec![("NEES".into(), ne.iter().map(|(t, q)| (t - t0, q.max(1e-6))).collect())],
            true,
        ),
    ]
}
