//! CDR encoding and decoding of the tape's messages with `cdr-encoding` (serde): the 4-byte
//! encapsulation header (`00 01 00 00` little-endian CDR, `00 00 00 00` big-endian), then the
//! fields in order; and the value checks of the contract applied to each decoded message
//! (finite numbers, coordinates in range, scan line layout).
//!
//! Must not: look at channels, stamps order or topics' names beyond labelling problems.

use byteorder::{BigEndian, LittleEndian};
use serde::de::DeserializeOwned;
use serde::Serialize;

use super::error::TapeProblem;
use super::msg::{Image, Imu, NavSatFix, NavSatStatus, TwistStamped, Vector3};
use super::{Body, ScanLine, Stream};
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
pub fn decode<T: DeserializeOwned>(data: &[u8]) -> Result<(T, usize), String> {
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

    fn vector(&self, field: &str, v: &Vector3) -> Result<(), TapeProblem> {
        self.finite(&format!("{field}.x"), v.x)?;
        self.finite(&format!("{field}.y"), v.y)?;
        self.finite(&format!("{field}.z"), v.z)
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
    c.vector("angular_velocity", &m.angular_velocity)?;
    c.vector("linear_acceleration", &m.linear_acceleration)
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
        for (i, v) in m.position_covariance.iter().enumerate() {
            c.finite(&format!("position_covariance[{i}]"), *v)?;
        }
    }
    Ok(())
}

fn scan_line(c: &Ctx, m: Image) -> Result<ScanLine, TapeProblem> {
    let bad = |detail: String| TapeProblem::ImageLayout {
        index: c.index,
        topic: c.topic.to_string(),
        stamp: c.stamp,
        detail,
    };
    if m.encoding != "mono16" {
        return Err(bad(format!("encoding is `{}`, expected `mono16`", m.encoding)));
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
    let pixels = m.data.chunks_exact(2).map(|b| u16::from_le_bytes([b[0], b[1]])).collect();
    Ok(ScanLine { header: m.header, pixels })
}

fn decode_checked<'t, T: DeserializeOwned>(
    data: &[u8],
    index: u64,
    topic: &'t str,
    stamp_of: impl Fn(&T) -> UtcNs,
) -> Result<(T, Ctx<'t>, usize), TapeProblem> {
    let (m, trailing) =
        decode::<T>(data).map_err(|detail| TapeProblem::Decode { index, topic: topic.to_string(), detail })?;
    let stamp = stamp_of(&m);
    Ok((m, Ctx { index, topic, stamp }, trailing))
}

/// Decodes and checks message `index` of `stream` (on `topic`). On success also returns a
/// warning when unexpected bytes follow the message.
pub fn decode_body(
    stream: Stream,
    data: &[u8],
    index: u64,
    topic: &str,
) -> Result<(Body, Option<TapeProblem>), TapeProblem> {
    let (body, ctx, trailing) = match stream {
        Stream::Imu => {
            let (m, c, t) = decode_checked::<Imu>(data, index, topic, |m| m.header.stamp.utc())?;
            check_imu(&c, &m)?;
            (Body::Imu(m), c, t)
        }
        Stream::InsFix => {
            let (m, c, t) = decode_checked::<NavSatFix>(data, index, topic, |m| m.header.stamp.utc())?;
            c.position(&m)?;
            (Body::InsFix(m), c, t)
        }
        Stream::InsVelocity => {
            let (m, c, t) = decode_checked::<TwistStamped>(data, index, topic, |m| m.header.stamp.utc())?;
            c.vector("twist.linear", &m.twist.linear)?;
            (Body::InsVelocity(m), c, t)
        }
        Stream::GnssFix => {
            let (m, c, t) = decode_checked::<NavSatFix>(data, index, topic, |m| m.header.stamp.utc())?;
            check_gnss(&c, &m)?;
            (Body::GnssFix(m), c, t)
        }
        Stream::ScannerLine => {
            let (m, c, t) = decode_checked::<Image>(data, index, topic, |m| m.header.stamp.utc())?;
            let line = scan_line(&c, m)?;
            (Body::ScannerLine(line), c, t)
        }
    };
    let nanosec = body.header().stamp.nanosec;
    if nanosec >= 1_000_000_000 {
        return Err(ctx.out_of_range("header.stamp.nanosec", f64::from(nanosec)));
    }
    let warning = (trailing > MAX_PADDING).then(|| TapeProblem::TrailingBytes {
        index,
        topic: topic.to_string(),
        stamp: ctx.stamp,
        count: trailing,
    });
    Ok((body, warning))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tape::msg::Header;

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
            let r = decode_body(Stream::GnssFix, &bytes[..cut], 3, "/gnss/fix");
            assert!(matches!(r, Err(TapeProblem::Decode { index: 3, .. })), "cut {cut}: {r:?}");
        }
    }

    #[test]
    fn image_step_mismatch_is_named() {
        let mut img = Image::mono16_line(Header::default(), &[1, 2, 3]);
        img.step = 8;
        let r = decode_body(Stream::ScannerLine, &encode(&img).unwrap(), 0, "/scanner/line");
        assert!(matches!(r, Err(TapeProblem::ImageLayout { ref detail, .. }) if detail.contains("step")), "{r:?}");
    }

    #[test]
    fn nan_fields_are_named() {
        let mut m = TwistStamped::default();
        m.twist.linear.y = f64::NAN;
        let r = decode_body(Stream::InsVelocity, &encode(&m).unwrap(), 9, "/ins/velocity");
        assert!(matches!(r, Err(TapeProblem::NonFinite { index: 9, ref field, .. }) if field == "twist.linear.y"));
    }
}
