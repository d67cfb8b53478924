//! Measurement and sample CSV files of `kf run` / `kf simulate` / `kf psd`: a header row, one
//! row per step, a cell per component; an empty cell is a missing component. Cells are
//! numbers or complex literals (`0.1-0.2j`), written with round-trip precision.
//! Must not: accept a NaN or a ragged row silently.

use std::path::Path;

use anyhow::{anyhow, bail, Context, Result};

use crate::kf::model::parse_entry;
use crate::kf::scalar::Scalar;

/// A table read from CSV: header names and rows of optional cells.
pub struct Table<T> {
    pub header: Vec<String>,
    pub rows: Vec<Vec<Option<T>>>,
}

/// Reads a CSV of scalars; `expect_cols` checks the width when given.
pub fn read<T: Scalar>(path: &Path, expect_cols: Option<usize>) -> Result<Table<T>> {
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_path(path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let header: Vec<String> =
        rdr.headers().with_context(|| format!("{}: no header row", path.display()))?.iter().map(String::from).collect();
    if let Some(m) = expect_cols {
        if header.len() != m {
            bail!(
                "{}: header has {} columns, the model has m = {m} measurement components",
                path.display(),
                header.len()
            );
        }
    }
    let mut rows = Vec::new();
    let mut rec = csv::ByteRecord::new();
    let mut line = 1;
    // One record buffer for the whole file; a plain decimal cell is parsed directly, anything
    // else (a complex literal, a ratio) by the model file's entry parser.
    while rdr.read_byte_record(&mut rec).with_context(|| format!("{}: line {}", path.display(), line + 1))? {
        line += 1;
        if rec.len() != header.len() {
            bail!("{}: line {line} has {} cells, the header has {}", path.display(), rec.len(), header.len());
        }
        let row = rec
            .iter()
            .enumerate()
            .map(|(c, bytes)| {
                let cell = std::str::from_utf8(bytes).map_err(|_| {
                    anyhow!("{}: line {line}, column {}: the cell is not UTF-8 text", path.display(), c + 1)
                })?;
                if cell.is_empty() {
                    return Ok(None);
                }
                if let Ok(v) = cell.parse::<f64>() {
                    if v.is_finite() {
                        return Ok(T::from_parts(v, 0.0));
                    }
                }
                let v = parse_entry(cell).ok_or_else(|| {
                    anyhow!(
                        "{}: line {line}, column {} (`{}`): {cell:?} is not a finite number",
                        path.display(),
                        c + 1,
                        header[c]
                    )
                })?;
                T::from_parts(v.re, v.im).map(Some).ok_or_else(|| {
                    anyhow!(
                        "{}: line {line}, column {}: complex value {cell:?} in a real model (use --complex)",
                        path.display(),
                        c + 1
                    )
                })
            })
            .collect::<Result<Vec<_>>>()?;
        rows.push(row);
    }
    Ok(Table { header, rows })
}

/// One cell with round-trip precision: a number, or `re±imj` for complex scalars.
pub fn cell<T: Scalar>(v: T) -> String {
    let (re, im) = v.parts();
    if T::IS_COMPLEX {
        let sign = if im.is_sign_negative() { "-" } else { "+" };
        format!("{re:e}{sign}{:e}j", im.abs())
    } else {
        format!("{re:e}")
    }
}
