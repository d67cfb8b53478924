//! NMEA 0183 GGA sentences (a receiver's `.nmea` log, one sentence a line; anything before the
//! `$` — a logger's own time stamp — is ignored, other sentences and lines are skipped unread
//! and counted) as
//! GNSS fixes of the antenna:
//!
//! - time: the GGA's UTC time of day on the configured date, a day later each time the time
//!   of day falls back by more than 12 h (a flight past midnight);
//! - position: latitude and longitude from degrees and minutes, ellipsoidal height = altitude
//!   above the geoid (field 9) + geoid separation (field 11);
//! - status from the fix quality: 0 invalid, 6 estimated, 7 manual, 8 simulated → no fix (−1);
//!   1 GPS, 3 PPS → standalone (0); 9 → SBAS (1); 2 DGPS, 4 RTK fixed, 5 RTK float →
//!   differential (2);
//! - σ, with `gnss.uere_m`: per horizontal axis HDOP · UERE / √2, vertical HDOP · UERE ·
//!   `vertical_over_horizontal` (covariance type 1, approximated); without it the tape's
//!   configured sigmas apply.
//!
//! A GGA's checksum (`*hh`, XOR of the bytes between `$` and `*`) must match; one without
//! one is refused unless `gnss.require_checksum = false`.
//! Must not: guess a date, or read any sentence but GGA as a position.

use super::config::GnssImport;
use super::gnss_csv::Fix;
use super::table::{data, parse_seconds_ns};
use super::ImportError;

const DAY_NS: i64 = 86_400 * 1_000_000_000;

/// What an NMEA log held.
#[derive(Debug, Clone, Default)]
pub(crate) struct NmeaRecord {
    pub fixes: Vec<Fix>,
    /// Lines that are not GGA sentences (other sentences, blank lines, noise).
    pub skipped_lines: usize,
}

/// The XOR checksum of a sentence's body (between `$` and `*`).
pub fn checksum(body: &str) -> u8 {
    body.bytes().fold(0, |a, b| a ^ b)
}

/// One GGA sentence's fields after the checksum is checked: time of day ns, and the fix.
struct Gga {
    time_of_day_ns: i64,
    lat_deg: f64,
    lon_deg: f64,
    height_m: f64,
    status: i8,
    hdop: Option<f64>,
}

/// `ddmm.mmmm` (or `dddmm.mmmm`) with its hemisphere → signed degrees.
fn degrees(value: &str, hemisphere: &str, positive: &str, negative: &str) -> Option<f64> {
    let v: f64 = value.parse().ok().filter(|v: &f64| v.is_finite() && *v >= 0.0)?;
    let whole = (v / 100.0).floor();
    let minutes = v - whole * 100.0;
    if minutes >= 60.0 {
        return None;
    }
    let deg = whole + minutes / 60.0;
    match hemisphere {
        h if h == positive => Some(deg),
        h if h == negative => Some(-deg),
        _ => None,
    }
}

fn status_of_quality(quality: u8) -> Option<i8> {
    match quality {
        0 | 6 | 7 | 8 => Some(-1),
        1 | 3 => Some(0),
        9 => Some(1),
        2 | 4 | 5 => Some(2),
        _ => None,
    }
}

/// Parses the fields of a GGA sentence; the error names the field.
fn parse_gga(fields: &[&str]) -> Result<Gga, String> {
    if fields.len() < 12 {
        return Err(format!(
            "a GGA sentence has at least 12 fields (up to the geoid separation), this one {}",
            fields.len()
        ));
    }
    let time = fields[1];
    let tod = (time.len() >= 6 && time.is_char_boundary(2) && time.is_char_boundary(4))
        .then(|| {
            let (h, m) = (time[..2].parse::<i64>().ok()?, time[2..4].parse::<i64>().ok()?);
            let s_ns = parse_seconds_ns(&time[4..]).filter(|s| (0..61_000_000_000).contains(s))?;
            (h < 24 && m < 60).then_some((h * 3600 + m * 60) * 1_000_000_000 + s_ns)
        })
        .flatten()
        .ok_or_else(|| format!("field 1 (UTC time) {time:?} is not hhmmss.ss"))?;
    let quality: u8 =
        fields[6].parse().map_err(|_| format!("field 6 (fix quality) {:?} is not a number", fields[6]))?;
    let status = status_of_quality(quality).ok_or_else(|| format!("field 6 (fix quality) {quality} is not 0..9"))?;
    if status < 0 {
        return Ok(Gga { time_of_day_ns: tod, lat_deg: 0.0, lon_deg: 0.0, height_m: 0.0, status, hdop: None });
    }
    let lat_deg = degrees(fields[2], fields[3], "N", "S")
        .filter(|v| *v <= 90.0)
        .ok_or_else(|| format!("fields 2-3 (latitude) {:?},{:?} are not ddmm.mmmm,N|S", fields[2], fields[3]))?;
    let lon_deg = degrees(fields[4], fields[5], "E", "W")
        .filter(|v| v.abs() <= 180.0)
        .ok_or_else(|| format!("fields 4-5 (longitude) {:?},{:?} are not dddmm.mmmm,E|W", fields[4], fields[5]))?;
    let number = |k: usize, what: &str| {
        fields[k]
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("field {k} ({what}) {:?} is not a number", fields[k]))
    };
    let altitude_m = number(9, "altitude above the geoid")?;
    let separation_m = number(11, "geoid separation")?;
    let hdop = if fields[8].is_empty() { None } else { Some(number(8, "HDOP")?) };
    Ok(Gga { time_of_day_ns: tod, lat_deg, lon_deg, height_m: altitude_m + separation_m, status, hdop })
}

/// Splits `line` at its `$…*hh` sentence and checks the checksum; `Ok(None)` for a line
/// without a sentence.
fn sentence(line: &str, require_checksum: bool) -> Result<Option<&str>, String> {
    let Some(start) = line.find('$') else { return Ok(None) };
    let text = line[start + 1..].trim_end();
    match text.rsplit_once('*') {
        Some((body, hex)) => {
            let given = u8::from_str_radix(hex.trim(), 16)
                .ok()
                .filter(|_| hex.trim().len() == 2)
                .ok_or_else(|| format!("checksum {hex:?} is not two hex digits"))?;
            let computed = checksum(body);
            if given != computed {
                return Err(format!(
                    "checksum *{given:02X} does not match the sentence (*{computed:02X}): the line is corrupt; \
                     remove it or repair the log"
                ));
            }
            Ok(Some(body))
        }
        None if require_checksum => {
            Err("the sentence has no checksum (*hh); set `gnss.require_checksum = false` to accept such sentences"
                .into())
        }
        None => Ok(Some(text)),
    }
}

/// Reads the NMEA log's GGA sentences into fixes.
pub(crate) fn read(cfg: &GnssImport) -> Result<NmeaRecord, ImportError> {
    let path = &cfg.file;
    let text = std::fs::read(path).map_err(|e| ImportError::Read { path: path.clone(), detail: e.to_string() })?;
    let text = String::from_utf8_lossy(&text);
    let mut day_ns = cfg.date_ns.unwrap_or(0);
    let mut out = NmeaRecord::default();
    let mut last: Option<(i64, i64, u64)> = None; // (time of day, stamp, line)
    for (k, line) in text.lines().enumerate() {
        let line_no = k as u64 + 1;
        let talker_and_type = line.split_once('$').and_then(|(_, s)| s.split([',', '*']).next()).unwrap_or("");
        if !(talker_and_type.len() == 5 && talker_and_type.ends_with("GGA")) {
            out.skipped_lines += 1;
            continue;
        }
        let body = sentence(line, cfg.require_checksum).map_err(|d| data(path, line_no, "checksum", d))?;
        let fields: Vec<&str> = body.unwrap_or_default().split(',').collect();
        let gga = parse_gga(&fields).map_err(|d| data(path, line_no, "GGA", d))?;
        if let Some((prev_tod, _, _)) = last {
            if gga.time_of_day_ns + DAY_NS / 2 < prev_tod {
                day_ns += DAY_NS;
            }
        }
        let t_ns = day_ns + gga.time_of_day_ns;
        if let Some((_, prev_ns, prev_line)) = last {
            if t_ns <= prev_ns {
                return Err(data(
                    path,
                    line_no,
                    "GGA",
                    format!(
                        "field 1 (UTC time) {:?} is not after the time of line {prev_line}; GGA times must increase: \
                         sort the log and remove repeated sentences",
                        fields[1]
                    ),
                ));
            }
        }
        last = Some((gga.time_of_day_ns, t_ns, line_no));
        let sigma_enu_m = match (cfg.uere_m, gga.hdop) {
            (Some(uere_m), Some(hdop)) if gga.status >= 0 && hdop > 0.0 => {
                let horizontal_m = hdop * uere_m / std::f64::consts::SQRT_2;
                Some(([horizontal_m, horizontal_m, hdop * uere_m * cfg.vertical_over_horizontal], true))
            }
            _ => None,
        };
        out.fixes.push(Fix {
            t_ns,
            lat_deg: gga.lat_deg,
            lon_deg: gga.lon_deg,
            height_m: gga.height_m,
            status: gga.status,
            sigma_enu_m,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_textbook_sentence_parses() {
        let line = "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47";
        let body = sentence(line, true).unwrap().unwrap();
        let g = parse_gga(&body.split(',').collect::<Vec<_>>()).unwrap();
        assert_eq!(g.time_of_day_ns, (12 * 3600 + 35 * 60 + 19) * 1_000_000_000);
        assert!((g.lat_deg - (48.0 + 7.038 / 60.0)).abs() < 1e-12);
        assert!((g.lon_deg - (11.0 + 31.0 / 60.0)).abs() < 1e-12);
        assert!((g.height_m - 592.3).abs() < 1e-9);
        assert_eq!((g.status, g.hdop), (0, Some(0.9)));
    }

    #[test]
    fn a_wrong_or_missing_checksum_is_refused() {
        let e = sentence("$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*48", true).unwrap_err();
        assert!(e.contains("*48") && e.contains("*47"), "{e}");
        assert!(sentence("$GPGGA,123519", true).unwrap_err().contains("require_checksum"));
        assert_eq!(sentence("$GPGGA,123519", false).unwrap(), Some("GPGGA,123519"));
        assert_eq!(sentence("no sentence here", true).unwrap(), None);
    }

    #[test]
    fn southern_and_western_hemispheres_are_negative() {
        assert_eq!(degrees("3330.000", "S", "N", "S"), Some(-33.5));
        assert_eq!(degrees("07015.000", "W", "E", "W"), Some(-70.25));
        assert_eq!(degrees("4861.000", "N", "N", "S"), None);
        assert_eq!(degrees("4800.000", "X", "N", "S"), None);
    }
}
