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

use super::aid::RetroFix;
use super::ingest::{GnssFix, InsEpoch};
pub use super::measure::Innovation;
use super::measure::{self, Aiding, Kind, Sources, Stamped};
use super::model::{Measurement, NodePoint, System};
use super::{chi2_quantile, ProcessConfig, SmoothError};
use crate::ins::state::{ACC_U, HEIGHT, LAT, LON, PSI_A, VE, VN, VU};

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
    (kind, fix): (Kind, u32),
) -> Result<(Option<Estimate<f64>>, Innovation), SmoothError> {
    let err = |source| SmoothError::Filter { time_s: t.as_secs_f64(), node: i, error: source };
    let (post, nis) = update_with(i, est, &m.h, &m.r, &m.z).map_err(err)?;
    let nis = nis.map(|(v, _)| v).unwrap_or(0.0);
    let hx = crate::kf::linalg::mul_vec(&m.h, &est.x);
    let s = crate::kf::linalg::mul(&m.h, &crate::kf::linalg::mul_adj(&est.p, &m.h)) + &m.r;
    let rows = m.z.len();
    let accepted = nis.is_finite() && nis <= gate;
    let log_det_s = crate::kf::linalg::cholesky(&s, 0.0)
        .map(|l| (0..rows).map(|k| 2.0 * l[(k, k)].ln()).sum())
        .unwrap_or(f64::INFINITY);
    let innovation = Innovation {
        kind,
        fix,
        time_s: t.as_secs_f64(),
        innovation_m: [0, 1, 2].map(|k| if k < rows { m.z[k] - hx[k] } else { 0.0 }),
        sigma_m: [0, 1, 2].map(|k| if k < rows { s[(k, k)].max(0.0).sqrt() } else { 0.0 }),
        nis,
        log_det_s,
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
    /// Where the uncertainty was widened after a model mismatch (the backward pass adds the
    /// same variance), and the mismatches themselves.
    pub inflations: Vec<Inflation>,
    pub mismatches: Vec<Mismatch>,
    /// The initial 1σ of every state (after [`initial_from_fixes`]).
    pub initial_sigma: Vec<f64>,
    /// The largest |D_h| (m) and |D_v| (m/s) of the vertical inputs and the trend removed from
    /// D_v (m/s²), when they were used.
    pub vertical_inputs: Option<(f64, f64, f64)>,
}

/// Reusable buffers of one propagation step.
pub struct StepBuffers {
    pub sys: Discrete<f64>,
    pub scratch: DMatrix<f64>,
    /// The step's known input (`smooth::inputs`), added to the predicted state.
    pub input: DVector<f64>,
    pub has_input: bool,
}

impl StepBuffers {
    /// Buffers for a state of `n`.
    pub fn new(n: usize) -> Self {
        let z = || DMatrix::zeros(n, n);
        StepBuffers {
            sys: Discrete { dt_s: 0.0, phi: z(), qd: z(), h: DMatrix::zeros(0, n), r: DMatrix::zeros(0, 0) },
            scratch: z(),
            input: DVector::zeros(n),
            has_input: false,
        }
    }
}

/// The prediction over the step in `buf` (after [`transition`]): Φx + input, ΦPΦᵀ + Qd. The
/// forward and the backward pass both predict through here, so their arithmetic is the same.
pub fn predict(buf: &mut StepBuffers, est: &Estimate<f64>) -> Estimate<f64> {
    let mut pred = predict_with(&buf.sys, est, &mut buf.scratch);
    if buf.has_input {
        pred.x += &buf.input;
    }
    pred
}

/// Extra variance added to the prediction into a node: where a model mismatch was found, the
/// position and velocity uncertainty widened to what the innovations said (state, variance).
#[derive(Debug, Clone, PartialEq)]
pub struct Inflation {
    pub node: usize,
    pub variances: Vec<(usize, f64)>,
}

/// A model mismatch the forward pass found: fixes rejected in a row from `start_s` to `end_s`
/// (stamps, s), then applied again after the uncertainty was widened.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Mismatch {
    pub start_s: f64,
    pub end_s: f64,
    pub fixes: usize,
    /// The largest innovation of the run, north, east, up, m.
    pub innovation_m: [f64; 3],
    /// Position and velocity 1σ added, north, east, up (m, m/s).
    pub added_sigma_position_m: [f64; 3],
    pub added_sigma_velocity_mps: [f64; 3],
}

/// Fills `buf` with Φ, Qd and the known input from node `i` to node `i + 1` (F at the step's
/// middle; the input b of `smooth::inputs` enters as (I + Φ)/2 · b, the midpoint rule), plus
/// the inflation into node `i + 1`, if any (`inflations` sorted by node).
pub fn transition(
    system: &System,
    epochs: &[InsEpoch],
    nodes: &[Node],
    inflations: &[Inflation],
    i: usize,
    buf: &mut StepBuffers,
) -> Result<(), SmoothError> {
    let (t0, t1) = (nodes[i].t, nodes[i + 1].t);
    let dt = t1.seconds_since(t0);
    let p = point_at(epochs, UtcNs(t0.0 + (t1.0 - t0.0) / 2));
    buf.sys.dt_s = dt;
    let StepBuffers { sys, scratch, input, has_input } = buf;
    system
        .transition_into(&p, dt, &mut sys.phi, &mut sys.qd, scratch)
        .map_err(|source| SmoothError::Model { time_s: t0.as_secs_f64(), error: source })?;
    *has_input = false;
    if let Some(inputs) = &system.inputs {
        let (u_h, u_v) = inputs.step(t0, t1);
        for r in 0..system.layout.n {
            input[r] = 0.5 * (sys.phi[(r, HEIGHT)] * u_h + sys.phi[(r, VU)] * u_v);
        }
        input[HEIGHT] += 0.5 * u_h;
        input[VU] += 0.5 * u_v;
        *has_input = true;
    }
    if let Ok(k) = inflations.binary_search_by_key(&(i + 1), |f| f.node) {
        for &(s, v) in &inflations[k].variances {
            sys.qd[(s, s)] += v;
        }
    }
    Ok(())
}

/// Epochs per propagation step: `config.propagation_interval_s` over the mean INS interval.
pub fn stride(config: &ProcessConfig, epochs: &[InsEpoch]) -> usize {
    if epochs.len() < 2 {
        return 1;
    }
    let dt = epochs[epochs.len() - 1].t.seconds_since(epochs[0].t) / (epochs.len() - 1) as f64;
    ((config.propagation_interval_s / dt).round() as usize).max(1)
}

/// The initial uncertainty the first GNSS fixes call for: the configured P0 with the position
/// variance widened to (2·|median innovation| of the first five fixes)² per axis, and the
/// velocity variance to (2·|drift|)², the drift being the change of the median innovation
/// from those fixes to the fixes 20–30 s later, over the time between, and the azimuth
/// variance to (2·|horizontal drift| / speed)² (a heading error turns the velocity). Medians, so an outlier
/// among the first fixes does not widen the prior (and is still rejected).
pub fn initial_from_fixes(system: &System, epochs: &[InsEpoch], fixes: &[GnssFix], p: &mut DMatrix<f64>) {
    let (first, last) = (epochs[0].t, epochs[epochs.len() - 1].t);
    let inside: Vec<&GnssFix> = fixes.iter().filter(|f| f.t >= first && f.t <= last).collect();
    let Some(f0) = inside.first() else { return };
    let innovation = |f: &GnssFix| system.measurement(&point_at(epochs, f.t), f).z;
    let median = |group: &[&GnssFix]| -> ([f64; 3], f64) {
        let z: Vec<DVector<f64>> = group.iter().map(|f| innovation(f)).collect();
        let mid = |k: usize| {
            let mut v: Vec<f64> = z.iter().map(|z| z[k]).collect();
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let t = group[group.len() / 2].t.seconds_since(f0.t);
        ([mid(0), mid(1), mid(2)], t)
    };
    let head: Vec<&GnssFix> = inside.iter().take(5).copied().collect();
    let (z0, t0) = median(&head);
    let later: Vec<&GnssFix> =
        inside.iter().filter(|f| (20.0..=30.0).contains(&f.t.seconds_since(f0.t))).take(11).copied().collect();
    let (m_lat, m_lon) = crate::geo::metres_per_rad(epochs[0].lat_rad, epochs[0].height_m);
    for (k, (s, m)) in [(LAT, m_lat), (LON, m_lon), (HEIGHT, 1.0)].into_iter().enumerate() {
        let v = (2.0 * z0[k] / m).powi(2);
        p[(s, s)] = p[(s, s)].max(v);
    }
    if !later.is_empty() {
        let (z1, t1) = median(&later);
        if t1 > t0 {
            let drift: Vec<f64> = (0..3).map(|k| (z1[k] - z0[k]) / (t1 - t0)).collect();
            for (k, s) in [VN, VE, VU].into_iter().enumerate() {
                p[(s, s)] = p[(s, s)].max((2.0 * drift[k]).powi(2));
            }
            // A horizontal velocity error of an INS in motion is mostly its heading error
            // turning the velocity (δv ≈ ψ_A × v): widen the azimuth to what it implies.
            let [ve, vn, _] = epochs[0].v_enu_mps;
            let speed = ve.hypot(vn);
            if speed > 10.0 {
                let psi_a = 2.0 * drift[0].hypot(drift[1]) / speed;
                p[(PSI_A, PSI_A)] = p[(PSI_A, PSI_A)].max(psi_a * psi_a);
            }
        }
    }
}

/// A run of rejected GNSS fixes: where it began (node, the prediction there, the lengths of
/// the outputs then) and how far it got.
struct RejectRun {
    node: usize,
    prior: Estimate<f64>,
    innovations: usize,
    unusable: usize,
    checkpoints: usize,
    fixes: usize,
    largest_m: [f64; 3],
    /// Stamp of the last accepted fix before the run (or the first epoch).
    since: UtcNs,
}

/// The forward pass as it runs: the filter's state and what it has produced so far.
struct Pass<'a> {
    config: &'a ProcessConfig,
    system: &'a System,
    epochs: &'a [InsEpoch],
    sources: Sources<'a>,
    stamps: Vec<Stamped>,
    nodes: Vec<Node>,
    est: Estimate<f64>,
    checkpoints: Vec<Checkpoint>,
    innovations: Vec<Innovation>,
    unusable: usize,
    gnss_used: Vec<bool>,
    last_cp: usize,
    inflations: Vec<Inflation>,
    mismatches: Vec<Mismatch>,
    run: Option<RejectRun>,
    last_accepted: UtcNs,
}

impl Pass<'_> {
    /// The χ² gate of a measurement with `dof` rows.
    fn gate(&self, dof: usize) -> f64 {
        chi2_quantile(dof, 1.0 - self.config.gate_tail_probability)
    }

    /// Applies the measurement at node `i`, if any. Returns whether the estimate was updated,
    /// or the node to go back to when a run of rejected fixes turned out a model mismatch.
    fn apply(&mut self, i: usize) -> Result<Result<bool, usize>, SmoothError> {
        let node = self.nodes[i];
        if node.fix == NONE {
            return Ok(Ok(false));
        }
        let stamped = self.stamps[node.fix as usize];
        let aiding = self.sources.get(&stamped);
        let point = node_point(self.epochs, &node);
        let Some(m) = aiding.measurement(self.system, &point) else {
            self.unusable += 1;
            return Ok(Ok(false));
        };
        let prior = self.est.clone();
        let gate = self.gate(aiding.dof());
        let (post, innovation) = gated_update(i, node.t, &self.est, &m, gate, (stamped.kind, stamped.index))?;
        self.innovations.push(innovation);
        let is_gnss = matches!(aiding, Aiding::Gnss(_));
        match post {
            Some(post) => {
                self.est = post;
                if is_gnss {
                    self.gnss_used[first_epoch(&node)] = true;
                    self.last_accepted = node.t;
                    self.run = None;
                }
                Ok(Ok(true))
            }
            None if is_gnss => Ok(self.rejected(i, prior, &innovation).map_or(Ok(false), Err)),
            None => Ok(Ok(false)),
        }
    }

    /// Counts a rejected GNSS fix into the current run; when the run is a model mismatch,
    /// widens the prediction at its first fix and returns that node.
    fn rejected(&mut self, i: usize, prior: Estimate<f64>, innovation: &Innovation) -> Option<usize> {
        let r = self.run.get_or_insert_with(|| RejectRun {
            node: i,
            prior,
            innovations: self.innovations.len() - 1,
            unusable: self.unusable,
            checkpoints: self.checkpoints.len(),
            fixes: 0,
            largest_m: [0.0; 3],
            since: self.last_accepted,
        });
        r.fixes += 1;
        for k in 0..3 {
            r.largest_m[k] = r.largest_m[k].max(innovation.innovation_m[k].abs());
        }
        let again = self.inflations.iter().any(|f| f.node == r.node);
        if self.config.mismatch_run == 0 || r.fixes < self.config.mismatch_run || again {
            return None;
        }
        let r = self.run.take()?;
        Some(self.rewind(r, i))
    }

    /// A model mismatch from the run's first fix to node `i`: the position and velocity
    /// variance of the prediction at the first fix widened to what the innovations say (as
    /// extra process noise of that step, which the backward pass adds too), the outputs since
    /// then taken back. Returns the node to apply again.
    fn rewind(&mut self, r: RejectRun, i: usize) -> usize {
        let t = self.nodes[i].t;
        let span_s = t.seconds_since(r.since).max(1.0);
        let point = node_point(self.epochs, &self.nodes[i]);
        let (m_lat, m_lon) = crate::geo::metres_per_rad(point.nav.lat_rad, point.nav.height_m);
        let mut variances = Vec::new();
        for (k, (s, m)) in [(LAT, m_lat), (LON, m_lon), (HEIGHT, 1.0)].into_iter().enumerate() {
            variances.push((s, (r.largest_m[k] / m).powi(2)));
        }
        for (k, s) in [VN, VE, VU].into_iter().enumerate() {
            variances.push((s, (r.largest_m[k] / span_s).powi(2)));
        }
        self.mismatches.push(Mismatch {
            start_s: self.nodes[r.node].t.as_secs_f64(),
            end_s: t.as_secs_f64(),
            fixes: r.fixes,
            innovation_m: r.largest_m,
            added_sigma_position_m: r.largest_m,
            added_sigma_velocity_mps: r.largest_m.map(|v| v / span_s),
        });
        let mut prior = r.prior;
        for &(s, v) in &variances {
            prior.p[(s, s)] += v;
        }
        let at = self.inflations.partition_point(|f| f.node < r.node);
        self.inflations.insert(at, Inflation { node: r.node, variances });
        self.innovations.truncate(r.innovations);
        self.unusable = r.unusable;
        self.checkpoints.truncate(r.checkpoints);
        self.last_cp = self.checkpoints.last().map_or(0, |c| c.node);
        for n in &self.nodes[r.node..=i] {
            if n.fix != NONE && self.stamps[n.fix as usize].kind == Kind::Gnss {
                self.gnss_used[first_epoch(n)] = false;
            }
        }
        self.est = prior;
        r.node
    }

    /// Keeps a checkpoint at node `i` where the backward pass needs one.
    fn checkpoint(&mut self, i: usize, updated: bool) {
        let cp = self.config.max_checkpoint_nodes;
        if i == 0 || updated || i - self.last_cp >= cp || i + 1 == self.nodes.len() {
            self.checkpoints.push(Checkpoint { node: i, est: self.est.clone() });
            self.last_cp = i;
        }
    }
}

/// The initial estimate: the system's P0, widened from the first fixes and with the vertical
/// bias the INS's loop settled against (`initial_from_data`).
fn initial_estimate(config: &ProcessConfig, system: &System, epochs: &[InsEpoch], fixes: &[GnssFix]) -> Estimate<f64> {
    let mut p0 = system.p0(config, &NodePoint::at_epoch(&epochs[0]));
    if config.initial_from_data {
        initial_from_fixes(system, epochs, fixes, &mut p0);
    }
    let mut x0 = DVector::zeros(system.layout.n);
    if let (true, Some(inputs)) = (config.initial_from_data, &system.inputs) {
        // The vertical bias the INS's loop settled against (`VerticalInputs::trend_mps2`).
        let trend = inputs.trend_mps2();
        x0[ACC_U] = -trend;
        p0[(ACC_U, ACC_U)] = p0[(ACC_U, ACC_U)].max(trend * trend);
    }
    Estimate { x: x0, p: p0 }
}

/// Runs the forward filter over the GNSS fixes and the retroreflector fixes.
pub fn run(
    config: &ProcessConfig,
    system: &System,
    epochs: &[InsEpoch],
    fixes: &[GnssFix],
    retro: &[RetroFix],
) -> Result<ForwardRun, SmoothError> {
    let stamps = measure::merged(fixes, retro);
    let times: Vec<UtcNs> = stamps.iter().map(|s| s.t).collect();
    let (nodes, fixes_outside) = build_nodes(epochs, &times, stride(config, epochs));
    let est = initial_estimate(config, system, epochs, fixes);
    let initial_sigma: Vec<f64> = est.p.diagonal().iter().map(|v| v.max(0.0).sqrt()).collect();
    let mut pass = Pass {
        config,
        system,
        epochs,
        sources: Sources { fixes, retro },
        stamps,
        checkpoints: Vec::with_capacity(fixes.len() + nodes.len() / config.max_checkpoint_nodes.max(1) + 2),
        nodes,
        est,
        innovations: Vec::with_capacity(fixes.len() + retro.len()),
        unusable: 0,
        gnss_used: vec![false; epochs.len()],
        last_cp: 0,
        inflations: Vec::new(),
        mismatches: Vec::new(),
        run: None,
        last_accepted: epochs[0].t,
    };
    let mut buf = StepBuffers::new(system.layout.n);
    let mut i = 0;
    let mut predict_into_node = false;
    while i < pass.nodes.len() {
        if predict_into_node {
            transition(system, epochs, &pass.nodes, &pass.inflations, i - 1, &mut buf)?;
            pass.est = predict(&mut buf, &pass.est);
        }
        match pass.apply(i)? {
            Ok(updated) => {
                pass.checkpoint(i, updated);
                i += 1;
                predict_into_node = true;
            }
            // Go back: the widened prediction at that node is `pass.est`; apply it again.
            Err(back) => {
                i = back;
                predict_into_node = false;
            }
        }
    }
    let gate = pass.gate(3);
    let retro_gate = pass.gate(2);
    let (innovations, retro_innovations): (Vec<Innovation>, Vec<Innovation>) =
        pass.innovations.into_iter().partition(|i| i.kind == Kind::Gnss);
    Ok(ForwardRun {
        nodes: pass.nodes,
        checkpoints: pass.checkpoints,
        innovations,
        retro_innovations,
        retro_gate,
        retro_unusable: pass.unusable,
        gnss_used: pass.gnss_used,
        gate,
        fixes_outside,
        inflations: pass.inflations,
        mismatches: pass.mismatches,
        initial_sigma,
        vertical_inputs: system.inputs.as_ref().map(|v| {
            let (height_m, v_up_mps) = v.extent();
            (height_m, v_up_mps, v.trend_mps2())
        }),
    })
}
