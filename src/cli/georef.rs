//! `dovetail georef TAPE --trajectory TRAJ --survey retro.csv --out DIR`: the scan lines of a
//! tape georeferenced with a smoothed (or true) trajectory into strips, IGM and GLT files, the
//! mosaic, and the retroreflector report; prints the summary as JSON and writes report.json.
//! Must not: compute anything itself (that is `strips::run` and `georef`).

use std::path::PathBuf;

use crate::georef::retro::read_survey;
use crate::georef::terrain::tape_terrain;
use crate::georef::TrajectoryTable;
use crate::strips::run::AlignModel;
use crate::strips::{georeference_tape, GeorefOptions, Resampling};
use crate::tape::{ReadOptions, Stream, Tape};

#[derive(Debug, clap::Args)]
pub struct GeorefArgs {
    /// The flight tape (MCAP).
    pub tape: PathBuf,
    /// trajectory.parquet from `dovetail process` (or truth.parquet, or either's CSV).
    #[arg(long)]
    pub trajectory: PathBuf,
    /// Retroreflector survey CSV (tape contract); sightings are reported in DIR/retro.csv.
    #[arg(long)]
    pub survey: Option<PathBuf>,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Output pixel size, m.
    #[arg(long, default_value_t = 1.0)]
    pub pixel_size: f64,
    #[arg(long, default_value = "nearest", value_parser = super::choice::<Resampling>())]
    pub resampling: Resampling,
    /// DEM GeoTIFF of ellipsoidal heights (overrides the tape's flat terrain height).
    #[arg(long)]
    pub dem: Option<PathBuf>,
    /// Output EPSG code (default: the mission's, else the UTM zone of the patch centre).
    #[arg(long)]
    pub epsg: Option<u32>,
    /// Association gate for retroreflector sightings, m.
    #[arg(long, default_value_t = 10.0)]
    pub gate_m: f64,
    /// Do not align the rows (strips on the trajectory's georeferencing as it is).
    #[arg(long)]
    pub no_align: bool,
    /// The alignment's correction model: per-row offsets and rotations (`rows`), one boresight
    /// and line-stamp-delay calibration for the whole tape (`global`), or the global one where
    /// it is significant and the evidence favours it (`auto`, by an information criterion).
    #[arg(long, default_value = "auto", value_parser = super::choice::<AlignModel>())]
    pub model: AlignModel,
    /// Planned overlap of adjacent rows, m, reported beside the measured overlap widths.
    #[arg(long)]
    pub planned_overlap_m: Option<f64>,
    /// A topic of the tape under another name than the contract's: `STREAM=TOPIC`, repeatable
    /// (the keys of a pipeline's `[topics]`, as `dovetail process --topic`).
    #[arg(long = "topic", value_name = "STREAM=TOPIC", value_parser = super::parse_topic)]
    pub topics: Vec<(String, String)>,
}

pub fn run(a: &GeorefArgs) -> anyhow::Result<i32> {
    if !(a.pixel_size > 0.0 && a.pixel_size.is_finite()) {
        anyhow::bail!("--pixel-size must be a positive number of metres");
    }
    let poses = TrajectoryTable::read(&a.trajectory)?;
    let has_sigmas = poses.sigma_up_m.iter().any(|s| *s > 0.0)
        || poses.sigma_tilt_rad.iter().any(|s| *s > 0.0)
        || a.trajectory.file_name().is_some_and(|n| n.to_string_lossy().starts_with("truth"));
    let topics = super::topic_names(&a.topics);
    let read = ReadOptions { topics: topics.clone(), required: vec![Stream::ScannerLine], ..ReadOptions::default() };
    let tape = Tape::open(&a.tape, &read)?;
    let terrain = tape_terrain(&tape, a.dem.as_deref())?;
    let survey = match &a.survey {
        Some(p) => read_survey(p)?,
        None => Vec::new(),
    };
    let opts = GeorefOptions {
        pixel_m: a.pixel_size,
        resampling: a.resampling,
        gate_m: a.gate_m,
        has_sigmas,
        epsg: a.epsg,
        align: !a.no_align,
        model: a.model,
        planned_overlap_m: a.planned_overlap_m,
        topics,
        ..GeorefOptions::default()
    };
    let summary = georeference_tape(&a.tape, &poses, terrain.as_ref(), &survey, &a.out, &opts)?;
    let json = serde_json::to_string_pretty(&summary)?;
    crate::export::atomic::write_atomic(&a.out.join("report.json"), json.as_bytes())?;
    println!("{json}");
    let holes: u64 = summary.rows.iter().map(|r| r.hole_cells).sum();
    Ok(if holes > 0 { crate::exit::DATA_LOSS } else { crate::exit::SUCCESS })
}
