//! Products: one real kernel (register-accumulated columns, instances for the common state
//! sizes) behind the real and complex products, the congruences, norms and conversions.

use std::any::TypeId;

use nalgebra::{DMatrix, DVector};

use crate::kf::scalar::Scalar;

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
    let o = p.as_mut_slice();
    // Column j above the diagonal against row j left of it (in the columns before j, a stride
    // of n apart), without index arithmetic or bounds checks per element.
    for j in 0..n {
        let (left, right) = o.split_at_mut(j * n);
        let col = &mut right[..n];
        for (upper, lower) in col[..j].iter_mut().zip(left[j..].iter_mut().step_by(n)) {
            let v = (*upper + lower.conjugate()).scale(0.5);
            *upper = v;
            *lower = v.conjugate();
        }
        col[j] = T::from_real(col[j].real());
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
    // Column j below the diagonal mirrored into row j right of it: the column is read from the
    // part before column j + 1, the row written into the part after it with a stride of r (no
    // index arithmetic or bounds checks per element: this runs three times per `kf run` step).
    for j in 0..r {
        let (left, right) = o.split_at_mut((j + 1) * r);
        let col = &mut left[j * r..];
        col[j] = T::from_real(col[j].real());
        // Empty past the last column (where `right` has no column j + 1 either).
        let row = right.get_mut(j..).unwrap_or_default();
        for (dst, src) in row.iter_mut().step_by(r).zip(&col[j + 1..]) {
            *dst = src.conjugate();
        }
    }
}

/// Converts a real matrix to the scalar type `T`.
pub fn from_real<T: Scalar>(a: &DMatrix<f64>) -> DMatrix<T> {
    a.map(T::from_real)
}
