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

mod factor;
mod product;

pub use factor::*;
pub use product::*;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kf::scalar::C64;
    use nalgebra::DMatrix;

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
