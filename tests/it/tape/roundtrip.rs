//! A synthetic flight written by `TapeWriter` reads back message for message, in stamp order,
//! with every compression, with and without a summary section.

use std::path::Path;

use dovetail::tape::{Body, Compression, ReadOptions, Stream, WriterOptions};
use dovetail::time::UtcNs;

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

/// The synthetic flight with the raw IMU topic of the contract extension: four raw samples
/// per `/ins/imu` epoch (200 Hz), stamped at the centres of the quarters of its interval.
fn write_with_raw(flight: &Flight, path: &Path, topics: dovetail::tape::TopicNames, with_ins_imu: bool) -> usize {
    let mut streams = Stream::ALL.to_vec();
    streams.push(Stream::ImuRaw);
    if !with_ins_imu {
        streams.retain(|s| *s != Stream::Imu);
    }
    let options = WriterOptions { topics, streams, ..WriterOptions::default() };
    let mut w = dovetail::tape::TapeWriter::create(path, &options, &super::fixtures::metadata()).unwrap();
    let mut raw = 0;
    flight.for_each(|b, log| {
        if let Body::Imu(m) = &b {
            for q in 0..4 {
                let mut sample = m.clone();
                sample.header.stamp =
                    dovetail::tape::Time::from_utc(UtcNs(m.header.stamp.utc().0 - 7_500_000 + q * 5_000_000));
                w.write(&Body::ImuRaw(sample)).unwrap();
                raw += 1;
            }
            if !with_ins_imu {
                return;
            }
        }
        w.write_recorded_at(&b, log).unwrap();
    });
    w.finish().unwrap();
    raw
}

#[test]
fn the_raw_imu_topic_is_read_only_when_asked_for_and_never_taken_for_ins_imu() {
    let dir = tempfile::tempdir().unwrap();
    let flight = Flight { seconds: 2.0, ..Flight::default() };
    let extension = ReadOptions { extensions: vec![Stream::ImuRaw], ..ReadOptions::default() };
    // Without the topic: the same messages whether the extension is asked for or not.
    let plain = dir.path().join("plain.mcap");
    flight.write(&plain, &WriterOptions::default());
    let (_, before, _) = read_all(&plain, &ReadOptions::default());
    let (tape, asked, problems) = read_all(&plain, &extension);
    assert!(problems.is_empty() && !tape.resolution.found.contains_key(&Stream::ImuRaw));
    assert_eq!(before, asked, "a tape without the raw topic reads as before");
    // With it: a reader that does not ask passes it over (no problem, no message); one that
    // asks gets every raw sample, and /ins/imu is still /ins/imu.
    let with_raw = dir.path().join("raw.mcap");
    let n_raw = write_with_raw(&flight, &with_raw, Default::default(), true);
    let (tape, read, problems) = read_all(&with_raw, &ReadOptions::default());
    assert!(problems.is_empty(), "{problems:?}");
    assert_eq!(read.iter().map(|m| &m.body).collect::<Vec<_>>(), before.iter().map(|m| &m.body).collect::<Vec<_>>());
    assert!(!tape.resolution.found.contains_key(&Stream::ImuRaw));
    let (tape, read, problems) = read_all(&with_raw, &extension);
    assert!(problems.is_empty(), "{problems:?}");
    assert_eq!(read.iter().filter(|m| matches!(m.body, Body::ImuRaw(_))).count(), n_raw);
    assert_eq!(
        read.iter().filter(|m| matches!(m.body, Body::Imu(_))).count(),
        before.iter().filter(|m| matches!(m.body, Body::Imu(_))).count()
    );
    assert_eq!(tape.resolution.found[&Stream::Imu].topic, "/ins/imu");
    assert_eq!(tape.resolution.found[&Stream::ImuRaw].topic, "/ins/imu_raw");
    // /ins/imu absent, the raw topic the only IMU channel: it is not taken for /ins/imu.
    let only_raw = dir.path().join("only-raw.mcap");
    write_with_raw(&flight, &only_raw, Default::default(), false);
    for options in [&ReadOptions::default(), &extension] {
        let err = dovetail::tape::Tape::open(&only_raw, options).unwrap_err().to_string();
        assert!(err.contains("no channel for imu") && err.contains("/ins/imu_raw"), "{err}");
    }
    // Renamed by a recorder: found under the name the reader is given, and only then.
    let topics = dovetail::tape::TopicNames { imu_raw: "/novatel/imu_200hz".into(), ..Default::default() };
    let renamed = dir.path().join("renamed.mcap");
    write_with_raw(&flight, &renamed, topics.clone(), true);
    let (tape, ..) = read_all(&renamed, &extension);
    assert!(!tape.resolution.found.contains_key(&Stream::ImuRaw));
    let (tape, read, _) = read_all(&renamed, &ReadOptions { topics, ..extension.clone() });
    assert_eq!(tape.resolution.found[&Stream::ImuRaw].topic, "/novatel/imu_200hz");
    assert_eq!(read.iter().filter(|m| matches!(m.body, Body::ImuRaw(_))).count(), n_raw);
}
