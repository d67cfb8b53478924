//! Continuous-time model → discrete transition matrix Φ = e^(FΔ) and process-noise
//! covariance Qd = ∫₀^Δ e^(Fτ) G Qc Gᴴ e^(Fᴴτ) dτ.
//!
//! Qd comes from Van Loan's (1978) block exponential: with
//! M = [[−F, G Qc Gᴴ], [0, Fᴴ]]·Δ, e^M = [[·, Φ⁻¹Qd], [0, Φᴴ]], so Φ = (e^M)₂₂ᴴ and
//! Qd = Φ · (e^M)₁₂ — one exponential, no inverse, no quadrature. For idempotent F the briefing's
//! closed forms are used instead: Φ = I + F(e^Δ − 1) and, with a(τ) = e^τ − 1,
//! Qd = Δ·Q + c₁(FQ + QFᴴ) + c₂ FQFᴴ, c₁ = ∫a = e^Δ − 1 − Δ, c₂ = ∫a² = (e^(2Δ) − 1)/2 − 2(e^Δ − 1) + Δ.
//!
//! Must not: return an asymmetric Qd (it is symmetrized), or discretize a non-finite model.

use nalgebra::DMatrix;

use super::expm::{expm, expm_idempotent, ExpmInfo, Method};
use super::linalg::{adjoint, congruence, hermitian_part_in_place, mul, mul_adj};
use super::scalar::Scalar;
use super::KfError;

/// Result of a discretization.
#[derive(Debug, Clone)]
pub struct Discretized<T: Scalar> {
    pub phi: DMatrix<T>,
    pub qd: DMatrix<T>,
    pub method: Method,
    pub info: Option<ExpmInfo>,
}

/// Φ and Qd for `ẋ = F x + G w`, `E[w wᴴ] = Qc δ(t)`, step `dt_s`.
pub fn discretize<T: Scalar>(
    f: &DMatrix<T>,
    g: &DMatrix<T>,
    qc: &DMatrix<T>,
    dt_s: f64,
    method: Method,
) -> Result<Discretized<T>, KfError> {
    let n = f.nrows();
    let q = congruence(g, qc); // G Qc Gᴴ, n×n
    match method {
        Method::ClosedForm => {
            let phi = expm_idempotent(f, dt_s)?;
            let c1 = dt_s.exp_m1() - dt_s;
            let c2 = 0.5 * (2.0 * dt_s).exp_m1() - 2.0 * dt_s.exp_m1() + dt_s;
            let fq = mul(f, &q);
            let fq_qf = &fq + adjoint(&fq);
            let fqf = mul_adj(&fq, f);
            let mut qd = q.map(|v| v.scale(dt_s)) + fq_qf.map(|v| v.scale(c1)) + fqf.map(|v| v.scale(c2));
            hermitian_part_in_place(&mut qd);
            Ok(Discretized { phi, qd, method, info: None })
        }
        Method::Pade | Method::Taylor => {
            let mut m = DMatrix::<T>::zeros(2 * n, 2 * n);
            for j in 0..n {
                for i in 0..n {
                    m[(i, j)] = -f[(i, j)].scale(dt_s);
                    m[(i, n + j)] = q[(i, j)].scale(dt_s);
                    m[(n + i, n + j)] = f[(j, i)].conjugate().scale(dt_s);
                }
            }
            let (em, info) = expm(&m, method)?;
            let phi = adjoint(&em.view((n, n), (n, n)).clone_owned());
            let upper_right = em.view((0, n), (n, n)).clone_owned();
            let mut qd = mul(&phi, &upper_right);
            hermitian_part_in_place(&mut qd);
            Ok(Discretized { phi, qd, method, info: Some(info) })
        }
    }
}

/// Just Φ = e^(FΔ) by the chosen method (no noise).
pub fn transition<T: Scalar>(f: &DMatrix<T>, dt_s: f64, method: Method) -> Result<DMatrix<T>, KfError> {
    match method {
        Method::ClosedForm => expm_idempotent(f, dt_s),
        _ => Ok(expm(&f.map(|v| v.scale(dt_s)), method)?.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn van_loan_matches_double_integrator_closed_form() {
        // ẋ = [[0,1],[0,0]] x + w, Qc = I: Qd = [[Δ + Δ³/3, Δ²/2], [Δ²/2, Δ]].
        let f = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let g = DMatrix::identity(2, 2);
        let qc = DMatrix::identity(2, 2);
        let d = 0.5;
        for method in [Method::Pade, Method::Taylor] {
            let r = discretize(&f, &g, &qc, d, method).unwrap();
            let want = DMatrix::from_row_slice(2, 2, &[d + d * d * d / 3.0, d * d / 2.0, d * d / 2.0, d]);
            assert!((&r.qd - &want).amax() < 1e-15, "{method:?}: {}", (&r.qd - &want).amax());
            assert_eq!(r.phi[(0, 1)], 0.5);
        }
    }
}
