//! The tape reader. [`Tape::open`] reads what the tape holds (header, channels, metadata),
//! finds the streams and checks each found channel's encodings and schema layout — fatal
//! [`TapeError`]s. [`Tape::messages`] then streams the messages of the found channels from the
//! start of the file: decoded, checked, merged in stamp order within the reorder window;
//! whatever is lost on the way (a cut, a bad payload, a late or repeated stamp) is a
//! [`TapeProblem`] kept on the stream and logged once as a warning.
//!
//! Must not: load the tape whole, or deliver a message that failed a check.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::records::{op, Record};

use super::cdr::decode_body;
use super::error::{TapeError, TapeProblem};
use super::merge::Merger;
use super::metadata::{ScannerConfig, TapeMetadata, GNSS_RECORD, MISSION_RECORD, SCANNER_RECORD};
use super::scan::{Scanner, Stop};
use super::schema::check_layout;
pub use super::summary::ChannelInfo;
use super::summary::{read_index, TapeIndex};
use super::topics::{resolve, Resolution, TopicNames};
use super::{GnssConfig, MissionConfig, Stream, TapeMessage, REORDER_WINDOW_NS};

/// Warnings logged per kind of problem before the rest are only counted.
const LOGGED_PER_KIND: u64 = 20;

/// How to read a tape.
#[derive(Debug, Clone)]
pub struct ReadOptions {
    pub topics: TopicNames,
    /// Streams whose channel must exist (it may carry no messages).
    pub required: Vec<Stream>,
    /// The reorder window, ns (the contract's 2 s by default).
    pub reorder_window_ns: i64,
    /// Log each problem as a warning (off when the caller reports them itself).
    pub log_problems: bool,
    /// Problems kept in full; further ones are only counted by kind.
    pub max_kept_problems: usize,
}

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions {
            topics: TopicNames::default(),
            required: vec![Stream::Imu, Stream::InsFix, Stream::InsVelocity],
            reorder_window_ns: REORDER_WINDOW_NS,
            log_problems: true,
            max_kept_problems: 1000,
        }
    }
}

/// An open tape: what it holds, before its messages are read.
#[derive(Debug)]
pub struct Tape {
    pub path: PathBuf,
    /// The `library` string of the MCAP header (which tool wrote the tape).
    pub library: String,
    /// Whether the tape has a summary section (if not, it was scanned).
    pub has_summary: bool,
    pub channels: Vec<ChannelInfo>,
    pub resolution: Resolution,
    pub metadata: TapeMetadata,
    /// Problems found on opening (invalid metadata records); the stream finds the rest.
    pub problems: Vec<TapeProblem>,
    options: ReadOptions,
}

impl Tape {
    /// Opens the tape at `path`, finds its streams and checks their channels.
    pub fn open(path: &Path, options: &ReadOptions) -> Result<Tape, TapeError> {
        let TapeIndex { library, channels, metadata: records, has_summary, problems: index_problems } =
            read_index(path)?;
        let resolution = resolve(&channels, &options.topics);
        for note in &resolution.notes {
            tracing::info!("{}: {note}", path.display());
        }
        let err_path = || path.to_path_buf();
        for s in &options.required {
            if !resolution.found.contains_key(s) {
                let available: Vec<String> =
                    channels.iter().map(|c| format!("{} ({})", c.topic, c.schema_name)).collect();
                return Err(TapeError::MissingTopic {
                    path: err_path(),
                    stream: s.name().to_string(),
                    topic: options.topics.get(*s).to_string(),
                    expected: s.msg_type().schema_name().to_string(),
                    available: if available.is_empty() { "none".to_string() } else { available.join(", ") },
                });
            }
        }
        for (stream, found) in &resolution.found {
            for c in channels.iter().filter(|c| found.channel_ids.contains(&c.id)) {
                check_channel(path, *stream, c)?;
            }
        }
        let mut metadata = TapeMetadata::default();
        let mut problems = index_problems;
        for (name, values) in &records {
            if let Err(detail) = metadata.add_record(name, values) {
                problems.push(TapeProblem::Metadata { record: name.clone(), detail });
            }
        }
        if options.log_problems {
            for p in &problems {
                tracing::warn!("{}: {p}", path.display());
            }
        }
        Ok(Tape {
            path: path.to_path_buf(),
            library,
            has_summary,
            channels,
            resolution,
            metadata,
            problems,
            options: options.clone(),
        })
    }

    /// Streams the messages of the found channels in stamp order.
    pub fn messages(&self) -> Result<MessageStream, TapeError> {
        let file = File::open(&self.path).map_err(|source| TapeError::Io { path: self.path.clone(), source })?;
        let mut channels = HashMap::new();
        for (stream, found) in &self.resolution.found {
            let topic: Arc<str> = found.topic.as_str().into();
            for id in &found.channel_ids {
                channels.insert(*id, (*stream, topic.clone()));
            }
        }
        Ok(MessageStream {
            path: self.path.clone(),
            scanner: Scanner::new(BufReader::with_capacity(1 << 20, file)),
            channels,
            known: self.channels.iter().map(|c| c.id).collect(),
            merger: Merger::new(self.options.reorder_window_ns),
            next_index: 0,
            ended: false,
            raw_counts: BTreeMap::new(),
            problems: Vec::new(),
            problem_counts: BTreeMap::new(),
            log: self.options.log_problems,
            max_kept: self.options.max_kept_problems,
        })
    }

    /// The scanner configuration, or an error saying it is missing or invalid.
    pub fn scanner_config(&self) -> Result<&ScannerConfig, TapeError> {
        self.metadata.scanner.as_ref().ok_or_else(|| self.missing(SCANNER_RECORD))
    }

    /// The GNSS configuration, or an error saying it is missing or invalid.
    pub fn gnss_config(&self) -> Result<&GnssConfig, TapeError> {
        self.metadata.gnss.as_ref().ok_or_else(|| self.missing(GNSS_RECORD))
    }

    /// The mission configuration, or an error saying it is missing or invalid.
    pub fn mission_config(&self) -> Result<&MissionConfig, TapeError> {
        self.metadata.mission.as_ref().ok_or_else(|| self.missing(MISSION_RECORD))
    }

    fn missing(&self, record: &str) -> TapeError {
        let detail = self
            .problems
            .iter()
            .find_map(|p| match p {
                TapeProblem::Metadata { record: r, detail } if r == record => {
                    Some(format!(" (the one there: {detail})"))
                }
                _ => None,
            })
            .unwrap_or_default();
        TapeError::MissingMetadata { path: self.path.clone(), record: record.to_string(), detail }
    }
}

fn check_channel(path: &Path, stream: Stream, c: &ChannelInfo) -> Result<(), TapeError> {
    if c.message_encoding != "cdr" {
        return Err(TapeError::MessageEncoding {
            path: path.to_path_buf(),
            topic: c.topic.clone(),
            encoding: c.message_encoding.clone(),
        });
    }
    if c.schema_encoding != "ros2msg" || c.schema_name.is_empty() {
        return Err(TapeError::SchemaEncoding {
            path: path.to_path_buf(),
            topic: c.topic.clone(),
            encoding: c.schema_encoding.clone(),
        });
    }
    let expected = stream.msg_type();
    check_layout(expected, &c.schema_name, &c.schema_text).map_err(|detail| TapeError::SchemaLayout {
        path: path.to_path_buf(),
        topic: c.topic.clone(),
        schema: c.schema_name.clone(),
        expected: expected.schema_name().to_string(),
        detail,
    })
}

/// The decoded messages of a tape in stamp order; problems are kept as they are found.
pub struct MessageStream {
    path: PathBuf,
    scanner: Scanner<BufReader<File>>,
    channels: HashMap<u16, (Stream, Arc<str>)>,
    known: Vec<u16>,
    merger: Merger,
    next_index: u64,
    ended: bool,
    raw_counts: BTreeMap<u16, u64>,
    problems: Vec<TapeProblem>,
    problem_counts: BTreeMap<&'static str, u64>,
    log: bool,
    max_kept: usize,
}

impl MessageStream {
    /// The problems found so far (at most `max_kept_problems`; see [`Self::problem_counts`]).
    pub fn problems(&self) -> &[TapeProblem] {
        &self.problems
    }

    /// How many problems of each kind were found so far, kept or not.
    pub fn problem_counts(&self) -> &BTreeMap<&'static str, u64> {
        &self.problem_counts
    }

    /// Whether anything was lost so far.
    pub fn data_loss(&self) -> bool {
        !self.problem_counts.is_empty()
    }

    /// Message records seen per channel id (all channels, decoded or not).
    pub fn raw_counts(&self) -> &BTreeMap<u16, u64> {
        &self.raw_counts
    }

    /// Message records seen so far, in file order.
    pub fn messages_seen(&self) -> u64 {
        self.next_index
    }

    fn report(&mut self, p: TapeProblem) {
        let n = self.problem_counts.entry(p.kind()).or_insert(0);
        *n += 1;
        if self.log && *n <= LOGGED_PER_KIND {
            tracing::warn!("{}: {p}", self.path.display());
            if *n == LOGGED_PER_KIND {
                tracing::warn!("{}: further `{}` problems are counted, not logged", self.path.display(), p.kind());
            }
        }
        if self.problems.len() < self.max_kept {
            self.problems.push(p);
        }
    }

    /// Reads one record from the file into the merger.
    fn read_one(&mut self) {
        let index = self.next_index;
        let channels = &self.channels;
        let mut taken: Option<Taken> = None;
        let mut end_of_data = false;
        let step = self.scanner.step(|opcode, body| match opcode {
            op::MESSAGE => {
                taken = Some(match mcap::parse_record(opcode, body) {
                    Ok(Record::Message { header, data }) => {
                        let decoded = channels
                            .get(&header.channel_id)
                            .map(|(stream, topic)| (topic.clone(), decode_body(*stream, &data, index, topic)));
                        Taken::Message { channel_id: header.channel_id, log_time_ns: header.log_time, decoded }
                    }
                    _ => Taken::Unparsed,
                })
            }
            op::DATA_END => end_of_data = true,
            _ => {}
        });
        match step {
            Ok(more) => self.ended = !more || end_of_data,
            Err(Stop::Io(e)) => {
                let offset = self.scanner.offset();
                self.report(TapeProblem::Corrupt { offset, messages: index, detail: e.to_string(), resumed: false });
                self.ended = true;
            }
            Err(Stop::Truncated { offset }) => {
                self.report(TapeProblem::Truncated { offset, messages: index });
                self.ended = true;
            }
            Err(Stop::Corrupt { offset, detail, resumable }) => {
                self.report(TapeProblem::Corrupt { offset, messages: index, detail, resumed: resumable });
                self.ended = !resumable;
            }
        }
        let Some(taken) = taken else { return };
        self.next_index += 1;
        let (channel_id, log_time_ns, decoded) = match taken {
            Taken::Unparsed => {
                let offset = self.scanner.offset();
                let detail = format!("message record {index} is shorter than its header");
                return self.report(TapeProblem::Corrupt { offset, messages: index, detail, resumed: true });
            }
            Taken::Message { channel_id, log_time_ns, decoded } => (channel_id, log_time_ns, decoded),
        };
        *self.raw_counts.entry(channel_id).or_insert(0) += 1;
        match decoded {
            None if !self.known.contains(&channel_id) => self.report(TapeProblem::UnknownChannel { index, channel_id }),
            None => {}
            Some((_, Err(p))) => self.report(p),
            Some((topic, Ok((body, warning)))) => {
                if let Some(w) = warning {
                    self.report(w);
                }
                let msg = TapeMessage { index, seq: 0, stamp: body.stamp(), log_time_ns, body };
                if let Some(p) = self.merger.push(topic, msg) {
                    self.report(p);
                }
            }
        }
    }
}

/// What one message record gave.
enum Taken {
    Message {
        channel_id: u16,
        log_time_ns: u64,
        decoded: Option<(Arc<str>, Result<(super::Body, Option<TapeProblem>), TapeProblem>)>,
    },
    Unparsed,
}

impl Iterator for MessageStream {
    type Item = TapeMessage;

    fn next(&mut self) -> Option<TapeMessage> {
        loop {
            while let Some(r) = self.merger.pop(self.ended) {
                match r {
                    Ok(m) => return Some(m),
                    Err(p) => self.report(p),
                }
            }
            if self.ended {
                return None;
            }
            self.read_one();
        }
    }
}
