//! Interoperability with the Python `mcap` + `mcap-ros2-support` packages, both ways: every
//! message of a tape dovetail writes decodes with `mcap_ros2.reader.read_ros2_messages` to
//! identical values, and a tape `mcap_ros2.writer` writes (schemas from the `.msg` texts ROS 2
//! ships, comments and all, nested types in another order, no QoS metadata) reads in dovetail
//! to identical values. Values are compared exactly: JSON floats round-trip (shortest repr in
//! Python, `float_roundtrip` in serde_json).

use serde_json::{json, Value};

use dovetail::tape::{Body, ReadOptions, Stream, WriterOptions};

use super::fixtures::Flight;
use super::read_all;
use crate::support::{python, run_python};

/// A message flattened to [topic, sec, nanosec, frame_id, fields…] as read_ros2.py does.
fn flatten(topic: &str, b: &Body) -> Value {
    let h = b.header();
    let mut row = vec![json!(topic), json!(h.stamp.sec), json!(h.stamp.nanosec), json!(h.frame_id)];
    let v = |x: &dovetail::tape::Vector3| vec![json!(x.x), json!(x.y), json!(x.z)];
    let arr = |a: &[f64; 9]| a.iter().map(|x| json!(x)).collect::<Vec<_>>();
    match b {
        Body::Imu(m) | Body::ImuRaw(m) => {
            let q = &m.orientation;
            row.extend([json!(q.x), json!(q.y), json!(q.z), json!(q.w)]);
            row.extend(arr(&m.orientation_covariance));
            row.extend(v(&m.angular_velocity));
            row.extend(arr(&m.angular_velocity_covariance));
            row.extend(v(&m.linear_acceleration));
            row.extend(arr(&m.linear_acceleration_covariance));
        }
        Body::InsFix(m) | Body::GnssFix(m) => {
            row.extend([json!(m.status.status), json!(m.status.service)]);
            row.extend([json!(m.latitude), json!(m.longitude), json!(m.altitude)]);
            row.extend(arr(&m.position_covariance));
            row.push(json!(m.position_covariance_type));
        }
        Body::InsVelocity(m) => {
            row.extend(v(&m.twist.linear));
            row.extend(v(&m.twist.angular));
        }
        Body::ScannerLine(l) => row.extend(l.pixels.iter().map(|p| json!(p))),
    }
    Value::Array(row)
}

/// Rows sorted by (topic, sec, nanosec): the Python reader's order need not be dovetail's.
fn sorted(rows: Vec<Value>) -> Vec<Value> {
    let mut rows = rows;
    rows.sort_by_key(|r| (r[0].as_str().unwrap_or("").to_string(), r[1].as_i64(), r[2].as_i64()));
    rows
}

#[test]
fn python_decodes_every_message_dovetail_writes() {
    let Some(py) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dovetail.mcap");
    let flight = Flight { seconds: 6.0, gnss_delay_ns: 300_000_000, ..Flight::default() };
    flight.write(&path, &WriterOptions::default());
    let topics = dovetail::tape::TopicNames::default();
    let expected: Vec<Value> = flight.messages().iter().map(|(b, _)| flatten(topics.get(b.stream()), b)).collect();
    let out = run_python(&py, include_str!("read_ros2.py"), &[path.to_str().unwrap()]);
    let got: Vec<Value> = serde_json::from_str::<Value>(&out).unwrap().as_array().unwrap().clone();
    assert_eq!(got.len(), expected.len());
    let (got, expected) = (sorted(got), sorted(expected));
    for (g, e) in got.iter().zip(&expected) {
        assert_eq!(g, e);
    }
}

#[test]
fn dovetail_reads_a_tape_mcap_ros2_writes_with_identical_values() {
    let Some(py) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("python.mcap");
    let out = run_python(&py, include_str!("write_ros2.py"), &[path.to_str().unwrap(), "400"]);
    let written: Vec<Value> = serde_json::from_str::<Value>(&out).unwrap().as_array().unwrap().clone();
    let (tape, read, problems) = read_all(&path, &ReadOptions::default());
    assert!(problems.is_empty(), "{problems:?}");
    assert!(tape.channels.iter().all(|c| !c.has_qos), "mcap_ros2.writer writes no QoS metadata");
    assert!(tape.library.contains("mcap-ros2-support"), "{}", tape.library);
    let scanner = tape.scanner_config().unwrap();
    assert_eq!((scanner.pixels, scanner.boresight_yaw_rad, scanner.lever_arm_m), (8, 0.01, [0.5, 0.0, -0.3]));
    assert_eq!(tape.mission_config().unwrap().terrain_height_m, 87.5);
    assert_eq!(tape.gnss_config().unwrap().sigma_vertical_m, 0.1);
    assert!(read.iter().any(|m| matches!(&m.body, Body::GnssFix(f) if f.status.status == -1)));
    let rows: Vec<Value> =
        read.iter().map(|m| flatten(&tape.resolution.found[&m.body.stream()].topic, &m.body)).collect();
    assert_eq!(rows.len(), written.len());
    let (rows, written) = (sorted(rows), sorted(written));
    for (r, w) in rows.iter().zip(&written) {
        assert_eq!(r, w);
    }
    assert!(tape.resolution.found.contains_key(&Stream::ScannerLine));
}
