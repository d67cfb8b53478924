//! The batch's log of runs: `.history.jsonl` in the output folder, one JSON line per run that
//! wrote a summary (when it finished, the summary's hash and its figures), appended by
//! rewriting the file atomically; and the trend the index shows from it.
//!
//! The log is the one file of a batch that differs between two runs of the same inputs (it
//! records when they ran). The index's trend stays byte-reproducible: it shows the current
//! results as "this run" without a date, and earlier runs grouped by their results — runs in a
//! row with the same summary are one group, dated by its first run — leaving out the groups
//! with the current results. A rerun that finds everything up to date thus leaves index.html
//! as it was.
//! Must not: fail a run because the log is unreadable (an unreadable line is skipped).

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::PipelineError;
use crate::export::atomic::write_atomic;

/// The log's file name in the output folder.
pub const FILE: &str = ".history.jsonl";

/// Groups of earlier results the index shows.
pub const TREND_RUNS: usize = 10;

/// One run of the batch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// When the run finished, RFC 3339 UTC.
    pub finished_utc: String,
    pub pipeline: String,
    pub dovetail_version: String,
    /// SHA-256 of the summary.json the run wrote: equal results, equal hash.
    pub summary_sha256: String,
    pub tapes: usize,
    pub failed: usize,
    pub with_data_loss: usize,
    /// Median over the processed tapes of the smoothed horizontal σ's RMS, m.
    pub median_sigma_horizontal_rms_m: Option<f64>,
}

/// Earlier runs with the same results, in a row.
#[derive(Debug, Clone, PartialEq)]
pub struct TrendRow {
    /// The first run of the group.
    pub first: RunRecord,
    pub runs: usize,
}

/// The log's records, oldest first; none when there is no log.
pub fn read(out: &Path) -> Vec<RunRecord> {
    std::fs::read_to_string(out.join(FILE))
        .map(|t| t.lines().filter_map(|l| serde_json::from_str(l).ok()).collect())
        .unwrap_or_default()
}

/// Appends `record` to the log (the whole file written again under a temporary name).
pub fn append(out: &Path, record: &RunRecord) -> Result<(), PipelineError> {
    let path = out.join(FILE);
    let mut text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
        Err(e) => return Err(PipelineError::io(&path)(e)),
    };
    if !text.is_empty() && !text.ends_with('\n') {
        text.push('\n');
    }
    let line = serde_json::to_string(record).map_err(|e| PipelineError::io(&path)(std::io::Error::other(e)))?;
    text.push_str(&line);
    text.push('\n');
    write_atomic(&path, text.as_bytes()).map_err(PipelineError::io(&path))
}

/// The earlier results, newest first, at most [`TREND_RUNS`] groups, without those equal to
/// the current results (`current_sha256`).
pub fn trend(history: &[RunRecord], current_sha256: &str) -> Vec<TrendRow> {
    let mut groups: Vec<TrendRow> = Vec::new();
    for r in history {
        match groups.last_mut() {
            Some(g) if g.first.summary_sha256 == r.summary_sha256 => g.runs += 1,
            _ => groups.push(TrendRow { first: r.clone(), runs: 1 }),
        }
    }
    groups.retain(|g| g.first.summary_sha256 != current_sha256);
    groups.into_iter().rev().take(TREND_RUNS).collect()
}

/// The median of the finite values, `None` when there is none.
pub fn median(values: impl IntoIterator<Item = f64>) -> Option<f64> {
    let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(t: &str, hash: &str) -> RunRecord {
        RunRecord {
            finished_utc: t.into(),
            pipeline: "p".into(),
            dovetail_version: "0".into(),
            summary_sha256: hash.into(),
            tapes: 1,
            failed: 0,
            with_data_loss: 0,
            median_sigma_horizontal_rms_m: Some(0.1),
        }
    }

    #[test]
    fn reruns_group_and_the_current_results_are_left_out() {
        let h = [rec("t1", "a"), rec("t2", "a"), rec("t3", "b"), rec("t4", "c"), rec("t5", "c"), rec("t6", "c")];
        let t = trend(&h, "c");
        assert_eq!(t.len(), 2);
        assert_eq!((t[0].first.finished_utc.as_str(), t[0].runs), ("t3", 1));
        assert_eq!((t[1].first.finished_utc.as_str(), t[1].runs), ("t1", 2));
        // A rerun with the same results changes nothing the index shows.
        let mut more = h.to_vec();
        more.push(rec("t7", "c"));
        assert_eq!(trend(&more, "c"), t);
    }

    #[test]
    fn the_log_appends_and_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        assert!(read(dir.path()).is_empty());
        append(dir.path(), &rec("t1", "a")).unwrap();
        append(dir.path(), &rec("t2", "b")).unwrap();
        assert_eq!(read(dir.path()), vec![rec("t1", "a"), rec("t2", "b")]);
    }

    #[test]
    fn medians() {
        assert_eq!(median([3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median([4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median([f64::NAN]), None);
    }
}
