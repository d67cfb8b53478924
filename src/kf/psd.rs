//! Spectral estimation: Welch's averaged periodogram beside the model's theoretical spectrum.
//!
//! Welch: Hann window, 50 % overlap, constant detrend per segment, density scaling
//! (units²/Hz) — the defaults of `scipy.signal.welch`, so the numbers can be cross-checked.
//! Real series give the one-sided spectrum on [0, fs/2]; complex series the two-sided one on
//! [−fs/2, fs/2). The theory of the *sampled* process x(k+1) = Φ x(k) + w(k) is
//! S(f) = Δ·[(I − Φe^(−j2πfΔ))⁻¹ Qd (I − Φe^(−j2πfΔ))⁻ᴴ]ᵢᵢ (two-sided, doubled for one-sided);
//! a continuous model also gets S_c(f) = [(j2πf I − F)⁻¹ G Qc Gᴴ (j2πf I − F)⁻ᴴ]ᵢᵢ, which the
//! sampled spectrum approaches only where aliasing (Σ_{n≠0} S_c(f + n/Δ)) is small.
//!
//! Must not: invert a matrix (the resolvents are LU solves).

use nalgebra::DMatrix;
use rustfft::{num_complex::Complex as FftComplex, FftPlanner};
use serde::Serialize;

use super::linalg::{adjoint, congruence, lu_solve};
use super::scalar::C64;
use super::KfError;

/// A Welch estimate of one series.
#[derive(Debug, Clone, Serialize)]
pub struct Welch {
    pub freq_hz: Vec<f64>,
    pub psd: Vec<f64>,
    pub segments: usize,
    pub nperseg: usize,
    pub onesided: bool,
}

/// Welch's estimate of a series sampled every `dt_s` seconds.
pub fn welch(x: &[C64], dt_s: f64, nperseg: usize, onesided: bool) -> Result<Welch, KfError> {
    if nperseg < 8 || x.len() < nperseg {
        return Err(KfError::Method(format!(
            "Welch needs at least one segment of ≥ 8 samples: {} samples, segment length {nperseg}",
            x.len()
        )));
    }
    let step = nperseg / 2;
    let window: Vec<f64> =
        (0..nperseg).map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / nperseg as f64).cos()).collect();
    let wss: f64 = window.iter().map(|w| w * w).sum();
    let fft = FftPlanner::<f64>::new().plan_fft_forward(nperseg);
    let mut acc = vec![0.0f64; nperseg];
    let mut segments = 0usize;
    let mut buf = vec![FftComplex::new(0.0, 0.0); nperseg];
    let mut start = 0;
    while start + nperseg <= x.len() {
        let seg = &x[start..start + nperseg];
        let mean = seg.iter().fold(C64::new(0.0, 0.0), |a, b| a + b) / nperseg as f64;
        for (b, (v, w)) in buf.iter_mut().zip(seg.iter().zip(&window)) {
            let d = (v - mean) * *w;
            *b = FftComplex::new(d.re, d.im);
        }
        fft.process(&mut buf);
        for (a, b) in acc.iter_mut().zip(&buf) {
            *a += b.norm_sqr();
        }
        segments += 1;
        start += step;
    }
    let scale = dt_s / (wss * segments as f64);
    let fs = 1.0 / dt_s;
    let df = fs / nperseg as f64;
    let (freq_hz, psd) = if onesided {
        let last = nperseg / 2;
        let f: Vec<f64> = (0..=last).map(|k| k as f64 * df).collect();
        let p: Vec<f64> = (0..=last)
            .map(|k| {
                let v = acc[k] * scale;
                if k == 0 || (nperseg.is_multiple_of(2) && k == last) {
                    v
                } else {
                    2.0 * v
                }
            })
            .collect();
        (f, p)
    } else {
        let half = nperseg / 2;
        let order: Vec<usize> = (half..nperseg).chain(0..half).collect();
        let f = order.iter().map(|&k| if k >= half { k as f64 - nperseg as f64 } else { k as f64 } * df).collect();
        let p = order.iter().map(|&k| acc[k] * scale).collect();
        (f, p)
    };
    Ok(Welch { freq_hz, psd, segments, nperseg, onesided })
}

/// Two-sided spectral density matrix (per Hz) of the sampled process at frequency `f_hz`.
pub fn discrete_spectrum(phi: &DMatrix<C64>, qd: &DMatrix<C64>, dt_s: f64, f_hz: f64) -> Result<DMatrix<C64>, KfError> {
    let n = phi.nrows();
    let zinv = C64::from_polar(1.0, -2.0 * std::f64::consts::PI * f_hz * dt_s);
    let a = DMatrix::<C64>::identity(n, n) - phi.map(|v| v * zinv);
    resolvent_sandwich(&a, qd).map(|s| s.map(|v| v * dt_s))
}

/// Two-sided spectral density matrix (per Hz) of ẋ = F x + G w at frequency `f_hz`.
pub fn continuous_spectrum(
    f: &DMatrix<C64>,
    g: &DMatrix<C64>,
    qc: &DMatrix<C64>,
    f_hz: f64,
) -> Result<DMatrix<C64>, KfError> {
    let n = f.nrows();
    let jw = C64::new(0.0, 2.0 * std::f64::consts::PI * f_hz);
    let a = DMatrix::<C64>::identity(n, n).map(|v| v * jw) - f;
    resolvent_sandwich(&a, &congruence(g, qc))
}

/// A⁻¹ Q A⁻ᴴ by two LU solves.
fn resolvent_sandwich(a: &DMatrix<C64>, q: &DMatrix<C64>) -> Result<DMatrix<C64>, KfError> {
    let y = lu_solve(a, q)
        .map_err(|_| KfError::Method("spectrum: resolvent singular (a pole on the frequency axis)".into()))?;
    lu_solve(a, &adjoint(&y)).map_err(|_| KfError::Method("spectrum: resolvent singular".into()))
}

/// Mean of estimate and theory over octave bands [f, 2f) from `f_start` up to `f_stop`;
/// returns (band start, band end, mean estimate, mean theory) for bands with any bins.
pub fn octave_bands(
    freq_hz: &[f64],
    estimate: &[f64],
    theory: &[f64],
    f_start: f64,
    f_stop: f64,
) -> Vec<(f64, f64, f64, f64)> {
    let mut out = Vec::new();
    let mut lo = f_start;
    while lo < f_stop {
        let hi = (lo * 2.0).min(f_stop);
        let bins: Vec<usize> = (0..freq_hz.len()).filter(|&i| freq_hz[i] >= lo && freq_hz[i] < hi).collect();
        if !bins.is_empty() {
            let e = bins.iter().map(|&i| estimate[i]).sum::<f64>() / bins.len() as f64;
            let t = bins.iter().map(|&i| theory[i]).sum::<f64>() / bins.len() as f64;
            out.push((lo, hi, e, t));
        }
        lo = hi;
    }
    out
}
