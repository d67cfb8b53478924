//! The LASERNAV II error model against closed forms: Schuler, Earth-rate and Foucault modes,
//! the sign-slip detector, free-inertial growth from one gyro bias, and `dovetail ins modes`.

use dovetail::ins::modes::summarize;
use dovetail::ins::state::*;
use dovetail::ins::{ErrorModel, LasernavParams, NavPoint, EARTH_RADIUS_M, EARTH_RATE_RADPS, GRAVITY_MPS2};
use dovetail::kf::discretize::transition;
use dovetail::kf::expm::Method;
use nalgebra::DVector;

fn model() -> ErrorModel {
    ErrorModel::new(&LasernavParams::builtin())
}

fn at_rest(lat_deg: f64) -> NavPoint {
    NavPoint { lat_rad: lat_deg.to_radians(), ..Default::default() }
}

#[test]
fn unaided_modes_match_closed_forms_at_rest_and_moving() {
    for (lat_deg, v_east) in [(0.0, 0.0), (35.0, 0.0), (60.0, 0.0), (35.0, 70.0)] {
        let p = NavPoint { v_east_mps: v_east, ..at_rest(lat_deg) };
        let s = summarize(&model().f(&p).unwrap());
        // No real non-zero eigenvalue: every |Re λ| at rounding level.
        assert!(s.max_real_per_s < 1e-12, "lat {lat_deg}: max |Re λ| = {}", s.max_real_per_s);
        // Closed form 2π/√(g/R₀) = 84.5659 min (g = 9.78049 m/s², R₀ = 6378.145 km).
        let schuler = s.schuler_period_min.unwrap();
        if v_east == 0.0 {
            assert!((schuler - 84.57).abs() < 0.05, "lat {lat_deg}: Schuler {schuler} min");
            // Earth-rate period 2π/Ω = 86164.1 s = 23.934 h.
            let earth = s.earth_rate_period_h.unwrap();
            assert!((earth - 23.93).abs() < 0.01, "lat {lat_deg}: Earth-rate {earth} h");
            // Foucault: the two Schuler pairs are ω_s ± Ω sin L.
            let foucault = s.foucault_radps.unwrap();
            let want = EARTH_RATE_RADPS * lat_deg.to_radians().sin();
            assert!((foucault - want).abs() < 1e-3 * EARTH_RATE_RADPS, "lat {lat_deg}: Foucault {foucault} vs {want}");
        } else {
            assert!((schuler - 84.57).abs() < 0.5, "moving: Schuler {schuler} min");
        }
    }
}

#[test]
fn a_sign_slip_in_the_tilt_acceleration_coupling_shows_as_a_real_pair() {
    let mut f = model().f(&at_rest(35.0)).unwrap();
    let correct = summarize(&f).max_real_per_s;
    f[(VN, PSI_E)] = -f[(VN, PSI_E)];
    f[(VE, PSI_N)] = -f[(VE, PSI_N)];
    let slipped = summarize(&f).max_real_per_s;
    // √(g/R₀) = 1.2383e-3 s⁻¹ (closed form with the briefing's constants).
    let want = (GRAVITY_MPS2 / EARTH_RADIUS_M).sqrt();
    assert!((slipped - want).abs() < 0.01 * want, "slipped model's real pair {slipped}, expected ±{want}");
    assert!(correct < 1e-12, "the committed model has |Re λ| = {correct}");
}

/// Position errors (north, east) in metres over 24 h of free inertial with one initial state.
fn free_inertial(lat_deg: f64, state: usize, value: f64) -> Vec<(f64, f64, f64)> {
    let p = at_rest(lat_deg);
    let f = model().f(&p).unwrap();
    let dt_s = 60.0;
    let phi = transition(&f, dt_s, Method::Pade).unwrap();
    let mut x = DVector::zeros(N12);
    x[state] = value;
    let (m_lat, m_lon) = dovetail::ins::model::metres_per_rad(p.lat_rad, 0.0);
    (1..=24 * 60)
        .map(|k| {
            x = &phi * &x;
            (k as f64 * dt_s, x[LAT] * m_lat, x[LON] * m_lon)
        })
        .collect()
}

#[test]
fn free_inertial_gyro_bias_growth_matches_closed_forms() {
    let eps = 0.004f64.to_radians() / 3600.0; // 0.004 °/h in rad/s
                                              // North gyro bias at the equator: the bias along Earth's axis drifts the platform about
                                              // that axis, δlon = ε t, so the east error grows without bound at R₀ ε = 445.2 m/h.
    let run = free_inertial(0.0, DRIFT_N, eps);
    let earth_period_s = std::f64::consts::TAU / EARTH_RATE_RADPS;
    let at_period =
        run.iter().min_by(|a, b| (a.0 - earth_period_s).abs().total_cmp(&(b.0 - earth_period_s).abs())).unwrap();
    let rate_m_per_h = at_period.2.abs() / (at_period.0 / 3600.0);
    let want = EARTH_RADIUS_M * eps * 3600.0;
    assert!((want - 445.2).abs() < 0.1);
    assert!((rate_m_per_h / want - 1.0).abs() < 0.10, "north bias: {rate_m_per_h:.1} m/h vs {want:.1}");
    // East gyro bias: bounded latitude error, amplitude R₀ ε / Ω = 1.697 km.
    let run = free_inertial(0.0, DRIFT_E, eps);
    let max_lat = run.iter().map(|r| r.1.abs()).fold(0.0, f64::max);
    let bound = EARTH_RADIUS_M * eps / EARTH_RATE_RADPS;
    assert!((bound - 1697.0).abs() < 1.0);
    eprintln!("east bias: max latitude error {max_lat:.0} m (R₀ε/Ω = {bound:.0} m); north bias: {rate_m_per_h:.1} m/h");
    // Closed form (stationary, equator): δlat = (ε/Ω) sin Ωt plus a Schuler ripple, so the
    // bounded latitude error has amplitude R₀ε/Ω.
    assert!((max_lat / bound - 1.0).abs() < 0.10, "east bias: max latitude error {max_lat:.0} m vs {bound:.0}");
    let late = run.iter().filter(|r| r.0 > 12.0 * 3600.0).map(|r| r.1.abs()).fold(0.0, f64::max);
    assert!(late < 1.1 * bound, "still bounded after 12 h: {late}");
}

#[test]
fn ins_modes_command_prints_both_cases() {
    let out = crate::support::run(&["ins", "modes", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v = crate::support::json_stdout(&out);
    let cases = v.as_array().unwrap();
    assert_eq!(cases.len(), 2);
    let schuler = cases[0]["summary"]["schuler_period_min"].as_f64().unwrap();
    assert!((schuler - 84.57).abs() < 0.05, "{schuler}");
}
