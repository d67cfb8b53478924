//! The backward pass: the fixed-interval Rauch–Tung–Striebel smoother over every node, with
//! checkpoint recomputation. Between two checkpoints of the forward run no fix was applied,
//! so the filtered estimates there are predictions from the earlier checkpoint: they are
//! recomputed (same Φ, same Qd, same arithmetic, so bit-identical to the forward pass) into a
//! buffer of at most `max_checkpoint_nodes` covariances, and the RTS steps
//! x_k|K = x_k|k + C(x_k+1|K − x_k+1|k), P_k|K = P_k|k + C(P_k+1|K − P_k+1|k)Cᵀ run back
//! through them (`kf::filter::RtsWorkspace`, C from a Cholesky solve).
//!
//! Per epoch only what the outputs need is kept ([`EpochEstimate`]); the epochs between two
//! nodes (the forward pass propagates every `stride`-th epoch) get the estimates interpolated
//! linearly in time between them: the smoothed position,
//! velocity and ψ errors, the packed 6×6 covariance of (δlat, δlon, δh, ψ_E, ψ_N, ψ_A), the
//! velocity variances and the filtered 1σ for the sawtooth plot. On the way the pass checks
//! that no smoothed variance exceeds its filtered one and measures the forward–smoother
//! separation |x_f − x_s| against √(P_f − P_s) (the covariance of that difference).
//! Must not: hold more than one checkpoint interval of covariances.

use nalgebra::DMatrix;

use crate::ins::state::*;
use crate::kf::filter::{Estimate, RtsWorkspace};

use super::forward::{first_epoch, predict, transition, ForwardRun, Node, StepBuffers};
use super::ingest::InsEpoch;
use super::model::System;
use super::SmoothError;

/// The states of the packed covariance, in order.
pub const COV6: [usize; 6] = [LAT, LON, HEIGHT, PSI_E, PSI_N, PSI_A];

/// Index into a packed (upper, column-major) 6×6 covariance.
pub fn packed(i: usize, j: usize) -> usize {
    let (i, j) = if i <= j { (i, j) } else { (j, i) };
    j * (j + 1) / 2 + i
}

/// What the smoother keeps per INS epoch.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EpochEstimate {
    /// Smoothed errors: δlat rad, δlon rad, δh m.
    pub dpos: [f64; 3],
    /// Smoothed velocity errors, ENU, m/s.
    pub dvel_enu_mps: [f64; 3],
    /// Smoothed ψ (E, N, Up), rad.
    pub psi_rad: [f64; 3],
    /// Packed covariance of [`COV6`].
    pub cov6: [f64; 21],
    /// Velocity error variances, ENU, (m/s)².
    pub vel_var: [f64; 3],
    /// Filtered 1σ: δlat rad, δlon rad, δh m, ψ_E, ψ_N, ψ_A rad.
    pub filtered_sigma: [f32; 6],
}

/// Checks and statistics of the backward pass.
#[derive(Debug, Clone, Default)]
pub struct BackwardStats {
    /// Nodes where some smoothed variance exceeded the filtered one (relative tolerance 1e-6).
    pub consistency_violations: usize,
    pub worst_variance_ratio: f64,
    /// Nodes where |x_f − x_s| > 3√(P_f − P_s) on a position or attitude state, and the
    /// largest normalized separation.
    pub separation_exceed: usize,
    pub max_separation_sigma: f64,
    pub nodes: usize,
    /// The smoothed state and 1σ of every state at the first node (the sensor errors and the
    /// start's errors, for `--ins raw`).
    pub first_node: Option<(Vec<f64>, Vec<f64>)>,
}

/// What the outputs need of a smoothed estimate; `mount_var_rad2` (the IMU's mounting
/// misalignment, `System::mount_var_rad2`) is added to the attitude variances, isotropic, so
/// it holds in any frame.
fn keep(est: &Estimate<f64>, filtered: &Estimate<f64>, mount_var_rad2: f64) -> EpochEstimate {
    let x = &est.x;
    let mut cov6 = [0.0; 21];
    for (a, &i) in COV6.iter().enumerate() {
        for (b, &j) in COV6.iter().enumerate().skip(a) {
            cov6[packed(a, b)] = est.p[(i, j)];
        }
    }
    for a in 3..6 {
        cov6[packed(a, a)] += mount_var_rad2;
    }
    EpochEstimate {
        dpos: [x[LAT], x[LON], x[HEIGHT]],
        dvel_enu_mps: [x[VE], x[VN], x[VU]],
        psi_rad: [x[PSI_E], x[PSI_N], x[PSI_A]],
        cov6,
        vel_var: [est.p[(VE, VE)], est.p[(VN, VN)], est.p[(VU, VU)]],
        filtered_sigma: COV6.map(|i| filtered.p[(i, i)].max(0.0).sqrt() as f32),
    }
}

fn lerp_estimate(a: &EpochEstimate, b: &EpochEstimate, u: f64) -> EpochEstimate {
    let l = |x: f64, y: f64| x + (y - x) * u;
    EpochEstimate {
        dpos: [0, 1, 2].map(|i| l(a.dpos[i], b.dpos[i])),
        dvel_enu_mps: [0, 1, 2].map(|i| l(a.dvel_enu_mps[i], b.dvel_enu_mps[i])),
        psi_rad: [0, 1, 2].map(|i| l(a.psi_rad[i], b.psi_rad[i])),
        cov6: std::array::from_fn(|i| l(a.cov6[i], b.cov6[i])),
        vel_var: [0, 1, 2].map(|i| l(a.vel_var[i], b.vel_var[i])),
        filtered_sigma: std::array::from_fn(|i| l(a.filtered_sigma[i] as f64, b.filtered_sigma[i] as f64) as f32),
    }
}

/// Writes node `i`'s estimate `at_i` into `out` for every epoch from its stamp up to the next
/// node's (`next`: that node's index and estimate), interpolating towards the next.
fn fill(
    out: &mut [EpochEstimate],
    epochs: &[InsEpoch],
    nodes: &[Node],
    i: usize,
    at_i: &EpochEstimate,
    next: Option<(usize, &EpochEstimate)>,
) {
    let from = first_epoch(&nodes[i]);
    let Some((j, at_j)) = next else {
        out[from..].fill(*at_i);
        return;
    };
    let (t0, span) = (nodes[i].t, nodes[j].t.seconds_since(nodes[i].t));
    for (e, slot) in epochs[from..first_epoch(&nodes[j])].iter().zip(&mut out[from..]) {
        let u = if span > 0.0 { e.t.seconds_since(t0) / span } else { 0.0 };
        *slot = if u == 0.0 { *at_i } else { lerp_estimate(at_i, at_j, u) };
    }
}

fn check(stats: &mut BackwardStats, filtered: &Estimate<f64>, smoothed: &Estimate<f64>) {
    stats.nodes += 1;
    let mut violated = false;
    let mut exceed = false;
    for i in 0..filtered.p.nrows() {
        let (pf, ps) = (filtered.p[(i, i)], smoothed.p[(i, i)]);
        if ps > pf * (1.0 + 1e-6) + 1e-300 {
            violated = true;
            stats.worst_variance_ratio = stats.worst_variance_ratio.max(ps / pf);
        }
    }
    for i in COV6 {
        let var = filtered.p[(i, i)] - smoothed.p[(i, i)];
        let d = (filtered.x[i] - smoothed.x[i]).abs();
        if var > 0.0 {
            let s = d / var.sqrt();
            stats.max_separation_sigma = stats.max_separation_sigma.max(s);
            exceed |= s > 3.0;
        }
    }
    stats.consistency_violations += violated as usize;
    stats.separation_exceed += exceed as usize;
}

/// Runs the smoother; returns one estimate per INS epoch.
pub fn run(
    system: &System,
    epochs: &[InsEpoch],
    fwd: &ForwardRun,
) -> Result<(Vec<EpochEstimate>, BackwardStats), SmoothError> {
    let nodes = &fwd.nodes;
    let mut out = vec![EpochEstimate::default(); epochs.len()];
    let mut stats = BackwardStats { worst_variance_ratio: 1.0, ..Default::default() };
    let cps = &fwd.checkpoints;
    let Some(last) = cps.last() else { return Ok((out, stats)) };
    let mut smoothed = last.est.clone();
    let mut later = keep(&smoothed, &last.est, system.mount_var_rad2);
    fill(&mut out, epochs, nodes, last.node, &later, None);
    let mut buf = StepBuffers::new(system.layout.n);
    let mut ws = RtsWorkspace::new(&DMatrix::<f64>::identity(system.layout.n, system.layout.n));
    // Recomputed chain of one interval: (Φ from node i, filtered at i, predicted at i+1).
    let mut phis: Vec<DMatrix<f64>> = Vec::new();
    let mut chain: Vec<Estimate<f64>> = Vec::new();
    for j in (0..cps.len() - 1).rev() {
        let (a, b) = (cps[j].node, cps[j + 1].node);
        chain.clear();
        chain.push(cps[j].est.clone());
        for i in a..b {
            transition(system, epochs, nodes, &fwd.inflations, i, &mut buf)?;
            let pred = predict(&mut buf, &chain[chain.len() - 1]);
            if phis.len() <= i - a {
                phis.push(buf.sys.phi.clone());
            } else {
                phis[i - a].copy_from(&buf.sys.phi);
            }
            chain.push(pred);
        }
        // chain[i − a] is filtered at node i for a ≤ i < b; chain[b − a] is predicted at b.
        for i in (a..b).rev() {
            let k = i - a;
            ws.set_phi(&phis[k]);
            let err = |source| SmoothError::Filter { time_s: nodes[i].t.as_secs_f64(), node: i, error: source };
            let s = ws.step(i, &chain[k], &chain[k + 1], &smoothed).map_err(err)?;
            check(&mut stats, &chain[k], &s);
            let here = keep(&s, &chain[k], system.mount_var_rad2);
            fill(&mut out, epochs, nodes, i, &here, Some((i + 1, &later)));
            later = here;
            smoothed = s;
        }
    }
    let sigma = (0..smoothed.p.nrows()).map(|i| smoothed.p[(i, i)].max(0.0).sqrt()).collect();
    stats.first_node = Some((smoothed.x.as_slice().to_vec(), sigma));
    Ok((out, stats))
}
