//! The trajectory table of `shared/contracts/outputs.md` — the smoother's `trajectory.parquet`
//! / `.csv` and, with the same columns (sigmas 0), the simulator's `truth.parquet` / `.csv` —
//! in one place: its column list, one row type, one writer and one reader, each for Parquet
//! (polars) and CSV. Every file is written under a temporary name and renamed.
//!
//! The two writers of the table wrote their numbers differently, and both are reproduced byte
//! for byte (the committed sample's truth, the golden outputs), so the writers take the style
//! as an explicit option: [`CsvNumbers`] (the truth's shortest round-trip decimals, or the
//! smoother's fixed digits) and [`ParquetStatistics`] (full, or polars' default).
//!
//! The reader needs the position and attitude columns (`time_s` … `heading_deg` less the
//! velocity); velocity, sigmas and `gnss_used` are read when present (velocity only as all three
//! components), and are 0 / false when absent. Must not: change an order or a name (other tools
//! read these columns), or check the rows against each other (the users know what they need).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use polars::prelude::*;

use super::atomic::{with_temp, write_atomic};

/// The trajectory table's columns, in order.
pub const COLUMNS: [&str; 17] = [
    "time_s",
    "lat_deg",
    "lon_deg",
    "height_m",
    "vel_e_mps",
    "vel_n_mps",
    "vel_u_mps",
    "roll_deg",
    "pitch_deg",
    "heading_deg",
    "sigma_e_m",
    "sigma_n_m",
    "sigma_u_m",
    "sigma_roll_deg",
    "sigma_pitch_deg",
    "sigma_heading_deg",
    "gnss_used",
];

/// The columns a reader needs: time, position and attitude.
pub const NEEDED: [&str; 7] = ["time_s", "lat_deg", "lon_deg", "height_m", "roll_deg", "pitch_deg", "heading_deg"];

/// The velocity columns, read together or not at all.
pub const VELOCITY: [&str; 3] = ["vel_e_mps", "vel_n_mps", "vel_u_mps"];

/// One row: the IMU reference point at one INS epoch (meanings and frames in outputs.md).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Row {
    /// UTC seconds since 1970.
    pub time_s: f64,
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// Ellipsoidal height.
    pub height_m: f64,
    pub vel_enu_mps: [f64; 3],
    /// Aerospace Euler angles of body FRD relative to NED.
    pub roll_deg: f64,
    pub pitch_deg: f64,
    pub heading_deg: f64,
    /// 1σ position east, north, up.
    pub sigma_enu_m: [f64; 3],
    /// 1σ roll, pitch, heading.
    pub sigma_rph_deg: [f64; 3],
    /// A GNSS fix was applied at or just before this epoch.
    pub gnss_used: bool,
}

impl Row {
    /// The numeric columns, in [`COLUMNS`] order (all but `gnss_used`).
    fn numbers(&self) -> [f64; 16] {
        let ([ve, vn, vu], [se, sn, su], [sr, sp, sh]) = (self.vel_enu_mps, self.sigma_enu_m, self.sigma_rph_deg);
        let (t, lat, lon, h) = (self.time_s, self.lat_deg, self.lon_deg, self.height_m);
        [t, lat, lon, h, ve, vn, vu, self.roll_deg, self.pitch_deg, self.heading_deg, se, sn, su, sr, sp, sh]
    }

    /// Sets the numeric column `k` ([`COLUMNS`] order).
    fn set(&mut self, k: usize, v: f64) {
        let slot = match k {
            0 => &mut self.time_s,
            1 => &mut self.lat_deg,
            2 => &mut self.lon_deg,
            3 => &mut self.height_m,
            4..=6 => &mut self.vel_enu_mps[k - 4],
            7 => &mut self.roll_deg,
            8 => &mut self.pitch_deg,
            9 => &mut self.heading_deg,
            10..=12 => &mut self.sigma_enu_m[k - 10],
            13..=15 => &mut self.sigma_rph_deg[k - 13],
            _ => unreachable!("the table has 16 numeric columns"),
        };
        *slot = v;
    }
}

/// A table read from a file.
#[derive(Debug, Clone, Default)]
pub struct Table {
    pub rows: Vec<Row>,
    /// The file had the three velocity columns (otherwise the rows' velocity is 0).
    pub has_velocity: bool,
}

impl Table {
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }
}

/// How a CSV table writes its numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CsvNumbers {
    /// Shortest round-trip decimals (the simulator's truth: the CSV holds the Parquet's numbers).
    Shortest,
    /// Fixed digits (the smoother's trajectory): `time_s` 9 decimals, latitude and longitude 11,
    /// every other number 9 digits after the point in scientific notation.
    Fixed,
}

/// Which column statistics a Parquet table carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParquetStatistics {
    /// Minimum, maximum, null and distinct counts (the simulator's truth).
    Full,
    /// polars' default: minimum, maximum and null count (the smoother's trajectory).
    MinMaxNulls,
}

/// A trajectory table that cannot be read or written. The messages name the file.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// The file cannot be opened, or is not Parquet / CSV.
    #[error("cannot read {path}: {detail}")]
    Read { path: PathBuf, detail: String },
    /// A needed column is missing (`detail` None: by the CSV header), or a column present is not
    /// numeric or has nulls (`detail`: polars' message).
    #[error("cannot read {path}: {}", column_message(column, detail.as_deref()))]
    Column { path: PathBuf, column: String, detail: Option<String> },
    /// A CSV field is not a number: `line` of the file (the header is line 1), `field` 0-based.
    #[error("cannot read {path}: row {line}: column {field} is not a number")]
    NotANumber { path: PathBuf, line: usize, field: usize },
    /// Writing failed.
    #[error("cannot write {path}: {detail}")]
    Write { path: PathBuf, detail: String },
}

fn column_message(column: &str, detail: Option<&str>) -> String {
    match detail {
        Some(d) => format!("column `{column}`: {d}"),
        None => format!("no column `{column}`"),
    }
}

/// Writes `rows` as a Parquet table (zstd).
pub fn write_parquet(path: &Path, rows: &[Row], statistics: ParquetStatistics) -> Result<(), TableError> {
    let fail = |detail: String| TableError::Write { path: path.to_path_buf(), detail };
    let n = rows.len();
    let mut numbers: Vec<Vec<f64>> = (0..16).map(|_| Vec::with_capacity(n)).collect();
    for r in rows {
        for (c, v) in numbers.iter_mut().zip(r.numbers()) {
            c.push(v);
        }
    }
    let mut columns: Vec<Column> =
        COLUMNS.iter().zip(&numbers).map(|(name, c)| Column::new((*name).into(), c.as_slice())).collect();
    drop(numbers);
    let used: Vec<bool> = rows.iter().map(|r| r.gnss_used).collect();
    columns.push(Column::new(COLUMNS[16].into(), used));
    let mut df = DataFrame::new(n, columns).map_err(|e| fail(e.to_string()))?;
    let statistics = match statistics {
        ParquetStatistics::Full => StatisticsOptions::full(),
        ParquetStatistics::MinMaxNulls => StatisticsOptions::default(),
    };
    with_temp(path, |tmp| -> std::io::Result<()> {
        let file = std::fs::File::create(tmp)?;
        ParquetWriter::new(file)
            .with_compression(ParquetCompression::Zstd(None))
            .with_statistics(statistics)
            .finish(&mut df)
            .map_err(std::io::Error::other)?;
        Ok(())
    })
    .map_err(|e| fail(e.to_string()))
}

/// Writes `rows` as a CSV table (header = [`COLUMNS`]).
pub fn write_csv(path: &Path, rows: &[Row], numbers: CsvNumbers) -> Result<(), TableError> {
    let mut out = String::with_capacity(rows.len() * 260 + 256);
    out.push_str(&COLUMNS.join(","));
    out.push('\n');
    for r in rows {
        for (k, v) in r.numbers().iter().enumerate() {
            let sep = if k == 0 { "" } else { "," };
            let _ = match numbers {
                CsvNumbers::Shortest => write!(out, "{sep}{v}"),
                CsvNumbers::Fixed if k == 0 => write!(out, "{v:.9}"),
                CsvNumbers::Fixed if k < 3 => write!(out, ",{v:.11}"),
                CsvNumbers::Fixed => write!(out, ",{v:.9e}"),
            };
        }
        let _ = writeln!(out, ",{}", r.gnss_used);
    }
    write_atomic(path, out.as_bytes())
        .map_err(|e| TableError::Write { path: path.to_path_buf(), detail: e.to_string() })
}

/// Reads a Parquet table, or a CSV table by the extension `.csv`.
pub fn read(path: &Path) -> Result<Table, TableError> {
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")) {
        read_csv(path)
    } else {
        read_parquet(path)
    }
}

/// Where each numeric column of [`COLUMNS`] is found in the file (None: absent, left 0), from
/// the position of a name; the name of a needed column that is absent is the error.
fn layout<F: Fn(&str) -> Option<usize>>(find: F) -> Result<[Option<usize>; 16], String> {
    let mut at: [Option<usize>; 16] = std::array::from_fn(|k| find(COLUMNS[k]));
    if let Some(missing) = NEEDED.iter().find(|n| find(n).is_none()) {
        return Err((*missing).to_string());
    }
    if at[4..7].iter().any(Option::is_none) {
        at[4..7].fill(None);
    }
    Ok(at)
}

fn read_parquet(path: &Path) -> Result<Table, TableError> {
    let fail = |detail: String| TableError::Read { path: path.to_path_buf(), detail };
    let file = std::fs::File::open(path).map_err(|e| fail(e.to_string()))?;
    let df = ParquetReader::new(file).finish().map_err(|e| fail(e.to_string()))?;
    let bad = |column: &str, detail: String| TableError::Column {
        path: path.to_path_buf(),
        column: column.to_string(),
        detail: Some(detail),
    };
    let at = layout(|name| df.get_column_index(name)).map_err(|column| {
        let detail = df.column(&column).err().map(|e| e.to_string()).unwrap_or_default();
        bad(&column, detail)
    })?;
    let column = |name: &str, ty: &DataType| -> Result<Series, TableError> {
        let c = df.column(name).map_err(|e| bad(name, e.to_string()))?;
        let c = c.cast(ty).map_err(|e| bad(name, e.to_string()))?;
        Ok(c.as_materialized_series().rechunk())
    };
    let mut rows = vec![Row::default(); df.height()];
    for (k, name) in COLUMNS[..16].iter().enumerate() {
        if at[k].is_none() {
            continue;
        }
        let s = column(name, &DataType::Float64)?;
        let ca = s.f64().map_err(|e| bad(name, e.to_string()))?;
        let values = ca.cont_slice().map_err(|e| bad(name, e.to_string()))?;
        rows.iter_mut().zip(values).for_each(|(r, v)| r.set(k, *v));
    }
    let used = COLUMNS[16];
    if df.get_column_index(used).is_some() {
        let s = column(used, &DataType::Boolean)?;
        let ca = s.bool().map_err(|e| bad(used, e.to_string()))?;
        if ca.null_count() > 0 {
            return Err(bad(used, format!("{} nulls", ca.null_count())));
        }
        rows.iter_mut().enumerate().for_each(|(i, r)| r.gnss_used = ca.get(i) == Some(true));
    }
    Ok(Table { rows, has_velocity: at[4].is_some() })
}

fn read_csv(path: &Path) -> Result<Table, TableError> {
    let fail = |detail: String| TableError::Read { path: path.to_path_buf(), detail };
    let mut r = csv::Reader::from_path(path).map_err(|e| fail(e.to_string()))?;
    let header = r.headers().map_err(|e| fail(e.to_string()))?.clone();
    let find = |name: &str| header.iter().position(|h| h.trim() == name);
    let at = layout(find).map_err(|column| TableError::Column { path: path.to_path_buf(), column, detail: None })?;
    let used = find(COLUMNS[16]);
    let mut rows = Vec::new();
    for (record, rec) in r.records().enumerate() {
        let rec = rec.map_err(|e| fail(e.to_string()))?;
        let nan = |field: usize| TableError::NotANumber { path: path.to_path_buf(), line: record + 2, field };
        let mut row = Row::default();
        for (k, field) in at.iter().enumerate() {
            if let Some(j) = *field {
                row.set(k, rec.get(j).and_then(|s| s.trim().parse::<f64>().ok()).ok_or_else(|| nan(j))?);
            }
        }
        if let Some(j) = used {
            row.gnss_used = match rec.get(j).map(|s| s.trim().to_ascii_lowercase()).as_deref() {
                Some("true" | "1") => true,
                Some("false" | "0") => false,
                _ => return Err(nan(j)),
            };
        }
        rows.push(row);
    }
    Ok(Table { rows, has_velocity: at[4].is_some() })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(k: f64) -> Row {
        Row {
            time_s: 1_717_254_000.02 + k,
            lat_deg: 32.8 + 1e-7 * k,
            lon_deg: -106.25,
            height_m: 1652.25,
            vel_enu_mps: [70.0, -0.125, 0.5],
            roll_deg: 0.1,
            pitch_deg: 2.5,
            heading_deg: 270.0,
            sigma_enu_m: [0.02, 0.03, 0.05],
            sigma_rph_deg: [1e-4, 2e-4, 5e-4],
            gnss_used: k == 1.0,
        }
    }

    #[test]
    fn both_formats_read_back_what_was_written() {
        let dir = tempfile::tempdir().unwrap();
        let rows = [row(0.0), row(1.0)];
        for (name, numbers) in [("s.csv", CsvNumbers::Shortest), ("f.csv", CsvNumbers::Fixed)] {
            let path = dir.path().join(name);
            write_csv(&path, &rows, numbers).unwrap();
            let t = read(&path).unwrap();
            assert!(t.has_velocity);
            if numbers == CsvNumbers::Shortest {
                assert_eq!(t.rows, rows);
            }
            for (a, b) in t.rows.iter().zip(&rows) {
                assert!(a.numbers().iter().zip(b.numbers()).all(|(x, y)| (x - y).abs() <= 1e-8 * y.abs()));
                assert_eq!(a.gnss_used, b.gnss_used);
            }
        }
        let text = std::fs::read_to_string(dir.path().join("f.csv")).unwrap();
        let first = text.lines().nth(1).unwrap();
        assert!(first.starts_with("1717254000.019999981,32.80000000000,-106.25000000000,1.652250000e3,"), "{first}");
        for statistics in [ParquetStatistics::Full, ParquetStatistics::MinMaxNulls] {
            let path = dir.path().join("t.parquet");
            write_parquet(&path, &rows, statistics).unwrap();
            assert_eq!(read(&path).unwrap().rows, rows);
        }
    }

    #[test]
    fn a_missing_column_or_a_bad_number_names_the_file_and_where() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        std::fs::write(&path, "time_s,lat_deg,lon_deg,height_m,roll_deg,pitch_deg\n").unwrap();
        let e = read(&path).unwrap_err().to_string();
        assert!(e.contains("t.csv") && e.ends_with("no column `heading_deg`"), "{e}");
        std::fs::write(&path, "time_s,lat_deg,lon_deg,height_m,roll_deg,pitch_deg,heading_deg\n1,2,3,4,5,x,7\n")
            .unwrap();
        let e = read(&path).unwrap_err().to_string();
        assert!(e.ends_with("row 2: column 5 is not a number"), "{e}");
        let t = read(&path).err();
        assert!(matches!(t, Some(TableError::NotANumber { line: 2, field: 5, .. })));
    }
}
