//! A tape cut short (a power loss mid-chunk) still yields every complete message before the
//! cut, with a warning naming the offset. With uncompressed chunks "complete" is exact: a
//! message is complete when its payload lies wholly before the cut, found by searching the
//! file for each payload's bytes.

use std::collections::BTreeSet;

use dovetail::tape::{cdr, Body, Compression, Image, TapeProblem, WriterOptions};

use super::fixtures::Flight;
use super::{quiet, read_all};

fn payload(b: &Body) -> Vec<u8> {
    match b {
        Body::Imu(m) | Body::ImuRaw(m) => cdr::encode(m),
        Body::InsFix(m) | Body::GnssFix(m) => cdr::encode(m),
        Body::InsVelocity(m) => cdr::encode(m),
        Body::ScannerLine(l) => cdr::encode(&Image::mono16_line(l.header.clone(), &l.pixels)),
    }
    .unwrap()
}

/// Deterministic offsets spread over `lo..hi` (a fixed LCG: reproducible, no seed to pass).
fn offsets(lo: usize, hi: usize, n: usize) -> Vec<usize> {
    let mut x: u64 = 0x2545_f491_4f6c_dd1d;
    (0..n)
        .map(|_| {
            x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            lo + (x >> 33) as usize % (hi - lo)
        })
        .collect()
}

fn truncated(problems: &[TapeProblem]) -> Option<(u64, u64)> {
    problems.iter().find_map(|p| match p {
        TapeProblem::Truncated { offset, messages } => Some((*offset, *messages)),
        _ => None,
    })
}

#[test]
fn a_cut_uncompressed_tape_yields_exactly_the_complete_messages_before_the_cut() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.mcap");
    let flight = Flight { seconds: 4.0, ..Flight::default() };
    flight.write(&full, &WriterOptions { compression: Compression::None, chunk_size: 32 << 10, ..Default::default() });
    let bytes = std::fs::read(&full).unwrap();
    let mut ends = Vec::new();
    let mut from = 0;
    for (b, _) in flight.messages() {
        let p = payload(&b);
        let at = from + bytes[from..].windows(p.len()).position(|w| w == p.as_slice()).expect("payload in file");
        ends.push(at + p.len());
        from = at + p.len();
    }
    let cut_path = dir.path().join("cut.mcap");
    for cut in offsets(bytes.len() / 10, *ends.last().unwrap(), 25) {
        std::fs::write(&cut_path, &bytes[..cut]).unwrap();
        let (tape, read, problems) = read_all(&cut_path, &quiet());
        assert!(!tape.has_summary);
        let got: BTreeSet<u64> = read.iter().map(|m| m.index).collect();
        let expected: BTreeSet<u64> = (0..ends.len() as u64).filter(|k| ends[*k as usize] <= cut).collect();
        assert_eq!(got, expected, "cut at byte {cut} of {}", bytes.len());
        let (offset, messages) =
            truncated(&problems).unwrap_or_else(|| panic!("cut at {cut}: no warning: {problems:?}"));
        assert_eq!(offset, cut as u64, "the warning names the cut");
        assert_eq!(messages, expected.len() as u64);
    }
}

#[test]
fn a_cut_zstd_tape_yields_the_messages_of_the_chunk_it_cuts() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.mcap");
    let flight = Flight { seconds: 20.0, ..Flight::default() };
    flight.write(&full, &WriterOptions::default());
    let bytes = std::fs::read(&full).unwrap();
    let total = flight.messages().len() as u64;
    let cut_path = dir.path().join("cut.mcap");
    let mut last = 0;
    // Cuts at growing offsets yield growing prefixes of the file's messages.
    let mut cuts = offsets(bytes.len() / 10, bytes.len() * 9 / 10, 12);
    cuts.sort_unstable();
    for cut in cuts {
        std::fs::write(&cut_path, &bytes[..cut]).unwrap();
        let (_, read, problems) = read_all(&cut_path, &quiet());
        let got: BTreeSet<u64> = read.iter().map(|m| m.index).collect();
        let n = got.len() as u64;
        assert_eq!(got, (0..n).collect(), "cut at {cut}: a prefix of the messages");
        assert!(n >= last && n < total, "cut at {cut}: {n} messages after {last}");
        assert!(n as f64 >= 0.8 * total as f64 * cut as f64 / bytes.len() as f64, "cut at {cut}: only {n} of {total}");
        assert_eq!(truncated(&problems).map(|t| t.1), Some(n), "cut at {cut}: {problems:?}");
        last = n;
    }
}
