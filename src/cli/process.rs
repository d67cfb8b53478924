//! `dovetail process TAPE --out DIR [--truth truth.parquet] [--csv] [--aid gnss,retro --survey retro.csv]`:
//! the trajectory stage —
//! forward error-state filter and RTS smoother over a tape — and a summary of what it wrote.
//! Must not: compute anything itself (`dovetail::smooth` does) or print errors (`main` does).

use std::path::PathBuf;

use anyhow::Context;

use crate::exit;
use crate::export::report::{report_json, write, write_figures, TapeReport};
use crate::smooth::{process, ProcessConfig, ProcessOptions, TrajectoryOutputs};

#[derive(Debug, clap::Args)]
#[command(after_help = "Writes into DIR: trajectory.parquet (trajectory.csv with --csv), \
trajectory.sbet, trajectory.smrmsg and trajectory.sbet.json (Applanix layout, GPS time), \
report.json and report.html with PNG plots (see shared/contracts/outputs.md).\n\nExit codes: 0 done; \
1 error (unreadable tape, failed filter step: the message names the stamp); 3 done with data loss \
(no GNSS at all, GNSS gaps bridged, fixes rejected by the gate, or tape messages lost).")]
pub struct ProcessArgs {
    /// The flight tape (MCAP).
    pub tape: PathBuf,
    /// Output folder (created if missing; files are replaced atomically).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// A truth table (truth.parquet or .csv) to compare against (errors and NEES in the report).
    #[arg(long, value_name = "FILE")]
    pub truth: Option<PathBuf>,
    /// Also write trajectory.csv.
    #[arg(long)]
    pub csv: bool,
    /// LASERNAV II parameter file (default: the built-in pipelines/lasernav-ii.toml figures).
    #[arg(long, value_name = "FILE")]
    pub lasernav: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Aiding, comma-separated: gnss (the tape's fixes), retro (retroreflector sightings as
    /// position fixes; needs --survey), none (the unaided INS). `--aid gnss,retro` combines.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "gnss", value_name = "AID")]
    pub aid: Vec<Aid>,
    /// Retroreflector survey CSV (tape contract) for `--aid retro`.
    #[arg(long, value_name = "FILE")]
    pub survey: Option<PathBuf>,
    /// DEM GeoTIFF of ellipsoidal heights for finding the sightings (default: the tape's flat
    /// terrain height).
    #[arg(long, value_name = "FILE")]
    pub dem: Option<PathBuf>,
    /// Noise and robustness figures to fix (TOML: `gnss_variance_scale`,
    /// `gnss_white_fraction`, `gnss_correlation_time_s`, `gyro_noise_scale`,
    /// `accel_noise_scale`, `self_tune`, `vertical_inputs`, `initial_from_data`,
    /// `initial_position_m`, `initial_velocity_mps`, `initial_height_m`, `mismatch_run`; at the
    /// top level or under `[model]`). A tuned figure given here is not tuned (docs/smoother.md).
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    /// Do not tune the noise figures from the tape (use the defaults or --model's).
    #[arg(long)]
    pub no_tune: bool,
    /// The navigation solution to correct: `solution` (the INS's own recorded solution) or
    /// `raw` (the raw IMU of `/ins/imu` mechanized by dovetail, the sensor errors estimated and
    /// the INS aligned in flight from the GNSS; the recorded solution seeds the start only).
    #[arg(long, value_enum, default_value = "solution", value_name = "SOURCE")]
    pub ins: Ins,
    /// Where `--ins raw` starts: `recorded` (the recorded INS solution's first epoch) or `gnss`
    /// (position and velocity from the first fixes, heading from their course — off by the crab
    /// angle —, roll and pitch levelled from the accelerometers); the passes align it in flight.
    #[arg(long, value_enum, default_value = "recorded", value_name = "SEED")]
    pub align: Align,
    /// Which IMU record `--ins raw` mechanizes: `auto` (the higher-rate raw topic
    /// `/ins/imu_raw` when the tape has it, at its own rate; else `/ins/imu`) or `ins-imu` (the
    /// `/ins/imu` means alone; the raw topic is not read).
    #[arg(long, value_enum, default_value = "auto", value_name = "RECORD")]
    pub imu: ImuRecord,
    /// The GNSS antenna from the IMU reference point, body FLU, m: `x,y,z` (instead of the
    /// tape's `dovetail.gnss` lever arm; needed where the tape has none).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_lever_arm, allow_hyphen_values = true)]
    pub lever_arm: Option<[f64; 3]>,
    /// Estimate the GNSS lever arm from the tape (three more states; the turns and banks
    /// observe it) about the configured one with a prior 1σ of 0.5 m per axis, or of
    /// `lever_arm_sigma_m` in --model; the estimate and its 1σ are in report.json `lever_arm`.
    #[arg(long)]
    pub estimate_lever_arm: bool,
    /// A topic of the tape under another name than the contract's: `STREAM=TOPIC`, repeatable;
    /// STREAM one of ins_imu, ins_fix, ins_velocity, gnss_fix, scanner_line, ins_imu_raw (the
    /// keys of a pipeline's `[topics]`), e.g. `--topic gnss_fix=/ublox/fix`.
    #[arg(long = "topic", value_name = "STREAM=TOPIC", value_parser = super::parse_topic)]
    pub topics: Vec<(String, String)>,
}

/// `x,y,z` in metres, each finite and within ±100.
fn parse_lever_arm(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{s:?}: {e}; give three numbers in metres, e.g. --lever-arm 0,0,1.2"))?;
    match v[..] {
        [x, y, z] if v.iter().all(|c| c.is_finite() && c.abs() <= 100.0) => Ok([x, y, z]),
        _ => Err(format!("{s:?}: give three finite numbers in metres within ±100, e.g. --lever-arm 0,0,1.2")),
    }
}

/// The first pass's start for `--align`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Align {
    Recorded,
    Gnss,
}

/// The IMU record for `--imu`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ImuRecord {
    Auto,
    InsImu,
}

/// The navigation solution for `--ins`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Ins {
    Solution,
    Raw,
}

/// One kind of aiding for `--aid`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Aid {
    Gnss,
    Retro,
    None,
}

pub fn run(a: &ProcessArgs) -> anyhow::Result<i32> {
    let mut config = ProcessConfig::default();
    if let Some(p) = &a.lasernav {
        config.lasernav = crate::ins::params::LasernavParams::load(p)?;
    }
    if a.aid.contains(&Aid::None) && a.aid.len() > 1 {
        anyhow::bail!("--aid none cannot be combined with other aiding (give e.g. --aid gnss,retro or --aid none)");
    }
    if let Some(p) = &a.model {
        let overrides = crate::smooth::tune::ModelOverrides::load(p)?;
        if let (Some(params), None) = (&overrides.params, &a.lasernav) {
            let dir = p.parent().unwrap_or(std::path::Path::new("."));
            config.lasernav = crate::ins::params::LasernavParams::load(&dir.join(params))?;
        }
        overrides.apply(&mut config);
    }
    if a.no_tune {
        config.self_tune = false;
    }
    if a.estimate_lever_arm {
        config.lever_arm_sigma_m = Some(config.lever_arm_sigma_m.unwrap_or(crate::smooth::DEFAULT_LEVER_ARM_SIGMA_M));
    }
    config.ins = match a.ins {
        Ins::Solution => crate::smooth::InsSource::Solution,
        Ins::Raw => crate::smooth::InsSource::Raw,
    };
    config.raw_alignment = match a.align {
        Align::Recorded => crate::smooth::raw::Alignment::Recorded,
        Align::Gnss => crate::smooth::raw::Alignment::Gnss,
    };
    config.raw_imu = match a.imu {
        ImuRecord::Auto => crate::smooth::raw::RawImu::Auto,
        ImuRecord::InsImu => crate::smooth::raw::RawImu::InsImu,
    };
    config.use_gnss = a.aid.contains(&Aid::Gnss);
    config.use_retro = a.aid.contains(&Aid::Retro);
    if config.use_retro && a.survey.is_none() {
        anyhow::bail!(
            "--aid retro needs the retroreflector survey: give --survey retro.csv (the survey CSV of the tape \
             contract, as `dovetail georef --survey` takes)"
        );
    }
    let options = ProcessOptions {
        tape: a.tape.clone(),
        out: a.out.clone(),
        truth: a.truth.clone(),
        outputs: TrajectoryOutputs { csv: a.csv, sbet: true },
        config,
        survey: a.survey.clone(),
        dem: a.dem.clone(),
        reproducible: false,
        lever_arm_flu_m: a.lever_arm,
        topics: super::topic_names(&a.topics),
    };
    let outcome = process(&options).with_context(|| format!("processing {}", a.tape.display()))?;
    for w in &outcome.warnings {
        tracing::warn!("{}: {w}", a.tape.display());
    }
    let report = TapeReport { trajectory: &outcome.report, georef: None };
    write_figures(&a.out, &outcome.figures)?;
    write(&a.out, &report, &outcome.figures)?;
    if a.json {
        // The same value as report.json, quality checks included.
        println!("{}", serde_json::to_string_pretty(&report_json(&report)?)?);
    } else {
        let r = &outcome.report;
        println!("processed {} into {}", a.tape.display(), a.out.display());
        println!(
            "  epochs {}, fixes applied {}, rejected {}, gaps {}",
            r.counts.epochs,
            r.counts.fixes_applied,
            r.counts.fixes_rejected,
            r.gaps.len()
        );
        if let Some(ra) = &r.retro_aiding {
            println!("  retroreflector sightings {}, applied {}, rejected {}", ra.sightings, ra.applied, ra.rejected);
        }
        if let Some(t) = &r.truth {
            let rms = &t.comparison.rms;
            println!("  vs truth: RMS e/n/u m {}, r/p/h deg {}", fmt3(&rms[..3]), fmt3(&rms[3..]));
            println!(
                "  NEES in 95% band: {:.3} of epochs (position and attitude), {:.3} (position), {:.3} (attitude)",
                t.nees.fraction_in_band, t.position_nees.fraction_in_band, t.attitude_nees.fraction_in_band
            );
        }
        for w in &outcome.warnings {
            println!("  warning: {w}");
        }
    }
    Ok(if outcome.data_loss { exit::DATA_LOSS } else { exit::SUCCESS })
}

fn fmt3(v: &[f64]) -> String {
    v.iter().map(|x| format!("{x:.4e}")).collect::<Vec<_>>().join(" ")
}
