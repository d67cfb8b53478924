//! Factorizations and solves: Cholesky (reporting which pivot failed) and its solves from the
//! left and the right, and an LU solve with partial pivoting.

use nalgebra::DMatrix;

use super::product::max_abs;
use crate::kf::scalar::Scalar;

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
    let mut l = DMatrix::<T>::zeros(a.nrows(), a.nrows());
    cholesky_into(&mut l, a, tol, semidefinite)?;
    Ok(l)
}

/// The factorization of [`cholesky`] into a preallocated `l` (left-looking, column by column:
/// column j of L is column j of A minus Σ_{k<j} conj(L[j,k])·(column k of L), then scaled).
pub fn cholesky_into<T: Scalar>(
    l: &mut DMatrix<T>,
    a: &DMatrix<T>,
    tol: f64,
    semidefinite: bool,
) -> Result<(), CholeskyFailure> {
    let n = a.nrows();
    assert_eq!(n, a.ncols(), "cholesky: matrix must be square");
    assert_eq!(l.shape(), (n, n), "cholesky: output shape");
    let (a_s, l_s) = (a.as_slice(), l.as_mut_slice());
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { cholesky_avx2(l_s, a_s, n, tol, semidefinite) };
    }
    cholesky_sized(l_s, a_s, n, tol, semidefinite)
}

/// [`cholesky_sized`] compiled for AVX2 (same operations per entry, wider vectors).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn cholesky_avx2<T: Scalar>(
    l_s: &mut [T],
    a_s: &[T],
    n: usize,
    tol: f64,
    semi: bool,
) -> Result<(), CholeskyFailure> {
    cholesky_sized(l_s, a_s, n, tol, semi)
}

#[inline(always)]
fn cholesky_sized<T: Scalar>(l_s: &mut [T], a_s: &[T], n: usize, tol: f64, semi: bool) -> Result<(), CholeskyFailure> {
    match n {
        12 => cholesky_fixed::<T, 12>(l_s, a_s, tol, semi),
        15 => cholesky_fixed::<T, 15>(l_s, a_s, tol, semi),
        16 => cholesky_fixed::<T, 16>(l_s, a_s, tol, semi),
        _ => cholesky_dyn(l_s, a_s, n, tol, semi),
    }
}

/// Fixed size: each column is updated over its whole length (the rows above the diagonal are
/// scratch and cleared), which unrolls and vectorizes; every entry on or below the diagonal
/// sees the same operations in the same order as in [`cholesky_dyn`].
#[inline(always)]
fn cholesky_fixed<T: Scalar, const N: usize>(
    l_s: &mut [T],
    a_s: &[T],
    tol: f64,
    semi: bool,
) -> Result<(), CholeskyFailure> {
    let l_s = &mut l_s[..N * N];
    for j in 0..N {
        let (done, rest) = l_s.split_at_mut(j * N);
        let col: &mut [T; N] = (&mut rest[..N]).try_into().expect("column of N");
        col.copy_from_slice(&a_s[j * N..(j + 1) * N]);
        for k in 0..j {
            let lk: &[T; N] = (&done[k * N..(k + 1) * N]).try_into().expect("column of N");
            let ljk = lk[j].conjugate();
            for i in 0..N {
                col[i] -= lk[i] * ljk;
            }
        }
        for v in col[..j].iter_mut() {
            *v = T::zero();
        }
        pivot(&mut col[j..], j, tol, semi)?;
    }
    Ok(())
}

fn cholesky_dyn<T: Scalar>(l_s: &mut [T], a_s: &[T], n: usize, tol: f64, semi: bool) -> Result<(), CholeskyFailure> {
    l_s.fill(T::zero());
    for j in 0..n {
        let (done, rest) = l_s.split_at_mut(j * n);
        let col = &mut rest[j..n];
        col.copy_from_slice(&a_s[j * n + j..(j + 1) * n]);
        for k in 0..j {
            let ljk = done[k * n + j].conjugate();
            for (v, &lik) in col.iter_mut().zip(&done[k * n + j..(k + 1) * n]) {
                *v -= lik * ljk;
            }
        }
        pivot(col, j, tol, semi)?;
    }
    Ok(())
}

/// Finishes column j (its part on and below the diagonal): checks the pivot, takes its root and
/// scales the rest by its reciprocal; a zero pivot of a semidefinite matrix clears the column.
#[inline(always)]
fn pivot<T: Scalar>(col: &mut [T], j: usize, tol: f64, semi: bool) -> Result<(), CholeskyFailure> {
    let d = col[0].real();
    if !(d > tol) {
        if semi && d >= -tol {
            col.fill(T::zero());
            return Ok(());
        }
        return Err(CholeskyFailure { index: j, pivot: d });
    }
    let ljj = d.sqrt();
    let inv = 1.0 / ljj;
    col[0] = T::from_real(ljj);
    for v in col[1..].iter_mut() {
        *v = v.scale(inv);
    }
    Ok(())
}

/// Solves `L·Lᴴ·X = B` for `X` given the factor from [`cholesky`].
pub fn cholesky_solve<T: Scalar>(l: &DMatrix<T>, b: &DMatrix<T>) -> DMatrix<T> {
    let mut x = b.clone();
    cholesky_solve_in_place(l, &mut x);
    x
}

/// Solves `L·Lᴴ·X = B` in place (`B` becomes `X`), column by column on contiguous slices:
/// forward substitution as column axpys, backward substitution as dot products.
pub fn cholesky_solve_in_place<T: Scalar>(l: &DMatrix<T>, x: &mut DMatrix<T>) {
    let n = l.nrows();
    assert_eq!(n, x.nrows(), "cholesky_solve: dimensions differ");
    let l_s = l.as_slice();
    // Reciprocals of the (real) diagonal, once: a multiply is far cheaper than a division, and
    // real and complex scalars round it identically.
    // (On the stack for the common sizes: this runs once per filter update.)
    let mut inv_small = [0.0; 16];
    let mut inv_large = Vec::new();
    let inv: &mut [f64] = if n <= inv_small.len() {
        &mut inv_small[..n]
    } else {
        inv_large.resize(n, 0.0);
        &mut inv_large
    };
    for (i, v) in inv.iter_mut().enumerate() {
        *v = 1.0 / l_s[i * n + i].real();
    }
    for xc in x.as_mut_slice().chunks_exact_mut(n.max(1)) {
        // forward: L·y = b
        for k in 0..n {
            let l_col = &l_s[k * n..(k + 1) * n];
            let yk = xc[k].scale(inv[k]);
            xc[k] = yk;
            for i in k + 1..n {
                xc[i] -= l_col[i] * yk;
            }
        }
        // backward: Lᴴ·x = y
        for i in (0..n).rev() {
            let l_col = &l_s[i * n..(i + 1) * n];
            let mut s = xc[i];
            for k in i + 1..n {
                s -= l_col[k].conjugate() * xc[k];
            }
            xc[i] = s.scale(inv[i]);
        }
    }
}

/// Solves `X·(L·Lᴴ) = B` for `X` (a right division by a factored Hermitian matrix), as the
/// gains need it: K = P Hᴴ S⁻¹ and C = P Φᴴ P⁻⁻¹ without forming either inverse. Works on
/// whole columns of `B` (contiguous), two triangular sweeps:
/// Z·Lᴴ = B, then X·L = Z.
pub fn cholesky_solve_right<T: Scalar>(l: &DMatrix<T>, b: &DMatrix<T>) -> DMatrix<T> {
    let mut x = b.clone();
    cholesky_solve_right_in_place(l, &mut x);
    x
}

/// [`cholesky_solve_right`] in place: `X` holds `B` on entry and the solution on return.
pub fn cholesky_solve_right_in_place<T: Scalar>(l: &DMatrix<T>, x: &mut DMatrix<T>) {
    let n = l.nrows();
    let r = x.nrows();
    assert_eq!(n, x.ncols(), "cholesky_solve_right: dimensions differ");
    let l_s = l.as_slice();
    let xs = x.as_mut_slice();
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        unsafe { solve_right_avx2(xs, l_s, n, r) };
        return;
    }
    solve_right_sized(xs, l_s, n, r);
}

/// [`solve_right_sized`] compiled for AVX2 (same operations per entry, wider vectors).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn solve_right_avx2<T: Scalar>(xs: &mut [T], l_s: &[T], n: usize, r: usize) {
    solve_right_sized(xs, l_s, n, r);
}

#[inline(always)]
fn solve_right_sized<T: Scalar>(xs: &mut [T], l_s: &[T], n: usize, r: usize) {
    match r {
        2 => solve_right_body(xs, l_s, n, 2),
        12 => solve_right_body(xs, l_s, n, 12),
        15 => solve_right_body(xs, l_s, n, 15),
        16 => solve_right_body(xs, l_s, n, 16),
        _ => solve_right_body(xs, l_s, n, r),
    }
}

/// The two sweeps of the right solve on an r-row, n-column block (r a constant in the common
/// instances, so the column loops unroll).
#[inline(always)]
fn solve_right_body<T: Scalar>(xs: &mut [T], l_s: &[T], n: usize, r: usize) {
    // Z[:,j] = (B[:,j] − Σ_{k<j} Z[:,k]·conj(L[j,k])) / L[j,j]
    for j in 0..n {
        let inv = 1.0 / l_s[j * n + j].real();
        let (done, rest) = xs.split_at_mut(j * r);
        let col = &mut rest[..r];
        for k in 0..j {
            let c = l_s[k * n + j].conjugate();
            let zk = &done[k * r..(k + 1) * r];
            for i in 0..r {
                col[i] -= zk[i] * c;
            }
        }
        for v in col.iter_mut() {
            *v = v.scale(inv);
        }
    }
    // X[:,j] = (Z[:,j] − Σ_{k>j} X[:,k]·L[k,j]) / L[j,j], j from the last
    for j in (0..n).rev() {
        let inv = 1.0 / l_s[j * n + j].real();
        let (head, tail) = xs.split_at_mut((j + 1) * r);
        let col = &mut head[j * r..];
        for k in j + 1..n {
            let c = l_s[j * n + k];
            let xk = &tail[(k - j - 1) * r..(k - j) * r];
            for i in 0..r {
                col[i] -= xk[i] * c;
            }
        }
        for v in col.iter_mut() {
            *v = v.scale(inv);
        }
    }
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
