//! Questions 2 (rate of fixes) and 3 (the LASERNAV II model), and the disagreements with the
//! briefing's tables: answered from the covariance study and the model's modes
//! ([`StudyFacts`]), with the simulated standalone-GPS flight as the measured side of the
//! briefing's caveat on correlated fixes.
//!
//! Must not: run anything; every sentence is formatted from the figures it is given.

use super::report::{interval_label, m1, m2, Cell, Requirement, Section, Table};
use super::study_facts::{StudyFacts, RAD_TO_ARCMIN};
use crate::export::plot::{LinePlot, Series};
use crate::export::qc::Verdict;
use crate::ins::state::{N12, NAMES};
use crate::study::report::{BRIEFING_NO_FIX_TILT_ARCMIN, BRIEFING_POSITION_M, BRIEFING_TILT_ARCMIN};
use crate::study::Navaid;

/// A small number as `6.225e-7`.
fn sci3(v: f64) -> String {
    format!("{v:.3e}")
}

const FIX_NAVAIDS: [Navaid; 3] = [Navaid::VorDme, Navaid::Retroreflector, Navaid::VorDmeAndRetroreflector];

/// The measured side of the correlated-fix caveat: a simulated standalone-GPS flight.
pub struct CorrelatedGps {
    pub cross_track_rms_m: f64,
    pub correlation_time_s: f64,
}

/// Question 2: error versus fix interval, the slowest rate that meets the requirement.
pub fn fix_rate(s: &StudyFacts, req: &Requirement, gps: Option<&CorrelatedGps>) -> Section {
    let mut sec = Section::new(2, "fix-rate", "Rate of fixes", "RATE of external nav aid use.");
    let limit = req.cross_track_sigma_max_m;
    let mut header: Vec<String> = vec!["navaid".into(), "INS variant".into()];
    header.extend(s.intervals_s.iter().map(|&t| format!("every {}", interval_label(t))));
    header.push("slowest meeting σ ≤ requirement".into());
    let h: Vec<&str> = header.iter().map(String::as_str).collect();
    let mut table = Table::new("Maximum steady-state position 1σ (radial, m) versus fix interval", &h);
    let mut plot = LinePlot {
        title: "Position 1σ versus fix interval".into(),
        x_label: "fix interval, min".into(),
        y_label: "max steady-state position 1σ, m".into(),
        series: Vec::new(),
        log_y: true,
    };
    for variant in &s.variants {
        for navaid in FIX_NAVAIDS {
            let mut row = vec![Cell::text(navaid.label()), Cell::text(variant.as_str())];
            let mut points = Vec::new();
            for &t in &s.intervals_s {
                let p = s.position_m(variant, navaid, Some(t));
                row.push(Cell::num(p, 1));
                if let Some(p) = p {
                    points.push((f64::from(t) / 60.0, p));
                    sec.figure(format!("position_m.{variant}.{}.{t}s", navaid.slug()), p);
                }
            }
            let slowest = s.slowest_meeting(variant, navaid, limit);
            row.push(Cell::text(slowest.map_or("none".into(), interval_label)));
            if let Some(t) = slowest {
                sec.figure(format!("slowest_interval_s.{variant}.{}", navaid.slug()), f64::from(t));
            }
            table.rows.push(row);
            if navaid != Navaid::VorDmeAndRetroreflector {
                plot.series.push(Series { label: format!("{} ({variant})", navaid.slug()), points });
            }
        }
    }
    let t_max = s.intervals_s.iter().copied().max().unwrap_or(1);
    plot.series.push(Series {
        label: format!("requirement {limit:.1} m"),
        points: vec![(0.0, limit), (f64::from(t_max) / 60.0, limit)],
    });
    let gnss_t = s.gnss_interval_s();
    let (spec, briefing) = s.spec_and_briefing();
    let gps_study = s.position_m(spec, Navaid::Gps, Some(gnss_t));
    if let Some(g) = gps_study {
        sec.figure(format!("position_m.{spec}.gps.{gnss_t}s"), g);
    }
    let retro_spec = s.slowest_meeting(spec, Navaid::Retroreflector, limit);
    let retro_brief = s.slowest_meeting(briefing, Navaid::Retroreflector, limit);
    let vor_spec = s.slowest_meeting(spec, Navaid::VorDme, limit);
    let vor_best = s.intervals_s.first().and_then(|&t| s.position_m(spec, Navaid::VorDme, Some(t)));
    let say = |t: Option<u32>| {
        t.map_or("at no interval studied".to_string(), |t| {
            format!("when they come every {} or faster", interval_label(t))
        })
    };
    sec.answer = format!(
        "Retroreflector fixes keep σ ≤ {limit:.1} m {} with the specified gyro noise ({spec}) and {} with the \
         briefing's reading ({briefing}); VOR/DME meets it {} (best {} m, every {}); GPS every {gnss_t} s gives {} m.",
        say(retro_spec),
        say(retro_brief),
        say(vor_spec),
        m1(vor_best),
        s.intervals_s.first().map_or("–".into(), |&t| interval_label(t)),
        m2(gps_study),
    );
    sec.verdict = match (retro_spec, retro_brief) {
        (Some(_), _) => Verdict::Pass,
        (None, Some(_)) => Verdict::Warning,
        (None, None) => Verdict::Fail,
    };
    sec.method = format!(
        "Covariance study of {} (LASERNAV II of {}): every case over the {} h mission, the position figure the \
         largest sawtooth peak (predicted radial 1σ just before a fix) in hours {}–{}. Every fix is treated as \
         independent of the one before.",
        s.study_path.display(),
        s.lasernav_path.display(),
        s.config.mission.duration_h,
        s.config.report.steady_state_from_h,
        s.config.report.steady_state_to_h
    );
    sec.tables.push(table);
    sec.plot(
        "position",
        format!("Largest steady-state position 1σ versus fix interval (log scale); the requirement {limit:.1} m"),
        plot,
    );
    sec.notes.push(
        "Briefing (footnotes 2 and 11): \"VOR/DME fixes may be correlated over short time intervals (e.g., 14 and \
         35 sec.) and therefore violate assumption of independent measurements\"; the study, like the briefing, \
         treats every fix as independent, so its short-interval figures are a lower bound."
            .into(),
    );
    if let (Some(g), Some(study)) = (gps, gps_study) {
        sec.figure("simulated_gps_cross_track_rms_m", g.cross_track_rms_m);
        sec.notes.push(format!(
            "Measured on a simulated flight: standalone GPS every 1 s whose error is correlated over τ = {:.0} s ({:.0} \
             fixes per correlation time) leaves a cross-track error of {:.2} m RMS after smoothing, {:.1}× the \
             study's {:.2} m for independent fixes of the same σ — correlated fixes add far less information than \
             their count says.",
            g.correlation_time_s,
            g.correlation_time_s / f64::from(gnss_t.max(1)),
            g.cross_track_rms_m,
            g.cross_track_rms_m / study,
            study
        ));
    }
    sec.commands.push(s.command());
    sec
}

/// Question 3: the model's states, parameters and units, its periods, the two ARW readings.
pub fn model(s: &StudyFacts) -> Section {
    let mut sec = Section::new(
        3,
        "model",
        "LASERNAV II model structure, parameters and units",
        "LASERNAV II model STRUCTURE, PARAMETERS, and UNITS.",
    );
    let (states, budget) = state_and_budget_tables(s);
    let hours = |w: Option<f64>| w.filter(|w| *w > 0.0).map(|w| 2.0 * std::f64::consts::PI / w / 3600.0);
    let mut periods = Table::new(
        &format!("Periods of the model at {}° latitude", s.config.mission.latitude_deg),
        &["case", "Schuler, min", "Earth rate, h", "Foucault, h", "max |Re λ|, 1/s"],
    );
    for (name, m) in [("parked", &s.modes_stationary), ("flying east", &s.modes_moving)] {
        periods.rows.push(vec![
            Cell::text(name),
            Cell::num(m.schuler_period_min, 2),
            Cell::num(m.earth_rate_period_h, 2),
            Cell::num(hours(m.foucault_radps), 1),
            Cell::text(sci3(m.max_real_per_s)),
        ]);
    }
    let (spec, briefing) = s.spec_and_briefing();
    let arw = s.params.arw_rad_per_rs()[0];
    let deviation = |variant: &str| -> Option<f64> {
        let (_, want) = BRIEFING_POSITION_M.iter().find(|(n, _)| *n == Navaid::Retroreflector)?;
        let mut worst: Option<f64> = None;
        for (t, w) in s.intervals_s.iter().zip(want) {
            let got = s.position_m(variant, Navaid::Retroreflector, Some(*t))?;
            let d = (got / w - 1.0).abs();
            worst = Some(worst.map_or(d, |x: f64| x.max(d)));
        }
        worst
    };
    let worst_ratio = |variant: &str| -> Option<f64> {
        let (_, want) = BRIEFING_POSITION_M.iter().find(|(n, _)| *n == Navaid::Retroreflector)?;
        s.intervals_s
            .iter()
            .zip(want)
            .map(|(t, w)| s.position_m(variant, Navaid::Retroreflector, Some(*t)).map(|g| g / w))
            .try_fold(0.0f64, |a, r| r.map(|r| a.max(r)))
    };
    let mut readings = Table::new(
        "The two readings of the angle random walk (x and y gyros)",
        &["variant", "ARW, rad/√s", "retro row vs briefing: worst deviation, %", "within the briefing's ±20 %"],
    );
    for v in &s.variants {
        let scale = s
            .config
            .ins
            .variants
            .iter()
            .find(|x| &x.name == v)
            .map_or(1.0, |x| crate::study::run::arw_scale(x.arw_reading));
        let dev = deviation(v);
        sec.figure(format!("arw_rad_per_rs.{v}"), arw * scale);
        if let Some(d) = dev {
            sec.figure(format!("retro_row_worst_deviation.{v}"), d);
        }
        readings.rows.push(vec![
            Cell::text(v.as_str()),
            Cell::text(sci3(arw * scale)),
            Cell::num(dev.map(|d| 100.0 * d), 1),
            Cell::text(if dev.is_some_and(|d| d <= 0.2) { "yes" } else { "no" }),
        ]);
    }
    let m = &s.modes_stationary;
    if let Some(v) = m.schuler_period_min {
        sec.figure("schuler_period_min", v);
    }
    if let Some(v) = m.earth_rate_period_h {
        sec.figure("earth_rate_period_h", v);
    }
    if let Some(v) = hours(m.foucault_radps) {
        sec.figure("foucault_period_h", v);
    }
    sec.answer = format!(
        "The briefing's 12 error states in SI units, with a Schuler period of {} min, an Earth-rate period of {} h \
         and a Foucault period of {} h at {}°; the angle random walk as specified ({}, {} rad/√s) gives up to {}× \
         the briefing's retroreflector row, while 1/60 of it ({}, the √h-read-as-h slip) reproduces the row \
         within {} %.",
        m2(m.schuler_period_min),
        m2(m.earth_rate_period_h),
        m1(hours(m.foucault_radps)),
        s.config.mission.latitude_deg,
        spec,
        sci3(arw),
        m1(worst_ratio(spec)),
        briefing,
        m1(deviation(briefing).map(|d| 100.0 * d)),
    );
    sec.verdict = if deviation(briefing).is_some_and(|d| d <= 0.2) { Verdict::Pass } else { Verdict::Warning };
    sec.method = "The 12-state linear error model of docs/lasernav.md (dovetail::ins), its eigenvalues classified \
                  as `dovetail ins modes` does, and the study's retroreflector row in both ARW readings."
        .into();
    sec.tables.extend([states, budget, periods, readings]);
    sec.notes.push(
        "The specification's reading is the physically correct model; the briefing's reading is kept only because it \
         reproduces the briefing's table (docs/study.md)."
            .into(),
    );
    sec.commands.push(format!(
        "dovetail ins modes --lat-deg {} --speed-mps {} --params {}",
        s.config.mission.latitude_deg,
        s.config.mission.speed_mps,
        s.lasernav_path.display()
    ));
    sec.commands.push(s.command());
    sec
}

/// The 12 states with units and aligned 1σ, and the error budget.
fn state_and_budget_tables(s: &StudyFacts) -> (Table, Table) {
    let symbols = ["λ (δlat)", "ϕ (δlon)", "V_N", "V_GE", "ψ_E", "ψ_N", "ψ_A", "D_E", "D_N", "D_A", "E_E", "E_N"];
    let mut states = Table::new(
        "The 12 error states (the briefing's \"SPECIFYING STATE VARIABLES FOR THE MODEL\")",
        &["x", "symbol", "name", "unit (SI)", "1σ after the ground alignment", "source"],
    );
    for (i, (name, unit)) in NAMES.iter().take(N12).enumerate() {
        let p0 = s.results.p0_sigma.get(i).copied();
        states.rows.push(vec![
            Cell::text(format!("x{}", i + 1)),
            Cell::text(symbols[i]),
            Cell::text(*name),
            Cell::text(*unit),
            Cell::text(p0.map_or("–".into(), crate::export::text::sci)),
            Cell::text("briefing state list; P0 from the budget below, aligned as docs/study.md says"),
        ]);
    }
    let mut budget = Table::new(
        &format!("Error budget (1σ) of {} — units in the names", s.lasernav_path.display()),
        &["parameter", "value"],
    );
    for (name, value) in s.params.entries() {
        budget.rows.push(vec![Cell::text(name), Cell::Num(value, 5)]);
    }
    (states, budget)
}

/// Where our numbers disagree with the briefing's: the VOR/DME row and the tilt table.
pub fn disagreements(s: &StudyFacts) -> Section {
    let mut sec = Section::new(9, "disagreements", "Where our numbers disagree with the briefing's, and why", "");
    let (spec, briefing) = s.spec_and_briefing();
    let mut vor = Table::new(
        "VOR/DME row: maximum steady-state position 1σ, m",
        &["interval", "ours (spec)", "ours (briefing reading)", "briefing", "difference (briefing reading), %"],
    );
    let want = BRIEFING_POSITION_M.iter().find(|(n, _)| *n == Navaid::VorDme).map(|(_, v)| *v);
    let (mut within, mut worst) = (0, 0.0f64);
    for (i, &t) in s.intervals_s.iter().enumerate() {
        let ours = s.position_m(briefing, Navaid::VorDme, Some(t));
        let theirs = want.and_then(|w| w.get(i).copied());
        let diff = ours.zip(theirs).map(|(o, b)| 100.0 * (o / b - 1.0));
        if let Some(d) = diff {
            within += usize::from(d.abs() <= 20.0);
            worst = worst.max(d.abs());
            sec.figure(format!("vordme_difference_percent.{t}s"), d);
        }
        vor.rows.push(vec![
            Cell::text(interval_label(t)),
            Cell::num(s.position_m(spec, Navaid::VorDme, Some(t)), 1),
            Cell::num(ours, 1),
            Cell::num(theirs, 0),
            Cell::num(diff, 0),
        ]);
    }
    let mut tilt = Table::new(
        "Tilt table: maximum level-tilt 1σ over the mission, arcmin",
        &["navaid", "interval", "ours (spec)", "ours (briefing reading)", "briefing"],
    );
    let mut max_with_fix = 0.0f64;
    for navaid in FIX_NAVAIDS {
        let theirs = BRIEFING_TILT_ARCMIN.iter().find(|(n, _)| *n == navaid).map(|(_, v)| *v);
        for (i, &t) in s.intervals_s.iter().enumerate() {
            let (a, b) = (s.tilt_arcmin(spec, navaid, Some(t)), s.tilt_arcmin(briefing, navaid, Some(t)));
            max_with_fix = max_with_fix.max(a.unwrap_or(0.0)).max(b.unwrap_or(0.0));
            tilt.rows.push(vec![
                Cell::text(navaid.slug()),
                Cell::text(interval_label(t)),
                Cell::num(a, 2),
                Cell::num(b, 2),
                Cell::num(theirs.and_then(|v| v.get(i).copied()), 2),
            ]);
        }
    }
    let no_fix = s.tilt_arcmin(spec, Navaid::None, None);
    tilt.rows.push(vec![
        Cell::text("none"),
        Cell::text("–"),
        Cell::num(no_fix, 2),
        Cell::num(s.tilt_arcmin(briefing, Navaid::None, None), 2),
        Cell::Num(BRIEFING_NO_FIX_TILT_ARCMIN, 2),
    ]);
    let briefing_max = BRIEFING_TILT_ARCMIN.iter().flat_map(|(_, v)| v.iter().copied()).fold(0.0, f64::max);
    let azimuth_end = s.case(spec, Navaid::None, None).map(|c| c.summary.azimuth_end_rad * RAD_TO_ARCMIN);
    sec.figure("vordme_intervals_within_20_percent", within as f64);
    sec.figure("vordme_worst_difference_percent", worst);
    sec.figure("tilt_max_with_fixes_arcmin", max_with_fix);
    if let Some(v) = no_fix {
        sec.figure("tilt_no_fix_arcmin", v);
    }
    sec.answer = format!(
        "Our VOR/DME row (briefing reading) is within ±20 % of the briefing's at {within} of {} intervals and up to \
         {worst:.0} % off at the long ones; our level tilt with fixes never exceeds {max_with_fix:.2}′ (no fixes: {}′), \
         where the briefing shows up to {briefing_max}′ with fixes, above its own {BRIEFING_NO_FIX_TILT_ARCMIN}′ \
         without.",
        s.intervals_s.len(),
        m2(no_fix),
    );
    sec.verdict = Verdict::Warning;
    sec.method = "The same study as questions 1 and 2, compared entry by entry with the briefing's two tables \
                  (the briefing's numbers are shown beside ours as \"briefing\"; docs/study.md gives the full \
                  analysis)."
        .into();
    sec.tables.extend([vor, tilt]);
    sec.notes.extend([
        "VOR/DME: with honest 1σ figures (DME 0.1 nmi = ICAO's 0.2 nmi at 95 %, VOR 1°) the short intervals are \
         information-limited and match; the long ones are limited by a single fix's 185 m DME range error plus the \
         drift between fixes, and come out 1.3–3.3× the briefing's. No justified station, σ or fix-window set-up \
         reproduces all six entries (docs/study.md, \"The VOR/DME row\")."
            .to_string(),
        "Tilt: a Kalman update never increases the covariance, so with fixes the tilt 1σ can never exceed the no-fix \
         one (checked at every step of every case by the study's tests). The briefing's larger tilts with fixes point \
         to a suboptimal filter judged against a different truth model, correlated fixes treated as white, or \
         azimuth read as tilt (docs/study.md, \"The tilt table\")."
            .to_string(),
        format!(
            "The briefing's no-fix 2.8′ is close to our no-fix azimuth 1σ after the mission ({}′), not to our level tilt.",
            m2(azimuth_end)
        ),
    ]);
    sec.commands.push(s.command());
    sec.commands.push("scripts/vordme-sweep.sh 0.1 1.0 0 12   # the committed VOR/DME set-up".into());
    sec
}
