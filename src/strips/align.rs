//! Strip alignment: a least-squares correction per row (an east/north offset, and a small
//! rotation about the row's centre when the row's targets spread far enough along it) from
//! two kinds of evidence: anchors (a row's sighting of a surveyed retroreflector against the
//! survey) and tie points (the same target seen in two adjacent rows: the fiducial markers on
//! the row borders are such targets). Observations more than 3 robust σ (and 0.1 m) off after
//! a fit are rejected and the fit repeated, at most three times. The misregistration at the
//! tie points before and after the correction is the figure of merit.
//!
//! A correction moves a ground point p of row k to p + t_k + θ_k · perp(p − c_k) with
//! perp(e, n) = (−n, e). Every unknown has a weak prior of zero (1 m, 1 mrad) so that a row
//! without evidence keeps its georeferencing. Must not: see pixels (it works on sightings),
//! or form an explicit inverse (the normal equations are solved by Cholesky).

use nalgebra::{DMatrix, DVector};

use crate::georef::retro::Sighting;

/// One row's correction.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RowCorrection {
    pub row: usize,
    pub east_m: f64,
    pub north_m: f64,
    /// Rotation about the centre, counter-clockwise positive (grid axes), rad.
    pub rotation_rad: f64,
    pub centre_east_m: f64,
    pub centre_north_m: f64,
    pub rotation_estimated: bool,
}

impl RowCorrection {
    pub fn identity(row: usize, centre_east_m: f64, centre_north_m: f64) -> Self {
        RowCorrection {
            row,
            east_m: 0.0,
            north_m: 0.0,
            rotation_rad: 0.0,
            centre_east_m,
            centre_north_m,
            rotation_estimated: false,
        }
    }

    /// The corrected position of a ground point of this row.
    pub fn apply(&self, east_m: f64, north_m: f64) -> (f64, f64) {
        let (de, dn) = (east_m - self.centre_east_m, north_m - self.centre_north_m);
        (east_m + self.east_m - self.rotation_rad * dn, north_m + self.north_m + self.rotation_rad * de)
    }
}

/// One tie point between two rows, before and after alignment.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TiePoint {
    pub id: i64,
    pub rows: (usize, usize),
    pub before_m: f64,
    pub after_m: f64,
    pub rejected: bool,
}

/// What the alignment found.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Alignment {
    pub corrections: Vec<RowCorrection>,
    pub ties: Vec<TiePoint>,
    pub anchors: usize,
    pub rejected_anchors: usize,
    /// RMS distance between the two rows' positions of a target at the accepted tie points, in
    /// pixels of the output grid, before and after the corrections.
    pub tie_rms_before_px: Option<f64>,
    pub tie_rms_after_px: Option<f64>,
    pub tie_max_after_px: Option<f64>,
    /// RMS distance of the anchors from the survey after the corrections, m.
    pub anchor_rms_after_m: Option<f64>,
}

/// Prior σ of an offset (m) and a rotation (rad).
const PRIOR_OFFSET_M: f64 = 1.0;
const PRIOR_ROTATION_RAD: f64 = 1e-3;
/// A rotation is estimated only when the row's targets spread this far along it.
const MIN_ROTATION_SPREAD_M: f64 = 500.0;

struct Obs {
    /// Rows and positions (a tie has two, an anchor one, against `target`).
    a: (usize, f64, f64),
    b: Option<(usize, f64, f64)>,
    target: (f64, f64),
    sigma_m: f64,
}

/// The tie points among `sightings`: every pair (i < j) of sightings of one target from two
/// adjacent rows.
pub fn tie_pairs(sightings: &[Sighting]) -> Vec<(usize, usize)> {
    let mut pairs = Vec::new();
    for (i, s) in sightings.iter().enumerate() {
        for (j, t) in sightings.iter().enumerate().skip(i + 1) {
            if s.id == t.id && t.row.abs_diff(s.row) == 1 {
                pairs.push((i, j));
            }
        }
    }
    pairs
}

/// The σ of an anchor's horizontal residual per axis, m: the sighting's and the survey's.
pub fn anchor_sigma_m(s: &Sighting, sigma_survey_m: f64) -> f64 {
    (s.sigma_e_m.hypot(s.sigma_n_m) / 2f64.sqrt()).hypot(sigma_survey_m).max(0.01)
}

/// The σ of a tie's horizontal residual per axis, m: both sightings'.
pub fn tie_sigma_m(s: &Sighting, t: &Sighting) -> f64 {
    (s.sigma_e_m.hypot(s.sigma_n_m).hypot(t.sigma_e_m.hypot(t.sigma_n_m)) / 2f64.sqrt()).max(0.01)
}

/// The outlier limit of residual distances, m: 3 robust σ (σ ≈ 1.2 × the median distance),
/// and at least 0.1 m.
pub fn outlier_limit_m(distances_m: impl Iterator<Item = f64>) -> f64 {
    let mut z: Vec<f64> = distances_m.collect();
    z.sort_by(f64::total_cmp);
    (3.0 * 1.2 * z.get(z.len() / 2).copied().unwrap_or(0.0)).max(0.1)
}

/// Rejects the kept observations whose residual distance (m) lies beyond the outlier limit of
/// the kept ones; returns whether any was.
pub fn reject_outliers(distances_m: &[f64], keep: &mut [bool]) -> bool {
    let limit = outlier_limit_m(distances_m.iter().zip(keep.iter()).filter(|(_, k)| **k).map(|(d, _)| *d));
    let mut changed = false;
    for (d, k) in distances_m.iter().zip(keep.iter_mut()) {
        if *k && *d > limit {
            *k = false;
            changed = true;
        }
    }
    changed
}

/// Aligns rows `rows` (their numbers and ground centres) from the sightings.
pub fn align(rows: &[(usize, f64, f64)], sightings: &[Sighting], sigma_survey_m: f64, pixel_m: f64) -> Alignment {
    let evidence = Evidence::of(rows, sightings, sigma_survey_m);
    let model = Model { rows, rotate: evidence.rotatable(rows.len()) };
    let mut keep = vec![true; evidence.obs.len()];
    let x = model.fit(&evidence.obs, &mut keep);
    model.summary(&evidence, &keep, &x, pixel_m)
}

/// The observations of an alignment: the anchors first, then the ties (with their target ids
/// and row pairs).
struct Evidence {
    obs: Vec<Obs>,
    anchors: usize,
    tie_ids: Vec<(i64, (usize, usize))>,
}

impl Evidence {
    /// The anchors and ties among `sightings` of the rows `rows`.
    fn of(rows: &[(usize, f64, f64)], sightings: &[Sighting], sigma_survey_m: f64) -> Self {
        let index = |row: usize| rows.iter().position(|r| r.0 == row);
        let mut obs = Vec::new();
        let mut tie_ids = Vec::new();
        for s in sightings {
            let Some(k) = index(s.row) else { continue };
            let sigma = anchor_sigma_m(s, sigma_survey_m);
            obs.push(Obs {
                a: (k, s.east_m, s.north_m),
                b: None,
                target: (s.survey_east_m, s.survey_north_m),
                sigma_m: sigma,
            });
        }
        let anchors = obs.len();
        for (i, j) in tie_pairs(sightings) {
            let (s, t) = (&sightings[i], &sightings[j]);
            let (Some(ka), Some(kb)) = (index(s.row), index(t.row)) else { continue };
            obs.push(Obs {
                a: (ka, s.east_m, s.north_m),
                b: Some((kb, t.east_m, t.north_m)),
                target: (0.0, 0.0),
                sigma_m: tie_sigma_m(s, t),
            });
            tie_ids.push((s.id, (s.row.min(t.row), s.row.max(t.row))));
        }
        Evidence { obs, anchors, tie_ids }
    }

    /// Which of `rows` rows may rotate: those whose targets spread along the row.
    fn rotatable(&self, rows: usize) -> Vec<bool> {
        (0..rows)
            .map(|k| {
                let pts: Vec<(f64, f64)> = self
                    .obs
                    .iter()
                    .flat_map(|o| [Some(o.a), o.b].into_iter().flatten())
                    .filter(|p| p.0 == k)
                    .map(|p| (p.1, p.2))
                    .collect();
                let spread =
                    pts.iter().flat_map(|a| pts.iter().map(move |b| (a.0 - b.0).hypot(a.1 - b.1))).fold(0.0, f64::max);
                pts.len() >= 3 && spread >= MIN_ROTATION_SPREAD_M
            })
            .collect()
    }
}

/// The correction model of the rows: x holds (east, north, rotation) per row.
struct Model<'a> {
    rows: &'a [(usize, f64, f64)],
    rotate: Vec<bool>,
}

impl Model<'_> {
    fn correction(&self, x: &DVector<f64>, k: usize) -> RowCorrection {
        RowCorrection {
            row: self.rows[k].0,
            east_m: x[3 * k],
            north_m: x[3 * k + 1],
            rotation_rad: x[3 * k + 2],
            centre_east_m: self.rows[k].1,
            centre_north_m: self.rows[k].2,
            rotation_estimated: self.rotate[k],
        }
    }

    fn residual(&self, x: &DVector<f64>, o: &Obs) -> (f64, f64) {
        let (ea, na) = self.correction(x, o.a.0).apply(o.a.1, o.a.2);
        match o.b {
            Some(b) => {
                let (eb, nb) = self.correction(x, b.0).apply(b.1, b.2);
                (ea - eb, na - nb)
            }
            None => (ea - o.target.0, na - o.target.1),
        }
    }

    /// The normal equations of the kept observations with the priors.
    fn normal_equations(&self, obs: &[Obs], keep: &[bool]) -> (DMatrix<f64>, DVector<f64>) {
        let m = 3 * self.rows.len();
        let mut ntn = DMatrix::<f64>::zeros(m, m);
        let mut ntr = DVector::<f64>::zeros(m);
        for k in 0..self.rows.len() {
            ntn[(3 * k, 3 * k)] += PRIOR_OFFSET_M.powi(-2);
            ntn[(3 * k + 1, 3 * k + 1)] += PRIOR_OFFSET_M.powi(-2);
            let rot_prior = if self.rotate[k] { PRIOR_ROTATION_RAD } else { 1e-9 };
            ntn[(3 * k + 2, 3 * k + 2)] += rot_prior.powi(-2);
        }
        // The model is linear in x: residual(x) = residual(0) + J x, J from unit steps.
        let zero = DVector::<f64>::zeros(m);
        for (o, _) in obs.iter().zip(keep).filter(|(_, k)| **k) {
            let r0 = self.residual(&zero, o);
            let w = o.sigma_m.powi(-2);
            for axis in 0..2 {
                let mut j = Vec::new();
                let cols: Vec<usize> =
                    [Some(o.a.0), o.b.map(|b| b.0)].into_iter().flatten().flat_map(|k| 3 * k..3 * k + 3).collect();
                for &c in &cols {
                    let mut e = zero.clone();
                    e[c] = 1.0;
                    let r = self.residual(&e, o);
                    j.push((c, if axis == 0 { r.0 - r0.0 } else { r.1 - r0.1 }));
                }
                let r0a = if axis == 0 { r0.0 } else { r0.1 };
                for &(c1, v1) in &j {
                    ntr[c1] -= w * v1 * r0a;
                    for &(c2, v2) in &j {
                        ntn[(c1, c2)] += w * v1 * v2;
                    }
                }
            }
        }
        (ntn, ntr)
    }

    /// The least-squares corrections, outliers rejected (`keep`) and the fit repeated, at most
    /// four rounds; a round whose normal equations do not factor keeps the previous solution.
    fn fit(&self, obs: &[Obs], keep: &mut [bool]) -> DVector<f64> {
        let mut x = DVector::<f64>::zeros(3 * self.rows.len());
        for _round in 0..4 {
            let (ntn, ntr) = self.normal_equations(obs, keep);
            let Some(ch) = ntn.cholesky() else { break };
            x = ch.solve(&ntr);
            let distances: Vec<f64> = obs
                .iter()
                .map(|o| {
                    let r = self.residual(&x, o);
                    r.0.hypot(r.1)
                })
                .collect();
            let changed = reject_outliers(&distances, keep);
            if !changed {
                break;
            }
        }
        x
    }

    /// The corrections of `x` and the figures at the ties and anchors.
    fn summary(&self, evidence: &Evidence, keep: &[bool], x: &DVector<f64>, pixel_m: f64) -> Alignment {
        let (obs, anchors) = (&evidence.obs, evidence.anchors);
        let corrections: Vec<RowCorrection> = (0..self.rows.len()).map(|k| self.correction(x, k)).collect();
        let zero = DVector::<f64>::zeros(3 * self.rows.len());
        let ties: Vec<TiePoint> = obs[anchors..]
            .iter()
            .zip(&keep[anchors..])
            .zip(&evidence.tie_ids)
            .map(|((o, k), (id, rows))| {
                let (b, a) = (self.residual(&zero, o), self.residual(x, o));
                TiePoint { id: *id, rows: *rows, before_m: b.0.hypot(b.1), after_m: a.0.hypot(a.1), rejected: !k }
            })
            .collect();
        let accepted: Vec<&TiePoint> = ties.iter().filter(|t| !t.rejected).collect();
        let rms = |v: &mut dyn Iterator<Item = f64>| {
            let (s, n) = v.fold((0.0, 0usize), |(s, n), d| (s + d * d, n + 1));
            (n > 0).then(|| (s / n as f64).sqrt())
        };
        let anchor_res: Vec<f64> = obs[..anchors]
            .iter()
            .zip(&keep[..anchors])
            .filter(|(_, k)| **k)
            .map(|(o, _)| {
                let r = self.residual(x, o);
                r.0.hypot(r.1)
            })
            .collect();
        Alignment {
            corrections,
            anchors,
            rejected_anchors: keep[..anchors].iter().filter(|k| !**k).count(),
            tie_rms_before_px: rms(&mut accepted.iter().map(|t| t.before_m / pixel_m)),
            tie_rms_after_px: rms(&mut accepted.iter().map(|t| t.after_m / pixel_m)),
            tie_max_after_px: accepted.iter().map(|t| t.after_m / pixel_m).reduce(f64::max),
            anchor_rms_after_m: rms(&mut anchor_res.into_iter()),
            ties,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sighting(id: i64, row: usize, e: f64, n: f64, se: f64, sn: f64) -> Sighting {
        Sighting {
            id,
            row,
            time_s: 0.0,
            line: 0.0,
            sample: 0.0,
            depression_deg: 45.0,
            range_m: 200.0,
            sigma_range_m: 0.1,
            east_m: e,
            north_m: n,
            residual_e_m: e - se,
            residual_n_m: n - sn,
            survey_range_m: 200.0,
            sigma_e_m: 0.03,
            sigma_n_m: 0.03,
            survey_east_m: se,
            survey_north_m: sn,
        }
    }

    /// Two rows, one shifted by (0.4, −0.3) m and one by nothing, sharing three border targets,
    /// plus a gross outlier: the shift is recovered and the outlier rejected.
    #[test]
    fn a_shifted_row_is_brought_back_and_an_outlier_rejected() {
        let mut s = Vec::new();
        for (id, e) in [(1, 0.0), (2, 1000.0), (3, 2000.0)] {
            s.push(sighting(id, 1, e, 0.0, e, 0.0));
            s.push(sighting(id, 2, e + 0.4, -0.3, e, 0.0));
        }
        s.push(sighting(9, 2, 500.0 + 5.0, 100.0, 500.0, 100.0));
        let a = align(&[(1, 1000.0, 140.0), (2, 1000.0, -140.0)], &s, 0.05, 1.0);
        let c = a.corrections[1];
        assert!((c.east_m + 0.4).abs() < 0.01 && (c.north_m - 0.3).abs() < 0.01, "{a:?}");
        assert!(a.tie_rms_before_px.unwrap() > 0.49 && a.tie_rms_after_px.unwrap() < 0.01, "{a:?}");
        assert_eq!(a.rejected_anchors, 1);
    }
}
