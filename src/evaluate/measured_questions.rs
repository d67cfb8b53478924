//! Questions 1 (type of navaids), 4 (the model of each navaid), 5 (geodetic position on the
//! tape) and 6 (INS tilts for motion compensation): the covariance study beside the simulated
//! flights, the smoother runs and the georeferencing variants.
//!
//! Must not: run anything; every sentence is formatted from the figures it is given.

use super::flights::{Flight, Smoothed};
use super::georef_runs::GeorefFigures;
use super::report::{m1, m2, Cell, Requirement, Section, Table};
use super::study_facts::StudyFacts;
use crate::export::plot::{LinePlot, Series};
use crate::export::qc::Verdict;
use crate::navaid::retro::slant_range_sigma_m;
use crate::navaid::vordme::NMI_M;
use crate::study::Navaid;

/// A navaid of question 1: its study case and, where the simulator flies it, its smoothed run.
pub struct NavaidRun<'a> {
    pub navaid: Navaid,
    pub interval_s: Option<u32>,
    pub run: Option<&'a Smoothed>,
    /// Why it was not simulated (VOR/DME).
    pub not_simulated: Option<&'static str>,
}

/// Question 1: the error of each navaid and mix against the requirement.
pub fn navaids(s: &StudyFacts, req: &Requirement, runs: &[NavaidRun], flights: &[Flight]) -> Section {
    let mut sec = Section::new(
        1,
        "navaids",
        "Type of navaids (and mixes)",
        "TYPE of external nav aids (and/or mixes) to use for position corrections.",
    );
    let (spec, briefing) = s.spec_and_briefing();
    let limit = req.cross_track_sigma_max_m;
    let mut t = Table::new(
        "Position error per navaid: covariance study (radial 1σ, m) and simulated flights (cross-track, m)",
        &[
            "navaid",
            "fix interval",
            &format!("study 1σ ({spec})"),
            &format!("study 1σ ({briefing})"),
            &format!("tilt 1σ ({spec}), ′"),
            "simulated cross-track RMS",
            "simulated max |cross-track|",
            "verdict",
        ],
    );
    let mut passing = Vec::new();
    for r in runs {
        let p_spec = s.position_m(spec, r.navaid, r.interval_s);
        let p_brief = s.position_m(briefing, r.navaid, r.interval_s);
        let measured = r.run.map(|x| x.cross_track);
        // Both must meet it: the 4-hour study (the drift a short flight cannot show) and the
        // simulated flight (real sensor errors, correlated GNSS); the worse one is judged.
        let judged = match (p_spec, measured.map(|m| m.rms_m)) {
            (Some(a), Some(b)) => Some(a.max(b)),
            (a, b) => a.or(b),
        };
        let verdict = judged.map_or(Verdict::Fail, |v| req.verdict(v));
        if verdict == Verdict::Pass {
            passing.push(r.navaid.slug());
        }
        let key = format!("{}{}", r.navaid.slug(), r.interval_s.map_or(String::new(), |t| format!(".{t}s")));
        if let Some(v) = p_spec {
            sec.figure(format!("study_position_m.{spec}.{key}"), v);
        }
        if let Some(v) = p_brief {
            sec.figure(format!("study_position_m.{briefing}.{key}"), v);
        }
        if let Some(m) = measured {
            sec.figure(format!("simulated_cross_track_rms_m.{}", r.navaid.slug()), m.rms_m);
        }
        t.rows.push(vec![
            Cell::text(r.navaid.label()),
            Cell::text(r.interval_s.map_or("–".into(), super::report::interval_label)),
            Cell::num(p_spec, 2),
            Cell::num(p_brief, 2),
            Cell::num(s.tilt_arcmin(spec, r.navaid, r.interval_s), 2),
            r.run.map_or(Cell::text(r.not_simulated.unwrap_or("–")), |x| Cell::num(Some(x.cross_track.rms_m), 3)),
            Cell::num(measured.map(|m| m.max_abs_m), 3),
            Cell::Verdict(verdict),
        ]);
    }
    let measured = |n: Navaid| runs.iter().find(|r| r.navaid == n).and_then(|r| r.run).map(|r| r.cross_track.rms_m);
    sec.answer = format!(
        "Against σ ≤ {limit:.1} m ({} m overlap, {}σ), the simulated flights give post-processed DGPS {} m, real-time \
         DGPS {} m, GPS {} m, retroreflectors alone {} m and the INS alone {} m cross-track RMS; meeting it in both \
         the flights and the 4-hour study: {}. VOR/DME at its best (every {} s) leaves {} m in the study.",
        req.overlap_m,
        req.sigma_factor,
        m2(measured(Navaid::DgpsPostprocessed)),
        m2(measured(Navaid::DgpsRealtime)),
        m2(measured(Navaid::Gps)),
        m2(measured(Navaid::Retroreflector)),
        m1(measured(Navaid::None)),
        if passing.is_empty() { "none".to_string() } else { passing.join(", ") },
        s.intervals_s.first().copied().unwrap_or(0),
        m1(s.intervals_s.first().and_then(|&t| s.position_m(spec, Navaid::VorDme, Some(t)))),
    );
    sec.verdict = if passing.is_empty() { Verdict::Fail } else { Verdict::Pass };
    let flight = flights.first();
    sec.method = format!(
        "Study: the covariance analysis of {} over the 4-hour mission (radial 1σ, an upper bound on the cross-track \
         1σ). Simulated: the flight `{}` ({} rows of the evaluation plan, wind {} m/s, gusts {} m/s) smoothed by \
         `dovetail process` with each aiding, its cross-track error against the truth sampled once a second on \
         the rows; a navaid passes when both the study and the flight meet the requirement (the worse is \
         judged). VOR/DME is not simulated: the \
         simulator has no VOR/DME receiver and the smoother no VOR/DME measurement, so its row is the study's.",
        s.study_path.display(),
        flight.map_or("–", |f| f.label.as_str()),
        flight.map_or(0, |f| f.rows_s.len()),
        flight.map_or(0.0, |f| f.wind.wind_speed_mps),
        flight.map_or(0.0, |f| f.wind.gust_sigma_mps),
    );
    sec.tables.push(t);
    sec.notes.push(format!(
        "The simulated flights are short (minutes, not the study's 4 hours), so the INS-only and retroreflector \
         figures are the start of the drift the study shows at hours 3–4 (and the flight sights a retroreflector \
         every 500 m, about every 7 s); the GNSS figures are steady state. Mixes: \
         VOR/DME + retroreflector equals retroreflector alone within {:.1} % in the study at every interval.",
        mix_difference_percent(s, spec)
    ));
    for r in runs.iter().filter_map(|r| r.run) {
        sec.commands.push(r.command.clone());
    }
    sec.commands.push(s.command());
    sec
}

fn mix_difference_percent(s: &StudyFacts, variant: &str) -> f64 {
    s.intervals_s
        .iter()
        .filter_map(|&t| {
            let a = s.position_m(variant, Navaid::Retroreflector, Some(t))?;
            let b = s.position_m(variant, Navaid::VorDmeAndRetroreflector, Some(t))?;
            Some(100.0 * (b / a - 1.0).abs())
        })
        .fold(0.0, f64::max)
}

/// Question 4: each navaid's model; the retroreflector's σ_R against altitude and depression,
/// checked against the simulated sightings.
pub fn navaid_models(s: &StudyFacts, checks: &[&GeorefFigures]) -> Section {
    let mut sec = Section::new(
        4,
        "navaid-models",
        "Model for each navaid",
        "MODEL for each nav aid (especially for fixes from surveyed retroreflector).",
    );
    let r = &s.config.retroreflector;
    let ft = 0.3048;
    let sigma_h = r.sigma_height_ft * ft;
    let sigma_phi = (r.sigma_scanner_mrad * 1e-3).hypot((r.sigma_ins_tilt_arcmin / 60.0).to_radians());
    let heights_ft = [250.0, 500.0, 1000.0, 2000.0];
    let depressions_deg = [20.0, 30.0, 45.0, 60.0, 75.0, 90.0];
    let mut header = vec!["altitude".to_string()];
    header.extend(depressions_deg.iter().map(|d| format!("φ = {d}°")));
    let h: Vec<&str> = header.iter().map(String::as_str).collect();
    let mut t = Table::new(
        &format!(
            "σ_R (m) = csc φ √(σ_h² + h² cot² φ σ_φ²), σ_h = {} ft, σ_φ = {:.2} mrad",
            r.sigma_height_ft,
            sigma_phi * 1e3
        ),
        &h,
    );
    let mut plot = LinePlot {
        title: "Retroreflector range 1σ versus depression angle".into(),
        x_label: "depression angle φ, °".into(),
        y_label: "σ_R, m".into(),
        series: Vec::new(),
        log_y: false,
    };
    for &hf in &heights_ft {
        let sigma = |d: f64| slant_range_sigma_m(hf * ft, f64::to_radians(d), sigma_h, sigma_phi).ok();
        let mut row = vec![Cell::text(format!("{hf} ft"))];
        row.extend(depressions_deg.iter().map(|&d| Cell::num(sigma(d), 2)));
        t.rows.push(row);
        let points = (10..=90).step_by(2).filter_map(|d| sigma(f64::from(d)).map(|v| (f64::from(d), v))).collect();
        plot.series.push(Series { label: format!("h = {hf} ft"), points });
    }
    let at45 = s.results.retro_sigma_m;
    sec.figure("retro_sigma_range_m.500ft.45deg", at45);
    sec.figure("retro_sigma_range2_over_2sigma_h2", at45 * at45 / (2.0 * sigma_h * sigma_h));
    let (check, checked) = sighting_check(&mut sec, checks, sigma_h, sigma_phi, r.height_ft * ft);
    let models = other_models(s);
    let ins_check = checked.iter().find(|c| c.0 == "baro-height");
    sec.answer = format!(
        "The retroreflector fix is R = h csc φ with σ_R² = csc²φ (σ_h² + h² cot²φ σ_φ²): {at45:.2} m at the briefing's \
         500 ft and 45° (σ_R² = {:.3} σ_h², the briefing's ≈ 2σ_h²), growing fast at shallow angles; on the \
         simulated flight, ranged from the INS's baro-inertial height, the sightings' range error is {} m RMS against \
         the model's σ_R of {} m.",
        at45 * at45 / (sigma_h * sigma_h),
        m2(ins_check.map(|c| c.1)),
        m2(ins_check.map(|c| c.2)),
    );
    sec.verdict = match ins_check {
        Some(c) if c.1 <= 2.0 * c.2 => Verdict::Pass,
        Some(_) => Verdict::Warning,
        None => Verdict::Fail,
    };
    sec.method = "σ_R from the csc/cot model (dovetail::navaid::retro, the study's retroreflector fix); the sightings \
                  are the discs `dovetail georef` fits on the gust flight's tape, each with its depression angle and \
                  range R = h csc φ from the trajectory against the range to its surveyed point; `baro-height` is \
                  the smoothed trajectory with the unaided INS's baro-inertial height (the briefing's case: the \
                  height from a barometer), `smoothed` the DGPS-smoothed trajectory."
        .into();
    sec.tables.extend([t, check, models]);
    sec.plot("sigma-range", "σ_R versus depression angle at four altitudes (csc/cot model)".into(), plot);
    for g in checks {
        sec.commands.push(g.command.clone());
    }
    sec
}

/// The csc/cot model against the sightings of each georeferencing run: (table, per run the
/// variant, range error RMS, model σ_R RMS, normalized RMS).
#[allow(clippy::type_complexity)]
fn sighting_check(
    sec: &mut Section,
    checks: &[&GeorefFigures],
    sigma_h: f64,
    sigma_phi: f64,
    height_m: f64,
) -> (Table, Vec<(&'static str, f64, f64, Option<f64>)>) {
    let mut check = Table::new(
        "The model against the simulated sightings (range R = h csc φ from the trajectory vs the surveyed point)",
        &[
            "trajectory",
            "sightings",
            "φ range, °",
            "range error RMS, m",
            "σ_R RMS, m",
            "normalized RMS",
            "σ_R (20 ft baro) RMS, m",
        ],
    );
    let mut checked = Vec::new();
    for g in checks.iter().filter(|g| !g.ranges.is_empty()) {
        let n = g.ranges.len() as f64;
        let rms = |f: &dyn Fn(&(f64, f64, f64)) -> f64| (g.ranges.iter().map(|x| f(x).powi(2)).sum::<f64>() / n).sqrt();
        let (lo, hi) = g.ranges.iter().fold((90.0f64, 0.0f64), |(a, b), x| (a.min(x.0), b.max(x.0)));
        let baro = rms(&|x| slant_range_sigma_m(height_m, x.0.to_radians(), sigma_h, sigma_phi).unwrap_or(f64::NAN));
        let err = rms(&|x| x.1);
        checked.push((g.variant, err, baro, g.range_normalized_rms));
        sec.figure(format!("sightings_range_error_rms_m.{}", g.variant), err);
        check.rows.push(vec![
            Cell::text(g.variant),
            Cell::Num(n, 0),
            Cell::text(format!("{lo:.1}–{hi:.1}")),
            Cell::Num(err, 2),
            Cell::Num(rms(&|x| x.2), 2),
            Cell::num(g.range_normalized_rms, 2),
            Cell::Num(baro, 2),
        ]);
    }
    (check, checked)
}

/// The VOR/DME, GPS and DGPS models of the study file.
fn other_models(s: &StudyFacts) -> Table {
    let ft = 0.3048;
    let mut models = Table::new("The other navaid models (the study file's figures)", &["navaid", "model", "1σ"]);
    let v = &s.config.vordme;
    let g = &s.config.gnss;
    models.rows.extend([
        vec![
            Cell::text("VOR/DME"),
            Cell::text(format!(
                "range along the radial, bearing across it (σ = d · σ_bearing), station {} km N, {} km E of the patch",
                v.station_north_km, v.station_east_km
            )),
            Cell::text(format!(
                "DME {} nmi ({:.0} m), VOR {}°",
                v.dme_sigma_nmi,
                v.dme_sigma_nmi * NMI_M,
                v.bearing_sigma_deg
            )),
        ],
        vec![
            Cell::text("GPS"),
            Cell::text("position fix, isotropic"),
            Cell::text(format!("{} ft ({:.2} m)", g.gps_sigma_ft, g.gps_sigma_ft * ft)),
        ],
        vec![
            Cell::text("DGPS real-time"),
            Cell::text("position fix, isotropic"),
            Cell::text(format!("{} m", g.dgps_realtime_sigma_m)),
        ],
        vec![
            Cell::text("DGPS post-processed"),
            Cell::text("position fix, isotropic"),
            Cell::text(format!("{} m", g.dgps_postprocessed_sigma_m)),
        ],
    ]);
    models
}

/// A row of the georeferencing tables of questions 5 and 6.
fn georef_row(label: &str, g: &GeorefFigures) -> Vec<Cell> {
    vec![
        Cell::text(label),
        Cell::text(g.flight.as_str()),
        Cell::Num(g.sightings as f64, 0),
        Cell::num(g.absolute_rms_m, 2),
        Cell::num(g.row_misregistration_rms_px, 2),
        Cell::text(format!("{} / {}", g.ties, m2(g.tie_rms_px))),
        Cell::num(g.min_overlap_m, 1),
        Cell::Num(g.gap_area_m2, 0),
    ]
}

const GEOREF_HEADER: [&str; 8] = [
    "pose source",
    "flight",
    "sightings",
    "absolute error RMS, m",
    "row-to-row misregistration RMS, px",
    "ties / tie RMS, px",
    "min overlap, m",
    "gap area, m²",
];

/// Question 5: georeferenced with and without the recorded geodetic position.
pub fn geodetic_position(variants: &[(&str, &GeorefFigures)], pixel_m: f64, req: &Requirement) -> Section {
    let mut sec = Section::new(
        5,
        "geodetic-position",
        "Geodetic position on the sensor tape — any benefit?",
        "Whether absolute geodetic position info should be stored on mag tape of sensor record (any benefits?).",
    );
    let mut t = Table::new(&format!("Unaligned strips ({pixel_m} m pixels)"), &GEOREF_HEADER);
    for (label, g) in variants {
        t.rows.push(georef_row(label, g));
        record(&mut sec, g);
    }
    let find = |v: &str| variants.iter().find(|(_, g)| g.variant == v).map(|(_, g)| *g);
    let (with, without, starts) = (find("smoothed"), find("ins-relative"), find("position-at-row-starts"));
    let abs = |g: Option<&GeorefFigures>| g.and_then(|g| g.absolute_rms_m);
    let mis = |g: Option<&GeorefFigures>| g.and_then(|g| g.row_misregistration_rms_px);
    let benefit = abs(without).zip(abs(with)).map(|(a, b)| a / b.max(1e-6));
    sec.answer = format!(
        "Yes: with the recorded geodetic position (smoothed DGPS) the retroreflectors land {} m from their survey and \
         adjacent rows misregister by {} px; with only the INS's relative motion {} m and {} px, and with the \
         position recorded only at row starts {} m and {} px — the recorded position is {}× better in absolute terms.",
        m2(abs(with)),
        m2(mis(with)),
        m1(abs(without)),
        m1(mis(without)),
        m1(abs(starts)),
        m1(mis(starts)),
        m1(benefit),
    );
    sec.verdict = match abs(with) {
        Some(a) if a <= req.cross_track_sigma_max_m && benefit.is_some_and(|b| b > 2.0) => Verdict::Pass,
        Some(_) => Verdict::Warning,
        None => Verdict::Fail,
    };
    sec.method = "The gust flight's tape georeferenced (no alignment) with three pose sources built from its \
                  smoothed DGPS and unaided-INS trajectories: the smoothed trajectory (position recorded); the \
                  INS alone (relative motion from take-off); the INS moved onto the smoothed position at each row's \
                  first epoch (position recorded once per row). Absolute error: the sightings' distance from their \
                  surveyed points; misregistration: the difference of adjacent rows' mean residuals, and the \
                  distance between the two rows' positions of a target both see (tie)."
        .into();
    sec.tables.push(t);
    for (_, g) in variants {
        sec.commands.push(g.command.clone());
    }
    sec
}

fn record(sec: &mut Section, g: &GeorefFigures) {
    let key = format!("{}.{}", g.flight, g.variant);
    if let Some(v) = g.absolute_rms_m {
        sec.figure(format!("absolute_rms_m.{key}"), v);
    }
    if let Some(v) = g.row_misregistration_rms_px {
        sec.figure(format!("row_misregistration_rms_px.{key}"), v);
    }
}

/// Question 6: no attitude, the raw INS attitude, the smoothed attitude; smooth and gusty.
pub fn motion_compensation(variants: &[(&str, &GeorefFigures)], pixel_m: f64, smooth_flight: &str) -> Section {
    let mut sec = Section::new(
        6,
        "motion-compensation",
        "INS tilts for motion compensation?",
        "Whether INS-derived tilts or ATTITUDE info can be used for sensor MOTION COMPENSATION.",
    );
    let mut t =
        Table::new(&format!("Unaligned strips ({pixel_m} m pixels), position from the smoothed DGPS"), &GEOREF_HEADER);
    for (label, g) in variants {
        t.rows.push(georef_row(label, g));
        record(&mut sec, g);
    }
    let get = |flight_smooth: bool, v: &str| {
        variants
            .iter()
            .find(|(_, g)| g.variant == v && (g.flight == smooth_flight) == flight_smooth)
            .and_then(|(_, g)| g.absolute_rms_m)
    };
    let mis = |flight_smooth: bool, v: &str| {
        variants
            .iter()
            .find(|(_, g)| g.variant == v && (g.flight == smooth_flight) == flight_smooth)
            .and_then(|(_, g)| g.row_misregistration_rms_px)
    };
    sec.answer = format!(
        "Yes: in gusts the strips land {} m RMS from the survey with no attitude (nadir assumed), {} m with the raw INS \
         attitude and {} m with the smoothed attitude ({} / {} / {} px row to row); on a smooth flight {} / {} / {} m — \
         the raw INS tilts already remove nearly all of the motion.",
        m1(get(false, "no-attitude")),
        m2(get(false, "raw-ins-attitude")),
        m2(get(false, "smoothed")),
        m1(mis(false, "no-attitude")),
        m2(mis(false, "raw-ins-attitude")),
        m2(mis(false, "smoothed")),
        m1(get(true, "no-attitude")),
        m2(get(true, "raw-ins-attitude")),
        m2(get(true, "smoothed")),
    );
    let raw = get(false, "raw-ins-attitude");
    let none = get(false, "no-attitude");
    sec.verdict = match (raw, none) {
        (Some(r), Some(n)) if r < 0.5 * n => Verdict::Pass,
        (Some(_), Some(_)) => Verdict::Warning,
        _ => Verdict::Fail,
    };
    sec.method = "Each flight's tape georeferenced (no alignment) with the smoothed DGPS position and three \
                  attitudes: level with the course over ground as heading (no INS attitude: the nadir assumption), \
                  the unaided INS's roll, pitch and heading (the raw tilts), and the smoothed attitude."
        .into();
    sec.tables.push(t);
    sec.notes.push(
        "Without attitude the angle of attack alone (the body's pitch above the flight path) moves every line \
         h·tan α along track, in opposite directions on the alternating rows, and the crab into the wind turns the \
         scan line."
            .into(),
    );
    for (_, g) in variants {
        sec.commands.push(g.command.clone());
    }
    sec
}
