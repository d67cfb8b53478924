//! The import file (docs/import.md): which files to read, how their time column counts, the
//! units, frame and axis order of the IMU columns, the GNSS receiver's lever arm and sigmas,
//! the INS solution's velocity frame and attitude unit, and the mission record — parsed from
//! TOML (unknown keys refused) and checked into an [`ImportConfig`] whose every quantity is in
//! the tape contract's frame and units. Every error is a [`FileError`] naming the key.
//!
//! Must not: read the data files (the readers do), or guess a unit.

use std::path::{Path, PathBuf};

use super::sections::{File, GnssSection, ImuSection, InsSection, TimeSection};
use crate::file_error::FileError;
use crate::tape::MissionConfig;

pub use super::sections::{GnssColumns, ImuColumns, InsColumns};

const KIND: &str = "import file";

/// Standard gravity, m/s² (the `g` of `accel_unit = "g"` unless `imu.g_mps2` says otherwise).
pub const STANDARD_GRAVITY_MPS2: f64 = 9.806_65;

/// GPS time minus UTC since 2017-01-01, s (the default of `time.gps_minus_utc_s`).
pub const GPS_MINUS_UTC_S: i64 = 18;

/// 1980-01-06T00:00:00Z, the GPS epoch, as UTC seconds since 1970.
const GPS_EPOCH_UNIX_S: i64 = 315_964_800;

/// How a CSV's time column counts: its value `v` (s) is the UTC instant
/// `base_ns + v·1e9` (the GPS formats subtract the leap seconds in `base_ns`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeBase {
    pub base_ns: i64,
}

/// What the IMU CSV holds per row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImuQuantity {
    /// Angular rates and specific forces: the means over the interval centred on the stamp.
    Rates,
    /// Angle and velocity increments over the interval since the previous row.
    Increments,
}

/// The IMU: its file, columns and the conversion of its columns to body FLU in SI units.
#[derive(Debug, Clone)]
pub struct ImuConfig {
    pub file: PathBuf,
    pub quantity: ImuQuantity,
    /// Multiplies a gyro column to rad/s (rates) or rad (increments).
    pub gyro_to_si: f64,
    /// Multiplies an accelerometer column to m/s² (rates) or m/s (increments).
    pub accel_to_si: f64,
    /// body FLU axis i = `sign[i]` × CSV axis `column[i]` (axis order, signs and frame in one).
    pub flu_from_csv: [(usize, f64); 3],
    pub columns: ImuColumns,
}

/// Where the GNSS fixes come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GnssFormat {
    Csv,
    Nmea,
}

/// The GNSS receiver.
#[derive(Debug, Clone)]
pub struct GnssImport {
    pub file: PathBuf,
    pub format: GnssFormat,
    /// Antenna from the IMU reference point, body FLU, m.
    pub lever_arm_flu_m: [f64; 3],
    pub sigma_horizontal_m: f64,
    pub sigma_vertical_m: f64,
    /// The status of a CSV fix without a `status` column (-1..2).
    pub status: i8,
    /// NMEA: the UTC date of the first sentence, ns since 1970 at its midnight.
    pub date_ns: Option<i64>,
    /// NMEA: σ per horizontal axis = HDOP · UERE / √2; vertical = that × `vertical_over_horizontal`.
    pub uere_m: Option<f64>,
    pub vertical_over_horizontal: f64,
    pub require_checksum: bool,
    pub columns: GnssColumns,
}

/// The recorded INS solution.
#[derive(Debug, Clone)]
pub struct InsImport {
    pub file: PathBuf,
    /// True when the velocity columns are north, east, down.
    pub velocity_ned: bool,
    /// Multiplies an attitude column to rad.
    pub attitude_to_rad: f64,
    pub columns: InsColumns,
}

/// A checked import file: every path resolved against the file's folder.
#[derive(Debug, Clone)]
pub struct ImportConfig {
    pub path: PathBuf,
    pub time: TimeBase,
    pub imu: ImuConfig,
    pub gnss: GnssImport,
    pub ins: Option<InsImport>,
    /// The `dovetail.mission` record.
    pub mission: Option<MissionConfig>,
}

fn invalid(path: &Path, detail: String) -> FileError {
    FileError::invalid(KIND, path, detail)
}

/// A unit name's factor to SI, or an error naming the key and listing the names it takes.
fn unit(path: &Path, key: &str, name: &str, units: &[(&str, f64)], what: &str) -> Result<f64, FileError> {
    units.iter().find(|(n, _)| *n == name).map(|(_, f)| *f).ok_or_else(|| {
        let names: Vec<&str> = units.iter().map(|(n, _)| *n).collect();
        invalid(path, format!("`{key}` = {name:?} is not a unit of {what}; use one of {}", names.join(", ")))
    })
}

/// FLU ← FRD is diag(1, −1, −1); FLU ← FLU the identity.
fn frame_signs(path: &Path, key: &str, frame: &str) -> Result<[f64; 3], FileError> {
    match frame {
        "FLU" => Ok([1.0, 1.0, 1.0]),
        "FRD" => Ok([1.0, -1.0, -1.0]),
        other => Err(invalid(
            path,
            format!(
                "`{key}` = {other:?}: use \"FLU\" (x forward, y left, z up) or \"FRD\" (x forward, y right, z down)"
            ),
        )),
    }
}

/// `axes = ["x", "-z", "y"]`: body axis i is (±) CSV axis `axes[i]`; a permutation of x, y, z.
fn axis_map(path: &Path, axes: &[String; 3], signs: [f64; 3]) -> Result<[(usize, f64); 3], FileError> {
    let mut out = [(0, 1.0); 3];
    let mut seen = [false; 3];
    for (i, a) in axes.iter().enumerate() {
        let (sign, name) = match a.trim().strip_prefix('-') {
            Some(rest) => (-1.0, rest),
            None => (1.0, a.trim().strip_prefix('+').unwrap_or(a.trim())),
        };
        let column = ["x", "y", "z"].iter().position(|n| *n == name).ok_or_else(|| {
            invalid(path, format!("`imu.axes[{i}]` = {a:?}: give the CSV axis of body axis {}: x, y or z with an optional sign, e.g. \"-y\"", ["x", "y", "z"][i]))
        })?;
        if std::mem::replace(&mut seen[column], true) {
            return Err(invalid(
                path,
                format!("`imu.axes` = {axes:?} uses CSV axis {name} twice; give each of x, y, z once"),
            ));
        }
        out[i] = (column, sign * signs[i]);
    }
    Ok(out)
}

/// `YYYY-MM-DD` → ns since 1970 at that UTC midnight.
fn parse_date_ns(path: &Path, text: &str) -> Result<i64, FileError> {
    let bad = || invalid(path, format!("`gnss.date` = {text:?} is not a date; write it as \"YYYY-MM-DD\" (UTC)"));
    let parts: Vec<i64> =
        text.trim().split('-').map(|p| p.parse::<i64>().map_err(|_| bad())).collect::<Result<_, _>>()?;
    let [y, m, d] = parts[..] else { return Err(bad()) };
    if !(1..=12).contains(&m) || !(1..=31).contains(&d) || !(1980..=2200).contains(&y) {
        return Err(bad());
    }
    // Days from civil (H. Hinnant's algorithm, the inverse of `UtcNs::civil`).
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    Ok((era * 146_097 + doe - 719_468) * 86_400 * 1_000_000_000)
}

impl ImportConfig {
    /// Reads and checks an import file.
    pub fn load(path: &Path) -> Result<ImportConfig, FileError> {
        let text = std::fs::read_to_string(path).map_err(|e| FileError::read(KIND, path, e))?;
        Self::from_toml_str(&text, path)
    }

    /// Parses import TOML; `origin` names it and anchors the relative paths.
    pub fn from_toml_str(text: &str, origin: &Path) -> Result<ImportConfig, FileError> {
        let file: File = toml::from_str(text).map_err(|e| {
            let mut message = e.message().trim().replace('\n', " ");
            if let Some(span) = e.span() {
                let line_no = text[..span.start.min(text.len())].matches('\n').count() + 1;
                message = format!("line {line_no}: {message}");
            }
            FileError::syntax(KIND, origin, message)
        })?;
        let dir = origin.parent().unwrap_or(Path::new(""));
        let time = time_base(origin, &file.time)?;
        let imu = imu_config(origin, dir, &file.imu)?;
        let gnss = gnss_config(origin, dir, &file.gnss)?;
        let ins = file.ins.as_ref().map(|s| ins_config(origin, dir, s)).transpose()?;
        let mission = match &file.mission {
            None => None,
            Some(m) if !m.terrain_height_m.is_finite() => {
                return Err(invalid(
                    origin,
                    format!("`mission.terrain_height_m` = {} is not finite", m.terrain_height_m),
                ))
            }
            Some(m) => {
                let stem = origin.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
                Some(MissionConfig {
                    name: m.name.clone().unwrap_or(stem),
                    terrain_height_m: m.terrain_height_m,
                    utm_epsg: m.utm_epsg,
                })
            }
        };
        Ok(ImportConfig { path: origin.to_path_buf(), time, imu, gnss, ins, mission })
    }
}

fn time_base(path: &Path, t: &TimeSection) -> Result<TimeBase, FileError> {
    if !t.offset_s.is_finite() || t.offset_s.abs() > 1e6 {
        return Err(invalid(path, format!("`time.offset_s` = {} must be finite and within ±1e6 s", t.offset_s)));
    }
    let offset_ns = (t.offset_s * 1e9).round() as i64;
    let gps_ns = (GPS_EPOCH_UNIX_S - t.gps_minus_utc_s) * 1_000_000_000;
    let base_ns = match (t.format.as_str(), t.gps_week) {
        ("unix_s", _) => 0,
        ("gps_s", _) => gps_ns,
        ("gps_week_s", Some(w)) if (0..=10_000).contains(&w) => gps_ns + w * 604_800 * 1_000_000_000,
        ("gps_week_s", _) => {
            return Err(invalid(path, "`time.format` = \"gps_week_s\" needs `time.gps_week` (the full GPS week number, 0..10000)".into()))
        }
        (other, _) => {
            return Err(invalid(path, format!("`time.format` = {other:?}: use \"unix_s\" (UTC seconds since 1970), \"gps_s\" (GPS seconds since 1980-01-06) or \"gps_week_s\" (GPS seconds of `time.gps_week`)")))
        }
    };
    Ok(TimeBase { base_ns: base_ns + offset_ns })
}

fn imu_config(path: &Path, dir: &Path, s: &ImuSection) -> Result<ImuConfig, FileError> {
    let quantity = match s.quantity.as_str() {
        "rates" => ImuQuantity::Rates,
        "increments" => ImuQuantity::Increments,
        other => return Err(invalid(path, format!("`imu.quantity` = {other:?}: use \"rates\" (angular rates and specific forces) or \"increments\" (angle and velocity increments)"))),
    };
    if !(s.g_mps2 > 9.7 && s.g_mps2 < 9.9) {
        return Err(invalid(path, format!("`imu.g_mps2` = {} is not a value of g (9.7..9.9 m/s²)", s.g_mps2)));
    }
    let deg = std::f64::consts::PI / 180.0;
    let (gyro_to_si, accel_to_si) = match quantity {
        ImuQuantity::Rates => (
            unit(
                path,
                "imu.gyro_unit",
                &s.gyro_unit,
                &[("rad/s", 1.0), ("deg/s", deg), ("deg/h", deg / 3600.0)],
                "angular rate",
            )?,
            unit(
                path,
                "imu.accel_unit",
                &s.accel_unit,
                &[("m/s2", 1.0), ("m/s^2", 1.0), ("m/s²", 1.0), ("g", s.g_mps2)],
                "specific force",
            )?,
        ),
        ImuQuantity::Increments => (
            unit(path, "imu.gyro_unit", &s.gyro_unit, &[("rad", 1.0), ("deg", deg)], "angle increment")?,
            unit(path, "imu.accel_unit", &s.accel_unit, &[("m/s", 1.0)], "velocity increment")?,
        ),
    };
    let signs = frame_signs(path, "imu.frame", &s.frame)?;
    Ok(ImuConfig {
        file: dir.join(&s.file),
        quantity,
        gyro_to_si,
        accel_to_si,
        flu_from_csv: axis_map(path, &s.axes, signs)?,
        columns: s.columns.clone(),
    })
}

fn gnss_config(path: &Path, dir: &Path, s: &GnssSection) -> Result<GnssImport, FileError> {
    let ext = s.file.extension().map(|e| e.to_string_lossy().to_lowercase()).unwrap_or_default();
    let format = match (s.format.as_deref(), ext.as_str()) {
        (Some("csv"), _) | (None, "csv") => GnssFormat::Csv,
        (Some("nmea"), _) | (None, "nmea" | "txt" | "log" | "gga") => GnssFormat::Nmea,
        (Some(other), _) => return Err(invalid(path, format!("`gnss.format` = {other:?}: use \"csv\" or \"nmea\""))),
        (None, _) => {
            return Err(invalid(
                path,
                format!(
                    "`gnss.file` {:?}: say `gnss.format = \"csv\"` or `\"nmea\"` (the extension does not tell)",
                    s.file
                ),
            ))
        }
    };
    let signs = frame_signs(path, "gnss.lever_arm_frame", &s.lever_arm_frame)?;
    if s.lever_arm_m.iter().any(|v| !v.is_finite() || v.abs() > 100.0) {
        return Err(invalid(
            path,
            format!("`gnss.lever_arm_m` = {:?}: give three finite numbers in metres within ±100", s.lever_arm_m),
        ));
    }
    for (key, v) in [("sigma_horizontal_m", s.sigma_horizontal_m), ("sigma_vertical_m", s.sigma_vertical_m)] {
        if !(v > 0.0 && v.is_finite()) {
            return Err(invalid(path, format!("`gnss.{key}` = {v} must be a positive number of metres")));
        }
    }
    let status = match s.status.as_str() {
        "none" => -1,
        "standalone" => 0,
        "sbas" => 1,
        "differential" => 2,
        other => {
            return Err(invalid(
                path,
                format!("`gnss.status` = {other:?}: use \"standalone\", \"sbas\", \"differential\" or \"none\""),
            ))
        }
    };
    if let Some(u) = s.uere_m.filter(|u| !(*u > 0.0 && u.is_finite())) {
        return Err(invalid(path, format!("`gnss.uere_m` = {u} must be a positive number of metres")));
    }
    if !(s.vertical_over_horizontal > 0.0 && s.vertical_over_horizontal.is_finite()) {
        return Err(invalid(
            path,
            format!("`gnss.vertical_over_horizontal` = {} must be positive", s.vertical_over_horizontal),
        ));
    }
    let date_ns = s.date.as_deref().map(|d| parse_date_ns(path, d)).transpose()?;
    if format == GnssFormat::Nmea && date_ns.is_none() {
        return Err(invalid(path, "`gnss.date` is missing: NMEA GGA sentences carry only the UTC time of day; give the UTC date of the first sentence, e.g. date = \"2024-05-01\"".into()));
    }
    let a = s.lever_arm_m;
    Ok(GnssImport {
        file: dir.join(&s.file),
        format,
        lever_arm_flu_m: [a[0] * signs[0], a[1] * signs[1], a[2] * signs[2]],
        sigma_horizontal_m: s.sigma_horizontal_m,
        sigma_vertical_m: s.sigma_vertical_m,
        status,
        date_ns,
        uere_m: s.uere_m,
        vertical_over_horizontal: s.vertical_over_horizontal,
        require_checksum: s.require_checksum,
        columns: s.columns.clone(),
    })
}

fn ins_config(path: &Path, dir: &Path, s: &InsSection) -> Result<InsImport, FileError> {
    let velocity_ned = match s.velocity_frame.as_str() {
        "ENU" => false,
        "NED" => true,
        other => {
            return Err(invalid(
                path,
                format!(
                    "`ins.velocity_frame` = {other:?}: use \"ENU\" (east, north, up) or \"NED\" (north, east, down)"
                ),
            ))
        }
    };
    let attitude_to_rad = unit(
        path,
        "ins.attitude_unit",
        &s.attitude_unit,
        &[("deg", std::f64::consts::PI / 180.0), ("rad", 1.0)],
        "angle",
    )?;
    Ok(InsImport { file: dir.join(&s.file), velocity_ned, attitude_to_rad, columns: s.columns.clone() })
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = "[imu]\nfile = \"imu.csv\"\ngyro_unit = \"rad/s\"\naccel_unit = \"m/s2\"\n\
        [gnss]\nfile = \"gnss.csv\"\nlever_arm_m = [0.0, 0.0, 1.2]\nsigma_horizontal_m = 0.05\nsigma_vertical_m = 0.1\n";

    #[test]
    fn a_minimal_file_takes_every_default() {
        let c = ImportConfig::from_toml_str(MINIMAL, Path::new("d/import.toml")).unwrap();
        assert_eq!(c.imu.file, Path::new("d/imu.csv"));
        assert_eq!(c.imu.flu_from_csv, [(0, 1.0), (1, 1.0), (2, 1.0)]);
        assert_eq!(c.gnss.format, GnssFormat::Csv);
        assert_eq!(c.time.base_ns, 0);
        assert!(c.ins.is_none() && c.mission.is_none());
    }

    #[test]
    fn frd_and_axis_order_compose_into_one_map() {
        let text = MINIMAL
            .replace("accel_unit = \"m/s2\"\n", "accel_unit = \"g\"\nframe = \"FRD\"\naxes = [\"y\", \"-x\", \"z\"]\n");
        let c = ImportConfig::from_toml_str(&text, Path::new("i.toml")).unwrap();
        assert_eq!(c.imu.flu_from_csv, [(1, 1.0), (0, 1.0), (2, -1.0)]);
        assert_eq!(c.imu.accel_to_si, STANDARD_GRAVITY_MPS2);
    }

    #[test]
    fn dates_count_days_like_the_time_type() {
        let ns = parse_date_ns(Path::new("i.toml"), "2024-06-01").unwrap();
        let c = crate::time::UtcNs(ns).civil();
        assert_eq!((c.year, c.month, c.day, c.hour), (2024, 6, 1, 0));
        assert!(parse_date_ns(Path::new("i.toml"), "1970-01-01").is_err());
        assert!(parse_date_ns(Path::new("i.toml"), "2024-13-01").is_err());
    }

    #[test]
    fn unknown_units_frames_and_axes_are_named() {
        for (from, to, key) in [
            ("gyro_unit = \"rad/s\"", "gyro_unit = \"dps\"", "imu.gyro_unit"),
            ("accel_unit = \"m/s2\"", "accel_unit = \"ft/s2\"", "imu.accel_unit"),
            ("accel_unit = \"m/s2\"", "accel_unit = \"m/s2\"\nframe = \"NED\"", "imu.frame"),
            ("accel_unit = \"m/s2\"", "accel_unit = \"m/s2\"\naxes = [\"x\", \"x\", \"z\"]", "imu.axes"),
        ] {
            let e = ImportConfig::from_toml_str(&MINIMAL.replace(from, to), Path::new("i.toml")).unwrap_err();
            assert!(e.to_string().contains(key), "{key}: {e}");
        }
    }
}
