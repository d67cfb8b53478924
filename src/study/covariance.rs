//! Covariance-only Kalman propagation for the 12-state model on the stack: the time update
//! P ← Φ P Φᵀ + Qd and the Joseph-form measurement update, with no allocation in the loop.
//!
//! The study needs only P (a covariance analysis: the estimate is irrelevant). The update is
//! the toolkit's (`kf::filter::update_with`) specialised to fixed sizes: S = H P Hᵀ + R is
//! Cholesky-factored (nalgebra), Kᵀ = S⁻¹ H P by a solve (never an inverse), then
//! P⁺ = A − (A Hᵀ) Kᵀ + K R Kᵀ with A = P − K H P, symmetrized. Must not: decide fix times.

use nalgebra::{Cholesky, SMatrix};

use crate::ins::state::N12;
use crate::kf::discretize::discretize;
use crate::kf::expm::Method;

use super::mission::Segment;
use super::StudyError;
use crate::ins::ErrorModel;

/// A 12×12 matrix on the stack.
pub type Mat12 = SMatrix<f64, N12, N12>;

/// Φ and Qd of one segment for one step.
#[derive(Debug, Clone, Copy)]
pub struct Transition {
    pub phi: Mat12,
    pub qd: Mat12,
}

/// Φ and Qd (Van Loan, Padé) for every segment, step `dt_s`, with the ARW scaled by
/// `arw_amplitude_scale` (1 for the specification).
pub fn transitions(
    model: &ErrorModel,
    segments: &[Segment],
    dt_s: f64,
    arw_amplitude_scale: f64,
) -> Result<Vec<Transition>, StudyError> {
    let (g, qc) = model.noise();
    let qc = qc * (arw_amplitude_scale * arw_amplitude_scale);
    segments
        .iter()
        .map(|s| {
            let f = model.f(&s.point)?;
            let d = discretize(&f, &g, &qc, dt_s, Method::Pade).map_err(|e| StudyError::Numerics {
                what: format!("discretizing a {:?} segment", s.phase),
                message: e.to_string(),
            })?;
            Ok(Transition {
                phi: Mat12::from_column_slice(d.phi.as_slice()),
                qd: Mat12::from_column_slice(d.qd.as_slice()),
            })
        })
        .collect()
}

/// Time update in place.
#[inline]
pub fn predict(p: &mut Mat12, t: &Transition) {
    let phi_p = t.phi * *p;
    *p = phi_p * t.phi.transpose() + t.qd;
    symmetrize(p);
}

/// The innovation covariance was not positive definite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NotPositiveDefinite;

/// Joseph-form update of P with an M-row measurement (H, R), in place.
pub fn update<const M: usize>(
    p: &mut Mat12,
    h: &SMatrix<f64, M, N12>,
    r: &SMatrix<f64, M, M>,
) -> Result<(), NotPositiveDefinite> {
    let pht: SMatrix<f64, N12, M> = *p * h.transpose();
    let mut s = h * pht + r;
    s = (s + s.transpose()) * 0.5;
    let chol = Cholesky::new(s).ok_or(NotPositiveDefinite)?;
    let kt: SMatrix<f64, M, N12> = chol.solve(&pht.transpose());
    let k = kt.transpose();
    let a = *p - k * pht.transpose();
    *p = a - (a * h.transpose()) * kt + k * r * kt;
    symmetrize(p);
    Ok(())
}

fn symmetrize(p: &mut Mat12) {
    for j in 0..N12 {
        for i in 0..j {
            let v = 0.5 * (p[(i, j)] + p[(j, i)]);
            p[(i, j)] = v;
            p[(j, i)] = v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kf::filter::{update_with, Estimate};
    use nalgebra::{DMatrix, DVector};

    #[test]
    fn fixed_size_update_matches_the_toolkit() {
        let a = Mat12::from_fn(|i, j| ((i * 12 + j) as f64 * 0.31).sin());
        let p = a * a.transpose() + Mat12::identity();
        let h = SMatrix::<f64, 2, 12>::from_fn(|i, j| if j == i || j == i + 5 { 1.0 } else { 0.0 });
        let r = SMatrix::<f64, 2, 2>::new(0.5, 0.1, 0.1, 0.7);
        let mut mine = p;
        update(&mut mine, &h, &r).unwrap();
        let pred = Estimate { x: DVector::zeros(12), p: DMatrix::from_column_slice(12, 12, p.as_slice()) };
        let (post, _) = update_with(
            1,
            &pred,
            &DMatrix::from_column_slice(2, 12, h.as_slice()),
            &DMatrix::from_column_slice(2, 2, r.as_slice()),
            &DVector::zeros(2),
        )
        .unwrap();
        let diff = (DMatrix::from_column_slice(12, 12, mine.as_slice()) - post.p).amax();
        assert!(diff < 1e-12, "{diff}");
    }
}
