//! The truth table (shared/contracts/tape.md "Truth"): one row per INS epoch for the IMU
//! reference point, with exactly the columns of the trajectory table of
//! shared/contracts/outputs.md (sigma columns 0), written as `truth.parquet` (polars) and
//! `truth.csv` (shortest round-trip decimals, so both hold the same numbers).
//!
//! Must not: hold anything but the truth, or write a file in place (temp name + rename).

use std::fmt::Write as _;
use std::path::Path;

use polars::prelude::*;

use super::SimError;
use crate::export::atomic::{with_temp, write_atomic};

/// The trajectory table's columns, in order (outputs.md), shared with every other writer.
pub use crate::export::trajectory::COLUMNS;

/// One row of the truth table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthRow {
    pub time_s: f64,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub height_m: f64,
    pub vel_enu_mps: [f64; 3],
    pub roll_deg: f64,
    pub pitch_deg: f64,
    pub heading_deg: f64,
    /// A valid GNSS fix was recorded at or just before this epoch (since the previous one).
    pub gnss_used: bool,
}

/// The table being built, column by column.
#[derive(Debug, Default)]
pub struct TruthTable {
    cols: [Vec<f64>; 10],
    gnss_used: Vec<bool>,
}

impl TruthTable {
    pub fn push(&mut self, r: &TruthRow) {
        let v = [
            r.time_s,
            r.lat_deg,
            r.lon_deg,
            r.height_m,
            r.vel_enu_mps[0],
            r.vel_enu_mps[1],
            r.vel_enu_mps[2],
            r.roll_deg,
            r.pitch_deg,
            r.heading_deg,
        ];
        for (c, x) in self.cols.iter_mut().zip(v) {
            c.push(x);
        }
        self.gnss_used.push(r.gnss_used);
    }

    pub fn len(&self) -> usize {
        self.gnss_used.len()
    }

    pub fn is_empty(&self) -> bool {
        self.gnss_used.is_empty()
    }

    /// Writes `truth.parquet`.
    pub fn write_parquet(&self, path: &Path) -> Result<(), SimError> {
        let n = self.len();
        let zeros = vec![0.0_f64; n];
        let mut columns: Vec<Column> = Vec::with_capacity(COLUMNS.len());
        for (name, c) in COLUMNS.iter().zip(&self.cols) {
            columns.push(Column::new((*name).into(), c.as_slice()));
        }
        for name in &COLUMNS[10..16] {
            columns.push(Column::new((*name).into(), zeros.as_slice()));
        }
        columns.push(Column::new(COLUMNS[16].into(), self.gnss_used.as_slice()));
        let fail = |detail: String| SimError::Write { path: path.to_path_buf(), detail };
        let mut df = DataFrame::new(n, columns).map_err(|e| fail(e.to_string()))?;
        with_temp(path, |tmp| -> std::io::Result<()> {
            let file = std::fs::File::create(tmp)?;
            ParquetWriter::new(file)
                .with_compression(ParquetCompression::Zstd(None))
                .with_statistics(StatisticsOptions::full())
                .finish(&mut df)
                .map_err(std::io::Error::other)?;
            Ok(())
        })
        .map_err(|e| fail(e.to_string()))
    }

    /// Writes `truth.csv` (header = [`COLUMNS`]).
    pub fn write_csv(&self, path: &Path) -> Result<(), SimError> {
        let mut out = String::with_capacity(self.len() * 200);
        out.push_str(&COLUMNS.join(","));
        out.push('\n');
        for i in 0..self.len() {
            for c in &self.cols {
                let _ = write!(out, "{},", c[i]);
            }
            let _ = writeln!(out, "0,0,0,0,0,0,{}", self.gnss_used[i]);
        }
        write_atomic(path, out.as_bytes())
            .map_err(|e| SimError::Write { path: path.to_path_buf(), detail: e.to_string() })
    }
}
