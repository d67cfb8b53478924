//! Dense kernels the filter, the discretizer and the Lyapunov solver share: products, the
//! Cholesky factorization and its solves, and an LU solve with partial pivoting.
//!
//! nalgebra holds the matrices and does the analysis (SVD, eigenvalues). Products go through
//! one real kernel (register-accumulated columns, instances for the common state sizes); a
//! complex product is formed from four real ones, Re = ArBr − AiBi and Im = ArBi + AiBr, so a
//! real model run in complex arithmetic goes through exactly the same real arithmetic and gives
//! bit-identical results (with Ai = Bi = 0 the extra terms are exact zeros). The factorizations and solves are written
//! here, generically, because the filter needs a Cholesky that reports *which* pivot failed and
//! because their divisions must round alike for both scalar types.
//!
//! Must not: form an explicit inverse (solve instead), or allocate inside a kernel loop.

use std::any::TypeId;

use nalgebra::{DMatrix, DVector};

use super::scalar::Scalar;

/// `A·B`.
pub fn mul<T: Scalar>(a: &DMatrix<T>, b: &DMatrix<T>) -> DMatrix<T> {
    let mut c = DMatrix::zeros(a.nrows(), b.ncols());
    mul_into(&mut c, a, b);
    c
}

/// `C = A·B` into a preallocated `C`.
pub fn mul_into<T: Scalar>(c: &mut DMatrix<T>, a: &DMatrix<T>, b: &DMatrix<T>) {
    assert_eq!(a.ncols(), b.nrows(), "mul: inner dimensions differ");
    assert_eq!(c.shape(), (a.nrows(), b.ncols()), "mul: output shape");
    product(c.as_mut_slice(), a.as_slice(), b.as_slice(), (a.nrows(), a.ncols(), b.ncols()), false, Part::Full);
}

/// `A·Bᴴ` (Hermitian transpose of `B`; the plain transpose for real scalars).
pub fn mul_adj<T: Scalar>(a: &DMatrix<T>, b: &DMatrix<T>) -> DMatrix<T> {
    let mut c = DMatrix::zeros(a.nrows(), b.nrows());
    mul_adj_into(&mut c, a, b);
    c
}

/// `C = A·Bᴴ` into a preallocated `C`.
pub fn mul_adj_into<T: Scalar>(c: &mut DMatrix<T>, a: &DMatrix<T>, b: &DMatrix<T>) {
    mul_adj_part(c, a, b, Part::Full);
}

fn mul_adj_part<T: Scalar>(c: &mut DMatrix<T>, a: &DMatrix<T>, b: &DMatrix<T>, part: Part) {
    assert_eq!(a.ncols(), b.ncols(), "mul_adj: inner dimensions differ");
    assert_eq!(c.shape(), (a.nrows(), b.nrows()), "mul_adj: output shape");
    product(c.as_mut_slice(), a.as_slice(), b.as_slice(), (a.nrows(), a.ncols(), b.nrows()), true, part);
}

/// Which entries of a product the caller uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Part {
    Full,
    /// Only the lower triangle (row ≥ column) of a square result; the entries above may be
    /// left as they were. Each entry computed is computed exactly as in a full product.
    Lower,
}

/// The slice as `f64`s when `T` is `f64`.
fn real_slice<T: Scalar>(s: &[T]) -> Option<&[f64]> {
    // SAFETY: T is f64 (same type id), so the cast is the identity.
    (TypeId::of::<T>() == TypeId::of::<f64>())
        .then(|| unsafe { std::slice::from_raw_parts(s.as_ptr().cast(), s.len()) })
}

fn real_slice_mut<T: Scalar>(s: &mut [T]) -> Option<&mut [f64]> {
    // SAFETY: T is f64 (same type id), so the cast is the identity.
    (TypeId::of::<T>() == TypeId::of::<f64>())
        .then(|| unsafe { std::slice::from_raw_parts_mut(s.as_mut_ptr().cast(), s.len()) })
}

/// C (r×cn) = A (r×k)·B, or A·Bᴴ, column-major, through the real kernel only (see the module
/// note).
fn product<T: Scalar>(c: &mut [T], a: &[T], b: &[T], (r, k, cn): (usize, usize, usize), adjoint_b: bool, part: Part) {
    if let (Some(cr), Some(ar), Some(br)) = (real_slice_mut(c), real_slice(a), real_slice(b)) {
        real_product_part(cr, ar, br, (r, k, cn), adjoint_b, part);
        return;
    }
    // Complex: four real products. A·B: Re = ArBr − AiBi, Im = ArBi + AiBr;
    // A·Bᴴ: Re = ArBrᵀ + AiBiᵀ, Im = AiBrᵀ − ArBiᵀ.
    let split = |m: &[T]| -> (Vec<f64>, Vec<f64>) {
        (m.iter().map(|v| v.parts().0).collect(), m.iter().map(|v| v.parts().1).collect())
    };
    let (ar, ai) = split(a);
    let (br, bi) = split(b);
    let mut t = [vec![0.0; r * cn], vec![0.0; r * cn], vec![0.0; r * cn], vec![0.0; r * cn]];
    for (out, (x, y)) in t.iter_mut().zip([(&ar, &br), (&ai, &bi), (&ar, &bi), (&ai, &br)]) {
        real_product_part(out, x, y, (r, k, cn), adjoint_b, part);
    }
    for (idx, v) in c.iter_mut().enumerate() {
        let (re, im) = if adjoint_b {
            (t[0][idx] + t[1][idx], t[3][idx] - t[2][idx])
        } else {
            (t[0][idx] - t[1][idx], t[2][idx] + t[3][idx])
        };
        *v = T::from_parts(re, im).expect("complex scalar");
    }
}

/// The real kernel for `part` of the product: square lower-triangle products of the common
/// sizes skip the column blocks above the diagonal, everything else is a full product.
fn real_product_part(c: &mut [f64], a: &[f64], b: &[f64], (r, k, cn): (usize, usize, usize), bt: bool, part: Part) {
    if part == Part::Lower && r == k && r == cn && (r == 12 || r == 15) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            unsafe { real_product_lower_avx2(c, a, b, r, bt) };
            return;
        }
        real_product_lower_portable(c, a, b, r, bt);
        return;
    }
    real_product(c, a, b, r, k, cn, bt);
}

/// The real kernel: C (r×cn) = A (r×k)·B (k×cn), or A·Bᵀ when `b_transposed` (B is cn×k),
/// column-major. Each column of C is accumulated in registers over the inner index in order,
/// starting from +0; the common state sizes get instances with the row count known to the
/// compiler. No fused multiply-add, so every instance rounds alike.
fn real_product(c: &mut [f64], a: &[f64], b: &[f64], r: usize, k: usize, cn: usize, b_transposed: bool) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        unsafe { real_product_avx2(c, a, b, r, k, cn, b_transposed) };
        return;
    }
    real_product_portable(c, a, b, r, k, cn, b_transposed);
}

/// The same kernel compiled for AVX2: wider vectors across the rows of a column, the same
/// multiplies and adds per entry in the same order (no fused multiply-add), so the bits do not
/// depend on which one ran.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn real_product_avx2(c: &mut [f64], a: &[f64], b: &[f64], r: usize, k: usize, cn: usize, b_transposed: bool) {
    real_product_portable(c, a, b, r, k, cn, b_transposed);
}

#[inline(always)]
fn real_product_portable(c: &mut [f64], a: &[f64], b: &[f64], r: usize, k: usize, cn: usize, b_transposed: bool) {
    match (r, k) {
        (12, 12) if b_transposed => real_product_square::<12, true>(c, a, b, cn),
        (12, 12) => real_product_square::<12, false>(c, a, b, cn),
        (15, 15) if b_transposed => real_product_square::<15, true>(c, a, b, cn),
        (15, 15) => real_product_square::<15, false>(c, a, b, cn),
        _ => {}
    }
    if (r == 12 || r == 15) && k == r {
        return;
    }
    match r {
        2 => real_product_fixed::<2>(c, a, b, k, cn, b_transposed),
        3 => real_product_fixed::<3>(c, a, b, k, cn, b_transposed),
        12 => real_product_fixed::<12>(c, a, b, k, cn, b_transposed),
        15 => real_product_fixed::<15>(c, a, b, k, cn, b_transposed),
        16 => real_product_fixed::<16>(c, a, b, k, cn, b_transposed),
        _ => {
            for j in 0..cn {
                let c_col = &mut c[j * r..(j + 1) * r];
                c_col.fill(0.0);
                for l in 0..k {
                    let blj = if b_transposed { b[l * cn + j] } else { b[j * k + l] };
                    for (ci, &ai) in c_col.iter_mut().zip(&a[l * r..(l + 1) * r]) {
                        *ci += ai * blj;
                    }
                }
            }
        }
    }
}

/// Square inner dimension known too (k = R): the whole column loop unrolls.
#[inline(always)]
fn real_product_square<const R: usize, const BT: bool>(c: &mut [f64], a: &[f64], b: &[f64], cn: usize) {
    let a: &[f64] = &a[..R * R];
    for j in 0..cn {
        let mut acc = [0.0f64; R];
        for l in 0..R {
            let blj = if BT { b[l * cn + j] } else { b[j * R + l] };
            let a_col: &[f64; R] = a[l * R..(l + 1) * R].try_into().expect("column of R");
            for i in 0..R {
                acc[i] += a_col[i] * blj;
            }
        }
        c[j * R..(j + 1) * R].copy_from_slice(&acc);
    }
}

#[inline(always)]
fn real_product_fixed<const R: usize>(c: &mut [f64], a: &[f64], b: &[f64], k: usize, cn: usize, b_transposed: bool) {
    let a = &a[..R * k];
    for j in 0..cn {
        let mut acc = [0.0f64; R];
        for (l, a_col) in a.chunks_exact(R).enumerate() {
            let blj = if b_transposed { b[l * cn + j] } else { b[j * k + l] };
            let a_col: &[f64; R] = a_col.try_into().expect("chunk of R");
            for i in 0..R {
                acc[i] += a_col[i] * blj;
            }
        }
        c[j * R..(j + 1) * R].copy_from_slice(&acc);
    }
}

/// The lower-triangle square kernel compiled for AVX2 (same operations per entry).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn real_product_lower_avx2(c: &mut [f64], a: &[f64], b: &[f64], r: usize, b_transposed: bool) {
    real_product_lower_portable(c, a, b, r, b_transposed);
}

#[inline(always)]
fn real_product_lower_portable(c: &mut [f64], a: &[f64], b: &[f64], r: usize, b_transposed: bool) {
    match (r, b_transposed) {
        (12, true) => real_product_square_lower::<12, true>(c, a, b),
        (12, false) => real_product_square_lower::<12, false>(c, a, b),
        (15, true) => real_product_square_lower::<15, true>(c, a, b),
        (15, false) => real_product_square_lower::<15, false>(c, a, b),
        _ => real_product_portable(c, a, b, r, r, r, b_transposed),
    }
}

/// Square product of which only the lower triangle is wanted: column j is accumulated from the
/// block of four rows that holds its diagonal down, each entry exactly as in
/// [`real_product_square`] (so a mirrored result is the same as a mirrored full product).
#[inline(always)]
fn real_product_square_lower<const R: usize, const BT: bool>(c: &mut [f64], a: &[f64], b: &[f64]) {
    for j in 0..R {
        match j / 4 {
            0 => column_from::<R, 0, BT>(c, a, b, j),
            1 => column_from::<R, 4, BT>(c, a, b, j),
            2 => column_from::<R, 8, BT>(c, a, b, j),
            _ => column_from::<R, 12, BT>(c, a, b, j),
        }
    }
}

/// Rows `S..R` of column j of the square product (R×R·R×R).
#[inline(always)]
fn column_from<const R: usize, const S: usize, const BT: bool>(c: &mut [f64], a: &[f64], b: &[f64], j: usize) {
    let a: &[f64] = &a[..R * R];
    let mut acc = [0.0f64; R];
    for l in 0..R {
        let blj = if BT { b[l * R + j] } else { b[j * R + l] };
        let a_col: &[f64; R] = a[l * R..(l + 1) * R].try_into().expect("column of R");
        for i in S..R {
            acc[i] += a_col[i] * blj;
        }
    }
    c[j * R + S..(j + 1) * R].copy_from_slice(&acc[S..]);
}

/// `A·x`.
pub fn mul_vec<T: Scalar>(a: &DMatrix<T>, x: &DVector<T>) -> DVector<T> {
    let mut y = DVector::<T>::zeros(a.nrows());
    mul_vec_into(&mut y, a, x);
    y
}

/// `y = A·x` into a preallocated `y`.
pub fn mul_vec_into<T: Scalar>(y: &mut DVector<T>, a: &DMatrix<T>, x: &DVector<T>) {
    assert_eq!(a.ncols(), x.len(), "mul_vec: dimensions differ");
    assert_eq!(y.len(), a.nrows(), "mul_vec: output length");
    product(y.as_mut_slice(), a.as_slice(), x.as_slice(), (a.nrows(), a.ncols(), 1), false, Part::Full);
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

/// `A·P·Aᴴ` for Hermitian `P`, made exactly Hermitian by mirroring its lower triangle.
pub fn congruence_hermitian<T: Scalar>(a: &DMatrix<T>, p: &DMatrix<T>) -> DMatrix<T> {
    let mut out = DMatrix::<T>::zeros(a.nrows(), a.nrows());
    let mut scratch = DMatrix::<T>::zeros(a.nrows(), p.ncols());
    congruence_hermitian_into(&mut out, a, p, &mut scratch);
    out
}

/// [`congruence_hermitian`] into preallocated `out` (r×r) with `scratch` (r×n) for `A·P`.
pub fn congruence_hermitian_into<T: Scalar>(
    out: &mut DMatrix<T>,
    a: &DMatrix<T>,
    p: &DMatrix<T>,
    scratch: &mut DMatrix<T>,
) {
    mul_into(scratch, a, p);
    // Only the lower triangle is kept (mirrored below), so only it is computed.
    mul_adj_part(out, scratch, a, Part::Lower);
    let r = out.nrows();
    let o = out.as_mut_slice();
    for j in 0..r {
        let d = o[j * r + j].real();
        o[j * r + j] = T::from_real(d);
        for i in j + 1..r {
            o[i * r + j] = o[j * r + i].conjugate();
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
    fn right_solve_recovers_rhs() {
        let a = DMatrix::from_row_slice(3, 3, &[6.0, 2.0, 1.0, 2.0, 8.0, 3.0, 1.0, 3.0, 12.0]);
        let b = DMatrix::from_row_slice(2, 3, &[1.0, -2.0, 0.5, 3.0, 0.25, -1.0]);
        let l = cholesky(&a, 0.0).unwrap();
        let x = cholesky_solve_right(&l, &b);
        assert!((mul(&x, &a) - &b).amax() < 1e-14);
    }

    #[test]
    fn lu_solve_matches_product() {
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 2.0, 1.0, 4.0, -1.0, 3.0, 1.0, 3.0, -2.0]);
        let b = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 2.0, -1.0]);
        let x = lu_solve(&a, &b).unwrap();
        assert!((mul(&a, &x) - b).amax() < 1e-14);
    }

    #[test]
    fn congruence_computes_the_lower_triangle_as_a_full_product_does() {
        for n in [3, 12, 15] {
            let a = DMatrix::from_fn(n, n, |i, j| ((i * n + j) as f64 * 0.61).cos() + if i == j { 1.0 } else { 0.0 });
            let p = mul_adj(&a, &a).map(|v| v * 0.3);
            let full = mul_adj(&mul(&a, &p), &a);
            let c = congruence_hermitian(&a, &p);
            let cc = congruence_hermitian(&from_real::<C64>(&a), &from_real::<C64>(&p));
            for j in 0..n {
                for i in j..n {
                    assert_eq!(c[(i, j)].to_bits(), full[(i, j)].to_bits(), "n {n} ({i}, {j})");
                    assert_eq!(c[(j, i)].to_bits(), full[(i, j)].to_bits(), "n {n} ({j}, {i})");
                    assert_eq!(cc[(i, j)].re.to_bits(), full[(i, j)].to_bits(), "complex n {n} ({i}, {j})");
                    assert_eq!(cc[(j, i)].re.to_bits(), full[(i, j)].to_bits(), "complex n {n} ({j}, {i})");
                }
            }
        }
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
