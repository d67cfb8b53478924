//! The GNSS position CSV: time, latitude and longitude (degrees, WGS-84), ellipsoidal height
//! (m), and where the header has them the 1σ east, north, up (m) and the status (-1 no fix,
//! 0 standalone, 1 SBAS, 2 differential) of each fix of the antenna phase centre.
//!
//! Must not: move the fix to the IMU (the smoother applies the lever arm), or drop a no-fix
//! row (the tape keeps it, as a receiver records it).

use super::config::{GnssImport, TimeBase};
use super::table::Table;
use super::ImportError;

/// One GNSS record of the antenna, as the tape will carry it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Fix {
    pub t_ns: i64,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub height_m: f64,
    /// -1 no fix, 0 standalone, 1 SBAS, 2 differential.
    pub status: i8,
    /// 1σ east, north, up, m, and whether they are approximated (NMEA's HDOP) rather than
    /// known; `None`: the tape's configured sigmas apply.
    pub sigma_enu_m: Option<([f64; 3], bool)>,
}

/// Reads the GNSS CSV.
pub(crate) fn read(cfg: &GnssImport, time: TimeBase) -> Result<Vec<Fix>, ImportError> {
    let mut table = Table::open(&cfg.file)?;
    let c = &cfg.columns;
    let t_col = table.column(&c.time)?;
    let position = [table.column(&c.lat)?, table.column(&c.lon)?, table.column(&c.height)?];
    let sigma: Vec<Option<usize>> = c.sigma.iter().map(|name| table.optional(name)).collect();
    let sigma = match sigma[..] {
        [Some(e), Some(n), Some(u)] => Some([e, n, u]),
        [None, None, None] => None,
        _ => {
            // Some sigma columns but not all: name the first one missing.
            let missing = c.sigma.iter().zip(&sigma).find(|(_, s)| s.is_none()).map_or("", |(n, _)| n.as_str());
            return Err(table.missing(missing));
        }
    };
    let status_col = table.optional(&c.status);
    let mut fixes = Vec::new();
    while table.next_row()? {
        let t_ns = table.stamp(t_col, time)?;
        let status = match status_col {
            None => cfg.status,
            Some(col) => match table.text(col).parse::<i8>() {
                Ok(s) if (-1..=2).contains(&s) => s,
                _ => {
                    let text = table.text(col).to_string();
                    return Err(table.error(
                        col,
                        format!("status {text:?}: use -1 (no fix), 0 (standalone), 1 (SBAS) or 2 (differential)"),
                    ));
                }
            },
        };
        if status < 0 {
            fixes.push(Fix { t_ns, lat_deg: 0.0, lon_deg: 0.0, height_m: 0.0, status, sigma_enu_m: None });
            continue;
        }
        let [lat_deg, lon_deg, height_m] = table.vector(&position)?;
        if lat_deg.abs() > 90.0 || lon_deg.abs() > 180.0 {
            let col = if lat_deg.abs() > 90.0 { position[0] } else { position[1] };
            return Err(table.error(col, format!("({lat_deg}, {lon_deg}) is not a latitude and longitude in degrees")));
        }
        let sigma_enu_m = match sigma {
            None => None,
            Some(cols) => {
                let s = table.vector(&cols)?;
                if let Some(k) = s.iter().position(|v| !(*v > 0.0)) {
                    return Err(table.error(cols[k], format!("σ {} m must be positive", s[k])));
                }
                Some((s, false))
            }
        };
        fixes.push(Fix { t_ns, lat_deg, lon_deg, height_m, status, sigma_enu_m });
    }
    Ok(fixes)
}
