//! What a tape holds before any message is read: the magic and `ros2` profile of its header,
//! then its schemas, channels, message counts and metadata records — from the summary section
//! when the tape has a readable one (seeking to the footer and to each metadata record), or
//! else by one scan over the whole file (a tape cut short by a power loss has no summary).
//!
//! Must not: decode messages, or load more than the summary section (or one record) at once.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;

use mcap::records::{op, Record};

use super::error::{TapeError, TapeProblem};
use super::scan::{Scanner, Stop, RECORD_LENGTH_LIMIT};

/// One channel of a tape, with its schema.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    pub message_encoding: String,
    /// Empty when the channel has no schema.
    pub schema_name: String,
    pub schema_encoding: String,
    pub schema_text: String,
    /// Whether the channel metadata carries `offered_qos_profiles` (ROS 2 recorders write it).
    pub has_qos: bool,
    /// Message count from the summary's statistics or from the scan; `None` if unknown.
    pub message_count: Option<u64>,
}

/// The tape before its messages.
#[derive(Debug, Default)]
pub(crate) struct TapeIndex {
    pub library: String,
    pub channels: Vec<ChannelInfo>,
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    pub has_summary: bool,
    /// Metadata records the summary indexes but that could not be read.
    pub problems: Vec<TapeProblem>,
}

const MAGIC: &[u8] = mcap::MAGIC;
const FOOTER_LEN: u64 = 1 + 8 + 20; // opcode, length, summary_start, summary_offset_start, crc
const SUMMARY_LIMIT: u64 = 256 << 20;

fn io(path: &Path) -> impl Fn(std::io::Error) -> TapeError + '_ {
    move |source| TapeError::Io { path: path.to_path_buf(), source }
}

fn read_at(f: &mut File, offset: u64, len: u64) -> std::io::Result<Vec<u8>> {
    f.seek(SeekFrom::Start(offset))?;
    let mut buf = Vec::new();
    f.take(len).read_to_end(&mut buf)?;
    Ok(buf)
}

/// Splits `bytes` into (opcode, body) records; `None` if a length runs past the end.
fn records(bytes: &[u8]) -> Option<Vec<(u8, &[u8])>> {
    let mut out = Vec::new();
    let mut rest = bytes;
    while !rest.is_empty() {
        let (&opcode, tail) = rest.split_first()?;
        let (len, tail) = tail.split_first_chunk::<8>()?;
        let len = usize::try_from(u64::from_le_bytes(*len)).ok()?;
        if len > tail.len() {
            return None;
        }
        let (body, tail) = tail.split_at(len);
        out.push((opcode, body));
        rest = tail;
    }
    Some(out)
}

/// Collects schemas, channels, counts and metadata from a sequence of records.
#[derive(Default)]
struct Collector {
    schemas: BTreeMap<u16, (String, String, String)>,
    channels: BTreeMap<u16, mcap::records::Channel>,
    counts: BTreeMap<u16, u64>,
    counted: bool,
    metadata: Vec<(String, BTreeMap<String, String>)>,
    metadata_offsets: Vec<(u64, u64, String)>,
    problems: Vec<TapeProblem>,
}

impl Collector {
    fn take(&mut self, opcode: u8, body: &[u8]) {
        match mcap::parse_record(opcode, body) {
            Ok(Record::Schema { header, data }) => {
                let text = String::from_utf8_lossy(&data).into_owned();
                self.schemas.insert(header.id, (header.name, header.encoding, text));
            }
            Ok(Record::Channel(c)) => {
                self.channels.insert(c.id, c);
            }
            Ok(Record::Message { header, .. }) => *self.counts.entry(header.channel_id).or_insert(0) += 1,
            Ok(Record::Statistics(s)) => {
                self.counts = s.channel_message_counts;
                self.counted = true;
            }
            Ok(Record::Metadata(m)) => self.metadata.push((m.name, m.metadata)),
            Ok(Record::MetadataIndex(i)) => self.metadata_offsets.push((i.offset, i.length, i.name)),
            _ => {}
        }
    }

    fn channels(&self) -> Vec<ChannelInfo> {
        self.channels
            .values()
            .map(|c| {
                let (schema_name, schema_encoding, schema_text) =
                    self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
                ChannelInfo {
                    id: c.id,
                    topic: c.topic.clone(),
                    message_encoding: c.message_encoding.clone(),
                    schema_name,
                    schema_encoding,
                    schema_text,
                    has_qos: c.metadata.contains_key("offered_qos_profiles"),
                    message_count: self.counted.then(|| self.counts.get(&c.id).copied().unwrap_or(0)),
                }
            })
            .collect()
    }
}

/// Checks the magic and the header record; returns the header's library string.
fn check_header(path: &Path, f: &mut File, file_len: u64) -> Result<String, TapeError> {
    if file_len == 0 {
        return Err(TapeError::Empty { path: path.to_path_buf() });
    }
    let start = read_at(f, 0, 8 + 9).map_err(io(path))?;
    let magic = start.get(..MAGIC.len()).unwrap_or(&start);
    if magic != MAGIC {
        let found = magic.iter().map(|b| format!("{b:02x}")).collect::<Vec<_>>().join(" ");
        return Err(TapeError::BadMagic { path: path.to_path_buf(), found });
    }
    let container = |offset: u64, detail: String| TapeError::Container { path: path.to_path_buf(), offset, detail };
    let Some((&opcode, len)) = start.get(8..).and_then(|h| h.split_first()) else {
        return Err(container(8, "the file ends right after the magic".to_string()));
    };
    let len = len.first_chunk::<8>().map(|b| u64::from_le_bytes(*b));
    let len = match (opcode, len) {
        (op::HEADER, Some(len)) if len <= 1 << 20 => len,
        (op::HEADER, _) => return Err(container(9, "the header record's length is cut or absurd".to_string())),
        (other, _) => return Err(container(8, format!("the first record has opcode {other:#04x}, not a header"))),
    };
    let body = read_at(f, 17, len).map_err(io(path))?;
    match mcap::parse_record(op::HEADER, &body) {
        Ok(Record::Header(h)) if h.profile == "ros2" => Ok(h.library),
        Ok(Record::Header(h)) => Err(TapeError::WrongProfile { path: path.to_path_buf(), profile: h.profile }),
        Ok(_) | Err(_) => Err(container(17, "the header record does not parse (cut short?)".to_string())),
    }
}

/// Reads the summary section; `None` when the tape has none (or it is unreadable).
fn read_summary(f: &mut File, file_len: u64) -> Option<Collector> {
    let footer_at = file_len.checked_sub(MAGIC.len() as u64 + FOOTER_LEN)?;
    let tail = read_at(f, footer_at, FOOTER_LEN + MAGIC.len() as u64).ok()?;
    let (footer, magic) = tail.split_at_checked(FOOTER_LEN as usize)?;
    if magic != MAGIC || footer.first() != Some(&op::FOOTER) {
        return None;
    }
    let Ok(Record::Footer(footer)) = mcap::parse_record(op::FOOTER, footer.get(9..)?) else { return None };
    let start = footer.summary_start;
    if start == 0 || start >= footer_at || footer_at - start > SUMMARY_LIMIT {
        return None;
    }
    let bytes = read_at(f, start, footer_at - start).ok()?;
    let mut c = Collector::default();
    for (opcode, body) in records(&bytes)? {
        c.take(opcode, body);
    }
    if c.channels.is_empty() || !c.counted {
        return None; // a writer that did not repeat channels or statistics: scan instead
    }
    for (offset, length, name) in std::mem::take(&mut c.metadata_offsets) {
        let bytes = read_at(f, offset, length.min(RECORD_LENGTH_LIMIT as u64)).unwrap_or_default();
        match records(&bytes).as_deref() {
            Some(&[(op::METADATA, body)]) => c.take(op::METADATA, body),
            _ => c.problems.push(TapeProblem::Metadata {
                record: name,
                detail: format!("the record the summary indexes at byte {offset} is unreadable"),
            }),
        }
    }
    Some(c)
}

/// Reads everything about the tape at `path` except its messages.
pub(crate) fn read_index(path: &Path) -> Result<TapeIndex, TapeError> {
    let mut f = File::open(path).map_err(io(path))?;
    let file_len = f.metadata().map_err(io(path))?.len();
    let library = check_header(path, &mut f, file_len)?;
    if let Some(c) = read_summary(&mut f, file_len) {
        let channels = c.channels();
        return Ok(TapeIndex { library, channels, metadata: c.metadata, has_summary: true, problems: c.problems });
    }
    f.seek(SeekFrom::Start(0)).map_err(io(path))?;
    let mut scanner = Scanner::new(BufReader::with_capacity(1 << 20, f));
    let mut c = Collector { counted: true, ..Default::default() };
    let mut messages = 0;
    let mut problems = Vec::new();
    let mut done = false;
    let mut chunk = Vec::new();
    while !done {
        let mut end_of_data = false;
        let step = scanner.step(&mut chunk, |r| {
            end_of_data = r.opcode == op::DATA_END;
            messages += u64::from(r.opcode == op::MESSAGE);
            c.take(r.opcode, r.body);
        });
        done = match step {
            Ok(more) => !more || end_of_data,
            Err(Stop::Io(source)) => return Err(TapeError::Io { path: path.to_path_buf(), source }),
            Err(Stop::Truncated { offset }) => {
                problems.push(TapeProblem::Truncated { offset, messages });
                true
            }
            Err(Stop::Corrupt { offset, detail, resumable }) => {
                problems.push(TapeProblem::Corrupt { offset, messages, detail, resumed: resumable });
                !resumable
            }
        };
    }
    if c.channels.is_empty() {
        let detail = match problems.first() {
            Some(TapeProblem::Truncated { .. }) => {
                "the file ends mid-record (cut short?) before any channel is defined"
            }
            Some(_) => "the container is corrupt before any channel is defined",
            None => "",
        };
        if let Some(offset) = problems.first().and_then(TapeProblem::offset) {
            return Err(TapeError::Container { path: path.to_path_buf(), offset, detail: detail.to_string() });
        }
    }
    Ok(TapeIndex { library, channels: c.channels(), metadata: c.metadata, has_summary: false, problems: vec![] })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn record_splitting_refuses_lengths_past_the_end() {
        let mut bytes = vec![op::METADATA];
        bytes.extend(u64::MAX.to_le_bytes());
        assert!(records(&bytes).is_none());
        let mut ok = vec![op::DATA_END];
        ok.extend(4u64.to_le_bytes());
        ok.extend([0, 0, 0, 0]);
        assert_eq!(records(&ok).unwrap(), vec![(op::DATA_END, &[0u8, 0, 0, 0][..])]);
    }
}
