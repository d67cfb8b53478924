//! The fast path of CDR decoding: the tape's five message layouts read field by field straight
//! from a little-endian payload body (the bytes after the `00 01 00 00` encapsulation header),
//! with the same alignment (relative to the body's start) and the same byte count consumed as
//! `cdr-encoding`'s serde decoder, but without its per-field calls. Every read is bounds
//! checked; a payload this reader cannot take as it stands (too short, a string without its
//! NUL or not UTF-8, an image encoding other than `mono16`) gives `None`, and the caller then
//! decodes it with serde, which names the problem exactly as before.
//!
//! Must not: report problems itself, check values (that is `cdr`'s job after decoding), or
//! accept a payload the serde decoder would reject or read to different values.

use super::cdr::{EncodingName, ImageView};
use super::msg::{Header, Imu, NavSatFix, NavSatStatus, Quaternion, Time, Twist, TwistStamped, Vector3};

/// A cursor over a little-endian CDR body.
pub(super) struct LeReader<'a> {
    body: &'a [u8],
    /// Bytes consumed so far (alignment is relative to the body's start, as in `cdr-encoding`).
    pos: usize,
}

impl<'a> LeReader<'a> {
    pub(super) fn new(body: &'a [u8]) -> Self {
        LeReader { body, pos: 0 }
    }

    /// Bytes consumed, padding included.
    pub(super) fn consumed(&self) -> usize {
        self.pos
    }

    #[inline(always)]
    fn take(&mut self, count: usize) -> Option<&'a [u8]> {
        let end = self.pos.checked_add(count)?;
        let bytes = self.body.get(self.pos..end)?;
        self.pos = end;
        Some(bytes)
    }

    #[inline(always)]
    fn fixed<const N: usize>(&mut self) -> Option<[u8; N]> {
        // Multi-byte numbers are aligned to their own size.
        if N > 1 {
            let modulo = self.pos % N;
            if modulo != 0 {
                self.take(N - modulo)?;
            }
        }
        let bytes = self.body.get(self.pos..)?.first_chunk::<N>()?;
        self.pos += N;
        Some(*bytes)
    }

    #[inline(always)]
    fn u8(&mut self) -> Option<u8> {
        self.fixed::<1>().map(u8::from_le_bytes)
    }

    #[inline(always)]
    fn i8(&mut self) -> Option<i8> {
        self.fixed::<1>().map(i8::from_le_bytes)
    }

    #[inline(always)]
    fn u16(&mut self) -> Option<u16> {
        self.fixed::<2>().map(u16::from_le_bytes)
    }

    #[inline(always)]
    fn u32(&mut self) -> Option<u32> {
        self.fixed::<4>().map(u32::from_le_bytes)
    }

    #[inline(always)]
    fn i32(&mut self) -> Option<i32> {
        self.fixed::<4>().map(i32::from_le_bytes)
    }

    #[inline(always)]
    fn f64(&mut self) -> Option<f64> {
        self.fixed::<8>().map(f64::from_le_bytes)
    }

    #[inline(always)]
    fn f64s<const N: usize>(&mut self) -> Option<[f64; N]> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64()?;
        }
        Some(out)
    }

    /// A length-prefixed byte block (`uint8[]`).
    #[inline(always)]
    fn bytes(&mut self) -> Option<&'a [u8]> {
        let len = self.u32()? as usize;
        self.take(len)
    }

    /// A string's bytes without the NUL its length counts; `None` without that NUL (the serde
    /// decoder then decides) or when not UTF-8.
    #[inline(always)]
    fn str(&mut self) -> Option<&'a str> {
        let (nul, text) = self.bytes()?.split_last()?;
        if *nul != 0 {
            return None;
        }
        std::str::from_utf8(text).ok()
    }

    fn time(&mut self) -> Option<Time> {
        Some(Time { sec: self.i32()?, nanosec: self.u32()? })
    }

    fn header(&mut self) -> Option<Header> {
        let stamp = self.time()?;
        Some(Header { stamp, frame_id: self.str()?.to_string() })
    }

    fn vector3(&mut self) -> Option<Vector3> {
        let [x, y, z] = self.f64s::<3>()?;
        Some(Vector3 { x, y, z })
    }
}

/// A message layout the fast path reads.
pub(super) trait ReadLe<'a>: Sized {
    fn read_le(r: &mut LeReader<'a>) -> Option<Self>;
}

impl ReadLe<'_> for Imu {
    fn read_le(r: &mut LeReader) -> Option<Self> {
        let header = r.header()?;
        let [x, y, z, w] = r.f64s::<4>()?;
        Some(Imu {
            header,
            orientation: Quaternion { x, y, z, w },
            orientation_covariance: r.f64s()?,
            angular_velocity: r.vector3()?,
            angular_velocity_covariance: r.f64s()?,
            linear_acceleration: r.vector3()?,
            linear_acceleration_covariance: r.f64s()?,
        })
    }
}

impl ReadLe<'_> for NavSatFix {
    fn read_le(r: &mut LeReader) -> Option<Self> {
        Some(NavSatFix {
            header: r.header()?,
            status: NavSatStatus { status: r.i8()?, service: r.u16()? },
            latitude: r.f64()?,
            longitude: r.f64()?,
            altitude: r.f64()?,
            position_covariance: r.f64s()?,
            position_covariance_type: r.u8()?,
        })
    }
}

impl ReadLe<'_> for TwistStamped {
    fn read_le(r: &mut LeReader) -> Option<Self> {
        Some(TwistStamped { header: r.header()?, twist: Twist { linear: r.vector3()?, angular: r.vector3()? } })
    }
}

impl<'a> ReadLe<'a> for ImageView<'a> {
    fn read_le(r: &mut LeReader<'a>) -> Option<Self> {
        let header = r.header()?;
        let height = r.u32()?;
        let width = r.u32()?;
        if r.str()? != "mono16" {
            return None; // the serde decoder keeps the name for the problem
        }
        Some(ImageView {
            header,
            height,
            width,
            encoding: EncodingName(None),
            is_bigendian: r.u8()?,
            step: r.u32()?,
            data: r.bytes()?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tape::cdr::{decode, encode};
    use crate::tape::msg::Image;
    use crate::time::UtcNs;

    fn fast<'a, T: ReadLe<'a>>(bytes: &'a [u8]) -> Option<(T, usize)> {
        let mut r = LeReader::new(&bytes[4..]);
        let m = T::read_le(&mut r)?;
        Some((m, bytes.len() - 4 - r.consumed()))
    }

    #[test]
    fn reads_what_serde_reads_and_consumes_as_much() {
        let header = Header::at(UtcNs(1_700_000_000_123_456_789), "imu_link");
        let mut imu = Imu { header: header.clone(), ..Default::default() };
        imu.linear_acceleration.z = 9.81;
        imu.orientation_covariance[8] = -1.0;
        let bytes = encode(&imu).unwrap();
        assert_eq!(fast::<Imu>(&bytes), Some(decode::<Imu>(&bytes).unwrap()));
        let fix = NavSatFix {
            header: header.clone(),
            status: NavSatStatus { status: -1, service: 9 },
            latitude: 48.1,
            position_covariance_type: 3,
            ..Default::default()
        };
        let mut bytes = encode(&fix).unwrap();
        bytes.extend_from_slice(&[0; 7]);
        assert_eq!(fast::<NavSatFix>(&bytes), Some(decode::<NavSatFix>(&bytes).unwrap()));
        let twist = TwistStamped { header: Header::at(UtcNs(5), ""), ..Default::default() };
        let bytes = encode(&twist).unwrap();
        assert_eq!(fast::<TwistStamped>(&bytes), Some(decode::<TwistStamped>(&bytes).unwrap()));
        let bytes = encode(&Image::mono16_line(header, &[1, 2, 3, 65535])).unwrap();
        let (view, trailing) = fast::<ImageView>(&bytes).unwrap();
        let (slow, slow_trailing) = decode::<ImageView>(&bytes).unwrap();
        assert_eq!((view.header, view.width, view.step, view.data), (slow.header, slow.width, slow.step, slow.data));
        assert_eq!(trailing, slow_trailing);
    }

    #[test]
    fn leaves_what_it_cannot_read_to_serde() {
        let bytes = encode(&NavSatFix::default()).unwrap();
        for cut in 4..bytes.len() {
            assert!(fast::<NavSatFix>(&bytes[..cut]).is_none(), "cut {cut}");
        }
        let mut img = Image::mono16_line(Header::default(), &[1]);
        img.encoding = "rgb8".to_string();
        assert!(fast::<ImageView>(&encode(&img).unwrap()).is_none());
    }
}
