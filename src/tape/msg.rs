//! The ROS 2 message types a flight tape carries, as serde structs laid out field for field
//! like their `.msg` definitions (so that CDR (de)serialization is positional and exact), and
//! their canonical `ros2msg` schema texts: the `.msg` text followed, per nested type, by a line
//! of 80 `=` and `MSG: pkg/Type` with its text — what `mcap_ros2.writer` and rosbag2 write.
//!
//! Must not: validate values or know about topics; `cdr` decodes and checks, `topics` maps
//! channels to streams.

use serde::{Deserialize, Serialize};

use crate::time::UtcNs;

/// `builtin_interfaces/Time`: seconds and nanoseconds since 1970 (ROS time, UTC).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// The instant as the crate's time type.
    pub fn utc(&self) -> UtcNs {
        UtcNs::from_sec_nanosec(self.sec, self.nanosec)
    }

    /// From the crate's time type (floor division, so `nanosec` is always in `0..1e9`).
    pub fn from_utc(t: UtcNs) -> Self {
        let sec = t.0.div_euclid(1_000_000_000);
        let nanosec = t.0.rem_euclid(1_000_000_000);
        Time { sec: sec as i32, nanosec: nanosec as u32 }
    }
}

/// `std_msgs/Header`: the measurement time and the frame.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

impl Header {
    /// A header stamped at `t` in frame `frame_id`.
    pub fn at(t: UtcNs, frame_id: &str) -> Self {
        Header { stamp: Time::from_utc(t), frame_id: frame_id.to_string() }
    }
}

/// `geometry_msgs/Vector3`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/Quaternion` (x, y, z, w).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }
    }
}

/// `geometry_msgs/Twist`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}

/// `geometry_msgs/TwistStamped`: on `/ins/velocity`, `twist.linear` is the ENU velocity, m/s.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistStamped {
    pub header: Header,
    pub twist: Twist,
}

/// `sensor_msgs/Imu`: the INS's attitude (body FLU → ENU), body rates and specific force.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Imu {
    pub header: Header,
    pub orientation: Quaternion,
    pub orientation_covariance: [f64; 9],
    pub angular_velocity: Vector3,
    pub angular_velocity_covariance: [f64; 9],
    pub linear_acceleration: Vector3,
    pub linear_acceleration_covariance: [f64; 9],
}

/// `sensor_msgs/NavSatStatus`. `status`: 2 GBAS (differential), 1 SBAS, 0 standalone, -1 no fix.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct NavSatStatus {
    pub status: i8,
    pub service: u16,
}

impl NavSatStatus {
    pub const STATUS_NO_FIX: i8 = -1;
    pub const STATUS_FIX: i8 = 0;
    pub const STATUS_SBAS_FIX: i8 = 1;
    pub const STATUS_GBAS_FIX: i8 = 2;
    pub const SERVICE_GPS: u16 = 1;
}

/// `sensor_msgs/NavSatFix`: degrees on WGS-84 and ellipsoidal height, m.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct NavSatFix {
    pub header: Header,
    pub status: NavSatStatus,
    pub latitude: f64,
    pub longitude: f64,
    pub altitude: f64,
    pub position_covariance: [f64; 9],
    pub position_covariance_type: u8,
}

/// `sensor_msgs/Image`; on `/scanner/line` one `mono16` line (`height` 1, `step` 2·`width`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Image {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub encoding: String,
    pub is_bigendian: u8,
    pub step: u32,
    #[serde(with = "cdr_bytes")]
    pub data: Vec<u8>,
}

impl Image {
    /// A little-endian `mono16` scan line holding `pixels`.
    pub fn mono16_line(header: Header, pixels: &[u16]) -> Self {
        let data: Vec<u8> = pixels.iter().flat_map(|p| p.to_le_bytes()).collect();
        Image {
            header,
            height: 1,
            width: pixels.len() as u32,
            encoding: "mono16".to_string(),
            is_bigendian: 0,
            step: 2 * pixels.len() as u32,
            data,
        }
    }
}

/// `uint8[]` as one length-prefixed byte block (CDR's layout for a byte sequence), instead of
/// serde's element-by-element sequence: the same bytes on the wire, decoded in one copy.
mod cdr_bytes {
    use serde::{de, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(bytes: &[u8], s: S) -> Result<S::Ok, S::Error> {
        s.serialize_bytes(bytes)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<u8>, D::Error> {
        struct Bytes;
        impl<'de> de::Visitor<'de> for Bytes {
            type Value = Vec<u8>;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a uint8 sequence")
            }
            fn visit_bytes<E: de::Error>(self, v: &[u8]) -> Result<Vec<u8>, E> {
                Ok(v.to_vec())
            }
            fn visit_byte_buf<E: de::Error>(self, v: Vec<u8>) -> Result<Vec<u8>, E> {
                Ok(v)
            }
        }
        d.deserialize_byte_buf(Bytes)
    }
}

const SEPARATOR: &str = "================================================================================";

const HEADER_MSG: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
const TIME_MSG: &str = "int32 sec\nuint32 nanosec\n";
const VECTOR3_MSG: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const QUATERNION_MSG: &str = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
const TWIST_MSG: &str = "Vector3  linear\nVector3  angular\n";
const NAVSATSTATUS_MSG: &str = "int8 STATUS_NO_FIX =  -1\nint8 STATUS_FIX =      0\nint8 STATUS_SBAS_FIX = 1\n\
int8 STATUS_GBAS_FIX = 2\nint8 status\nuint16 SERVICE_GPS =     1\nuint16 SERVICE_GLONASS = 2\n\
uint16 SERVICE_COMPASS = 4\nuint16 SERVICE_GALILEO = 8\nuint16 service\n";
const IMU_MSG: &str =
    "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n\
geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n\
geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n";
const NAVSATFIX_MSG: &str = "std_msgs/Header header\nNavSatStatus status\nfloat64 latitude\nfloat64 longitude\n\
float64 altitude\nfloat64[9] position_covariance\nuint8 COVARIANCE_TYPE_UNKNOWN = 0\n\
uint8 COVARIANCE_TYPE_APPROXIMATED = 1\nuint8 COVARIANCE_TYPE_DIAGONAL_KNOWN = 2\nuint8 COVARIANCE_TYPE_KNOWN = 3\n\
uint8 position_covariance_type\n";
const TWISTSTAMPED_MSG: &str = "std_msgs/Header header\nTwist twist\n";
const IMAGE_MSG: &str = "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\n\
uint32 step\nuint8[] data\n";

/// One of the message types of the contract.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum MsgType {
    Imu,
    NavSatFix,
    TwistStamped,
    Image,
}

impl MsgType {
    /// The schema name as the contract writes it (`pkg/msg/Type`).
    pub fn schema_name(self) -> &'static str {
        match self {
            MsgType::Imu => "sensor_msgs/msg/Imu",
            MsgType::NavSatFix => "sensor_msgs/msg/NavSatFix",
            MsgType::TwistStamped => "geometry_msgs/msg/TwistStamped",
            MsgType::Image => "sensor_msgs/msg/Image",
        }
    }

    /// The canonical `ros2msg` schema text: the message, then each nested type once.
    pub fn schema_text(self) -> String {
        let (main, nested): (&str, &[(&str, &str)]) = match self {
            MsgType::Imu => (
                IMU_MSG,
                &[
                    ("std_msgs/Header", HEADER_MSG),
                    ("builtin_interfaces/Time", TIME_MSG),
                    ("geometry_msgs/Quaternion", QUATERNION_MSG),
                    ("geometry_msgs/Vector3", VECTOR3_MSG),
                ],
            ),
            MsgType::NavSatFix => (
                NAVSATFIX_MSG,
                &[
                    ("std_msgs/Header", HEADER_MSG),
                    ("builtin_interfaces/Time", TIME_MSG),
                    ("sensor_msgs/NavSatStatus", NAVSATSTATUS_MSG),
                ],
            ),
            MsgType::TwistStamped => (
                TWISTSTAMPED_MSG,
                &[
                    ("std_msgs/Header", HEADER_MSG),
                    ("builtin_interfaces/Time", TIME_MSG),
                    ("geometry_msgs/Twist", TWIST_MSG),
                    ("geometry_msgs/Vector3", VECTOR3_MSG),
                ],
            ),
            MsgType::Image => (IMAGE_MSG, &[("std_msgs/Header", HEADER_MSG), ("builtin_interfaces/Time", TIME_MSG)]),
        };
        let mut text = main.to_string();
        for (name, body) in nested {
            text.push_str(SEPARATOR);
            text.push_str("\nMSG: ");
            text.push_str(name);
            text.push('\n');
            text.push_str(body);
        }
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_round_trips_negative_and_positive_instants() {
        for ns in [0_i64, 1, 999_999_999, 1_700_000_000_123_456_789, -1, -1_000_000_001] {
            let t = Time::from_utc(UtcNs(ns));
            assert!(t.nanosec < 1_000_000_000);
            assert_eq!(t.utc(), UtcNs(ns));
        }
    }

    #[test]
    fn schema_texts_separate_nested_types_with_80_equals() {
        let text = MsgType::Imu.schema_text();
        assert_eq!(SEPARATOR.len(), 80);
        assert!(text.starts_with("std_msgs/Header header\n"));
        assert_eq!(text.matches("\nMSG: ").count(), 4);
        assert!(text.contains(&format!("{SEPARATOR}\nMSG: builtin_interfaces/Time\nint32 sec\n")));
    }
}
