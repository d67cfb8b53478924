//! A corpus of malformed tapes, generated here: each gives a clear error (naming the file and
//! what to do) or a warning naming the message index and stamp — never a panic — and
//! `dovetail inspect` exits 1 or 3 on it, never by a signal.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use dovetail::tape::{
    cdr, Body, Compression, Image, MsgType, ReadOptions, Stream, Tape, TapeError, TapeMessage, TapeProblem, TapeWriter,
    WriterOptions,
};
use dovetail::time::UtcNs;

use super::fixtures::{metadata, Flight};
use crate::support::run;

/// What a malformed tape must give.
enum Expect {
    /// `Tape::open` fails with this error, whose text contains the string.
    Fatal(fn(&TapeError) -> bool, &'static str),
    /// The tape opens; streaming reports a problem of this kind (at this message index and
    /// stamp when given).
    Problem(&'static str, Option<u64>, Option<UtcNs>),
}

/// Writes a 4 s synthetic flight; `edit(k, body, writer)` may write message `k` itself (or
/// not at all) and returns true when it did.
fn tape_with(
    path: &Path,
    options: &WriterOptions,
    mut edit: impl FnMut(u64, &Body, &mut TapeWriter<BufWriter<File>>) -> bool,
) {
    let mut w = TapeWriter::create(path, options, &metadata()).unwrap();
    let flight = Flight { seconds: 4.0, ..Flight::default() };
    let mut k = 0;
    for (b, log) in flight.messages() {
        if !options.streams.contains(&b.stream()) {
            continue;
        }
        if !edit(k, &b, &mut w) {
            w.write_recorded_at(&b, log).unwrap();
        }
        k += 1;
    }
    w.finish().unwrap();
}

/// Replaces the `n`-th message of `stream` with `make(body)`'s payload; returns the file index
/// and stamp of the replaced message through `at`.
fn replace_nth(path: &Path, stream: Stream, n: usize, make: impl Fn(&Body) -> Vec<u8>) -> (u64, UtcNs) {
    let mut seen = 0;
    let mut at = (0, UtcNs(0));
    tape_with(path, &WriterOptions::default(), |k, b, w| {
        if b.stream() != stream {
            return false;
        }
        seen += 1;
        if seen - 1 != n {
            return false;
        }
        at = (k, b.stamp());
        w.write_cdr(stream, &make(b), b.stamp().0 as u64).unwrap();
        true
    });
    at
}

fn encode_body(b: &Body) -> Vec<u8> {
    match b {
        Body::Imu(m) | Body::ImuRaw(m) => cdr::encode(m),
        Body::InsFix(m) | Body::GnssFix(m) => cdr::encode(m),
        Body::InsVelocity(m) => cdr::encode(m),
        Body::ScannerLine(l) => cdr::encode(&Image::mono16_line(l.header.clone(), &l.pixels)),
    }
    .unwrap()
}

/// A tape written with the mcap crate directly, so that header and channels can be wrong.
fn raw_tape(path: &Path, profile: &str, imu_schema: (&str, &str, String), imu_encoding: &str) {
    let mut w = mcap::WriteOptions::new().profile(profile).create(BufWriter::new(File::create(path).unwrap())).unwrap();
    let mut ids = BTreeMap::new();
    for s in Stream::ALL {
        let ty = s.msg_type();
        let (name, enc, text, msg_enc) = if s == Stream::Imu {
            (imu_schema.0, imu_schema.1, imu_schema.2.clone(), imu_encoding)
        } else {
            (ty.schema_name(), "ros2msg", ty.schema_text(), "cdr")
        };
        let schema = w.add_schema(name, enc, text.as_bytes()).unwrap();
        ids.insert(s, w.add_channel(schema, s.default_topic(), msg_enc, &BTreeMap::new()).unwrap());
    }
    for (seq, (b, log)) in (Flight { seconds: 1.0, ..Flight::default() }).messages().into_iter().enumerate() {
        let header = mcap::records::MessageHeader {
            channel_id: ids[&b.stream()],
            sequence: seq as u32,
            log_time: log,
            publish_time: log,
        };
        w.write_to_known_channel(&header, &encode_body(&b)).unwrap();
    }
    w.finish().unwrap();
}

/// Offsets of the top-level records: (offset, opcode, length).
fn top_records(bytes: &[u8]) -> Vec<(usize, u8, u64)> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap());
        out.push((at, bytes[at], len));
        at += 9 + len as usize;
    }
    out
}

fn patch_len(bytes: &mut [u8], at: usize, len: u64) {
    bytes[at + 1..at + 9].copy_from_slice(&len.to_le_bytes());
}

fn good_tape(path: &Path, compression: Compression) {
    let options = WriterOptions { compression, chunk_size: 32 << 10, ..Default::default() };
    Flight { seconds: 3.0, ..Flight::default() }.write(path, &options);
}

fn imu_text() -> String {
    MsgType::Imu.schema_text()
}

/// Builds every case of the corpus in `dir`.
fn corpus(dir: &Path) -> Vec<(String, PathBuf, Expect)> {
    let mut cases = Vec::new();
    let mut add = |name: &str, expect: Expect, build: &mut dyn FnMut(&Path)| {
        let path = dir.join(format!("{name}.mcap"));
        build(&path);
        cases.push((name.to_string(), path, expect));
    };
    use Expect::*;
    add("empty", Fatal(|e| matches!(e, TapeError::Empty { .. }), "empty"), &mut |p| std::fs::write(p, b"").unwrap());
    add("bad_magic", Fatal(|e| matches!(e, TapeError::BadMagic { .. }), "not an MCAP file"), &mut |p| {
        good_tape(p, Compression::Zstd);
        let mut b = std::fs::read(p).unwrap();
        b[1] = b'X';
        std::fs::write(p, b).unwrap();
    });
    add("text_file", Fatal(|e| matches!(e, TapeError::BadMagic { .. }), "not an MCAP file"), &mut |p| {
        std::fs::write(p, "time,lat,lon\n1,2,3\n").unwrap()
    });
    add("magic_only", Fatal(|e| matches!(e, TapeError::Container { .. }), "after the magic"), &mut |p| {
        std::fs::write(p, mcap::MAGIC).unwrap()
    });
    add("header_only", Fatal(|e| matches!(e, TapeError::Container { .. }), "no message could be read"), &mut |p| {
        good_tape(p, Compression::Zstd);
        let b = std::fs::read(p).unwrap();
        let (at, _, len) = top_records(&b)[0];
        std::fs::write(p, &b[..at + 9 + len as usize]).unwrap();
    });
    add("wrong_profile", Fatal(|e| matches!(e, TapeError::WrongProfile { .. }), "`ros1`"), &mut |p| {
        raw_tape(p, "ros1", ("sensor_msgs/msg/Imu", "ros2msg", imu_text()), "cdr")
    });
    add("json_messages", Fatal(|e| matches!(e, TapeError::MessageEncoding { .. }), "/ins/imu"), &mut |p| {
        raw_tape(p, "ros2", ("sensor_msgs/msg/Imu", "ros2msg", imu_text()), "json")
    });
    add("ros1_schema", Fatal(|e| matches!(e, TapeError::SchemaEncoding { .. }), "ros1msg"), &mut |p| {
        raw_tape(p, "ros2", ("sensor_msgs/msg/Imu", "ros1msg", imu_text()), "cdr")
    });
    add(
        "schema_missing_field",
        Fatal(|e| matches!(e, TapeError::SchemaLayout { .. }), "linear_acceleration_covariance"),
        &mut |p| {
            let text = imu_text().replace("float64[9] linear_acceleration_covariance\n", "");
            raw_tape(p, "ros2", ("sensor_msgs/msg/Imu", "ros2msg", text), "cdr")
        },
    );
    add("schema_other_type", Fatal(|e| matches!(e, TapeError::SchemaLayout { .. }), "float32"), &mut |p| {
        let text = imu_text().replace("MSG: geometry_msgs/Vector3\nfloat64 x", "MSG: geometry_msgs/Vector3\nfloat32 x");
        raw_tape(p, "ros2", ("sensor_msgs/msg/Imu", "ros2msg", text), "cdr")
    });
    add("missing_imu_topic", Fatal(|e| matches!(e, TapeError::MissingTopic { .. }), "/ins/imu"), &mut |p| {
        let streams = vec![Stream::InsFix, Stream::InsVelocity, Stream::GnssFix, Stream::ScannerLine];
        tape_with(p, &WriterOptions { streams, ..Default::default() }, |_, _, _| false)
    });
    let mut more: Vec<(String, PathBuf, Expect)> = Vec::new();
    let mut message_case = |name: &str,
                            kind: &'static str,
                            stream: Stream,
                            n: usize,
                            with_stamp: bool,
                            make: &dyn Fn(&Body) -> Vec<u8>| {
        let path = dir.join(format!("{name}.mcap"));
        let (index, stamp) = replace_nth(&path, stream, n, make);
        more.push((name.to_string(), path, Problem(kind, Some(index), with_stamp.then_some(stamp))));
    };
    message_case("cdr_too_short", "decode", Stream::Imu, 10, false, &|b| encode_body(b)[..40].to_vec());
    message_case("cdr_empty", "decode", Stream::InsFix, 3, false, &|_| vec![]);
    message_case("cdr_header_only", "decode", Stream::GnssFix, 1, false, &|_| vec![0, 1, 0, 0]);
    message_case("bad_encapsulation", "decode", Stream::InsVelocity, 5, false, &|b| {
        let mut d = encode_body(b);
        d[1] = 0x07;
        d
    });
    message_case("nan_rate", "non_finite", Stream::Imu, 7, true, &|b| match b {
        Body::Imu(m) => cdr::encode(&dovetail::tape::Imu {
            angular_velocity: dovetail::tape::Vector3 { x: f64::NAN, ..m.angular_velocity },
            ..m.clone()
        })
        .unwrap(),
        _ => unreachable!(),
    });
    message_case("infinite_altitude", "non_finite", Stream::InsFix, 8, true, &|b| match b {
        Body::InsFix(m) => cdr::encode(&dovetail::tape::NavSatFix { altitude: f64::INFINITY, ..m.clone() }).unwrap(),
        _ => unreachable!(),
    });
    message_case("latitude_95", "out_of_range", Stream::GnssFix, 0, true, &|b| match b {
        Body::GnssFix(m) => cdr::encode(&dovetail::tape::NavSatFix { latitude: 95.0, ..m.clone() }).unwrap(),
        _ => unreachable!(),
    });
    message_case("quaternion_not_unit", "out_of_range", Stream::Imu, 12, true, &|b| match b {
        Body::Imu(m) => cdr::encode(&dovetail::tape::Imu {
            orientation: dovetail::tape::Quaternion { w: 2.0, ..m.orientation },
            ..m.clone()
        })
        .unwrap(),
        _ => unreachable!(),
    });
    message_case("image_step_mismatch", "image_layout", Stream::ScannerLine, 4, true, &|b| match b {
        Body::ScannerLine(l) => {
            cdr::encode(&Image { step: 256, ..Image::mono16_line(l.header.clone(), &l.pixels) }).unwrap()
        }
        _ => unreachable!(),
    });
    message_case("image_width_mismatch", "image_layout", Stream::ScannerLine, 9, true, &|b| match b {
        Body::ScannerLine(l) => {
            cdr::encode(&Image { width: 300, step: 600, ..Image::mono16_line(l.header.clone(), &l.pixels) }).unwrap()
        }
        _ => unreachable!(),
    });
    message_case("image_rgb8", "image_layout", Stream::ScannerLine, 2, true, &|b| match b {
        Body::ScannerLine(l) => {
            cdr::encode(&Image { encoding: "rgb8".into(), ..Image::mono16_line(l.header.clone(), &l.pixels) }).unwrap()
        }
        _ => unreachable!(),
    });
    message_case("trailing_bytes", "trailing_bytes", Stream::InsVelocity, 11, true, &|b| {
        let mut d = encode_body(b);
        d.extend([0xAB; 16]);
        d
    });
    message_case("stamp_3s_late", "out_of_order", Stream::Imu, 190, true, &|b| match b {
        Body::Imu(m) => {
            let mut m = m.clone();
            m.header.stamp.sec -= 3;
            cdr::encode(&m).unwrap()
        }
        _ => unreachable!(),
    });
    message_case("duplicated_stamp", "duplicate_stamp", Stream::InsVelocity, 21, true, &|b| match b {
        Body::InsVelocity(m) => {
            let mut m = m.clone();
            m.header.stamp = dovetail::tape::Time::from_utc(UtcNs(m.header.stamp.utc().0 - 20_000_000));
            cdr::encode(&m).unwrap()
        }
        _ => unreachable!(),
    });
    // The late stamp is reported at its own (shifted) stamp; the duplicate at the earlier copy's.
    for (name, _, e) in more.iter_mut() {
        if let Problem(_, _, Some(s)) = e {
            if name == "stamp_3s_late" {
                *s = UtcNs(s.0 - 3_000_000_000);
            }
            if name == "duplicated_stamp" {
                *s = UtcNs(s.0 - 20_000_000);
            }
        }
    }
    let mut cases: Vec<_> = cases.into_iter().chain(more).collect();
    let mut push = |name: &str, expect: Expect, build: &dyn Fn(&Path)| {
        let path = dir.join(format!("{name}.mcap"));
        build(&path);
        cases.push((name.to_string(), path, expect));
    };
    push("bad_metadata_value", Problem("metadata", None, None), &|p| {
        let mut m = metadata();
        m.records.get_mut("dovetail.scanner").unwrap().insert("pixels".into(), "many".into());
        m.scanner = None;
        let mut w = TapeWriter::create(p, &WriterOptions::default(), &m).unwrap();
        for (b, log) in (Flight { seconds: 1.0, ..Flight::default() }).messages() {
            w.write_recorded_at(&b, log).unwrap();
        }
        w.finish().unwrap();
    });
    for (i, fraction) in [0.23, 0.51, 0.87].into_iter().enumerate() {
        push(&format!("cut_{i}"), Problem("truncated", None, None), &move |p| {
            good_tape(p, Compression::Zstd);
            let b = std::fs::read(p).unwrap();
            std::fs::write(p, &b[..(b.len() as f64 * fraction) as usize]).unwrap();
        });
    }
    push("absurd_metadata_length", Problem("corrupt", None, None), &|p| {
        good_tape(p, Compression::Zstd);
        let mut b = std::fs::read(p).unwrap();
        let (at, op, _) = top_records(&b)[1];
        assert_eq!(op, 0x0C, "the first record after the header is a metadata record");
        patch_len(&mut b, at, u64::MAX - 3);
        std::fs::write(p, b).unwrap();
    });
    push("absurd_chunk_length", Problem("corrupt", None, None), &|p| {
        good_tape(p, Compression::None);
        let mut b = std::fs::read(p).unwrap();
        let chunks: Vec<_> = top_records(&b).into_iter().filter(|r| r.1 == 0x06).collect();
        patch_len(&mut b, chunks[1].0, 1 << 40);
        std::fs::write(p, b).unwrap();
    });
    push("absurd_message_length", Problem("corrupt", None, None), &|p| {
        good_tape(p, Compression::None);
        let mut b = std::fs::read(p).unwrap();
        // Chunk body: start, end, uncompressed size (8 each), crc (4), compression "" (4), size (8),
        // then the records; the first chunk holds only schemas and channels.
        let mut message = None;
        for (chunk, _, len) in top_records(&b).into_iter().filter(|r| r.1 == 0x06) {
            let mut at = chunk + 9 + 8 + 8 + 8 + 4 + 4 + 8;
            while at < chunk + 9 + len as usize && message.is_none() {
                if b[at] == 0x05 {
                    message = Some(at);
                }
                at += 9 + u64::from_le_bytes(b[at + 1..at + 9].try_into().unwrap()) as usize;
            }
        }
        let at = message.expect("a message record in a chunk");
        patch_len(&mut b, at, 1 << 50);
        std::fs::write(p, b).unwrap();
    });
    push("flipped_chunk_byte", Problem("corrupt", None, None), &|p| {
        good_tape(p, Compression::Zstd);
        let mut b = std::fs::read(p).unwrap();
        let (chunk, _, len) = top_records(&b).into_iter().filter(|r| r.1 == 0x06).nth(2).unwrap();
        b[chunk + 9 + len as usize / 2] ^= 0x5A;
        std::fs::write(p, b).unwrap();
    });
    cases
}

fn stream_all(tape: &Tape) -> (Vec<TapeMessage>, Vec<TapeProblem>) {
    let mut s = tape.messages().unwrap();
    let m: Vec<_> = s.by_ref().collect();
    (m, s.problems().to_vec())
}

#[test]
fn every_malformed_tape_gives_a_clear_error_or_a_located_warning() {
    let dir = tempfile::tempdir().unwrap();
    let cases = corpus(dir.path());
    assert!(cases.len() >= 20, "the corpus holds {} tapes", cases.len());
    let options = ReadOptions { log_problems: false, ..ReadOptions::default() };
    for (name, path, expect) in &cases {
        let opened = Tape::open(path, &options);
        match expect {
            Expect::Fatal(is, text) => {
                let e = opened.err().unwrap_or_else(|| panic!("{name}: opened, expected an error"));
                let msg = e.to_string();
                eprintln!("{name}: error: {msg}");
                assert!(is(&e), "{name}: wrong error: {msg}");
                assert!(msg.contains(text), "{name}: `{msg}` lacks `{text}`");
                assert!(msg.contains(path.file_name().unwrap().to_str().unwrap()), "{name}: `{msg}` names no file");
            }
            Expect::Problem(kind, index, stamp) => {
                let tape = opened.unwrap_or_else(|e| panic!("{name}: {e}"));
                let (messages, mut problems) = stream_all(&tape);
                problems.extend(tape.problems.iter().cloned());
                let found = problems.iter().find(|p| p.kind() == *kind);
                let p = found.unwrap_or_else(|| panic!("{name}: no `{kind}` problem in {problems:?}"));
                eprintln!("{name}: {} messages; {p}", messages.len());
                if index.is_some() {
                    assert_eq!(p.index(), *index, "{name}: {p}");
                    assert!(p.to_string().contains(&format!("message {}", index.unwrap())), "{name}: {p}");
                    assert!(
                        messages.iter().all(|m| m.index != index.unwrap() || *kind == "trailing_bytes"),
                        "{name}: bad message delivered"
                    );
                }
                if stamp.is_some() {
                    assert_eq!(p.stamp(), *stamp, "{name}: {p}");
                }
            }
        }
        let out = run(&["inspect", path.to_str().unwrap()]);
        let code = out.status.code();
        // `inspect` requires no stream: a missing topic is a problem it reports, not an error.
        let expected_code = if matches!(expect, Expect::Fatal(..)) && !name.starts_with("missing") { 1 } else { 3 };
        assert_eq!(code, Some(expected_code), "{name}: inspect: {}", String::from_utf8_lossy(&out.stderr));
        if let Expect::Problem(_, Some(i), _) = expect {
            assert!(String::from_utf8_lossy(&out.stdout).contains(&format!("message {i}")), "{name}");
        }
    }
}

#[test]
fn process_ends_every_malformed_tape_in_a_refusal_or_listed_data_loss() {
    // Issue 16 item 4: `process` on the corpus — a tape it cannot read or process correctly is
    // refused (exit 1, the message naming the file); one whose damage loses messages finishes
    // with exit 3 and lists the loss. Never a signal, never exit 0 on a damaged tape.
    let dir = tempfile::tempdir().unwrap();
    for (name, path, expect) in corpus(dir.path()) {
        let out_dir = dir.path().join(format!("{name}.out"));
        let out = run(&["process", path.to_str().unwrap(), "--out", out_dir.to_str().unwrap(), "--no-tune"]);
        let code = out.status.code();
        let stderr = String::from_utf8_lossy(&out.stderr);
        eprintln!("{name}: exit {code:?}: {}", stderr.lines().last().unwrap_or(""));
        match expect {
            Expect::Fatal(..) => {
                assert_eq!(code, Some(1), "{name}: {stderr}");
                assert!(
                    stderr.contains(path.file_name().unwrap().to_str().unwrap()),
                    "{name}: names no file: {stderr}"
                );
            }
            Expect::Problem("metadata", ..) => {
                // A record the trajectory does not need (the scanner's): the trajectory is right,
                // with a warning; the stage that needs the record refuses the tape.
                assert_eq!(code, Some(0), "{name}: {stderr}");
                assert!(stderr.contains("dovetail.scanner"), "{name}: no warning: {stderr}");
                let traj = out_dir.join("trajectory.parquet");
                let g = run(&[
                    "georef",
                    path.to_str().unwrap(),
                    "--trajectory",
                    traj.to_str().unwrap(),
                    "--out",
                    dir.path().join(format!("{name}.georef")).to_str().unwrap(),
                ]);
                let gerr = String::from_utf8_lossy(&g.stderr);
                assert_eq!(g.status.code(), Some(1), "{name}: georef: {gerr}");
                assert!(gerr.contains("dovetail.scanner") && gerr.contains("pixels"), "{name}: georef: {gerr}");
            }
            Expect::Problem(..) => {
                // Messages lost: processed with exit 3 — or, where too little is left to
                // process, refused naming the file.
                assert!(matches!(code, Some(1) | Some(3)), "{name}: exit {code:?}: {stderr}");
                if code == Some(1) {
                    let file = path.file_name().unwrap().to_str().unwrap();
                    assert!(stderr.contains(&format!("error: processing {}", path.display())), "{name}: {stderr}");
                    assert!(stderr.lines().last().unwrap_or("").contains(file), "{name}: {stderr}");
                }
            }
        }
    }
}

#[test]
fn georef_refuses_a_tape_without_its_terrain_height_unless_a_dem_is_given() {
    // Issue 16 item 4: without the `dovetail.mission` record there is no terrain height to meet
    // the rays; taking one silently would move every strip. The trajectory does not need it.
    let dir = tempfile::tempdir().unwrap();
    let tape = dir.path().join("no_mission.mcap");
    let mut m = metadata();
    m.records.remove("dovetail.mission");
    m.mission = None;
    let mut w = TapeWriter::create(&tape, &WriterOptions::default(), &m).unwrap();
    for (b, log) in (Flight { seconds: 2.0, ..Flight::default() }).messages() {
        w.write_recorded_at(&b, log).unwrap();
    }
    w.finish().unwrap();
    let out = dir.path().join("out");
    let p = run(&["process", tape.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-tune"]);
    assert!(matches!(p.status.code(), Some(0) | Some(3)), "{}", String::from_utf8_lossy(&p.stderr));
    let traj = out.join("trajectory.parquet");
    let g = run(&[
        "georef",
        tape.to_str().unwrap(),
        "--trajectory",
        traj.to_str().unwrap(),
        "--out",
        dir.path().join("g").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&g.stderr);
    assert_eq!(g.status.code(), Some(1), "{err}");
    assert!(err.contains("no_mission.mcap") && err.contains("dovetail.mission"), "{err}");
    assert!(!dir.path().join("g/mosaic.tif").exists(), "a half-made output was left");
}

#[test]
fn inspect_warns_of_a_pixel_count_unlike_the_lines_and_a_damaged_closing_magic() {
    // Issue 16 item 4: `inspect` says what `georef` would refuse, and notices a damaged end.
    let dir = tempfile::tempdir().unwrap();
    let tape = dir.path().join("wide.mcap");
    let mut m = metadata();
    m.scanner.as_mut().unwrap().pixels = 300;
    m.records.get_mut("dovetail.scanner").unwrap().insert("pixels".into(), "300".into());
    let mut w = TapeWriter::create(&tape, &WriterOptions::default(), &m).unwrap();
    for (b, log) in (Flight { seconds: 1.0, ..Flight::default() }).messages() {
        w.write_recorded_at(&b, log).unwrap();
    }
    w.finish().unwrap();
    let out = run(&["inspect", tape.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("have 256 pixels") && text.contains("`pixels` = 300"), "{text}");
    assert!(!text.contains("MCAP magic"), "an intact tape flagged: {text}");
    // The same tape with its last bytes overwritten.
    let mut bytes = std::fs::read(&tape).unwrap();
    let n = bytes.len();
    bytes[n - 3..].copy_from_slice(b"XYZ");
    std::fs::write(&tape, bytes).unwrap();
    let out = run(&["inspect", tape.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("does not end with the MCAP magic"), "{text}");
}

#[test]
fn georef_refuses_a_tape_whose_every_scan_line_has_another_encoding() {
    // Issue 16 item 4: a scanner encoding other than the contract's is refused as a whole, with
    // the reason, instead of "no row found among 0 lines".
    let dir = tempfile::tempdir().unwrap();
    let tape = dir.path().join("rgb8.mcap");
    tape_with(&tape, &WriterOptions::default(), |_, b, w| match b {
        Body::ScannerLine(l) => {
            let image = Image { encoding: "rgb8".into(), ..Image::mono16_line(l.header.clone(), &l.pixels) };
            w.write_cdr(Stream::ScannerLine, &cdr::encode(&image).unwrap(), b.stamp().0 as u64).unwrap();
            true
        }
        _ => false,
    });
    let out = dir.path().join("out");
    let p = run(&["process", tape.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-tune"]);
    assert!(matches!(p.status.code(), Some(0) | Some(3)), "{}", String::from_utf8_lossy(&p.stderr));
    let g = run(&[
        "georef",
        tape.to_str().unwrap(),
        "--trajectory",
        out.join("trajectory.parquet").to_str().unwrap(),
        "--out",
        dir.path().join("g").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&g.stderr);
    assert_eq!(g.status.code(), Some(1), "{err}");
    assert!(err.contains("rgb8.mcap") && err.contains("`rgb8`") && err.contains("mono16"), "{err}");
}
