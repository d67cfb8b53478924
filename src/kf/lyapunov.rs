//! Steady state of a stable linear model: the mean (zero, since the model has no deterministic
//! input) and the covariance from the Lyapunov equation.
//!
//! * continuous: F P + P Fᴴ + G Qc Gᴴ = 0, solved as (I ⊗ F + F̄ ⊗ I) vec P = −vec(G Qc Gᴴ);
//! * discrete:   P = Φ P Φᴴ + Qd,          solved as (I − Φ̄ ⊗ Φ) vec P = vec Qd.
//!
//! The Kronecker form costs O(n⁶) and is exact to rounding; for the n ≤ 30 models of this
//! toolkit it takes milliseconds. Must not: answer for an unstable model (the equation may
//! still have a solution, but it is not a steady state).

use nalgebra::{DMatrix, DVector};

use super::linalg::{congruence, hermitian_part_in_place, lu_solve};
use super::scalar::Scalar;
use super::spectrum::{continuous_stability, discrete_stability, eigenvalues};
use super::KfError;

/// Steady-state mean and covariance.
#[derive(Debug, Clone)]
pub struct SteadyState<T: Scalar> {
    pub mean: DVector<T>,
    pub p: DMatrix<T>,
}

fn solve_vec<T: Scalar>(k: DMatrix<T>, rhs: &DMatrix<T>, what: &str) -> Result<DMatrix<T>, KfError> {
    let n = rhs.nrows();
    let b = DMatrix::from_column_slice(n * n, 1, rhs.as_slice());
    let x = lu_solve(&k, &b)
        .map_err(|e| KfError::Method(format!("{what} Lyapunov system singular at column {}", e.column)))?;
    let mut p = DMatrix::from_column_slice(n, n, x.as_slice());
    hermitian_part_in_place(&mut p);
    Ok(p)
}

/// Solves F P + P Fᴴ + Q = 0 for P (no stability check).
pub fn continuous_lyapunov<T: Scalar>(f: &DMatrix<T>, q: &DMatrix<T>) -> Result<DMatrix<T>, KfError> {
    let n = f.nrows();
    let mut k = DMatrix::<T>::zeros(n * n, n * n);
    // vec(F P) = (I ⊗ F) vec P ; vec(P Fᴴ) = (F̄ ⊗ I) vec P
    for b in 0..n {
        for i in 0..n {
            for j in 0..n {
                k[(b * n + i, b * n + j)] += f[(i, j)];
                k[(b * n + i, j * n + i)] += f[(b, j)].conjugate();
            }
        }
    }
    solve_vec(k, &(-q), "continuous")
}

/// Solves P = Φ P Φᴴ + Qd for P (no stability check).
pub fn discrete_lyapunov<T: Scalar>(phi: &DMatrix<T>, qd: &DMatrix<T>) -> Result<DMatrix<T>, KfError> {
    let n = phi.nrows();
    let mut k = DMatrix::<T>::identity(n * n, n * n);
    // vec(Φ P Φᴴ) = (Φ̄ ⊗ Φ) vec P
    for a in 0..n {
        for b in 0..n {
            let c = phi[(a, b)].conjugate();
            for i in 0..n {
                for j in 0..n {
                    k[(a * n + i, b * n + j)] -= c * phi[(i, j)];
                }
            }
        }
    }
    solve_vec(k, qd, "discrete")
}

/// Steady state of ẋ = F x + G w (continuous).
pub fn steady_state_continuous<T: Scalar>(
    f: &DMatrix<T>,
    g: &DMatrix<T>,
    qc: &DMatrix<T>,
) -> Result<SteadyState<T>, KfError> {
    let st = continuous_stability(&eigenvalues(f));
    if !st.stable {
        return Err(KfError::Unstable(format!(
            "F is not asymptotically stable (largest real part of an eigenvalue {:+.6e}); no steady state exists",
            st.margin
        )));
    }
    let p = continuous_lyapunov(f, &congruence(g, qc))?;
    Ok(SteadyState { mean: DVector::zeros(f.nrows()), p })
}

/// Steady state of x(k+1) = Φ x(k) + w(k) (discrete).
pub fn steady_state_discrete<T: Scalar>(phi: &DMatrix<T>, qd: &DMatrix<T>) -> Result<SteadyState<T>, KfError> {
    let st = discrete_stability(&eigenvalues(phi));
    if !st.stable {
        return Err(KfError::Unstable(format!(
            "Φ is not asymptotically stable (spectral radius {:.6e} ≥ 1); no steady state exists",
            st.margin
        )));
    }
    let p = discrete_lyapunov(phi, qd)?;
    Ok(SteadyState { mean: DVector::zeros(phi.nrows()), p })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalar_lyapunov() {
        // ẋ = −a x + w: P = q / (2a)
        let f = DMatrix::from_element(1, 1, -3.0);
        let q = DMatrix::from_element(1, 1, 2.0);
        let p = continuous_lyapunov(&f, &q).unwrap();
        assert!((p[(0, 0)] - 1.0 / 3.0).abs() < 1e-15);
        let phi = DMatrix::from_element(1, 1, 0.5);
        let pd = discrete_lyapunov(&phi, &q).unwrap();
        assert!((pd[(0, 0)] - 2.0 / 0.75).abs() < 1e-14);
    }

    #[test]
    fn unstable_has_no_steady_state() {
        let f = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let g = DMatrix::identity(2, 2);
        assert!(steady_state_continuous(&f, &g, &g).is_err());
    }
}
