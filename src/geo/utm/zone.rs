//! The UTM zone of a point and its EPSG code (WGS 84 / UTM zone NNN/S: EPSG 326NN / 327NN),
//! with the Norway and Svalbard exceptions, so that georeferenced outputs can name their grid.
//! Must not: project coordinates (that is [`super::projection`]), or pretend that a point in
//! the polar caps (south of 80°S, north of 84°N) has a UTM zone: those use UPS.

use serde::{Deserialize, Serialize};

/// A UTM zone: its number (1–60) and hemisphere.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct UtmZone {
    pub number: u8,
    pub north: bool,
}

impl UtmZone {
    /// The EPSG code of WGS 84 / UTM in this zone: 32600 + zone north, 32700 + zone south.
    pub fn epsg(&self) -> u32 {
        let base = if self.north { 32600 } else { 32700 };
        base + u32::from(self.number)
    }

    /// The zone's central meridian, degrees east.
    pub fn central_meridian_deg(&self) -> f64 {
        f64::from(self.number) * 6.0 - 183.0
    }
}

impl std::fmt::Display for UtmZone {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}{}", self.number, if self.north { 'N' } else { 'S' })
    }
}

/// The UTM zone of a point, or `None` outside UTM's latitude band (80°S to 84°N) or for
/// non-finite input.
///
/// # Units
/// `lat_deg`, `lon_deg` in degrees; longitude may be any value and is wrapped to [−180, 180).
pub fn utm_zone(lat_deg: f64, lon_deg: f64) -> Option<UtmZone> {
    if !lat_deg.is_finite() || !lon_deg.is_finite() || !(-80.0..=84.0).contains(&lat_deg) {
        return None;
    }
    let lon = (lon_deg + 180.0).rem_euclid(360.0) - 180.0;
    let mut number = ((lon + 180.0) / 6.0).floor() as i32 + 1;
    if number > 60 {
        number = 60;
    }
    // South-west Norway: zone 32V is widened to 3°E–12°E.
    if (56.0..64.0).contains(&lat_deg) && (3.0..12.0).contains(&lon) {
        number = 32;
    }
    // Svalbard: zones 31X, 33X, 35X, 37X only.
    if (72.0..=84.0).contains(&lat_deg) && (0.0..42.0).contains(&lon) {
        number = match lon {
            l if l < 9.0 => 31,
            l if l < 21.0 => 33,
            l if l < 33.0 => 35,
            _ => 37,
        };
    }
    Some(UtmZone { number: number as u8, north: lat_deg >= 0.0 })
}

/// The EPSG code of the WGS 84 / UTM zone of a point (see [`utm_zone`]).
///
/// # Units
/// Degrees.
pub fn utm_epsg(lat_deg: f64, lon_deg: f64) -> Option<u32> {
    utm_zone(lat_deg, lon_deg).map(|z| z.epsg())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ordinary_zones() {
        // White Sands, New Mexico: PROJ puts (32.8N, 106.25W) in EPSG:32613 at
        // E 382963.6 m (gdaltransform -s_srs EPSG:4326 -t_srs EPSG:32613), west of the
        // zone's central meridian 105W as expected.
        let z = utm_zone(32.8, -106.25).unwrap();
        assert_eq!(z, UtmZone { number: 13, north: true });
        assert_eq!(z.epsg(), 32613);
        assert_eq!(z.central_meridian_deg(), -105.0);
        assert_eq!(z.to_string(), "13N");
        assert_eq!(utm_epsg(-33.9, 18.4), Some(32734)); // Cape Town, 34S
        assert_eq!(utm_epsg(0.0, -180.0), Some(32601));
        assert_eq!(utm_epsg(0.0, 179.999), Some(32660));
        assert_eq!(utm_epsg(0.0, 180.0), Some(32601)); // wraps
        assert_eq!(utm_epsg(51.5, -0.1), Some(32630));
        assert_eq!(utm_epsg(51.5, 0.1), Some(32631));
    }

    #[test]
    fn exceptions_and_caps() {
        assert_eq!(utm_zone(60.4, 5.3).map(|z| z.number), Some(32)); // Bergen
        assert_eq!(utm_zone(78.2, 15.6).map(|z| z.number), Some(33)); // Longyearbyen
        assert_eq!(utm_zone(78.0, 8.9).map(|z| z.number), Some(31));
        assert_eq!(utm_zone(78.0, 30.0).map(|z| z.number), Some(35));
        assert_eq!(utm_zone(78.0, 40.0).map(|z| z.number), Some(37));
        assert_eq!(utm_zone(85.0, 0.0), None);
        assert_eq!(utm_zone(-80.5, 0.0), None);
        assert_eq!(utm_zone(f64::NAN, 0.0), None);
    }
}
