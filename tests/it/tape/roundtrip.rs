//! A synthetic flight written by `TapeWriter` reads back message for message, in stamp order,
//! with every compression, with and without a summary section.

use dovetail::tape::{Compression, ReadOptions, Stream, WriterOptions};

use super::fixtures::{in_stamp_order, metadata, Flight};
use super::read_all;

fn round_trip(options: WriterOptions, flight: &Flight) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flight.mcap");
    flight.write(&path, &options);
    let written = flight.messages();
    let (tape, read, problems) = read_all(&path, &ReadOptions::default());
    assert!(problems.is_empty(), "{options:?}: {problems:?}");
    assert_eq!(tape.has_summary, options.summary);
    assert_eq!(tape.metadata, metadata());
    assert_eq!(read.len(), written.len(), "{options:?}");
    let expected = in_stamp_order(&written);
    for (i, (m, e)) in read.iter().zip(&expected).enumerate() {
        assert_eq!(&m.body, e, "{options:?}: message {i} of the merged stream");
    }
    assert!(read.windows(2).all(|w| w[0].stamp <= w[1].stamp));
    let lines: Vec<u64> = read.iter().filter(|m| m.body.stream() == Stream::ScannerLine).map(|m| m.seq).collect();
    assert_eq!(lines, (0..lines.len() as u64).collect::<Vec<_>>(), "scan line numbers run 0, 1, 2, …");
    for c in &tape.channels {
        assert_eq!(c.message_encoding, "cdr");
        assert_eq!(c.schema_encoding, "ros2msg");
    }
}

#[test]
fn every_compression_with_and_without_summary_reads_back_exactly() {
    let flight = Flight { seconds: 4.0, ..Flight::default() };
    for compression in [Compression::None, Compression::Zstd, Compression::Lz4] {
        for summary in [true, false] {
            round_trip(
                WriterOptions { compression, summary, chunk_size: 64 << 10, ..WriterOptions::default() },
                &flight,
            );
        }
    }
}

#[test]
fn messages_written_late_within_the_window_come_out_in_stamp_order() {
    // GNSS written 1.9 s after its stamp: out of order across channels, inside the 2 s window.
    let flight = Flight { seconds: 6.0, gnss_delay_ns: 1_900_000_000, ..Flight::default() };
    round_trip(WriterOptions::default(), &flight);
}

#[test]
fn the_writer_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let flight = Flight { seconds: 3.0, ..Flight::default() };
    let (a, b) = (dir.path().join("a.mcap"), dir.path().join("b.mcap"));
    flight.write(&a, &WriterOptions::default());
    flight.write(&b, &WriterOptions::default());
    assert_eq!(std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names.len(), 2, "no temporary files left: {names:?}");
}

#[test]
fn topics_a_recorder_renamed_are_found_by_type_but_fixes_never_for_one_another() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("renamed.mcap");
    let flight = Flight { seconds: 2.0, ..Flight::default() };
    let mut topics = dovetail::tape::TopicNames {
        imu: "/novatel/imu".into(),
        ins_fix: "/novatel/fix".into(),
        scanner_line: "/cam/line".into(),
        ..Default::default()
    };
    flight.write(&path, &WriterOptions { topics: topics.clone(), ..WriterOptions::default() });
    let (tape, read, problems) = read_all(&path, &ReadOptions::default());
    assert!(problems.is_empty());
    assert_eq!(read.len(), flight.messages().len());
    let found = &tape.resolution.found;
    assert_eq!((found[&Stream::Imu].topic.as_str(), found[&Stream::Imu].by_type), ("/novatel/imu", true));
    assert_eq!(found[&Stream::InsFix].topic, "/novatel/fix", "the only NavSatFix channel besides /gnss/fix");
    assert_eq!((found[&Stream::GnssFix].topic.as_str(), found[&Stream::GnssFix].by_type), ("/gnss/fix", false));
    assert_eq!(found[&Stream::ScannerLine].topic, "/cam/line");
    // With /gnss/fix renamed too, neither fix topic can be told apart: /ins/fix is missing.
    topics.gnss_fix = "/novatel/gnss".into();
    flight.write(&path, &WriterOptions { topics, ..WriterOptions::default() });
    let err = dovetail::tape::Tape::open(&path, &ReadOptions::default()).unwrap_err().to_string();
    assert!(err.contains("no channel for ins_fix") && err.contains("/novatel/gnss"), "{err}");
    let tape = dovetail::tape::Tape::open(&path, &super::quiet()).unwrap();
    assert!(!tape.resolution.found.contains_key(&Stream::GnssFix));
    assert!(tape.resolution.notes.iter().any(|n| n.contains("not guessing")), "{:?}", tape.resolution.notes);
}
