//! The tape's metadata records (`dovetail.scanner`, `dovetail.gnss`, `dovetail.mission`) as
//! typed configurations: parsing the string maps of the contract (numbers in decimal, lever
//! arms as `"x,y,z"` in body FLU metres) and formatting them back for the writer.
//!
//! Must not: invent defaults for missing keys — a record that lacks a key is invalid and the
//! reason is reported.

use std::collections::BTreeMap;

/// Name of the scanner metadata record.
pub const SCANNER_RECORD: &str = "dovetail.scanner";
/// Name of the GNSS metadata record.
pub const GNSS_RECORD: &str = "dovetail.gnss";
/// Name of the mission metadata record.
pub const MISSION_RECORD: &str = "dovetail.mission";

/// The line scanner: `dovetail.scanner`.
#[derive(Debug, Clone, PartialEq)]
pub struct ScannerConfig {
    /// Samples per line, N.
    pub pixels: u32,
    /// Angle between neighbouring samples, rad.
    pub ifov_rad: f64,
    pub boresight_roll_rad: f64,
    pub boresight_pitch_rad: f64,
    pub boresight_yaw_rad: f64,
    /// Scanner origin from the IMU reference point, body FLU, m.
    pub lever_arm_m: [f64; 3],
    /// The DN at or above which a sample is saturated.
    pub saturation_dn: u16,
}

/// The GNSS receiver: `dovetail.gnss`.
#[derive(Debug, Clone, PartialEq)]
pub struct GnssConfig {
    /// Antenna phase centre from the IMU reference point, body FLU, m.
    pub lever_arm_m: [f64; 3],
    /// Sigma per horizontal axis when a fix carries no covariance, m.
    pub sigma_horizontal_m: f64,
    /// Vertical sigma when a fix carries no covariance, m.
    pub sigma_vertical_m: f64,
}

/// The mission: `dovetail.mission`.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionConfig {
    pub name: String,
    /// Ellipsoidal height of flat terrain, m (a DEM given to the pipeline overrides it).
    pub terrain_height_m: f64,
    pub utm_epsg: Option<u32>,
}

/// Everything the metadata records of a tape say: the typed records that parsed, and every
/// record as found (including other tools' records).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TapeMetadata {
    pub scanner: Option<ScannerConfig>,
    pub gnss: Option<GnssConfig>,
    pub mission: Option<MissionConfig>,
    /// Every metadata record by name (a later record of the same name replaces an earlier one).
    pub records: BTreeMap<String, BTreeMap<String, String>>,
}

struct Fields<'a> {
    map: &'a BTreeMap<String, String>,
}

impl Fields<'_> {
    fn text(&self, key: &str) -> Result<&str, String> {
        self.map.get(key).map(|s| s.trim()).ok_or_else(|| format!("key `{key}` is missing"))
    }

    fn number<T: std::str::FromStr>(&self, key: &str) -> Result<T, String> {
        let s = self.text(key)?;
        s.parse().map_err(|_| format!("`{key}` = `{s}` is not a valid number"))
    }

    fn real(&self, key: &str) -> Result<f64, String> {
        let v: f64 = self.number(key)?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(format!("`{key}` = {v} is not finite"))
        }
    }

    fn positive(&self, key: &str) -> Result<f64, String> {
        let v = self.real(key)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(format!("`{key}` = {v} must be positive"))
        }
    }

    fn vector(&self, key: &str) -> Result<[f64; 3], String> {
        let s = self.text(key)?;
        let parts: Vec<&str> = s.split(',').map(str::trim).collect();
        let bad = || format!("`{key}` = `{s}` is not three comma-separated numbers \"x,y,z\"");
        let [x, y, z] = parts.as_slice() else { return Err(bad()) };
        let mut out = [0.0; 3];
        for (o, p) in out.iter_mut().zip([x, y, z]) {
            *o = p.parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(bad)?;
        }
        Ok(out)
    }
}

fn fmt_vector(v: &[f64; 3]) -> String {
    format!("{},{},{}", v[0], v[1], v[2])
}

fn map(pairs: &[(&str, String)]) -> BTreeMap<String, String> {
    pairs.iter().map(|(k, v)| (k.to_string(), v.clone())).collect()
}

impl ScannerConfig {
    /// Parses a `dovetail.scanner` record.
    pub fn parse(m: &BTreeMap<String, String>) -> Result<Self, String> {
        let f = Fields { map: m };
        let pixels: u32 = f.number("pixels")?;
        if pixels == 0 || pixels > u32::from(u16::MAX) {
            return Err(format!(
                "`pixels` is {pixels}; a scanner has 1 to 65535 samples per line (a line's samples are indexed \
                 by 16 bits)"
            ));
        }
        Ok(ScannerConfig {
            pixels,
            ifov_rad: f.positive("ifov_rad")?,
            boresight_roll_rad: f.real("boresight_roll_rad")?,
            boresight_pitch_rad: f.real("boresight_pitch_rad")?,
            boresight_yaw_rad: f.real("boresight_yaw_rad")?,
            lever_arm_m: f.vector("lever_arm_m")?,
            saturation_dn: f.number("saturation_dn")?,
        })
    }

    /// The record's string map.
    pub fn to_map(&self) -> BTreeMap<String, String> {
        map(&[
            ("pixels", self.pixels.to_string()),
            ("ifov_rad", self.ifov_rad.to_string()),
            ("boresight_roll_rad", self.boresight_roll_rad.to_string()),
            ("boresight_pitch_rad", self.boresight_pitch_rad.to_string()),
            ("boresight_yaw_rad", self.boresight_yaw_rad.to_string()),
            ("lever_arm_m", fmt_vector(&self.lever_arm_m)),
            ("saturation_dn", self.saturation_dn.to_string()),
        ])
    }
}

impl GnssConfig {
    /// Parses a `dovetail.gnss` record.
    pub fn parse(m: &BTreeMap<String, String>) -> Result<Self, String> {
        let f = Fields { map: m };
        Ok(GnssConfig {
            lever_arm_m: f.vector("lever_arm_m")?,
            sigma_horizontal_m: f.positive("sigma_horizontal_m")?,
            sigma_vertical_m: f.positive("sigma_vertical_m")?,
        })
    }

    /// The record's string map.
    pub fn to_map(&self) -> BTreeMap<String, String> {
        map(&[
            ("lever_arm_m", fmt_vector(&self.lever_arm_m)),
            ("sigma_horizontal_m", self.sigma_horizontal_m.to_string()),
            ("sigma_vertical_m", self.sigma_vertical_m.to_string()),
        ])
    }
}

impl MissionConfig {
    /// Parses a `dovetail.mission` record.
    pub fn parse(m: &BTreeMap<String, String>) -> Result<Self, String> {
        let f = Fields { map: m };
        let utm_epsg = match m.get("utm_epsg").map(|s| s.trim()) {
            None | Some("") => None,
            Some(_) => Some(f.number("utm_epsg")?),
        };
        Ok(MissionConfig { name: f.text("name")?.to_string(), terrain_height_m: f.real("terrain_height_m")?, utm_epsg })
    }

    /// The record's string map.
    pub fn to_map(&self) -> BTreeMap<String, String> {
        let mut m = map(&[("name", self.name.clone()), ("terrain_height_m", self.terrain_height_m.to_string())]);
        if let Some(epsg) = self.utm_epsg {
            m.insert("utm_epsg".to_string(), epsg.to_string());
        }
        m
    }
}

impl TapeMetadata {
    /// Takes in one metadata record; returns why a `dovetail.*` record is invalid, if it is.
    pub fn add_record(&mut self, name: &str, values: &BTreeMap<String, String>) -> Result<(), String> {
        self.records.insert(name.to_string(), values.clone());
        match name {
            SCANNER_RECORD => self.scanner = Some(ScannerConfig::parse(values)?),
            GNSS_RECORD => self.gnss = Some(GnssConfig::parse(values)?),
            MISSION_RECORD => self.mission = Some(MissionConfig::parse(values)?),
            _ => {}
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scanner() -> ScannerConfig {
        ScannerConfig {
            pixels: 256,
            ifov_rad: 0.0035,
            boresight_roll_rad: 0.001,
            boresight_pitch_rad: -0.002,
            boresight_yaw_rad: 0.0,
            lever_arm_m: [0.1, -0.25, -0.4],
            saturation_dn: 60000,
        }
    }

    #[test]
    fn records_round_trip_through_their_string_maps() {
        let s = scanner();
        assert_eq!(ScannerConfig::parse(&s.to_map()).unwrap(), s);
        let g = GnssConfig { lever_arm_m: [0.0, 0.0, 1.2], sigma_horizontal_m: 0.05, sigma_vertical_m: 0.1 };
        assert_eq!(GnssConfig::parse(&g.to_map()).unwrap(), g);
        let m = MissionConfig { name: "patch A".into(), terrain_height_m: 132.5, utm_epsg: Some(32633) };
        assert_eq!(MissionConfig::parse(&m.to_map()).unwrap(), m);
    }

    #[test]
    fn bad_values_are_named() {
        let mut m = scanner().to_map();
        m.insert("lever_arm_m".into(), "1,2".into());
        assert!(ScannerConfig::parse(&m).unwrap_err().contains("lever_arm_m"));
        m.remove("ifov_rad");
        assert!(ScannerConfig::parse(&m).unwrap_err().contains("ifov_rad"));
        let mut t = TapeMetadata::default();
        let bad: BTreeMap<String, String> = [("sigma_vertical_m".to_string(), "nan".to_string())].into();
        assert!(t.add_record(GNSS_RECORD, &bad).is_err());
        assert!(t.gnss.is_none() && t.records.contains_key(GNSS_RECORD));
    }

    #[test]
    fn scanner_pixels_out_of_range_are_refused_naming_the_key() {
        let good = ScannerConfig {
            pixels: 256,
            ifov_rad: 0.003,
            boresight_roll_rad: 0.0,
            boresight_pitch_rad: 0.0,
            boresight_yaw_rad: 0.0,
            lever_arm_m: [0.0; 3],
            saturation_dn: 60000,
        };
        assert_eq!(ScannerConfig::parse(&good.to_map()).unwrap().pixels, 256);
        for bad in ["0", "65536", "4000000000"] {
            let mut m = good.to_map();
            m.insert("pixels".into(), bad.into());
            let e = ScannerConfig::parse(&m).unwrap_err();
            assert!(e.contains("`pixels`") && e.contains(bad), "{bad}: {e}");
        }
        let mut m = good.to_map();
        m.insert("pixels".into(), "65535".into());
        assert_eq!(ScannerConfig::parse(&m).unwrap().pixels, 65535);
    }
}
