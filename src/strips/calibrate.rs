//! Global calibration: one boresight correction (roll, pitch, yaw) and one line-stamp delay
//! for the whole tape, from the same evidence as the per-row alignment ([`super::align`]): the
//! anchors (sightings of surveyed retroreflectors) and the tie points (one target seen in two
//! adjacent rows).
//!
//! A sighting's ground point moves with the calibration c = (δroll, δpitch, δyaw, delay) as
//! p(c) ≈ p + J c, J from central differences of the ray cast at the sighting's sample with
//! the boresight moved and the pose taken `delay` earlier than the stamp. Each unknown has a
//! weak prior of zero (10 mrad, 50 ms); outliers beyond 3 robust σ (and 0.1 m) are rejected
//! and the fit repeated, as in the per-row alignment. Pitch and delay both move points along
//! the flight direction (by h·δpitch and v·delay) and separate only where height or speed
//! vary; their sum effect is what the evidence fixes.
//!
//! The evidence decides between the two models ([`choose`]): the global calibration is taken
//! when its Bayesian information criterion (χ² of the normalized residuals, each capped at
//! 3σ, plus k·ln n for k unknowns and n residual components) is no worse than the per-row
//! alignment's and at least one of its unknowns is significant (> 3σ); otherwise the per-row
//! corrections stand. Must not: see pixels, or form an explicit inverse (Cholesky).

use nalgebra::{Matrix4, Vector4};

use super::align::{anchor_sigma_m, outlier_limit_m, reject_outliers, tie_pairs, tie_sigma_m, RowCorrection};
use crate::georef::retro::Sighting;
use crate::georef::{GeorefError, LineGeoreferencer, PoseSource, ScannerGeometry};
use crate::tape::ScannerConfig;

/// Prior σ of a boresight correction (rad) and of the stamp delay (s).
const PRIOR_ANGLE_RAD: f64 = 0.01;
const PRIOR_DELAY_S: f64 = 0.05;
/// Steps of the central differences.
const STEP_ANGLE_RAD: f64 = 1e-4;
const STEP_DELAY_S: f64 = 1e-3;
/// Cap of a normalized residual in the information criterion, σ.
const CAP_SIGMA: f64 = 3.0;

/// The global calibration: what to add to the tape's boresight angles, and how much earlier
/// than its stamp each line was exposed.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Calibration {
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub yaw_rad: f64,
    pub stamp_delay_s: f64,
}

impl Calibration {
    fn from_vector(x: &Vector4<f64>) -> Self {
        Calibration { roll_rad: x[0], pitch_rad: x[1], yaw_rad: x[2], stamp_delay_s: x[3] }
    }

    /// The tape's scanner record with its boresight corrected.
    pub fn config(&self, recorded: &ScannerConfig) -> ScannerConfig {
        ScannerConfig {
            boresight_roll_rad: recorded.boresight_roll_rad + self.roll_rad,
            boresight_pitch_rad: recorded.boresight_pitch_rad + self.pitch_rad,
            boresight_yaw_rad: recorded.boresight_yaw_rad + self.yaw_rad,
            ..recorded.clone()
        }
    }

    /// The tape's scanner with its boresight corrected.
    pub fn scanner(&self, recorded: &ScannerConfig) -> ScannerGeometry {
        ScannerGeometry::new(&self.config(recorded))
    }

    /// This calibration followed by `step`.
    pub fn plus(&self, step: &Calibration) -> Calibration {
        Calibration {
            roll_rad: self.roll_rad + step.roll_rad,
            pitch_rad: self.pitch_rad + step.pitch_rad,
            yaw_rad: self.yaw_rad + step.yaw_rad,
            stamp_delay_s: self.stamp_delay_s + step.stamp_delay_s,
        }
    }

    /// Too small to move a ground point by a millimetre at 1 km.
    pub fn is_negligible(&self) -> bool {
        [self.roll_rad, self.pitch_rad, self.yaw_rad].iter().all(|a| a.abs() < 1e-6) && self.stamp_delay_s.abs() < 1e-5
    }
}

/// The fitted global calibration and how the two models compare.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CalibrationFit {
    pub calibration: Calibration,
    /// Standard errors of roll, pitch, yaw (rad) and delay (s).
    pub sigma: [f64; 4],
    /// Misregistration at the accepted tie points after the calibration, pixels (RMS, max).
    pub tie_rms_after_px: Option<f64>,
    pub tie_max_after_px: Option<f64>,
    /// RMS distance of the accepted anchors from the survey after the calibration, m.
    pub anchor_rms_after_m: Option<f64>,
    pub rejected: usize,
    /// Information criteria of the global calibration and of the per-row alignment.
    pub bic_global: f64,
    pub bic_rows: f64,
    /// The global calibration was taken instead of the per-row corrections.
    pub chosen: bool,
    /// Where it was taken: how often it was refined on the blobs measured again with it (the
    /// σ and "after" figures are the last refinement's), and those sightings' figures.
    pub refinements: usize,
    pub remeasured: Option<Remeasured>,
}

/// Figures of the sightings measured again with the calibration (not predicted by the fit),
/// over those within the fits' outlier limit (3 robust σ, at least 0.1 m).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Remeasured {
    pub sightings: usize,
    /// Horizontal RMS distance from the survey, m.
    pub anchor_rms_m: Option<f64>,
    /// Distance between the two rows' sightings of a target seen from adjacent rows, pixels
    /// (RMS, max).
    pub tie_rms_px: Option<f64>,
    pub tie_max_px: Option<f64>,
    /// Anchors and ties beyond the outlier limit.
    pub rejected: usize,
}

/// The distances within the outlier limit, and how many were beyond it.
fn within_limit(d: &[f64]) -> (Vec<f64>, usize) {
    let limit = outlier_limit_m(d.iter().copied());
    let kept: Vec<f64> = d.iter().copied().filter(|x| *x <= limit).collect();
    let rejected = d.len() - kept.len();
    (kept, rejected)
}

impl Remeasured {
    pub fn of(sightings: &[Sighting], pixel_m: f64) -> Self {
        let anchors: Vec<f64> = sightings.iter().map(|s| s.residual_e_m.hypot(s.residual_n_m)).collect();
        let ties: Vec<f64> = tie_pairs(sightings)
            .into_iter()
            .map(|(i, j)| {
                let (s, t) = (&sightings[i], &sightings[j]);
                (s.east_m - t.east_m).hypot(s.north_m - t.north_m)
            })
            .collect();
        let ((anchors, rejected_anchors), (ties, rejected_ties)) = (within_limit(&anchors), within_limit(&ties));
        let ties: Vec<f64> = ties.iter().map(|d| d / pixel_m).collect();
        Remeasured {
            sightings: sightings.len(),
            anchor_rms_m: rms(&anchors),
            tie_rms_px: rms(&ties),
            tie_max_px: ties.iter().copied().reduce(f64::max),
            rejected: rejected_anchors + rejected_ties,
        }
    }
}

fn rms(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| (v.iter().map(|d| d * d).sum::<f64>() / v.len() as f64).sqrt())
}

/// One residual of either model: a sighting against the survey, or two sightings of one
/// target in adjacent rows.
struct Obs {
    a: usize,
    b: Option<usize>,
    sigma_m: f64,
}

/// The anchors and ties of `sightings` (indices), as the per-row alignment forms them.
fn observations(sightings: &[Sighting], sigma_survey_m: f64) -> Vec<Obs> {
    let mut obs: Vec<Obs> = (0..sightings.len())
        .map(|a| Obs { a, b: None, sigma_m: anchor_sigma_m(&sightings[a], sigma_survey_m) })
        .collect();
    obs.extend(tie_pairs(sightings).into_iter().map(|(a, b)| Obs {
        a,
        b: Some(b),
        sigma_m: tie_sigma_m(&sightings[a], &sightings[b]),
    }));
    obs
}

/// The ground point (east, north) of a sighting's sample with the scanner `scanner`, the pose
/// `delay_s` before its stamp.
fn sighting_point(
    g: &LineGeoreferencer,
    scanner: &ScannerGeometry,
    poses: &dyn PoseSource,
    s: &Sighting,
    delay_s: f64,
) -> Result<Option<(f64, f64)>, GeorefError> {
    let g = LineGeoreferencer { scanner, terrain: g.terrain, utm: g.utm };
    let p = g.ground(&g.ray(&poses.pose_at(s.time_s - delay_s)?, s.sample));
    Ok(p.is_hit().then_some((p.east_m, p.north_m)))
}

/// ∂(east, north)/∂c of every sighting (columns roll, pitch, yaw, delay); `None` where a
/// moved ray misses the terrain.
fn jacobians(
    g: &LineGeoreferencer,
    recorded: &ScannerConfig,
    poses: &dyn PoseSource,
    sightings: &[Sighting],
) -> Result<Vec<Option<[[f64; 4]; 2]>>, GeorefError> {
    let moved = |k: usize, h: f64| {
        let mut c = Calibration::default();
        match k {
            0 => c.roll_rad = h,
            1 => c.pitch_rad = h,
            _ => c.yaw_rad = h,
        }
        c.scanner(recorded)
    };
    let scanners: Vec<[ScannerGeometry; 2]> =
        (0..3).map(|k| [moved(k, STEP_ANGLE_RAD), moved(k, -STEP_ANGLE_RAD)]).collect();
    sightings
        .iter()
        .map(|s| {
            let mut j = [[0.0; 4]; 2];
            for (k, pair) in scanners.iter().enumerate() {
                let (Some(p), Some(m)) =
                    (sighting_point(g, &pair[0], poses, s, 0.0)?, sighting_point(g, &pair[1], poses, s, 0.0)?)
                else {
                    return Ok(None);
                };
                j[0][k] = (p.0 - m.0) / (2.0 * STEP_ANGLE_RAD);
                j[1][k] = (p.1 - m.1) / (2.0 * STEP_ANGLE_RAD);
            }
            let (Some(p), Some(m)) = (
                sighting_point(g, g.scanner, poses, s, STEP_DELAY_S)?,
                sighting_point(g, g.scanner, poses, s, -STEP_DELAY_S)?,
            ) else {
                return Ok(None);
            };
            j[0][3] = (p.0 - m.0) / (2.0 * STEP_DELAY_S);
            j[1][3] = (p.1 - m.1) / (2.0 * STEP_DELAY_S);
            Ok(Some(j))
        })
        .collect()
}

/// The evidence of a fit: sightings, the survey's horizontal σ (m) and the output pixel (m,
/// for the tie figures in pixels).
pub struct Evidence<'a> {
    pub sightings: &'a [Sighting],
    pub sigma_survey_m: f64,
    pub pixel_m: f64,
}

/// The per-row model the calibration is compared with: its corrections (of rows numbered as
/// the sightings' rows) and how many unknowns it estimated.
pub struct RowModel<'a> {
    pub corrections: &'a [RowCorrection],
    pub unknowns: usize,
}

/// Fits the global calibration to the evidence and compares it with the per-row model.
pub fn choose(
    georef: &LineGeoreferencer,
    recorded: &ScannerConfig,
    poses: &dyn PoseSource,
    evidence: &Evidence,
    rows: &RowModel,
) -> Result<Option<CalibrationFit>, GeorefError> {
    let sightings = evidence.sightings;
    let jac = jacobians(georef, recorded, poses, sightings)?;
    let obs: Vec<Obs> = observations(sightings, evidence.sigma_survey_m)
        .into_iter()
        .filter(|o| jac[o.a].is_some() && o.b.is_none_or(|b| jac[b].is_some()))
        .collect();
    if obs.is_empty() {
        return Ok(None);
    }
    let model = Linearized { sightings, jac: &jac, obs: &obs };
    Ok(model.fit().map(|fit| model.compare(&fit, evidence, rows)))
}

/// The calibration model linearized at c = 0 about the sightings (their Jacobians), on the
/// observations whose sightings all have one.
struct Linearized<'a> {
    sightings: &'a [Sighting],
    jac: &'a [Option<[[f64; 4]; 2]>],
    obs: &'a [Obs],
}

/// The least-squares solution: calibration, its covariance, and which observations were kept.
struct Solution {
    x: Vector4<f64>,
    covariance: Matrix4<f64>,
    keep: Vec<bool>,
}

impl Linearized<'_> {
    fn point(&self, i: usize) -> (f64, f64) {
        (self.sightings[i].east_m, self.sightings[i].north_m)
    }

    /// Residual and its Jacobian rows (east, north) of an observation, at c = 0.
    fn linear(&self, o: &Obs) -> ((f64, f64), [[f64; 4]; 2]) {
        let (pa, ja) = (self.point(o.a), self.jac[o.a].unwrap_or_default());
        match o.b {
            Some(b) => {
                let (pb, jb) = (self.point(b), self.jac[b].unwrap_or_default());
                let j = [0, 1].map(|r| [0, 1, 2, 3].map(|c| ja[r][c] - jb[r][c]));
                ((pa.0 - pb.0, pa.1 - pb.1), j)
            }
            None => {
                let s = &self.sightings[o.a];
                ((pa.0 - s.survey_east_m, pa.1 - s.survey_north_m), ja)
            }
        }
    }

    /// The residual of an observation with the calibration `x`.
    fn residual(&self, o: &Obs, x: &Vector4<f64>) -> (f64, f64) {
        let (r0, j) = self.linear(o);
        let jx = |r: usize| (0..4).map(|c| j[r][c] * x[c]).sum::<f64>();
        (r0.0 + jx(0), r0.1 + jx(1))
    }

    /// The weighted least-squares fit with the priors, outliers rejected and the fit repeated
    /// (at most four rounds); `None` if the normal equations are not positive definite.
    fn fit(&self) -> Option<Solution> {
        let mut keep = vec![true; self.obs.len()];
        let mut x = Vector4::zeros();
        let mut covariance = Matrix4::zeros();
        for _round in 0..4 {
            let mut ntn = Matrix4::from_diagonal(&Vector4::new(
                PRIOR_ANGLE_RAD.powi(-2),
                PRIOR_ANGLE_RAD.powi(-2),
                PRIOR_ANGLE_RAD.powi(-2),
                PRIOR_DELAY_S.powi(-2),
            ));
            let mut ntr = Vector4::zeros();
            for (o, _) in self.obs.iter().zip(&keep).filter(|(_, k)| **k) {
                let (r0, j) = self.linear(o);
                let w = o.sigma_m.powi(-2);
                for (row, r) in [(j[0], r0.0), (j[1], r0.1)] {
                    let jr = Vector4::from(row);
                    ntn += w * jr * jr.transpose();
                    ntr -= w * r * jr;
                }
            }
            let ch = ntn.cholesky()?;
            x = ch.solve(&ntr);
            covariance = ch.solve(&Matrix4::identity());
            let distances: Vec<f64> = self
                .obs
                .iter()
                .map(|o| {
                    let r = self.residual(o, &x);
                    r.0.hypot(r.1)
                })
                .collect();
            let changed = reject_outliers(&distances, &mut keep);
            if !changed {
                break;
            }
        }
        Some(Solution { x, covariance, keep })
    }

    /// The fit's figures, and the information criteria of it and of the per-row model.
    fn compare(&self, fit: &Solution, evidence: &Evidence, rows: &RowModel) -> CalibrationFit {
        let (x, obs) = (&fit.x, self.obs);
        let sigma = [0, 1, 2, 3].map(|i| fit.covariance[(i, i)].max(0.0).sqrt());
        let n = 2.0 * obs.len() as f64;
        let capped = |r: (f64, f64), sigma: f64| {
            (r.0 / sigma).powi(2).min(CAP_SIGMA.powi(2)) + (r.1 / sigma).powi(2).min(CAP_SIGMA.powi(2))
        };
        let chi2_global: f64 = obs.iter().map(|o| capped(self.residual(o, x), o.sigma_m)).sum();
        let chi2_rows: f64 =
            obs.iter().map(|o| capped(row_residual(self.sightings, rows.corrections, o), o.sigma_m)).sum();
        let bic_global = chi2_global + 4.0 * n.ln();
        let bic_rows = chi2_rows + rows.unknowns as f64 * n.ln();
        let significant = (0..4).any(|i| x[i].abs() > 3.0 * sigma[i]);
        // The accepted residual distances: ties (in pixels) and anchors (m).
        let (mut ties, mut anchors) = (Vec::new(), Vec::new());
        for (o, _) in obs.iter().zip(&fit.keep).filter(|(_, k)| **k) {
            let r = self.residual(o, x);
            match o.b {
                Some(_) => ties.push(r.0.hypot(r.1) / evidence.pixel_m),
                None => anchors.push(r.0.hypot(r.1)),
            }
        }
        CalibrationFit {
            calibration: Calibration::from_vector(x),
            sigma,
            tie_rms_after_px: rms(&ties),
            tie_max_after_px: ties.iter().copied().reduce(f64::max),
            anchor_rms_after_m: rms(&anchors),
            rejected: fit.keep.iter().filter(|k| !**k).count(),
            bic_global,
            bic_rows,
            chosen: significant && bic_global <= bic_rows,
            refinements: 0,
            remeasured: None,
        }
    }
}

/// The per-row alignment's residual of an observation.
fn row_residual(sightings: &[Sighting], corrections: &[RowCorrection], o: &Obs) -> (f64, f64) {
    let moved = |i: usize| {
        let s = &sightings[i];
        corrections.iter().find(|c| c.row == s.row).map_or((s.east_m, s.north_m), |c| c.apply(s.east_m, s.north_m))
    };
    let pa = moved(o.a);
    match o.b {
        Some(b) => {
            let pb = moved(b);
            (pa.0 - pb.0, pa.1 - pb.1)
        }
        None => (pa.0 - sightings[o.a].survey_east_m, pa.1 - sightings[o.a].survey_north_m),
    }
}
