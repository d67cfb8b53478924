//! Self-tuning noise: the noise figures that matter most, estimated from the tape itself by
//! maximising the likelihood of the GNSS innovations of the forward filter.
//!
//! The parameters ([`PARAMETERS`]) are multipliers of variances (and one time constant): the
//! GNSS fix covariance as the tape gives it (`gnss_variance_scale`), the white share of it
//! (`gnss_white_fraction`, the rest is the Gauss–Markov state), that state's correlation time
//! (`gnss_correlation_time_s`), the gyro angle random walk (`gyro_noise_scale`), the
//! accelerometer velocity random walk (`accel_noise_scale`) and the initial 1σ of the
//! instrument errors against the data sheet (`instrument_prior_scale`: a tactical unit
//! processed with a navigation-grade file needs ×100). The objective is the negative
//! log-posterior: the log-likelihood of the innovations, ½ Σ (min(NIS, gate) + ln det S),
//! over every fix, plus a prior on the three instrument scales (the specification, a factor of
//! 2 per σ near it, heavy-tailed beyond: the GNSS fixes alone cannot tell a slow GNSS error
//! from a noisier INS, but a tactical unit must still be found 100× off its data sheet) — the
//! NIS capped at the gate so that outliers weigh as much as a fix at the gate and no more,
//! and rejected fixes counted so that shrinking the noise until everything is rejected does
//! not pay. A coarse grid over the GNSS split (white fraction 0.25–0.95 × correlation time
//! 30–1000 s, 16 passes), then a coordinate search in the logarithm of each parameter (steps
//! ×4, ×2, ×√2, each tried up, else down, and walked on while the objective drops, at most
//! four steps, eight at ×4) bound the cost: at most 17 + 34·|parameters| forward passes (40–70 in
//! practice), each with nodes at the fixes only (a 10-s propagation interval: the noise
//! figures do not depend on the propagation between fixes seconds apart) over at most
//! `WINDOW_S` (10 minutes) of the tape — as many fixes as five parameters need.
//!
//! The vertical channel's baro error (σ, τ) is not among them: the smoother reads the INS's
//! baro-loop corrections from the tape (`smooth::inputs`) and needs no barometer model.
//! The curvature of the objective at the optimum gives each parameter's uncertainty (a
//! factor, 1σ, from the second difference in the log parameter: σ_ln = 1/√(∂²J/∂(ln θ)²)).
//! Must not: change a parameter the user fixed (`ProcessConfig::fixed`), or read files.

use serde::Serialize;

use super::forward;
use super::ingest::{GnssFix, GnssSetup, InsEpoch};
use super::model::System;
use super::{ProcessConfig, SmoothError};

/// The tuned parameters, by the names the `[model]` table and the report use.
pub const PARAMETERS: [&str; 6] = [
    "gnss_variance_scale",
    "gnss_white_fraction",
    "gnss_correlation_time_s",
    "gyro_noise_scale",
    "accel_noise_scale",
    "instrument_prior_scale",
];

/// Longest stretch of the tape the tuning passes run over, s (from the first fix).
pub const WINDOW_S: f64 = 600.0;

/// Degrees of freedom of the Student-t prior on the log instrument scales (σ = ln 2, a factor
/// of 2): near the specification it is nearly the Gaussian (⅝z² for ν = 4 against ½z²), far
/// from it it grows as ln z, so a
/// unit 100× off its data sheet (a tactical INS processed with the navigation-grade file: a
/// gyro variance scale of 10⁴, z = 13) costs ≈ 9.5 units of log-likelihood, not 88, and the
/// innovations overrule the specification instead of being explained by the wrong noise
/// (with the Gaussian prior the tactical tape of tests/it/robust.rs was smoothed to 4.4 m
/// against its fixes' 2.8 m). Measured over the strapdown grid of tests/it/robust.rs and the
/// tactical tape with ν = 1, 2, 4, 8, 16, 40: the tactical tape needs ν ≤ 16 (at 40 its NEES
/// falls to 85 %); below that every grid point tunes the same within a factor of 2; 4 is
/// the middle of that range, not a figure fitted to one tape.
const PRIOR_DOF: f64 = 4.0;

/// Bounds of each parameter (the search stays inside).
const BOUNDS: [(f64, f64); 6] = [(0.01, 1e4), (0.02, 0.98), (20.0, 7200.0), (0.25, 1e4), (0.25, 1e4), (1.0, 1e3)];

fn get(c: &ProcessConfig, k: usize) -> f64 {
    match k {
        0 => c.gnss_variance_scale,
        1 => c.gnss_white_fraction,
        2 => c.gnss_correlation_time_s,
        3 => c.gyro_noise_scale,
        4 => c.accel_noise_scale,
        _ => c.instrument_prior_scale,
    }
}

fn set(c: &mut ProcessConfig, k: usize, v: f64) {
    let v = v.clamp(BOUNDS[k].0, BOUNDS[k].1);
    match k {
        0 => c.gnss_variance_scale = v,
        1 => c.gnss_white_fraction = v,
        2 => c.gnss_correlation_time_s = v,
        3 => c.gyro_noise_scale = v,
        4 => c.accel_noise_scale = v,
        _ => c.instrument_prior_scale = v,
    }
}

/// One tuned parameter in the report.
#[derive(Debug, Clone, Serialize)]
pub struct Estimate {
    pub name: &'static str,
    pub initial: f64,
    pub value: f64,
    /// 1σ of the estimate as a factor (value ×/÷ this), from the objective's curvature;
    /// `None` where the objective is flat (the tape does not make it observable).
    pub sigma_factor: Option<f64>,
    pub fixed: bool,
}

/// What the tuning did.
#[derive(Debug, Clone, Serialize)]
pub struct Tuning {
    pub parameters: Vec<Estimate>,
    pub passes: usize,
    pub objective_initial: f64,
    pub objective_final: f64,
    pub window_s: f64,
    pub fixes_used: usize,
    pub note: &'static str,
}

/// ½ Σ (min(NIS, gate) + ln det S) of the forward pass with `config`.
fn objective(
    config: &ProcessConfig,
    gnss: &GnssSetup,
    epochs: &[InsEpoch],
    fixes: &[GnssFix],
) -> Result<f64, SmoothError> {
    let system = System::new(config, gnss, epochs);
    let run = forward::run(config, &system, epochs, fixes, &[])?;
    let j: f64 = run.innovations.iter().map(|i| i.nis.min(run.gate) + i.log_det_s).sum();
    // The instrument's specification as a prior on its noise (MAP, not ML): a factor of 2 is
    // one σ. GNSS position alone cannot tell a slow GNSS error from a noisier INS — both
    // explain the same innovations nearly equally well — and without the prior the search
    // takes the one that makes the sigmas dishonest. The prior is heavy-tailed (see
    // [`PRIOR_DOF`]).
    let prior: f64 = [config.gyro_noise_scale, config.accel_noise_scale, config.instrument_prior_scale.sqrt()]
        .iter()
        .map(|s| {
            let z2 = (s.ln() / std::f64::consts::LN_2).powi(2);
            0.5 * (PRIOR_DOF + 1.0) * (z2 / PRIOR_DOF).ln_1p()
        })
        .sum();
    Ok(if j.is_finite() { 0.5 * j + prior } else { f64::INFINITY })
}

/// The search over the noise figures within the tuning window: the configuration with the
/// lowest objective so far, and the number of forward passes it took.
struct Search<'a> {
    gnss: &'a GnssSetup,
    window: &'a [InsEpoch],
    fixes: &'a [GnssFix],
    /// The parameters (indices into [`PARAMETERS`]) the user did not fix.
    free: Vec<usize>,
    best_config: ProcessConfig,
    best: f64,
    passes: usize,
}

impl Search<'_> {
    /// The objective of `trial` (one forward pass); taken when it is lower.
    fn try_config(&mut self, trial: ProcessConfig) -> Result<bool, SmoothError> {
        self.passes += 1;
        let j = objective(&trial, self.gnss, self.window, self.fixes)?;
        if j < self.best {
            self.best = j;
            self.best_config = trial;
            return Ok(true);
        }
        Ok(false)
    }

    /// The split of the GNSS error on a coarse grid: the likelihood is nearly flat along the
    /// ridge where a slow GNSS error trades against INS noise, so a local search from the
    /// defaults could end anywhere on it.
    fn gnss_split_grid(&mut self) -> Result<(), SmoothError> {
        let (wf_free, tau_free) = (self.free.contains(&1), self.free.contains(&2));
        let wfs: &[f64] = if wf_free { &[0.25, 0.5, 0.75, 0.95] } else { &[f64::NAN] };
        let taus: &[f64] = if tau_free { &[30.0, 100.0, 300.0, 1000.0] } else { &[f64::NAN] };
        let grid_start = self.best_config.clone();
        for &wf in wfs {
            for &tau in taus {
                let mut trial = grid_start.clone();
                if wf_free {
                    set(&mut trial, 1, wf);
                }
                if tau_free {
                    set(&mut trial, 2, tau);
                }
                if (get(&trial, 1), get(&trial, 2)) == (get(&grid_start, 1), get(&grid_start, 2)) {
                    continue;
                }
                self.try_config(trial)?;
            }
        }
        Ok(())
    }

    /// Every free parameter in turn, by factors 4, 2, √2: walk one way while it pays (at most
    /// eight steps by 4 — from the specification to the bounds of a unit 100× worse — then
    /// four by each finer factor), else try the other.
    fn coordinate_descent(&mut self) -> Result<(), SmoothError> {
        for (step, walk) in [(4.0f64, 8), (2.0, 4), (std::f64::consts::SQRT_2, 4)] {
            for k in self.free.clone() {
                for factor in [step, 1.0 / step] {
                    let mut moved = false;
                    for _ in 0..walk {
                        let here = get(&self.best_config, k);
                        let mut trial = self.best_config.clone();
                        set(&mut trial, k, here * factor);
                        if get(&trial, k) == here || !self.try_config(trial)? {
                            break;
                        }
                        moved = true;
                    }
                    if moved {
                        break;
                    }
                }
            }
        }
        Ok(())
    }

    /// The 1σ factor of parameter `k` from the curvature in ln θ at the optimum (neighbours at
    /// h = ln √2), when the objective is curved there.
    fn sigma_factor(&mut self, k: usize) -> Result<Option<f64>, SmoothError> {
        let h = std::f64::consts::SQRT_2.ln();
        let here = get(&self.best_config, k);
        let mut up = self.best_config.clone();
        set(&mut up, k, here * h.exp());
        let mut down = self.best_config.clone();
        set(&mut down, k, here / h.exp());
        self.passes += 2;
        let ju = objective(&up, self.gnss, self.window, self.fixes)?;
        let jd = objective(&down, self.gnss, self.window, self.fixes)?;
        let curvature = (ju - 2.0 * self.best + jd) / (h * h);
        Ok((curvature > 1e-9 && curvature.is_finite()).then(|| (1.0 / curvature.sqrt()).exp()))
    }
}

/// Tunes `config`'s noise figures on the tape's epochs and fixes; returns the tuned
/// configuration and the report section.
pub fn tune(
    config: &ProcessConfig,
    gnss: &GnssSetup,
    epochs: &[InsEpoch],
    fixes: &[GnssFix],
) -> Result<(ProcessConfig, Tuning), SmoothError> {
    let start = fixes.first().map_or(epochs[0].t, |f| f.t.max(epochs[0].t));
    let end = crate::time::UtcNs(start.0 + (WINDOW_S * 1e9) as i64);
    let lo = epochs.partition_point(|e| e.t < start).saturating_sub(1);
    let hi = epochs.partition_point(|e| e.t <= end).max(lo + 2).min(epochs.len());
    let window = &epochs[lo..hi];
    let (t0, t1) = (window[0].t, window[window.len() - 1].t);
    let window_fixes: Vec<GnssFix> = fixes.iter().filter(|f| f.t >= t0 && f.t <= t1).copied().collect();
    let mut c = config.clone();
    // Nodes at the fixes only (the fixes are seconds apart; the noise figures do not depend on
    // the propagation between them).
    c.propagation_interval_s = c.propagation_interval_s.max(10.0);
    let free: Vec<usize> =
        (0..PARAMETERS.len()).filter(|&k| !config.fixed.iter().any(|f| f == PARAMETERS[k])).collect();
    let j0 = objective(&c, gnss, window, &window_fixes)?;
    let mut search = Search { gnss, window, fixes: &window_fixes, free, best_config: c, best: j0, passes: 1 };
    let enough = window_fixes.len() >= 30;
    if enough {
        search.gnss_split_grid()?;
        search.coordinate_descent()?;
    }
    let mut parameters = Vec::new();
    for (k, &name) in PARAMETERS.iter().enumerate() {
        let fixed = !search.free.contains(&k);
        let sigma_factor = if !fixed && enough { search.sigma_factor(k)? } else { None };
        let (initial, value) = (get(config, k), get(&search.best_config, k));
        parameters.push(Estimate { name, initial, value, sigma_factor, fixed });
    }
    let mut tuned = config.clone();
    for k in 0..PARAMETERS.len() {
        set(&mut tuned, k, get(&search.best_config, k));
    }
    let tuning = Tuning {
        parameters,
        passes: search.passes,
        objective_initial: j0,
        objective_final: search.best,
        window_s: t1.seconds_since(t0),
        fixes_used: window_fixes.len(),
        note: "negative log-likelihood of the GNSS innovations (NIS capped at the gate); the baro error is not \
               modelled: the INS's baro-loop corrections are read from the tape (docs/smoother.md)",
    };
    Ok((tuned, tuning))
}

/// The noise and robustness figures a user fixes: `dovetail process --model FILE` (the keys at
/// the top level or under `[model]`) and the pipeline's `[model]` table. Every key is
/// optional; a tuned parameter given here is not tuned.
#[derive(Debug, Clone, Default, PartialEq, serde::Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ModelOverrides {
    /// LASERNAV II parameter file, relative to the file that names it (default: the committed
    /// pipelines/lasernav-ii.toml values). Read by the caller, not by [`Self::apply`].
    pub params: Option<std::path::PathBuf>,
    pub gnss_variance_scale: Option<f64>,
    pub gnss_white_fraction: Option<f64>,
    pub gnss_correlation_time_s: Option<f64>,
    pub gyro_noise_scale: Option<f64>,
    pub accel_noise_scale: Option<f64>,
    /// Multiplier of the data sheet's instrument-error 1σ (default 1; tuned).
    pub instrument_prior_scale: Option<f64>,
    /// Tune the remaining parameters (default true).
    pub self_tune: Option<bool>,
    /// Read the vertical channel's corrections from the tape (default true).
    pub vertical_inputs: Option<bool>,
    /// Widen the initial uncertainty from the first fixes (default true).
    pub initial_from_data: Option<bool>,
    /// Initial 1σ floors: horizontal position m, velocity m/s, height m.
    pub initial_position_m: Option<f64>,
    pub initial_velocity_mps: Option<f64>,
    pub initial_height_m: Option<f64>,
    /// Fixes rejected in a row that mean a model mismatch (0: never).
    pub mismatch_run: Option<usize>,
    /// Estimate the GNSS lever arm with this prior 1σ per body axis, m (default: not estimated;
    /// `--estimate-lever-arm` takes 0.5 m).
    pub lever_arm_sigma_m: Option<f64>,
}

/// A `--model` file: the keys, or a `[model]` table of them.
#[derive(Debug, Clone, serde::Deserialize)]
#[serde(untagged)]
enum ModelFile {
    Table { model: ModelOverrides },
    Keys(ModelOverrides),
}

impl ModelOverrides {
    /// Parses a `--model` file's text (`origin` names it in errors).
    pub fn from_toml_str(text: &str, origin: &std::path::Path) -> Result<ModelOverrides, crate::FileError> {
        match toml::from_str::<ModelFile>(text) {
            Ok(ModelFile::Table { model }) | Ok(ModelFile::Keys(model)) => {
                model.check(origin)?;
                Ok(model)
            }
            Err(_) => {
                // Report the error of the plain form (it names the key).
                let e = toml::from_str::<ModelOverrides>(text).err().map(|e| e.to_string()).unwrap_or_default();
                Err(crate::FileError::syntax("smoother model file", origin, e))
            }
        }
    }

    /// Reads a `--model` file.
    pub fn load(path: &std::path::Path) -> Result<ModelOverrides, crate::FileError> {
        let text = std::fs::read_to_string(path).map_err(|e| crate::FileError::read("smoother model file", path, e))?;
        Self::from_toml_str(&text, path)
    }

    fn check(&self, origin: &std::path::Path) -> Result<(), crate::FileError> {
        match self.out_of_range() {
            Some((key, detail)) => {
                Err(crate::FileError::invalid("smoother model file", origin, format!("`{key}` {detail}")))
            }
            None => Ok(()),
        }
    }

    /// The first value outside its range: the key and what is wrong.
    pub fn out_of_range(&self) -> Option<(&'static str, String)> {
        let values = [
            ("gnss_variance_scale", self.gnss_variance_scale, BOUNDS[0]),
            ("gnss_white_fraction", self.gnss_white_fraction, (0.0, 1.0)),
            ("gnss_correlation_time_s", self.gnss_correlation_time_s, (1.0, 1e6)),
            ("gyro_noise_scale", self.gyro_noise_scale, BOUNDS[3]),
            ("accel_noise_scale", self.accel_noise_scale, BOUNDS[4]),
            ("instrument_prior_scale", self.instrument_prior_scale, BOUNDS[5]),
            ("initial_position_m", self.initial_position_m, (1e-3, 1e7)),
            ("initial_velocity_mps", self.initial_velocity_mps, (1e-5, 1e3)),
            ("initial_height_m", self.initial_height_m, (1e-3, 1e5)),
            ("lever_arm_sigma_m", self.lever_arm_sigma_m, (1e-3, 10.0)),
        ];
        values.into_iter().find_map(|(key, v, (lo, hi))| {
            v.filter(|v| !(lo..=hi).contains(v)).map(|v| (key, format!("= {v} is outside {lo}..={hi}")))
        })
    }

    /// Applies the given values to `config` and marks the tuned ones fixed.
    pub fn apply(&self, config: &mut ProcessConfig) {
        let tuned = [
            self.gnss_variance_scale,
            self.gnss_white_fraction,
            self.gnss_correlation_time_s,
            self.gyro_noise_scale,
            self.accel_noise_scale,
            self.instrument_prior_scale,
        ];
        for (k, v) in tuned.into_iter().enumerate() {
            if let Some(v) = v {
                set(config, k, v);
                if !config.fixed.iter().any(|f| f == PARAMETERS[k]) {
                    config.fixed.push(PARAMETERS[k].to_string());
                }
            }
        }
        if let Some(v) = self.self_tune {
            config.self_tune = v;
        }
        if let Some(v) = self.vertical_inputs {
            config.vertical_inputs = v;
        }
        if let Some(v) = self.initial_from_data {
            config.initial_from_data = v;
        }
        if let Some(v) = self.initial_position_m {
            config.initial_position_m = v;
        }
        if let Some(v) = self.initial_velocity_mps {
            config.initial_velocity_mps = v;
        }
        if let Some(v) = self.initial_height_m {
            config.vertical.height_p0_m = v;
        }
        if let Some(v) = self.mismatch_run {
            config.mismatch_run = v;
        }
        if let Some(v) = self.lever_arm_sigma_m {
            config.lever_arm_sigma_m = Some(v);
        }
    }
}
