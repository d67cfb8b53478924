//! `kf run` (filter and smoother over a measurement file) and `kf covariance` (the same
//! recursion on covariances alone, the briefing's covariance analysis), both able to write the
//! sawtooth CSV and PNG.
//! Must not: print per-step tables to a terminal (they go to --json or files).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use nalgebra::DMatrix;
use nalgebra::DVector;
use serde::ser::{SerializeMap, SerializeSeq};
use serde::{Serialize, Serializer};
use serde_json::json;

use super::{measurements, ModelArgs};
use crate::exit;
use crate::export::sawtooth::Sawtooth;
use crate::export::text::{json_matrix, sci};
use crate::kf::bryson_frazier::first_smoothed;
use crate::kf::filter::{forward, forward_each, smooth, smooth_each, Estimate, Stored};
use crate::kf::model::{Discrete, Model};
use crate::kf::scalar::{Scalar, C64};

#[derive(Debug, Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub common: ModelArgs,
    /// Measurement CSV: header row, one row per step k = 1..K, m columns; empty cells are
    /// missing components (a fully empty row only predicts).
    #[arg(long, value_name = "Z.csv")]
    pub measurements: PathBuf,
    /// Also run the fixed-interval Rauch–Tung–Striebel smoother.
    #[arg(long)]
    pub smooth: bool,
    /// Write sawtooth.csv and sawtooth.png (predicted and updated variances) into this folder.
    #[arg(long, value_name = "DIR")]
    pub sawtooth: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct CovarianceArgs {
    #[command(flatten)]
    pub common: ModelArgs,
    /// Number of steps K.
    #[arg(long)]
    pub steps: usize,
    /// Apply a measurement update every N steps (0: never).
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub update_every: usize,
    /// Write sawtooth.csv and sawtooth.png into this folder.
    #[arg(long, value_name = "DIR")]
    pub sawtooth: Option<PathBuf>,
}

/// Writes sawtooth.csv and sawtooth.png of a run's predicted and filtered covariances.
fn write_sawtooth<T: Scalar>(
    dir: &Path,
    dt_s: f64,
    predicted: &[Estimate<T>],
    filtered: &[Estimate<T>],
    title: &str,
) -> Result<()> {
    let n = filtered.first().map_or(0, |e| e.x.len());
    let st = Sawtooth {
        dt_s,
        predicted: predicted.iter().map(|e| &e.p).collect(),
        updated: filtered.iter().map(|e| &e.p).collect(),
        names: (1..=n).map(|i| format!("x{i}")).collect(),
    };
    Ok(st.write(dir, title)?)
}

pub fn run(a: &RunArgs) -> Result<i32> {
    let m = a.common.load()?;
    if a.common.complex_for(&m) {
        run_t::<C64>(a, &m)
    } else {
        run_t::<f64>(a, &m)
    }
}

fn run_t<T: Scalar>(a: &RunArgs, m: &Model) -> Result<i32> {
    let s = m.system::<T>()?;
    let d = s.discrete(a.common.method)?;
    let table = measurements::read::<T>(&a.measurements, Some(d.h.nrows()))?;
    if table.rows.is_empty() {
        bail!("{}: no measurement rows (one row per step k = 1..K)", a.measurements.display());
    }
    let p0 = s.p0()?;
    let filtering = || format!("filtering {}", a.measurements.display());
    let emits = a.common.json || a.common.out.is_some();
    // The run is stored only where a later pass needs it: the sawtooth, the smoothed estimates
    // of every step for the JSON. The summary's x(1|K) comes from the adjoint pass, which keeps
    // the gains alone (`kf::bryson_frazier`).
    let run = if (a.smooth && emits) || a.sawtooth.is_some() {
        Some(forward(&d, &s.x0, p0, &table.rows).with_context(filtering)?)
    } else {
        None
    };
    if let (Some(dir), Some(run)) = (&a.sawtooth, &run) {
        let (predicted, filtered) = (run.predicted(), run.filtered());
        write_sawtooth(dir, d.dt_s, &predicted, &filtered, &format!("Sawtooth covariance: {}", m.file.display()))?;
    }
    // The smoothed estimates are held for the JSON only (the backward pass gives them last to
    // first); the summary needs x(1|K) alone.
    let smoothed = match (&run, a.smooth && emits) {
        (Some(run), true) => Some(smooth(&d, run)?),
        _ => None,
    };
    let stream = RunJson { d: &d, x0: &s.x0, p0, z: &table.rows, smoothed: smoothed.as_deref() };
    if a.common.emit_json_stream(&stream)? {
        return Ok(exit::SUCCESS);
    }
    // The summary: from the stored run, from the adjoint pass (smoothing), or from one pass
    // that stores nothing.
    let mut last = Estimate::zeros(s.x0.len());
    let mut nis: Vec<Option<(f64, usize)>> = Vec::new();
    let mut first = None;
    match &run {
        Some(run) => {
            run.load_into(Stored::Filtered, run.len() - 1, &mut last);
            nis.extend_from_slice(&run.nis);
            if a.smooth {
                smooth_each(&d, run, |k, e| {
                    if k == 0 {
                        first = Some(e.clone());
                    }
                })?;
            }
        }
        None if a.smooth => {
            let fs = first_smoothed(&d, &s.x0, p0, &table.rows).with_context(filtering)?;
            (last, nis, first) = (fs.last_filtered, fs.nis, Some(fs.first));
        }
        None => forward_each(&d, &s.x0, p0, &table.rows, |k, _, post, n| {
            nis.push(n);
            if k + 1 == table.rows.len() {
                last.clone_from(post);
            }
        })
        .with_context(filtering)?,
    }
    let k = nis.len();
    let updates = nis.iter().filter(|n| n.is_some()).count();
    let (nis_sum, dof) = nis.iter().flatten().fold((0.0, 0usize), |acc, (v, m)| (acc.0 + v, acc.1 + m));
    println!("model {}: {k} steps, {updates} measurement updates", m.file.display());
    if dof > 0 {
        println!(
            "mean normalized innovation squared per component: {} (1 for a consistent filter)",
            sci(nis_sum / dof as f64)
        );
    }
    print_estimate("filtered x(K|K)", &last);
    if let Some(first) = first {
        print_estimate("smoothed x(1|K)", &first);
    }
    println!("(per-step values: --json or --out FILE)");
    Ok(exit::SUCCESS)
}

/// The JSON of `kf run` (shared/contracts/kf.md), streamed: each per-step section is one more
/// forward pass written as it is computed, so nothing per step is held but the smoothed
/// estimates (which the backward pass produces last to first). Keys in alphabetical order.
struct RunJson<'a, T: Scalar> {
    d: &'a Discrete<T>,
    x0: &'a DVector<T>,
    p0: &'a DMatrix<T>,
    z: &'a [Vec<Option<T>>],
    smoothed: Option<&'a [Estimate<T>]>,
}

/// One per-step list of a stored or recomputed estimate: its means or its covariances.
#[derive(Clone, Copy)]
enum Part {
    X,
    P,
}

/// A scalar as the contract writes it: a number, or `[re, im]`.
struct Num<T>(T);

impl<T: Scalar> Serialize for Num<T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let (re, im) = self.0.parts();
        if T::IS_COMPLEX {
            (re, im).serialize(s)
        } else {
            re.serialize(s)
        }
    }
}

/// A mean (a list) or a covariance (a list of rows) of one estimate.
struct EstimatePart<'a, T: Scalar>(&'a Estimate<T>, Part);

impl<T: Scalar> Serialize for EstimatePart<'_, T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self.1 {
            Part::X => s.collect_seq(self.0.x.iter().map(|v| Num(*v))),
            Part::P => {
                let p = &self.0.p;
                s.collect_seq((0..p.nrows()).map(|i| Row(p, i)))
            }
        }
    }
}

struct Row<'a, T: Scalar>(&'a DMatrix<T>, usize);

impl<T: Scalar> Serialize for Row<'_, T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq((0..self.0.ncols()).map(|j| Num(self.0[(self.1, j)])))
    }
}

/// What one recomputed pass writes per step.
#[derive(Clone, Copy)]
enum PassOf {
    /// A part of the predicted (`filtered` false) or filtered estimates.
    Estimate { filtered: bool, part: Part },
    /// The NIS (null where nothing was applied).
    Nis,
}

/// One per-step list, recomputed by a forward pass and written as it runs.
struct Pass<'a, T: Scalar> {
    run: &'a RunJson<'a, T>,
    of: PassOf,
}

impl<T: Scalar> Serialize for Pass<'_, T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let r = self.run;
        let mut seq = s.serialize_seq(Some(r.z.len()))?;
        let mut failed = None;
        let filter = forward_each(r.d, r.x0, r.p0, r.z, |_, pred, post, nis| {
            if failed.is_some() {
                return;
            }
            failed = match self.of {
                PassOf::Estimate { filtered, part } => {
                    seq.serialize_element(&EstimatePart(if filtered { post } else { pred }, part))
                }
                PassOf::Nis => seq.serialize_element(&nis.map(|(v, _)| v)),
            }
            .err();
        });
        if let Some(e) = failed {
            return Err(e);
        }
        filter.map_err(serde::ser::Error::custom)?;
        seq.end()
    }
}

/// `{"P": [...], "x": [...]}` of the predicted or filtered estimates.
struct Estimates<'a, T: Scalar>(&'a RunJson<'a, T>, bool);

impl<T: Scalar> Serialize for Estimates<'_, T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(2))?;
        let of = |part| PassOf::Estimate { filtered: self.1, part };
        map.serialize_entry("P", &Pass { run: self.0, of: of(Part::P) })?;
        map.serialize_entry("x", &Pass { run: self.0, of: of(Part::X) })?;
        map.end()
    }
}

/// `{"P": [...], "x": [...]}` of the smoothed estimates.
struct Smoothed<'a, T: Scalar>(&'a [Estimate<T>]);

impl<T: Scalar> Serialize for Smoothed<'_, T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(2))?;
        map.serialize_entry("P", &Seq(self.0, Part::P))?;
        map.serialize_entry("x", &Seq(self.0, Part::X))?;
        map.end()
    }
}

struct Seq<'a, T: Scalar>(&'a [Estimate<T>], Part);

impl<T: Scalar> Serialize for Seq<'_, T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.0.iter().map(|e| EstimatePart(e, self.1)))
    }
}

impl<T: Scalar> Serialize for RunJson<'_, T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(None)?;
        map.serialize_entry("filtered", &Estimates(self, true))?;
        map.serialize_entry("nis", &Pass { run: self, of: PassOf::Nis })?;
        map.serialize_entry("predicted", &Estimates(self, false))?;
        if let Some(sm) = self.smoothed {
            map.serialize_entry("smoothed", &Smoothed(sm))?;
        }
        map.end()
    }
}

fn print_estimate<T: Scalar>(what: &str, e: &Estimate<T>) {
    println!("{what}:");
    for i in 0..e.x.len() {
        println!("  x{} = {}  σ = {}", i + 1, crate::export::text::sci_scalar(e.x[i]), sci(e.p[(i, i)].real().sqrt()));
    }
}

pub fn covariance(a: &CovarianceArgs) -> Result<i32> {
    let m = a.common.load()?;
    if a.common.complex_for(&m) {
        covariance_t::<C64>(a, &m)
    } else {
        covariance_t::<f64>(a, &m)
    }
}

fn covariance_t<T: Scalar>(a: &CovarianceArgs, m: &Model) -> Result<i32> {
    let s = m.system::<T>()?;
    let d = s.discrete(a.common.method)?;
    let mdim = d.h.nrows();
    // Only covariances matter: a zero measurement where an update is due, none elsewhere.
    let z: Vec<Vec<Option<T>>> = (1..=a.steps)
        .map(|k| {
            let due = a.update_every > 0 && k % a.update_every == 0;
            vec![due.then_some(T::zero()); mdim]
        })
        .collect();
    let run = forward(&d, &DVector::zeros(s.x0.len()), s.p0()?, &z)?;
    let (predicted, filtered) = (run.predicted(), run.filtered());
    if let Some(dir) = &a.sawtooth {
        let title = format!("Sawtooth covariance: {} (update every {} steps)", m.file.display(), a.update_every);
        write_sawtooth(dir, d.dt_s, &predicted, &filtered, &title)?;
    }
    let v = json!({
        "predicted": {"P": predicted.iter().map(|e| json_matrix(&e.p)).collect::<Vec<_>>()},
        "filtered": {"P": filtered.iter().map(|e| json_matrix(&e.p)).collect::<Vec<_>>()},
    });
    if !a.common.emit_json(&v)? {
        let last = &filtered[filtered.len() - 1];
        println!("model {}: {} steps, update every {} steps", m.file.display(), a.steps, a.update_every);
        for i in 0..last.p.nrows() {
            let peak = predicted.iter().map(|e| e.p[(i, i)].real()).fold(0.0, f64::max).sqrt();
            println!("  x{}: final σ {}  largest predicted σ {}", i + 1, sci(last.p[(i, i)].real().sqrt()), sci(peak));
        }
    }
    Ok(exit::SUCCESS)
}
