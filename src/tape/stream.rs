//! Streaming a tape's messages. A reading thread scans the file (I/O; each chunk read whole,
//! decompressed in one call and checked against its CRC in one pass, see `scan`) and hands
//! over batches through a bounded channel: a decompressed chunk whole, with the places of the
//! wanted channels' payloads in it, or payloads copied from records outside compressed chunks.
//! The caller's thread decodes and checks each payload and merges the messages in stamp order
//! within the reorder window. The reading half costs less CPU than the `mcap` crate's
//! record-by-record iteration (which decompresses into one record at a time), the decoding
//! half (CDR fast path, checks, merge) about as much as the reading half, so on two free cores
//! the stream keeps pace with bare record iteration; memory stays at a few batches (a chunk
//! each) and one window of messages whatever the tape's length. Everything lost on the way (a
//! cut, a corrupt record, a bad payload, a late or repeated stamp) becomes a [`TapeProblem`]
//! kept on the stream and logged once as a warning.
//!
//! Must not: deliver a message that failed a check, or buffer more than the bounded batches.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::sync::Arc;

use mcap::records::op;

use super::cdr::decode_message;
use super::error::TapeProblem;
use super::merge::Merger;
use super::reader::ReadOptions;
use super::scan::{Scanner, Stop};
use super::{Stream, TapeMessage};

/// Warnings logged per kind of problem before the rest are only counted.
const LOGGED_PER_KIND: u64 = 20;
/// A batch is sent when it holds this many records or copied payload bytes, or one chunk.
const BATCH_RECORDS: usize = 2048;
const BATCH_BYTES: usize = 1 << 20;
/// Batches in flight between the reading thread and the caller.
const BATCHES_IN_FLIGHT: usize = 2;

/// One message record as the reading thread found it.
enum Item {
    /// A message of a wanted channel; its payload is `chunk[start..end]` of the batch when
    /// `in_chunk`, else `data[start..end]`.
    Wanted { index: u64, channel_id: u16, log_time_ns: u64, start: usize, end: usize, in_chunk: bool },
    /// A message of a channel no stream uses.
    Other { index: u64, channel_id: u16 },
    /// A problem of the container (the last item of the stream unless resumable); boxed, so
    /// that the frequent items stay small.
    Problem(Box<TapeProblem>),
}

#[derive(Default)]
struct Batch {
    /// Payloads copied from records outside compressed chunks.
    data: Vec<u8>,
    /// The decompressed records of at most one chunk, kept whole instead of copied.
    chunk: Vec<u8>,
    items: Vec<Item>,
    last: bool,
}

/// Scans `file` and sends batches until the end, a fatal problem, or a dropped receiver;
/// batches the caller is done with come back through `spent` to be filled again.
fn read_file(file: File, wanted: Vec<u16>, tx: SyncSender<Batch>, spent: Receiver<Batch>) {
    // Chunk records are read whole: reads longer than the buffer go straight to the file.
    let mut scanner = Scanner::new(BufReader::with_capacity(64 << 10, file));
    let mut index = 0u64;
    loop {
        let mut batch = match spent.try_recv() {
            Ok(mut b) => {
                b.data.clear();
                b.chunk.clear();
                b.items.clear();
                b
            }
            Err(_) => Batch::default(),
        };
        while batch.items.len() < BATCH_RECORDS
            && batch.data.len() < BATCH_BYTES
            && batch.chunk.is_empty()
            && !batch.last
        {
            let mut end_of_data = false;
            let Batch { data, chunk, items, .. } = &mut batch;
            let step = scanner.step(chunk, |r| match r.opcode {
                op::MESSAGE => {
                    let item = match message_record(r.body) {
                        Some((channel_id, log_time_ns, payload)) if wanted.contains(&channel_id) => {
                            let (start, in_chunk) = match r.in_chunk {
                                Some(at) => (at + MESSAGE_HEADER_LEN, true),
                                None => {
                                    data.extend_from_slice(payload);
                                    (data.len() - payload.len(), false)
                                }
                            };
                            let end = start + payload.len();
                            Item::Wanted { index, channel_id, log_time_ns, start, end, in_chunk }
                        }
                        Some((channel_id, ..)) => Item::Other { index, channel_id },
                        None => Item::Problem(Box::new(TapeProblem::Decode {
                            index,
                            topic: "?".to_string(),
                            detail: "the message record is shorter than its header".to_string(),
                        })),
                    };
                    items.push(item);
                    index += 1;
                }
                op::DATA_END => end_of_data = true,
                _ => {}
            });
            let messages = index;
            match step {
                Ok(more) => batch.last = !more || end_of_data,
                Err(Stop::Io(e)) => {
                    let offset = scanner.offset();
                    let p = TapeProblem::Corrupt { offset, messages, detail: e.to_string(), resumed: false };
                    batch.items.push(Item::Problem(Box::new(p)));
                    batch.last = true;
                }
                Err(Stop::Truncated { offset }) => {
                    batch.items.push(Item::Problem(Box::new(TapeProblem::Truncated { offset, messages })));
                    batch.last = true;
                }
                Err(Stop::Corrupt { offset, detail, resumable }) => {
                    let p = TapeProblem::Corrupt { offset, messages, detail, resumed: resumable };
                    batch.items.push(Item::Problem(Box::new(p)));
                    batch.last = !resumable;
                }
            }
        }
        let last = batch.last;
        if tx.send(batch).is_err() || last {
            return;
        }
    }
}

/// The fixed header of a message record: channel id u16, sequence u32, log and publish times
/// u64, little-endian.
const MESSAGE_HEADER_LEN: usize = 22;

/// A message record's channel id, log time and payload, read directly from its fixed header as
/// `mcap::parse_record` reads it; `None` when the record is shorter than that header.
fn message_record(body: &[u8]) -> Option<(u16, u64, &[u8])> {
    let (head, payload) = body.split_first_chunk::<MESSAGE_HEADER_LEN>()?;
    let channel_id = u16::from_le_bytes([head[0], head[1]]);
    let log_time_ns = u64::from_le_bytes(*head[6..14].first_chunk::<8>()?);
    Some((channel_id, log_time_ns, payload))
}

/// The decoded messages of a tape in stamp order; problems are kept as they are found.
pub struct MessageStream {
    path: PathBuf,
    rx: Receiver<Batch>,
    spent: SyncSender<Batch>,
    batch: Batch,
    next_item: usize,
    /// The wanted channels: id, stream and topic (a few, so a short list beats a hash map).
    channels: Vec<(u16, Stream, Arc<str>)>,
    known: Vec<u16>,
    merger: Merger,
    ended: bool,
    seen: u64,
    raw_counts: BTreeMap<u16, u64>,
    problems: Vec<TapeProblem>,
    problem_counts: BTreeMap<&'static str, u64>,
    log: bool,
    max_kept: usize,
}

impl MessageStream {
    /// Starts reading `file` (the tape at `path`) on a new thread.
    pub(crate) fn start(
        path: &Path,
        file: File,
        channels: HashMap<u16, (Stream, Arc<str>)>,
        known: Vec<u16>,
        options: &ReadOptions,
    ) -> Self {
        let (tx, rx) = sync_channel(BATCHES_IN_FLIGHT);
        let (spent, spent_rx) = sync_channel(BATCHES_IN_FLIGHT + 1);
        let mut channels: Vec<(u16, Stream, Arc<str>)> =
            channels.into_iter().map(|(id, (stream, topic))| (id, stream, topic)).collect();
        channels.sort_by_key(|c| c.0);
        let wanted: Vec<u16> = channels.iter().map(|c| c.0).collect();
        let topic_of =
            |s: Stream| channels.iter().find(|c| c.1 == s).map_or_else(|| s.default_topic().into(), |c| c.2.clone());
        let merger = Merger::new(options.reorder_window_ns, topic_of);
        std::thread::spawn(move || read_file(file, wanted, tx, spent_rx));
        MessageStream {
            path: path.to_path_buf(),
            rx,
            spent,
            batch: Batch::default(),
            next_item: 0,
            channels,
            known,
            merger,
            ended: false,
            seen: 0,
            raw_counts: BTreeMap::new(),
            problems: Vec::new(),
            problem_counts: BTreeMap::new(),
            log: options.log_problems,
            max_kept: options.max_kept_problems,
        }
    }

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
        self.seen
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

    /// Takes the next item into the merger; false when the file has no more.
    fn take_item(&mut self) -> bool {
        while self.next_item >= self.batch.items.len() {
            if self.batch.last {
                return false;
            }
            match self.rx.recv() {
                Ok(b) => {
                    let done = std::mem::replace(&mut self.batch, b);
                    let _ = self.spent.try_send(done); // recycled when the reader has room
                }
                Err(_) => {
                    let detail = "the reading thread stopped unexpectedly".to_string();
                    self.report(TapeProblem::Corrupt { offset: 0, messages: self.seen, detail, resumed: false });
                    return false;
                }
            }
            self.next_item = 0;
        }
        let i = self.next_item;
        self.next_item += 1;
        let (index, channel_id, log_time_ns, start, end, in_chunk) = match &mut self.batch.items[i] {
            Item::Problem(p) => {
                let p =
                    std::mem::replace(&mut **p, TapeProblem::Metadata { record: String::new(), detail: String::new() });
                if matches!(p, TapeProblem::Decode { .. }) {
                    self.seen += 1;
                }
                self.report(p);
                return true;
            }
            Item::Other { index, channel_id } => {
                let (index, channel_id) = (*index, *channel_id);
                self.seen += 1;
                *self.raw_counts.entry(channel_id).or_insert(0) += 1;
                if !self.known.contains(&channel_id) {
                    self.report(TapeProblem::UnknownChannel { index, channel_id });
                }
                return true;
            }
            Item::Wanted { index, channel_id, log_time_ns, start, end, in_chunk } => {
                (*index, *channel_id, *log_time_ns, *start, *end, *in_chunk)
            }
        };
        self.seen += 1;
        *self.raw_counts.entry(channel_id).or_insert(0) += 1;
        let Some((_, stream, topic)) = self.channels.iter().find(|c| c.0 == channel_id) else { return true };
        let payloads = if in_chunk { &self.batch.chunk } else { &self.batch.data };
        let data = payloads.get(start..end).unwrap_or_default();
        match decode_message(*stream, data, index, topic, log_time_ns) {
            Ok((msg, warning)) => {
                if let Some(w) = warning {
                    self.report(*w);
                }
                if let Some(p) = self.merger.push(msg) {
                    self.report(p);
                }
            }
            Err(p) => self.report(*p),
        }
        true
    }
}

impl Iterator for MessageStream {
    type Item = TapeMessage;

    fn next(&mut self) -> Option<TapeMessage> {
        loop {
            while let Some(r) = self.merger.pop(self.ended) {
                match r {
                    Ok(m) => return Some(*m),
                    Err(p) => self.report(p),
                }
            }
            if self.ended {
                return None;
            }
            self.ended = !self.take_item();
        }
    }
}
