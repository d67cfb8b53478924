//! `kf psd`: Welch spectra of sample-function columns, beside the model's theoretical spectrum
//! of the sampled process (and of the continuous process when the model has F).
//! Must not: guess the sampling step (it is given by --dt).

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use clap::Args;
use nalgebra::DMatrix;
use serde_json::{json, Value};

use super::{emit_json, measurements};
use crate::exit;
use crate::export::plot::{write_png, LinePlot, Series};
use crate::export::text::sci;
use crate::kf::expm::Method;
use crate::kf::model::{Dynamics, Model};
use crate::kf::psd::{continuous_spectrum, discrete_spectrum, octave_bands, welch};
use crate::kf::scalar::C64;

#[derive(Debug, Args)]
pub struct PsdArgs {
    /// Sample CSV (e.g. x.csv or z.csv of `kf simulate`); columns `k` and `t_s` are skipped.
    pub samples: PathBuf,
    /// Sampling step Δ in seconds.
    #[arg(long)]
    pub dt: f64,
    /// Model whose theoretical spectrum is shown beside the estimate (columns x1…xn, z1…zm).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Welch segment length (Hann window, 50% overlap).
    #[arg(long, default_value_t = 256)]
    pub nperseg: usize,
    /// Only these columns (comma-separated names).
    #[arg(long, value_delimiter = ',')]
    pub columns: Vec<String>,
    /// Print JSON instead of the octave-band table.
    #[arg(long)]
    pub json: bool,
    /// Write the JSON to this file instead of stdout.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Also write a PNG plot of the spectra.
    #[arg(long, value_name = "PNG")]
    pub plot: Option<PathBuf>,
}

/// Spectra a model predicts for a column named `x<i>` or `z<i>` (two-sided, per Hz).
struct Theory {
    phi: DMatrix<C64>,
    qd: DMatrix<C64>,
    h: Option<DMatrix<C64>>,
    r: Option<DMatrix<C64>>,
    continuous: Option<(DMatrix<C64>, DMatrix<C64>, DMatrix<C64>)>,
    dt_s: f64,
}

impl Theory {
    fn load(path: &Path) -> Result<Theory> {
        let m = Model::load(path)?;
        let s = m.system::<C64>()?;
        let (phi, qd) = s.discretized(Method::Pade)?;
        let continuous = match (&s.dynamics, &s.qc) {
            (Dynamics::Continuous(f), Some(qc)) => Some((f.clone(), s.g.clone(), qc.clone())),
            _ => None,
        };
        Ok(Theory { phi, qd, h: s.h.clone(), r: s.r.clone(), continuous, dt_s: s.dt_s })
    }

    /// (sampled, continuous) spectra of a column at `f_hz`.
    fn at(&self, column: &str, f_hz: f64) -> Result<Option<(f64, Option<f64>)>> {
        let (kind, idx) = column.split_at(1);
        let Ok(i) = idx.parse::<usize>() else { return Ok(None) };
        if i == 0 {
            return Ok(None);
        }
        let i = i - 1;
        let sx = discrete_spectrum(&self.phi, &self.qd, self.dt_s, f_hz)?;
        match kind {
            "x" if i < sx.nrows() => {
                let c = match &self.continuous {
                    Some((f, g, qc)) => Some(continuous_spectrum(f, g, qc, f_hz)?[(i, i)].re),
                    None => None,
                };
                Ok(Some((sx[(i, i)].re, c)))
            }
            "z" => match (&self.h, &self.r) {
                (Some(h), Some(r)) if i < h.nrows() => {
                    let hsh = h * &sx * h.adjoint();
                    Ok(Some((hsh[(i, i)].re + self.dt_s * r[(i, i)].re, None)))
                }
                _ => Ok(None),
            },
            _ => Ok(None),
        }
    }
}

pub fn run(a: &PsdArgs) -> Result<i32> {
    if !(a.dt.is_finite() && a.dt > 0.0) {
        bail!("--dt must be a positive number of seconds, got {}", a.dt);
    }
    let table = measurements::read::<C64>(&a.samples, None)?;
    let theory = a.model.as_deref().map(Theory::load).transpose()?;
    if let Some(t) = &theory {
        if (t.dt_s - a.dt).abs() > 1e-12 * a.dt {
            bail!("--dt {} differs from the model's dt {}", a.dt, t.dt_s);
        }
    }
    let wanted: Vec<usize> = (0..table.header.len())
        .filter(|&c| {
            let name = &table.header[c];
            if a.columns.is_empty() {
                name != "k" && name != "t_s"
            } else {
                a.columns.contains(name)
            }
        })
        .collect();
    if wanted.is_empty() {
        bail!("{}: no columns to analyse (header: {})", a.samples.display(), table.header.join(","));
    }
    let mut columns = Vec::new();
    let mut plot_series = Vec::new();
    for &c in &wanted {
        let name = table.header[c].clone();
        let series: Vec<C64> = table
            .rows
            .iter()
            .enumerate()
            .map(|(r, row)| {
                row[c]
                    .ok_or_else(|| anyhow::anyhow!("{}: line {}, column `{name}` is empty", a.samples.display(), r + 2))
            })
            .collect::<Result<_>>()?;
        let onesided = series.iter().all(|v| v.im == 0.0);
        let w = welch(&series, a.dt, a.nperseg, onesided)?;
        let factor = if onesided { 2.0 } else { 1.0 };
        let mut sampled = Vec::new();
        let mut cont = Vec::new();
        if let Some(t) = &theory {
            for &f in &w.freq_hz {
                if let Some((s, c)) = t.at(&name, f)? {
                    sampled.push(factor * s);
                    if let Some(c) = c {
                        cont.push(factor * c);
                    }
                }
            }
        }
        plot_series.push(Series {
            label: format!("{name} Welch"),
            points: w.freq_hz.iter().copied().zip(w.psd.iter().copied()).filter(|(f, _)| *f > 0.0).collect(),
        });
        if sampled.len() == w.freq_hz.len() {
            plot_series.push(Series {
                label: format!("{name} theory (sampled)"),
                points: w.freq_hz.iter().copied().zip(sampled.iter().copied()).filter(|(f, _)| *f > 0.0).collect(),
            });
        }
        columns.push((name, w, sampled, cont));
    }
    if let Some(p) = &a.plot {
        let plot = LinePlot {
            title: format!("Welch PSD: {}", a.samples.display()),
            x_label: "frequency (Hz)".into(),
            y_label: "PSD (units²/Hz)".into(),
            series: plot_series,
            log_y: true,
        };
        write_png(p, &plot, 1000, 600)?;
    }
    let v = Value::Array(
        columns
            .iter()
            .map(|(name, w, s, c)| {
                let mut o = json!({"name": name, "freq_hz": w.freq_hz, "psd": w.psd, "onesided": w.onesided, "segments": w.segments, "nperseg": w.nperseg});
                if !s.is_empty() {
                    o["theory_sampled"] = json!(s);
                }
                if !c.is_empty() {
                    o["theory_continuous"] = json!(c);
                }
                o
            })
            .collect(),
    );
    let v = json!({"dt_s": a.dt, "columns": v});
    if !emit_json(a.json, a.out.as_deref(), &v)? {
        for (name, w, s, _) in &columns {
            println!(
                "{name}: Welch, {} segments of {} ({}-sided), mean per octave band:",
                w.segments,
                w.nperseg,
                if w.onesided { "one" } else { "two" }
            );
            let df = w.freq_hz.iter().copied().filter(|f| *f > 0.0).fold(f64::INFINITY, f64::min);
            let theory = if s.is_empty() { vec![f64::NAN; w.psd.len()] } else { s.clone() };
            for (lo, hi, e, t) in octave_bands(&w.freq_hz, &w.psd, &theory, 2.0 * df, 0.5 / a.dt) {
                if t.is_nan() {
                    println!("  {} – {} Hz  {}", sci(lo), sci(hi), sci(e));
                } else {
                    println!("  {} – {} Hz  {}  theory {}  ratio {:.3}", sci(lo), sci(hi), sci(e), sci(t), e / t);
                }
            }
        }
    }
    Ok(exit::SUCCESS)
}
