//! The smoothed estimate of the first step, x(1|K) and P(1|K), by the modified Bryson–Frazier
//! smoother (Bierman 1977, *Factorization Methods for Discrete Sequential Estimation*, §X.2;
//! the adjoint form of the same fixed-interval smoother as the RTS one in `filter`).
//!
//! The forward pass is `filter::forward_each`'s own loop (`forward_each_with_gain`) and keeps
//! per step only the gain K, S⁻¹H and S⁻¹y of its update (solved with the update's own
//! Cholesky factor of S; no inverse is formed). The backward pass runs the adjoint variables
//! from the last step to the second, with Ψ_k = Φ(I − K_k H):
//! Λ_k = Hᴴ S_k⁻¹ H + Ψ_kᴴ Λ_k+1 Ψ_k and λ_k = −Hᴴ S_k⁻¹ y_k + Ψ_kᴴ λ_k+1, and ends with
//! x(1|K) = x(1|1) − P(1|1) Φᴴ λ_2, P(1|K) = P(1|1) − P(1|1) Φᴴ Λ_2 Φ P(1|1). That is one
//! congruence per backward step where the RTS step needs a prediction, a Cholesky factor of
//! P(k+1|k), a right solve and a congruence — what `kf run --smooth` needs for its summary,
//! at about half the cost. Equal to the RTS result to rounding (tests below).
//! Must not: store covariances per step (the JSON needs every step: that is `filter::smooth`).

use nalgebra::{DMatrix, DVector};

use super::filter::{forward_each_with_gain, Estimate, UpdateWorkspace};
use super::linalg::{
    adjoint, cholesky_solve_in_place, congruence_hermitian_into, hermitian_part_in_place, mul_adj_into, mul_into,
    mul_vec_into,
};
use super::model::Discrete;
use super::scalar::Scalar;
use super::KfError;

/// What one forward pass and the adjoint backward pass give.
#[derive(Debug, Clone)]
pub struct FirstSmoothed<T: Scalar> {
    /// x(1|K), P(1|K).
    pub first: Estimate<T>,
    /// x(K|K), P(K|K).
    pub last_filtered: Estimate<T>,
    /// Normalized innovation squared and components used, per step (as `FilterRun::nis`).
    pub nis: Vec<Option<(f64, usize)>>,
}

/// Per-step update data, padded to all m components (zeros where a component was absent, so
/// every step has the same stride and H stays the model's): K (n×m), S⁻¹H (m×n), S⁻¹y (m).
struct Gains<T: Scalar> {
    n: usize,
    m: usize,
    data: Vec<T>,
    /// Scratch for S⁻¹H of the present components.
    s_inv_h: DMatrix<T>,
}

impl<T: Scalar> Gains<T> {
    fn stride(&self) -> usize {
        2 * self.n * self.m + self.m
    }

    /// Appends a step: no update (`present` empty), or the workspace's K, S⁻¹y and (with its
    /// factor L of S) S⁻¹H for the components `present` (indices into 0..m, in order) of `h`.
    fn push(&mut self, present: &[usize], ws: &UpdateWorkspace<T>, h: &DMatrix<T>) {
        let (n, m) = (self.n, self.m);
        let start = self.data.len();
        self.data.resize(start + self.stride(), T::zero());
        if present.is_empty() {
            return;
        }
        let (k, l, s_inv_y) = ws.gain();
        let ms = present.len();
        if self.s_inv_h.nrows() != ms {
            self.s_inv_h = DMatrix::zeros(ms, n);
        }
        for (r, &i) in present.iter().enumerate() {
            for c in 0..n {
                self.s_inv_h[(r, c)] = h[(i, c)];
            }
        }
        cholesky_solve_in_place(l, &mut self.s_inv_h);
        let d = &mut self.data[start..];
        if ms == m {
            // Every component: the column-major blocks as they are.
            d[..n * m].copy_from_slice(k.as_slice());
            d[n * m..2 * n * m].copy_from_slice(self.s_inv_h.as_slice());
            d[2 * n * m..].copy_from_slice(s_inv_y.as_slice());
            return;
        }
        for (r, &j) in present.iter().enumerate() {
            d[j * n..(j + 1) * n].copy_from_slice(k.column(r).as_slice());
            for c in 0..n {
                d[n * m + c * m + j] = self.s_inv_h[(r, c)];
            }
            d[2 * n * m + j] = s_inv_y[(r, 0)];
        }
    }

    /// Step `k`'s K (n×m), S⁻¹H (m×n), S⁻¹y (m) into the buffers.
    fn load(&self, k: usize, gain: &mut DMatrix<T>, s_inv_h: &mut DMatrix<T>, s_inv_y: &mut DVector<T>) {
        let nm = self.n * self.m;
        let d = &self.data[k * self.stride()..(k + 1) * self.stride()];
        gain.as_mut_slice().copy_from_slice(&d[..nm]);
        s_inv_h.as_mut_slice().copy_from_slice(&d[nm..2 * nm]);
        s_inv_y.as_mut_slice().copy_from_slice(&d[2 * nm..]);
    }
}

/// The adjoint variables Λ, λ and the scratch of one backward step.
struct Adjoint<T: Scalar> {
    lambda_p: DMatrix<T>,
    lambda_x: DVector<T>,
    h_adj: DMatrix<T>,
    gain: DMatrix<T>,
    s_inv_h: DMatrix<T>,
    s_inv_y: DVector<T>,
    phi_gain: DMatrix<T>,
    phi_adj: DMatrix<T>,
    psi_adj: DMatrix<T>,
    info: DMatrix<T>,
    congruence: DMatrix<T>,
    scratch: DMatrix<T>,
    next_x: DVector<T>,
    h_siy: DVector<T>,
}

impl<T: Scalar> Adjoint<T> {
    fn new(n: usize, m: usize, h: &DMatrix<T>, phi: &DMatrix<T>) -> Self {
        let z = |r, c| DMatrix::<T>::zeros(r, c);
        Adjoint {
            lambda_p: z(n, n),
            lambda_x: DVector::zeros(n),
            h_adj: adjoint(h),
            gain: z(n, m),
            s_inv_h: z(m, n),
            s_inv_y: DVector::zeros(m),
            phi_gain: z(n, m),
            phi_adj: adjoint(phi),
            psi_adj: z(n, n),
            info: z(n, n),
            congruence: z(n, n),
            scratch: z(n, n),
            next_x: DVector::zeros(n),
            h_siy: DVector::zeros(n),
        }
    }

    /// Hᴴ S⁻¹ H (its Hermitian part) into `info` and Hᴴ S⁻¹y into `h_siy` for the loaded step.
    fn information(&mut self) {
        mul_into(&mut self.info, &self.h_adj, &self.s_inv_h);
        hermitian_part_in_place(&mut self.info);
        mul_vec_into(&mut self.h_siy, &self.h_adj, &self.s_inv_y);
    }

    /// Λ, λ at the last step: its information alone.
    fn start(&mut self) {
        self.information();
        self.lambda_p.copy_from(&self.info);
        self.lambda_x.copy_from(&self.h_siy);
        self.lambda_x.neg_mut();
    }

    /// Λ, λ from step k+1 to step k (the loaded step's K, S⁻¹, S⁻¹y; H and Φ the model's).
    fn back(&mut self, phi: &DMatrix<T>) {
        // Ψᴴ = Φᴴ − Hᴴ(ΦK)ᴴ, formed directly (Ψ itself is never needed).
        mul_into(&mut self.phi_gain, phi, &self.gain);
        mul_adj_into(&mut self.psi_adj, &self.h_adj, &self.phi_gain);
        for (t, p) in self.psi_adj.as_mut_slice().iter_mut().zip(self.phi_adj.as_slice()) {
            *t = *p - *t;
        }
        self.information();
        congruence_hermitian_into(&mut self.congruence, &self.psi_adj, &self.lambda_p, &mut self.scratch);
        // Λ = Ψᴴ Λ Ψ + Hᴴ S⁻¹ H, element by element over the slices.
        for ((l, c), i) in
            self.lambda_p.as_mut_slice().iter_mut().zip(self.congruence.as_slice()).zip(self.info.as_slice())
        {
            *l = *c + *i;
        }
        mul_vec_into(&mut self.next_x, &self.psi_adj, &self.lambda_x);
        self.lambda_x.copy_from(&self.next_x);
        self.lambda_x -= &self.h_siy;
    }
}

/// Runs the forward filter over `z` (one row per step k = 1..K, as `filter::forward`) and the
/// modified Bryson–Frazier backward pass: x(1|K), P(1|K), x(K|K), P(K|K) and the NIS.
pub fn first_smoothed<T: Scalar>(
    sys: &Discrete<T>,
    x0: &DVector<T>,
    p0: &DMatrix<T>,
    z: &[Vec<Option<T>>],
) -> Result<FirstSmoothed<T>, KfError> {
    let n = x0.len();
    let m = sys.h.nrows();
    let mut gains = Gains { n, m, data: Vec::with_capacity(z.len() * (2 * n * m + m)), s_inv_h: DMatrix::zeros(m, n) };
    let mut nis = Vec::with_capacity(z.len());
    let mut first_filtered = None;
    let mut last_filtered = Estimate { x: x0.clone(), p: p0.clone() };
    let mut present = Vec::with_capacity(m);
    forward_each_with_gain(sys, x0, p0, z, |k0, _, post, step_nis, ws| {
        present.clear();
        if step_nis.is_some() {
            present.extend(z[k0].iter().enumerate().filter_map(|(i, v)| v.map(|_| i)));
        }
        gains.push(&present, ws, &sys.h);
        nis.push(step_nis);
        if k0 == 0 {
            first_filtered = Some(post.clone());
        }
        if k0 + 1 == z.len() {
            last_filtered.clone_from(post);
        }
    })?;
    let Some(first_filtered) = first_filtered else {
        return Ok(FirstSmoothed { first: last_filtered.clone(), last_filtered, nis });
    };
    let kk = z.len();
    if kk == 1 {
        return Ok(FirstSmoothed { first: first_filtered, last_filtered, nis });
    }
    let mut adj = Adjoint::new(n, m, &sys.h, &sys.phi);
    gains.load(kk - 1, &mut adj.gain, &mut adj.s_inv_h, &mut adj.s_inv_y);
    adj.start();
    for k in (1..kk - 1).rev() {
        gains.load(k, &mut adj.gain, &mut adj.s_inv_h, &mut adj.s_inv_y);
        adj.back(&sys.phi);
    }
    // Φᴴ Λ_2 Φ and Φᴴ λ_2: the adjoint variables after the update of step 1.
    let mut scratch = DMatrix::<T>::zeros(n, n);
    let mut lambda_p = DMatrix::<T>::zeros(n, n);
    congruence_hermitian_into(&mut lambda_p, &adj.phi_adj, &adj.lambda_p, &mut scratch);
    let mut lambda_x = DVector::<T>::zeros(n);
    mul_vec_into(&mut lambda_x, &adj.phi_adj, &adj.lambda_x);
    let f = &first_filtered;
    let mut p_lambda = DVector::<T>::zeros(n);
    mul_vec_into(&mut p_lambda, &f.p, &lambda_x);
    let mut reduction = DMatrix::<T>::zeros(n, n);
    congruence_hermitian_into(&mut reduction, &f.p, &lambda_p, &mut scratch);
    let first = Estimate { x: &f.x - p_lambda, p: &f.p - reduction };
    Ok(FirstSmoothed { first, last_filtered, nis })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kf::filter::{forward, smooth};
    use crate::kf::scalar::C64;
    use rand::{Rng, SeedableRng};
    use rand_pcg::Pcg64;

    /// A system, x0, P0 and the measurement rows of a test case.
    type Case<T> = (Discrete<T>, DVector<T>, DMatrix<T>, Vec<Vec<Option<T>>>);

    /// A random stable system of `n` states and `m` measured components, and `k` rows of
    /// measurements with some components and some whole rows missing.
    fn random_case<T: Scalar>(seed: u64, n: usize, m: usize, k: usize) -> Case<T> {
        let mut rng = Pcg64::seed_from_u64(seed);
        let mut v = || -> T {
            let re: f64 = rng.random_range(-1.0..1.0);
            let im: f64 = if T::IS_COMPLEX { rng.random_range(-1.0..1.0) } else { 0.0 };
            T::from_parts(re, im).expect("scalar")
        };
        let a = DMatrix::from_fn(n, n, |_, _| v());
        // Φ = 0.95 · A / ‖A‖₁ + small identity part: stable, dense.
        let norm = crate::kf::linalg::norm1(&a);
        let phi = a.map(|x| x * T::from_real(0.6 / norm)) + DMatrix::identity(n, n) * T::from_real(0.35);
        let g = DMatrix::from_fn(n, n, |_, _| v());
        let qd = crate::kf::linalg::congruence_hermitian(&g, &DMatrix::identity(n, n)) * T::from_real(0.01)
            + DMatrix::identity(n, n) * T::from_real(1e-3);
        let h = DMatrix::from_fn(m, n, |_, _| v());
        let rr = DMatrix::from_fn(m, m, |_, _| v());
        let r = crate::kf::linalg::congruence_hermitian(&rr, &DMatrix::identity(m, m)) * T::from_real(0.1)
            + DMatrix::identity(m, m) * T::from_real(0.05);
        let x0 = DVector::from_fn(n, |_, _| v());
        let p0 = DMatrix::identity(n, n) * T::from_real(2.0);
        let rows = (0..k)
            .map(|i| {
                (0..m)
                    .map(|c| {
                        let value = v();
                        // Every 7th row empty, every 5th missing its first component.
                        (i % 7 != 3 && !(i % 5 == 1 && c == 0)).then_some(value)
                    })
                    .collect()
            })
            .collect();
        (Discrete { dt_s: 0.1, phi, qd, h, r }, x0, p0, rows)
    }

    fn check<T: Scalar>(seed: u64, n: usize, m: usize, k: usize) {
        let (sys, x0, p0, z) = random_case::<T>(seed, n, m, k);
        let fast = first_smoothed(&sys, &x0, &p0, &z).unwrap();
        let run = forward(&sys, &x0, &p0, &z).unwrap();
        let rts = smooth(&sys, &run).unwrap();
        let scale_x = rts[0].x.norm().max(1e-12);
        let scale_p = rts[0].p.norm().max(1e-12);
        let dx = (&fast.first.x - &rts[0].x).norm() / scale_x;
        let dp = (&fast.first.p - &rts[0].p).norm() / scale_p;
        assert!(dx < 1e-10 && dp < 1e-10, "seed {seed}, n {n}, m {m}, K {k}: x off by {dx:e}, P by {dp:e}");
        // The forward pass is the filter's to the bit.
        assert_eq!(fast.last_filtered, run.at(crate::kf::filter::Stored::Filtered, k - 1));
        assert_eq!(fast.nis, run.nis);
    }

    #[test]
    fn the_adjoint_pass_gives_the_rts_smoother_s_first_step_real() {
        for (seed, n, m, k) in [(1, 4, 2, 50), (2, 12, 2, 300), (3, 6, 3, 1), (4, 6, 3, 2), (5, 9, 1, 200)] {
            check::<f64>(seed, n, m, k);
        }
    }

    #[test]
    fn the_adjoint_pass_gives_the_rts_smoother_s_first_step_complex() {
        for (seed, n, m, k) in [(11, 4, 2, 60), (12, 8, 3, 150)] {
            check::<C64>(seed, n, m, k);
        }
    }
}
