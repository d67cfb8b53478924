//! Opening a tape. [`Tape::open`] reads what the tape holds (header, channels, metadata),
//! finds the streams and checks each found channel's encodings and schema layout — failures
//! are fatal [`TapeError`]s; invalid metadata records become [`TapeProblem`]s. Typed access to
//! the metadata configurations says what is missing. [`Tape::messages`] hands over to
//! `stream`, which delivers the messages.
//!
//! Must not: read messages, or accept a channel whose layout differs from the contract's.

use std::collections::HashMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::error::{TapeError, TapeProblem};
use super::metadata::{ScannerConfig, TapeMetadata, GNSS_RECORD, MISSION_RECORD, SCANNER_RECORD};
use super::schema::check_layout;
use super::stream::MessageStream;
pub use super::summary::ChannelInfo;
use super::summary::{read_index, TapeIndex};
use super::topics::{resolve, Resolution, TopicNames};
use super::{GnssConfig, MissionConfig, Stream, REORDER_WINDOW_NS};

/// How to read a tape.
#[derive(Debug, Clone)]
pub struct ReadOptions {
    pub topics: TopicNames,
    /// Streams whose channel must exist (it may carry no messages).
    pub required: Vec<Stream>,
    /// The extensions' optional streams to find and deliver (`Stream::EXTENSIONS`; none by
    /// default: a reader that does not ask for one passes its messages over).
    pub extensions: Vec<Stream>,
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
            extensions: Vec::new(),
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
        let resolution = resolve(&channels, &options.topics, &options.extensions);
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

    /// Streams the messages of the found channels in stamp order (reading the file on a
    /// second thread while this one decodes).
    pub fn messages(&self) -> Result<MessageStream, TapeError> {
        let file = File::open(&self.path).map_err(|source| TapeError::Io { path: self.path.clone(), source })?;
        let mut channels = HashMap::new();
        for (stream, found) in &self.resolution.found {
            let topic: Arc<str> = found.topic.as_str().into();
            for id in &found.channel_ids {
                channels.insert(*id, (*stream, topic.clone()));
            }
        }
        let known = self.channels.iter().map(|c| c.id).collect();
        Ok(MessageStream::start(&self.path, file, channels, known, &self.options))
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
