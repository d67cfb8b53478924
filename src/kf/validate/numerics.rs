//! Rows of the coverage matrix about deterministic numerics: transition matrices, Qd, steady
//! state, definiteness; and the extensions on the three methods and on augmentation.
//! Every expectation is an independent closed form written out here.
//! Must not: compute an expectation with the routine under test.

use nalgebra::DMatrix;
use serde_json::json;

use super::{case_model, cell, rel_diff, Row};
use crate::kf::definite::{definiteness, svd_only_verdict};
use crate::kf::discretize::discretize;
use crate::kf::expm::Method;
use crate::kf::lyapunov::{steady_state_continuous, steady_state_discrete};
use crate::kf::model::{Dynamics, System};
use crate::kf::rank::{adjoin, controllability, observability};
use crate::kf::simulate::{ensemble, NoiseFactors};
use crate::kf::KfError;

/// Tolerance for transition matrices and Qd against closed forms (relative).
pub const TOL_CLOSED_FORM: f64 = 1e-13;
/// Tolerance for the Lyapunov solutions (relative).
pub const TOL_LYAPUNOV: f64 = 1e-12;

pub(crate) fn real(k: usize) -> System<f64> {
    case_model(k).system::<f64>().expect("cases 1-3 are real")
}

fn f_of(s: &System<f64>) -> DMatrix<f64> {
    match &s.dynamics {
        Dynamics::Continuous(f) => f.clone(),
        Dynamics::Discrete(p) => p.clone(),
    }
}

/// Case 1: F = S/3 with S the sign pattern; Φ = I + F(e^Δ − 1).
pub(crate) fn case1_phi_closed(dt: f64) -> DMatrix<f64> {
    let s = DMatrix::from_row_slice(3, 3, &[1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0]);
    let c = (dt.exp() - 1.0) / 3.0;
    DMatrix::identity(3, 3) + s * c
}

/// Case 1, Qc = I: Qd = Δ·I + (2c₁ + c₂)·F, c₁ = e^Δ − 1 − Δ, c₂ = (e^2Δ − 1)/2 − 2(e^Δ − 1) + Δ.
pub(crate) fn case1_qd_closed(dt: f64) -> DMatrix<f64> {
    let s = DMatrix::from_row_slice(3, 3, &[1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0]);
    let c1 = dt.exp() - 1.0 - dt;
    let c2 = ((2.0 * dt).exp() - 1.0) / 2.0 - 2.0 * (dt.exp() - 1.0) + dt;
    DMatrix::identity(3, 3) * dt + s * ((2.0 * c1 + c2) / 3.0)
}

/// Case 2: F has eigenvalues −2, −3, so e^(Ft) = e^(−2t)(F + 3I) − e^(−3t)(F + 2I).
pub(crate) fn case2_phi_closed(dt: f64) -> DMatrix<f64> {
    let (a, b) = case2_ab();
    a * (-2.0 * dt).exp() - b * (-3.0 * dt).exp()
}

fn case2_ab() -> (DMatrix<f64>, DMatrix<f64>) {
    let f = DMatrix::from_row_slice(2, 2, &[-5.0, -1.0, 6.0, 0.0]);
    (&f + DMatrix::identity(2, 2) * 3.0, &f + DMatrix::identity(2, 2) * 2.0)
}

/// Case 2, Qc = I: Qd = ∫₀^Δ e^(Fτ)e^(Fᵀτ)dτ
///  = (1 − e^−4Δ)/4·AAᵀ − (1 − e^−5Δ)/5·(ABᵀ + BAᵀ) + (1 − e^−6Δ)/6·BBᵀ.
pub(crate) fn case2_qd_closed(dt: f64) -> DMatrix<f64> {
    let (a, b) = case2_ab();
    let i = |k: f64| (1.0 - (-k * dt).exp()) / k;
    &a * a.transpose() * i(4.0) - (&a * b.transpose() + &b * a.transpose()) * i(5.0) + &b * b.transpose() * i(6.0)
}

/// Case 2's steady-state covariance in closed form: [[7/60, −1/12], [−1/12, 67/60]].
pub(crate) fn case2_p_inf() -> DMatrix<f64> {
    DMatrix::from_row_slice(2, 2, &[7.0 / 60.0, -1.0 / 12.0, -1.0 / 12.0, 67.0 / 60.0])
}

fn transition_row(function: &'static str, method: Method) -> Row {
    let check = |k: usize, closed: DMatrix<f64>| {
        cell(
            k,
            (|| {
                let s = real(k);
                let phi = s.phi(method)?;
                let err = rel_diff(&phi, &closed);
                Ok((
                    err <= TOL_CLOSED_FORM,
                    format!(
                        "Φ by {} vs closed form: max relative difference {err:.2e} (tolerance {TOL_CLOSED_FORM:.0e})",
                        method.name()
                    ),
                    json!({"relative_difference": err, "phi": phi.row_iter().map(|r| r.iter().copied().collect::<Vec<_>>()).collect::<Vec<_>>()}),
                ))
            })(),
        )
    };
    Row { function, cells: vec![check(1, case1_phi_closed(0.405)), check(2, case2_phi_closed(0.5))] }
}

pub fn transition_pade() -> Row {
    transition_row("Transition Matrix Computation: Pade (Ward's Algorithm)", Method::Pade)
}

/// The briefing's second transition-matrix algorithm; dovetail's second method is the bounded
/// Taylor series with scaling and squaring (the briefing's own corrected series).
pub fn transition_second_method() -> Row {
    let mut r = transition_row("Transition Matrix Computation: Pade (Kleinman's Algorithm)", Method::Taylor);
    for c in &mut r.cells {
        c.detail.push_str(" — dovetail's second algorithm is the bounded Taylor series");
    }
    r
}

pub fn process_noise() -> Row {
    let check = |k: usize, closed: DMatrix<f64>| {
        cell(
            k,
            (|| {
                let s = real(k);
                let (_, qd) = s.discretized(Method::Pade)?;
                let err = rel_diff(&qd, &closed);
                Ok((
                    err <= TOL_CLOSED_FORM,
                    format!("Qd by Van Loan (Padé) vs closed-form integral: max relative difference {err:.2e}"),
                    json!({"relative_difference": err}),
                ))
            })(),
        )
    };
    Row {
        function: "Q_d Computation: Discrete-Time Equivalent of Continuous-Time White Noise",
        cells: vec![check(1, case1_qd_closed(0.405)), check(2, case2_qd_closed(0.5))],
    }
}

pub fn steady_mean() -> Row {
    let c = cell(
        2,
        (|| {
            let s = real(2);
            let f = f_of(&s);
            let ss = steady_state_continuous(&f, &s.g, s.qc.as_ref().ok_or_else(|| KfError::Missing("Qc".into()))?)?;
            // Independent evidence: the ensemble mean late in 400 sample functions started at x0 = 0.
            let d = s.discrete(Method::Pade)?;
            let factors = NoiseFactors::new(&d, s.p0()?)?;
            let runs = ensemble(&d, &s.x0, &factors, 200, 400, 2024);
            let p_inf = case2_p_inf();
            let mut worst_z = 0.0f64;
            for i in 0..2 {
                let mean = runs.iter().map(|r| r.x[200][i]).sum::<f64>() / runs.len() as f64;
                worst_z = worst_z.max(mean.abs() / (p_inf[(i, i)] / runs.len() as f64).sqrt());
            }
            let exact = ss.mean.iter().all(|&m| m == 0.0);
            Ok((
                exact && worst_z < 4.0,
                format!(
                    "steady-state mean {:?}; ensemble mean at step 200 within {worst_z:.2} standard errors of 0",
                    ss.mean.as_slice()
                ),
                json!({"mean": ss.mean.as_slice(), "ensemble_mean_z": worst_z}),
            ))
        })(),
    );
    Row { function: "Steady-State Computation of Initial Condition Mean", cells: vec![c] }
}

pub fn steady_covariance() -> Row {
    let c =
        cell(
            2,
            (|| {
                let s = real(2);
                let f = f_of(&s);
                let qc = s.qc.clone().ok_or_else(|| KfError::Missing("Qc".into()))?;
                let cont = steady_state_continuous(&f, &s.g, &qc)?.p;
                let (phi, qd) = s.discretized(Method::Pade)?;
                let disc = steady_state_discrete(&phi, &qd)?.p;
                let want = case2_p_inf();
                let (ec, ed) = (rel_diff(&cont, &want), rel_diff(&disc, &want));
                Ok((
            ec <= TOL_LYAPUNOV && ed <= TOL_LYAPUNOV,
            format!("P∞ vs [[7/60, −1/12], [−1/12, 67/60]]: continuous Lyapunov {ec:.2e}, discrete Lyapunov {ed:.2e}"),
            json!({"continuous_relative_difference": ec, "discrete_relative_difference": ed,
                   "P_continuous": [[cont[(0,0)], cont[(0,1)]], [cont[(1,0)], cont[(1,1)]]]}),
        ))
            })(),
        );
    Row {
        function: "Steady-State Computation of Initial Condition Covariance (Lyapunov Equation Solution)",
        cells: vec![c],
    }
}

pub fn definiteness_nondiagonal() -> Row {
    let c = cell(
        1,
        (|| {
            let s = real(1);
            let p0 = s.p0()?.clone();
            let d = definiteness(&p0);
            let trap = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
            let (svd_says, sv) = svd_only_verdict(&trap);
            let t = definiteness(&trap);
            Ok((
            d.positive_definite && d.method == "eigen" && svd_says && !t.positive_definite,
            format!(
                "P0 of case 1 positive definite (λmin {:.4}); [[1,2],[2,1]] has singular values {:.1}, {:.1} yet λmin {:.1}: judged indefinite",
                d.min_eigenvalue, sv[0], sv[1], t.min_eigenvalue
            ),
            json!({"P0": d, "counterexample": t, "counterexample_singular_values": sv}),
        ))
        })(),
    );
    Row { function: "Verification of SVD-based Positive Definiteness Test for Nondiagonal Matrices", cells: vec![c] }
}

pub fn definiteness_diagonal() -> Row {
    let cells = (1..=4)
        .map(|k| {
            cell(k, (|| {
                let m = case_model(k).system::<crate::kf::scalar::C64>()?;
                let named = [("Qc", m.qc.clone()), ("Qd", m.qd.clone()), ("R", m.r.clone()), ("P0", m.p0.clone())];
                let mut checked = Vec::new();
                let mut ok = true;
                for (name, mat) in named {
                    let Some(mat) = mat else { continue };
                    let d = definiteness(&mat);
                    if d.method != "diagonal" {
                        continue;
                    }
                    // The full Hermitian eigenvalue path must agree with the abbreviated one.
                    let full = mat.symmetric_eigenvalues().iter().copied().fold(f64::INFINITY, f64::min);
                    ok &= d.positive_definite && full > 0.0;
                    checked.push(json!({"matrix": name, "positive_definite": d.positive_definite, "min_diagonal": d.min_eigenvalue, "min_eigenvalue_full": full}));
                }
                ok &= !checked.is_empty();
                Ok((ok, format!("{} diagonal covariance(s) judged by the abbreviated test, all positive definite, agreeing with the full test", checked.len()), json!(checked)))
            })())
        })
        .collect();
    Row { function: "Verification of Abbreviated Positive Definiteness Test for Diagonal Matrices", cells }
}

pub fn three_methods_agree() -> Row {
    let c = cell(
        1,
        (|| {
            let s = real(1);
            let f = f_of(&s);
            let qc = s.qc.clone().ok_or_else(|| KfError::Missing("Qc".into()))?;
            let p = discretize(&f, &s.g, &qc, s.dt_s, Method::Pade)?;
            let t = discretize(&f, &s.g, &qc, s.dt_s, Method::Taylor)?;
            let c = discretize(&f, &s.g, &qc, s.dt_s, Method::ClosedForm)?;
            let worst =
                [rel_diff(&p.phi, &c.phi), rel_diff(&t.phi, &c.phi), rel_diff(&p.qd, &c.qd), rel_diff(&t.qd, &c.qd)]
                    .into_iter()
                    .fold(0.0, f64::max);
            Ok((
                worst <= TOL_CLOSED_FORM,
                format!("Padé, Taylor and closed form (Φ and Qd) agree to {worst:.2e} relative"),
                json!({"worst_relative_difference": worst}),
            ))
        })(),
    );
    Row { function: "Closed form for idempotent F agrees with Padé and Taylor (Φ and Qd)", cells: vec![c] }
}

pub fn augmentation() -> Row {
    // The briefing's 3-state example: position, velocity, acceleration; G₁ drives the jerk,
    // H₁ measures position. Adjoined per the briefing: F₂ = diag(F₁, F₁), G₂, H₂ off-diagonal.
    let f1 = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
    let g1 = DMatrix::from_row_slice(3, 1, &[0.0, 0.0, 1.0]);
    let h1 = DMatrix::from_row_slice(1, 3, &[1.0, 0.0, 0.0]);
    let (f2, g2, h2) = adjoin(&f1, &g1, &h1);
    let (c1, o1) = (controllability(&f1, &g1).rank, observability(&f1, &h1).rank);
    let (c2, o2) = (controllability(&f2, &g2).rank, observability(&f2, &h2).rank);
    let c = super::Cell {
        case: 0,
        pass: (c1, o1, c2, o2) == (3, 3, 6, 6),
        detail: format!(
            "3-state block: controllability {c1}, observability {o1}; adjoined: {c2} and {o2} (want 3 + 3 = 6)"
        ),
        numbers: json!({"block": [c1, o1], "adjoined": [c2, o2]}),
    };
    Row { function: "Adjoined controllable/observable blocks stay so (briefing's augmentation)", cells: vec![c] }
}
