//! One tape through the trajectory stage: ingest, forward filter, RTS smoother, corrected
//! trajectory, outputs and report ([`process`]); and the in-memory core the benchmark and the
//! tests call without a tape ([`smooth_epochs`]).
//!
//! Data loss (exit code 3 in the CLI) is: no GNSS fix at all, a GNSS gap longer than the
//! threshold bridged, fixes rejected by the gate, or messages the tape reader lost.
//! Must not: print; the CLI decides what the user sees.

use std::path::{Path, PathBuf};
use std::time::Instant;

use super::aid::RetroFix;
use super::backward::{self, BackwardStats, EpochEstimate};
use super::forward::{self, ForwardRun};
use super::ingest::{GnssFix, GnssSetup, Ingested, InsEpoch};
use super::model::System;
use super::report::{
    innovation_stats, plots, sha256_file, track, truth_plots, ConfigUsed, Consistency, Counts, Gap, Gating,
    InitialSigma, InputFile, Inputs, Nees, ProcessReport, Rejected, SmoothedSigma, Timings, TruthReport,
    VerticalInputs,
};
use super::solution::{correct, Solution};
use super::truth::{compare, nees, Table};
use super::{output, ProcessConfig, SmoothError};
use crate::export::plot::Figure;

/// Points of the smoothed track kept for the report's map (a 1 px step on a 1000 px map).
const TRACK_POINTS: usize = 1000;

/// What `dovetail process` was asked to do.
#[derive(Debug, Clone)]
pub struct ProcessOptions {
    pub tape: PathBuf,
    pub out: PathBuf,
    pub truth: Option<PathBuf>,
    /// Which trajectory files to write beside trajectory.parquet.
    pub outputs: TrajectoryOutputs,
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
    /// The tape's topic names (the contract's unless a pipeline renames them).
    pub topics: crate::tape::TopicNames,
}

/// The trajectory files written beside `trajectory.parquet` (which is always written).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrajectoryOutputs {
    /// `trajectory.csv`, the same table as text.
    pub csv: bool,
    /// `trajectory.sbet`, `trajectory.smrmsg` and `trajectory.sbet.json`.
    pub sbet: bool,
}

impl Default for TrajectoryOutputs {
    fn default() -> Self {
        TrajectoryOutputs { csv: false, sbet: true }
    }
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

/// The outcome of [`process`]: the report and its figures (written by `export::report`, once,
/// by the caller: alone for `dovetail process`, with the georeferencing in a pipeline).
#[derive(Debug, Clone)]
pub struct Outcome {
    pub report: ProcessReport,
    pub figures: Vec<Figure>,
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

/// The survey of the retroreflector aiding, when it is on.
fn survey(options: &ProcessOptions) -> Result<Option<Vec<crate::georef::retro::SurveyPoint>>, SmoothError> {
    match (&options.survey, options.config.use_retro) {
        (Some(p), true) => {
            Ok(Some(crate::georef::retro::read_survey(p).map_err(|e| SmoothError::Retro(format!("the survey: {e}")))?))
        }
        (None, true) => Err(SmoothError::Retro(
            "needs the retroreflector survey: give `--survey retro.csv` (the survey CSV of the tape \
             contract, as `dovetail georef --survey` takes; pipelines: `[inputs] survey`)"
                .into(),
        )),
        _ => Ok(None),
    }
}

/// The trajectory files the options select: trajectory.parquet always, CSV and SBET/smrmsg.
fn write_trajectory(options: &ProcessOptions, poses: &[super::Pose]) -> Result<(), SmoothError> {
    std::fs::create_dir_all(&options.out)
        .map_err(|e| SmoothError::Write { path: options.out.clone(), detail: e.to_string() })?;
    output::write_parquet(&options.out.join("trajectory.parquet"), poses)?;
    if options.outputs.csv {
        output::write_csv(&options.out.join("trajectory.csv"), poses)?;
    }
    if options.outputs.sbet {
        output::write_sbet(&options.out, poses)?;
    }
    Ok(())
}

/// Processes one tape: the trajectory files into `options.out`, and the report with its
/// figures returned (not written: see [`Outcome`]).
pub fn process(options: &ProcessOptions) -> Result<Outcome, SmoothError> {
    let start = Instant::now();
    let config = &options.config;
    let mut warnings = Vec::new();
    let survey = survey(options)?;
    let raw = config.ins == super::InsSource::Raw;
    let raw_topic = raw && config.raw_imu == super::raw::RawImu::Auto;
    let mut ing = Ingested::read_for(&options.tape, &options.topics, raw, raw_topic)?;
    if !config.use_gnss && !ing.fixes.is_empty() {
        warnings.push(format!("GNSS aiding is off: {} fixes on the tape are not used", ing.fixes.len()));
        ing.fixes.clear();
    }
    let t_read = start.elapsed().as_secs_f64();
    let gnss = receiver(options, &ing, &mut warnings)?;
    if ing.fixes.is_empty() && config.use_gnss {
        warnings.push("the tape holds no GNSS fix: the trajectory is the unaided INS, sigmas grow with time".into());
    }
    let mut raw_imu = None;
    let mut sm = match config.ins {
        super::InsSource::Solution => smooth_epochs(config, &gnss, &ing.epochs, &ing.fixes)?,
        super::InsSource::Raw => {
            let recorded = std::mem::take(&mut ing.epochs);
            let raw_topic = ing.raw_topic.take();
            let (sm, mechanized, section) =
                super::raw::smooth_raw(config, &gnss, recorded, raw_topic, &ing.fixes, &options.tape)?;
            ing.epochs = mechanized;
            raw_imu = Some(section);
            sm
        }
    };
    let mut retro = None;
    if let Some(survey) = &survey {
        let (next, section, warn) = super::sightings::retro_passes(options, &gnss, &ing, survey, sm)?;
        sm = next;
        warnings.extend(warn.clone());
        retro = Some((section, warn.is_some()));
    }
    let t_smooth = start.elapsed().as_secs_f64() - t_read;
    write_trajectory(options, &sm.solution.poses)?;
    let gap_list = gaps(&ing.epochs, &ing.fixes, config.gap_threshold_s);
    let rejected = rejected(&sm, &ing);
    warnings.extend(warnings_of(&sm, &ing, &gap_list, rejected.len(), config.gap_threshold_s));
    let t0 = ing.epochs[0].t.as_secs_f64();
    let mut figures = plots(&sm, t0);
    let truth = match &options.truth {
        Some(path) => {
            let (section, more) = against_truth(path, &sm, t0)?;
            figures.extend(more);
            Some(section)
        }
        None => None,
    };
    let lever_arm = config.lever_arm_sigma_m.and_then(|prior| {
        let (x, sigma) = sm.stats.first_node.as_ref()?;
        let states = super::model::Layout::of(&sm.config).lever_arm?;
        super::report::LeverArmEstimate::of(gnss.lever_arm_flu_m, prior, states, x, sigma)
    });
    if let Some(w) = lever_arm.as_ref().and_then(lever_arm_warning) {
        warnings.push(w);
    }
    let retro_lost = retro.as_ref().is_some_and(|r| r.1);
    let data_loss = retro_lost
        || (ing.fixes.is_empty() && config.use_gnss)
        || !rejected.is_empty()
        || gap_list.iter().any(|_| !ing.fixes.is_empty())
        || ing.data_loss;
    let report = ProcessReport {
        inputs: inputs(options)?,
        config: config_used(config, &sm, &gnss),
        counts: counts(&sm, &ing, rejected.len()),
        gaps: gap_list
            .iter()
            .map(|g| Gap { start_s: g.0, end_s: g.1, duration_s: g.1 - g.0, start_from_first_epoch_s: g.0 - t0 })
            .collect(),
        gating: Gating { gate_nis: sm.forward.gate, rejected },
        model_mismatch: sm.forward.mismatches.clone(),
        self_tuning: sm.tuning.clone(),
        initial_sigma: initial_sigma(&sm.forward.initial_sigma, &ing.epochs[0]),
        smoothed_sigma: SmoothedSigma::of(&sm.solution.poses),
        vertical_inputs: sm.forward.vertical_inputs.map(|(h, v, trend)| VerticalInputs {
            max_abs_height_m: h,
            max_abs_vertical_velocity_mps: v,
            vertical_velocity_trend_mps2: trend,
            note: "the INS's own vertical-channel corrections (baro loop), read from the tape: height change minus the integral of vertical velocity, vertical-velocity change minus the integral of the inertial vertical acceleration (docs/smoother.md)",
        }),
        consistency: Consistency::from(&sm.stats),
        innovations: innovation_stats(&sm.forward.innovations),
        retro_aiding: retro.map(|r| r.0),
        raw_imu,
        lever_arm,
        tape_problems: ing.problems.clone(),
        tape_data_loss: ing.data_loss,
        truth,
        warnings: warnings.clone(),
        data_loss,
        timings_s: (!options.reproducible).then(|| Timings {
            read: t_read,
            filter_and_smoother: t_smooth,
            total: start.elapsed().as_secs_f64(),
        }),
        track: track(&sm.solution.poses, TRACK_POINTS),
    };
    Ok(Outcome { report, figures, warnings, data_loss })
}

/// A warning when the estimated lever arm is off the configured one by more than 3σ and 2 cm
/// on some axis: either the configured arm is wrong (then the estimate is the one to keep) or
/// the tape holds an error the states do not model (along x, a time offset between the GNSS
/// and the INS looks the same).
fn lever_arm_warning(la: &super::report::LeverArmEstimate) -> Option<String> {
    let d: [f64; 3] = [0, 1, 2].map(|k| la.estimated_flu_m[k] - la.configured_flu_m[k]);
    let off = (0..3).any(|k| d[k].abs() > (3.0 * la.sigma_flu_m[k]).max(0.02));
    off.then(|| {
        format!(
            "the estimated GNSS lever arm is {:.3}, {:.3}, {:.3} m from the configured one (x, y, z body FLU; 1σ \
             {:.3}, {:.3}, {:.3} m): check the antenna survey or the tape's dovetail.gnss lever arm — or, along x, \
             a time offset between the GNSS and the INS (report: lever_arm)",
            d[0], d[1], d[2], la.sigma_flu_m[0], la.sigma_flu_m[1], la.sigma_flu_m[2]
        )
    })
}

/// The GNSS fixes the gate rejected.
fn rejected(sm: &Smoothed, ing: &Ingested) -> Vec<Rejected> {
    sm.forward
        .innovations
        .iter()
        .filter(|i| !i.accepted)
        .map(|i| Rejected {
            time_s: i.time_s,
            nis: i.nis,
            innovation_north_east_up_m: i.innovation_m,
            tape_index: ing.fixes[i.fix as usize].index,
        })
        .collect()
}

/// The warnings of a smoothing: rejections, model mismatches, gaps bridged.
fn warnings_of(
    sm: &Smoothed,
    ing: &Ingested,
    gap_list: &[(f64, f64)],
    rejected: usize,
    threshold_s: f64,
) -> Vec<String> {
    let mut warnings = Vec::new();
    if rejected > 0 {
        warnings.push(format!("{rejected} GNSS fixes rejected by the χ² gate"));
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
        warnings.push(format!("{} GNSS gaps longer than {} s bridged by the INS", long.len(), threshold_s));
    }
    warnings
}

/// The configuration the final pass ran with.
fn config_used(config: &ProcessConfig, sm: &Smoothed, gnss: &GnssSetup) -> ConfigUsed {
    ConfigUsed {
        states: super::model::Layout::of(&sm.config).n,
        gate_probability: 1.0 - config.gate_tail_probability,
        gate_nis: sm.forward.gate,
        gnss_correlation_time_s: sm.config.gnss_correlation_time_s,
        gnss_white_fraction: sm.config.gnss_white_fraction,
        gnss_variance_scale: sm.config.gnss_variance_scale,
        gyro_noise_scale: sm.config.gyro_noise_scale,
        accel_noise_scale: sm.config.accel_noise_scale,
        baro_loop_radps_damping: if sm.forward.vertical_inputs.is_some() { None } else { config.baro_loop },
        lever_arm_flu_m: gnss.lever_arm_flu_m,
        sigma_horizontal_m: gnss.sigma_horizontal_m,
        sigma_vertical_m: gnss.sigma_vertical_m,
    }
}

fn counts(sm: &Smoothed, ing: &Ingested, rejected: usize) -> Counts {
    Counts {
        messages: ing.counts.clone(),
        epochs: ing.epochs.len(),
        fixes: ing.fixes.len(),
        fixes_outside_ins_span: sm.forward.fixes_outside,
        fixes_applied: sm.forward.innovations.iter().filter(|i| i.accepted).count(),
        fixes_rejected: rejected,
        retro_fixes_applied: sm.forward.retro_innovations.iter().filter(|i| i.accepted).count(),
        nodes: sm.forward.nodes.len(),
        checkpoints: sm.forward.checkpoints.len(),
    }
}

/// The comparison against the truth table at `path`, and its plots.
fn against_truth(path: &Path, sm: &Smoothed, t0: f64) -> Result<(TruthReport, Vec<Figure>), SmoothError> {
    let truth = super::truth::read(path)?;
    let traj = table_of(&sm.solution);
    let cmp = compare(&traj, &truth);
    let each = nees(&traj, &truth, &cmp, &sm.estimates);
    let ne: Vec<(f64, f64)> = each.iter().map(|e| (e.time_s, e.both)).collect();
    let figures = truth_plots(&cmp, sm, t0, &ne);
    Ok((
        TruthReport {
            comparison: cmp,
            components: super::truth::COMPONENTS,
            nees: Nees::of(6, each.iter().map(|e| e.both)),
            position_nees: Nees::of(3, each.iter().map(|e| e.position)),
            attitude_nees: Nees::of(3, each.iter().map(|e| e.attitude)),
        },
        figures,
    ))
}

/// The initial 1σ the filter started from, in the report's units.
fn initial_sigma(sigma: &[f64], first: &InsEpoch) -> InitialSigma {
    use crate::ins::state::*;
    let (m_lat, m_lon) = crate::geo::metres_per_rad(first.lat_rad, first.height_m);
    InitialSigma {
        north_m: sigma[LAT] * m_lat,
        east_m: sigma[LON] * m_lon,
        up_m: sigma[HEIGHT],
        velocity_north_mps: sigma[VN],
        velocity_east_mps: sigma[VE],
        velocity_up_mps: sigma[VU],
        tilt_east_rad: sigma[PSI_E],
        tilt_north_rad: sigma[PSI_N],
        azimuth_rad: sigma[PSI_A],
        note: "configured figures, widened to what the first GNSS fixes say of the INS (initial_from_data)",
    }
}

fn inputs(options: &ProcessOptions) -> Result<Inputs, SmoothError> {
    let one = |p: &Path| -> Result<InputFile, SmoothError> {
        let bytes = std::fs::metadata(p).map(|m| m.len()).unwrap_or(0);
        let path = match (options.reproducible, p.file_name()) {
            (true, Some(name)) => name.to_string_lossy().into_owned(),
            _ => p.display().to_string(),
        };
        Ok(InputFile { path, bytes, sha256: sha256_file(p)? })
    };
    let retro = options.config.use_retro;
    Ok(Inputs {
        tape: one(&options.tape)?,
        truth: options.truth.as_deref().map(one).transpose()?,
        survey: if retro { Some(options.survey.as_deref().map(one).transpose()?) } else { None },
        dem: if retro { Some(options.dem.as_deref().map(one).transpose()?) } else { None },
    })
}

/// The solution as a comparison table.
pub fn table_of(s: &Solution) -> Table {
    Table { rows: s.poses.iter().map(super::output::row).collect(), has_velocity: true }
}
