//! Flight tapes (docs/tape-format.md, the contract in shared/contracts/tape.md): MCAP files of
//! ROS 2 messages in CDR holding the INS solution, GNSS fixes and scanner lines of one flight.
//!
//! [`Tape::open`] checks the container, finds the five streams by topic name or by type (and,
//! when asked, the optional `/ins/imu_raw` of the contract extension, by name only) and
//! checks their schemas by field layout; [`Tape::messages`] streams the decoded, validated
//! messages merged in header-stamp order within a bounded reorder window, never holding more
//! than that window in memory; [`TapeWriter`] writes tapes (for tests and the simulator);
//! [`inspect`] summarizes one for `dovetail inspect`. Must not: interpret the navigation data
//! (that is `smooth/`), or hold a whole tape in memory.

pub mod cdr;
mod cdr_le;
pub(crate) mod error;
pub(crate) mod inspect;
mod merge;
pub mod metadata;
pub(crate) mod msg;
pub(crate) mod reader;
mod scan;
pub(crate) mod schema;
pub(crate) mod stream;
mod summary;
pub(crate) mod topics;
pub(crate) mod writer;

pub use error::{fmt_stamp, TapeError, TapeProblem};
pub use metadata::{GnssConfig, MissionConfig, ScannerConfig, TapeMetadata};
pub use msg::{Header, Image, Imu, MsgType, NavSatFix, NavSatStatus, Quaternion, Time, Twist, TwistStamped, Vector3};
pub use reader::{ChannelInfo, ReadOptions, Tape};
pub use stream::MessageStream;
pub use topics::{Resolution, TopicNames};
pub use writer::{Compression, TapeWriter, WriterOptions};

use crate::time::UtcNs;

/// The reorder window of the contract: messages may be out of stamp order by up to 2 s.
pub const REORDER_WINDOW_NS: i64 = 2_000_000_000;

/// The five data streams of the contract, and the optional streams of its documented,
/// backward-compatible extensions (docs/tape-format.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Stream {
    /// `/ins/imu`: INS attitude, body rates, specific force.
    Imu,
    /// `/ins/fix`: INS position of the IMU reference point.
    InsFix,
    /// `/ins/velocity`: INS velocity, ENU.
    InsVelocity,
    /// `/gnss/fix`: antenna position fixes, 1 Hz, gaps allowed.
    GnssFix,
    /// `/scanner/line`: one mono16 scan line per message.
    ScannerLine,
    /// `/ins/imu_raw` (extension): the IMU's own samples at their rate (100–2000 Hz), sensor
    /// means over each sample's interval centred on its stamp; orientation unused.
    ImuRaw,
}

impl Stream {
    /// Every stream of the contract (version 1), in its order.
    pub const ALL: [Stream; 5] =
        [Stream::Imu, Stream::InsFix, Stream::InsVelocity, Stream::GnssFix, Stream::ScannerLine];

    /// The optional streams of the contract's extensions: found by their topic name only
    /// (never by type), and read only by a caller that asks for them (`ReadOptions::extensions`).
    pub const EXTENSIONS: [Stream; 1] = [Stream::ImuRaw];

    /// The contract's streams and the extensions', in that order.
    pub const KNOWN: [Stream; 6] =
        [Stream::Imu, Stream::InsFix, Stream::InsVelocity, Stream::GnssFix, Stream::ScannerLine, Stream::ImuRaw];

    /// Whether the stream belongs to an extension rather than the contract.
    pub fn is_extension(self) -> bool {
        Stream::EXTENSIONS.contains(&self)
    }

    /// The message type the stream carries.
    pub fn msg_type(self) -> MsgType {
        match self {
            Stream::Imu | Stream::ImuRaw => MsgType::Imu,
            Stream::InsFix | Stream::GnssFix => MsgType::NavSatFix,
            Stream::InsVelocity => MsgType::TwistStamped,
            Stream::ScannerLine => MsgType::Image,
        }
    }

    /// The contract's default topic.
    pub fn default_topic(self) -> &'static str {
        match self {
            Stream::Imu => "/ins/imu",
            Stream::InsFix => "/ins/fix",
            Stream::InsVelocity => "/ins/velocity",
            Stream::GnssFix => "/gnss/fix",
            Stream::ScannerLine => "/scanner/line",
            Stream::ImuRaw => "/ins/imu_raw",
        }
    }

    /// A short name for reports (`imu`, `ins_fix`, …).
    pub fn name(self) -> &'static str {
        match self {
            Stream::Imu => "imu",
            Stream::InsFix => "ins_fix",
            Stream::InsVelocity => "ins_velocity",
            Stream::GnssFix => "gnss_fix",
            Stream::ScannerLine => "scanner_line",
            Stream::ImuRaw => "imu_raw",
        }
    }
}

/// One scan line: the header and the little-endian `mono16` samples, checked against the
/// image layout of the contract (`height` 1, `step` 2·`width`).
#[derive(Debug, Clone, PartialEq)]
pub struct ScanLine {
    pub header: Header,
    pub pixels: Vec<u16>,
}

/// A decoded message of one of the streams.
#[derive(Debug, Clone, PartialEq)]
pub enum Body {
    Imu(Imu),
    InsFix(NavSatFix),
    InsVelocity(TwistStamped),
    GnssFix(NavSatFix),
    ScannerLine(ScanLine),
    /// A raw IMU sample (`/ins/imu_raw`): only `angular_velocity` and `linear_acceleration`
    /// carry meaning.
    ImuRaw(Imu),
}

impl Body {
    /// The stream this body belongs to.
    pub fn stream(&self) -> Stream {
        match self {
            Body::Imu(_) => Stream::Imu,
            Body::InsFix(_) => Stream::InsFix,
            Body::InsVelocity(_) => Stream::InsVelocity,
            Body::GnssFix(_) => Stream::GnssFix,
            Body::ScannerLine(_) => Stream::ScannerLine,
            Body::ImuRaw(_) => Stream::ImuRaw,
        }
    }

    /// The message's `std_msgs/Header`.
    pub fn header(&self) -> &Header {
        match self {
            Body::Imu(m) | Body::ImuRaw(m) => &m.header,
            Body::InsFix(m) | Body::GnssFix(m) => &m.header,
            Body::InsVelocity(m) => &m.header,
            Body::ScannerLine(m) => &m.header,
        }
    }

    /// The measurement time (`header.stamp`).
    pub fn stamp(&self) -> UtcNs {
        self.header().stamp.utc()
    }
}

/// A message as the reader delivers it.
#[derive(Debug, Clone, PartialEq)]
pub struct TapeMessage {
    /// 0-based index of the message record in file order, across all channels (the index that
    /// problems name).
    pub index: u64,
    /// 0-based index among the delivered messages of its stream, in stamp order (for the
    /// scanner: the image `line` coordinate).
    pub seq: u64,
    /// The measurement time, `header.stamp`.
    pub stamp: UtcNs,
    /// The MCAP recording time, ns since 1970 (not the measurement time).
    pub log_time_ns: u64,
    pub body: Body,
}
