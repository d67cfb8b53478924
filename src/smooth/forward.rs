//! The forward pass: the error-state Kalman filter over the node sequence — every `stride`-th
//! INS epoch (the propagation interval, 0.2 s by default: the error state moves on time scales
//! of seconds to hours, so propagating it at 50 Hz buys nothing; the epochs between nodes are
//! interpolated by the backward pass), the last epoch, and a node at each GNSS fix stamp (a fix
//! is applied at its own stamp: propagate to it, update, continue). Each step takes F at its
//! middle (F at its start would lag a turn's rotating specific force by half a step). Each fix is gated by its normalized
//! innovation squared against the χ² quantile (3 dof); a rejected fix changes nothing and is
//! listed. The filter keeps only checkpoints — its estimate after each accepted fix and at
//! most every `max_checkpoint_nodes` nodes — which is all the backward pass needs.
//!
//! Must not: store a covariance per epoch (that is what makes a 4-hour tape fit), or snap a
//! fix to the nearest epoch.

use nalgebra::{DMatrix, DVector};

use crate::kf::filter::{predict_with, update_with, Estimate};
use crate::kf::model::Discrete;
use crate::time::UtcNs;

use super::aid::{self, RetroFix};
use super::ingest::{GnssFix, InsEpoch};
use super::model::{Measurement, NodePoint, System, N};
use super::{chi2_quantile, ProcessConfig, SmoothError};

/// No index.
pub const NONE: u32 = u32::MAX;

/// One node of the filter's time grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Node {
    pub t: UtcNs,
    /// The INS epoch at this node, or [`NONE`].
    pub epoch: u32,
    /// The GNSS fix at this node, or [`NONE`].
    pub fix: u32,
    /// For a fix between epochs: the epoch before it (the point is interpolated towards the next).
    pub before: u32,
}

/// Merges every `stride`-th epoch (and the last) and the fix stamps (in order; a node's `fix`
/// is the index into `fixes`) into the node sequence; fixes outside the INS span are dropped
/// (returned as the count).
pub fn build_nodes(epochs: &[InsEpoch], fixes: &[UtcNs], stride: usize) -> (Vec<Node>, usize) {
    let stride = stride.max(1);
    let mut nodes = Vec::with_capacity(epochs.len() / stride + fixes.len() + 1);
    let (first, last) = (epochs[0].t, epochs[epochs.len() - 1].t);
    let mut fi = 0;
    let mut outside = 0;
    for (k, e) in epochs.iter().enumerate() {
        while fi < fixes.len() && fixes[fi] <= e.t {
            let t = fixes[fi];
            if t < first {
                outside += 1;
            } else if t == e.t {
                nodes.push(Node { t: e.t, epoch: k as u32, fix: fi as u32, before: k as u32 });
            } else {
                nodes.push(Node { t, epoch: NONE, fix: fi as u32, before: k as u32 - 1 });
            }
            fi += 1;
        }
        if nodes.last().is_some_and(|n| n.epoch == k as u32) || (k % stride != 0 && k + 1 != epochs.len()) {
            continue;
        }
        nodes.push(Node { t: e.t, epoch: k as u32, fix: NONE, before: k as u32 });
    }
    outside += fixes.iter().skip(fi).filter(|t| **t > last).count();
    (nodes, outside)
}

/// The first epoch at or after a node's stamp.
pub fn first_epoch(n: &Node) -> usize {
    if n.epoch != NONE {
        n.epoch as usize
    } else {
        n.before as usize + 1
    }
}

/// The linearization point at stamp `t`, given `k`, the last epoch at or before it
/// (interpolated towards epoch `k + 1`).
fn point_from(epochs: &[InsEpoch], k: usize, t: UtcNs) -> NodePoint {
    if epochs[k].t == t || k + 1 == epochs.len() {
        return NodePoint::at_epoch(&epochs[k]);
    }
    let (a, b) = (&epochs[k], &epochs[k + 1]);
    NodePoint::between(a, b, t.seconds_since(a.t) / b.t.seconds_since(a.t))
}

/// The linearization point at stamp `t` inside the INS span (interpolated between epochs).
pub fn point_at(epochs: &[InsEpoch], t: UtcNs) -> NodePoint {
    point_from(epochs, epochs.partition_point(|e| e.t <= t).saturating_sub(1), t)
}

/// The update of `est` by the measurement `m` (of fix `fix`) at node `i`, time `t`: the
/// posterior where the NIS is finite and within `gate` (else `None`), and the innovation record
/// (z − Hx⁻ and √S_ii per row; rows beyond the measurement's 0).
fn gated_update(
    i: usize,
    t: UtcNs,
    est: &Estimate<f64>,
    m: &Measurement,
    gate: f64,
    fix: u32,
) -> Result<(Option<Estimate<f64>>, Innovation), SmoothError> {
    let err = |source| SmoothError::Filter { time_s: t.as_secs_f64(), node: i, source };
    let (post, nis) = update_with(i, est, &m.h, &m.r, &m.z).map_err(err)?;
    let nis = nis.map(|(v, _)| v).unwrap_or(0.0);
    let hx = crate::kf::linalg::mul_vec(&m.h, &est.x);
    let s = crate::kf::linalg::mul(&m.h, &crate::kf::linalg::mul_adj(&est.p, &m.h)) + &m.r;
    let rows = m.z.len();
    let accepted = nis.is_finite() && nis <= gate;
    let innovation = Innovation {
        fix,
        time_s: t.as_secs_f64(),
        innovation_m: [0, 1, 2].map(|k| if k < rows { m.z[k] - hx[k] } else { 0.0 }),
        sigma_m: [0, 1, 2].map(|k| if k < rows { s[(k, k)].max(0.0).sqrt() } else { 0.0 }),
        nis,
        accepted,
    };
    Ok((accepted.then_some(post), innovation))
}

/// The linearization point of a node.
pub fn node_point(epochs: &[InsEpoch], n: &Node) -> NodePoint {
    point_from(epochs, n.before as usize, n.t)
}

/// The filter's estimate at a checkpoint node (after its update, if any).
#[derive(Debug, Clone)]
pub struct Checkpoint {
    pub node: usize,
    pub est: Estimate<f64>,
}

/// One GNSS fix (or retroreflector sighting) as the filter saw it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Innovation {
    /// Index into the GNSS fixes (or the retroreflector fixes).
    pub fix: u32,
    pub time_s: f64,
    /// Innovation z − Hx⁻, north, east, up, m, and its predicted 1σ √S_ii (a sighting has no
    /// up row: 0 there).
    pub innovation_m: [f64; 3],
    pub sigma_m: [f64; 3],
    pub nis: f64,
    pub accepted: bool,
}

/// Everything the forward pass hands to the backward pass and the report.
#[derive(Debug, Clone)]
pub struct ForwardRun {
    pub nodes: Vec<Node>,
    pub checkpoints: Vec<Checkpoint>,
    pub innovations: Vec<Innovation>,
    /// The retroreflector sightings (`smooth::aid`), north and east rows.
    pub retro_innovations: Vec<Innovation>,
    /// χ²₂ gate of a sighting.
    pub retro_gate: f64,
    /// Sightings whose ray does not point down at the node (not applied).
    pub retro_unusable: usize,
    /// Per epoch: a fix was applied since the previous epoch (inclusive of this stamp).
    pub gnss_used: Vec<bool>,
    pub gate: f64,
    pub fixes_outside: usize,
}

/// Reusable buffers of one propagation step.
pub struct StepBuffers {
    pub sys: Discrete<f64>,
    pub scratch: DMatrix<f64>,
}

impl StepBuffers {
    pub fn new() -> Self {
        let z = || DMatrix::zeros(N, N);
        StepBuffers {
            sys: Discrete { dt_s: 0.0, phi: z(), qd: z(), h: DMatrix::zeros(0, N), r: DMatrix::zeros(0, 0) },
            scratch: z(),
        }
    }
}

impl Default for StepBuffers {
    fn default() -> Self {
        Self::new()
    }
}

/// Fills `buf.sys` with Φ, Qd from node `i` to node `i + 1` (F at the step's middle).
pub fn transition(
    system: &System,
    epochs: &[InsEpoch],
    nodes: &[Node],
    i: usize,
    buf: &mut StepBuffers,
) -> Result<(), SmoothError> {
    let dt = nodes[i + 1].t.seconds_since(nodes[i].t);
    let p = point_at(epochs, UtcNs(nodes[i].t.0 + (nodes[i + 1].t.0 - nodes[i].t.0) / 2));
    buf.sys.dt_s = dt;
    let StepBuffers { sys, scratch } = buf;
    system
        .transition_into(&p, dt, &mut sys.phi, &mut sys.qd, scratch)
        .map_err(|source| SmoothError::Model { time_s: nodes[i].t.as_secs_f64(), source })
}

/// Epochs per propagation step: `config.propagation_interval_s` over the mean INS interval.
pub fn stride(config: &ProcessConfig, epochs: &[InsEpoch]) -> usize {
    if epochs.len() < 2 {
        return 1;
    }
    let dt = epochs[epochs.len() - 1].t.seconds_since(epochs[0].t) / (epochs.len() - 1) as f64;
    ((config.propagation_interval_s / dt).round() as usize).max(1)
}

/// Runs the forward filter over the GNSS fixes and the retroreflector fixes.
pub fn run(
    config: &ProcessConfig,
    system: &System,
    epochs: &[InsEpoch],
    fixes: &[GnssFix],
    retro: &[RetroFix],
) -> Result<ForwardRun, SmoothError> {
    // One stamp list: the GNSS fixes, then the sightings, in stamp order (stable: a GNSS fix
    // before a sighting at the same stamp).
    let mut order: Vec<(UtcNs, u32)> = fixes.iter().enumerate().map(|(k, f)| (f.t, k as u32)).collect();
    order.extend(retro.iter().enumerate().map(|(k, f)| (f.t, (fixes.len() + k) as u32)));
    order.sort_by_key(|o| o.0);
    let stamps: Vec<UtcNs> = order.iter().map(|o| o.0).collect();
    let (mut nodes, fixes_outside) = build_nodes(epochs, &stamps, stride(config, epochs));
    for n in nodes.iter_mut().filter(|n| n.fix != NONE) {
        n.fix = order[n.fix as usize].1;
    }
    let gate = chi2_quantile(3, config.gate_probability);
    let retro_gate = chi2_quantile(2, config.gate_probability);
    let mut retro_innovations = Vec::with_capacity(retro.len());
    let mut retro_unusable = 0;
    let mut est = Estimate { x: DVector::zeros(N), p: system.p0(config, &NodePoint::at_epoch(&epochs[0])) };
    let mut checkpoints = Vec::with_capacity(fixes.len() + nodes.len() / config.max_checkpoint_nodes.max(1) + 2);
    let mut innovations = Vec::with_capacity(fixes.len());
    let mut gnss_used = vec![false; epochs.len()];
    let mut buf = StepBuffers::new();
    let mut last_cp = 0usize;
    for i in 0..nodes.len() {
        if i > 0 {
            transition(system, epochs, &nodes, i - 1, &mut buf)?;
            est = predict_with(&buf.sys, &est, &mut buf.scratch);
        }
        let node = nodes[i];
        let mut updated = false;
        if node.fix != NONE && node.fix as usize >= fixes.len() {
            let k = node.fix as usize - fixes.len();
            let point = node_point(epochs, &node);
            match aid::measurement(&point, &retro[k]) {
                None => retro_unusable += 1,
                Some(m) => {
                    let (post, innovation) = gated_update(i, node.t, &est, &m, retro_gate, k as u32)?;
                    retro_innovations.push(innovation);
                    if let Some(post) = post {
                        est = post;
                        updated = true;
                    }
                }
            }
        } else if node.fix != NONE {
            let fix = &fixes[node.fix as usize];
            let point = node_point(epochs, &node);
            let m = system.measurement(&point, fix);
            let (post, innovation) = gated_update(i, node.t, &est, &m, gate, node.fix)?;
            innovations.push(innovation);
            if let Some(post) = post {
                est = post;
                updated = true;
                gnss_used[first_epoch(&node)] = true;
            }
        }
        if i == 0 || updated || i - last_cp >= config.max_checkpoint_nodes || i + 1 == nodes.len() {
            checkpoints.push(Checkpoint { node: i, est: est.clone() });
            last_cp = i;
        }
    }
    Ok(ForwardRun {
        nodes,
        checkpoints,
        innovations,
        retro_innovations,
        retro_gate,
        retro_unusable,
        gnss_used,
        gate,
        fixes_outside,
    })
}
