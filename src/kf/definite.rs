//! Positive-definiteness tests for covariance matrices.
//!
//! A covariance is judged on its Hermitian eigenvalues, with a tolerance relative to the
//! matrix's own scale (n·ε·max|λ|), so 1e-8·I is positive definite exactly like I. Diagonal
//! matrices take the briefing's abbreviated path: their diagonal *is* their spectrum.
//!
//! Singular values alone cannot decide definiteness — [[1, 2], [2, 1]] has singular values 3 and
//! 1, both positive, yet eigenvalue −1 — so [`svd_only_verdict`] exists only to demonstrate the
//! trap in `kf validate`. Must not: accept an asymmetric matrix as a covariance.

use nalgebra::DMatrix;
use serde::Serialize;

use super::linalg::max_abs;
use super::scalar::Scalar;

/// The verdict on one matrix, with the numbers behind it.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Definiteness {
    pub hermitian: bool,
    pub positive_definite: bool,
    pub positive_semidefinite: bool,
    /// "diagonal" (abbreviated test) or "eigen" (Hermitian eigenvalues).
    pub method: &'static str,
    pub min_eigenvalue: f64,
    pub max_eigenvalue: f64,
    /// Eigenvalues within ±tolerance of zero count as zero.
    pub tolerance: f64,
}

/// Relative asymmetry max|A − Aᴴ| / max|A| (0 for a Hermitian matrix).
pub fn asymmetry<T: Scalar>(a: &DMatrix<T>) -> f64 {
    let n = a.nrows();
    let mut worst = 0.0f64;
    for j in 0..n {
        for i in 0..=j {
            worst = worst.max((a[(i, j)] - a[(j, i)].conjugate()).modulus());
        }
    }
    let scale = max_abs(a);
    if scale == 0.0 {
        0.0
    } else {
        worst / scale
    }
}

/// Tolerance on relative asymmetry under which a matrix counts as Hermitian.
pub const HERMITIAN_TOL: f64 = 1e-12;

/// Judges a square matrix.
pub fn definiteness<T: Scalar>(a: &DMatrix<T>) -> Definiteness {
    let n = a.nrows();
    assert!(a.is_square(), "definiteness of a non-square matrix");
    let hermitian = asymmetry(a) <= HERMITIAN_TOL;
    let diagonal = (0..n).all(|j| (0..n).all(|i| i == j || a[(i, j)] == T::zero()));
    let (method, eigs): (&'static str, Vec<f64>) = if diagonal {
        ("diagonal", (0..n).map(|i| a[(i, i)].real()).collect())
    } else if hermitian {
        let herm = DMatrix::from_fn(n, n, |i, j| (a[(i, j)] + a[(j, i)].conjugate()).scale(0.5));
        ("eigen", herm.symmetric_eigenvalues().iter().copied().collect())
    } else {
        ("eigen", vec![f64::NAN])
    };
    let diag_imag_zero = (0..n).all(|i| a[(i, i)].imaginary() == 0.0);
    let min = eigs.iter().copied().fold(f64::INFINITY, f64::min);
    let max = eigs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let scale = eigs.iter().map(|v| v.abs()).fold(0.0, f64::max);
    let tolerance = n.max(1) as f64 * f64::EPSILON * scale;
    let ok = hermitian && diag_imag_zero && min.is_finite();
    Definiteness {
        hermitian: hermitian && diag_imag_zero,
        positive_definite: ok && n > 0 && min > tolerance,
        positive_semidefinite: ok && min >= -tolerance,
        method,
        min_eigenvalue: if n == 0 { 0.0 } else { min },
        max_eigenvalue: if n == 0 { 0.0 } else { max },
        tolerance,
    }
}

/// The trap the briefing's "SVD-based test" can fall into: a verdict from singular values only.
/// Returns (all singular values positive, the singular values).
pub fn svd_only_verdict(a: &DMatrix<f64>) -> (bool, Vec<f64>) {
    let sv: Vec<f64> = a.clone().singular_values().iter().copied().collect();
    let tol = a.nrows() as f64 * f64::EPSILON * sv.iter().copied().fold(0.0, f64::max);
    (sv.iter().all(|&s| s > tol), sv)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiny_identity_is_positive_definite() {
        let a = DMatrix::<f64>::identity(3, 3) * 1e-8;
        let d = definiteness(&a);
        assert!(d.positive_definite);
        assert_eq!(d.method, "diagonal");
    }

    #[test]
    fn singular_values_cannot_decide() {
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        let (svd_says, sv) = svd_only_verdict(&a);
        assert!(svd_says, "singular values {sv:?} are positive");
        let d = definiteness(&a);
        assert!(!d.positive_definite && !d.positive_semidefinite);
        assert!((d.min_eigenvalue + 1.0).abs() < 1e-14);
    }

    #[test]
    fn asymmetric_is_not_a_covariance() {
        let a = DMatrix::from_row_slice(2, 2, &[2.0, 0.5, 0.4, 2.0]);
        assert!(!definiteness(&a).positive_definite);
    }
}
