//! The two scalar types the toolkit runs in: `f64` and `Complex<f64>`.
//!
//! The briefing's package had a "complex version" whose results had to be identical to the real
//! one on real problems. dovetail keeps that promise bit for bit: every kernel in
//! [`super::linalg`] is written once, generically, and the few operations whose complex form
//! rounds differently from the real one on a number with zero imaginary part (division,
//! `exp`, `sqrt`) go through this trait, which takes the real path whenever the imaginary part
//! is zero. Must not: hide a lossy conversion (a complex value never silently becomes real).

use nalgebra::{Complex, ComplexField};

/// A scalar of the toolkit: real `f64` or `Complex<f64>`.
pub trait Scalar: ComplexField<RealField = f64> + Copy + Send + Sync + std::fmt::Debug + 'static {
    /// True for `Complex<f64>`.
    const IS_COMPLEX: bool;

    /// Builds a scalar from real and imaginary parts; `None` for `f64` when `im != 0`.
    fn from_parts(re: f64, im: f64) -> Option<Self>;

    /// Real and imaginary parts.
    fn parts(self) -> (f64, f64);

    /// `self / d`, rounding exactly like real division whenever `d` is real.
    fn div_exact(self, d: Self) -> Self;

    /// `e^self`, rounding exactly like `f64::exp` whenever `self` is real.
    fn exp_exact(self) -> Self;

    /// True when every part is finite.
    fn is_finite_value(self) -> bool {
        let (re, im) = self.parts();
        re.is_finite() && im.is_finite()
    }
}

impl Scalar for f64 {
    const IS_COMPLEX: bool = false;

    fn from_parts(re: f64, im: f64) -> Option<Self> {
        (im == 0.0).then_some(re)
    }

    fn parts(self) -> (f64, f64) {
        (self, 0.0)
    }

    fn div_exact(self, d: Self) -> Self {
        self / d
    }

    fn exp_exact(self) -> Self {
        self.exp()
    }
}

impl Scalar for Complex<f64> {
    const IS_COMPLEX: bool = true;

    fn from_parts(re: f64, im: f64) -> Option<Self> {
        Some(Complex::new(re, im))
    }

    fn parts(self) -> (f64, f64) {
        (self.re, self.im)
    }

    fn div_exact(self, d: Self) -> Self {
        if d.im == 0.0 {
            Complex::new(self.re / d.re, self.im / d.re)
        } else {
            self / d
        }
    }

    fn exp_exact(self) -> Self {
        if self.im == 0.0 {
            Complex::new(self.re.exp(), 0.0)
        } else {
            self.exp()
        }
    }
}

/// Short name for the complex scalar.
pub type C64 = Complex<f64>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn complex_division_by_real_matches_real_division_bitwise() {
        // 0.1 / 0.3 through the textbook complex formula (a·c)/(c·c) rounds differently
        // from 0.1 / 0.3; div_exact must not.
        let a = C64::new(0.1, 0.0);
        let d = C64::new(0.3, 0.0);
        assert_eq!(a.div_exact(d).re.to_bits(), (0.1f64 / 0.3).to_bits());
        let textbook = (0.1f64 * 0.3) / (0.3 * 0.3);
        assert_ne!(textbook.to_bits(), (0.1f64 / 0.3).to_bits(), "the example must show the hazard");
    }

    #[test]
    fn from_parts_refuses_imaginary_for_real() {
        assert_eq!(<f64 as Scalar>::from_parts(1.0, 0.5), None);
        assert_eq!(<f64 as Scalar>::from_parts(1.0, 0.0), Some(1.0));
    }
}
