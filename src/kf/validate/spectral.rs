//! The coverage matrix's last row: sample-function statistics confirmed downstream by the
//! spectral estimator — Welch estimates of long seeded sample functions against the
//! theoretical spectrum of the sampled process, per octave band; for case 2 also the
//! continuous spectrum S₁₁(ω) = (ω² + 1)/((6 − ω²)² + 25ω²) and the aliasing identity that ties
//! the two together.
//! Must not: compare bins one by one (a Welch bin has a few percent of noise; bands average it).

use nalgebra::DMatrix;
use serde_json::json;

use super::numerics::real;
use super::sampling::SEED;
use super::{case_model, cell, Row};
use crate::kf::expm::Method;
use crate::kf::model::Dynamics;
use crate::kf::psd::{continuous_spectrum, discrete_spectrum, octave_bands, welch};
use crate::kf::scalar::{Scalar, C64};
use crate::kf::simulate::{sample_function, NoiseFactors};
use crate::kf::spectrum::to_c64;
use crate::kf::KfError;

/// Allowed relative difference of a band mean.
pub const TOL_BAND: f64 = 0.10;
/// Sample-function length and Welch segment length.
const STEPS: usize = 1 << 19;
const NPERSEG: usize = 512;

/// Worst band error of each state's Welch estimate against `theory(f) -> S(f)` (two-sided).
fn band_errors<T: Scalar>(
    x: &[nalgebra::DVector<T>],
    dt_s: f64,
    onesided: bool,
    theory: &dyn Fn(f64, usize) -> Result<f64, KfError>,
) -> Result<(f64, Vec<serde_json::Value>), KfError> {
    let n = x[0].len();
    let mut worst = 0.0f64;
    let mut bands_out = Vec::new();
    for i in 0..n {
        let series: Vec<C64> = x
            .iter()
            .map(|v| {
                let (re, im) = v[i].parts();
                C64::new(re, im)
            })
            .collect();
        let w = welch(&series, dt_s, NPERSEG, onesided)?;
        let th: Vec<f64> = w
            .freq_hz
            .iter()
            .map(|&f| theory(f, i).map(|s| if onesided { 2.0 * s } else { s }))
            .collect::<Result<_, _>>()?;
        let df = 1.0 / (NPERSEG as f64 * dt_s);
        let nyq = 0.5 / dt_s;
        let mut sides = vec![(w.freq_hz.clone(), 1.0)];
        if !onesided {
            sides.push((w.freq_hz.iter().map(|f| -f).collect(), -1.0));
        }
        for (freqs, sign) in sides {
            for (lo, hi, e, t) in octave_bands(&freqs, &w.psd, &th, 4.0 * df, nyq) {
                let err = (e - t).abs() / t;
                worst = worst.max(err);
                bands_out.push(json!({"state": i + 1, "f_lo_hz": sign * lo, "f_hi_hz": sign * hi, "welch": e, "theory": t, "relative_difference": err}));
            }
        }
    }
    Ok((worst, bands_out))
}

pub fn spectral_estimation() -> Row {
    let case2 = cell(
        2,
        (|| {
            let s = real(2);
            let d = s.discrete(Method::Pade)?;
            let factors = NoiseFactors::new(&d, s.p0()?)?;
            let sf = sample_function(&d, &s.x0, &factors, STEPS, SEED);
            let (phi, qd) = (to_c64(&d.phi), to_c64(&d.qd));
            let theory = |f: f64, i: usize| discrete_spectrum(&phi, &qd, d.dt_s, f).map(|m| m[(i, i)].re);
            let (sampled_worst, bands) = band_errors(&sf.x, d.dt_s, true, &theory)?;

            // The sampled spectrum is the continuous one folded: S_d(f) = Σₙ S_c(f + n/Δ).
            let Dynamics::Continuous(f_c) = &s.dynamics else { unreachable!("case 2 is continuous") };
            let (fc, g, qc) =
                (to_c64(f_c), to_c64(&s.g), to_c64(s.qc.as_ref().ok_or_else(|| KfError::Missing("Qc".into()))?));
            let s11 = |omega: f64| (omega * omega + 1.0) / ((6.0 - omega * omega).powi(2) + 25.0 * omega * omega);
            let mut alias_worst = 0.0f64;
            let mut formula_worst = 0.0f64;
            for &f in &[0.0, 0.1, 0.3, 0.6, 0.9] {
                let sc = continuous_spectrum(&fc, &g, &qc, f)?[(0, 0)].re;
                formula_worst = formula_worst.max((sc - s11(2.0 * std::f64::consts::PI * f)).abs() / sc);
                let folded: f64 =
                    (-20_000i64..=20_000).map(|n| s11(2.0 * std::f64::consts::PI * (f + n as f64 / d.dt_s))).sum();
                let sd = theory(f, 0)?;
                alias_worst = alias_worst.max((folded - sd).abs() / sd);
            }
            let aliasing_at_dc = theory(0.0, 0)? / s11(0.0) - 1.0;

            // Well below Nyquist the continuous S₁₁ shows once the sampling is fine enough that
            // folding is negligible: the same model sampled at Δ/10.
            let mut fine = s.clone();
            fine.dt_s = s.dt_s / 10.0;
            let dfine = fine.discrete(Method::Pade)?;
            let ffine = NoiseFactors::new(&dfine, fine.p0()?)?;
            let sfine = sample_function(&dfine, &fine.x0, &ffine, 2 * STEPS, SEED);
            let w =
                welch(&sfine.x.iter().map(|v| C64::new(v[0], 0.0)).collect::<Vec<_>>(), dfine.dt_s, 8 * NPERSEG, true)?;
            let th: Vec<f64> = w.freq_hz.iter().map(|&f| 2.0 * s11(2.0 * std::f64::consts::PI * f)).collect();
            let df = w.freq_hz[1];
            let cont_bands = octave_bands(&w.freq_hz, &w.psd, &th, 4.0 * df, 1.0);
            let cont_worst = cont_bands.iter().map(|(_, _, e, t)| (e - t).abs() / t).fold(0.0, f64::max);

            let pass =
                sampled_worst <= TOL_BAND && cont_worst <= TOL_BAND && alias_worst <= 1e-3 && formula_worst <= 1e-12;
            Ok((
            pass,
            format!(
                "Welch vs sampled-process theory: worst octave band {:.1}%; S₁₁(ω) at Δ/10 below 1 Hz: worst band {:.1}%; \
                 S_d = Σ S_c(f + n/Δ) to {alias_worst:.1e}; at Δ = 0.5 folding lifts S₁₁(0) by {:.0}%",
                100.0 * sampled_worst,
                100.0 * cont_worst,
                100.0 * aliasing_at_dc
            ),
            json!({"sampled_worst": sampled_worst, "continuous_worst_fine_step": cont_worst, "aliasing_identity_worst": alias_worst,
                   "s11_formula_worst": formula_worst, "aliasing_at_dc": aliasing_at_dc, "bands": bands,
                   "continuous_bands": cont_bands.iter().map(|(lo, hi, e, t)| json!({"f_lo_hz": lo, "f_hi_hz": hi, "welch": e, "s11": t})).collect::<Vec<_>>()}),
        ))
        })(),
    );
    let case4 = cell(
        4,
        (|| {
            let m = case_model(4);
            let s = m.system::<C64>()?;
            let d = s.discrete(Method::Pade)?;
            let factors = NoiseFactors::new(&d, s.p0()?)?;
            let sf = sample_function(&d, &s.x0, &factors, STEPS, SEED);
            let (phi, qd): (DMatrix<C64>, DMatrix<C64>) = (d.phi.clone(), d.qd.clone());
            let theory = |f: f64, i: usize| discrete_spectrum(&phi, &qd, d.dt_s, f).map(|m| m[(i, i)].re);
            let (worst, bands) = band_errors(&sf.x, d.dt_s, false, &theory)?;
            Ok((
                worst <= TOL_BAND,
                format!(
                    "complex process, two-sided Welch vs theory: worst octave band {:.1}% (both signs of frequency)",
                    100.0 * worst
                ),
                json!({"worst": worst, "bands": bands}),
            ))
        })(),
    );
    Row {
        function: "Eventual Confirmation of Proper Sample Function Statistics from Downstream Spectral Estimation Software Module Outputs",
        cells: vec![case2, case4],
    }
}
