//! Running the trade study: the alignment that gives P0, then every case (navaid × fix
//! interval, no fixes, GPS, DGPS) over the shared mission, for every INS variant.
//!
//! The mission's segments are discretized once per variant (one Φ/Qd per distinct segment,
//! shared by every case); each case then propagates P on the stack at 1 s steps, updating at
//! its fix times, and records position, level-tilt and azimuth 1σ after every step and, at
//! every fix, the predicted and the updated value (the sawtooth). Cases run in parallel.
//! Must not: write files (see `report`).

use nalgebra::{Matrix2, SMatrix};
use rayon::prelude::*;
use serde::Serialize;

use crate::ins::model::metres_per_rad;
use crate::ins::state::*;
use crate::ins::{ErrorModel, LasernavParams, NavPoint};
use crate::navaid::retro::RetroGeometry;
use crate::navaid::vordme::{VorDme, NMI_M};
use crate::navaid::{gnss, FixCovNeM2};

use super::config::{ArwReading, StudyConfig};
use super::covariance::{predict, transitions, update, Mat12, Transition};
use super::mission::Mission;
use super::StudyError;

/// The fix source of a case.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Navaid {
    None,
    VorDme,
    Retroreflector,
    VorDmeAndRetroreflector,
    Gps,
    DgpsRealtime,
    DgpsPostprocessed,
}

impl Navaid {
    pub fn label(self) -> &'static str {
        match self {
            Navaid::None => "No fixes after initial cal/align",
            Navaid::VorDme => "Periodic fixes from VOR/DME",
            Navaid::Retroreflector => "Periodic fixes from Surveyed Retroreflector",
            Navaid::VorDmeAndRetroreflector => "Simultaneous fixes from VOR/DME and Retroreflector",
            Navaid::Gps => "GPS (30 ft)",
            Navaid::DgpsRealtime => "Real-time DGPS (5 m)",
            Navaid::DgpsPostprocessed => "Post-processed DGPS (12 cm)",
        }
    }

    pub fn slug(self) -> &'static str {
        match self {
            Navaid::None => "none",
            Navaid::VorDme => "vordme",
            Navaid::Retroreflector => "retro",
            Navaid::VorDmeAndRetroreflector => "vordme-retro",
            Navaid::Gps => "gps",
            Navaid::DgpsRealtime => "dgps-rt",
            Navaid::DgpsPostprocessed => "dgps-pp",
        }
    }
}

/// One fix: the sawtooth's tooth.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct FixEvent {
    pub time_s: f64,
    pub position_predicted_m: f64,
    pub position_updated_m: f64,
    pub tilt_predicted_rad: f64,
    pub tilt_updated_rad: f64,
}

/// What the tables need from a case.
#[derive(Debug, Clone, Serialize)]
pub struct CaseSummary {
    /// Largest sawtooth peak (predicted radial position 1σ) in the steady-state window;
    /// for a case without fixes, the largest value in that window.
    pub position_max_steady_m: f64,
    pub position_last_peak_m: f64,
    /// The last peak is more than 1% above the one before.
    pub position_increasing: bool,
    pub tilt_max_rad: f64,
    pub tilt_end_rad: f64,
    pub azimuth_max_rad: f64,
    pub azimuth_end_rad: f64,
    pub fixes: usize,
    pub fixes_skipped: usize,
}

/// A case's full result.
#[derive(Debug, Clone, Serialize)]
pub struct CaseResult {
    pub variant: String,
    pub navaid: Navaid,
    pub interval_s: Option<u32>,
    pub summary: CaseSummary,
    /// 1σ after each step k (at t = (k + 1)·dt), after any update: radial position (m),
    /// level tilt √(ψ_E² + ψ_N²) (rad), azimuth ψ_A (rad).
    #[serde(skip)]
    pub position_m: Vec<f64>,
    #[serde(skip)]
    pub tilt_rad: Vec<f64>,
    #[serde(skip)]
    pub azimuth_rad: Vec<f64>,
    #[serde(skip)]
    pub fixes: Vec<FixEvent>,
}

impl CaseResult {
    pub fn slug(&self) -> String {
        match self.interval_s {
            Some(t) => format!("{}-{}-{}s", self.variant, self.navaid.slug(), t),
            None => format!("{}-{}", self.variant, self.navaid.slug()),
        }
    }
}

/// Everything one study produced.
#[derive(Debug, Clone, Serialize)]
pub struct StudyResults {
    pub cases: Vec<CaseResult>,
    pub step_s: f64,
    pub steps: usize,
    pub rows: usize,
    pub retro_sigma_m: f64,
    pub p0_sigma: Vec<f64>,
    pub elapsed_s: f64,
}

/// The position-fix sources of a case.
struct FixPlan {
    navaid: Navaid,
    interval: usize,
    retro: FixCovNeM2,
    vor: VorDme,
    gnss: FixCovNeM2,
}

/// The ARW amplitude factor of a reading.
pub fn arw_scale(reading: ArwReading) -> f64 {
    match reading {
        ArwReading::PerRootHour => 1.0,
        ArwReading::PerHourSlip => 1.0 / 60.0,
    }
}

/// Runs the whole study.
pub fn run_study(c: &StudyConfig, params: &LasernavParams) -> Result<StudyResults, StudyError> {
    let started = std::time::Instant::now();
    let model = ErrorModel::new(params);
    let mission = Mission::build(&c.mission);
    let r = &c.retroreflector;
    let retro_geometry = RetroGeometry {
        height_m: r.height_ft * 0.3048,
        depression_rad: r.depression_deg.to_radians(),
        sigma_height_m: r.sigma_height_ft * 0.3048,
        sigma_scanner_rad: r.sigma_scanner_mrad * 1e-3,
        sigma_ins_tilt_rad: (r.sigma_ins_tilt_arcmin / 60.0).to_radians(),
    };
    let retro_sigma_m = retro_geometry.sigma_range_m()?;
    let v = &c.vordme;
    let vor = VorDme {
        station_north_m: v.station_north_km * 1000.0,
        station_east_m: v.station_east_km * 1000.0,
        station_height_m: 0.0,
        dme_sigma_m: v.dme_sigma_nmi * NMI_M,
        bearing_sigma_rad: v.bearing_sigma_deg.to_radians(),
        min_distance_m: v.cone_radius_m,
    };
    vor.validate()?;
    let gnss_interval = c.gnss.interval_s as usize;
    let mut plans: Vec<(Navaid, usize, f64)> = Vec::new();
    plans.push((Navaid::None, 0, 0.0));
    for navaid in [Navaid::VorDme, Navaid::Retroreflector, Navaid::VorDmeAndRetroreflector] {
        for &t in &c.cases.intervals_s {
            plans.push((navaid, t as usize, 0.0));
        }
    }
    plans.push((Navaid::Gps, gnss_interval, c.gnss.gps_sigma_ft * 0.3048));
    plans.push((Navaid::DgpsRealtime, gnss_interval, c.gnss.dgps_realtime_sigma_m));
    plans.push((Navaid::DgpsPostprocessed, gnss_interval, c.gnss.dgps_postprocessed_sigma_m));

    let mut cases = Vec::new();
    let mut p0_sigma = Vec::new();
    for variant in &c.ins.variants {
        let scale = arw_scale(variant.arw_reading);
        let trans = transitions(&model, &mission.segments, mission.step_s, scale)?;
        let p0 = align(c, &model, &mission, scale)?;
        if p0_sigma.is_empty() {
            p0_sigma = (0..N12).map(|i| p0[(i, i)].sqrt()).collect();
        }
        let results: Result<Vec<CaseResult>, StudyError> = plans
            .par_iter()
            .map(|&(navaid, interval, gnss_sigma)| {
                let plan = FixPlan {
                    navaid,
                    interval,
                    retro: crate::navaid::isotropic(retro_sigma_m),
                    vor,
                    gnss: gnss::fix_cov_ne_m2(gnss_sigma)?,
                };
                run_case(
                    &variant.name,
                    &plan,
                    &mission,
                    &trans,
                    &p0,
                    (c.report.steady_state_from_h * 3600.0, c.report.steady_state_to_h * 3600.0),
                )
            })
            .collect();
        cases.extend(results?);
    }
    Ok(StudyResults {
        cases,
        step_s: mission.step_s,
        steps: mission.steps(),
        rows: mission.rows,
        retro_sigma_m,
        p0_sigma,
        elapsed_s: started.elapsed().as_secs_f64(),
    })
}

/// The ground alignment: parked at the airport, position and zero-velocity updates every
/// second for `alignment.duration_min`, from coarse leveling and heading.
pub fn align(
    c: &StudyConfig,
    model: &ErrorModel,
    mission: &Mission,
    arw_amplitude_scale: f64,
) -> Result<Mat12, StudyError> {
    let a = &c.alignment;
    let start = mission.segments[mission.step_segment[0]].point;
    let parked = NavPoint { lat_rad: start.lat_rad, height_m: 0.0, ..Default::default() };
    let seg = super::mission::Segment { point: parked, phase: super::mission::Phase::TransitOut };
    let t = transitions(model, &[seg], mission.step_s, arw_amplitude_scale)?[0];
    let (m_lat, m_lon) = metres_per_rad(parked.lat_rad, 0.0);
    let mut p = Mat12::from_column_slice(model.instrument_p0().as_slice());
    for (i, s) in [
        (LAT, a.initial_position_sigma_m / m_lat),
        (LON, a.initial_position_sigma_m / m_lon),
        (VN, a.initial_velocity_sigma_mps),
        (VE, a.initial_velocity_sigma_mps),
        (PSI_E, a.initial_tilt_mrad * 1e-3),
        (PSI_N, a.initial_tilt_mrad * 1e-3),
        (PSI_A, a.initial_azimuth_deg.to_radians()),
    ] {
        p[(i, i)] = s * s;
    }
    let h = SMatrix::<f64, 4, N12>::from_fn(|row, col| match (row, col) {
        (0, LAT) => m_lat,
        (1, LON) => m_lon,
        (2, VN) | (3, VE) => 1.0,
        _ => 0.0,
    });
    let (sp, sv) = (a.position_sigma_m.powi(2), a.zupt_sigma_mps.powi(2));
    let r = SMatrix::<f64, 4, 4>::from_diagonal(&nalgebra::Vector4::new(sp, sp, sv, sv));
    let steps = (a.duration_min * 60.0 / mission.step_s).round() as usize;
    for k in 0..steps {
        predict(&mut p, &t);
        update(&mut p, &h, &r).map_err(|_| StudyError::Factorization {
            case: "alignment".into(),
            time_s: (k + 1) as f64 * mission.step_s,
        })?;
    }
    Ok(p)
}

fn position_sigma_m(p: &Mat12, m_lat: f64, m_lon: f64) -> f64 {
    (p[(LAT, LAT)] * m_lat * m_lat + p[(LON, LON)] * m_lon * m_lon).sqrt()
}

fn tilt_sigma_rad(p: &Mat12) -> f64 {
    (p[(PSI_E, PSI_E)] + p[(PSI_N, PSI_N)]).sqrt()
}

fn run_case(
    variant: &str,
    plan: &FixPlan,
    mission: &Mission,
    trans: &[Transition],
    p0: &Mat12,
    steady_window_s: (f64, f64),
) -> Result<CaseResult, StudyError> {
    let n = mission.steps();
    let mut p = *p0;
    let mut out = CaseResult {
        variant: variant.to_string(),
        navaid: plan.navaid,
        interval_s: (plan.interval > 0).then_some(plan.interval as u32),
        summary: CaseSummary {
            position_max_steady_m: 0.0,
            position_last_peak_m: 0.0,
            position_increasing: false,
            tilt_max_rad: tilt_sigma_rad(&p),
            tilt_end_rad: 0.0,
            azimuth_max_rad: p[(PSI_A, PSI_A)].sqrt(),
            azimuth_end_rad: 0.0,
            fixes: 0,
            fixes_skipped: 0,
        },
        position_m: Vec::with_capacity(n),
        tilt_rad: Vec::with_capacity(n),
        azimuth_rad: Vec::with_capacity(n),
        fixes: Vec::new(),
    };
    let mut skipped = 0;
    for k in 0..n {
        let seg = &mission.segments[mission.step_segment[k]];
        predict(&mut p, &trans[mission.step_segment[k]]);
        let time_s = (k + 1) as f64 * mission.step_s;
        let (m_lat, m_lon) = metres_per_rad(seg.point.lat_rad, seg.point.height_m);
        if plan.interval > 0 && (k + 1) % plan.interval == 0 {
            let covs = fix_covariances(plan, mission, k);
            if covs.iter().all(Option::is_none) {
                skipped += 1;
            } else {
                let (pos_pred, tilt_pred) = (position_sigma_m(&p, m_lat, m_lon), tilt_sigma_rad(&p));
                let h = SMatrix::<f64, 2, N12>::from_fn(|row, col| match (row, col) {
                    (0, LAT) => m_lat,
                    (1, LON) => m_lon,
                    _ => 0.0,
                });
                // Independent fixes at the same time: sequential updates equal one stacked one.
                for cov in covs.iter().flatten() {
                    update(&mut p, &h, cov).map_err(|_| StudyError::Factorization { case: out.slug(), time_s })?;
                }
                out.fixes.push(FixEvent {
                    time_s,
                    position_predicted_m: pos_pred,
                    position_updated_m: position_sigma_m(&p, m_lat, m_lon),
                    tilt_predicted_rad: tilt_pred,
                    tilt_updated_rad: tilt_sigma_rad(&p),
                });
                out.summary.tilt_max_rad = out.summary.tilt_max_rad.max(tilt_pred);
            }
        }
        out.position_m.push(position_sigma_m(&p, m_lat, m_lon));
        out.tilt_rad.push(tilt_sigma_rad(&p));
        out.azimuth_rad.push(p[(PSI_A, PSI_A)].sqrt());
    }
    summarize(&mut out, skipped, steady_window_s, mission.step_s);
    Ok(out)
}

fn fix_covariances(plan: &FixPlan, mission: &Mission, k: usize) -> [Option<Matrix2<f64>>; 2] {
    let vor = || plan.vor.fix_cov_ne_m2(mission.north_m[k], mission.east_m[k], mission.height_m);
    match plan.navaid {
        Navaid::None => [None, None],
        Navaid::VorDme => [vor(), None],
        Navaid::Retroreflector => [Some(plan.retro), None],
        Navaid::VorDmeAndRetroreflector => [vor(), Some(plan.retro)],
        Navaid::Gps | Navaid::DgpsRealtime | Navaid::DgpsPostprocessed => [Some(plan.gnss), None],
    }
}

fn summarize(out: &mut CaseResult, skipped: usize, (from_s, to_s): (f64, f64), step_s: f64) {
    let s = &mut out.summary;
    s.fixes = out.fixes.len();
    s.fixes_skipped = skipped;
    let peaks: Vec<f64> =
        out.fixes.iter().filter(|f| f.time_s >= from_s && f.time_s <= to_s).map(|f| f.position_predicted_m).collect();
    let last = out.position_m.len().saturating_sub(1);
    let first_step = ((from_s / step_s).ceil() as usize).saturating_sub(1).min(last);
    let last_step = ((to_s / step_s).floor() as usize).saturating_sub(1).clamp(first_step, last);
    s.position_max_steady_m = if peaks.is_empty() {
        out.position_m[first_step..=last_step].iter().copied().fold(0.0, f64::max)
    } else {
        peaks.iter().copied().fold(0.0, f64::max)
    };
    s.position_last_peak_m =
        out.fixes.last().map_or_else(|| out.position_m.last().copied().unwrap_or(0.0), |f| f.position_predicted_m);
    s.position_increasing = match out.fixes.as_slice() {
        [.., a, b] => b.position_predicted_m > 1.01 * a.position_predicted_m,
        _ => out.fixes.is_empty(),
    };
    s.tilt_max_rad = out.tilt_rad.iter().copied().fold(s.tilt_max_rad, f64::max);
    s.tilt_end_rad = out.tilt_rad.last().copied().unwrap_or(0.0);
    s.azimuth_max_rad = out.azimuth_rad.iter().copied().fold(s.azimuth_max_rad, f64::max);
    s.azimuth_end_rad = out.azimuth_rad.last().copied().unwrap_or(0.0);
}
