//! The forward Kalman filter (Joseph form) and the fixed-interval Rauch–Tung–Striebel smoother.
//!
//! Convention (the contract's): x0, P0 are at k = 0; step k = 1..K predicts with Φ, Qd and then
//! updates with z_k, using only the components of z_k that are present (an empty row only
//! predicts). The gain comes from a Cholesky solve with the innovation covariance S — never an
//! inverse — and the covariance update is Joseph's, (I − KH) P (I − KH)ᴴ + K R Kᴴ, evaluated in
//! O(n²m) as A = P − K(HP), P⁺ = A − (AHᴴ)Kᴴ + KRKᴴ, then symmetrized. The smoother's gain
//! C_k = P_k|k Φᴴ P_k+1|k⁻¹ is also a Cholesky solve. A factorization that fails names its step.
//!
//! Must not: store more than the filter needs for the smoother, or skip symmetrization.

use nalgebra::{DMatrix, DVector};

use super::linalg::{
    adjoint, cholesky, cholesky_into, cholesky_solve, cholesky_solve_right, cholesky_solve_right_in_place,
    congruence_hermitian_into, hermitian_part_in_place, mul, mul_adj, mul_into, mul_vec,
};
use super::model::Discrete;
use super::scalar::Scalar;
use super::KfError;

/// A mean and its covariance.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate<T: Scalar> {
    pub x: DVector<T>,
    pub p: DMatrix<T>,
}

/// Everything the forward pass produced, one entry per step k = 1..K. The estimates are kept
/// compactly — states and the lower triangles of the (exactly Hermitian) covariances in four
/// contiguous arrays — and unpacked on demand, so a long run costs ≈ 60 % of the memory of
/// full matrices and no per-step allocation.
#[derive(Debug, Clone)]
pub struct FilterRun<T: Scalar> {
    n: usize,
    predicted_x: Vec<T>,
    predicted_p: Vec<T>,
    filtered_x: Vec<T>,
    filtered_p: Vec<T>,
    /// Normalized innovation squared yᴴS⁻¹y, and the number of components used, per step.
    pub nis: Vec<Option<(f64, usize)>>,
}

/// Which of the two stored estimates of a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stored {
    Predicted,
    Filtered,
}

impl<T: Scalar> FilterRun<T> {
    fn with_capacity(n: usize, steps: usize) -> Self {
        let tri = n * (n + 1) / 2;
        FilterRun {
            n,
            predicted_x: Vec::with_capacity(steps * n),
            predicted_p: Vec::with_capacity(steps * tri),
            filtered_x: Vec::with_capacity(steps * n),
            filtered_p: Vec::with_capacity(steps * tri),
            nis: Vec::with_capacity(steps),
        }
    }

    fn push(&mut self, predicted: &Estimate<T>, filtered: &Estimate<T>, nis: Option<(f64, usize)>) {
        let n = self.n;
        for (xs, ps, e) in [
            (&mut self.predicted_x, &mut self.predicted_p, predicted),
            (&mut self.filtered_x, &mut self.filtered_p, filtered),
        ] {
            xs.extend_from_slice(e.x.as_slice());
            let p = e.p.as_slice();
            for j in 0..n {
                ps.extend_from_slice(&p[j * n + j..(j + 1) * n]);
            }
        }
        self.nis.push(nis);
    }

    /// Number of steps K.
    pub fn len(&self) -> usize {
        self.nis.len()
    }

    /// True for a run of no steps.
    pub fn is_empty(&self) -> bool {
        self.nis.is_empty()
    }

    /// Unpacks the estimate of step index `k` (0-based, step k + 1) into `out` (n, n×n).
    pub fn load_into(&self, which: Stored, k: usize, out: &mut Estimate<T>) {
        let n = self.n;
        let tri = n * (n + 1) / 2;
        let (xs, ps) = match which {
            Stored::Predicted => (&self.predicted_x, &self.predicted_p),
            Stored::Filtered => (&self.filtered_x, &self.filtered_p),
        };
        out.x.as_mut_slice().copy_from_slice(&xs[k * n..(k + 1) * n]);
        let src = &ps[k * tri..(k + 1) * tri];
        let dst = out.p.as_mut_slice();
        let mut idx = 0;
        for j in 0..n {
            for i in j..n {
                let v = src[idx];
                dst[j * n + i] = v;
                if i != j {
                    dst[i * n + j] = v.conjugate();
                }
                idx += 1;
            }
        }
    }

    /// The estimate of step index `k` (0-based).
    pub fn at(&self, which: Stored, k: usize) -> Estimate<T> {
        let mut e = Estimate { x: DVector::zeros(self.n), p: DMatrix::zeros(self.n, self.n) };
        self.load_into(which, k, &mut e);
        e
    }

    /// Every predicted estimate x(k|k−1), P(k|k−1), k = 1..K.
    pub fn predicted(&self) -> Vec<Estimate<T>> {
        (0..self.len()).map(|k| self.at(Stored::Predicted, k)).collect()
    }

    /// Every filtered estimate x(k|k), P(k|k), k = 1..K.
    pub fn filtered(&self) -> Vec<Estimate<T>> {
        (0..self.len()).map(|k| self.at(Stored::Filtered, k)).collect()
    }
}

/// One time update: x⁻ = Φx, P⁻ = ΦPΦᴴ + Qd (exactly Hermitian: ΦPΦᴴ is formed that way and
/// Qd is Hermitian).
pub fn predict<T: Scalar>(sys: &Discrete<T>, prior: &Estimate<T>) -> Estimate<T> {
    let mut scratch = DMatrix::<T>::zeros(sys.phi.nrows(), prior.p.ncols());
    predict_with(sys, prior, &mut scratch)
}

/// [`predict`] with caller-owned scratch (n×n) for Φ·P.
pub fn predict_with<T: Scalar>(sys: &Discrete<T>, prior: &Estimate<T>, scratch: &mut DMatrix<T>) -> Estimate<T> {
    let n = sys.phi.nrows();
    let x = mul_vec(&sys.phi, &prior.x);
    let mut p = DMatrix::<T>::zeros(n, n);
    congruence_hermitian_into(&mut p, &sys.phi, &prior.p, scratch);
    p += &sys.qd;
    Estimate { x, p }
}

/// One measurement update with the present components `z[i] = Some(..)`.
/// Returns the updated estimate and (NIS, components used) when anything was present.
pub fn update<T: Scalar>(
    sys: &Discrete<T>,
    step: usize,
    pred: &Estimate<T>,
    z: &[Option<T>],
) -> Result<(Estimate<T>, Option<(f64, usize)>), KfError> {
    let present = z.iter().filter(|v| v.is_some()).count();
    if present == 0 {
        return Ok((pred.clone(), None));
    }
    if present == z.len() {
        let zs = DVector::from_iterator(z.len(), z.iter().map(|v| v.expect("present")));
        return update_with(step, pred, &sys.h, &sys.r, &zs);
    }
    let idx: Vec<usize> = z.iter().enumerate().filter_map(|(i, v)| v.map(|_| i)).collect();
    let n = pred.x.len();
    let ms = idx.len();
    let h = DMatrix::from_fn(ms, n, |r, c| sys.h[(idx[r], c)]);
    let r = DMatrix::from_fn(ms, ms, |a, b| sys.r[(idx[a], idx[b])]);
    let zs = DVector::from_iterator(ms, idx.iter().map(|&i| z[i].expect("present")));
    update_with(step, pred, &h, &r, &zs)
}

/// Measurement update with an explicit (H, R, z) — also used by the tape smoother.
pub fn update_with<T: Scalar>(
    step: usize,
    pred: &Estimate<T>,
    h: &DMatrix<T>,
    r: &DMatrix<T>,
    z: &DVector<T>,
) -> Result<(Estimate<T>, Option<(f64, usize)>), KfError> {
    let ms = z.len();
    let y = z - mul_vec(h, &pred.x);
    let pht = mul_adj(&pred.p, h); // P Hᴴ, n×m
    let mut s = mul(h, &pht) + r;
    hermitian_part_in_place(&mut s);
    let l = cholesky(&s, 0.0).map_err(|f| KfError::Factorization {
        step,
        what: "innovation covariance S = H P Hᴴ + R",
        index: f.index,
        pivot: f.pivot,
    })?;
    let k = cholesky_solve_right(&l, &pht); // K = P Hᴴ S⁻¹
    let x = &pred.x + mul_vec(&k, &y);
    // Joseph: A = (I − KH)P = P − K(PHᴴ)ᴴ; P⁺ = A(I − KH)ᴴ + KRKᴴ = A − (AHᴴ − KR)Kᴴ.
    let a = &pred.p - mul_adj(&k, &pht);
    let mut p = &a - mul_adj(&(mul_adj(&a, h) - mul(&k, r)), &k);
    hermitian_part_in_place(&mut p);
    let s_inv_y = cholesky_solve(&l, &DMatrix::from_column_slice(ms, 1, y.as_slice()));
    let nis = y.iter().zip(s_inv_y.iter()).map(|(a, b)| (a.conjugate() * *b).real()).sum::<f64>();
    Ok((Estimate { x, p }, Some((nis, ms))))
}

/// Runs the forward filter over `z` (one row per step k = 1..K).
pub fn forward<T: Scalar>(
    sys: &Discrete<T>,
    x0: &DVector<T>,
    p0: &DMatrix<T>,
    z: &[Vec<Option<T>>],
) -> Result<FilterRun<T>, KfError> {
    let mut prior = Estimate { x: x0.clone(), p: p0.clone() };
    let mut run = FilterRun::with_capacity(x0.len(), z.len());
    let mut scratch = DMatrix::<T>::zeros(x0.len(), x0.len());
    for (k0, zk) in z.iter().enumerate() {
        let pred = predict_with(sys, &prior, &mut scratch);
        let (post, nis) = update(sys, k0 + 1, &pred, zk)?;
        run.push(&pred, &post, nis);
        prior = post;
    }
    Ok(run)
}

/// Scratch space of the smoother's backward step, so the backward pass allocates only what it
/// returns.
#[derive(Debug, Clone)]
pub struct RtsWorkspace<T: Scalar> {
    phi_adj: DMatrix<T>,
    l: DMatrix<T>,
    c: DMatrix<T>,
    diff: DMatrix<T>,
    scratch: DMatrix<T>,
}

impl<T: Scalar> RtsWorkspace<T> {
    /// Workspace for transition matrix Φ (its adjoint is formed once here).
    pub fn new(phi: &DMatrix<T>) -> Self {
        let n = phi.nrows();
        let z = || DMatrix::<T>::zeros(n, n);
        RtsWorkspace { phi_adj: adjoint(phi), l: z(), c: z(), diff: z(), scratch: z() }
    }

    /// Uses a new Φ (for time-varying models) without reallocating.
    pub fn set_phi(&mut self, phi: &DMatrix<T>) {
        let n = phi.nrows();
        for j in 0..n {
            for i in 0..n {
                self.phi_adj[(i, j)] = phi[(j, i)].conjugate();
            }
        }
    }

    /// The backward step from k+1 to k: x_k|K, P_k|K from the filtered estimate at k and the
    /// predicted and smoothed estimates at k+1. C = P_k|k Φᴴ P_k+1|k⁻¹ (a right Cholesky solve),
    /// x = x_k|k + C(x_k+1|K − x_k+1|k), P = P_k|k + C(P_k+1|K − P_k+1|k)Cᴴ (exactly Hermitian).
    pub fn step(
        &mut self,
        step: usize,
        filtered: &Estimate<T>,
        predicted_next: &Estimate<T>,
        smoothed_next: &Estimate<T>,
    ) -> Result<Estimate<T>, KfError> {
        let n = filtered.x.len();
        cholesky_into(&mut self.l, &predicted_next.p, 0.0, false).map_err(|f| KfError::Factorization {
            step,
            what: "predicted covariance P(k+1|k) in the smoother gain",
            index: f.index,
            pivot: f.pivot,
        })?;
        mul_into(&mut self.c, &filtered.p, &self.phi_adj);
        cholesky_solve_right_in_place(&self.l, &mut self.c);
        self.diff.copy_from(&smoothed_next.p);
        self.diff -= &predicted_next.p;
        let mut p = DMatrix::<T>::zeros(n, n);
        congruence_hermitian_into(&mut p, &self.c, &self.diff, &mut self.scratch);
        p += &filtered.p;
        let x = &filtered.x + mul_vec(&self.c, &(&smoothed_next.x - &predicted_next.x));
        Ok(Estimate { x, p })
    }
}

/// Fixed-interval RTS smoother over a forward run: x_k|K, P_k|K for k = 1..K.
pub fn smooth<T: Scalar>(sys: &Discrete<T>, run: &FilterRun<T>) -> Result<Vec<Estimate<T>>, KfError> {
    let kk = run.len();
    let mut out: Vec<Estimate<T>> = Vec::with_capacity(kk);
    if kk == 0 {
        return Ok(out);
    }
    out.push(run.at(Stored::Filtered, kk - 1));
    let mut ws = RtsWorkspace::new(&sys.phi);
    let mut filtered = run.at(Stored::Filtered, 0);
    let mut predicted_next = run.at(Stored::Predicted, 0);
    for k in (0..kk - 1).rev() {
        run.load_into(Stored::Filtered, k, &mut filtered);
        run.load_into(Stored::Predicted, k + 1, &mut predicted_next);
        let next = out.last().expect("non-empty");
        let s = ws.step(k + 1, &filtered, &predicted_next, next)?;
        out.push(s);
    }
    out.reverse();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scalar_system() -> Discrete<f64> {
        Discrete {
            dt_s: 1.0,
            phi: DMatrix::from_element(1, 1, 0.9),
            qd: DMatrix::from_element(1, 1, 0.5),
            h: DMatrix::from_element(1, 1, 1.0),
            r: DMatrix::from_element(1, 1, 2.0),
        }
    }

    #[test]
    fn scalar_update_matches_textbook() {
        let sys = scalar_system();
        let prior = Estimate { x: DVector::from_element(1, 1.0), p: DMatrix::from_element(1, 1, 3.0) };
        let pred = predict(&sys, &prior);
        let pp = 0.81 * 3.0 + 0.5;
        assert!((pred.p[(0, 0)] - pp).abs() < 1e-15);
        let (post, nis) = update(&sys, 1, &pred, &[Some(2.0)]).unwrap();
        let k = pp / (pp + 2.0);
        assert!((post.x[0] - (0.9 + k * (2.0 - 0.9))).abs() < 1e-15);
        assert!((post.p[(0, 0)] - (1.0 - k) * pp).abs() < 1e-14);
        let (nis, m) = nis.unwrap();
        assert_eq!(m, 1);
        assert!((nis - (1.1f64 * 1.1) / (pp + 2.0)).abs() < 1e-14);
    }

    #[test]
    fn empty_row_only_predicts() {
        let sys = scalar_system();
        let prior = Estimate { x: DVector::from_element(1, 1.0), p: DMatrix::from_element(1, 1, 3.0) };
        let pred = predict(&sys, &prior);
        let (post, nis) = update(&sys, 1, &pred, &[None]).unwrap();
        assert_eq!(post, pred);
        assert!(nis.is_none());
    }

    #[test]
    fn failed_factorization_names_the_step() {
        let mut sys = scalar_system();
        sys.r[(0, 0)] = -10.0;
        let z = vec![vec![Some(1.0)]; 3];
        let e = forward(&sys, &DVector::zeros(1), &DMatrix::from_element(1, 1, 1.0), &z).unwrap_err();
        assert!(e.to_string().contains("step 1"), "{e}");
    }
}
