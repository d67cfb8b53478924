//! Pipeline files: TOML, every key known (an unknown key is an error naming it and the file),
//! paths relative to the pipeline file's folder, tape globs expanded in sorted order.
//! Must not: read the tapes (that is the stages' work) or guess a missing required key.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::PipelineError;

/// A pipeline file as written.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineFile {
    pub pipeline: Section,
    pub inputs: Inputs,
    #[serde(default)]
    pub topics: Topics,
    #[serde(default)]
    pub model: ModelSection,
    #[serde(default)]
    pub tape: TapeOverrides,
    #[serde(default)]
    pub aiding: Aiding,
    /// `[processing]`: which navigation solution is smoothed (left out when the defaults).
    #[serde(default, skip_serializing_if = "Processing::is_default")]
    pub processing: Processing,
    #[serde(default)]
    pub grid: Grid,
    #[serde(default)]
    pub outputs: Outputs,
    #[serde(default)]
    pub run: RunSection,
    #[serde(default)]
    pub slurm: SlurmSection,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Section {
    /// Name shown in logs and the summary.
    pub name: String,
    /// Output folder (relative to the pipeline file's folder).
    pub out: PathBuf,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Inputs {
    /// Tape paths or glob patterns.
    pub tapes: Vec<String>,
    /// Retroreflector survey CSV (tape contract layout).
    pub survey: Option<PathBuf>,
    /// DEM GeoTIFF overriding the tapes' flat terrain height.
    pub dem: Option<PathBuf>,
    /// Truth table name looked up beside each tape (simulated tapes), e.g. "truth.parquet".
    pub truth: Option<String>,
}

/// Topic renames (defaults of the tape contract when absent).
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Topics {
    pub ins_imu: Option<String>,
    pub ins_fix: Option<String>,
    pub ins_velocity: Option<String>,
    pub gnss_fix: Option<String>,
    pub scanner_line: Option<String>,
    /// The raw IMU topic of the contract extension (`/ins/imu_raw`); left out of the
    /// serialized settings when not given, so that their hash (and every tape's skip decision)
    /// stays what it was before the key existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ins_imu_raw: Option<String>,
}

impl Topics {
    /// The reader's topic names: the renamed ones, the contract's defaults for the rest.
    pub fn names(&self) -> crate::tape::TopicNames {
        let d = crate::tape::TopicNames::default();
        let pick = |v: &Option<String>, default: String| v.clone().unwrap_or(default);
        crate::tape::TopicNames {
            imu: pick(&self.ins_imu, d.imu),
            ins_fix: pick(&self.ins_fix, d.ins_fix),
            ins_velocity: pick(&self.ins_velocity, d.ins_velocity),
            gnss_fix: pick(&self.gnss_fix, d.gnss_fix),
            scanner_line: pick(&self.scanner_line, d.scanner_line),
            imu_raw: pick(&self.ins_imu_raw, d.imu_raw),
        }
    }
}

/// `[tape]`: values the user gives in place of (or where there is no) tape metadata.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TapeOverrides {
    /// The GNSS antenna from the IMU reference point, body FLU, m (instead of the
    /// `dovetail.gnss` record's `lever_arm_m`).
    pub lever_arm_m: Option<[f64; 3]>,
}

/// `[model]`: the LASERNAV II parameter file and the smoother's noise and robustness figures
/// to fix (`smooth::tune::ModelOverrides`, the keys of `dovetail process --model`).
pub type ModelSection = crate::smooth::tune::ModelOverrides;

/// `[processing]`: `ins = "solution"` (the INS's recorded solution, the default) or `"raw"`
/// (the raw IMU mechanized by dovetail, `dovetail process --ins raw`), where a raw
/// processing starts, `align = "recorded"` or `"gnss"` (`--align`), which IMU record it
/// mechanizes, `imu = "auto"` (the raw topic `/ins/imu_raw` when the tape has it) or
/// `"ins_imu"` (`--imu`); `estimate_lever_arm = true` estimates the GNSS lever arm
/// (`--estimate-lever-arm`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Processing {
    #[serde(default)]
    pub ins: crate::smooth::InsSource,
    #[serde(default)]
    pub align: crate::smooth::raw::Alignment,
    #[serde(default)]
    pub imu: crate::smooth::raw::RawImu,
    /// Estimate the GNSS lever arm (`--estimate-lever-arm`; the prior 1σ from `[model]
    /// lever_arm_sigma_m`, else 0.5 m).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub estimate_lever_arm: bool,
}

impl Processing {
    fn is_default(&self) -> bool {
        *self == Processing::default()
    }
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Aiding {
    /// Use GNSS fixes.
    #[serde(default = "yes")]
    pub gnss: bool,
    /// Use retroreflector sightings as position fixes.
    #[serde(default)]
    pub retro: bool,
    /// Innovation gate, as a χ² tail probability.
    #[serde(default = "gate")]
    pub gate_probability: f64,
}

impl Default for Aiding {
    fn default() -> Self {
        Aiding { gnss: true, retro: false, gate_probability: gate() }
    }
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Grid {
    /// Output pixel size, metres.
    #[serde(default = "one")]
    pub pixel_size_m: f64,
    /// Resampling: "nearest", "bilinear" or "cubic".
    #[serde(default = "nearest")]
    pub resampling: String,
}

impl Grid {
    /// The resampling kernel named by `resampling` (None for an unknown name).
    pub fn resampling_kernel(&self) -> Option<crate::strips::Resampling> {
        <crate::strips::Resampling as crate::choice::Choice>::from_name(&self.resampling)
    }
}

impl Default for Grid {
    fn default() -> Self {
        Grid { pixel_size_m: 1.0, resampling: nearest() }
    }
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Outputs {
    #[serde(default = "yes")]
    pub report: bool,
    #[serde(default)]
    pub trajectory_csv: bool,
    #[serde(default = "yes")]
    pub sbet: bool,
    #[serde(default = "yes")]
    pub strips: bool,
    #[serde(default = "yes")]
    pub mosaic: bool,
}

impl Default for Outputs {
    fn default() -> Self {
        Outputs { report: true, trajectory_csv: false, sbet: true, strips: true, mosaic: true }
    }
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RunSection {
    /// Tapes processed at once (0: one per core).
    #[serde(default)]
    pub parallel_tapes: usize,
    /// Memory the batch may use, GB; caps the tapes in flight by their estimated need.
    #[serde(default = "budget")]
    pub memory_budget_gb: f64,
}

impl Default for RunSection {
    fn default() -> Self {
        RunSection { parallel_tapes: 0, memory_budget_gb: budget() }
    }
}

/// `[slurm]`: what each job-array task asks for (`dovetail slurm`'s options override it); absent
/// keys keep the defaults of [`crate::pipeline::slurm::Resources`]. Not part of the parameter hash.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SlurmSection {
    pub partition: Option<String>,
    /// Time limit: minutes, HH:MM:SS or D-HH:MM:SS.
    pub time: Option<String>,
    pub account: Option<String>,
    /// CPUs per task, at least 1 (an integer here, checked when loaded).
    pub cpus_per_task: Option<i64>,
    /// Memory per task, e.g. "2G" or "512M".
    pub mem: Option<String>,
}

impl SlurmSection {
    /// The resources this table asks for (checked values; defaults for absent keys).
    pub fn resources(&self) -> crate::pipeline::slurm::Resources {
        let d = crate::pipeline::slurm::Resources::default();
        crate::pipeline::slurm::Resources {
            partition: self.partition.clone(),
            time: self.time.clone(),
            account: self.account.clone(),
            cpus_per_task: self.cpus_per_task.and_then(|n| u32::try_from(n).ok()).unwrap_or(d.cpus_per_task),
            mem: self.mem.clone().unwrap_or(d.mem),
        }
    }

    /// The first malformed key and why.
    fn invalid(&self) -> Option<(&'static str, String)> {
        use crate::pipeline::slurm::{check_cpus, check_mem, check_name, check_time};
        let checks: [(&'static str, Option<Result<(), String>>); 5] = [
            ("slurm.partition", self.partition.as_deref().map(check_name)),
            ("slurm.account", self.account.as_deref().map(check_name)),
            ("slurm.time", self.time.as_deref().map(check_time)),
            ("slurm.mem", self.mem.as_deref().map(check_mem)),
            ("slurm.cpus_per_task", self.cpus_per_task.map(|n| check_cpus(n).map(|_| ()))),
        ];
        checks.into_iter().find_map(|(k, r)| r.and_then(Result::err).map(|e| (k, e)))
    }
}

fn yes() -> bool {
    true
}
fn gate() -> f64 {
    1e-4
}
fn one() -> f64 {
    1.0
}
fn nearest() -> String {
    "nearest".into()
}
fn budget() -> f64 {
    4.0
}

/// A loaded pipeline: the file, its folder, and the tapes it names.
#[derive(Debug, Clone)]
pub struct Pipeline {
    pub file: PathBuf,
    pub dir: PathBuf,
    pub config: PipelineFile,
    pub out_dir: PathBuf,
    pub tapes: Vec<PathBuf>,
}

impl Pipeline {
    /// Reads, checks and resolves a pipeline file.
    pub fn load(file: &Path) -> Result<Pipeline, PipelineError> {
        let text = std::fs::read_to_string(file).map_err(|e| crate::FileError::read(super::KIND, file, e))?;
        let config: PipelineFile = toml::from_str(&text).map_err(|e| crate::FileError::syntax(super::KIND, file, e))?;
        let dir = file.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new(".")).to_path_buf();
        let invalid = |key: &str, what: String| PipelineError::invalid(file, key, what);
        if config.pipeline.name.trim().is_empty() {
            return Err(invalid("pipeline.name", "is empty".into()));
        }
        if !(config.grid.pixel_size_m.is_finite() && config.grid.pixel_size_m > 0.0) {
            return Err(invalid(
                "grid.pixel_size_m",
                format!("is {}; give a positive size in metres", config.grid.pixel_size_m),
            ));
        }
        if config.grid.resampling_kernel().is_none() {
            return Err(invalid(
                "grid.resampling",
                format!("is {:?}; use \"nearest\", \"bilinear\" or \"cubic\"", config.grid.resampling),
            ));
        }
        if !(config.aiding.gate_probability > 0.0 && config.aiding.gate_probability < 1.0) {
            return Err(invalid(
                "aiding.gate_probability",
                format!("is {}; give a probability in (0, 1)", config.aiding.gate_probability),
            ));
        }
        if let Some(arm) = config.tape.lever_arm_m.filter(|a| a.iter().any(|v| !v.is_finite() || v.abs() > 100.0)) {
            return Err(invalid(
                "tape.lever_arm_m",
                format!("is {arm:?}; give three finite metres (body FLU), each within ±100"),
            ));
        }
        if let Some((key, what)) = config.model.out_of_range() {
            return Err(invalid(&format!("model.{key}"), what));
        }
        if config.aiding.retro && config.inputs.survey.is_none() {
            return Err(invalid(
                "aiding.retro",
                "is true but there is no survey; give `[inputs] survey = \"retro.csv\"` (the retroreflector \
                 survey CSV of the tape contract)"
                    .into(),
            ));
        }
        if !(config.run.memory_budget_gb.is_finite() && config.run.memory_budget_gb > 0.0) {
            return Err(invalid("run.memory_budget_gb", "must be a positive number of GB".into()));
        }
        if let Some((key, what)) = config.slurm.invalid() {
            return Err(invalid(key, what));
        }
        if config.inputs.tapes.is_empty() {
            return Err(invalid("inputs.tapes", "is empty; list tape paths or glob patterns".into()));
        }
        let mut tapes = Vec::new();
        for pattern in &config.inputs.tapes {
            let full = dir.join(pattern);
            let text = full.to_string_lossy().into_owned();
            let paths = glob::glob(&text).map_err(|e| invalid("inputs.tapes", format!("pattern {pattern:?}: {e}")))?;
            let mut found: Vec<PathBuf> = paths.filter_map(Result::ok).filter(|p| p.is_file()).collect();
            if found.is_empty() {
                return Err(invalid("inputs.tapes", format!("{pattern:?} matches no file (looked for {text})")));
            }
            found.sort();
            tapes.extend(found);
        }
        tapes.dedup();
        let out_dir = dir.join(&config.pipeline.out);
        for (key, p) in [
            ("inputs.survey", &config.inputs.survey),
            ("inputs.dem", &config.inputs.dem),
            ("model.params", &config.model.params),
        ] {
            if let Some(p) = p {
                if !dir.join(p).is_file() {
                    return Err(invalid(key, format!("{} does not exist", dir.join(p).display())));
                }
            }
        }
        Ok(Pipeline { file: file.into(), dir, config, out_dir, tapes })
    }

    /// A path of the pipeline file, resolved against its folder.
    pub fn resolve(&self, p: &Path) -> PathBuf {
        self.dir.join(p)
    }

    /// The name a tape's outputs go under: its file stem (checked unique by [`Pipeline::tape_ids`]).
    pub fn tape_id(tape: &Path) -> String {
        tape.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "tape".into())
    }

    /// Ids of all tapes, in tape order; an error when two tapes would share an output folder, or
    /// when an id starts with `.` (hidden names are dovetail's: `.<id>.partial-*`, locks, `.slurm/`).
    pub fn tape_ids(&self) -> Result<Vec<String>, PipelineError> {
        let mut seen = std::collections::BTreeMap::new();
        let mut ids = Vec::with_capacity(self.tapes.len());
        for t in &self.tapes {
            let id = Pipeline::tape_id(t);
            if id.starts_with('.') {
                return Err(PipelineError::invalid(
                    &self.file,
                    "inputs.tapes",
                    format!(
                        "{}: a tape id (the file name without extension) must not start with '.'; hidden names \
                         in the output folder are dovetail's own (work folders, locks, the Slurm scripts in {}/); \
                         rename the tape",
                        t.display(),
                        crate::pipeline::slurm::SCRIPTS_DIR
                    ),
                ));
            }
            ids.push(id.clone());
            if let Some(other) = seen.insert(id.clone(), t.clone()) {
                return Err(PipelineError::invalid(
                    &self.file,
                    "inputs.tapes",
                    format!("{} and {} would share the output folder {id:?}; rename one", other.display(), t.display()),
                ));
            }
        }
        Ok(ids)
    }
}
