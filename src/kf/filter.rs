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
    adjoint, cholesky_into, cholesky_solve_in_place, cholesky_solve_right_in_place, congruence_hermitian_into,
    hermitian_part_in_place, mul_adj_into, mul_into, mul_vec_into,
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

impl<T: Scalar> Estimate<T> {
    /// Zero mean and covariance of `n` states (a buffer to be filled).
    pub fn zeros(n: usize) -> Self {
        Estimate { x: DVector::zeros(n), p: DMatrix::zeros(n, n) }
    }
}

/// Everything the forward pass produced, one entry per step k = 1..K. The filtered estimates
/// are kept compactly — states and the lower triangles of the (exactly Hermitian) covariances in
/// two contiguous arrays — and unpacked on demand; a predicted estimate is the prediction of
/// the filtered one before it (or of x0, P0), recomputed with the same arithmetic when asked
/// for, so it is the forward pass's to the bit. A long run costs ≈ 30 % of the memory of full
/// predicted and filtered matrices, and no per-step allocation.
#[derive(Debug, Clone)]
pub struct FilterRun<T: Scalar> {
    n: usize,
    /// The system the run was filtered with (its Φ and Qd predict).
    sys: Discrete<T>,
    /// The estimate at k = 0, before the first prediction.
    initial: Estimate<T>,
    filtered_x: Vec<T>,
    filtered_p: Vec<T>,
    /// Normalized innovation squared yᴴS⁻¹y, and the number of components used, per step.
    pub nis: Vec<Option<(f64, usize)>>,
}

/// Asks the kernel to back a large buffer with transparent huge pages (Linux, where THP is in
/// `madvise` mode): a long run stores hundreds of MB that are written once and read once, and
/// with 4 KiB pages half the time of `kf run` went to page faults and TLB misses (100,000 steps
/// of 12 states: 0.72 s → 0.35 s, examples/kf_run_speed). Advice only: nothing changes when the
/// kernel declines.
fn advise_huge_pages<T>(v: &Vec<T>) {
    #[cfg(target_os = "linux")]
    {
        const PAGE: usize = 4096;
        let bytes = v.capacity() * std::mem::size_of::<T>();
        if bytes < (4 << 20) {
            return;
        }
        let start = v.as_ptr() as usize;
        let aligned = start.next_multiple_of(PAGE);
        let len = (start + bytes).saturating_sub(aligned) / PAGE * PAGE;
        // SAFETY: [aligned, aligned + len) lies inside the vector's own allocation, page-aligned;
        // MADV_HUGEPAGE only advises how to back it and never changes its contents.
        unsafe {
            libc::madvise(aligned as *mut libc::c_void, len, libc::MADV_HUGEPAGE);
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = v;
}

/// Which of the two stored estimates of a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stored {
    Predicted,
    Filtered,
}

impl<T: Scalar> FilterRun<T> {
    fn with_capacity(sys: &Discrete<T>, initial: Estimate<T>, steps: usize) -> Self {
        let n = initial.x.len();
        let tri = n * (n + 1) / 2;
        let run = FilterRun {
            n,
            sys: sys.clone(),
            initial,
            filtered_x: Vec::with_capacity(steps * n),
            filtered_p: Vec::with_capacity(steps * tri),
            nis: Vec::with_capacity(steps),
        };
        advise_huge_pages(&run.filtered_p);
        run
    }

    fn push(&mut self, filtered: &Estimate<T>, nis: Option<(f64, usize)>) {
        let n = self.n;
        self.filtered_x.extend_from_slice(filtered.x.as_slice());
        let p = filtered.p.as_slice();
        for j in 0..n {
            self.filtered_p.extend_from_slice(&p[j * n + j..(j + 1) * n]);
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

    /// Unpacks the filtered estimate of step index `k` (0-based, step k + 1) into `out`.
    fn load_filtered(&self, k: usize, out: &mut Estimate<T>) {
        let n = self.n;
        let tri = n * (n + 1) / 2;
        out.x.as_mut_slice().copy_from_slice(&self.filtered_x[k * n..(k + 1) * n]);
        let src = &self.filtered_p[k * tri..(k + 1) * tri];
        let dst = out.p.as_mut_slice();
        // The stored columns of the lower triangle in one copy each, then the mirror above.
        let mut idx = 0;
        for j in 0..n {
            dst[j * n + j..(j + 1) * n].copy_from_slice(&src[idx..idx + n - j]);
            idx += n - j;
        }
        for j in 0..n {
            for i in j + 1..n {
                dst[i * n + j] = dst[j * n + i].conjugate();
            }
        }
    }

    /// The estimate of step index `k` (0-based, step k + 1) into `out` (n, n×n): the stored
    /// filtered one, or the prediction of the one before it (`scratch` n×n, `prior` a buffer).
    pub fn load_into(&self, which: Stored, k: usize, out: &mut Estimate<T>) {
        match which {
            Stored::Filtered => self.load_filtered(k, out),
            Stored::Predicted => {
                let mut scratch = DMatrix::<T>::zeros(self.n, self.n);
                if k == 0 {
                    predict_into(&self.sys, &self.initial, &mut scratch, out);
                } else {
                    let mut prior = Estimate::zeros(self.n);
                    self.load_filtered(k - 1, &mut prior);
                    predict_into(&self.sys, &prior, &mut scratch, out);
                }
            }
        }
    }

    /// The estimate of step index `k` (0-based).
    pub fn at(&self, which: Stored, k: usize) -> Estimate<T> {
        let mut e = Estimate::zeros(self.n);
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
    let mut out = Estimate::zeros(sys.phi.nrows());
    predict_into(sys, prior, scratch, &mut out);
    out
}

/// [`predict_with`] into a preallocated `out` (n, n×n).
pub fn predict_into<T: Scalar>(
    sys: &Discrete<T>,
    prior: &Estimate<T>,
    scratch: &mut DMatrix<T>,
    out: &mut Estimate<T>,
) {
    mul_vec_into(&mut out.x, &sys.phi, &prior.x);
    congruence_hermitian_into(&mut out.p, &sys.phi, &prior.p, scratch);
    for (p, q) in out.p.as_mut_slice().iter_mut().zip(sys.qd.as_slice()) {
        *p += *q;
    }
}

/// An updated estimate and, when anything was applied, (NIS, components used).
pub type Updated<T> = (Estimate<T>, Option<(f64, usize)>);

/// One measurement update with the present components `z[i] = Some(..)`.
/// Returns the updated estimate and (NIS, components used) when anything was present.
pub fn update<T: Scalar>(
    sys: &Discrete<T>,
    step: usize,
    pred: &Estimate<T>,
    z: &[Option<T>],
) -> Result<Updated<T>, KfError> {
    let mut ws = UpdateWorkspace::new(pred.x.len(), z.len());
    let mut post = Estimate::zeros(pred.x.len());
    let nis = update_present(sys, step, pred, z, &mut ws, &mut post)?;
    Ok((post, nis))
}

/// [`update`] into a preallocated `post`, with scratch `ws`.
fn update_present<T: Scalar>(
    sys: &Discrete<T>,
    step: usize,
    pred: &Estimate<T>,
    z: &[Option<T>],
    ws: &mut UpdateWorkspace<T>,
    post: &mut Estimate<T>,
) -> Result<Option<(f64, usize)>, KfError> {
    let present = z.iter().filter(|v| v.is_some()).count();
    if present == 0 {
        post.x.copy_from(&pred.x);
        post.p.copy_from(&pred.p);
        return Ok(None);
    }
    if present == z.len() {
        let mut zs = std::mem::replace(&mut ws.z, DVector::zeros(0));
        if zs.len() != z.len() {
            zs = DVector::zeros(z.len());
        }
        for (d, v) in zs.iter_mut().zip(z) {
            *d = v.expect("present");
        }
        let nis = update_into(step, pred, &sys.h, &sys.r, &zs, ws, post);
        ws.z = zs;
        return nis;
    }
    let idx: Vec<usize> = z.iter().enumerate().filter_map(|(i, v)| v.map(|_| i)).collect();
    let n = pred.x.len();
    let ms = idx.len();
    let h = DMatrix::from_fn(ms, n, |r, c| sys.h[(idx[r], c)]);
    let r = DMatrix::from_fn(ms, ms, |a, b| sys.r[(idx[a], idx[b])]);
    let zs = DVector::from_iterator(ms, idx.iter().map(|&i| z[i].expect("present")));
    update_into(step, pred, &h, &r, &zs, ws, post)
}

/// Measurement update with an explicit (H, R, z) — also used by the tape smoother.
pub fn update_with<T: Scalar>(
    step: usize,
    pred: &Estimate<T>,
    h: &DMatrix<T>,
    r: &DMatrix<T>,
    z: &DVector<T>,
) -> Result<Updated<T>, KfError> {
    let mut ws = UpdateWorkspace::new(pred.x.len(), z.len());
    let mut post = Estimate::zeros(pred.x.len());
    let nis = update_into(step, pred, h, r, z, &mut ws, &mut post)?;
    Ok((post, nis))
}

/// Scratch space of a measurement update of n states by m components, so the forward pass
/// allocates nothing per step.
#[derive(Debug, Clone)]
pub struct UpdateWorkspace<T: Scalar> {
    z: DVector<T>,
    hx: DVector<T>,
    y: DVector<T>,
    pht: DMatrix<T>,
    s: DMatrix<T>,
    l: DMatrix<T>,
    k: DMatrix<T>,
    ky: DVector<T>,
    a: DMatrix<T>,
    ah: DMatrix<T>,
    kr: DMatrix<T>,
    e: DMatrix<T>,
    s_inv_y: DMatrix<T>,
}

impl<T: Scalar> UpdateWorkspace<T> {
    /// Workspace for `n` states and `m` measurement components (resized on demand).
    pub fn new(n: usize, m: usize) -> Self {
        UpdateWorkspace {
            z: DVector::zeros(m),
            hx: DVector::zeros(m),
            y: DVector::zeros(m),
            pht: DMatrix::zeros(n, m),
            s: DMatrix::zeros(m, m),
            l: DMatrix::zeros(m, m),
            k: DMatrix::zeros(n, m),
            ky: DVector::zeros(n),
            a: DMatrix::zeros(n, n),
            ah: DMatrix::zeros(n, m),
            kr: DMatrix::zeros(n, m),
            e: DMatrix::zeros(n, n),
            s_inv_y: DMatrix::zeros(m, 1),
        }
    }

    /// The last update's gain K (n×m), the Cholesky factor L of its S (m×m) and S⁻¹y (m×1),
    /// for the present components of that update.
    pub(crate) fn gain(&self) -> (&DMatrix<T>, &DMatrix<T>, &DMatrix<T>) {
        (&self.k, &self.l, &self.s_inv_y)
    }

    fn fit(&mut self, n: usize, m: usize) {
        if self.pht.shape() != (n, m) {
            let z = std::mem::replace(&mut self.z, DVector::zeros(0));
            *self = UpdateWorkspace::new(n, m);
            self.z = z;
        }
    }
}

/// The update of [`update_with`] into `post` with scratch `ws` (every operation as there, in
/// the same order, so the numbers do not depend on which entry point ran).
pub fn update_into<T: Scalar>(
    step: usize,
    pred: &Estimate<T>,
    h: &DMatrix<T>,
    r: &DMatrix<T>,
    z: &DVector<T>,
    ws: &mut UpdateWorkspace<T>,
    post: &mut Estimate<T>,
) -> Result<Option<(f64, usize)>, KfError> {
    let ms = z.len();
    ws.fit(pred.x.len(), ms);
    mul_vec_into(&mut ws.hx, h, &pred.x);
    ws.y.copy_from(z);
    ws.y -= &ws.hx;
    mul_adj_into(&mut ws.pht, &pred.p, h); // P Hᴴ, n×m
    mul_into(&mut ws.s, h, &ws.pht);
    ws.s += r;
    hermitian_part_in_place(&mut ws.s);
    cholesky_into(&mut ws.l, &ws.s, 0.0, false).map_err(|f| KfError::Factorization {
        step,
        what: "innovation covariance S = H P Hᴴ + R",
        index: f.index,
        pivot: f.pivot,
    })?;
    ws.k.copy_from(&ws.pht);
    cholesky_solve_right_in_place(&ws.l, &mut ws.k); // K = P Hᴴ S⁻¹
    mul_vec_into(&mut ws.ky, &ws.k, &ws.y);
    post.x.copy_from(&pred.x);
    post.x += &ws.ky;
    // Joseph: A = (I − KH)P = P − K(PHᴴ)ᴴ; P⁺ = A(I − KH)ᴴ + KRKᴴ = A − (AHᴴ − KR)Kᴴ.
    mul_adj_into(&mut ws.a, &ws.k, &ws.pht);
    ws.a.zip_apply(&pred.p, |t, p| *t = p - *t);
    mul_adj_into(&mut ws.ah, &ws.a, h);
    mul_into(&mut ws.kr, &ws.k, r);
    ws.ah -= &ws.kr;
    mul_adj_into(&mut ws.e, &ws.ah, &ws.k);
    post.p.copy_from(&ws.a);
    post.p -= &ws.e;
    hermitian_part_in_place(&mut post.p);
    ws.s_inv_y.as_mut_slice().copy_from_slice(ws.y.as_slice());
    cholesky_solve_in_place(&ws.l, &mut ws.s_inv_y);
    let nis = ws.y.iter().zip(ws.s_inv_y.iter()).map(|(a, b)| (a.conjugate() * *b).real()).sum::<f64>();
    Ok(Some((nis, ms)))
}

/// Runs the forward filter over `z` (one row per step k = 1..K).
pub fn forward<T: Scalar>(
    sys: &Discrete<T>,
    x0: &DVector<T>,
    p0: &DMatrix<T>,
    z: &[Vec<Option<T>>],
) -> Result<FilterRun<T>, KfError> {
    let mut run = FilterRun::with_capacity(sys, Estimate { x: x0.clone(), p: p0.clone() }, z.len());
    forward_each(sys, x0, p0, z, |_, _, post, nis| run.push(post, nis))?;
    Ok(run)
}

/// The forward filter without storing it: `each(k, x(k|k−1), x(k|k), NIS)` for step index
/// k = 0..K−1 (step k + 1) as it is computed, so memory stays flat in the step count.
pub fn forward_each<T: Scalar>(
    sys: &Discrete<T>,
    x0: &DVector<T>,
    p0: &DMatrix<T>,
    z: &[Vec<Option<T>>],
    mut each: impl FnMut(usize, &Estimate<T>, &Estimate<T>, Option<(f64, usize)>),
) -> Result<(), KfError> {
    forward_each_with_gain(sys, x0, p0, z, |k, pred, post, nis, _| each(k, pred, post, nis))
}

/// [`forward_each`] that also hands `each` the update's workspace (its gain, the factor of S
/// and S⁻¹y, `UpdateWorkspace::gain`; meaningful where the NIS is `Some`).
pub(crate) fn forward_each_with_gain<T: Scalar>(
    sys: &Discrete<T>,
    x0: &DVector<T>,
    p0: &DMatrix<T>,
    z: &[Vec<Option<T>>],
    mut each: impl FnMut(usize, &Estimate<T>, &Estimate<T>, Option<(f64, usize)>, &UpdateWorkspace<T>),
) -> Result<(), KfError> {
    let n = x0.len();
    let mut prior = Estimate { x: x0.clone(), p: p0.clone() };
    let (mut pred, mut post) = (Estimate::zeros(n), Estimate::zeros(n));
    let mut scratch = DMatrix::<T>::zeros(n, n);
    let mut ws = UpdateWorkspace::new(n, sys.h.nrows());
    for (k0, zk) in z.iter().enumerate() {
        predict_into(sys, &prior, &mut scratch, &mut pred);
        let nis = update_present(sys, k0 + 1, &pred, zk, &mut ws, &mut post)?;
        each(k0, &pred, &post, nis, &ws);
        std::mem::swap(&mut prior, &mut post);
    }
    Ok(())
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
    dx: DVector<T>,
    c_dx: DVector<T>,
}

impl<T: Scalar> RtsWorkspace<T> {
    /// Workspace for transition matrix Φ (its adjoint is formed once here).
    pub fn new(phi: &DMatrix<T>) -> Self {
        let n = phi.nrows();
        let z = || DMatrix::<T>::zeros(n, n);
        let v = || DVector::<T>::zeros(n);
        RtsWorkspace { phi_adj: adjoint(phi), l: z(), c: z(), diff: z(), scratch: z(), dx: v(), c_dx: v() }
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
        let mut out = Estimate::zeros(filtered.x.len());
        self.step_into(step, filtered, predicted_next, smoothed_next, &mut out)?;
        Ok(out)
    }

    /// [`Self::step`] into a preallocated `out` (n, n×n).
    pub fn step_into(
        &mut self,
        step: usize,
        filtered: &Estimate<T>,
        predicted_next: &Estimate<T>,
        smoothed_next: &Estimate<T>,
        out: &mut Estimate<T>,
    ) -> Result<(), KfError> {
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
        congruence_hermitian_into(&mut out.p, &self.c, &self.diff, &mut self.scratch);
        out.p += &filtered.p;
        self.dx.copy_from(&smoothed_next.x);
        self.dx -= &predicted_next.x;
        mul_vec_into(&mut self.c_dx, &self.c, &self.dx);
        out.x.copy_from(&filtered.x);
        out.x += &self.c_dx;
        Ok(())
    }
}

/// Fixed-interval RTS smoother over a forward run: x_k|K, P_k|K for k = 1..K.
pub fn smooth<T: Scalar>(sys: &Discrete<T>, run: &FilterRun<T>) -> Result<Vec<Estimate<T>>, KfError> {
    let mut out: Vec<Estimate<T>> = Vec::with_capacity(run.len());
    smooth_each(sys, run, |_, s| out.push(s.clone()))?;
    out.reverse();
    Ok(out)
}

/// The RTS smoother without storing it: `each(k, x(k|K))` for step index k = K−1 down to 0,
/// as the backward pass computes them.
pub fn smooth_each<T: Scalar>(
    sys: &Discrete<T>,
    run: &FilterRun<T>,
    mut each: impl FnMut(usize, &Estimate<T>),
) -> Result<(), KfError> {
    let kk = run.len();
    if kk == 0 {
        return Ok(());
    }
    let mut next = run.at(Stored::Filtered, kk - 1);
    each(kk - 1, &next);
    let mut ws = RtsWorkspace::new(&sys.phi);
    let mut filtered = Estimate::zeros(run.n);
    let mut predicted_next = Estimate::zeros(run.n);
    let mut scratch = DMatrix::<T>::zeros(run.n, run.n);
    let mut s = Estimate::zeros(run.n);
    for k in (0..kk - 1).rev() {
        run.load_filtered(k, &mut filtered);
        // x(k+1|k): the forward pass's prediction, recomputed from x(k|k) with its arithmetic.
        predict_into(&run.sys, &filtered, &mut scratch, &mut predicted_next);
        ws.step_into(k + 1, &filtered, &predicted_next, &next, &mut s)?;
        each(k, &s);
        std::mem::swap(&mut next, &mut s);
    }
    Ok(())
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
