//! The retroreflector disc fitted to the samples around a blob: every sample's footprint on
//! the ground (a parallelogram: across, half-way to the neighbouring samples' ground points;
//! along, the ray tilted by ±ifov/2) and its observed disc coverage (DN above the local
//! background over the disc's radiance above it; a saturated sample only says "at least the
//! saturating coverage"). The centre and radius minimise the coverage misfit by damped
//! Gauss–Newton (Levenberg–Marquardt), and the centre's standard error along any horizontal
//! direction comes from the fit's residual variance and the Cholesky factor of JᵀJ.
//!
//! This replaces a chord-end circle fit, which ignored the along-track partly lit lines and
//! the unequal footprints on either side of a disc near the swath edge (0.18 m RMS on a 4-row
//! simulated tape, residuals up to 0.46 m at the edge). Must not: see the image (it gets
//! coverages), or form an explicit inverse.

use nalgebra::{Cholesky, Matrix3, Vector2, Vector3};

/// One sample's footprint in local ground coordinates (m, east/north from the blob's first
/// guess) and what it says about the disc.
#[derive(Debug, Clone, Copy)]
pub struct FootprintObs {
    pub centre_m: [f64; 2],
    pub across_m: [f64; 2],
    pub along_m: [f64; 2],
    /// Observed coverage (unsaturated), or the coverage at which the sample saturates.
    pub coverage: f64,
    pub saturated: bool,
}

/// Subsamples per footprint side in the coverage model.
const SUB: usize = 12;

/// Fraction of a footprint a disc covers, with a soft edge one subsample wide so that the
/// fit sees a smooth function of the centre and radius.
pub fn coverage(o: &FootprintObs, centre_m: [f64; 2], radius_m: f64) -> f64 {
    let size = 0.5 * (o.across_m[0].hypot(o.across_m[1]) + o.along_m[0].hypot(o.along_m[1]));
    let soft_m = size / SUB as f64;
    let mut sum = 0.0;
    for a in 0..SUB {
        let fa = (a as f64 + 0.5) / SUB as f64 - 0.5;
        for b in 0..SUB {
            let fb = (b as f64 + 0.5) / SUB as f64 - 0.5;
            let e = o.centre_m[0] + fa * o.across_m[0] + fb * o.along_m[0] - centre_m[0];
            let n = o.centre_m[1] + fa * o.across_m[1] + fb * o.along_m[1] - centre_m[1];
            sum += ((radius_m - e.hypot(n)) / soft_m + 0.5).clamp(0.0, 1.0);
        }
    }
    sum / (SUB * SUB) as f64
}

fn residual(o: &FootprintObs, p: &Vector3<f64>) -> f64 {
    let f = coverage(o, [p[0], p[1]], p[2]);
    if o.saturated {
        (f - o.coverage).min(0.0)
    } else {
        f - o.coverage
    }
}

/// The fitted disc: centre (local m), radius, and what is needed for standard errors.
#[derive(Debug, Clone)]
pub struct DiscFit {
    pub centre_m: [f64; 2],
    // The fitted radius and misfit are the fit's diagnostics: the tests and Debug read them.
    #[cfg_attr(not(test), allow(dead_code))]
    pub radius_m: f64,
    normal: Cholesky<f64, nalgebra::U3>,
    variance: f64,
}

impl DiscFit {
    /// Standard error of the centre along the unit horizontal direction `u`, m.
    pub fn sigma_along_m(&self, u: [f64; 2]) -> f64 {
        // var(uᵀc) = s² uᵀ (JᵀJ)⁻¹ u = s² |L⁻¹ u|², by a triangular solve.
        let mut v = Vector3::new(u[0], u[1], 0.0);
        self.normal.l().solve_lower_triangular_mut(&mut v);
        (self.variance * v.norm_squared()).sqrt()
    }
}

/// Fits a disc to the footprints, from a first guess of centre and radius.
pub fn fit_disc(obs: &[FootprintObs], centre_m: [f64; 2], radius_m: f64) -> Option<DiscFit> {
    if obs.len() < 4 {
        return None;
    }
    let mut p = Vector3::new(centre_m[0], centre_m[1], radius_m);
    let cost = |p: &Vector3<f64>| obs.iter().map(|o| residual(o, p).powi(2)).sum::<f64>();
    let mut c = cost(&p);
    let mut lambda = 1e-3;
    let step_m = 1e-3;
    let jacobian = |p: &Vector3<f64>| -> (Matrix3<f64>, Vector3<f64>) {
        let mut jtj = Matrix3::zeros();
        let mut jtr = Vector3::zeros();
        for o in obs {
            let r = residual(o, p);
            let mut j = Vector3::zeros();
            for k in 0..3 {
                let mut hi = *p;
                let mut lo = *p;
                hi[k] += step_m;
                lo[k] -= step_m;
                j[k] = (residual(o, &hi) - residual(o, &lo)) / (2.0 * step_m);
            }
            jtj += j * j.transpose();
            jtr += j * r;
        }
        (jtj, jtr)
    };
    for _ in 0..40 {
        let (jtj, jtr) = jacobian(&p);
        let mut accepted = false;
        let mut converged = false;
        for _ in 0..8 {
            let damped = jtj + Matrix3::from_diagonal(&jtj.diagonal().map(|d| d.max(1e-9) * lambda));
            let Some(ch) = damped.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let dp = ch.solve(&(-jtr));
            let q = p + dp;
            let cq = cost(&q);
            if cq <= c && q[2] > 0.1 {
                converged = dp.norm() < 1e-5;
                p = q;
                c = cq;
                lambda = (lambda * 0.3).max(1e-7);
                accepted = true;
                break;
            }
            lambda *= 10.0;
        }
        if !accepted || converged {
            break;
        }
    }
    let (jtj, _) = jacobian(&p);
    // A direction the coverages do not constrain at all gets a negligible ridge, not a failure.
    let ridge = 1e-12 * jtj.trace().max(1e-12);
    let normal = (jtj + Matrix3::identity() * ridge).cholesky()?;
    let dof = (obs.len() as f64 - 3.0).max(1.0);
    let variance = c / dof;
    Some(DiscFit { centre_m: [p[0], p[1]], radius_m: p[2], normal, variance })
}

/// The unit vector of a horizontal direction, or east when it has no length.
pub fn unit(v: [f64; 2]) -> [f64; 2] {
    let u = Vector2::new(v[0], v[1]);
    let n = u.norm();
    if n > 0.0 {
        [u.x / n, u.y / n]
    } else {
        [1.0, 0.0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A synthetic disc seen by a grid of unequal footprints (as near the swath edge): the fit
    /// recovers the centre to millimetres from exact coverages.
    #[test]
    fn fit_recovers_the_disc_from_exact_coverages() {
        let truth = ([0.31, -0.22], 1.75);
        let mut obs = Vec::new();
        for l in -3..=3 {
            let mut e = -4.0;
            for s in 0..7 {
                let w = 1.0 + 0.12 * s as f64; // footprints widen towards one side
                let o = FootprintObs {
                    centre_m: [l as f64 * 1.0, e + w / 2.0],
                    across_m: [0.0, w],
                    along_m: [1.2, 0.0],
                    coverage: 0.0,
                    saturated: false,
                };
                e += w;
                let f = coverage(&o, truth.0, truth.1);
                let sat = f > 1.0 / 3.0;
                obs.push(FootprintObs { coverage: if sat { 1.0 / 3.0 } else { f }, saturated: sat, ..o });
            }
        }
        let fit = fit_disc(&obs, [0.0, 0.0], 1.5).unwrap();
        let d = (fit.centre_m[0] - truth.0[0]).hypot(fit.centre_m[1] - truth.0[1]);
        assert!(d < 0.005, "{fit:?}");
        assert!((fit.radius_m - truth.1).abs() < 0.01, "{fit:?}");
        assert!(fit.sigma_along_m([0.0, 1.0]).is_finite());
    }
}
