//! The quality checks of a tape's report: each figure of the smoother's report (and of the
//! georeferencing summary when that stage ran) set against its limits, with a verdict — pass,
//! warning or fail — for the summary table of report.html, the `qc` list of report.json and the
//! verdict counts of the batch's index.html.
//!
//! Every limit is a named constant here, with the reason for its value; docs/smoother.md has
//! them as a table ("Quality checks"). Change one in both places.
//! Must not: compute figures (they come finished in the reports); it only judges them.

use serde::Serialize;

use crate::smooth::report::ProcessReport;
use crate::strips::GeorefSummary;

/// How a figure came out against its limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    Pass,
    Warning,
    Fail,
}

impl Verdict {
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Pass => "pass",
            Verdict::Warning => "warning",
            Verdict::Fail => "fail",
        }
    }
}

/// A figure's two limits: up to `pass` (or from `pass` on, where more is better) it passes, up
/// to `warning` it is a warning, beyond it fails.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit {
    pub pass: f64,
    pub warning: f64,
    pub more_is_better: bool,
    pub unit: &'static str,
}

impl Limit {
    const fn at_most(pass: f64, warning: f64, unit: &'static str) -> Limit {
        Limit { pass, warning, more_is_better: false, unit }
    }
    const fn at_least(pass: f64, warning: f64, unit: &'static str) -> Limit {
        Limit { pass, warning, more_is_better: true, unit }
    }

    /// The verdict of `value`; a figure that is not a number fails (it says nothing).
    pub fn judge(&self, value: f64) -> Verdict {
        let (p, w) = if self.more_is_better {
            (value >= self.pass, value >= self.warning)
        } else {
            (value <= self.pass, value <= self.warning)
        };
        match (value.is_nan(), p, w) {
            (true, _, _) => Verdict::Fail,
            (false, true, _) => Verdict::Pass,
            (false, false, true) => Verdict::Warning,
            _ => Verdict::Fail,
        }
    }

    /// The limits as the summary table shows them, e.g. `pass ≤ 0.1 m · warning ≤ 0.5 m`.
    pub fn text(&self) -> String {
        let op = if self.more_is_better { "≥" } else { "≤" };
        // A fraction's limits are shown in per cent.
        let scale = if self.unit == "%" { 100.0 } else { 1.0 };
        let v = |x: f64| match self.unit {
            "" => number(scale * x),
            "×" => format!("×{}", number(x)),
            unit => format!("{} {unit}", number(scale * x)),
        };
        if self.warning == self.pass && self.pass == 0.0 && !self.more_is_better {
            format!("pass: 0 {}, else fail", self.unit).replace("  ", " ").replace(" ,", ",")
        } else if self.warning == self.pass {
            format!("pass {op} {}", v(self.pass))
        } else if self.warning.is_infinite() {
            format!("pass {op} {}, else warning", v(self.pass))
        } else {
            format!("pass {op} {} · warning {op} {}", v(self.pass), v(self.warning))
        }
    }
}

// --- The limits. Each says why it has its value. ---

/// Smoothed horizontal 1σ, RMS over the flight. Pass: a tenth of the survey grid's 1 m pixel —
/// the trajectory's share of misregistration then stays invisible in the mosaic; warning up to
/// half a pixel; beyond, neighbouring rows visibly disagree.
pub const SIGMA_HORIZONTAL_RMS: Limit = Limit::at_most(0.1, 0.5, "m");
/// Smoothed horizontal 1σ, maximum. Warning beyond half a 1 m pixel; fail beyond 4 m: a 3σ
/// error then eats the briefing's 12 m border overlap of dovetailed rows and can open a gap.
pub const SIGMA_HORIZONTAL_MAX: Limit = Limit::at_most(0.5, 4.0, "m");
/// Smoothed up 1σ, RMS: twice the horizontal limits — GNSS heights are about twice as noisy as
/// GNSS positions, and a height error moves a ground point by tan(scan angle) × itself, no more
/// than itself inside ±45°.
pub const SIGMA_UP_RMS: Limit = Limit::at_most(0.2, 1.0, "m");
/// Smoothed up 1σ, maximum: twice the horizontal maximum's limits (as above).
pub const SIGMA_UP_MAX: Limit = Limit::at_most(1.0, 8.0, "m");
/// Smoothed attitude 1σ (each of roll, pitch, heading), RMS. From the briefing's 500 ft (152 m)
/// above ground, 0.04° moves the nadir ground point by 0.1 m (the horizontal pass limit) and,
/// through heading, the swath edge 140 m off track by 0.1 m; 0.2° moves them by 0.5 m.
pub const SIGMA_ATTITUDE_RMS: Limit = Limit::at_most(0.04, 0.2, "deg");
/// Smoothed attitude 1σ, maximum: 0.2° is half a 1 m pixel from 152 m, 1.5° is 4 m (the
/// horizontal maximum's fail limit).
pub const SIGMA_ATTITUDE_MAX: Limit = Limit::at_most(0.2, 1.5, "deg");
/// GNSS fixes applied, fraction of the fixes within the INS span. Below 95 % more than the
/// occasional outlier is missing (warning); below 80 % a fifth of the aiding is lost (fail).
pub const FIXES_APPLIED: Limit = Limit::at_least(0.95, 0.80, "%");
/// Outliers (fixes the χ² gate rejected outside a model-mismatch run), fraction of the fixes.
/// The gate at 0.9999 rejects one good fix in 10⁴; up to 1 % is a receiver's occasional
/// multipath; beyond 5 % the receiver or the noise model does not fit the tape.
pub const OUTLIERS: Limit = Limit::at_most(0.01, 0.05, "%");
/// The longest GNSS gap the INS bridged. Pass: none longer than the smoother's gap threshold
/// (2.5 s; shorter ones are not listed); a listed gap is data loss (exit 3) the smoother
/// bridges — its cost shows in the σ checks — so a warning; beyond 60 s 4–6 km of a row (at
/// 70–100 m/s) rest on the INS alone: fail.
pub const GAP_LONGEST: Limit = Limit::at_most(0.0, 60.0, "s");
/// Model-mismatch intervals (runs of rejected fixes for which the filter widened its
/// uncertainty). One or two are a warning (a receiver's jump, a manoeuvre the model did not
/// expect); three or more say the noise model does not fit the tape (tune it: docs/smoother.md).
pub const MISMATCH_INTERVALS: Limit = Limit::at_most(0.0, 2.0, "");
/// Nodes where the forward and smoothed estimates differ by more than 3σ of their difference,
/// fraction. Gaussian errors put 0.27 % there; up to 1 % passes, up to 5 % is a warning, more
/// says filter and smoother disagree more than their covariances allow.
pub const SEPARATION_OVER_3SIGMA: Limit = Limit::at_most(0.01, 0.05, "%");
/// Nodes whose smoothed variance exceeds the filtered one. RTS smoothing can only shrink the
/// variance: any such node is a broken invariant (fail).
pub const SMOOTHED_ABOVE_FILTERED: Limit = Limit::at_most(0.0, 0.0, "nodes");
/// Accepted fixes whose NIS lies inside the 95 % band of χ²(3), fraction: 0.95 when the filter
/// is consistent; from 0.90 passes, from 0.80 (σ off by about ×1.5) a warning, below fails.
pub const NIS_IN_BAND: Limit = Limit::at_least(0.90, 0.80, "%");
/// Epochs whose NEES (6 dof, against truth) lies inside its 95 % band, fraction. Epochs are
/// correlated (a slow error stays out of band for minutes), so looser than the NIS: from 0.80
/// passes, from 0.60 a warning.
pub const NEES_IN_BAND: Limit = Limit::at_least(0.80, 0.60, "%");
/// A self-tuned parameter's 1σ as a factor (value ×/÷ this). The tuning's prior takes a factor
/// of 2 as one σ (`smooth::tune`): within ×2 the tape pinned the value at least as well as the
/// prior (pass); a wider one, or an unobservable parameter, learnt nothing from the tape
/// (warning). Never a fail: an unobservable parameter is not a bad flight.
pub const TUNED_SIGMA_FACTOR: Limit = Limit::at_most(2.0, f64::INFINITY, "×");
/// Retroreflector horizontal residual RMS, pixels of the output grid: within half a pixel a
/// target lands in its own pixel (pass), within one pixel a warning, beyond a fail.
pub const RETRO_RESIDUAL_RMS: Limit = Limit::at_most(0.5, 1.0, "px");
/// Misregistration at the tie points after the alignment, RMS, pixels: as the retroreflectors.
pub const TIE_RMS_AFTER: Limit = Limit::at_most(0.5, 1.0, "px");
/// Hole cells inside the rows' footprints (no sample; left nodata), fraction of the footprint's
/// cells. None passes; up to 0.1 % (isolated cells of a lost line) a warning; more fails.
pub const HOLES: Limit = Limit::at_most(0.0, 0.001, "%");
/// The narrowest overlap of adjacent rows, m. The briefing plans a 12 m border overlap (280 m
/// effective row width, +12 m at the top and bottom) for dovetailing: 12 m everywhere passes;
/// rows that still touch (≥ 0 m) a warning; a gap in the patch (negative width) fails.
pub const OVERLAP_MIN_WIDTH: Limit = Limit::at_least(12.0, 0.0, "m");
/// A boresight angle or line-stamp delay of the global calibration beyond this many of its σ is
/// significant: the scanner's calibration should be updated (warning). 3σ: a 0.3 % chance of a
/// false alarm per component.
pub const CALIBRATION_SIGNIFICANCE_SIGMA: f64 = 3.0;

/// One row of the summary table.
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    /// `trajectory` or `georeferencing`.
    pub area: &'static str,
    pub check: String,
    /// The figure as shown (with its unit).
    pub figure: String,
    /// The limits as shown.
    pub limit: String,
    pub verdict: Verdict,
}

/// Verdicts counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct VerdictCounts {
    pub pass: usize,
    pub warning: usize,
    pub fail: usize,
}

impl VerdictCounts {
    pub fn of(checks: &[Check]) -> Self {
        let mut c = VerdictCounts::default();
        for k in checks {
            match k.verdict {
                Verdict::Pass => c.pass += 1,
                Verdict::Warning => c.warning += 1,
                Verdict::Fail => c.fail += 1,
            }
        }
        c
    }

    /// The worst verdict counted (pass when none).
    pub fn worst(&self) -> Verdict {
        if self.fail > 0 {
            Verdict::Fail
        } else if self.warning > 0 {
            Verdict::Warning
        } else {
            Verdict::Pass
        }
    }
}

/// A figure as the report shows it: four significant digits, scientific outside
/// 0.001–99 999, a dash when not finite.
pub fn number(v: f64) -> String {
    if !v.is_finite() {
        return if v.is_infinite() { "∞".into() } else { "–".into() };
    }
    crate::export::plot::tick_label(v)
}

/// `v` as a percentage with one decimal.
fn percent(v: f64) -> String {
    if v.is_finite() {
        format!("{:.1} %", 100.0 * v)
    } else {
        "–".into()
    }
}

struct Checks(Vec<Check>);

impl Checks {
    fn push(&mut self, area: &'static str, check: impl Into<String>, figure: String, limit: String, verdict: Verdict) {
        self.0.push(Check { area, check: check.into(), figure, limit, verdict });
    }
    /// A check of `value` against `limit`, its figure shown as `figure`.
    fn judge(&mut self, area: &'static str, check: &str, value: f64, figure: String, limit: &Limit) {
        self.push(area, check, figure, limit.text(), limit.judge(value));
    }
    /// A check of a figure with a unit, shown as `value unit`.
    fn measure(&mut self, area: &'static str, check: &str, value: f64, limit: &Limit) {
        let figure = format!("{} {}", number(value), limit.unit);
        self.judge(area, check, value, figure.trim_end().to_string(), limit);
    }
}

const TRAJECTORY: &str = "trajectory";
const GEOREF: &str = "georeferencing";

/// Every check of a tape's report, trajectory first, then georeferencing when it ran.
pub fn checks(r: &ProcessReport, georef: Option<&GeorefSummary>) -> Vec<Check> {
    let mut c = Checks(Vec::new());
    trajectory(&mut c, r);
    if let Some(g) = georef {
        georeferencing(&mut c, g);
    }
    c.0
}

fn trajectory(c: &mut Checks, r: &ProcessReport) {
    let s = &r.smoothed_sigma;
    c.measure(TRAJECTORY, "smoothed horizontal σ, RMS", s.horizontal_rms_m, &SIGMA_HORIZONTAL_RMS);
    c.measure(TRAJECTORY, "smoothed horizontal σ, max", s.horizontal_max_m, &SIGMA_HORIZONTAL_MAX);
    c.measure(TRAJECTORY, "smoothed up σ, RMS", s.up_rms_m, &SIGMA_UP_RMS);
    c.measure(TRAJECTORY, "smoothed up σ, max", s.up_max_m, &SIGMA_UP_MAX);
    for (k, name) in ["roll", "pitch", "heading"].iter().enumerate() {
        let rms = s.attitude_rms_rph_rad[k].to_degrees();
        let max = s.attitude_max_rph_rad[k].to_degrees();
        let figure = format!("{} / {} deg", number(rms), number(max));
        let verdict = SIGMA_ATTITUDE_RMS.judge(rms).max(SIGMA_ATTITUDE_MAX.judge(max));
        let limit = format!("RMS: {}; max: {}", SIGMA_ATTITUDE_RMS.text(), SIGMA_ATTITUDE_MAX.text());
        c.push(TRAJECTORY, format!("smoothed {name} σ, RMS / max"), figure, limit, verdict);
    }
    let n = &r.counts;
    let in_span = n.fixes.saturating_sub(n.fixes_outside_ins_span);
    if in_span == 0 {
        // No aiding at all (none on the tape, or GNSS aiding off): the unaided INS.
        c.push(TRAJECTORY, "GNSS fixes applied", "no fix in the INS span".into(), FIXES_APPLIED.text(), Verdict::Fail);
    } else {
        let applied = n.fixes_applied as f64 / in_span as f64;
        let figure = format!("{} of {} ({})", n.fixes_applied, in_span, percent(applied));
        c.judge(TRAJECTORY, "GNSS fixes applied", applied, figure, &FIXES_APPLIED);
        let outliers = outliers(r);
        let fraction = outliers as f64 / in_span as f64;
        let figure = format!("{} rejected, {outliers} of them outliers ({})", n.fixes_rejected, percent(fraction));
        c.judge(TRAJECTORY, "fixes rejected by the χ² gate (outliers)", fraction, figure, &OUTLIERS);
    }
    let longest = r.gaps.iter().map(|g| g.duration_s).fold(0.0, f64::max);
    let figure = if r.gaps.is_empty() {
        "none".to_string()
    } else {
        format!("{} bridged, longest {} s", r.gaps.len(), number(longest))
    };
    c.judge(TRAJECTORY, "GNSS gaps bridged by the INS", longest, figure, &GAP_LONGEST);
    let m = r.model_mismatch.len();
    c.judge(TRAJECTORY, "model-mismatch intervals", m as f64, m.to_string(), &MISMATCH_INTERVALS);
    let k = &r.consistency;
    let over = k.forward_smoother_separation_over_3sigma_nodes as f64 / k.nodes_checked.max(1) as f64;
    let figure = format!(
        "{} of {} nodes beyond 3σ ({}), max {}σ",
        k.forward_smoother_separation_over_3sigma_nodes,
        k.nodes_checked,
        percent(over),
        number(k.max_forward_smoother_separation_sigma)
    );
    c.judge(TRAJECTORY, "forward / smoother separation", over, figure, &SEPARATION_OVER_3SIGMA);
    let above = k.smoothed_variance_above_filtered_nodes as f64;
    c.judge(
        TRAJECTORY,
        "smoothed variance above the filtered",
        above,
        format!("{} nodes", k.smoothed_variance_above_filtered_nodes),
        &SMOOTHED_ABOVE_FILTERED,
    );
    let i = &r.innovations;
    if i.accepted > 0 {
        let figure = format!(
            "{} of {} fixes (mean NIS/dof {})",
            percent(i.fraction_nis_in_band),
            i.accepted,
            number(i.mean_nis_per_dof)
        );
        c.judge(TRAJECTORY, "NIS inside its 95 % band", i.fraction_nis_in_band, figure, &NIS_IN_BAND);
    }
    if let Some(t) = &r.truth {
        let figure =
            format!("{} of {} epochs (mean {})", percent(t.nees.fraction_in_band), t.nees.epochs, number(t.nees.mean));
        c.judge(TRAJECTORY, "NEES against truth inside its 95 % band", t.nees.fraction_in_band, figure, &NEES_IN_BAND);
        for (check, p) in [
            ("position NEES against truth inside its 95 % band", &t.position_nees),
            ("attitude NEES against truth inside its 95 % band", &t.attitude_nees),
        ] {
            let figure = format!("{} of {} epochs (mean {})", percent(p.fraction_in_band), p.epochs, number(p.mean));
            c.judge(TRAJECTORY, check, p.fraction_in_band, figure, &NEES_IN_BAND);
        }
    }
    if let Some(t) = &r.self_tuning {
        for p in &t.parameters {
            let check = format!("self-tuned {}", p.name);
            match (p.fixed, p.sigma_factor) {
                (true, _) => c.push(
                    TRAJECTORY,
                    check,
                    format!("{} (fixed)", number(p.value)),
                    "given by the user".into(),
                    Verdict::Pass,
                ),
                (false, Some(f)) => {
                    let figure = format!("{} ×/÷ {}", number(p.value), number(f));
                    c.judge(TRAJECTORY, &check, f, figure, &TUNED_SIGMA_FACTOR);
                }
                (false, None) => c.push(
                    TRAJECTORY,
                    check,
                    format!("{} (not observable)", number(p.value)),
                    TUNED_SIGMA_FACTOR.text(),
                    Verdict::Warning,
                ),
            }
        }
    }
}

/// Fixes the gate rejected outside every model-mismatch run.
fn outliers(r: &ProcessReport) -> usize {
    r.gating
        .rejected
        .iter()
        .filter(|x| !r.model_mismatch.iter().any(|m| x.time_s >= m.start_s && x.time_s <= m.end_s))
        .count()
}

fn georeferencing(c: &mut Checks, g: &GeorefSummary) {
    let px = g.pixel_m;
    match g.retro_rms_horizontal_m {
        Some(rms) => {
            let figure = format!("{} m ({} px), {} sightings", number(rms), number(rms / px), g.retro_count);
            c.judge(GEOREF, "retroreflector residual, RMS", rms / px, figure, &RETRO_RESIDUAL_RMS);
        }
        None => c.push(
            GEOREF,
            "retroreflector residual, RMS",
            "no sighting".into(),
            RETRO_RESIDUAL_RMS.text(),
            Verdict::Warning,
        ),
    }
    match g.alignment.as_ref().and_then(|a| a.tie_rms_after_px.map(|after| (a, after))) {
        Some((a, after)) => {
            let before = a.tie_rms_before_px.map_or("–".to_string(), number);
            let ties = a.ties.len();
            let figure =
                format!("{before} → {} px RMS ({ties} tie point{})", number(after), if ties == 1 { "" } else { "s" });
            c.judge(GEOREF, "misregistration at tie points, before → after alignment", after, figure, &TIE_RMS_AFTER);
        }
        None => c.push(
            GEOREF,
            "misregistration at tie points, before → after alignment",
            "no tie point".into(),
            TIE_RMS_AFTER.text(),
            Verdict::Warning,
        ),
    }
    let holes: u64 = g.rows.iter().map(|r| r.hole_cells).sum();
    let cells: u64 = g.rows.iter().map(|r| r.hole_cells + r.defined_cells).sum();
    let fraction = if cells == 0 { f64::NAN } else { holes as f64 / cells as f64 };
    let figure = format!(
        "{holes} cells ({})",
        if cells == 0 { "no footprint".to_string() } else { format!("{:.3} %", 100.0 * fraction) }
    );
    c.judge(GEOREF, "holes in the footprints", fraction, figure, &HOLES);
    if g.rows.len() > 1 {
        let narrowest = g.coverage.iter().map(|p| p.min_width_m).fold(f64::INFINITY, f64::min);
        let gap_m2: f64 = g.coverage.iter().map(|p| p.gap_area_m2).sum();
        let value = if g.coverage.is_empty() { f64::NAN } else { narrowest };
        let figure = format!("narrowest overlap {} m; gaps {} m²", number(value), number(gap_m2));
        c.judge(GEOREF, "coverage of the patch (row overlaps)", value, figure, &OVERLAP_MIN_WIDTH);
    }
    if let Some(fit) = &g.calibration {
        let k = &fit.calibration;
        let values = [k.roll_rad, k.pitch_rad, k.yaw_rad, k.stamp_delay_s];
        let worst =
            values
                .iter()
                .zip(fit.sigma)
                .map(|(v, s)| (v / s).abs())
                .fold(0.0, |a: f64, b| if b.is_nan() { a } else { a.max(b) });
        let mut verdict = if worst > CALIBRATION_SIGNIFICANCE_SIGMA { Verdict::Warning } else { Verdict::Pass };
        let after = fit.remeasured.as_ref().and_then(|m| m.tie_rms_px);
        if fit.chosen && after.is_some_and(|t| TIE_RMS_AFTER.judge(t) == Verdict::Fail) {
            verdict = Verdict::Fail;
        }
        let figure = format!(
            "boresight {} / {} / {} mrad, delay {} ms; largest {}σ; {}",
            number(1e3 * k.roll_rad),
            number(1e3 * k.pitch_rad),
            number(1e3 * k.yaw_rad),
            number(1e3 * k.stamp_delay_s),
            number(worst),
            if fit.chosen { "taken" } else { "not taken" }
        );
        let limit = format!("pass: every component within {CALIBRATION_SIGNIFICANCE_SIGMA}σ of 0; fail: taken and tie points after it {}", "> 1 px");
        c.push(GEOREF, "scanner calibration (global boresight and delay)", figure, limit, verdict);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_judge_both_directions_and_nan_fails() {
        assert_eq!(SIGMA_HORIZONTAL_RMS.judge(0.05), Verdict::Pass);
        assert_eq!(SIGMA_HORIZONTAL_RMS.judge(0.3), Verdict::Warning);
        assert_eq!(SIGMA_HORIZONTAL_RMS.judge(0.6), Verdict::Fail);
        assert_eq!(SIGMA_HORIZONTAL_RMS.judge(f64::NAN), Verdict::Fail);
        assert_eq!(OVERLAP_MIN_WIDTH.judge(20.0), Verdict::Pass);
        assert_eq!(OVERLAP_MIN_WIDTH.judge(5.0), Verdict::Warning);
        assert_eq!(OVERLAP_MIN_WIDTH.judge(-13.9), Verdict::Fail);
        assert_eq!(SMOOTHED_ABOVE_FILTERED.judge(0.0), Verdict::Pass);
        assert_eq!(SMOOTHED_ABOVE_FILTERED.judge(1.0), Verdict::Fail);
        assert_eq!(TUNED_SIGMA_FACTOR.judge(40.0), Verdict::Warning);
        assert_eq!(SIGMA_HORIZONTAL_RMS.text(), "pass ≤ 0.1 m · warning ≤ 0.5 m");
        assert_eq!(NIS_IN_BAND.text(), "pass ≥ 90 % · warning ≥ 80 %");
    }
}
