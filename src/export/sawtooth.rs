//! The sawtooth covariance output the briefing asked its package for: at every step the
//! predicted (before the update) and the updated variance, as CSV and as a PNG of 1-sigma
//! versus time — not only the lower envelope.
//! Must not: drop the predicted points (they are the teeth).

use std::fmt::Write as _;
use std::path::Path;

use nalgebra::DMatrix;

use super::atomic::write_atomic;
use super::plot::{write_png, LinePlot, PlotError, Series};
use crate::kf::scalar::Scalar;

/// Predicted and updated covariances of steps k = 1..K, step `dt_s`, state names.
pub struct Sawtooth<'a, T: Scalar> {
    pub dt_s: f64,
    pub predicted: Vec<&'a DMatrix<T>>,
    pub updated: Vec<&'a DMatrix<T>>,
    pub names: Vec<String>,
}

impl<T: Scalar> Sawtooth<'_, T> {
    /// CSV: `k,t_s,phase,var_<name>…`, a `predicted` then an `updated` row per step.
    pub fn csv(&self) -> String {
        let mut out = String::from("k,t_s,phase");
        for n in &self.names {
            let _ = write!(out, ",var_{n}");
        }
        out.push('\n');
        for (k0, (p, u)) in self.predicted.iter().zip(&self.updated).enumerate() {
            let k = k0 + 1;
            for (phase, m) in [("predicted", p), ("updated", u)] {
                let _ = write!(out, "{k},{},{phase}", k as f64 * self.dt_s);
                for i in 0..m.nrows() {
                    let _ = write!(out, ",{:e}", m[(i, i)].real());
                }
                out.push('\n');
            }
        }
        out
    }

    /// The 1-sigma sawtooth of each state versus time.
    pub fn plot(&self, title: &str) -> LinePlot {
        let series = self
            .names
            .iter()
            .enumerate()
            .map(|(i, n)| Series {
                label: format!("σ {n}"),
                points: self
                    .predicted
                    .iter()
                    .zip(&self.updated)
                    .enumerate()
                    .flat_map(|(k0, (p, u))| {
                        let t = (k0 + 1) as f64 * self.dt_s;
                        [(t, p[(i, i)].real().sqrt()), (t, u[(i, i)].real().sqrt())]
                    })
                    .collect(),
            })
            .collect();
        LinePlot { title: title.into(), x_label: "time (s)".into(), y_label: "1-sigma".into(), series, log_y: false }
    }

    /// Writes `sawtooth.csv` and `sawtooth.png` into `dir`.
    pub fn write(&self, dir: &Path, title: &str) -> Result<(), PlotError> {
        write_atomic(&dir.join("sawtooth.csv"), self.csv().as_bytes())?;
        write_png(&dir.join("sawtooth.png"), &self.plot(title), 1000, 600)
    }
}
