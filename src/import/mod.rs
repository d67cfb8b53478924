//! `dovetail import`: a flight tape of the contract (docs/tape-format.md) built from the files
//! a logger leaves — an IMU CSV (rates and specific forces, or increments, in declared units,
//! frame and axis order), GNSS positions (a CSV, or NMEA GGA sentences), an optional recorded
//! INS solution CSV — and the metadata of an import file (docs/import.md). No scanner.
//!
//! The steps, each in its module: [`ImportConfig`] checks the import file (`config`); the
//! readers turn each file into the contract's frames and units with exact stamps (`table`
//! for the CSV mechanics, `imu_csv`, `gnss_csv`, `nmea`, `ins_csv`); [`import`] puts the IMU
//! means on the INS epochs (the solution's stamps, or the IMU's own) and `write` streams the
//! tape. Must not: smooth, correct or interpolate anything; write a tape part-way (it is
//! written under a temporary name and renamed).

pub(crate) mod config;
pub(crate) mod gnss_csv;
pub(crate) mod imu_csv;
pub(crate) mod ins_csv;
pub mod nmea; // public for the tests: `nmea::checksum` makes their sentences
pub(crate) mod sections;
pub(crate) mod table;
pub(crate) mod write;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub use config::{GnssFormat, ImportConfig, ImuQuantity, STANDARD_GRAVITY_MPS2};
pub use write::IMPORT_RECORD;

use crate::file_error::FileError;
use crate::tape::{GnssConfig, TapeError};
use write::{Epoch, Records};

/// Why an import failed. Every variant names the file; data errors the line and column, and
/// what to do.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    #[error(transparent)]
    File(#[from] FileError),
    #[error("cannot read {}: {detail}", path.display())]
    Read { path: PathBuf, detail: String },
    #[error("{}: line {line}{}: {detail}", path.display(), column_part(column))]
    Data { path: PathBuf, line: u64, column: String, detail: String },
    #[error(
        "{}: there is no column `{column}` (the header is `{header}`); rename the column in the file, or name \
         it in the import file's `columns` table (docs/import.md)",
        path.display()
    )]
    MissingColumn { path: PathBuf, column: String, header: String },
    #[error("{detail}")]
    Inconsistent { detail: String },
    #[error(transparent)]
    Tape(#[from] TapeError),
}

fn column_part(column: &str) -> String {
    if column.is_empty() {
        String::new()
    } else {
        format!(", column `{column}`")
    }
}

/// What an import wrote.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ImportReport {
    pub tape: PathBuf,
    /// INS epochs on the tape (each an `/ins/imu` message, with `/ins/fix` and `/ins/velocity`
    /// when a solution was given).
    pub ins_epochs: u64,
    /// IMU cells read (rows; one fewer for increments).
    pub imu_cells: u64,
    /// Steps between IMU rows longer than 1.5 times the median step.
    pub imu_gaps: u64,
    /// INS solution rows left out because the IMU record does not cover their interval.
    pub ins_rows_without_imu: u64,
    pub gnss_fixes: u64,
    pub gnss_no_fix: u64,
    /// NMEA: lines that are not GGA sentences.
    pub nmea_skipped_lines: u64,
    /// The first and last stamps on the tape, UTC s since 1970.
    pub first_stamp_s: f64,
    pub last_stamp_s: f64,
    /// `ins_solution` (the INS's attitude is on `/ins/imu`) or `none` (identity, no meaning).
    pub orientation: &'static str,
}

impl ImportReport {
    /// True when rows were left out (the CLI's exit code 3).
    pub fn data_loss(&self) -> bool {
        self.ins_rows_without_imu > 0
    }
}

/// The INS epochs: the IMU means on the solution's stamps (rows the IMU does not cover left
/// out and counted), or the IMU's own cells when there is no solution.
fn epochs(cells: &[imu_csv::ImuCell], solution: Option<&[ins_csv::InsRow]>) -> (Vec<Epoch>, u64) {
    let Some(rows) = solution else {
        let epochs = cells
            .iter()
            .map(|c| Epoch {
                t_ns: c.stamp_ns,
                rate_flu_radps: c.rate_flu_radps,
                force_flu_mps2: c.force_flu_mps2,
                solution: None,
            })
            .collect();
        return (epochs, 0);
    };
    let stamps: Vec<i64> = rows.iter().map(|r| r.t_ns).collect();
    let means = imu_csv::means_at(cells, &stamps);
    let mut left_out = 0;
    let epochs = rows
        .iter()
        .zip(means)
        .filter_map(|(r, m)| {
            let Some((rate, force)) = m else {
                left_out += 1;
                return None;
            };
            let pose = ([r.lat_deg, r.lon_deg, r.height_m], r.vel_enu_mps, r.q_enu_from_flu);
            Some(Epoch { t_ns: r.t_ns, rate_flu_radps: rate, force_flu_mps2: force, solution: Some(pose) })
        })
        .collect();
    (epochs, left_out)
}

fn span_s(first_ns: i64, last_ns: i64) -> String {
    format!("{:.3} to {:.3} s", first_ns as f64 * 1e-9, last_ns as f64 * 1e-9)
}

/// The `dovetail.import` record: the files read (names only) and what the orientation means.
fn import_record(c: &ImportConfig, orientation: &str) -> BTreeMap<String, String> {
    let name = |p: &Path| p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let quantity = match c.imu.quantity {
        ImuQuantity::Rates => "rates",
        ImuQuantity::Increments => "increments",
    };
    [
        ("imu_file", name(&c.imu.file)),
        ("imu_quantity", quantity.to_string()),
        ("gnss_file", name(&c.gnss.file)),
        ("ins_file", c.ins.as_ref().map_or(String::new(), |i| name(&i.file))),
        ("orientation", orientation.to_string()),
        ("version", env!("CARGO_PKG_VERSION").to_string()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

/// Builds the tape `out` from the files of `c`.
pub fn import(c: &ImportConfig, out: &Path) -> Result<ImportReport, ImportError> {
    let imu = imu_csv::read(&c.imu, c.time)?;
    let solution = c.ins.as_ref().map(|i| ins_csv::read(i, c.time)).transpose()?;
    let (fixes, nmea_skipped_lines) = match c.gnss.format {
        GnssFormat::Csv => (gnss_csv::read(&c.gnss, c.time)?, 0),
        GnssFormat::Nmea => {
            let r = nmea::read(&c.gnss)?;
            (r.fixes, r.skipped_lines)
        }
    };
    let (epochs, left_out) = epochs(&imu.cells, solution.as_deref());
    let (Some(first), Some(last)) = (epochs.first(), epochs.last()) else {
        let cells = &imu.cells;
        let ins = solution.as_deref().unwrap_or_default();
        let ins_span = ins.first().zip(ins.last()).map_or("no rows".into(), |(a, b)| span_s(a.t_ns, b.t_ns));
        return Err(ImportError::Inconsistent {
            detail: format!(
                "the IMU file {} ({}) and the INS file ({ins_span}) have no time in common; check `time.format`, \
                 `time.offset_s` and that both files are of the same flight",
                c.imu.file.display(),
                span_s(cells[0].start_ns, cells[cells.len() - 1].end_ns),
            ),
        });
    };
    let (t0_ns, t1_ns) = (first.t_ns.min(fixes.first().map_or(i64::MAX, |f| f.t_ns)), last.t_ns);
    const YEAR_1980_NS: i64 = 315_532_800 * 1_000_000_000;
    if t0_ns < YEAR_1980_NS || t1_ns.max(fixes.last().map_or(0, |f| f.t_ns)) >= i64::from(i32::MAX) * 1_000_000_000 {
        return Err(ImportError::Inconsistent {
            detail: format!(
                "the stamps run {}, outside 1980-2038 in UTC seconds since 1970: is `time.format` right (unix_s, \
                 gps_s, gps_week_s with gps_week)?",
                span_s(t0_ns, t1_ns)
            ),
        });
    }
    let orientation = if solution.is_some() { "ins_solution" } else { "none" };
    let records = Records {
        gnss: GnssConfig {
            lever_arm_m: c.gnss.lever_arm_flu_m,
            sigma_horizontal_m: c.gnss.sigma_horizontal_m,
            sigma_vertical_m: c.gnss.sigma_vertical_m,
        },
        mission: c.mission.clone(),
        import: import_record(c, orientation),
    };
    write::write_tape(out, &epochs, &fixes, records)?;
    let no_fix = fixes.iter().filter(|f| f.status < 0).count() as u64;
    Ok(ImportReport {
        tape: out.to_path_buf(),
        ins_epochs: epochs.len() as u64,
        imu_cells: imu.cells.len() as u64,
        imu_gaps: imu.gaps as u64,
        ins_rows_without_imu: left_out,
        gnss_fixes: fixes.len() as u64 - no_fix,
        gnss_no_fix: no_fix,
        nmea_skipped_lines: nmea_skipped_lines as u64,
        first_stamp_s: first.t_ns as f64 * 1e-9,
        last_stamp_s: last.t_ns as f64 * 1e-9,
        orientation,
    })
}
