//! The inspection of a tape behind `dovetail inspect`: per channel its type and message count,
//! per stream its rate, time span and gaps (INS gaps, GNSS dropouts and no-fix runs, scanner
//! gaps such as turns), the metadata, and every problem the reader found. A gap is a step
//! between consecutive stamps longer than 1.5 nominal periods, the nominal period being the
//! median step of the stream's first 200 steps.
//!
//! Must not: print (the CLI formats the [`Report`]), or hold more than a bounded list of gaps.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::error::{TapeError, TapeProblem};
use super::metadata::TapeMetadata;
use super::msg::NavSatStatus;
use super::reader::{ReadOptions, Tape};
use super::{Body, Stream};
use crate::time::UtcNs;

/// Steps used to estimate a stream's nominal period.
const NOMINAL_STEPS: usize = 200;

/// A stream's nominal step: the median of the positive steps between its first
/// [`NOMINAL_STEPS`] + 1 stamps (ns, ascending); `None` without one.
pub fn nominal_step_ns(stamps_ns: impl Iterator<Item = i64>) -> Option<i64> {
    let stamps: Vec<i64> = stamps_ns.take(NOMINAL_STEPS + 1).collect();
    let mut steps: Vec<i64> = stamps.windows(2).map(|w| w[1] - w[0]).filter(|d| *d > 0).collect();
    steps.sort_unstable();
    steps.get(steps.len() / 2).copied()
}
/// Gaps (and no-fix runs) listed per stream; more are only counted.
const MAX_LISTED: usize = 200;

/// A step between consecutive messages of a stream longer than 1.5 nominal periods.
#[derive(Debug, Clone, PartialEq)]
pub struct Gap {
    /// File index of the message before the gap and of the one after it.
    pub before_index: u64,
    pub after_index: u64,
    pub from: UtcNs,
    pub to: UtcNs,
}

impl Gap {
    pub fn duration_s(&self) -> f64 {
        self.to.seconds_since(self.from)
    }
}

/// A run of consecutive GNSS messages with status -1 (no fix).
#[derive(Debug, Clone, PartialEq)]
pub struct NoFixRun {
    pub first_index: u64,
    pub from: UtcNs,
    pub to: UtcNs,
    pub count: u64,
}

/// One stream of the tape.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamReport {
    pub stream: Stream,
    pub topic: String,
    pub by_type: bool,
    /// Messages delivered (decoded and checked).
    pub count: u64,
    pub first: Option<UtcNs>,
    pub last: Option<UtcNs>,
    /// Median step of the first steps, s.
    pub nominal_period_s: Option<f64>,
    pub gaps: Vec<Gap>,
    pub gap_count: u64,
    pub gap_total_s: f64,
    /// GNSS only: runs without a fix, and message counts per `status.status`.
    pub no_fix_runs: Vec<NoFixRun>,
    pub no_fix_run_count: u64,
    pub status_counts: BTreeMap<i8, u64>,
}

impl StreamReport {
    /// Mean rate over the stream's span, Hz.
    pub fn mean_rate_hz(&self) -> Option<f64> {
        let span = self.last?.seconds_since(self.first?);
        (span > 0.0).then(|| (self.count - 1) as f64 / span)
    }
}

/// One channel of the tape as recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelReport {
    pub id: u16,
    pub topic: String,
    pub schema: String,
    pub message_encoding: String,
    pub has_qos: bool,
    /// Message records seen while reading.
    pub messages: u64,
    pub stream: Option<Stream>,
}

/// Everything `dovetail inspect` tells about a tape.
#[derive(Debug, Clone)]
pub struct Report {
    pub path: PathBuf,
    pub library: String,
    pub has_summary: bool,
    pub file_bytes: u64,
    pub channels: Vec<ChannelReport>,
    pub streams: Vec<StreamReport>,
    pub metadata: TapeMetadata,
    /// How the streams were found (topics taken by type, guesses refused).
    pub notes: Vec<String>,
    pub problems: Vec<TapeProblem>,
    pub problem_counts: BTreeMap<&'static str, u64>,
    pub messages_seen: u64,
}

impl Report {
    /// The time span of all delivered messages.
    pub fn span(&self) -> Option<(UtcNs, UtcNs)> {
        let first = self.streams.iter().filter_map(|s| s.first).min()?;
        let last = self.streams.iter().filter_map(|s| s.last).max()?;
        Some((first, last))
    }

    /// Whether anything was lost or found invalid.
    pub fn has_problems(&self) -> bool {
        !self.problem_counts.is_empty()
    }
}

/// Finds gaps in one stream with bounded memory.
struct GapTracker {
    pending: Vec<(u64, i64)>,
    nominal_ns: Option<i64>,
    last: Option<(u64, i64)>,
    report: StreamReport,
    no_fix: Option<NoFixRun>,
}

impl GapTracker {
    fn push(&mut self, index: u64, stamp: i64) {
        let r = &mut self.report;
        r.count += 1;
        r.first = Some(r.first.map_or(UtcNs(stamp), |f| f.min(UtcNs(stamp))));
        r.last = Some(r.last.map_or(UtcNs(stamp), |l| l.max(UtcNs(stamp))));
        if self.nominal_ns.is_some() {
            return self.step(index, stamp);
        }
        self.pending.push((index, stamp));
        if self.pending.len() > NOMINAL_STEPS {
            self.settle();
        }
    }

    /// Fixes the nominal period from the buffered stamps and replays them.
    fn settle(&mut self) {
        let nominal = nominal_step_ns(self.pending.iter().map(|p| p.1)).unwrap_or(i64::MAX);
        self.nominal_ns = Some(nominal);
        self.report.nominal_period_s = (nominal != i64::MAX).then_some(nominal as f64 * 1e-9);
        for (index, stamp) in std::mem::take(&mut self.pending) {
            self.step(index, stamp);
        }
    }

    fn step(&mut self, index: u64, stamp: i64) {
        let nominal = self.nominal_ns.unwrap_or(i64::MAX);
        if let Some((before_index, before)) = self.last {
            let dt = stamp - before;
            if nominal != i64::MAX && dt > nominal + nominal / 2 {
                let r = &mut self.report;
                r.gap_count += 1;
                r.gap_total_s += dt as f64 * 1e-9;
                if r.gaps.len() < MAX_LISTED {
                    r.gaps.push(Gap { before_index, after_index: index, from: UtcNs(before), to: UtcNs(stamp) });
                }
            }
        }
        self.last = Some((index, stamp));
    }

    fn gnss_status(&mut self, index: u64, stamp: UtcNs, status: i8) {
        *self.report.status_counts.entry(status).or_insert(0) += 1;
        if status == NavSatStatus::STATUS_NO_FIX {
            let run = self.no_fix.get_or_insert(NoFixRun { first_index: index, from: stamp, to: stamp, count: 0 });
            run.to = stamp;
            run.count += 1;
        } else {
            self.close_no_fix();
        }
    }

    fn close_no_fix(&mut self) {
        if let Some(run) = self.no_fix.take() {
            self.report.no_fix_run_count += 1;
            if self.report.no_fix_runs.len() < MAX_LISTED {
                self.report.no_fix_runs.push(run);
            }
        }
    }

    fn finish(mut self) -> StreamReport {
        if self.nominal_ns.is_none() {
            self.settle();
        }
        self.close_no_fix();
        self.report
    }
}

/// Reads the whole tape at `path` and reports on it. Only the streams in
/// `options.required` must exist; problems are returned, not logged.
/// What `dovetail process` and `dovetail georef` will say of the tape's contents, as notes:
/// the GNSS and scanner channels it lacks (processing goes on without them) and the metadata
/// record without which `process` refuses a tape with fixes.
fn processing_notes(tape: &Tape) -> Vec<String> {
    let mut notes = Vec::new();
    let has = |s: Stream| tape.resolution.found.contains_key(&s);
    if !has(Stream::GnssFix) {
        notes.push("no GNSS channel: `dovetail process` gives the unaided INS (sigmas grow with time)".to_string());
    } else if tape.metadata.gnss.is_none() {
        notes.push(
            "no valid `dovetail.gnss` record: `dovetail process` refuses the tape's fixes unless the lever arm \
             is given (`--lever-arm x,y,z`, pipelines `[tape] lever_arm_m`)"
                .to_string(),
        );
    }
    if !has(Stream::ScannerLine) {
        notes.push("no scanner channel: no strips, mosaic or retroreflector sightings".to_string());
    } else if tape.metadata.scanner.is_none() {
        notes.push("no valid `dovetail.scanner` record: `dovetail georef` cannot cast the lines' rays".to_string());
    } else if tape.metadata.mission.is_none() {
        notes.push(
            "no valid `dovetail.mission` record: `dovetail georef` has no terrain height for the rays unless a \
             DEM is given (`--dem`, pipelines `[inputs] dem`)"
                .to_string(),
        );
    }
    notes
}

/// A note when the file does not end with the MCAP magic although it is long enough to: the
/// closing magic was damaged or the tape cut (the records were read from the start either way).
fn closing_magic_note(path: &Path, file_bytes: u64) -> Option<String> {
    use std::io::{Read, Seek, SeekFrom};
    let magic = mcap::MAGIC;
    if file_bytes < 2 * magic.len() as u64 {
        return None;
    }
    let mut f = std::fs::File::open(path).ok()?;
    f.seek(SeekFrom::End(-(magic.len() as i64))).ok()?;
    let mut end = vec![0u8; magic.len()];
    f.read_exact(&mut end).ok()?;
    (end != magic).then(|| {
        let hex: Vec<String> = end.iter().map(|b| format!("{b:02x}")).collect();
        format!(
            "the file does not end with the MCAP magic (its last bytes are {}): the tape was cut or its end \
             damaged; every record was read from the start, but other MCAP tools may refuse it \
             (rewrite it, e.g. `mcap recover`)",
            hex.join(" ")
        )
    })
}

pub fn inspect(path: &Path, options: &ReadOptions) -> Result<Report, TapeError> {
    let options = ReadOptions { log_problems: false, ..options.clone() };
    let tape = Tape::open(path, &options)?;
    let file_bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    let mut trackers: BTreeMap<Stream, GapTracker> = tape
        .resolution
        .found
        .iter()
        .map(|(s, f)| {
            let report = StreamReport {
                stream: *s,
                topic: f.topic.clone(),
                by_type: f.by_type,
                count: 0,
                first: None,
                last: None,
                nominal_period_s: None,
                gaps: vec![],
                gap_count: 0,
                gap_total_s: 0.0,
                no_fix_runs: vec![],
                no_fix_run_count: 0,
                status_counts: BTreeMap::new(),
            };
            (*s, GapTracker { pending: vec![], nominal_ns: None, last: None, report, no_fix: None })
        })
        .collect();
    let mut stream = tape.messages()?;
    let pixels = tape.metadata.scanner.as_ref().map(|s| s.pixels as usize);
    let mut other_width: Option<(u64, usize, u64)> = None; // (first message, its width, lines)
    for m in stream.by_ref() {
        let Some(t) = trackers.get_mut(&m.body.stream()) else { continue };
        t.push(m.index, m.stamp.0);
        match &m.body {
            Body::GnssFix(fix) => t.gnss_status(m.index, m.stamp, fix.status.status),
            Body::ScannerLine(line) if pixels.is_some_and(|p| p != line.pixels.len()) => {
                let w = other_width.get_or_insert((m.index, line.pixels.len(), 0));
                w.2 += 1;
            }
            _ => {}
        }
    }
    let raw = stream.raw_counts();
    let channels = tape
        .channels
        .iter()
        .map(|c| ChannelReport {
            id: c.id,
            topic: c.topic.clone(),
            schema: c.schema_name.clone(),
            message_encoding: c.message_encoding.clone(),
            has_qos: c.has_qos,
            messages: raw.get(&c.id).copied().unwrap_or(0),
            stream: tape.resolution.stream_of(c.id),
        })
        .collect();
    let mut problems = tape.problems.clone();
    for s in [Stream::Imu, Stream::InsFix, Stream::InsVelocity] {
        if !tape.resolution.found.contains_key(&s) {
            let topic = options.topics.get(s).to_string();
            let detail = format!("absent: no {} channel, so the tape cannot be smoothed", s.msg_type().schema_name());
            problems.push(TapeProblem::Topic { topic, detail });
        }
    }
    let mut notes = tape.resolution.notes.clone();
    notes.extend(processing_notes(&tape));
    if let (Some((first, width, lines)), Some(p)) = (other_width, pixels) {
        notes.push(format!(
            "{lines} scan lines (the first: message {first}) have {width} pixels, the `dovetail.scanner` record \
             says `pixels` = {p}: `dovetail georef` refuses the tape until the record matches the lines"
        ));
    }
    if let Some(note) = closing_magic_note(path, file_bytes) {
        notes.push(note);
    }
    let opened_with = problems.len();
    let mut problem_counts = stream.problem_counts().clone();
    for p in &problems[..opened_with] {
        *problem_counts.entry(p.kind()).or_insert(0) += 1;
    }
    problems.extend(stream.problems().iter().cloned());
    Ok(Report {
        path: path.to_path_buf(),
        library: tape.library.clone(),
        has_summary: tape.has_summary,
        file_bytes,
        channels,
        streams: trackers.into_values().map(GapTracker::finish).collect(),
        metadata: tape.metadata.clone(),
        notes,
        problems,
        problem_counts,
        messages_seen: stream.messages_seen(),
    })
}
