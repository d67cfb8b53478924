//! The QA report of a processed tape as a typed value ([`ProcessReport`], `report.json`):
//! inputs with content hashes, the configuration the final pass ran with, counts, GNSS gaps,
//! gating rejections, model mismatches, the self-tuning, filter–smoother consistency,
//! normalized innovation statistics, the retroreflector aiding, errors and NEES against truth
//! when given, timings, warnings; and the report's plots ([`plots`], [`truth_plots`]): position
//! and attitude 1σ versus time (filtered — the sawtooth — and smoothed), innovations with their
//! 3σ bounds, NIS, the track, and errors versus truth with the smoothed 3σ.
//!
//! `export::report` writes it (report.json, report.html, the PNGs) — once, with the
//! georeferencing summary beside it when the pipeline ran that stage.
//! Must not: compute estimates (it reads what the passes produced), or write files.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use super::backward::BackwardStats;
use super::forward::{Innovation, Mismatch};
use super::run::Smoothed;
use super::solution::Pose;
use super::truth::Comparison;
use super::tune::Tuning;
use super::SmoothError;
use crate::export::plot::{Figure, LinePlot, Series};

/// `report.json` of `dovetail process`. Written with its keys in alphabetical order (as a JSON
/// object of serde_json), whatever the order of the fields here.
#[derive(Debug, Clone, Serialize)]
pub struct ProcessReport {
    pub inputs: Inputs,
    pub config: ConfigUsed,
    pub counts: Counts,
    pub gaps: Vec<Gap>,
    pub gating: Gating,
    pub model_mismatch: Vec<Mismatch>,
    pub self_tuning: Option<Tuning>,
    pub initial_sigma: InitialSigma,
    /// RMS and maximum of the smoothed solution's 1σ (position and attitude) over its epochs.
    pub smoothed_sigma: SmoothedSigma,
    pub vertical_inputs: Option<VerticalInputs>,
    pub consistency: Consistency,
    pub innovations: InnovationStats,
    pub retro_aiding: Option<RetroAiding>,
    /// `--ins raw`: the passes, the in-flight alignment and the sensor errors estimated.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub raw_imu: Option<super::raw::RawImuReport>,
    /// `--estimate-lever-arm`: the GNSS lever arm the tape or the user gave and the smoothed one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lever_arm: Option<LeverArmEstimate>,
    pub tape_problems: Vec<String>,
    pub tape_data_loss: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub truth: Option<TruthReport>,
    pub warnings: Vec<String>,
    pub data_loss: bool,
    /// Wall-clock seconds of each step; left out of byte-reproducible outputs (pipelines).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub timings_s: Option<Timings>,
    /// The smoothed track, thinned, for the report's map; not in report.json.
    #[serde(skip)]
    pub track: Vec<TrackPoint>,
}

/// The estimated GNSS lever arm (report.json `lever_arm`): body FLU, m.
#[derive(Debug, Clone, Serialize)]
pub struct LeverArmEstimate {
    pub configured_flu_m: [f64; 3],
    pub estimated_flu_m: [f64; 3],
    /// Smoothed 1σ per axis, and the prior's.
    pub sigma_flu_m: [f64; 3],
    pub prior_sigma_m: f64,
    pub note: &'static str,
}

impl LeverArmEstimate {
    /// From the smoothed state `x` and 1σ `sigma` of the first node (the lever arm is constant,
    /// so every node holds the same estimate) at the lever-arm `states`; `None` where the
    /// state is shorter.
    pub fn of(
        configured_flu_m: [f64; 3],
        prior_sigma_m: f64,
        states: [usize; 3],
        x: &[f64],
        sigma: &[f64],
    ) -> Option<Self> {
        (x.len() > states[2] && sigma.len() > states[2]).then(|| LeverArmEstimate {
            configured_flu_m,
            // The states are the configured arm's error: configured minus true.
            estimated_flu_m: [0, 1, 2].map(|k| configured_flu_m[k] - x[states[k]]),
            sigma_flu_m: states.map(|s| sigma[s]),
            prior_sigma_m,
            note: "the antenna from the IMU reference point, body FLU, estimated as three constant states of the \
                   smoother about the configured arm (turns and banks observe it; docs/smoother.md)",
        })
    }
}

/// One point of the smoothed track (geodetic, WGS-84).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPoint {
    pub time_s: f64,
    pub lat_deg: f64,
    pub lon_deg: f64,
}

/// RMS and maximum over the epochs of the smoothed 1σ: horizontal (√(σe² + σn²)), up, each
/// attitude angle (roll, pitch, heading).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct SmoothedSigma {
    pub epochs: usize,
    pub horizontal_rms_m: f64,
    pub horizontal_max_m: f64,
    pub up_rms_m: f64,
    pub up_max_m: f64,
    pub attitude_rms_rph_rad: [f64; 3],
    pub attitude_max_rph_rad: [f64; 3],
}

/// An input file: its path (its name alone in reproducible outputs), size and SHA-256.
#[derive(Debug, Clone, Serialize)]
pub struct InputFile {
    pub path: String,
    pub bytes: u64,
    pub sha256: String,
}

/// The inputs; `survey` and `dem` appear (possibly null) when retroreflector aiding was on.
#[derive(Debug, Clone, Serialize)]
pub struct Inputs {
    pub tape: InputFile,
    pub truth: Option<InputFile>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub survey: Option<Option<InputFile>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dem: Option<Option<InputFile>>,
}

/// The configuration the final pass ran with (after the self-tuning).
#[derive(Debug, Clone, Serialize)]
pub struct ConfigUsed {
    pub states: usize,
    /// The χ² gate's cumulative probability (a fix beyond this quantile of its NIS is rejected).
    pub gate_probability: f64,
    pub gate_nis: f64,
    pub gnss_correlation_time_s: f64,
    pub gnss_white_fraction: f64,
    pub gnss_variance_scale: f64,
    pub gyro_noise_scale: f64,
    pub accel_noise_scale: f64,
    /// Natural frequency rad/s and damping of a modelled baro loop; null when the tape's
    /// vertical-channel corrections were read as inputs instead.
    pub baro_loop_radps_damping: Option<(f64, f64)>,
    pub lever_arm_flu_m: [f64; 3],
    pub sigma_horizontal_m: f64,
    pub sigma_vertical_m: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Counts {
    /// Messages read per stream.
    pub messages: BTreeMap<String, u64>,
    pub epochs: usize,
    pub fixes: usize,
    pub fixes_outside_ins_span: usize,
    pub fixes_applied: usize,
    pub fixes_rejected: usize,
    pub retro_fixes_applied: usize,
    pub nodes: usize,
    pub checkpoints: usize,
}

/// A GNSS gap longer than the threshold, stamps in s.
#[derive(Debug, Clone, Serialize)]
pub struct Gap {
    pub start_s: f64,
    pub end_s: f64,
    pub duration_s: f64,
    pub start_from_first_epoch_s: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Gating {
    pub gate_nis: f64,
    pub rejected: Vec<Rejected>,
}

/// A GNSS fix the χ² gate rejected.
#[derive(Debug, Clone, Serialize)]
pub struct Rejected {
    pub time_s: f64,
    pub nis: f64,
    pub innovation_north_east_up_m: [f64; 3],
    /// The fix's message index on the tape.
    pub tape_index: u64,
}

/// The initial 1σ the filter started from.
#[derive(Debug, Clone, Serialize)]
pub struct InitialSigma {
    pub north_m: f64,
    pub east_m: f64,
    pub up_m: f64,
    pub velocity_north_mps: f64,
    pub velocity_east_mps: f64,
    pub velocity_up_mps: f64,
    pub tilt_east_rad: f64,
    pub tilt_north_rad: f64,
    pub azimuth_rad: f64,
    pub note: &'static str,
}

/// The INS's vertical-channel corrections read from the tape (`smooth::inputs`).
#[derive(Debug, Clone, Serialize)]
pub struct VerticalInputs {
    pub max_abs_height_m: f64,
    pub max_abs_vertical_velocity_mps: f64,
    pub vertical_velocity_trend_mps2: f64,
    pub note: &'static str,
}

#[derive(Debug, Clone, Serialize)]
pub struct Consistency {
    pub nodes_checked: usize,
    pub smoothed_variance_above_filtered_nodes: usize,
    pub worst_smoothed_over_filtered_variance: f64,
    pub forward_smoother_separation_over_3sigma_nodes: usize,
    pub max_forward_smoother_separation_sigma: f64,
    pub note: &'static str,
}

/// Summary statistics of the accepted GNSS innovations.
#[derive(Debug, Clone, Serialize)]
pub struct InnovationStats {
    pub accepted: usize,
    pub mean_nis_per_dof: f64,
    pub nis_band_95: [f64; 2],
    pub fraction_nis_in_band: f64,
    pub normalized_rms_north_east_up: Vec<f64>,
}

/// The retroreflector aiding (`--aid retro`).
#[derive(Debug, Clone, Serialize)]
pub struct RetroAiding {
    pub passes: Vec<RetroPass>,
    pub gate_nis: f64,
    pub sightings: usize,
    pub applied: usize,
    pub rejected: usize,
    pub unusable: usize,
    pub nis_mean: Option<f64>,
    pub note: &'static str,
    pub fixes: Vec<RetroSighting>,
}

/// One detection pass of the retroreflector aiding.
#[derive(Debug, Clone, Serialize)]
pub struct RetroPass {
    pub pass: usize,
    pub association_gate_m: f64,
    pub sightings: usize,
}

/// One sighting applied (or rejected) as a fix.
#[derive(Debug, Clone, Serialize)]
pub struct RetroSighting {
    pub id: i64,
    pub time_s: f64,
    pub innovation_north_east_m: [f64; 2],
    pub sigma_north_east_m: [f64; 2],
    pub nis: f64,
    pub accepted: bool,
}

/// The comparison against a truth table (`--truth`).
#[derive(Debug, Clone, Serialize)]
pub struct TruthReport {
    pub comparison: Comparison,
    pub components: [&'static str; 6],
    /// Position and attitude (6 dof).
    pub nees: Nees,
    /// Position alone (3 dof): what issue 14 holds to its band.
    pub position_nees: Nees,
    /// Attitude alone (3 dof: roll, pitch, heading errors as a rotation vector).
    pub attitude_nees: Nees,
}

/// Position and attitude NEES against truth.
#[derive(Debug, Clone, Serialize)]
pub struct Nees {
    pub dof: u32,
    pub band_95: [f64; 2],
    pub fraction_in_band: f64,
    pub mean: f64,
    pub epochs: usize,
}

impl Nees {
    /// The statistics of `values`, χ² samples of `dof` degrees of freedom for a consistent
    /// estimator: the share inside the two-sided 95 % band, the mean.
    pub(crate) fn of(dof: u32, values: impl Iterator<Item = f64>) -> Nees {
        let (lo, hi) = (super::chi2_quantile(dof as usize, 0.025), super::chi2_quantile(dof as usize, 0.975));
        let (mut inside, mut sum, mut epochs) = (0usize, 0.0, 0usize);
        for q in values {
            inside += usize::from(q >= lo && q <= hi);
            sum += q;
            epochs += 1;
        }
        let n = epochs.max(1) as f64;
        Nees { dof, band_95: [lo, hi], fraction_in_band: inside as f64 / n, mean: sum / n, epochs }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct Timings {
    pub read: f64,
    pub filter_and_smoother: f64,
    pub total: f64,
}

impl From<&BackwardStats> for Consistency {
    fn from(s: &BackwardStats) -> Self {
        Consistency {
            nodes_checked: s.nodes,
            smoothed_variance_above_filtered_nodes: s.consistency_violations,
            worst_smoothed_over_filtered_variance: s.worst_variance_ratio,
            forward_smoother_separation_over_3sigma_nodes: s.separation_exceed,
            max_forward_smoother_separation_sigma: s.max_separation_sigma,
            note:
                "separation: |x_filtered - x_smoothed| against sqrt(P_filtered - P_smoothed), position and psi states",
        }
    }
}

impl SmoothedSigma {
    /// The figures of the solution's poses (`sigma_enu_m`, `sigma_rph_rad`); non-finite σ are
    /// left out, as are all of an empty solution's (then every figure is NaN, `null` in JSON).
    pub fn of(poses: &[Pose]) -> Self {
        let mut acc = [(0.0f64, f64::NEG_INFINITY, 0usize); 5];
        for p in poses {
            let [e, n, u] = p.sigma_enu_m;
            let values = [e.hypot(n), u, p.sigma_rph_rad[0], p.sigma_rph_rad[1], p.sigma_rph_rad[2]];
            for (a, v) in acc.iter_mut().zip(values) {
                if v.is_finite() {
                    *a = (a.0 + v * v, a.1.max(v), a.2 + 1);
                }
            }
        }
        let rms = |k: usize| if acc[k].2 == 0 { f64::NAN } else { (acc[k].0 / acc[k].2 as f64).sqrt() };
        let max = |k: usize| if acc[k].2 == 0 { f64::NAN } else { acc[k].1 };
        SmoothedSigma {
            epochs: poses.len(),
            horizontal_rms_m: rms(0),
            horizontal_max_m: max(0),
            up_rms_m: rms(1),
            up_max_m: max(1),
            attitude_rms_rph_rad: [rms(2), rms(3), rms(4)],
            attitude_max_rph_rad: [max(2), max(3), max(4)],
        }
    }
}

/// At most `max` points of the smoothed track (every k-th, and the last).
pub fn track(poses: &[Pose], max: usize) -> Vec<TrackPoint> {
    let point = |p: &Pose| TrackPoint {
        time_s: p.t.as_secs_f64(),
        lat_deg: p.lat_rad.to_degrees(),
        lon_deg: p.lon_rad.to_degrees(),
    };
    let k = poses.len().div_ceil(max.max(1)).max(1);
    let mut out: Vec<TrackPoint> = poses.iter().step_by(k).map(point).collect();
    if let Some(last) = poses.last() {
        if !(poses.len() - 1).is_multiple_of(k) {
            out.push(point(last));
        }
    }
    out
}

/// SHA-256 of a file, hex (`crate::hash`), the error naming the file.
pub fn sha256_file(path: &Path) -> Result<String, SmoothError> {
    crate::hash::file_sha256(path).map_err(|e| SmoothError::Read { path: path.to_path_buf(), detail: e.to_string() })
}

/// At most `max` points of a series (every k-th).
pub fn thin(points: Vec<(f64, f64)>, max: usize) -> Vec<(f64, f64)> {
    if points.len() <= max {
        return points;
    }
    let k = points.len().div_ceil(max);
    points.into_iter().step_by(k).collect()
}

/// A plot with the given series.
pub fn figure(
    file: &'static str,
    title: &str,
    x: &str,
    y: &str,
    series: Vec<(String, Vec<(f64, f64)>)>,
    log_y: bool,
) -> Figure {
    Figure {
        file,
        caption: title.to_string(),
        plot: LinePlot {
            title: title.to_string(),
            x_label: x.to_string(),
            y_label: y.to_string(),
            series: series.into_iter().map(|(label, p)| Series { label, points: thin(p, 4000) }).collect(),
            log_y,
        },
    }
}

/// Summary statistics of normalized innovations: NIS mean / dof, fraction inside the 95% band
/// of χ²(3), and RMS of each component over its predicted σ (1 when consistent).
pub fn innovation_stats(inn: &[Innovation]) -> InnovationStats {
    let used: Vec<_> = inn.iter().filter(|i| i.accepted).collect();
    let n = used.len().max(1) as f64;
    let (lo, hi) = (super::chi2_quantile(3, 0.025), super::chi2_quantile(3, 0.975));
    let mean_nis = used.iter().map(|i| i.nis).sum::<f64>() / n;
    let inside = used.iter().filter(|i| i.nis >= lo && i.nis <= hi).count() as f64 / n;
    let norm_rms: Vec<f64> = (0..3)
        .map(|k| (used.iter().map(|i| (i.innovation_m[k] / i.sigma_m[k]).powi(2)).sum::<f64>() / n).sqrt())
        .collect();
    InnovationStats {
        accepted: used.len(),
        mean_nis_per_dof: mean_nis / 3.0,
        nis_band_95: [lo, hi],
        fraction_nis_in_band: inside,
        normalized_rms_north_east_up: norm_rms,
    }
}

/// The report's plots of a smoothing; times from `t0` (s).
pub fn plots(sm: &Smoothed, t0: f64) -> Vec<Figure> {
    let poses = &sm.solution.poses;
    let ts = |i: usize| poses[i].t.as_secs_f64() - t0;
    let n = poses.len();
    let (m_lat, m_lon) = crate::geo::metres_per_rad(poses[0].lat_rad, poses[0].height_m);
    let fsig = |i: usize, k: usize| {
        let f = &sm.estimates[i].filtered_sigma;
        match k {
            0 => f[1] as f64 * m_lon,
            1 => f[0] as f64 * m_lat,
            _ => f[2] as f64,
        }
    };
    let mut s = Vec::new();
    for (k, name) in ["east", "north", "up"].iter().enumerate() {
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
    let time = "time since start, s";
    vec![
        figure("sigma_position.png", "Position 1-sigma: filtered (sawtooth) and smoothed", time, "m", s, true),
        figure("sigma_attitude.png", "Attitude 1-sigma", time, "deg", a, true),
        figure("innovations.png", "GNSS innovations (z - Hx) with the up 3-sigma bound", time, "m", iv, false),
        figure("nis.png", "Normalized innovation squared and the chi-square gate", time, "NIS", nis, true),
        figure("track.png", "Track (east, north from the first epoch)", "east, m", "north, m", track, false),
    ]
}

/// The plots against truth: errors with the smoothed 3σ, and the NEES.
pub fn truth_plots(cmp: &Comparison, sm: &Smoothed, t0: f64, ne: &[(f64, f64)]) -> Vec<Figure> {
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
    let time = "time since start, s";
    let nees = vec![("NEES".into(), ne.iter().map(|(t, q)| (t - t0, q.max(1e-6))).collect())];
    vec![
        figure("errors_position.png", "Position error vs truth", time, "m", p, false),
        figure("errors_attitude.png", "Attitude error vs truth", time, "deg", a, false),
        figure("nees.png", "NEES (6 dof) vs truth", time, "NEES", nees, true),
    ]
}
