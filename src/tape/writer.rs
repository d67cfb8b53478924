//! Writing flight tapes as the contract lays them out: MCAP with profile `ros2`, one `cdr`
//! channel per stream with its canonical `ros2msg` schema, chunked (zstd by default, lz4 or
//! none on request), metadata records first so that a tape cut short keeps them, then
//! messages streamed in as they are produced — the simulator calls [`TapeWriter::write`] per
//! message and never holds the tape. Output is deterministic (single-threaded compression) and
//! atomic when created from a path.
//!
//! Must not: check or reorder the messages it is given (the reader checks; tests write bad
//! tapes on purpose).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use serde::Serialize;

use super::cdr::encode;
use super::error::TapeError;
use super::metadata::{TapeMetadata, GNSS_RECORD, MISSION_RECORD, SCANNER_RECORD};
use super::msg::Image;
use super::topics::TopicNames;
use super::{Body, Stream};
use crate::export::atomic::temp_path;

/// Chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Compression {
    None,
    #[default]
    Zstd,
    Lz4,
}

/// How to write a tape.
#[derive(Debug, Clone)]
pub struct WriterOptions {
    pub compression: Compression,
    /// Target uncompressed chunk size, bytes.
    pub chunk_size: u64,
    pub topics: TopicNames,
    /// The streams that get a channel (the contract's five by default, no extension's; a
    /// channel may stay empty).
    pub streams: Vec<Stream>,
    /// Write a summary section (a recorder that lost power writes none).
    pub summary: bool,
}

impl Default for WriterOptions {
    fn default() -> Self {
        WriterOptions {
            compression: Compression::Zstd,
            chunk_size: 1 << 20,
            topics: TopicNames::default(),
            streams: Stream::ALL.to_vec(),
            summary: true,
        }
    }
}

/// A tape being written.
pub struct TapeWriter<W: Write + Seek> {
    inner: Option<mcap::Writer<W>>,
    label: PathBuf,
    channels: BTreeMap<Stream, u16>,
    sequence: u32,
    /// (temporary, final) paths when writing a file atomically.
    rename: Option<(PathBuf, PathBuf)>,
}

fn failed(label: &Path) -> impl Fn(mcap::McapError) -> TapeError + '_ {
    move |e| TapeError::Write { path: label.to_path_buf(), detail: e.to_string() }
}

impl TapeWriter<BufWriter<File>> {
    /// Creates the tape at `path`: written under a temporary name, renamed by [`Self::finish`]
    /// (dropped unfinished, it leaves nothing behind).
    pub fn create(path: &Path, options: &WriterOptions, metadata: &TapeMetadata) -> Result<Self, TapeError> {
        let io = |source| TapeError::Io { path: path.to_path_buf(), source };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let tmp = temp_path(path);
        let file = File::create(&tmp).map_err(io)?;
        let mut w = Self::new(BufWriter::with_capacity(1 << 20, file), path, options, metadata)?;
        w.rename = Some((tmp, path.to_path_buf()));
        Ok(w)
    }
}

impl<W: Write + Seek> TapeWriter<W> {
    /// Starts a tape on `out` (`label` names it in errors): header, the metadata records, then
    /// a schema and channel per stream.
    pub fn new(out: W, label: &Path, options: &WriterOptions, metadata: &TapeMetadata) -> Result<Self, TapeError> {
        let compression = match options.compression {
            Compression::None => None,
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::Lz4 => Some(mcap::Compression::Lz4),
        };
        let opts = mcap::WriteOptions::new()
            .profile("ros2")
            .library(format!("dovetail/{} {}", env!("CARGO_PKG_VERSION"), mcap::LIBRARY_IDENTIFIER))
            .compression(compression)
            .compression_threads(0)
            .chunk_size(Some(options.chunk_size))
            .emit_summary_records(options.summary)
            .emit_summary_offsets(options.summary)
            .emit_statistics(options.summary)
            .emit_chunk_indexes(options.summary)
            .emit_metadata_indexes(options.summary);
        let mut inner = opts.create(out).map_err(failed(label))?;
        let mut records: Vec<(&str, BTreeMap<String, String>)> = Vec::new();
        if let Some(s) = &metadata.scanner {
            records.push((SCANNER_RECORD, s.to_map()));
        }
        if let Some(g) = &metadata.gnss {
            records.push((GNSS_RECORD, g.to_map()));
        }
        if let Some(m) = &metadata.mission {
            records.push((MISSION_RECORD, m.to_map()));
        }
        for (name, values) in &metadata.records {
            let typed = match name.as_str() {
                SCANNER_RECORD => metadata.scanner.is_some(),
                GNSS_RECORD => metadata.gnss.is_some(),
                MISSION_RECORD => metadata.mission.is_some(),
                _ => false,
            };
            if !typed {
                records.push((name, values.clone()));
            }
        }
        for (name, metadata) in records {
            inner.write_metadata(&Metadata { name: name.to_string(), metadata }).map_err(failed(label))?;
        }
        let mut channels = BTreeMap::new();
        for &s in &options.streams {
            let ty = s.msg_type();
            let schema =
                inner.add_schema(ty.schema_name(), "ros2msg", ty.schema_text().as_bytes()).map_err(failed(label))?;
            let id =
                inner.add_channel(schema, options.topics.get(s), "cdr", &BTreeMap::new()).map_err(failed(label))?;
            channels.insert(s, id);
        }
        // Close the chunk holding the schemas and channels, so that a tape cut short early
        // still tells what its channels are.
        inner.flush().map_err(failed(label))?;
        Ok(TapeWriter { inner: Some(inner), label: label.to_path_buf(), channels, sequence: 0, rename: None })
    }

    /// Writes one message, recorded at its header stamp.
    pub fn write(&mut self, body: &Body) -> Result<(), TapeError> {
        let log_time_ns = u64::try_from(body.stamp().0).unwrap_or(0);
        self.write_recorded_at(body, log_time_ns)
    }

    /// Writes one message with an explicit recording time (ns since 1970).
    pub fn write_recorded_at(&mut self, body: &Body, log_time_ns: u64) -> Result<(), TapeError> {
        let stream = body.stream();
        match body {
            Body::Imu(m) | Body::ImuRaw(m) => self.write_message(stream, m, log_time_ns),
            Body::InsFix(m) | Body::GnssFix(m) => self.write_message(stream, m, log_time_ns),
            Body::InsVelocity(m) => self.write_message(stream, m, log_time_ns),
            Body::ScannerLine(l) => {
                self.write_message(stream, &Image::mono16_line(l.header.clone(), &l.pixels), log_time_ns)
            }
        }
    }

    /// Writes any serializable message on `stream`'s channel. The caller vouches that `msg`
    /// has the stream's layout (tests use this to write bad tapes).
    pub fn write_message<T: Serialize>(&mut self, stream: Stream, msg: &T, log_time_ns: u64) -> Result<(), TapeError> {
        let data = encode(msg).map_err(|detail| TapeError::Write { path: self.label.clone(), detail })?;
        self.write_cdr(stream, &data, log_time_ns)
    }

    /// Writes a raw payload (encapsulation header included) on `stream`'s channel.
    pub fn write_cdr(&mut self, stream: Stream, data: &[u8], log_time_ns: u64) -> Result<(), TapeError> {
        let label = self.label.clone();
        let Some(&channel_id) = self.channels.get(&stream) else {
            let detail = format!("the tape was opened without a channel for {}", stream.name());
            return Err(TapeError::Write { path: label, detail });
        };
        let inner = self
            .inner
            .as_mut()
            .ok_or_else(|| TapeError::Write { path: label.clone(), detail: "already finished".into() })?;
        let header =
            MessageHeader { channel_id, sequence: self.sequence, log_time: log_time_ns, publish_time: log_time_ns };
        self.sequence = self.sequence.wrapping_add(1);
        inner.write_to_known_channel(&header, data).map_err(failed(&label))
    }

    /// Writes one more metadata record (ends the current chunk).
    pub fn write_metadata(&mut self, name: &str, values: &BTreeMap<String, String>) -> Result<(), TapeError> {
        let label = self.label.clone();
        let inner = self
            .inner
            .as_mut()
            .ok_or_else(|| TapeError::Write { path: label.clone(), detail: "already finished".into() })?;
        inner.write_metadata(&Metadata { name: name.to_string(), metadata: values.clone() }).map_err(failed(&label))
    }

    /// Writes the summary and footer, flushes, and (for [`TapeWriter::create`]) renames the
    /// file to its final name. Returns the output stream.
    pub fn finish(mut self) -> Result<W, TapeError> {
        let label = self.label.clone();
        let mut inner = self
            .inner
            .take()
            .ok_or_else(|| TapeError::Write { path: label.clone(), detail: "already finished".into() })?;
        inner.finish().map_err(failed(&label))?;
        let mut out = inner.into_inner();
        out.flush().map_err(|source| TapeError::Io { path: label.clone(), source })?;
        if let Some((tmp, path)) = self.rename.take() {
            std::fs::rename(&tmp, &path).map_err(|source| {
                let _ = std::fs::remove_file(&tmp);
                TapeError::Io { path: path.clone(), source }
            })?;
        }
        Ok(out)
    }
}

impl<W: Write + Seek> Drop for TapeWriter<W> {
    fn drop(&mut self) {
        drop(self.inner.take());
        if let Some((tmp, _)) = self.rename.take() {
            let _ = std::fs::remove_file(tmp);
        }
    }
}
