//! Command-line interface: one file per subcommand (the mcap CLI's `commands/<cmd>.rs`).
//!
//! [`main`] parses the arguments, sets up logging, runs one command and maps its outcome to an
//! exit code — the only place where errors are printed. Must not: compute anything itself.

use clap::{Parser, Subcommand, ValueEnum};

use crate::exit;

/// clap's parser for a [`crate::choice::Choice`]: its names as the possible values (listed in
/// `--help` and in the error for any other).
pub fn choice<T: crate::choice::Choice + Clone + Send + Sync>() -> impl clap::builder::TypedValueParser<Value = T> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(T::ALL.iter().map(|(_, n)| *n))
        .map(|name| T::from_name(&name).expect("clap accepts only the listed names"))
}

pub(crate) mod compare;
pub(crate) mod evaluate;
pub(crate) mod georef;
pub(crate) mod import;
pub(crate) mod ins;
pub(crate) mod inspect;
pub(crate) mod kf;
pub(crate) mod plan;
pub(crate) mod process;
pub(crate) mod run;
pub(crate) mod simulate;
pub(crate) mod slurm;
pub(crate) mod study;

#[derive(Debug, Parser)]
#[command(
    name = "dovetail",
    version,
    about = "Post-processing of airborne survey flight tapes",
    long_about = "dovetail turns airborne survey flight tapes (INS, differential GPS and line-scanner \
data in MCAP) into smoothed trajectories and georeferenced strips that dovetail with their \
neighbours, and carries the validated Kalman filter toolkit, the LASERNAV II models and the \
mission planner behind them.\n\nExit codes: 0 success, 1 error, 2 bad usage, 3 finished with data \
loss (rows skipped, gaps bridged, tapes failed).",
    after_help = "Run `dovetail <command> --help` for the options of one command."
)]
pub struct Cli {
    /// How log lines on stderr are written: human text, or one JSON object per line.
    #[arg(long, value_enum, default_value_t = LogFormat::Text, global = true)]
    pub log_format: LogFormat,
    /// More detail in the log (-v info, -vv debug); warnings are always shown.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    #[command(subcommand)]
    pub command: Command,
}

/// Format of the log on stderr.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LogFormat {
    Text,
    Json,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// The validated Kalman filter toolkit (the briefing's PC package, rebuilt).
    #[command(subcommand)]
    Kf(kf::KfCommand),
    /// The LASERNAV II error model: its modes (eigenvalues and periods).
    #[command(subcommand)]
    Ins(ins::InsCommand),
    /// The covariance trade study: position and tilt error versus navaid and fix interval.
    Study(study::StudyArgs),
    /// The mission planner: rows, waypoints, markers and time budget for a survey patch.
    Plan(plan::PlanArgs),
    /// Inspect a flight tape: channels, rates, gaps, metadata and every problem found.
    Inspect(inspect::InspectArgs),
    /// Build a tape from an IMU CSV, GNSS (CSV or NMEA GGA) and an optional INS solution CSV.
    Import(import::ImportArgs),
    /// Simulate a survey flight with known truth: tape, truth table, survey and plan.
    Simulate(simulate::SimulateArgs),
    /// Post-process a tape: forward filter + RTS smoother → trajectory, SBET, report.
    Process(process::ProcessArgs),
    /// Compare a trajectory with the truth: RMS and max errors per component.
    Compare(compare::CompareArgs),
    /// Georeference a tape's scan lines into strips, retroreflector report, mosaic and coverage.
    Georef(georef::GeorefArgs),
    /// Answer the briefing's seven design questions by measurement: evaluation.json, .md, .html.
    Evaluate(evaluate::EvaluateArgs),
    /// Run a pipeline file over its tapes: idempotent, resumable, tapes in parallel.
    Run(run::RunArgs),
    /// Write (and submit) a Slurm job array running a pipeline over a list of tapes.
    Slurm(slurm::SlurmArgs),
}

/// `STREAM=TOPIC` with a known stream key and a non-empty topic.
pub fn parse_topic(s: &str) -> Result<(String, String), String> {
    const KEYS: [&str; 6] = ["ins_imu", "ins_fix", "ins_velocity", "gnss_fix", "scanner_line", "ins_imu_raw"];
    let (key, topic) =
        s.split_once('=').ok_or_else(|| format!("{s:?}: give STREAM=TOPIC, e.g. gnss_fix=/ublox/fix"))?;
    if !KEYS.contains(&key) {
        return Err(format!("{key:?} is not a stream; give one of {}", KEYS.join(", ")));
    }
    if topic.trim().is_empty() {
        return Err(format!("{s:?}: the topic is empty"));
    }
    Ok((key.to_string(), topic.to_string()))
}

/// The reader's topic names: the contract's, with the `--topic` renames.
pub fn topic_names(renames: &[(String, String)]) -> crate::tape::TopicNames {
    let mut t = crate::pipeline::config::Topics::default();
    for (key, topic) in renames {
        let slot = match key.as_str() {
            "ins_imu" => &mut t.ins_imu,
            "ins_fix" => &mut t.ins_fix,
            "ins_velocity" => &mut t.ins_velocity,
            "gnss_fix" => &mut t.gnss_fix,
            "scanner_line" => &mut t.scanner_line,
            _ => &mut t.ins_imu_raw,
        };
        *slot = Some(topic.clone());
    }
    t.names()
}

fn init_logging(format: LogFormat, verbose: u8) {
    let level = match verbose {
        0 => "warn",
        1 => "info",
        _ => "debug",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_env("DOVETAIL_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    let builder = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr);
    let _ = match format {
        LogFormat::Text => builder.with_target(false).try_init(),
        LogFormat::Json => builder.json().try_init(),
    };
}

/// Runs the command line; returns the process exit code.
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() { exit::USAGE } else { exit::SUCCESS };
        }
    };
    init_logging(cli.log_format, cli.verbose);
    let outcome = match &cli.command {
        Command::Kf(c) => kf::run(c),
        Command::Ins(c) => ins::run(c),
        Command::Study(a) => study::run(a),
        Command::Plan(a) => plan::run(a),
        Command::Inspect(a) => inspect::run(a),
        Command::Import(a) => import::run(a),
        Command::Simulate(a) => simulate::run(a),
        Command::Process(a) => process::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Georef(a) => georef::run(a),
        Command::Evaluate(a) => evaluate::run(a),
        Command::Run(a) => run::run(a),
        Command::Slurm(a) => slurm::run(a),
    };
    match outcome {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", chain_message(&e));
            exit::ERROR
        }
    }
}

/// The error and its causes, each once: a cause whose text a message before it already shows
/// (an error's message often includes its source's) is not printed again.
fn chain_message(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}
