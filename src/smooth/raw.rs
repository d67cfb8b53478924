//! `--ins raw`: the tape's raw IMU (`/ins/imu` rates and specific forces) mechanized here
//! (`ins::strapdown`) instead of the INS's recorded solution, and the sensor errors estimated.
//!
//! When the tape also carries the higher-rate raw IMU of the contract extension
//! (`/ins/imu_raw`, 100–2000 Hz, docs/tape-format.md) covering the INS epochs, that is what is
//! mechanized, at its own rate (the coning and sculling of a 50 Hz record miss what the body
//! does within 20 ms); the smoother's epochs stay the `/ins/imu` stamps — the mechanized state
//! at each (`strapdown::mechanize_at`), the IMU values the raw means over its output interval
//! (`strapdown::interval_means`) — so the smoother's memory and cost do not grow with the raw
//! rate. The sensor corrections between passes apply to the raw samples.
//!
//! Each pass mechanizes the IMU — corrected by what the passes before estimated — from a start
//! state, with the vertical channel damped against the GNSS height, and smooths that solution
//! with the same error-state filter and RTS smoother as the recorded solution (25 states:
//! position, velocity and attitude errors, body-fixed gyro drifts and accelerometer biases,
//! the three accelerometer scale factors and two misalignments, the z gyro's scale factor, the
//! GNSS Gauss–Markov error), with its gating, mismatch handling and self-tuning. The smoothed
//! errors of the first node then correct the start (position, velocity, attitude: the
//! in-flight alignment) and the sensor corrections, and the next pass mechanizes again. The
//! recorded INS solution seeds the first pass only (its first epoch: position, velocity,
//! attitude), as a real alignment would be seeded by the INS's own; a heading several degrees
//! off is found from the GNSS in the first pass (the initial azimuth uncertainty is widened to
//! what the first fixes imply) and removed from the start of the next. Iterating keeps every
//! pass's errors small, where the linear error model holds (an open-loop smoother over one
//! mechanization of a tactical IMU would linearize about kilometres of error).
//!
//! The noise figures are tuned in the last pass only (the earlier ones carry the alignment
//! error, which the tuner would take for noise). Must not: read the recorded solution past its
//! first epoch, or the truth.

use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use serde::Serialize;

use crate::geo::frames::quat_from_xyzw;
use crate::ins::state::*;
use crate::ins::strapdown::{self, HeightReference, ImuSample, NavState, SensorCorrections, VerticalLoop};

use super::ingest::{nominal_period_s, GnssFix, GnssSetup, InsEpoch, RawTopic};
use super::model::{Layout, MA_XZ, MA_YZ, SF_X, SF_Y, SF_Z, SG_Z};
use super::run::{smooth_epochs, Smoothed};
use super::{ProcessConfig, SmoothError};

/// Mechanize-and-smooth passes (the first from the recorded seed).
pub const PASSES: usize = 3;

/// Time constant of the vertical loop against the GNSS height: poles at −1/50 s.
const VERTICAL_LOOP_RADPS: f64 = 0.02;

/// Propagation interval of the passes before the last, s.
const INTERMEDIATE_PROPAGATION_S: f64 = 1.0;

/// 1σ of the tilt and heading of a start from the GNSS alone, rad (11°).
const GNSS_ALIGNMENT_SIGMA_RAD: f64 = 0.2;
/// The azimuth 1σ floor of a pass that starts from the start a pass before it corrected: the
/// LASERNAV II alignment's 0.3 mrad (the first pass starts from the configured, wide figure).
const CORRECTED_AZIMUTH_FLOOR_RAD: f64 = 0.3e-3;

/// The loop opens where the GNSS height reference has a gap longer than this, s.
const REFERENCE_GAP_S: f64 = 5.0;

/// One estimated sensor error with its smoothed 1σ.
#[derive(Debug, Clone, Serialize)]
pub struct SensorEstimate {
    pub name: &'static str,
    pub unit: &'static str,
    pub value: f64,
    pub sigma: f64,
}

/// Which IMU record `--ins raw` mechanizes (`--imu`, pipelines `[processing] imu`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RawImu {
    /// The raw topic (`/ins/imu_raw`) when the tape has messages on it, else `/ins/imu`.
    #[default]
    Auto,
    /// The `/ins/imu` means alone (the raw topic, if any, is not read).
    InsImu,
}

/// What the raw-IMU processing did (report.json `raw_imu`).
#[derive(Debug, Clone, Serialize)]
pub struct RawImuReport {
    /// The topic whose samples were mechanized (`/ins/imu`, or the raw topic), their nominal
    /// rate (Hz, the median step of the first 200) and how many there were.
    pub imu_topic: String,
    pub imu_rate_hz: f64,
    pub imu_samples: usize,
    /// The nominal rate of the smoother's epochs (the `/ins/imu` stamps), Hz.
    pub epoch_rate_hz: f64,
    pub passes: usize,
    pub alignment_seed: Alignment,
    /// The sensor errors (measured minus true) removed from the IMU, summed over the passes,
    /// with the last pass's 1σ.
    pub sensors: Vec<SensorEstimate>,
    /// Start-state corrections of each pass (the in-flight alignment): horizontal m, up m,
    /// velocity m/s, tilt and azimuth rad.
    pub alignment: Vec<AlignmentStep>,
    pub note: &'static str,
}

/// One pass's correction of the start state.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct AlignmentStep {
    pub horizontal_m: f64,
    pub up_m: f64,
    pub velocity_mps: f64,
    pub tilt_rad: f64,
    pub azimuth_rad: f64,
}

/// The body-fixed instrument states of the smoother, per body axis x, y, z: gyro drifts,
/// accelerometer biases, accelerometer scale factors.
const GYRO_BIAS_STATES: [usize; 3] = [DRIFT_E, DRIFT_N, DRIFT_A];
const ACCEL_BIAS_STATES: [usize; 3] = [ACC_E, ACC_N, ACC_U];
const ACCEL_SCALE_STATES: [usize; 3] = [SF_X, SF_Y, SF_Z];

/// The epochs' IMU values as recorded.
fn samples(epochs: &[InsEpoch]) -> Vec<ImuSample> {
    epochs
        .iter()
        .map(|e| ImuSample { t: e.t, gyro_flu_radps: e.gyro_flu_radps, accel_flu_mps2: e.accel_flu_mps2 })
        .collect()
}

/// The GNSS height of the IMU point at each fix (the antenna's height less the lever arm's up
/// component at the recorded attitude), a median of five so that an outlier does not kick the
/// loop.
fn height_reference(epochs: &[InsEpoch], fixes: &[GnssFix], gnss: &GnssSetup) -> HeightReference {
    let arm = Vector3::from(gnss.lever_arm_flu_m);
    let raw: Vec<(crate::time::UtcNs, f64)> = fixes
        .iter()
        .map(|f| {
            let i = epochs.partition_point(|e| e.t < f.t).min(epochs.len() - 1);
            // A tape without the INS's attitude: the lever arm's body z as the up component.
            let up = (quat_from_xyzw(epochs[i].q_enu_from_flu) * arm).z;
            (f.t, f.height_m - if up.is_finite() { up } else { arm.z })
        })
        .collect();
    let points = (0..raw.len())
        .map(|i| {
            let (a, b) = (i.saturating_sub(2), (i + 3).min(raw.len()));
            let mut h: Vec<f64> = raw[a..b].iter().map(|p| p.1).collect();
            h.sort_by(f64::total_cmp);
            (raw[i].0, h[h.len() / 2])
        })
        .collect();
    HeightReference { points, max_gap_s: REFERENCE_GAP_S }
}

/// One pass's smoothing of the mechanized `epochs`. A pass before the last only has to find
/// the start's and the sensors' errors: above 50 Hz it smooths every k-th epoch (the nodes are
/// as far apart either way); the last tunes on those (the tuning's nodes are at the fixes; the
/// IMU rate adds nothing to it), then smooths every epoch.
fn smooth_pass(
    mut c: ProcessConfig,
    gnss: &GnssSetup,
    epochs: &[InsEpoch],
    fixes: &[GnssFix],
    last: bool,
) -> Result<Smoothed, SmoothError> {
    let k = decimation(epochs);
    if k == 1 {
        return smooth_epochs(&c, gnss, epochs, fixes);
    }
    let thinned: Vec<InsEpoch> = epochs.iter().step_by(k).copied().collect();
    if !last {
        return smooth_epochs(&c, gnss, &thinned, fixes);
    }
    let tuning = if c.self_tune && !fixes.is_empty() {
        let (tuned, tuning) = super::tune::tune(&c, gnss, &thinned, fixes)?;
        c = tuned;
        Some(tuning)
    } else {
        None
    };
    c.self_tune = false;
    drop(thinned);
    let mut sm = smooth_epochs(&c, gnss, epochs, fixes)?;
    sm.tuning = tuning;
    Ok(sm)
}

/// Every how many epochs a pass before the last smooths: the IMU rate over 50 Hz, rounded.
fn decimation(epochs: &[InsEpoch]) -> usize {
    let span = epochs[epochs.len() - 1].t.seconds_since(epochs[0].t);
    let rate_hz = (epochs.len() - 1) as f64 / span.max(1e-9);
    ((rate_hz / 50.0).round() as usize).max(1)
}

/// The mechanized solution as the smoother's epochs (the corrected IMU alongside).
fn as_epochs(states: &[NavState], imu: &[ImuSample]) -> Vec<InsEpoch> {
    states
        .iter()
        .zip(imu)
        .map(|(s, m)| {
            let q = s.enu_from_flu.into_inner();
            InsEpoch {
                t: s.t,
                lat_rad: s.lat_rad,
                lon_rad: s.lon_rad,
                height_m: s.height_m,
                v_enu_mps: [s.vel_enu_mps.x, s.vel_enu_mps.y, s.vel_enu_mps.z],
                q_enu_from_flu: [q.i, q.j, q.k, q.w],
                gyro_flu_radps: m.gyro_flu_radps,
                accel_flu_mps2: m.accel_flu_mps2,
            }
        })
        .collect()
}

/// Applies the smoothed first-node errors `x` (computed minus true) to the start and the
/// sensor corrections; returns the size of the start's correction.
fn correct(start: &mut NavState, sensors: &mut SensorCorrections, x: &[f64], layout: &Layout) -> AlignmentStep {
    let (m_lat, m_lon) = crate::geo::metres_per_rad(start.lat_rad, start.height_m);
    start.lat_rad -= x[LAT];
    start.lon_rad -= x[LON];
    start.height_m -= x[HEIGHT];
    start.vel_enu_mps -= Vector3::new(x[VE], x[VN], x[VU]);
    // enu_from_body computed = (I − [ψ×]) true: the true attitude turns back by ψ.
    let psi = Vector3::new(x[PSI_E], x[PSI_N], x[PSI_A]);
    start.enu_from_flu = UnitQuaternion::from_scaled_axis(psi) * start.enu_from_flu;
    // The accelerometer states are the errors (δv̇ = C·δf); the gyro states are their
    // negatives: with this ψ (computed = (I − [ψ×]) true) a gyro error δω turns the
    // computed attitude by ψ̇ = −C·δω, and the model writes ψ̇ = +C·x (ins::model).
    for k in 0..3 {
        sensors.gyro_bias_flu_radps[k] -= x[GYRO_BIAS_STATES[k]];
        sensors.accel_bias_flu_mps2[k] += x[ACCEL_BIAS_STATES[k]];
        sensors.accel_scale_flu[k] += x[ACCEL_SCALE_STATES[k]];
    }
    sensors.accel_misalignment_xz_yz_rad[0] += x[MA_XZ];
    sensors.accel_misalignment_xz_yz_rad[1] += x[MA_YZ];
    sensors.gyro_scale_z -= x[SG_Z];
    if let Some(i) = layout.frame_skew {
        sensors.frame_skew_s += x[i];
    }
    AlignmentStep {
        horizontal_m: (x[LAT] * m_lat).hypot(x[LON] * m_lon),
        up_m: x[HEIGHT].abs(),
        velocity_mps: Vector3::new(x[VE], x[VN], x[VU]).norm(),
        tilt_rad: x[PSI_E].hypot(x[PSI_N]),
        azimuth_rad: x[PSI_A].abs(),
    }
}

fn sensor_table(c: &SensorCorrections, sigma: &[f64], layout: &Layout) -> Vec<SensorEstimate> {
    let mut out = Vec::new();
    const GYRO: [&str; 3] = ["gyro_bias_x", "gyro_bias_y", "gyro_bias_z"];
    const ACCEL: [&str; 3] = ["accel_bias_x", "accel_bias_y", "accel_bias_z"];
    const SCALE: [&str; 3] = ["accel_scale_x", "accel_scale_y", "accel_scale_z"];
    let triads = [
        (GYRO, "rad/s", c.gyro_bias_flu_radps, GYRO_BIAS_STATES),
        (ACCEL, "m/s^2", c.accel_bias_flu_mps2, ACCEL_BIAS_STATES),
        (SCALE, "1", c.accel_scale_flu, ACCEL_SCALE_STATES),
    ];
    for (names, unit, values, states) in triads {
        for k in 0..3 {
            out.push(SensorEstimate { name: names[k], unit, value: values[k], sigma: sigma[states[k]] });
        }
    }
    let m = c.accel_misalignment_xz_yz_rad;
    out.push(SensorEstimate { name: "accel_misalignment_xz", unit: "rad", value: m[0], sigma: sigma[MA_XZ] });
    out.push(SensorEstimate { name: "accel_misalignment_yz", unit: "rad", value: m[1], sigma: sigma[MA_YZ] });
    out.push(SensorEstimate { name: "gyro_scale_z", unit: "1", value: c.gyro_scale_z, sigma: sigma[SG_Z] });
    if let Some(i) = layout.frame_skew {
        out.push(SensorEstimate { name: "accel_frame_skew", unit: "s", value: c.frame_skew_s, sigma: sigma[i] });
    }
    out
}

/// Where the first pass starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Alignment {
    /// The recorded INS solution's first epoch (position, velocity, attitude).
    #[default]
    Recorded,
    /// The GNSS alone: position and velocity from the first fixes, heading from their course
    /// (off by the crab angle — degrees in a cross wind), roll and pitch levelled from the mean
    /// specific force of the first second (off by what the aircraft accelerates).
    Gnss,
}

/// The first pass's start from the GNSS and the accelerometers ([`Alignment::Gnss`]): `None`
/// when the first 30 s hold fewer than two fixes.
fn start_from_gnss(imu: &[InsEpoch], fixes: &[GnssFix], gnss: &GnssSetup) -> Option<NavState> {
    let t0 = imu[0].t;
    let early: Vec<&GnssFix> = fixes.iter().filter(|f| f.t >= t0 && f.t.seconds_since(t0) <= 30.0).collect();
    let (a, b) = (early.first()?, early.get(4.min(early.len() - 1)).filter(|b| b.t > early[0].t)?);
    let (lat, h) = (a.lat_deg.to_radians(), a.height_m);
    let (m_lat, m_lon) = crate::geo::metres_per_rad(lat, h);
    let dt = b.t.seconds_since(a.t);
    let v = Vector3::new(
        (b.lon_deg - a.lon_deg).to_radians() * m_lon / dt,
        (b.lat_deg - a.lat_deg).to_radians() * m_lat / dt,
        (b.height_m - a.height_m) / dt,
    );
    let n = imu.iter().take_while(|e| e.t.seconds_since(t0) <= 1.0).count().max(1);
    let f = imu[..n].iter().fold(Vector3::zeros(), |s, e| s + Vector3::from(e.accel_flu_mps2)) / n as f64;
    let roll = f.y.atan2(f.z);
    let pitch = f.x.atan2(f.y.hypot(f.z));
    let heading = v.x.atan2(v.y);
    let c = crate::geo::frames::enu_from_flu_of_euler_rad(roll, pitch, heading);
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(c));
    // The fix is the antenna's, at a.t: back to the IMU point and to the first IMU stamp.
    let arm_enu = q * Vector3::from(gnss.lever_arm_flu_m);
    let back = a.t.seconds_since(t0);
    Some(NavState {
        t: t0,
        lat_rad: lat - (arm_enu.y + v.y * back) / m_lat,
        lon_rad: a.lon_deg.to_radians() - (arm_enu.x + v.x * back) / m_lon,
        height_m: h - arm_enu.z - v.z * back,
        vel_enu_mps: v,
        enu_from_flu: q,
    })
}

/// The IMU a pass mechanizes: the `/ins/imu` means at the epochs, or the raw topic's samples
/// and their means over each epoch's output interval.
enum Record {
    InsImu(Vec<ImuSample>),
    Raw { samples: Vec<ImuSample>, at_epochs: Vec<ImuSample> },
}

impl Record {
    /// The mechanized epochs from `start` with `sensors` applied: one per epoch stamp.
    fn mechanize(
        &self,
        stamps: &[crate::time::UtcNs],
        sensors: &SensorCorrections,
        start: &NavState,
        reference: &HeightReference,
    ) -> Vec<InsEpoch> {
        let vertical = VerticalLoop::new(VERTICAL_LOOP_RADPS);
        match self {
            Record::InsImu(raw) => {
                let imu: Vec<ImuSample> = raw.iter().map(|s| sensors.apply(s)).collect();
                let states = strapdown::mechanize(&imu, start, reference, vertical);
                as_epochs(&states, &imu)
            }
            Record::Raw { samples, at_epochs } => {
                let states = strapdown::mechanize_at(samples, sensors, start, reference, vertical, stamps);
                let imu: Vec<ImuSample> = at_epochs.iter().map(|s| sensors.apply(s)).collect();
                as_epochs(&states, &imu)
            }
        }
    }
}

/// The record to mechanize: the raw topic when there is one (checked by `ingest` to cover the
/// epochs), else the epochs' own IMU values; and its topic, rate and length for the report.
/// `stamps` and `epoch_period_s`: the epochs' stamps and nominal period.
fn record(
    recorded: &[InsEpoch],
    stamps: &[crate::time::UtcNs],
    epoch_period_s: f64,
    raw_topic: Option<RawTopic>,
    tape: &std::path::Path,
) -> Result<(Record, String, f64, usize), SmoothError> {
    let Some(raw) = raw_topic else {
        let topic = crate::tape::Stream::Imu.default_topic().to_string();
        return Ok((Record::InsImu(samples(recorded)), topic, 1.0 / epoch_period_s, recorded.len()));
    };
    let means = strapdown::interval_means(&raw.samples, stamps, epoch_period_s);
    let at_epochs = means.into_iter().zip(recorded).map(|(m, e)| {
        m.ok_or_else(|| SmoothError::Input {
            path: tape.to_path_buf(),
            detail: format!("no {} sample covers the INS epoch at {}", raw.topic, crate::tape::fmt_stamp(e.t)),
        })
    });
    let at_epochs = at_epochs.collect::<Result<Vec<_>, _>>()?;
    let n = raw.samples.len();
    Ok((Record::Raw { samples: raw.samples, at_epochs }, raw.topic, 1.0 / raw.nominal_period_s, n))
}

/// Mechanizes and smooths the tape's raw IMU ([`PASSES`] passes) — the raw topic's samples
/// when `raw_topic` is given, else the epochs' `/ins/imu` values; returns the last pass's
/// smoothing, the mechanized epochs it ran on, and the report section.
pub fn smooth_raw(
    config: &ProcessConfig,
    gnss: &GnssSetup,
    recorded: Vec<InsEpoch>,
    raw_topic: Option<RawTopic>,
    fixes: &[GnssFix],
    tape: &std::path::Path,
) -> Result<(Smoothed, Vec<InsEpoch>, RawImuReport), SmoothError> {
    let first = recorded[0];
    let recorded_start = NavState {
        t: first.t,
        lat_rad: first.lat_rad,
        lon_rad: first.lon_rad,
        height_m: first.height_m,
        vel_enu_mps: Vector3::from(first.v_enu_mps),
        enu_from_flu: quat_from_xyzw(first.q_enu_from_flu),
    };
    let mut start = match config.raw_alignment {
        Alignment::Recorded if !super::ingest::usable(&first, false) => {
            return Err(SmoothError::Input {
                path: tape.to_path_buf(),
                detail: "the first IMU epoch has no recorded INS solution (/ins/fix, /ins/velocity) to start \
                         from: give --align gnss (the start from the GNSS fixes and the accelerometers)"
                    .into(),
            })
        }
        Alignment::Recorded => recorded_start,
        Alignment::Gnss => start_from_gnss(&recorded, fixes, gnss).ok_or_else(|| SmoothError::Input {
            path: tape.to_path_buf(),
            detail: "--align gnss needs at least two GNSS fixes within the first 30 s of the IMU record".into(),
        })?,
    };
    let reference = height_reference(&recorded, fixes, gnss);
    // The raw IMU alone is kept (the recorded solution is not needed past this point).
    let stamps: Vec<crate::time::UtcNs> = recorded.iter().map(|e| e.t).collect();
    let epoch_period_s = nominal_period_s(stamps.iter().copied());
    let epoch_rate_hz = 1.0 / epoch_period_s;
    let (mut raw, imu_topic, imu_rate_hz, imu_samples) = record(&recorded, &stamps, epoch_period_s, raw_topic, tape)?;
    drop(recorded);
    let mut sensors = SensorCorrections::default();
    // The frame skew's prior: half the mechanized record's interval (which instant of its
    // interval a sample's frame refers to is the recorder's convention).
    let mut config = config.clone();
    config.frame_skew_sigma_s = Some(0.5 / imu_rate_hz);
    let config = &config;
    let layout = Layout::of(config);
    let mut alignment: Vec<AlignmentStep> = Vec::new();
    let mut pass = 0;
    loop {
        pass += 1;
        let epochs = raw.mechanize(&stamps, &sensors, &start, &reference);
        let last = pass == PASSES || fixes.is_empty();
        if last {
            // No pass after this one mechanizes again.
            raw = Record::InsImu(Vec::new());
        }
        let mut c = config.clone();
        c.self_tune &= last;
        if !last {
            // A pass before the last needs the first node's errors only: nodes a second apart
            // (the fixes' own spacing) instead of the output pass's 0.2 s.
            c.propagation_interval_s = c.propagation_interval_s.max(INTERMEDIATE_PROPAGATION_S);
        }
        // The start's attitude uncertainty: a GNSS alignment knows neither the bank of a
        // coordinated flight (the accelerometers cannot see it) nor the crab angle (the GNSS
        // course is not the heading) — 1σ 0.2 rad, 11°; a later pass, twice what the pass
        // before corrected (floors: the configured tilt, the LASERNAV II's azimuth).
        match (pass, alignment.last()) {
            (1, None) if config.raw_alignment == Alignment::Gnss => {
                c.initial_tilt_rad = c.initial_tilt_rad.max(GNSS_ALIGNMENT_SIGMA_RAD);
                c.initial_azimuth_rad = c.initial_azimuth_rad.max(GNSS_ALIGNMENT_SIGMA_RAD);
            }
            (_, Some(step)) => {
                c.initial_tilt_rad = c.initial_tilt_rad.max(2.0 * step.tilt_rad);
                // The start is now this pass's own alignment, not the recorded INS's.
                c.initial_azimuth_rad = (2.0 * step.azimuth_rad).max(CORRECTED_AZIMUTH_FLOOR_RAD);
            }
            _ => {}
        }
        let sm = smooth_pass(c, gnss, &epochs, fixes, last)?;
        let (x, sigma) = sm.stats.first_node.clone().unwrap_or_default();
        if last || x.is_empty() {
            // The best estimate: the corrections applied plus what the last pass still saw.
            let mut total = sensors;
            if !x.is_empty() {
                correct(&mut start.clone(), &mut total, &x, &layout);
            }
            let sensors_out = if x.is_empty() { Vec::new() } else { sensor_table(&total, &sigma, &layout) };
            let report = RawImuReport {
                imu_topic,
                imu_rate_hz,
                imu_samples,
                epoch_rate_hz,
                passes: pass,
                alignment_seed: config.raw_alignment,
                sensors: sensors_out,
                alignment,
                note: "the raw IMU mechanized by dovetail (ins::strapdown: coning and sculling from the centred \
                       means at the rate of imu_topic, Earth and transport rate, normal gravity, vertical loop on the GNSS height) and \
                       smoothed; the smoothed first-node errors correct the start and the sensors before the next \
                       pass (docs/smoother.md)",
            };
            return Ok((sm, epochs, report));
        }
        alignment.push(correct(&mut start, &mut sensors, &x, &layout));
    }
}
