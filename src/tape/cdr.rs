//! CDR encoding and decoding of the tape's messages with `cdr-encoding` (serde): the 4-byte
//! encapsulation header (`00 01 00 00` little-endian CDR, `00 00 00 00` big-endian), then the
//! fields in order; and the value checks of the contract applied to each decoded message
//! (finite numbers, coordinates in range, scan line layout). The reader's decoding tries the
//! little-endian fast path of `cdr_le` first and falls back to serde for what it leaves.
//!
//! Must not: look at channels, stamps order or topics' names beyond labelling problems.

use byteorder::{BigEndian, LittleEndian};
use serde::{Deserialize, Serialize};

use super::cdr_le::{LeReader, ReadLe};
use super::error::TapeProblem;
use super::msg::{Header, Imu, NavSatFix, NavSatStatus, TwistStamped, Vector3};
use super::{Body, ScanLine, Stream, TapeMessage};
use crate::time::UtcNs;

/// CDR payloads may be padded to a multiple of 4 bytes; more trailing bytes than this hint at
/// a schema mismatch.
const MAX_PADDING: usize = 3;

/// Serializes `msg` as little-endian CDR with its encapsulation header.
pub fn encode<T: Serialize>(msg: &T) -> Result<Vec<u8>, String> {
    let mut out = vec![0x00, 0x01, 0x00, 0x00];
    cdr_encoding::to_writer::<T, LittleEndian, _>(&mut out, msg).map_err(|e| e.to_string())?;
    Ok(out)
}

/// Deserializes a CDR payload with its encapsulation header; returns the message and the
/// number of bytes left over after it.
pub fn decode<'de, T: Deserialize<'de>>(data: &'de [u8]) -> Result<(T, usize), String> {
    let Some((head, body)) = data.split_first_chunk::<4>() else {
        return Err(format!("payload of {} bytes is shorter than the 4-byte CDR header", data.len()));
    };
    let decoded = match head[..2] {
        [0x00, 0x01] => cdr_encoding::from_bytes::<T, LittleEndian>(body),
        [0x00, 0x00] => cdr_encoding::from_bytes::<T, BigEndian>(body),
        _ => return Err(format!("CDR encapsulation {:02x}{:02x} is not plain CDR (00 00 or 00 01)", head[0], head[1])),
    };
    let (msg, used) = decoded.map_err(|e| match e {
        cdr_encoding::Error::Eof => format!("payload of {} bytes ends before the message does (too short)", data.len()),
        e => e.to_string(),
    })?;
    Ok((msg, body.len().saturating_sub(used)))
}

/// Labels problems found in one message.
struct Ctx<'a> {
    index: u64,
    topic: &'a str,
    stamp: UtcNs,
}

impl Ctx<'_> {
    fn finite(&self, field: &str, value: f64) -> Result<(), TapeProblem> {
        if value.is_finite() {
            Ok(())
        } else {
            Err(TapeProblem::NonFinite {
                index: self.index,
                topic: self.topic.to_string(),
                stamp: self.stamp,
                field: field.to_string(),
                value,
            })
        }
    }

    fn vector(&self, fields: [&str; 3], v: &Vector3) -> Result<(), TapeProblem> {
        self.finite(fields[0], v.x)?;
        self.finite(fields[1], v.y)?;
        self.finite(fields[2], v.z)
    }

    fn range(&self, field: &str, value: f64, limit: f64) -> Result<(), TapeProblem> {
        self.finite(field, value)?;
        if value.abs() <= limit {
            Ok(())
        } else {
            Err(self.out_of_range(field, value))
        }
    }

    fn out_of_range(&self, field: &str, value: f64) -> TapeProblem {
        TapeProblem::OutOfRange {
            index: self.index,
            topic: self.topic.to_string(),
            stamp: self.stamp,
            field: field.to_string(),
            value,
        }
    }

    fn position(&self, fix: &NavSatFix) -> Result<(), TapeProblem> {
        self.range("latitude", fix.latitude, 90.0)?;
        self.range("longitude", fix.longitude, 180.0)?;
        self.finite("altitude", fix.altitude)
    }
}

fn check_imu(c: &Ctx, m: &Imu) -> Result<(), TapeProblem> {
    let q = &m.orientation;
    for (f, v) in [("orientation.x", q.x), ("orientation.y", q.y), ("orientation.z", q.z), ("orientation.w", q.w)] {
        c.finite(f, v)?;
    }
    let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
    if (norm - 1.0).abs() > 1e-3 {
        return Err(c.out_of_range("orientation (quaternion norm)", norm));
    }
    c.vector(["angular_velocity.x", "angular_velocity.y", "angular_velocity.z"], &m.angular_velocity)?;
    c.vector(["linear_acceleration.x", "linear_acceleration.y", "linear_acceleration.z"], &m.linear_acceleration)
}

/// A raw IMU sample: its orientation is unused (the extension writes the identity), so only
/// the rate and the specific force are checked.
fn check_imu_raw(c: &Ctx, m: &Imu) -> Result<(), TapeProblem> {
    c.vector(["angular_velocity.x", "angular_velocity.y", "angular_velocity.z"], &m.angular_velocity)?;
    c.vector(["linear_acceleration.x", "linear_acceleration.y", "linear_acceleration.z"], &m.linear_acceleration)
}

fn check_gnss(c: &Ctx, m: &NavSatFix) -> Result<(), TapeProblem> {
    let s = m.status.status;
    if !(NavSatStatus::STATUS_NO_FIX..=NavSatStatus::STATUS_GBAS_FIX).contains(&s) {
        return Err(c.out_of_range("status.status", f64::from(s)));
    }
    if s == NavSatStatus::STATUS_NO_FIX {
        return Ok(()); // the position fields carry no meaning
    }
    c.position(m)?;
    if m.position_covariance_type > 3 {
        return Err(c.out_of_range("position_covariance_type", f64::from(m.position_covariance_type)));
    }
    if m.position_covariance_type > 0 {
        if let Some(i) = m.position_covariance.iter().position(|v| !v.is_finite()) {
            c.finite(&format!("position_covariance[{i}]"), m.position_covariance[i])?;
        }
    }
    Ok(())
}

/// A `sensor_msgs/Image` decoded without copying its samples or its encoding name.
#[derive(Deserialize)]
pub(super) struct ImageView<'a> {
    pub(super) header: Header,
    pub(super) height: u32,
    pub(super) width: u32,
    pub(super) encoding: EncodingName,
    pub(super) is_bigendian: u8,
    pub(super) step: u32,
    #[serde(borrow)]
    pub(super) data: &'a [u8],
}

/// An image encoding: `None` for `mono16`, else the name found.
pub(super) struct EncodingName(pub(super) Option<String>);

impl<'de> Deserialize<'de> for EncodingName {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = EncodingName;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("an image encoding name")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<EncodingName, E> {
                Ok(EncodingName((v != "mono16").then(|| v.to_string())))
            }
        }
        d.deserialize_str(V)
    }
}

fn scan_line(c: &Ctx, m: ImageView) -> Result<ScanLine, TapeProblem> {
    let bad = |detail: String| TapeProblem::ImageLayout {
        index: c.index,
        topic: c.topic.to_string(),
        stamp: c.stamp,
        detail,
    };
    if let EncodingName(Some(name)) = &m.encoding {
        return Err(bad(format!("encoding is `{name}`, expected `mono16`")));
    }
    if m.height != 1 || m.width == 0 {
        return Err(bad(format!("image is {}x{} (width x height), expected one line", m.width, m.height)));
    }
    if m.is_bigendian != 0 {
        return Err(bad("is_bigendian is set, expected little-endian samples".to_string()));
    }
    if u64::from(m.step) != 2 * u64::from(m.width) {
        return Err(bad(format!(
            "step is {} bytes for width {}, expected {}",
            m.step,
            m.width,
            2 * u64::from(m.width)
        )));
    }
    if m.data.len() as u64 != u64::from(m.step) {
        return Err(bad(format!("data holds {} bytes, step says {}", m.data.len(), m.step)));
    }
    // One pass over the samples into a zeroed buffer of the right length (vectorizes to a copy
    // on little-endian machines).
    let mut pixels = vec![0u16; m.data.len() / 2];
    for (p, b) in pixels.iter_mut().zip(m.data.chunks_exact(2)) {
        *p = u16::from_le_bytes([b[0], b[1]]);
    }
    Ok(ScanLine { header: m.header, pixels })
}

/// Decodes with the little-endian fast path (`cdr_le`) when it can read the payload, else with
/// serde (big-endian payloads, and anything the fast path leaves, such as a broken one).
fn decode_checked<'d, 't, T: Deserialize<'d> + ReadLe<'d>>(
    data: &'d [u8],
    index: u64,
    topic: &'t str,
    stamp_of: impl Fn(&T) -> UtcNs,
) -> Result<(T, Ctx<'t>, usize), TapeProblem> {
    let fast = match data.split_first_chunk::<4>() {
        Some(([0x00, 0x01, _, _], body)) => {
            let mut r = LeReader::new(body);
            T::read_le(&mut r).map(|m| (m, body.len() - r.consumed()))
        }
        _ => None,
    };
    let (m, trailing) = match fast {
        Some(decoded) => decoded,
        None => decode::<T>(data).map_err(|detail| TapeProblem::Decode { index, topic: topic.to_string(), detail })?,
    };
    let stamp = stamp_of(&m);
    Ok((m, Ctx { index, topic, stamp }, trailing))
}

/// A decoded, checked message (boxed, so it moves as a pointer from here to the reader's
/// caller), and a warning when unexpected bytes follow it.
pub type Decoded = (Box<TapeMessage>, Option<Box<TapeProblem>>);

/// Decodes and checks message `index` of `stream` (on `topic`, recorded at `log_time_ns`).
pub fn decode_message(
    stream: Stream,
    data: &[u8],
    index: u64,
    topic: &str,
    log_time_ns: u64,
) -> Result<Decoded, Box<TapeProblem>> {
    let message = |stamp: UtcNs, body: Body| Box::new(TapeMessage { index, seq: 0, stamp, log_time_ns, body });
    let (msg, ctx, trailing) = match stream {
        Stream::Imu => {
            let (m, c, t) = decode_checked::<Imu>(data, index, topic, |m| m.header.stamp.utc())?;
            check_imu(&c, &m)?;
            (message(c.stamp, Body::Imu(m)), c, t)
        }
        Stream::ImuRaw => {
            let (m, c, t) = decode_checked::<Imu>(data, index, topic, |m| m.header.stamp.utc())?;
            check_imu_raw(&c, &m)?;
            (message(c.stamp, Body::ImuRaw(m)), c, t)
        }
        Stream::InsFix => {
            let (m, c, t) = decode_checked::<NavSatFix>(data, index, topic, |m| m.header.stamp.utc())?;
            c.position(&m)?;
            (message(c.stamp, Body::InsFix(m)), c, t)
        }
        Stream::InsVelocity => {
            let (m, c, t) = decode_checked::<TwistStamped>(data, index, topic, |m| m.header.stamp.utc())?;
            c.vector(["twist.linear.x", "twist.linear.y", "twist.linear.z"], &m.twist.linear)?;
            (message(c.stamp, Body::InsVelocity(m)), c, t)
        }
        Stream::GnssFix => {
            let (m, c, t) = decode_checked::<NavSatFix>(data, index, topic, |m| m.header.stamp.utc())?;
            check_gnss(&c, &m)?;
            (message(c.stamp, Body::GnssFix(m)), c, t)
        }
        Stream::ScannerLine => {
            let (m, c, t) = decode_checked::<ImageView>(data, index, topic, |m| m.header.stamp.utc())?;
            let line = scan_line(&c, m)?;
            (message(c.stamp, Body::ScannerLine(line)), c, t)
        }
    };
    let nanosec = msg.body.header().stamp.nanosec;
    if nanosec >= 1_000_000_000 {
        return Err(Box::new(ctx.out_of_range("header.stamp.nanosec", f64::from(nanosec))));
    }
    let warning = (trailing > MAX_PADDING).then(|| {
        Box::new(TapeProblem::TrailingBytes { index, topic: topic.to_string(), stamp: ctx.stamp, count: trailing })
    });
    Ok((msg, warning))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tape::msg::Image;

    #[test]
    fn imu_round_trips_through_cdr() {
        let mut m = Imu { header: Header::at(UtcNs(1_700_000_000_250_000_000), "imu"), ..Default::default() };
        m.angular_velocity.z = 0.01;
        m.orientation_covariance[0] = -1.0;
        let bytes = encode(&m).unwrap();
        assert_eq!(&bytes[..4], &[0, 1, 0, 0]);
        let (back, trailing) = decode::<Imu>(&bytes).unwrap();
        assert_eq!(back, m);
        assert_eq!(trailing, 0);
    }

    #[test]
    fn short_payloads_are_problems_not_panics() {
        let bytes = encode(&NavSatFix::default()).unwrap();
        for cut in 0..bytes.len() {
            let r = decode_message(Stream::GnssFix, &bytes[..cut], 3, "/gnss/fix", 0);
            assert!(
                matches!(r.as_ref().err().map(|e| &**e), Some(TapeProblem::Decode { index: 3, .. })),
                "cut {cut}: {r:?}"
            );
        }
    }

    #[test]
    fn image_step_mismatch_is_named() {
        let mut img = Image::mono16_line(Header::default(), &[1, 2, 3]);
        img.step = 8;
        let r = decode_message(Stream::ScannerLine, &encode(&img).unwrap(), 0, "/scanner/line", 0);
        assert!(
            matches!(r.as_ref().err().map(|e| &**e), Some(TapeProblem::ImageLayout { detail, .. }) if detail.contains("step")),
            "{r:?}"
        );
    }

    #[test]
    fn nan_fields_are_named() {
        let mut m = TwistStamped::default();
        m.twist.linear.y = f64::NAN;
        let r = decode_message(Stream::InsVelocity, &encode(&m).unwrap(), 9, "/ins/velocity", 0);
        assert!(
            matches!(r.as_ref().err().map(|e| &**e), Some(TapeProblem::NonFinite { index: 9, field, .. }) if field == "twist.linear.y")
        );
    }
}
