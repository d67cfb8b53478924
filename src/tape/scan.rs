//! Streaming over the records of an MCAP file with the `mcap` crate's sans-io linear reader:
//! bytes are fed exactly as the reader asks for them (so the count fed is the file offset the
//! reader has reached, which problems report), chunks are decompressed incrementally (so every
//! record before a cut is yielded), and a record-length limit keeps corrupt lengths from
//! allocating absurd buffers. Memory held: one record, or one decompression window.
//!
//! Must not: interpret records beyond classifying why a scan stopped.

use std::io::Read;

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
pub(crate) struct Scanner<R: Read> {
    src: R,
    reader: LinearReader,
    fed: u64,
}

impl<R: Read> Scanner<R> {
    /// A scan from the start of the file (magic included).
    pub(crate) fn new(src: R) -> Self {
        let options =
            LinearReaderOptions::default().with_validate_chunk_crcs(true).with_record_length_limit(RECORD_LENGTH_LIMIT);
        Scanner { src, reader: LinearReader::new_with_options(options), fed: 0 }
    }

    /// The file offset up to which bytes have been read.
    pub(crate) fn offset(&self) -> u64 {
        self.fed
    }

    /// Hands the next record (opcode, body) to `visit`; `Ok(false)` at the end of the file.
    pub(crate) fn step(&mut self, visit: impl FnOnce(u8, &[u8])) -> Result<bool, Stop> {
        loop {
            let need = match self.reader.next_event() {
                None => return Ok(false),
                Some(Err(e)) => return Err(classify(e, self.fed)),
                Some(Ok(LinearReadEvent::Record { opcode, data })) => {
                    visit(opcode, data);
                    return Ok(true);
                }
                Some(Ok(LinearReadEvent::ReadRequest(need))) => need,
            };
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
        }
    }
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
        assert!(matches!(s.step(|_, _| {}), Err(Stop::Truncated { offset: 0 })));
    }

    #[test]
    fn bad_magic_is_corrupt() {
        let mut s = Scanner::new(&b"not an mcap file at all"[..]);
        assert!(matches!(s.step(|_, _| {}), Err(Stop::Corrupt { resumable: false, .. })));
    }
}
