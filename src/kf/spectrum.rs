//! Eigenvalues of a real or complex matrix as complex numbers, and the stability tests built on
//! them (continuous: every Re λ < 0; discrete: every |λ| < 1).
//!
//! nalgebra's Schur decomposition does the work; this module only routes a real matrix to the
//! real Schur form (conjugate pairs) and a complex one to the complex Schur form.
//! Must not: be used where bit-identical real/complex results are promised (eigenvalues are
//! reported, never fed back into a recursion).

use nalgebra::DMatrix;

use super::scalar::{Scalar, C64};

/// Converts to a complex matrix.
pub fn to_c64<T: Scalar>(a: &DMatrix<T>) -> DMatrix<C64> {
    a.map(|v| {
        let (re, im) = v.parts();
        C64::new(re, im)
    })
}

/// Eigenvalues, sorted by descending real part then imaginary part.
pub fn eigenvalues<T: Scalar>(a: &DMatrix<T>) -> Vec<C64> {
    let mut out: Vec<C64> = if a.iter().all(|v| v.parts().1 == 0.0) {
        let real = a.map(|v| v.parts().0);
        real.complex_eigenvalues().iter().copied().collect()
    } else {
        match to_c64(a).eigenvalues() {
            Some(v) => v.iter().copied().collect(),
            None => Vec::new(),
        }
    };
    out.sort_by(|x, y| y.re.total_cmp(&x.re).then(y.im.total_cmp(&x.im)));
    out
}

/// Whether a model is asymptotically stable, with the margin that decides it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stability {
    pub stable: bool,
    /// max Re λ (continuous) or spectral radius (discrete).
    pub margin: f64,
}

/// Continuous time: every eigenvalue of F strictly in the left half plane.
pub fn continuous_stability(eigs: &[C64]) -> Stability {
    let margin = eigs.iter().map(|l| l.re).fold(f64::NEG_INFINITY, f64::max);
    Stability { stable: margin < -1e-12, margin }
}

/// Discrete time: every eigenvalue of Φ strictly inside the unit circle.
pub fn discrete_stability(eigs: &[C64]) -> Stability {
    let margin = eigs.iter().map(|l| l.norm()).fold(0.0, f64::max);
    Stability { stable: margin < 1.0 - 1e-12, margin }
}
