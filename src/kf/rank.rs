//! Controllability and observability ranks (Kalman's rank tests), with an SVD tolerance.
//!
//! rank [G | FG | … | F^(n−1) G] and rank [Hᴴ | FᴴHᴴ | … | (Fᴴ)^(n−1) Hᴴ], each counted as the
//! singular values above max(rows, cols)·ε·σ_max (numpy's `matrix_rank` rule). For an idempotent
//! F the powers repeat (F^k = F), so [G | FG] already has the full rank — the briefing's
//! lighter check, used and reported when F² = F. Must not: decide rank by a determinant.

use nalgebra::DMatrix;
use serde::Serialize;

use super::expm::{idempotency_defect, IDEMPOTENT_TOL};
use super::linalg::{adjoint, mul};
use super::scalar::Scalar;
use super::spectrum::to_c64;

/// A rank with the evidence behind it.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Rank {
    pub rank: usize,
    pub singular_values: Vec<f64>,
    pub tolerance: f64,
    /// Number of blocks in the Krylov matrix (2 for idempotent F, else n).
    pub blocks: usize,
}

/// Numerical rank of any matrix.
pub fn numerical_rank<T: Scalar>(a: &DMatrix<T>) -> Rank {
    let sv: Vec<f64> = to_c64(a).singular_values().iter().copied().collect();
    let smax = sv.iter().copied().fold(0.0, f64::max);
    let tolerance = a.nrows().max(a.ncols()) as f64 * f64::EPSILON * smax;
    Rank { rank: sv.iter().filter(|&&s| s > tolerance).count(), singular_values: sv, tolerance, blocks: 1 }
}

/// [B | AB | … | A^(k−1) B].
fn krylov<T: Scalar>(a: &DMatrix<T>, b: &DMatrix<T>, blocks: usize) -> DMatrix<T> {
    let (n, p) = b.shape();
    let mut out = DMatrix::<T>::zeros(n, p * blocks);
    let mut cur = b.clone();
    for k in 0..blocks {
        out.view_mut((0, k * p), (n, p)).copy_from(&cur);
        if k + 1 < blocks {
            cur = mul(a, &cur);
        }
    }
    out
}

fn blocks_for<T: Scalar>(f: &DMatrix<T>) -> usize {
    let n = f.nrows();
    if n > 2 && idempotency_defect(f) <= IDEMPOTENT_TOL {
        2
    } else {
        n.max(1)
    }
}

/// Controllability rank of (F, G).
pub fn controllability<T: Scalar>(f: &DMatrix<T>, g: &DMatrix<T>) -> Rank {
    let blocks = blocks_for(f);
    Rank { blocks, ..numerical_rank(&krylov(f, g, blocks)) }
}

/// Observability rank of (F, H): the controllability rank of (Fᴴ, Hᴴ).
pub fn observability<T: Scalar>(f: &DMatrix<T>, h: &DMatrix<T>) -> Rank {
    controllability(&adjoint(f), &adjoint(h))
}

/// The briefing's augmentation: F₂ = diag(F₁, F₁), G₂ = [[0, G₁], [G₁, 0]], H₂ = [[0, H₁], [H₁, 0]].
pub fn adjoin<T: Scalar>(f1: &DMatrix<T>, g1: &DMatrix<T>, h1: &DMatrix<T>) -> (DMatrix<T>, DMatrix<T>, DMatrix<T>) {
    let n = f1.nrows();
    let p = g1.ncols();
    let m = h1.nrows();
    let mut f2 = DMatrix::zeros(2 * n, 2 * n);
    f2.view_mut((0, 0), (n, n)).copy_from(f1);
    f2.view_mut((n, n), (n, n)).copy_from(f1);
    let mut g2 = DMatrix::zeros(2 * n, 2 * p);
    g2.view_mut((0, p), (n, p)).copy_from(g1);
    g2.view_mut((n, 0), (n, p)).copy_from(g1);
    let mut h2 = DMatrix::zeros(2 * m, 2 * n);
    h2.view_mut((0, n), (m, n)).copy_from(h1);
    h2.view_mut((m, 0), (m, n)).copy_from(h1);
    (f2, g2, h2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn briefing_three_state_example_adjoins_to_six() {
        let f1 = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
        let g1 = DMatrix::from_row_slice(3, 1, &[0.0, 0.0, 1.0]);
        let h1 = DMatrix::from_row_slice(1, 3, &[1.0, 0.0, 0.0]);
        assert_eq!(controllability(&f1, &g1).rank, 3);
        assert_eq!(observability(&f1, &h1).rank, 3);
        let (f2, g2, h2) = adjoin(&f1, &g1, &h1);
        assert_eq!(controllability(&f2, &g2).rank, 6);
        assert_eq!(observability(&f2, &h2).rank, 6);
    }

    #[test]
    fn uncontrollable_pair_is_found() {
        let f = DMatrix::from_row_slice(2, 2, &[-1.0, 0.0, 0.0, -2.0]);
        let g = DMatrix::from_row_slice(2, 1, &[1.0, 0.0]);
        assert_eq!(controllability(&f, &g).rank, 1);
    }
}
