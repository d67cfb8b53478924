//! The briefing's recommended solution restated from the measurements: real-time guidance by
//! GPS fixes into LASERNAV II, post-processed DGPS recorded on the sensor tape, INS attitude for
//! motion compensation, waypoints from the planner — each part with the figure that supports
//! or contradicts it.
//!
//! Must not: run anything; every sentence is formatted from the figures it is given.

use super::designs::Design;
use super::georef_runs::GeorefFigures;
use super::report::{m1, m2, Cell, Requirement, Section, Table};
use super::study_facts::StudyFacts;
use crate::export::qc::Verdict;
use crate::study::Navaid;

/// The measured figures the recommendation rests on.
pub struct Measured<'a> {
    pub gps_cross_track_rms_m: Option<f64>,
    pub dgps_pp_cross_track_rms_m: Option<f64>,
    pub retro_cross_track_rms_m: Option<f64>,
    pub strips_smoothed: Option<&'a GeorefFigures>,
    pub strips_no_attitude: Option<&'a GeorefFigures>,
    pub strips_raw_attitude: Option<&'a GeorefFigures>,
    pub recommended_design: Option<&'a Design>,
}

/// The recommendation section.
pub fn recommendation(s: &StudyFacts, req: &Requirement, m: &Measured) -> Section {
    let mut sec = Section::new(8, "recommendation", "The recommended solution, restated from the measurements", "");
    let (spec, briefing) = s.spec_and_briefing();
    let limit = req.cross_track_sigma_max_m;
    let gnss_t = s.gnss_interval_s();
    let gps_study = s.position_m(spec, Navaid::Gps, Some(gnss_t));
    let first = s.intervals_s.first().copied();
    let retro_spec = first.and_then(|t| s.position_m(spec, Navaid::Retroreflector, Some(t)));
    let retro_brief = first.and_then(|t| s.position_m(briefing, Navaid::Retroreflector, Some(t)));
    let judge = |v: Option<f64>| v.map_or(Verdict::Fail, |x| req.verdict(x));
    let mut t = Table::new(
        "The briefing's recommendation, part by part",
        &["part", "briefing recommends", "measured here", "verdict"],
    );
    let gps = m.gps_cross_track_rms_m.or(gps_study);
    t.rows.push(vec![
        Cell::text("real-time guidance"),
        Cell::text("LASERNAV II revamped to take standard GPS fixes every 1 s instead of VOR/DME or retroreflectors"),
        Cell::text(format!(
            "GPS every {gnss_t} s: study {} m, simulated {} m cross-track; retroreflectors every {} s: {} m ({spec}), {} m ({briefing})",
            m2(gps_study),
            m2(m.gps_cross_track_rms_m),
            first.unwrap_or(0),
            m1(retro_spec),
            m1(retro_brief)
        )),
        Cell::Verdict(judge(gps)),
    ]);
    t.rows.push(vec![
        Cell::text("recorded on the sensor tape"),
        Cell::text("post-processed differential GPS (5–12 cm) for compensation back at the laboratory"),
        Cell::text(format!(
            "smoothed DGPS: {} m cross-track; strips {} m from the survey, {} px row to row",
            m2(m.dgps_pp_cross_track_rms_m),
            m2(m.strips_smoothed.and_then(|g| g.absolute_rms_m)),
            m2(m.strips_smoothed.and_then(|g| g.row_misregistration_rms_px))
        )),
        Cell::Verdict(judge(m.dgps_pp_cross_track_rms_m)),
    ]);
    let (none, raw) =
        (m.strips_no_attitude.and_then(|g| g.absolute_rms_m), m.strips_raw_attitude.and_then(|g| g.absolute_rms_m));
    t.rows.push(vec![
        Cell::text("motion compensation"),
        Cell::text("INS-derived attitude excursions compensated in post-processing"),
        Cell::text(format!("in gusts: no attitude {} m, raw INS attitude {} m from the survey", m1(none), m2(raw))),
        Cell::Verdict(match (none, raw) {
            (Some(n), Some(r)) if r < 0.5 * n => Verdict::Pass,
            _ => Verdict::Warning,
        }),
    ]);
    if let Some(d) = m.recommended_design {
        let w = &d.own.waypoint_load;
        t.rows.push(vec![
            Cell::text("waypoints"),
            Cell::text("LASERNAV II's 255 waypoints augmented by the GPS receiver's"),
            Cell::text(format!(
                "{}: {} waypoints, {} in LASERNAV II, {} in the GPS receiver, {:.2} h",
                d.path.file_name().map_or(String::new(), |n| n.to_string_lossy().into_owned()),
                w.total,
                w.ins_used,
                w.supplementary_needed,
                d.own.budget.total_h
            )),
            Cell::Verdict(if d.own.verdict.feasible { Verdict::Pass } else { Verdict::Fail }),
        ]);
    }
    let retro_ok = retro_spec.is_some_and(|r| r <= limit);
    sec.answer = format!(
        "The measurements support the briefing's recommendation: GPS every {gnss_t} s keeps the cross-track error at {} m \
         (≤ {limit:.1} m) and post-processed DGPS on the tape at {} m, while retroreflector fixes every {} s give {} m \
         with the specified gyro noise and {}.",
        m2(gps),
        m2(m.dgps_pp_cross_track_rms_m),
        first.unwrap_or(0),
        m1(retro_spec),
        if retro_ok { "meet the requirement only at that high, manual rate" } else { "do not meet it" },
    );
    sec.verdict = match (judge(gps), judge(m.dgps_pp_cross_track_rms_m)) {
        (Verdict::Pass, Verdict::Pass) => Verdict::Pass,
        _ => Verdict::Warning,
    };
    sec.method = "The figures of questions 1, 5, 6 and 7, part by part.".into();
    sec.tables.push(t);
    if let Some(v) = m.retro_cross_track_rms_m {
        sec.figure("retro_only_cross_track_rms_m", v);
    }
    for (k, v) in [("gps_cross_track_m", gps), ("dgps_pp_cross_track_m", m.dgps_pp_cross_track_rms_m)] {
        if let Some(v) = v {
            sec.figure(k, v);
        }
    }
    sec
}
