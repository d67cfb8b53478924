//! Streaming over the records of an MCAP file with the `mcap` crate's sans-io linear reader.
//! Bytes are fed exactly as the reader asks for them, so the count fed is the file offset the
//! reader has reached (which problems report), and a record-length limit keeps corrupt lengths
//! from allocating absurd buffers.
//!
//! Chunks come whole: the reader hands over each chunk record, whose records are decompressed
//! in one call, checked against the chunk's CRC in one pass and split by their lengths before
//! any is visited. The first record that this cannot vouch for — a chunk cut short, a failed
//! CRC or decompression, an unknown compression, any error of the reader — is read again from
//! its first byte, and the rest of the file with it, record by record: chunks decompressed
//! incrementally and their CRCs checked after their records, so every record before a cut or
//! a corrupt byte is visited, and every problem is found at the offset and in the words of
//! that reading. Memory held: one chunk and its records, or one record and one decompression
//! window.
//!
//! Must not: interpret records beyond classifying why a scan stopped.

use std::io::{Read, Seek, SeekFrom};

use mcap::records::op;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;

/// Longest record accepted (a scan line of 30,000 samples is 60 kB; schemas are a few kB).
pub(crate) const RECORD_LENGTH_LIMIT: usize = 64 << 20;

/// Why a scan stopped or skipped.
#[derive(Debug)]
pub(crate) enum Stop {
    /// The file ends in the middle of a record.
    Truncated { offset: u64 },
    /// The container is corrupt; `resumable` when the scan can go on with the next record
    /// (a chunk whose CRC failed after its records were read).
    Corrupt { offset: u64, detail: String, resumable: bool },
    /// Reading the file failed.
    Io(std::io::Error),
}

/// A linear scan over `R`.
pub(crate) struct Scanner<R: Read + Seek> {
    src: R,
    reader: LinearReader,
    fed: u64,
    /// Whether chunks come whole (until the first record read again record by record).
    whole_chunks: bool,
    /// The file offset where the next record starts, while chunks come whole.
    record_start: u64,
    zstd: Option<zstd::bulk::Decompressor<'static>>,
}

/// A record a scan found.
pub(crate) struct Record<'a> {
    pub(crate) opcode: u8,
    pub(crate) body: &'a [u8],
    /// Where `body` starts in the chunk buffer handed to [`Scanner::step`], when it lies there
    /// (a record of a compressed chunk): the caller may keep that buffer instead of copying.
    pub(crate) in_chunk: Option<usize>,
}

impl<R: Read + Seek> Scanner<R> {
    /// A scan from the start of the file (magic included).
    pub(crate) fn new(src: R) -> Self {
        let options =
            LinearReaderOptions::default().with_emit_chunks(true).with_record_length_limit(RECORD_LENGTH_LIMIT);
        Scanner {
            src,
            reader: LinearReader::new_with_options(options),
            fed: 0,
            whole_chunks: true,
            record_start: 0,
            zstd: None,
        }
    }

    /// The file offset up to which bytes have been read.
    pub(crate) fn offset(&self) -> u64 {
        self.fed
    }

    /// Hands the next record to `visit` — or every record of the next chunk, in order, up to a
    /// data-end record, the chunk decompressed into `chunk` (cleared first); `Ok(false)` at the
    /// end of the file.
    pub(crate) fn step(&mut self, chunk: &mut Vec<u8>, mut visit: impl FnMut(Record)) -> Result<bool, Stop> {
        loop {
            let whole_chunks = self.whole_chunks;
            let need = match self.reader.next_event() {
                None => return Ok(false),
                Some(Err(e)) if !whole_chunks => return Err(classify(e, self.fed)),
                Some(Err(_)) => None,
                Some(Ok(LinearReadEvent::Record { opcode: op::CHUNK, data })) if whole_chunks => {
                    chunk.clear();
                    match chunk_records(data, &mut self.zstd, chunk) {
                        Some((records, decompressed)) => {
                            for (at, opcode, body) in split_records(records) {
                                visit(Record { opcode, body, in_chunk: decompressed.then_some(at) });
                                if opcode == op::DATA_END {
                                    break;
                                }
                            }
                            self.record_start = self.fed;
                            return Ok(true);
                        }
                        None => {
                            chunk.clear();
                            None
                        }
                    }
                }
                Some(Ok(LinearReadEvent::Record { opcode, data })) => {
                    visit(Record { opcode, body: data, in_chunk: None });
                    self.record_start = self.fed;
                    // Only the end magic follows a footer: nothing to read again from there.
                    self.whole_chunks &= opcode != op::FOOTER;
                    return Ok(true);
                }
                Some(Ok(LinearReadEvent::ReadRequest(need))) => Some(need),
            };
            match need {
                Some(need) => self.feed(need)?,
                None => self.read_again_record_by_record()?,
            }
        }
    }

    fn feed(&mut self, need: usize) -> Result<(), Stop> {
        let buf = self.reader.insert(need);
        let got = loop {
            match self.src.read(buf) {
                Ok(n) => break n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(Stop::Io(e)),
            }
        };
        self.reader.notify_read(got);
        self.fed += got as u64;
        Ok(())
    }

    /// Goes back to the start of the record being read and reads on record by record.
    fn read_again_record_by_record(&mut self) -> Result<(), Stop> {
        self.src.seek(SeekFrom::Start(self.record_start)).map_err(Stop::Io)?;
        let options = LinearReaderOptions::default()
            .with_validate_chunk_crcs(true)
            .with_record_length_limit(RECORD_LENGTH_LIMIT)
            .with_skip_start_magic(self.record_start > 0);
        self.reader = LinearReader::new_with_options(options);
        self.fed = self.record_start;
        self.whole_chunks = false;
        Ok(())
    }
}

/// The records of a chunk (its `records` field, decompressed into `out` when compressed, and
/// whether they were), when the chunk is whole, its compression none or zstd, its decompressed
/// size as declared and within the record-length limit, its CRC right (or zero: not recorded)
/// and every record in it whole; `None` otherwise.
fn chunk_records<'a>(
    body: &'a [u8],
    zstd: &mut Option<zstd::bulk::Decompressor<'static>>,
    out: &'a mut Vec<u8>,
) -> Option<(&'a [u8], bool)> {
    // Message start and end times (u64 each), uncompressed size (u64), uncompressed CRC (u32),
    // compression (u32 length + text), compressed size (u64), the records, padding.
    let (head, rest) = body.split_first_chunk::<32>()?;
    let uncompressed_size = u64::from_le_bytes(*head[16..24].first_chunk::<8>()?);
    let crc = u32::from_le_bytes(*head[24..28].first_chunk::<4>()?);
    let compression_len = usize::try_from(u32::from_le_bytes(*head[28..32].first_chunk::<4>()?)).ok()?;
    let (compression, rest) = rest.split_at_checked(compression_len)?;
    let (compressed_size, rest) = rest.split_first_chunk::<8>()?;
    let compressed = rest.get(..usize::try_from(u64::from_le_bytes(*compressed_size)).ok()?)?;
    let records: &[u8] = match compression {
        b"" => compressed,
        b"zstd" => {
            let size = usize::try_from(uncompressed_size).ok().filter(|n| *n <= RECORD_LENGTH_LIMIT)?;
            let decompressor = match zstd {
                Some(d) => d,
                None => zstd.insert(zstd::bulk::Decompressor::new().ok()?),
            };
            out.reserve_exact(size);
            let wrote = decompressor.decompress_to_buffer(compressed, out).ok()?;
            (wrote == size).then_some(out.as_slice())?
        }
        _ => return None,
    };
    if crc != 0 && crc32fast::hash(records) != crc {
        return None;
    }
    let mut rest = records;
    while !rest.is_empty() {
        let (head, after) = rest.split_first_chunk::<9>()?;
        let len = u64::from_le_bytes(*head[1..].first_chunk::<8>()?);
        rest = after.get(usize::try_from(len).ok().filter(|n| *n <= RECORD_LENGTH_LIMIT)?..)?;
    }
    Some((records, !compression.is_empty()))
}

/// The position of the body in `records`, the opcode and the body of each record in `records`,
/// which `chunk_records` found whole.
fn split_records(records: &[u8]) -> impl Iterator<Item = (usize, u8, &[u8])> {
    let mut at = 0;
    std::iter::from_fn(move || {
        let (head, after) = records.get(at..)?.split_first_chunk::<9>()?;
        let len = usize::try_from(u64::from_le_bytes(*head[1..].first_chunk::<8>()?)).ok()?;
        let body = after.get(..len)?;
        at += 9 + len;
        Some((at - len, head[0], body))
    })
}

fn classify(e: McapError, offset: u64) -> Stop {
    match e {
        McapError::UnexpectedEof => Stop::Truncated { offset },
        McapError::Io(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => Stop::Truncated { offset },
        e @ McapError::BadChunkCrc { .. } => Stop::Corrupt { offset, detail: e.to_string(), resumable: true },
        McapError::RecordTooLarge { opcode, len } => Stop::Corrupt {
            offset,
            detail: format!("a record (opcode {opcode:#04x}) claims {len} bytes, beyond any sane length"),
            resumable: false,
        },
        McapError::ChunkTooLarge(len) => Stop::Corrupt {
            offset,
            detail: format!("a chunk claims {len} bytes, beyond any sane length"),
            resumable: false,
        },
        e => Stop::Corrupt { offset, detail: e.to_string(), resumable: false },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_stream_is_truncated_not_a_panic() {
        let mut s = Scanner::new(std::io::empty());
        assert!(matches!(s.step(&mut Vec::new(), |_| {}), Err(Stop::Truncated { offset: 0 })));
    }

    #[test]
    fn bad_magic_is_corrupt() {
        let mut s = Scanner::new(std::io::Cursor::new(b"not an mcap file at all"));
        assert!(matches!(s.step(&mut Vec::new(), |_| {}), Err(Stop::Corrupt { resumable: false, .. })));
    }

    /// A small tape of 4 kB chunks: 300 messages of 0 to 290 bytes.
    fn tape(compression: Option<mcap::Compression>) -> Vec<u8> {
        let mut file = std::io::Cursor::new(Vec::new());
        let mut w =
            mcap::WriteOptions::new().compression(compression).chunk_size(Some(4096)).create(&mut file).unwrap();
        let schema = w.add_schema("s", "ros2msg", b"uint8[] x").unwrap();
        let channel = w.add_channel(schema, "/t", "cdr", &std::collections::BTreeMap::new()).unwrap();
        for k in 0..300u32 {
            let data: Vec<u8> = (0..k % 97 * 3).map(|i| (i ^ k) as u8).collect();
            let header = mcap::records::MessageHeader {
                channel_id: channel,
                sequence: k,
                log_time: u64::from(k),
                publish_time: u64::from(k),
            };
            w.write_to_known_channel(&header, &data).unwrap();
        }
        w.finish().unwrap();
        drop(w);
        file.into_inner()
    }

    /// Every record a scan visits and every stop, up to the end or a stop it cannot go past.
    fn trace(mut s: Scanner<std::io::Cursor<Vec<u8>>>) -> Vec<String> {
        let mut seen = Vec::new();
        let mut chunk = Vec::new();
        loop {
            let step = s.step(&mut chunk, |r| seen.push(format!("{:#04x} {}", r.opcode, crc32fast::hash(r.body))));
            match step {
                Ok(true) => {}
                Ok(false) => return seen,
                Err(stop) => {
                    let resumable = matches!(stop, Stop::Corrupt { resumable: true, .. });
                    seen.push(format!("{stop:?}"));
                    if !resumable {
                        return seen;
                    }
                }
            }
        }
    }

    fn record_by_record(bytes: &[u8]) -> Scanner<std::io::Cursor<Vec<u8>>> {
        let mut s = Scanner::new(std::io::Cursor::new(bytes.to_vec()));
        s.read_again_record_by_record().unwrap();
        s
    }

    #[test]
    fn whole_chunks_visit_and_stop_exactly_as_record_by_record_reading_on_cut_and_flipped_tapes() {
        for compression in [Some(mcap::Compression::Zstd), None] {
            let good = tape(compression);
            let whole = trace(Scanner::new(std::io::Cursor::new(good.clone())));
            assert_eq!(whole, trace(record_by_record(&good)));
            assert!(whole.len() > 300 && whole.iter().all(|t| !t.contains("Corrupt")), "{whole:?}");
            let mut s = Scanner::new(std::io::Cursor::new(good.clone()));
            let (mut data_end, mut chunk, mut in_chunk) = (false, Vec::new(), 0);
            while !data_end {
                let mut placed = Vec::new();
                let step = s.step(&mut chunk, |r| {
                    data_end |= r.opcode == op::DATA_END;
                    placed.extend(r.in_chunk.map(|at| (at..at + r.body.len(), r.body.to_vec())));
                });
                assert!(step.unwrap(), "a data-end record");
                for (range, body) in placed {
                    assert_eq!(chunk[range], body[..], "a body where the scan says it lies");
                    in_chunk += 1;
                }
            }
            assert!(s.whole_chunks, "a sound tape is read in whole chunks");
            assert_eq!(in_chunk > 300, compression.is_some(), "{in_chunk} records found in decompressed chunks");
            for cut in (0..good.len()).step_by(193) {
                let bytes = &good[..cut];
                let whole = trace(Scanner::new(std::io::Cursor::new(bytes.to_vec())));
                assert_eq!(whole, trace(record_by_record(bytes)), "cut at {cut}");
                assert!(whole.last().is_some_and(|t| t.starts_with("Truncated")), "cut at {cut}: {whole:?}");
            }
            let mut corrupt = 0;
            for at in (8..good.len() - 8).step_by(89) {
                let mut bytes = good.clone();
                bytes[at] ^= 0x5A;
                let whole = trace(Scanner::new(std::io::Cursor::new(bytes.clone())));
                assert_eq!(whole, trace(record_by_record(&bytes)), "flip at {at}");
                corrupt += usize::from(whole.iter().any(|t| t.contains("Corrupt")));
            }
            assert!(corrupt > 10, "{corrupt} flips found corrupt");
        }
    }
}
