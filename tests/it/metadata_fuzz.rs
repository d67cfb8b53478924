//! Random tape metadata never crashes `dovetail process` or `dovetail georef` (issue 15): the
//! `dovetail.scanner` (pixels, ifov, boresight, lever arm, saturation), `dovetail.gnss` (lever
//! arm, sigmas) and `dovetail.mission` (terrain height, EPSG) records get values that are
//! plausible, extreme (0, negative, huge, tiny), not finite (NaN, inf), malformed (not a
//! number, two components) or missing, written into a short tape cut from the committed sample
//! (sample-data/sim, its first 55 s: the transit and the first row, about 2000 scan lines).
//! The law: each command finishes with 0 or 3 (success, data loss), or fails with 1 and a
//! message naming the tape; never a panic (exit code 101) or a signal.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use dovetail::tape::{Body, ReadOptions, Tape, TapeMetadata, TapeWriter, WriterOptions};
use proptest::prelude::*;

use crate::support;

/// Seconds of the sample tape kept: 20 s of transit, the 28.6 s of row 1, and a little turn.
const KEEP_S: f64 = 55.0;

/// Metadata records by name.
type Records = BTreeMap<String, BTreeMap<String, String>>;

/// The sample tape's messages of its first [`KEEP_S`] seconds, with their recording times, and
/// its metadata records; read once.
fn base() -> &'static (Vec<(Body, u64)>, Records) {
    static BASE: OnceLock<(Vec<(Body, u64)>, Records)> = OnceLock::new();
    BASE.get_or_init(|| {
        let path = support::repo_file("sample-data/sim/tape.mcap");
        let tape = Tape::open(&path, &ReadOptions { required: vec![], ..ReadOptions::default() }).unwrap();
        let mut messages = Vec::new();
        let mut start_s = None;
        for m in tape.messages().unwrap() {
            let t = m.stamp.as_secs_f64();
            let t0 = *start_s.get_or_insert(t);
            if t - t0 > KEEP_S {
                break;
            }
            messages.push((m.body, m.log_time_ns));
        }
        (messages, tape.metadata.records.clone())
    })
}

/// Writes the base messages under `records` to `path`.
fn write_tape(path: &Path, records: Records) {
    let meta = TapeMetadata { records, ..TapeMetadata::default() };
    let mut w = TapeWriter::create(path, &WriterOptions::default(), &meta).unwrap();
    for (body, log_time_ns) in &base().0 {
        w.write_recorded_at(body, *log_time_ns).unwrap();
    }
    w.finish().unwrap();
}

/// A value for a key: mostly plausible or extreme but valid (0, negative, huge, tiny), now and
/// then not finite, malformed or missing (`None` leaves the key out), so that about a third of
/// the cases pass every record's parsing and reach the numerics.
fn number(plausible: &'static [&'static str]) -> impl Strategy<Value = Option<String>> {
    prop_oneof![
        16 => proptest::sample::select(plausible).prop_map(|s| Some(s.to_string())),
        4 => proptest::sample::select(&["0", "-0", "-1", "1", "1e300", "-1e300", "1e-300", "3.5e5"][..])
            .prop_map(|s| Some(s.to_string())),
        2 => (-1e6f64..1e6).prop_map(|v| Some(v.to_string())),
        1 => proptest::sample::select(&["NaN", "inf", "-inf", "", "x", "1,2"][..]).prop_map(|s| Some(s.to_string())),
        1 => Just(None),
    ]
}

/// A lever arm `x,y,z`: plausible, with odd components, malformed, or missing.
fn vector(plausible: &'static str) -> impl Strategy<Value = Option<String>> {
    let component = proptest::sample::select(&["0", "-2.5", "1e7", "1e300", "-1e-300", "0.4"][..]);
    prop_oneof![
        12 => Just(Some(plausible.to_string())),
        6 => (component.clone(), component.clone(), component).prop_map(|(x, y, z)| Some(format!("{x},{y},{z}"))),
        1 => proptest::sample::select(&["1,2", "a,b,c", "", "1;2;3", "NaN,0,0"][..]).prop_map(|s| Some(s.to_string())),
        1 => Just(None),
    ]
}

/// One record from its keys' values (`None` for the whole record: left out).
fn record(keys: Vec<(&'static str, Option<String>)>) -> BTreeMap<String, String> {
    keys.into_iter().filter_map(|(k, v)| v.map(|v| (k.to_string(), v))).collect()
}

fn scanner() -> impl Strategy<Value = Option<BTreeMap<String, String>>> {
    let keys = (
        number(&["256", "256", "255", "257", "65535", "65536", "1"]),
        number(&["0.0035", "0.001", "0.5", "3.2"]),
        number(&["0", "0.002", "-0.01", "1.6", "3.1416"]),
        number(&["0", "-0.001", "1.6"]),
        number(&["0", "0.003", "6.3"]),
        vector("0.1,-0.25,-0.4"),
        number(&["60000", "4000", "0", "65535", "70000"]),
    )
        .prop_map(|(p, i, r, pi, y, l, s)| {
            record(vec![
                ("pixels", p),
                ("ifov_rad", i),
                ("boresight_roll_rad", r),
                ("boresight_pitch_rad", pi),
                ("boresight_yaw_rad", y),
                ("lever_arm_m", l),
                ("saturation_dn", s),
            ])
        });
    prop_oneof![19 => keys.prop_map(Some), 1 => Just(None)]
}

fn gnss() -> impl Strategy<Value = Option<BTreeMap<String, String>>> {
    let keys = (vector("0.1,0,1.35"), number(&["0.05", "0.5", "1e4"]), number(&["0.1", "1", "1e4"]))
        .prop_map(|(l, h, v)| record(vec![("lever_arm_m", l), ("sigma_horizontal_m", h), ("sigma_vertical_m", v)]));
    prop_oneof![19 => keys.prop_map(Some), 1 => Just(None)]
}

fn mission() -> impl Strategy<Value = Option<BTreeMap<String, String>>> {
    let keys = (
        number(&["1200", "0", "-100", "5000", "1e5"]),
        number(&["32613", "32613", "32614", "32760", "32601", "4326", "0", "4294967295", ""]),
    )
        .prop_map(|(h, e)| record(vec![("name", Some("fuzz".to_string())), ("terrain_height_m", h), ("utm_epsg", e)]));
    prop_oneof![19 => keys.prop_map(Some), 1 => Just(None)]
}

/// Asserts the law on one command's outcome.
fn check(what: &str, tape: &Path, o: &std::process::Output) -> Result<(), TestCaseError> {
    let err = String::from_utf8_lossy(&o.stderr);
    let name = tape.file_name().unwrap().to_string_lossy().to_string();
    if std::env::var_os("FUZZ_VERBOSE").is_some() {
        eprintln!("{what}: {:?} {}", o.status.code(), err.lines().last().unwrap_or(""));
    }
    match o.status.code() {
        Some(0 | 3) => Ok(()),
        Some(1) => {
            prop_assert!(err.contains(&name), "{what}: exit 1 without naming the tape {name}:\n{err}");
            Ok(())
        }
        code => Err(TestCaseError::fail(format!("{what}: exit {code:?} (a panic or a signal):\n{err}"))),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, failure_persistence: None, .. ProptestConfig::default() })]

    /// Random metadata records: no panic, no abort; success or an error naming the tape.
    #[test]
    fn random_metadata_never_crashes_process_or_georef(scanner in scanner(), gnss in gnss(), mission in mission()) {
        let dir = tempfile::tempdir().unwrap();
        let tape = dir.path().join("fuzz.mcap");
        let mut records = base().1.clone();
        for (name, r) in [("dovetail.scanner", scanner), ("dovetail.gnss", gnss), ("dovetail.mission", mission)] {
            match r {
                Some(r) => records.insert(name.to_string(), r),
                None => records.remove(name),
            };
        }
        write_tape(&tape, records.clone());
        let t = tape.to_str().unwrap();
        let survey = support::repo_file("sample-data/sim/retro.csv");
        let survey = survey.to_str().unwrap();
        let processed = dir.path().join("processed");
        let o = support::run(&[
            "process", t, "--out", processed.to_str().unwrap(), "--aid", "gnss,retro", "--survey", survey,
        ]);
        check("process", &tape, &o).map_err(|e| TestCaseError::fail(format!("{e}\nrecords: {records:?}")))?;
        // The smoothed trajectory where there is one, else the truth.
        let trajectory: PathBuf = match processed.join("trajectory.parquet") {
            p if p.exists() => p,
            _ => support::repo_file("sample-data/sim/truth.parquet"),
        };
        let o = support::run(&[
            "georef", t, "--trajectory", trajectory.to_str().unwrap(), "--survey", survey,
            "--out", dir.path().join("georef").to_str().unwrap(),
        ]);
        check("georef", &tape, &o).map_err(|e| TestCaseError::fail(format!("{e}\nrecords: {records:?}")))?;
    }
}
