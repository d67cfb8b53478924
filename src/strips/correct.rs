//! The correction of a tape's rows before they are rasterized, from the retroreflector
//! sightings of pass one: the per-row alignment ([`super::align`]), the global boresight and
//! stamp-delay calibration beside it ([`super::calibrate`]), and, where the calibration is
//! taken, its refinement on the blobs measured again with it; then the lines are georeferenced
//! with the calibrated scanner and stamps, pass one's footprints follow, and the rows keep no
//! correction of their own.
//! Must not: see pixels, write a file, or change the sightings it was given (retro.csv keeps
//! the independent, uncorrected sightings).

use super::align::{align, Alignment, RowCorrection};
use super::calibrate::{choose, CalibrationFit, Evidence, Remeasured, RowModel};
use super::footprints::Footprints;
use super::run::{AlignModel, GeorefOptions};
use super::StripsError;
use crate::georef::retro::{Sighting, SightingContext, SurveyPoint};
use crate::georef::{LineGeoreferencer, PoseSource, ScannerGeometry, TapeLayout};
use crate::tape::ScannerConfig;

/// Times at most a global calibration is refined on the blobs measured again with it.
const CALIBRATION_REFINEMENTS: usize = 3;

/// What the correction starts from: pass one's layout and sightings, seen with the recorded
/// scanner.
pub struct Uncorrected<'a> {
    pub recorded: &'a ScannerConfig,
    pub georef: &'a LineGeoreferencer<'a>,
    pub poses: &'a dyn PoseSource,
    pub layout: &'a TapeLayout,
    pub survey: &'a [SurveyPoint],
    pub sightings: &'a [Sighting],
    pub opts: &'a GeorefOptions,
}

/// The corrected rows.
pub struct Corrected {
    /// The per-row alignment (when enabled and there is a survey).
    pub alignment: Option<Alignment>,
    /// The global calibration fitted beside it (unless the model is `rows`), and whether it was
    /// taken.
    pub calibration: Option<CalibrationFit>,
    /// Per row, the correction of its ground points (identity where the calibration was taken).
    pub corrections: Vec<RowCorrection>,
    /// The footprints of the rows moved by their corrections (the line boxes not yet).
    pub footprints: Footprints,
    /// Where the calibration was taken: the calibrated scanner and line stamps.
    pub calibrated: Option<(ScannerGeometry, Vec<f64>)>,
}

impl Uncorrected<'_> {
    /// The mean horizontal σ of the survey, m.
    fn sigma_survey_m(&self) -> f64 {
        self.survey.iter().map(|s| s.sigma_horizontal_m).sum::<f64>() / self.survey.len().max(1) as f64
    }

    /// Aligns the rows whose pass-one `footprints` these are, fits the global calibration beside
    /// them, and takes it where the evidence favours it.
    pub fn correct(&self, footprints: Footprints) -> Result<Corrected, StripsError> {
        let opts = self.opts;
        let centres = footprints.centres(&self.layout.rows);
        let sigma_survey_m = self.sigma_survey_m();
        let alignment = (opts.align && !self.survey.is_empty())
            .then(|| align(&centres, self.sightings, sigma_survey_m, opts.pixel_m));
        let corrections: Vec<RowCorrection> = match &alignment {
            Some(a) => a.corrections.clone(),
            None => centres.iter().map(|c| RowCorrection::identity(c.0, c.1, c.2)).collect(),
        };
        let mut calibration = match &alignment {
            Some(a) if opts.model != AlignModel::Rows => self.calibrate(a, sigma_survey_m)?,
            _ => None,
        };
        if let Some(a) = &alignment {
            log_alignment(a);
        }
        let calibrated = match calibration.as_mut().filter(|c| c.chosen) {
            Some(fit) => Some(self.refine(fit, sigma_survey_m)?),
            None => None,
        };
        let (corrections, mut footprints) = match &calibrated {
            Some((scanner, stamps_s)) => {
                let georef = LineGeoreferencer { scanner, ..*self.georef };
                let footprints = Footprints::of(&georef, self.poses, stamps_s, &self.layout.rows)?;
                let identity = footprints
                    .centres(&self.layout.rows)
                    .into_iter()
                    .map(|(row, east_m, north_m)| RowCorrection::identity(row, east_m, north_m))
                    .collect();
                (identity, footprints)
            }
            None => (corrections, footprints),
        };
        if let Some(fit) = &calibration {
            log_calibration(fit);
        }
        footprints.correct(&corrections);
        Ok(Corrected { alignment, calibration, corrections, footprints, calibrated })
    }

    /// The global calibration beside the per-row alignment `a`, compared with it.
    fn calibrate(&self, a: &Alignment, sigma_survey_m: f64) -> Result<Option<CalibrationFit>, StripsError> {
        let seen = |c: &&RowCorrection| self.sightings.iter().any(|s| s.row == c.row);
        let unknowns = a.corrections.iter().filter(seen).map(|c| 2 + usize::from(c.rotation_estimated)).sum();
        let evidence = Evidence { sightings: self.sightings, sigma_survey_m, pixel_m: self.opts.pixel_m };
        let rows = RowModel { corrections: &a.corrections, unknowns };
        let fit = choose(self.georef, self.recorded, self.poses, &evidence, &rows)?;
        Ok(fit.map(|mut fit| {
            fit.chosen |= self.opts.model == AlignModel::Global;
            fit
        }))
    }

    /// Refines a taken calibration: the blobs measured again with it and the fit repeated on
    /// them (the model is linearized about the calibration so far), until a step is negligible
    /// (then measured once more) or [`CALIBRATION_REFINEMENTS`] were made. Returns the
    /// calibrated scanner and line stamps.
    fn refine(
        &self,
        fit: &mut CalibrationFit,
        sigma_survey_m: f64,
    ) -> Result<(ScannerGeometry, Vec<f64>), StripsError> {
        let (recorded, opts) = (self.recorded, self.opts);
        let mut total = fit.calibration;
        let mut settled = false;
        let (again, scanner, stamps) = loop {
            let scanner = total.scanner(recorded);
            let stamps: Vec<f64> = self.layout.stamps_s.iter().map(|t| t - total.stamp_delay_s).collect();
            let g = LineGeoreferencer { scanner: &scanner, ..*self.georef };
            let again = SightingContext::new(&g, self.poses, &stamps, self.survey, &opts.sighting_options())
                .measure_blobs(self.layout)?;
            let step = match settled || fit.refinements == CALIBRATION_REFINEMENTS {
                true => None,
                false => {
                    let evidence = Evidence { sightings: &again, sigma_survey_m, pixel_m: opts.pixel_m };
                    let rows = RowModel { corrections: &[], unknowns: 0 };
                    choose(&g, &total.config(recorded), self.poses, &evidence, &rows)?
                }
            };
            let Some(step) = step else { break (again, scanner, stamps) };
            total = total.plus(&step.calibration);
            fit.refinements += 1;
            (fit.sigma, fit.tie_rms_after_px, fit.tie_max_after_px) =
                (step.sigma, step.tie_rms_after_px, step.tie_max_after_px);
            (fit.anchor_rms_after_m, fit.rejected) = (step.anchor_rms_after_m, step.rejected);
            // A negligible step: measured once more with it, and done.
            settled = step.calibration.is_negligible();
        };
        fit.calibration = total;
        fit.remeasured = Some(Remeasured::of(&again, opts.pixel_m));
        Ok((scanner, stamps))
    }
}

fn log_alignment(a: &Alignment) {
    let px = |v: Option<f64>| v.map_or("–".to_string(), |v| format!("{v:.3}"));
    tracing::info!(
        anchors = a.anchors,
        ties = a.ties.len(),
        "per-row alignment: misregistration at the ties {} px → {} px",
        px(a.tie_rms_before_px),
        px(a.tie_rms_after_px)
    );
}

fn log_calibration(fit: &CalibrationFit) {
    let c = fit.calibration;
    tracing::info!(
        taken = fit.chosen,
        "global calibration: roll {:.3}, pitch {:.3}, yaw {:.3} mrad, stamp delay {:.2} ms; \
         information criterion {:.1} (global) vs {:.1} (per row)",
        1e3 * c.roll_rad,
        1e3 * c.pitch_rad,
        1e3 * c.yaw_rad,
        1e3 * c.stamp_delay_s,
        fit.bic_global,
        fit.bic_rows
    );
}
