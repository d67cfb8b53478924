//! The CSV tables of an import: a header row naming the columns (surrounding spaces ignored,
//! lines starting with `#` skipped), then one row per sample. Columns are found by name (a
//! missing one is an error listing the header), each value is parsed as a finite number with
//! the file, line and column in its error, and the time column is parsed exactly — decimal
//! seconds to the nanosecond, not through a float — and checked to increase strictly.
//!
//! Must not: know what the columns mean (the readers of each file do).

use std::path::{Path, PathBuf};

use super::config::TimeBase;
use super::ImportError;

/// One CSV file being read.
pub(crate) struct Table {
    path: PathBuf,
    header: Vec<String>,
    reader: csv::Reader<std::fs::File>,
    record: csv::StringRecord,
    /// 1-based line of the current row.
    line: u64,
    /// The previous row's stamp (ns) and its line, for the monotonic check.
    last_stamp: Option<(i64, u64)>,
}

impl Table {
    /// Opens `path` and reads its header.
    pub fn open(path: &Path) -> Result<Table, ImportError> {
        let file = std::fs::File::open(path)
            .map_err(|e| ImportError::Read { path: path.to_path_buf(), detail: e.to_string() })?;
        let mut reader =
            csv::ReaderBuilder::new().trim(csv::Trim::All).comment(Some(b'#')).flexible(false).from_reader(file);
        let header = reader
            .headers()
            .map_err(|e| data(path, 1, "", format!("the header row cannot be read: {e}")))?
            .iter()
            .map(str::to_string)
            .collect();
        Ok(Table {
            path: path.to_path_buf(),
            header,
            reader,
            record: csv::StringRecord::new(),
            line: 1,
            last_stamp: None,
        })
    }

    /// The index of column `name`, or an error listing the header.
    pub fn column(&self, name: &str) -> Result<usize, ImportError> {
        self.header.iter().position(|h| h == name).ok_or_else(|| self.missing(name))
    }

    /// The error of a missing column `name`, listing the header.
    pub fn missing(&self, name: &str) -> ImportError {
        ImportError::MissingColumn { path: self.path.clone(), column: name.to_string(), header: self.header.join(",") }
    }

    /// The index of column `name` when the header has it.
    pub fn optional(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// Moves to the next row; false at the end.
    pub fn next_row(&mut self) -> Result<bool, ImportError> {
        match self.reader.read_record(&mut self.record) {
            Ok(more) => {
                self.line = self.record.position().map_or(self.line + 1, |p| p.line());
                Ok(more)
            }
            Err(e) => {
                let line = e.position().map_or(self.line + 1, |p| p.line());
                Err(data(&self.path, line, "", format!("{e}; every row needs one value per header column")))
            }
        }
    }

    /// The current row's 1-based line.
    pub fn line(&self) -> u64 {
        self.line
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// An error about column `column` of the current row.
    pub fn error(&self, column: usize, detail: String) -> ImportError {
        data(&self.path, self.line, self.header.get(column).map_or("", |s| s.as_str()), detail)
    }

    /// The text of column `column` of the current row.
    pub fn text(&self, column: usize) -> &str {
        self.record.get(column).unwrap_or("")
    }

    /// Column `column` of the current row as a finite number.
    pub fn number(&self, column: usize) -> Result<f64, ImportError> {
        let text = self.text(column);
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            Ok(v) => {
                Err(self.error(column, format!("{v} is not a finite number; remove the row or fill in the value")))
            }
            Err(_) => Err(self.error(column, format!("{text:?} is not a number"))),
        }
    }

    /// Three columns as a vector.
    pub fn vector(&self, columns: &[usize; 3]) -> Result<[f64; 3], ImportError> {
        Ok([self.number(columns[0])?, self.number(columns[1])?, self.number(columns[2])?])
    }

    /// The time column of the current row as UTC ns since 1970, strictly after the previous
    /// row's.
    pub fn stamp(&mut self, column: usize, base: TimeBase) -> Result<i64, ImportError> {
        let text = self.text(column);
        let seconds_ns = parse_seconds_ns(text).ok_or_else(|| {
            self.error(column, format!("{text:?} is not a time in seconds (decimal, e.g. 1717254000.020)"))
        })?;
        let t_ns = base.base_ns + seconds_ns;
        if let Some((prev_ns, prev_line)) = self.last_stamp {
            if t_ns <= prev_ns {
                let what = if t_ns == prev_ns { "repeats" } else { "goes back from" };
                return Err(self.error(
                    column,
                    format!(
                        "time {text} {what} the time of line {prev_line} ({} s); times must increase strictly: \
                         sort the file by time and remove repeated rows",
                        fmt_seconds(prev_ns - base.base_ns)
                    ),
                ));
            }
        }
        self.last_stamp = Some((t_ns, self.line));
        Ok(t_ns)
    }
}

/// An error at `line`, `column` of `path`.
pub(crate) fn data(path: &Path, line: u64, column: &str, detail: String) -> ImportError {
    ImportError::Data { path: path.to_path_buf(), line, column: column.to_string(), detail }
}

/// ns as decimal seconds, exactly, trailing zeros of the fraction dropped.
pub(crate) fn fmt_seconds(ns: i64) -> String {
    let sign = if ns < 0 { "-" } else { "" };
    let (whole, fraction) = (ns.unsigned_abs() / 1_000_000_000, ns.unsigned_abs() % 1_000_000_000);
    let fraction = format!("{fraction:09}");
    let fraction = fraction.trim_end_matches('0');
    if fraction.is_empty() {
        format!("{sign}{whole}")
    } else {
        format!("{sign}{whole}.{fraction}")
    }
}

/// Decimal seconds → ns, exactly for up to 9 fraction digits (more are rounded); an exponent
/// form goes through f64. `None` for anything else.
pub(crate) fn parse_seconds_ns(text: &str) -> Option<i64> {
    let t = text.trim();
    if t.contains(['e', 'E']) {
        let v: f64 = t.parse().ok()?;
        return (v.is_finite() && v.abs() < 9e9).then(|| (v * 1e9).round() as i64);
    }
    let (negative, digits) = match t.strip_prefix('-') {
        Some(rest) => (true, rest),
        None => (false, t.strip_prefix('+').unwrap_or(t)),
    };
    let (whole, fraction) = digits.split_once('.').unwrap_or((digits, ""));
    if (whole.is_empty() && fraction.is_empty()) || !whole.bytes().chain(fraction.bytes()).all(|b| b.is_ascii_digit()) {
        return None;
    }
    let seconds: i64 = if whole.is_empty() { 0 } else { whole.parse().ok().filter(|s: &i64| *s < 9_000_000_000)? };
    let mut ns: i64 = 0;
    for (i, b) in fraction.bytes().take(9).enumerate() {
        ns += i64::from(b - b'0') * 10_i64.pow(8 - i as u32);
    }
    if fraction.len() > 9 && fraction.as_bytes()[9] >= b'5' {
        ns += 1;
    }
    let total = seconds * 1_000_000_000 + ns;
    Some(if negative { -total } else { total })
}

#[cfg(test)]
mod tests {
    use super::{fmt_seconds, parse_seconds_ns};

    #[test]
    fn seconds_parse_to_the_nanosecond() {
        assert_eq!(parse_seconds_ns("1717254000.020000000"), Some(1_717_254_000_020_000_000));
        assert_eq!(parse_seconds_ns("1717254000.02"), Some(1_717_254_000_020_000_000));
        assert_eq!(parse_seconds_ns(" 12 "), Some(12_000_000_000));
        assert_eq!(parse_seconds_ns("-0.5"), Some(-500_000_000));
        assert_eq!(parse_seconds_ns(".0000000015"), Some(2));
        for ns in [1_717_254_000_020_000_000, 12_000_000_000, -500_000_000, 2] {
            assert_eq!(parse_seconds_ns(&fmt_seconds(ns)), Some(ns));
        }
        assert_eq!(fmt_seconds(1_717_254_000_020_000_000), "1717254000.02");
        assert_eq!(parse_seconds_ns("1.5e3"), Some(1_500_000_000_000));
        for bad in ["", ".", "1.2.3", "abc", "nan", "1,5", "inf"] {
            assert_eq!(parse_seconds_ns(bad), None, "{bad}");
        }
    }
}
