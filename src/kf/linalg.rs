//! Dense kernels the filter, the discretizer and the Lyapunov solver share: products, the
//! Cholesky factorization and its solves, and an LU solve with partial pivoting.
//!
//! nalgebra holds the matrices and does the analysis (SVD, eigenvalues); these few kernels are
//! written here, once and generically, for two reasons: (1) nalgebra hands large real products
//! to `matrixmultiply`, whose FMA kernels round differently from the complex path, and dovetail
//! promises a real model gives bit-identical results in complex arithmetic; (2) the filter needs
//! a Cholesky that reports *which* pivot failed. Sums always run in index order, so a result
//! never depends on the scalar type or the machine's SIMD width.
//!
//! Must not: form an explicit inverse (solve instead), or allocate inside a kernel loop.

use nalgebra::{DMatrix, DVector};

use super::scalar::Scalar;

/// `A·B`, summing over the inner index in order.
pub fn mul<T: Scalar>(a: &DMatrix<T>, b: &DMatrix<T>) -> DMatrix<T> {
    let mut c = DMatrix::zeros(a.nrows(), b.ncols());
    mul_into(&mut c, a, b);
    c
}

/// `C = A·B` into a preallocated `C` (column-major axpy form, which vectorizes for `f64`).
pub fn mul_into<T: Scalar>(c: &mut DMatrix<T>, a: &DMatrix<T>, b: &DMatrix<T>) {
    let (r, k) = a.shape();
    assert_eq!(k, b.nrows(), "mul: inner dimensions differ");
    assert_eq!(c.shape(), (r, b.ncols()), "mul: output shape");
    let a_s = a.as_slice();
    let b_s = b.as_slice();
    let c_s = c.as_mut_slice();
    for j in 0..b.ncols() {
        let c_col = &mut c_s[j * r..(j + 1) * r];
        c_col.fill(T::zero());
        for l in 0..k {
            let blj = b_s[j * k + l];
            let a_col = &a_s[l * r..(l + 1) * r];
            for (ci, &ai) in c_col.iter_mut().zip(a_col) {
                *ci += ai * blj;
            }
        }
    }
}

/// `A·Bᴴ` (Hermitian transpose of `B`; the plain transpose for real scalars).
pub fn mul_adj<T: Scalar>(a: &DMatrix<T>, b: &DMatrix<T>) -> DMatrix<T> {
    let mut c = DMatrix::zeros(a.nrows(), b.nrows());
    mul_adj_into(&mut c, a, b);
    c
}

/// `C = A·Bᴴ` into a preallocated `C`.
pub fn mul_adj_into<T: Scalar>(c: &mut DMatrix<T>, a: &DMatrix<T>, b: &DMatrix<T>) {
    let (r, k) = a.shape();
    let cn = b.nrows();
    assert_eq!(k, b.ncols(), "mul_adj: inner dimensions differ");
    assert_eq!(c.shape(), (r, cn), "mul_adj: output shape");
    let a_s = a.as_slice();
    let b_s = b.as_slice();
    let c_s = c.as_mut_slice();
    for j in 0..cn {
        let c_col = &mut c_s[j * r..(j + 1) * r];
        c_col.fill(T::zero());
        for l in 0..k {
            let bjl = b_s[l * cn + j].conjugate();
            let a_col = &a_s[l * r..(l + 1) * r];
            for (ci, &ai) in c_col.iter_mut().zip(a_col) {
                *ci += ai * bjl;
            }
        }
    }
}

/// `A·x`.
pub fn mul_vec<T: Scalar>(a: &DMatrix<T>, x: &DVector<T>) -> DVector<T> {
    let (r, k) = a.shape();
    assert_eq!(k, x.len(), "mul_vec: dimensions differ");
    let mut y = DVector::zeros(r);
    let a_s = a.as_slice();
    for l in 0..k {
        let xl = x[l];
        let a_col = &a_s[l * r..(l + 1) * r];
        for (yi, &ai) in y.iter_mut().zip(a_col) {
            *yi += ai * xl;
        }
    }
    y
}

/// `A·P·Aᴴ`.
pub fn congruence<T: Scalar>(a: &DMatrix<T>, p: &DMatrix<T>) -> DMatrix<T> {
    mul_adj(&mul(a, p), a)
}

/// Replaces `P` by its Hermitian part `(P + Pᴴ)/2`, which removes the rounding asymmetry a
/// covariance picks up in a product.
pub fn hermitian_part_in_place<T: Scalar>(p: &mut DMatrix<T>) {
    let n = p.nrows();
    for j in 0..n {
        for i in 0..j {
            let v = (p[(i, j)] + p[(j, i)].conjugate()).scale(0.5);
            p[(i, j)] = v;
            p[(j, i)] = v.conjugate();
        }
        let d = p[(j, j)].real();
        p[(j, j)] = T::from_real(d);
    }
}

/// The Hermitian transpose as a new matrix.
pub fn adjoint<T: Scalar>(a: &DMatrix<T>) -> DMatrix<T> {
    DMatrix::from_fn(a.ncols(), a.nrows(), |i, j| a[(j, i)].conjugate())
}

/// Largest column sum of moduli (the 1-norm).
pub fn norm1<T: Scalar>(a: &DMatrix<T>) -> f64 {
    a.column_iter().map(|c| c.iter().map(|v| v.modulus()).sum::<f64>()).fold(0.0, f64::max)
}

/// Largest row sum of moduli (the ∞-norm).
pub fn norm_inf<T: Scalar>(a: &DMatrix<T>) -> f64 {
    a.row_iter().map(|r| r.iter().map(|v| v.modulus()).sum::<f64>()).fold(0.0, f64::max)
}

/// Largest modulus of any entry.
pub fn max_abs<T: Scalar>(a: &DMatrix<T>) -> f64 {
    a.iter().map(|v| v.modulus()).fold(0.0, f64::max)
}

/// Where and why a Cholesky factorization stopped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CholeskyFailure {
    /// 0-based pivot index.
    pub index: usize,
    /// The pivot's value (real part of the Schur complement's diagonal).
    pub pivot: f64,
}

/// Lower-triangular factor `L` of a Hermitian positive definite `A = L·Lᴴ`, with a real
/// diagonal. Only the lower triangle of `A` is read. Fails at the first pivot that is not
/// above `tol` (an absolute threshold; pass 0 for "strictly positive").
pub fn cholesky<T: Scalar>(a: &DMatrix<T>, tol: f64) -> Result<DMatrix<T>, CholeskyFailure> {
    cholesky_impl(a, tol, false)
}

/// Like [`cholesky`], but for a positive *semi*definite matrix: a pivot in `[-tol, tol]` is
/// taken as zero and its column left zero (the factor then has rank below `n`); a pivot below
/// `-tol` fails. Used to draw correlated noise from a singular covariance.
pub fn cholesky_semidefinite<T: Scalar>(a: &DMatrix<T>, tol: f64) -> Result<DMatrix<T>, CholeskyFailure> {
    cholesky_impl(a, tol, true)
}

fn cholesky_impl<T: Scalar>(a: &DMatrix<T>, tol: f64, semidefinite: bool) -> Result<DMatrix<T>, CholeskyFailure> {
    let n = a.nrows();
    assert_eq!(n, a.ncols(), "cholesky: matrix must be square");
    let mut l = DMatrix::<T>::zeros(n, n);
    for j in 0..n {
        let mut s = a[(j, j)];
        for k in 0..j {
            let ljk = l[(j, k)];
            s -= ljk * ljk.conjugate();
        }
        let d = s.real();
        if !(d > tol) {
            if semidefinite && d >= -tol {
                continue; // zero pivot: column j stays zero
            }
            return Err(CholeskyFailure { index: j, pivot: d });
        }
        let ljj = d.sqrt();
        l[(j, j)] = T::from_real(ljj);
        for i in j + 1..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= l[(i, k)] * l[(j, k)].conjugate();
            }
            l[(i, j)] = s.unscale(ljj);
        }
    }
    Ok(l)
}

/// Solves `L·Lᴴ·X = B` for `X` given the factor from [`cholesky`].
pub fn cholesky_solve<T: Scalar>(l: &DMatrix<T>, b: &DMatrix<T>) -> DMatrix<T> {
    let n = l.nrows();
    assert_eq!(n, b.nrows(), "cholesky_solve: dimensions differ");
    let mut x = b.clone();
    for c in 0..x.ncols() {
        // forward: L·y = b
        for i in 0..n {
            let mut s = x[(i, c)];
            for k in 0..i {
                s -= l[(i, k)] * x[(k, c)];
            }
            x[(i, c)] = s.unscale(l[(i, i)].real());
        }
        // backward: Lᴴ·x = y
        for i in (0..n).rev() {
            let mut s = x[(i, c)];
            for k in i + 1..n {
                s -= l[(k, i)].conjugate() * x[(k, c)];
            }
            x[(i, c)] = s.unscale(l[(i, i)].real());
        }
    }
    x
}

/// `A` was singular to working precision at this column of the elimination.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Singular {
    pub column: usize,
}

/// Solves `A·X = B` by LU with partial pivoting (largest modulus in the column).
pub fn lu_solve<T: Scalar>(a: &DMatrix<T>, b: &DMatrix<T>) -> Result<DMatrix<T>, Singular> {
    let n = a.nrows();
    assert_eq!(n, a.ncols(), "lu_solve: matrix must be square");
    assert_eq!(n, b.nrows(), "lu_solve: dimensions differ");
    let mut m = a.clone();
    let mut x = b.clone();
    let scale = max_abs(a);
    for col in 0..n {
        let (piv, piv_abs) =
            (col..n)
                .map(|i| (i, m[(i, col)].modulus()))
                .fold((col, -1.0), |best, cur| if cur.1 > best.1 { cur } else { best });
        if !(piv_abs > scale * f64::EPSILON * n as f64) {
            return Err(Singular { column: col });
        }
        if piv != col {
            m.swap_rows(piv, col);
            x.swap_rows(piv, col);
        }
        let p = m[(col, col)];
        for i in col + 1..n {
            let f = m[(i, col)].div_exact(p);
            if f == T::zero() {
                continue;
            }
            m[(i, col)] = T::zero();
            for j in col + 1..n {
                let v = m[(col, j)];
                m[(i, j)] -= f * v;
            }
            for j in 0..x.ncols() {
                let v = x[(col, j)];
                x[(i, j)] -= f * v;
            }
        }
    }
    for j in 0..x.ncols() {
        for i in (0..n).rev() {
            let mut s = x[(i, j)];
            for k in i + 1..n {
                s -= m[(i, k)] * x[(k, j)];
            }
            x[(i, j)] = s.div_exact(m[(i, i)]);
        }
    }
    Ok(x)
}

/// Converts a real matrix to the scalar type `T`.
pub fn from_real<T: Scalar>(a: &DMatrix<f64>) -> DMatrix<T> {
    a.map(T::from_real)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kf::scalar::C64;

    #[test]
    fn cholesky_solve_recovers_rhs() {
        let a = DMatrix::from_row_slice(3, 3, &[6.0, 2.0, 1.0, 2.0, 8.0, 3.0, 1.0, 3.0, 12.0]);
        let b = DMatrix::from_row_slice(3, 1, &[1.0, -2.0, 0.5]);
        let l = cholesky(&a, 0.0).unwrap();
        let x = cholesky_solve(&l, &b);
        let r = mul(&a, &x) - &b;
        assert!(r.amax() < 1e-14, "residual {}", r.amax());
    }

    #[test]
    fn cholesky_names_the_failing_pivot() {
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        let e = cholesky(&a, 0.0).unwrap_err();
        assert_eq!(e.index, 1);
        assert!((e.pivot + 3.0).abs() < 1e-15);
    }

    #[test]
    fn lu_solve_matches_product() {
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 2.0, 1.0, 4.0, -1.0, 3.0, 1.0, 3.0, -2.0]);
        let b = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 2.0, -1.0]);
        let x = lu_solve(&a, &b).unwrap();
        assert!((mul(&a, &x) - b).amax() < 1e-14);
    }

    #[test]
    fn real_and_complex_kernels_agree_bitwise() {
        let a = DMatrix::from_fn(7, 7, |i, j| ((i * 7 + j) as f64 * 0.37).sin() + if i == j { 9.0 } else { 0.0 });
        let spd = mul_adj(&a, &a);
        let b = DMatrix::from_fn(7, 2, |i, j| (i as f64 - j as f64) / 3.0);
        let xr = lu_solve(&a, &b).unwrap();
        let lr = cholesky(&spd, 0.0).unwrap();
        let sr = cholesky_solve(&lr, &b);
        let ac: DMatrix<C64> = from_real(&a);
        let bc: DMatrix<C64> = from_real(&b);
        let xc = lu_solve(&ac, &bc).unwrap();
        let lc = cholesky(&mul_adj(&ac, &ac), 0.0).unwrap();
        let sc = cholesky_solve(&lc, &bc);
        for (r, c) in xr.iter().zip(xc.iter()).chain(sr.iter().zip(sc.iter())) {
            assert_eq!(r.to_bits(), c.re.to_bits());
            assert_eq!(c.im, 0.0);
        }
    }
}
