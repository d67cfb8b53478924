//! What can go wrong with a tape, as values. [`TapeError`] is fatal: the tape (or a stream the
//! caller needs) cannot be read at all. [`TapeProblem`] is a warning found while streaming: the
//! message (or the rest of the tape) is lost, the others are fine, and the caller decides
//! whether that is acceptable. Each names the file or message index, topic and stamp, and
//! says what to do.
//!
//! Must not: print or log anything (the reader logs problems once; the CLI prints errors once).

use std::path::PathBuf;

use crate::time::UtcNs;

/// Formats a stamp as UTC ISO 8601 with nanoseconds and as seconds since 1970.
pub fn fmt_stamp(t: UtcNs) -> String {
    let c = t.civil();
    format!(
        "{:04}-{:02}-{:02}T{:02}:{:02}:{:02}.{:09}Z ({}.{:09} s)",
        c.year, c.month, c.day, c.hour, c.minute, c.second, c.nanos, c.unix_s, c.nanos
    )
}

struct Stamp(UtcNs);

impl std::fmt::Display for Stamp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&fmt_stamp(self.0))
    }
}

/// A tape that cannot be read, or a stream the caller asked for that it does not hold.
#[derive(Debug, thiserror::Error)]
pub enum TapeError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: the file is empty; it is no tape (was the recorder started?)")]
    Empty { path: PathBuf },
    #[error("{path}: not an MCAP file (the first bytes are {found}, not the MCAP magic); check the file name")]
    BadMagic { path: PathBuf, found: String },
    #[error("{path}: MCAP profile is `{profile}`, expected `ros2`; only ROS 2 tapes are supported (see docs/tape-format.md)")]
    WrongProfile { path: PathBuf, profile: String },
    #[error("{path}: the MCAP container is unreadable at byte {offset}: {detail}; no message could be read")]
    Container { path: PathBuf, offset: u64, detail: String },
    #[error("{path}: topic {topic} has message encoding `{encoding}`, expected `cdr`; re-record it as ROS 2 CDR")]
    MessageEncoding { path: PathBuf, topic: String, encoding: String },
    #[error("{path}: topic {topic} has no schema or a schema of encoding `{encoding}`, expected `ros2msg`")]
    SchemaEncoding { path: PathBuf, topic: String, encoding: String },
    #[error("{path}: topic {topic}: schema `{schema}` does not have the field layout of {expected}: {detail}")]
    SchemaLayout { path: PathBuf, topic: String, schema: String, expected: String, detail: String },
    #[error(
        "{path}: no channel for {stream} (topic {topic}, type {expected}); channels: {available}. \
         If the recorder used another name, give it: a pipeline's `[topics]`, or `--topic STREAM=TOPIC` \
         of process, georef or inspect (STREAM: ins_imu, ins_fix, ins_velocity, gnss_fix, scanner_line)"
    )]
    MissingTopic { path: PathBuf, stream: String, topic: String, expected: String, available: String },
    #[error(
        "{path}: no `{record}` metadata record with valid values{detail}; add it to the tape (see docs/tape-format.md)"
    )]
    MissingMetadata { path: PathBuf, record: String, detail: String },
    #[error("{path}: writing the tape failed: {detail}")]
    Write { path: PathBuf, detail: String },
}

/// A problem found while streaming a tape: one message, or the rest of the tape, is lost.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TapeProblem {
    #[error(
        "the tape ends mid-record at byte {offset} after {messages} messages (cut short?); every complete \
         message before the cut was read"
    )]
    Truncated { offset: u64, messages: u64 },
    #[error(
        "the MCAP container is corrupt at byte {offset} after {messages} messages ({detail}); {}",
        if *.resumed { "reading went on with the next record (messages before it in the same chunk may be wrong)" } else { "the rest is lost" }
    )]
    Corrupt { offset: u64, messages: u64, detail: String, resumed: bool },
    #[error("message {index} refers to channel {channel_id}, which the tape never defines; skipped")]
    UnknownChannel { index: u64, channel_id: u16 },
    #[error("message {index} on {topic} does not decode ({detail}); skipped")]
    Decode { index: u64, topic: String, detail: String },
    #[error("message {index} on {topic} at {}: {field} is {value}, not finite; skipped", Stamp(*.stamp))]
    NonFinite { index: u64, topic: String, stamp: UtcNs, field: String, value: f64 },
    #[error("message {index} on {topic} at {}: {field} = {value} is out of range; skipped", Stamp(*.stamp))]
    OutOfRange { index: u64, topic: String, stamp: UtcNs, field: String, value: f64 },
    #[error("message {index} on {topic} at {}: {detail}; skipped", Stamp(*.stamp))]
    ImageLayout { index: u64, topic: String, stamp: UtcNs, detail: String },
    #[error("message {index} on {topic} at {}: {count} unexpected bytes after the message (schema mismatch?)", Stamp(*.stamp))]
    TrailingBytes { index: u64, topic: String, stamp: UtcNs, count: usize },
    #[error(
        "message {index} on {topic} at {} is {behind_s:.3} s older than the newest message before it, beyond the \
         {window_s} s reorder window; {}",
        Stamp(*.stamp),
        if *.dropped { "dropped (messages after it were already passed on)" } else { "kept in stamp order" }
    )]
    OutOfOrder { index: u64, topic: String, stamp: UtcNs, behind_s: f64, window_s: f64, dropped: bool },
    #[error("message {index} on {topic} repeats the stamp {} of message {first_index}; dropped", Stamp(*.stamp))]
    DuplicateStamp { index: u64, topic: String, stamp: UtcNs, first_index: u64 },
    #[error("metadata record `{record}`: {detail}")]
    Metadata { record: String, detail: String },
    #[error("{topic}: {detail}")]
    Topic { topic: String, detail: String },
}

impl TapeProblem {
    /// A short machine-readable name of the kind of problem.
    pub fn kind(&self) -> &'static str {
        match self {
            TapeProblem::Truncated { .. } => "truncated",
            TapeProblem::Corrupt { .. } => "corrupt",
            TapeProblem::UnknownChannel { .. } => "unknown_channel",
            TapeProblem::Decode { .. } => "decode",
            TapeProblem::NonFinite { .. } => "non_finite",
            TapeProblem::OutOfRange { .. } => "out_of_range",
            TapeProblem::ImageLayout { .. } => "image_layout",
            TapeProblem::TrailingBytes { .. } => "trailing_bytes",
            TapeProblem::OutOfOrder { .. } => "out_of_order",
            TapeProblem::DuplicateStamp { .. } => "duplicate_stamp",
            TapeProblem::Metadata { .. } => "metadata",
            TapeProblem::Topic { .. } => "topic",
        }
    }

    /// The 0-based index of the message in file order, when the problem is about one message.
    pub fn index(&self) -> Option<u64> {
        match self {
            TapeProblem::UnknownChannel { index, .. }
            | TapeProblem::Decode { index, .. }
            | TapeProblem::NonFinite { index, .. }
            | TapeProblem::OutOfRange { index, .. }
            | TapeProblem::ImageLayout { index, .. }
            | TapeProblem::TrailingBytes { index, .. }
            | TapeProblem::OutOfOrder { index, .. }
            | TapeProblem::DuplicateStamp { index, .. } => Some(*index),
            _ => None,
        }
    }

    /// The message's header stamp, when it could be read.
    pub fn stamp(&self) -> Option<UtcNs> {
        match self {
            TapeProblem::NonFinite { stamp, .. }
            | TapeProblem::OutOfRange { stamp, .. }
            | TapeProblem::ImageLayout { stamp, .. }
            | TapeProblem::TrailingBytes { stamp, .. }
            | TapeProblem::OutOfOrder { stamp, .. }
            | TapeProblem::DuplicateStamp { stamp, .. } => Some(*stamp),
            _ => None,
        }
    }

    /// The topic concerned, if any.
    pub fn topic(&self) -> Option<&str> {
        match self {
            TapeProblem::Decode { topic, .. }
            | TapeProblem::NonFinite { topic, .. }
            | TapeProblem::OutOfRange { topic, .. }
            | TapeProblem::ImageLayout { topic, .. }
            | TapeProblem::TrailingBytes { topic, .. }
            | TapeProblem::OutOfOrder { topic, .. }
            | TapeProblem::DuplicateStamp { topic, .. }
            | TapeProblem::Topic { topic, .. } => Some(topic),
            _ => None,
        }
    }

    /// The byte offset in the file, for container problems.
    pub fn offset(&self) -> Option<u64> {
        match self {
            TapeProblem::Truncated { offset, .. } | TapeProblem::Corrupt { offset, .. } => Some(*offset),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_print_as_utc_calendar_time() {
        // 2023-11-14T22:13:20Z is 1_700_000_000 s (date -u -d @1700000000).
        assert_eq!(
            fmt_stamp(UtcNs(1_700_000_000_000_000_005)),
            "2023-11-14T22:13:20.000000005Z (1700000000.000000005 s)"
        );
        assert!(fmt_stamp(UtcNs(0)).starts_with("1970-01-01T00:00:00.000000000Z"));
        assert!(fmt_stamp(UtcNs(-1)).starts_with("1969-12-31T23:59:59.999999999Z"));
    }

    #[test]
    fn problems_carry_their_message_index_and_stamp() {
        let p = TapeProblem::DuplicateStamp { index: 7, topic: "/ins/imu".into(), stamp: UtcNs(5), first_index: 6 };
        assert_eq!(p.index(), Some(7));
        assert_eq!(p.stamp(), Some(UtcNs(5)));
        assert!(p.to_string().contains("message 7 on /ins/imu"));
    }
}
