//! The QA report of a processed tape: `report.json` (inputs with content hashes, counts, GNSS
//! gaps, gating rejections, filter–smoother consistency, normalized innovation statistics,
//! forward–smoother separation, errors and NEES against truth when given, timings, warnings)
//! and `report.html` with its PNG plots: position and attitude 1σ versus time (filtered — the
//! sawtooth — and smoothed), innovations with their 3σ bounds, the track, and errors versus
//! truth with the smoothed 3σ.
//!
//! Must not: compute estimates; it reads what the passes produced.

use std::io::Read;
use std::path::Path;

use serde_json::{json, Value};
use sha2::{Digest, Sha256};

use crate::export::atomic::write_atomic;
use crate::export::plot::{write_png, LinePlot, Series};

use super::SmoothError;

/// SHA-256 of a file, hex.
pub fn sha256_file(path: &Path) -> Result<String, SmoothError> {
    let fail = |e: std::io::Error| SmoothError::Read { path: path.to_path_buf(), detail: e.to_string() };
    let mut f = std::fs::File::open(path).map_err(fail)?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f.read(&mut buf).map_err(fail)?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// At most `max` points of a series (every k-th).
pub fn thin(points: Vec<(f64, f64)>, max: usize) -> Vec<(f64, f64)> {
    if points.len() <= max {
        return points;
    }
    let k = points.len().div_ceil(max);
    points.into_iter().step_by(k).collect()
}

/// One plot of the report: file name, caption, the plot.
pub struct Figure {
    pub file: &'static str,
    pub caption: String,
    pub plot: LinePlot,
}

/// A plot with the given series.
pub fn figure(
    file: &'static str,
    title: &str,
    x: &str,
    y: &str,
    series: Vec<(String, Vec<(f64, f64)>)>,
    log_y: bool,
) -> Figure {
    Figure {
        file,
        caption: title.to_string(),
        plot: LinePlot {
            title: title.to_string(),
            x_label: x.to_string(),
            y_label: y.to_string(),
            series: series.into_iter().map(|(label, p)| Series { label, points: thin(p, 4000) }).collect(),
            log_y,
        },
    }
}

/// Writes `report.json`, the figures and `report.html` into `dir`.
pub fn write(dir: &Path, report: &Value, figures: &[Figure]) -> Result<(), SmoothError> {
    let fail = |path: &Path, detail: String| SmoothError::Write { path: path.to_path_buf(), detail };
    let json_path = dir.join("report.json");
    let text = serde_json::to_string_pretty(report).map_err(|e| fail(&json_path, e.to_string()))?;
    write_atomic(&json_path, text.as_bytes()).map_err(|e| fail(&json_path, e.to_string()))?;
    for f in figures {
        let path = dir.join(f.file);
        write_png(&path, &f.plot, 1100, 480).map_err(|e| fail(&path, e.to_string()))?;
    }
    let html_path = dir.join("report.html");
    write_atomic(&html_path, html(report, figures).as_bytes()).map_err(|e| fail(&html_path, e.to_string()))
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

fn html(report: &Value, figures: &[Figure]) -> String {
    let mut out = String::from(
        "<!doctype html>\n<html><head><meta charset=\"utf-8\"><title>dovetail trajectory report</title>\
         <style>body{font-family:sans-serif;max-width:1160px;margin:auto}td,th{padding:2px 8px;text-align:left}\
         pre{background:#f4f4f4;padding:8px;overflow:auto}</style></head><body>\n<h1>Trajectory report</h1>\n",
    );
    if let Some(w) = report.get("warnings").and_then(Value::as_array).filter(|w| !w.is_empty()) {
        out.push_str("<h2>Warnings</h2><ul>");
        for x in w {
            out.push_str(&format!("<li>{}</li>", esc(x.as_str().unwrap_or_default())));
        }
        out.push_str("</ul>\n");
    }
    let section = |out: &mut String, title: &str, key: &str| {
        if let Some(v) = report.get(key) {
            let text = serde_json::to_string_pretty(v).unwrap_or_default();
            out.push_str(&format!("<h2>{}</h2><pre>{}</pre>\n", esc(title), esc(&text)));
        }
    };
    section(&mut out, "Against truth", "truth");
    section(&mut out, "Consistency", "consistency");
    section(&mut out, "Innovations", "innovations");
    for f in figures {
        out.push_str(&format!("<h3>{}</h3><img src=\"{}\" width=\"1100\">\n", esc(&f.caption), f.file));
    }
    section(&mut out, "Counts", "counts");
    section(&mut out, "GNSS gaps", "gaps");
    section(&mut out, "Gating", "gating");
    section(&mut out, "Inputs", "inputs");
    section(&mut out, "Timings", "timings_s");
    out.push_str("</body></html>\n");
    out
}

/// Summary statistics of normalized innovations: NIS mean / dof, fraction inside the 95% band
/// of χ²(3), and RMS of each component over its predicted σ (1 when consistent).
pub fn innovation_stats(inn: &[super::forward::Innovation]) -> Value {
    let used: Vec<_> = inn.iter().filter(|i| i.accepted).collect();
    let n = used.len().max(1) as f64;
    let (lo, hi) = (super::chi2_quantile(3, 0.025), super::chi2_quantile(3, 0.975));
    let mean_nis = used.iter().map(|i| i.nis).sum::<f64>() / n;
    let inside = used.iter().filter(|i| i.nis >= lo && i.nis <= hi).count() as f64 / n;
    let norm_rms: Vec<f64> = (0..3)
        .map(|k| (used.iter().map(|i| (i.innovation_m[k] / i.sigma_m[k]).powi(2)).sum::<f64>() / n).sqrt())
        .collect();
    json!({
        "accepted": used.len(),
        "mean_nis_per_dof": mean_nis / 3.0,
        "nis_band_95": [lo, hi],
        "fraction_nis_in_band": inside,
        "normalized_rms_north_east_up": norm_rms,
    })
}
