//! The matrix exponential `e^A` three ways, as the briefing's validation demands.
//!
//! * [`Method::Pade`]: scaling and squaring with a diagonal Padé approximant. Ward's (1977)
//!   trace shift first (`e^A = e^μ · e^(A − μI)`, μ = tr A / n, exact in exact arithmetic and
//!   shrinking the norm), then Higham's (2005) choice of degree m ∈ {3, 5, 7, 9, 13} and of the
//!   scaling power s from the 1-norm and his θ_m bounds, which keep the backward error below
//!   the unit roundoff. Balancing is not applied.
//! * [`Method::Taylor`]: the truncated Taylor series, the briefing's corrected method: the
//!   argument is scaled by 2^-s until ν = min(‖A‖₁, ‖A‖∞) ≤ ½ (both are consistent norms that
//!   bound every power of A; taking the smaller is the briefing's "tighter bound from the
//!   column-sum and row-sum norms"), the term count N is the first for which the remainder
//!   bound ν^(N+1)/(N+1)! · 1/(1 − ν/(N+2)) falls below the unit roundoff, and N is capped at
//!   [`TAYLOR_MAX_TERMS`] so it can never run away.
//! * [`Method::ClosedForm`]: only for idempotent A/Δ (F² = F): e^(FΔ) = I + F(e^Δ − 1).
//!
//! Must not: invert a matrix (the Padé quotient is an LU solve), or silently fall back from one
//! method to another.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use super::linalg::{lu_solve, mul, norm1, norm_inf};
use super::scalar::Scalar;
use super::KfError;

/// How to compute a transition matrix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Scaling and squaring Padé (Ward's trace shift, Higham 2005 degree choice).
    Pade,
    /// Bounded Taylor series with scaling and squaring.
    Taylor,
    /// Closed form for idempotent F (F² = F).
    ClosedForm,
}

impl crate::choice::Choice for Method {
    const ALL: &'static [(Self, &'static str)] =
        &[(Method::Pade, "pade"), (Method::Taylor, "taylor"), (Method::ClosedForm, "closed-form")];
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Pade => "pade",
            Method::Taylor => "taylor",
            Method::ClosedForm => "closed-form",
        }
    }
}

/// Hard limit on the Taylor series' term count.
pub const TAYLOR_MAX_TERMS: usize = 30;

/// What a Padé exponential did, for reports.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ExpmInfo {
    /// Padé degree m, or Taylor term count N.
    pub terms: usize,
    /// Number of squarings s.
    pub squarings: u32,
}

/// Higham (2005), Table 10.2: θ_m for m = 3, 5, 7, 9, 13 (double precision).
// The digits as the table prints them, so the constant can be checked against the source.
#[allow(clippy::excessive_precision)]
const THETA: [(usize, f64); 5] = [
    (3, 1.495585217958292e-2),
    (5, 2.539398330063230e-1),
    (7, 9.504178996162932e-1),
    (9, 2.097847961257068e0),
    (13, 5.371920351148152e0),
];

/// Padé coefficients b_0..b_m for the degrees of [`THETA`] (Higham 2005, eq. 10.33 and after).
fn pade_coefficients(m: usize) -> &'static [f64] {
    match m {
        3 => &[120.0, 60.0, 12.0, 1.0],
        5 => &[30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0],
        7 => &[17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0],
        9 => &[
            17643225600.0,
            8821612800.0,
            2075673600.0,
            302702400.0,
            30270240.0,
            2162160.0,
            110880.0,
            3960.0,
            90.0,
            1.0,
        ],
        13 => &[
            64764752532480000.0,
            32382376266240000.0,
            7771770303897600.0,
            1187353796428800.0,
            129060195264000.0,
            10559470521600.0,
            670442572800.0,
            33522128640.0,
            1323241920.0,
            40840800.0,
            960960.0,
            16380.0,
            182.0,
            1.0,
        ],
        _ => unreachable!("no Padé table for degree {m}"),
    }
}

/// `e^A` by the chosen method. `ClosedForm` is refused here: it needs F and Δ apart
/// (see [`expm_idempotent`]).
pub fn expm<T: Scalar>(a: &DMatrix<T>, method: Method) -> Result<(DMatrix<T>, ExpmInfo), KfError> {
    check_square_finite(a)?;
    match method {
        Method::Pade => expm_pade(a),
        Method::Taylor => expm_taylor(a),
        Method::ClosedForm => {
            Err(KfError::Method("the closed form needs F and Δ separately; use expm_idempotent".into()))
        }
    }
}

fn check_square_finite<T: Scalar>(a: &DMatrix<T>) -> Result<(), KfError> {
    if !a.is_square() {
        return Err(KfError::Method(format!("matrix exponential of a {}×{} matrix", a.nrows(), a.ncols())));
    }
    if let Some((i, _)) = a.iter().enumerate().find(|(_, v)| !v.is_finite_value()) {
        let n = a.nrows();
        return Err(KfError::Method(format!("matrix exponential: entry [{}][{}] is not finite", i % n, i / n)));
    }
    Ok(())
}

/// Scaling and squaring Padé.
pub fn expm_pade<T: Scalar>(a: &DMatrix<T>) -> Result<(DMatrix<T>, ExpmInfo), KfError> {
    let n = a.nrows();
    if n == 0 {
        return Ok((a.clone(), ExpmInfo { terms: 0, squarings: 0 }));
    }
    // Ward's trace shift.
    let mut mu = T::zero();
    for i in 0..n {
        mu += a[(i, i)];
    }
    let mu = mu.unscale(n as f64);
    let mut shifted = a.clone();
    for i in 0..n {
        shifted[(i, i)] -= mu;
    }
    // Higham's shift is only worth it when it lowers the norm.
    let (work, factor) = if norm1(&shifted) < norm1(a) { (shifted, mu.exp_exact()) } else { (a.clone(), T::one()) };

    let norm = norm1(&work);
    let (m, s) = match THETA.iter().find(|(_, theta)| norm <= *theta) {
        Some(&(m, _)) => (m, 0u32),
        None => {
            let theta13 = THETA[4].1;
            let s = (norm / theta13).log2().ceil().max(0.0) as u32;
            (13, s)
        }
    };
    let scaled = if s > 0 { work.map(|v| v.scale(0.5f64.powi(s as i32))) } else { work };
    let b = pade_coefficients(m);

    // U = A·Σ b_odd A^(2k), V = Σ b_even A^(2k); r_m = (V − U)⁻¹(V + U).
    let ident = DMatrix::<T>::identity(n, n);
    let a2 = mul(&scaled, &scaled);
    let mut powers = vec![ident.clone(), a2.clone()];
    let half = m / 2;
    for k in 2..=half {
        let next = mul(&powers[k - 1], &a2);
        powers.push(next);
    }
    let mut u_inner = DMatrix::<T>::zeros(n, n);
    let mut v = DMatrix::<T>::zeros(n, n);
    for k in 0..=half {
        u_inner += powers[k].map(|x| x.scale(b[2 * k + 1]));
        v += powers[k].map(|x| x.scale(b[2 * k]));
    }
    let u = mul(&scaled, &u_inner);
    let q = &v - &u;
    let p = &v + &u;
    let mut r = lu_solve(&q, &p)
        .map_err(|e| KfError::Method(format!("Padé denominator singular at column {} (norm {norm:.3e})", e.column)))?;
    for _ in 0..s {
        r = mul(&r, &r);
    }
    if factor != T::one() {
        r = r.map(|x| x * factor);
    }
    Ok((r, ExpmInfo { terms: m, squarings: s }))
}

/// Bounded Taylor series with scaling and squaring.
pub fn expm_taylor<T: Scalar>(a: &DMatrix<T>) -> Result<(DMatrix<T>, ExpmInfo), KfError> {
    let n = a.nrows();
    let nu0 = norm1(a).min(norm_inf(a));
    let s = if nu0 > 0.5 { (nu0 / 0.5).log2().ceil() as u32 } else { 0 };
    let scaled = if s > 0 { a.map(|v| v.scale(0.5f64.powi(s as i32))) } else { a.clone() };
    let nu = nu0 * 0.5f64.powi(s as i32);

    // Term count from the remainder bound, capped.
    let mut terms = 0usize;
    let mut term_bound = 1.0f64; // ν^k / k!
    loop {
        let k = terms + 1;
        term_bound *= nu / k as f64;
        let remainder = term_bound / (1.0 - nu / (k + 1) as f64);
        terms = k;
        if remainder <= f64::EPSILON / 2.0 || nu == 0.0 {
            break;
        }
        if terms >= TAYLOR_MAX_TERMS {
            return Err(KfError::Method(format!(
                "Taylor series did not converge in {TAYLOR_MAX_TERMS} terms (scaled norm {nu:.3e})"
            )));
        }
    }
    // Horner: e^A ≈ I + A(I + A/2(I + A/3(… (I + A/N)))).
    let ident = DMatrix::<T>::identity(n, n);
    let mut acc = ident.clone();
    for k in (1..=terms).rev() {
        acc = &ident + mul(&scaled, &acc).map(|v| v.unscale(k as f64));
    }
    for _ in 0..s {
        acc = mul(&acc, &acc);
    }
    Ok((acc, ExpmInfo { terms, squarings: s }))
}

/// Relative idempotency defect ‖F² − F‖₁ / max(‖F‖₁, 1).
pub fn idempotency_defect<T: Scalar>(f: &DMatrix<T>) -> f64 {
    let f2 = mul(f, f);
    norm1(&(f2 - f)) / norm1(f).max(1.0)
}

/// Tolerance under which F counts as idempotent.
pub const IDEMPOTENT_TOL: f64 = 1e-12;

/// e^(FΔ) = I + F(e^Δ − 1) for idempotent F; an error otherwise.
pub fn expm_idempotent<T: Scalar>(f: &DMatrix<T>, dt: f64) -> Result<DMatrix<T>, KfError> {
    let defect = idempotency_defect(f);
    if defect > IDEMPOTENT_TOL {
        return Err(KfError::Method(format!(
            "closed form needs an idempotent F (F² = F); ‖F² − F‖₁/‖F‖₁ = {defect:.3e}"
        )));
    }
    let n = f.nrows();
    let c = dt.exp_m1();
    Ok(DMatrix::<T>::identity(n, n) + f.map(|v| v.scale(c)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pade_and_taylor_agree_on_rotation() {
        // e^[[0, t], [-t, 0]] = [[cos t, sin t], [-sin t, cos t]]
        let t: f64 = 2.7;
        let a = DMatrix::from_row_slice(2, 2, &[0.0, t, -t, 0.0]);
        let want = DMatrix::from_row_slice(2, 2, &[t.cos(), t.sin(), -t.sin(), t.cos()]);
        let (p, _) = expm_pade(&a).unwrap();
        let (q, _) = expm_taylor(&a).unwrap();
        assert!((&p - &want).amax() < 1e-14, "pade {}", (&p - &want).amax());
        assert!((&q - &want).amax() < 1e-14, "taylor {}", (&q - &want).amax());
    }

    #[test]
    fn large_norm_uses_squarings() {
        // Trace zero, so Ward's shift cannot help: e^A = [[e^-40, 30·sinh(40)/40], [0, e^40]].
        let a = DMatrix::from_row_slice(2, 2, &[-40.0, 30.0, 0.0, 40.0]);
        let (p, info) = expm_pade(&a).unwrap();
        assert!(info.squarings > 0);
        let e40 = 40.0f64.exp();
        assert!((p[(1, 1)] / e40 - 1.0).abs() < 1e-12, "{}", p[(1, 1)] / e40 - 1.0);
        assert!((p[(0, 1)] / (30.0 * 40.0f64.sinh() / 40.0) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn closed_form_refuses_non_idempotent() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        assert!(expm_idempotent(&a, 0.5).is_err());
    }
}
