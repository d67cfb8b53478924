//! `dovetail ins modes [--json]`: eigenvalues and periods of the LASERNAV II error model for a
//! stationary and a moving aircraft.
//!
//! Must not: compute anything itself — `dovetail::ins::modes` does.

use std::path::PathBuf;

use serde_json::json;

use crate::export::text::sci;
use crate::ins::modes::summarize;
use crate::ins::{ErrorModel, LasernavParams, NavPoint};

#[derive(Debug, clap::Subcommand)]
pub enum InsCommand {
    /// Eigenvalues and periods of the error model, stationary and moving.
    Modes {
        /// Latitude, degrees.
        #[arg(long, default_value_t = 35.0, allow_negative_numbers = true)]
        lat_deg: f64,
        /// Ground speed of the moving case, m/s (flying east).
        #[arg(long, default_value_t = 70.0)]
        speed_mps: f64,
        /// LASERNAV II parameter file (default: the committed pipelines/lasernav-ii.toml).
        #[arg(long)]
        params: Option<PathBuf>,
        /// JSON on stdout.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(c: &InsCommand) -> anyhow::Result<i32> {
    let InsCommand::Modes { lat_deg, speed_mps, params, json } = c;
    let params = match params {
        Some(p) => LasernavParams::load(p)?,
        None => LasernavParams::builtin(),
    };
    let model = ErrorModel::new(&params);
    let lat_rad = lat_deg.to_radians();
    let cases = [
        ("stationary", NavPoint { lat_rad, ..Default::default() }),
        ("moving-east", NavPoint { lat_rad, v_east_mps: *speed_mps, ..Default::default() }),
    ];
    let mut out = Vec::new();
    for (name, point) in cases {
        let s = summarize(&model.f(&point)?);
        out.push((name, point, s));
    }
    if *json {
        let v: Vec<_> = out
            .iter()
            .map(|(name, p, s)| json!({"case": name, "lat_deg": lat_deg, "v_east_mps": p.v_east_mps, "summary": s}))
            .collect();
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(crate::exit::SUCCESS);
    }
    for (name, p, s) in &out {
        println!("{name}: lat {lat_deg}°, v_E {} m/s", p.v_east_mps);
        for m in &s.modes {
            let period = m.period_s.map_or("-".to_string(), |t| format!("{:.3} min", t / 60.0));
            println!("  {}  {}j  {:>14}  {}", sci(m.real_per_s), sci(m.imag_radps), period, m.kind);
        }
        let f = |v: Option<f64>| v.map_or("-".into(), |x| format!("{x:.4}"));
        println!(
            "  Schuler period {} min, Foucault rate {} rad/s (Ω sin L = {}), Earth-rate period {} h, max |Re λ| {}\n",
            f(s.schuler_period_min),
            s.foucault_radps.map_or("-".into(), sci),
            sci(crate::ins::EARTH_RATE_RADPS * lat_rad.sin()),
            f(s.earth_rate_period_h),
            sci(s.max_real_per_s)
        );
    }
    Ok(crate::exit::SUCCESS)
}
