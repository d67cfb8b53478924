//! The retroreflector aiding loop (`--aid retro`): `config.retro_passes` times, detect the
//! sightings on the tape with the current trajectory (`georef::retro`,
//! `georef::find_sightings`), turn them into fixes (`smooth::aid`) and smooth again.
//! Must not: model a sighting (that is `aid`) or write files.

use super::aid::RetroFix;
use super::ingest::{GnssSetup, Ingested};
use super::report::{RetroAiding, RetroPass, RetroSighting};
use super::run::{smooth_epochs_aided, ProcessOptions, Smoothed};
use super::solution::Solution;
use super::SmoothError;

/// The smoothed solution as a pose source for georeferencing (vertical and tilt sigmas too).
pub fn trajectory_table(s: &Solution) -> crate::georef::TrajectoryTable {
    let p = &s.poses;
    crate::georef::TrajectoryTable {
        time_s: p.iter().map(|x| x.t.as_secs_f64()).collect(),
        position: p
            .iter()
            .map(|x| crate::geo::Geodetic::new(x.lat_rad.to_degrees(), x.lon_rad.to_degrees(), x.height_m))
            .collect(),
        enu_from_body: p.iter().map(|x| x.attitude()).collect(),
        sigma_up_m: p.iter().map(|x| x.sigma_enu_m[2]).collect(),
        sigma_tilt_rad: p.iter().map(|x| x.sigma_rph_rad[0].hypot(x.sigma_rph_rad[1])).collect(),
    }
}

/// Association gate of a detection pass, m: 10 m (the georef default) plus 3× the largest
/// horizontal 1σ of the trajectory, but below 0.45× the closest spacing of two surveyed points
/// (so a sighting cannot be given to the wrong one) and never below 10 m.
pub(crate) fn retro_gate_m(s: &Solution, survey: &[crate::georef::retro::SurveyPoint]) -> f64 {
    let sigma = s.poses.iter().map(|p| p.sigma_enu_m[0].hypot(p.sigma_enu_m[1])).fold(0.0, f64::max);
    let ecef: Vec<_> = survey.iter().map(|p| p.position.to_ecef()).collect();
    let mut spacing = f64::INFINITY;
    for (i, a) in ecef.iter().enumerate() {
        for b in &ecef[i + 1..] {
            spacing = spacing.min(((a.x_m - b.x_m).powi(2) + (a.y_m - b.y_m).powi(2) + (a.z_m - b.z_m).powi(2)).sqrt());
        }
    }
    (10.0 + 3.0 * sigma).min(0.45 * spacing).max(10.0)
}

/// The sightings as fixes: the survey point by id, the ray of the fractional sample.
pub fn retro_fixes(
    sightings: &[crate::georef::retro::Sighting],
    survey: &[crate::georef::retro::SurveyPoint],
    scanner: &crate::georef::ScannerGeometry,
) -> Vec<RetroFix> {
    sightings
        .iter()
        .filter_map(|s| {
            let sp = survey.iter().find(|p| p.id == s.id)?;
            let ray = scanner.ray_in_body(s.sample);
            Some(RetroFix {
                t: crate::time::UtcNs::from_secs_f64(s.time_s),
                id: s.id,
                survey_lat_rad: sp.position.lat_deg.to_radians(),
                survey_lon_rad: sp.position.lon_deg.to_radians(),
                survey_height_m: sp.position.height_m,
                survey_sigma_horizontal_m: sp.sigma_horizontal_m,
                survey_sigma_vertical_m: sp.sigma_vertical_m,
                ray_flu: [ray.x, ray.y, ray.z],
                scanner_lever_arm_flu_m: [
                    scanner.lever_arm_in_body_m.x,
                    scanner.lever_arm_in_body_m.y,
                    scanner.lever_arm_in_body_m.z,
                ],
                sigma_ground_en_m: [s.sigma_e_m, s.sigma_n_m],
            })
        })
        .collect()
}

/// The retroreflector aiding: `config.retro_passes` times, detect the sightings with the
/// current trajectory (`georef::find_sightings`), then smooth again with them as fixes. Returns
/// the last smoothing, the report section, and a warning when no sighting could be applied.
pub fn retro_passes(
    options: &ProcessOptions,
    gnss: &GnssSetup,
    ing: &Ingested,
    survey: &[crate::georef::retro::SurveyPoint],
    first: Smoothed,
) -> Result<(Smoothed, RetroAiding, Option<String>), SmoothError> {
    let config = &options.config;
    let err = |e: String| SmoothError::Retro(e);
    let read = crate::tape::ReadOptions { topics: options.topics.clone(), ..crate::tape::ReadOptions::default() };
    let tape = crate::tape::Tape::open(&options.tape, &read)?;
    let terrain =
        crate::georef::terrain::tape_terrain(&tape, options.dem.as_deref()).map_err(|e| err(e.to_string()))?;
    drop(tape);
    let mut sm = first;
    let mut passes = Vec::new();
    let mut used: Vec<RetroFix> = Vec::new();
    for pass in 1..=config.retro_passes.max(1) {
        let table = trajectory_table(&sm.solution);
        let gate_m = retro_gate_m(&sm.solution, survey);
        let opts = crate::georef::SightingOptions {
            gate_m,
            has_sigmas: true,
            topics: options.topics.clone(),
            ..Default::default()
        };
        let (sightings, scanner) =
            crate::georef::find_sightings(&options.tape, &table, terrain.as_ref(), survey, &opts)
                .map_err(|e| err(format!("finding the sightings: {e}")))?;
        let fixes = retro_fixes(&sightings, survey, &scanner);
        passes.push(RetroPass { pass, association_gate_m: gate_m, sightings: fixes.len() });
        if fixes.is_empty() {
            break;
        }
        sm = smooth_epochs_aided(&sm.config.clone(), gnss, &ing.epochs, &ing.fixes, &fixes)?;
        used = fixes;
    }
    let fixes = used;
    let inn = &sm.forward.retro_innovations;
    let applied = inn.iter().filter(|i| i.accepted).count();
    let warning = if fixes.is_empty() {
        Some(format!(
            "retroreflector aiding: no sighting of the {} surveyed retroreflectors on the tape; the trajectory \
             has no retroreflector fix",
            survey.len()
        ))
    } else if applied == 0 {
        Some(format!("retroreflector aiding: all {} sightings were rejected by the χ² gate", fixes.len()))
    } else {
        None
    };
    let list = inn
        .iter()
        .map(|i| RetroSighting {
            id: fixes[i.fix as usize].id,
            time_s: i.time_s,
            innovation_north_east_m: [i.innovation_m[0], i.innovation_m[1]],
            sigma_north_east_m: [i.sigma_m[0], i.sigma_m[1]],
            nis: i.nis,
            accepted: i.accepted,
        })
        .collect();
    let nis_mean = (!inn.is_empty()).then(|| inn.iter().map(|i| i.nis).sum::<f64>() / inn.len() as f64);
    let v = RetroAiding {
        passes,
        gate_nis: sm.forward.retro_gate,
        sightings: fixes.len(),
        applied,
        rejected: inn.iter().filter(|i| !i.accepted).count(),
        unusable: sm.forward.retro_unusable,
        nis_mean,
        note: "each sighting: the ground point of its ray with the INS pose minus the surveyed point, north and east (docs/smoother.md)",
        fixes: list,
    };
    Ok((sm, v, warning))
}
