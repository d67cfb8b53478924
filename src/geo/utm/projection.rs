//! The UTM projection (WGS 84), forward and inverse, by Krüger's series in the third
//! flattening n to order n⁶ (Karney 2011, "Transverse Mercator with an accuracy of a few
//! nanometers", eqs. 35–36); within a zone (and well beyond) the error is far below a
//! millimetre. Checked against PROJ (`gdaltransform`) in the tests.
//! Must not: choose a zone by itself for a point far outside it without saying so (the
//! caller picks the zone of the patch centre; the outputs contract puts every row in it).

use super::zone::{utm_zone, UtmZone};
use super::UtmError;
use crate::geo::{WGS84_A_M, WGS84_F};

const K0: f64 = 0.9996;
const FALSE_EASTING_M: f64 = 500_000.0;
const FALSE_NORTHING_SOUTH_M: f64 = 10_000_000.0;

/// A UTM zone ready to project: the series coefficients are computed once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Utm {
    pub zone: UtmZone,
    lon0_rad: f64,
    /// k0 · A, the rectifying radius times the scale on the central meridian, m.
    k0a_m: f64,
    alpha: [f64; 6],
    beta: [f64; 6],
    e: f64,
}

impl Utm {
    /// The projection of a zone.
    pub fn new(zone: UtmZone) -> Self {
        let f = WGS84_F;
        let n = f / (2.0 - f);
        let (n2, n3) = (n * n, n * n * n);
        let (n4, n5, n6) = (n3 * n, n3 * n2, n3 * n3);
        let a = WGS84_A_M / (1.0 + n) * (1.0 + n2 / 4.0 + n4 / 64.0 + n6 / 256.0);
        let alpha = [
            n / 2.0 - 2.0 * n2 / 3.0 + 5.0 * n3 / 16.0 + 41.0 * n4 / 180.0 - 127.0 * n5 / 288.0 + 7891.0 * n6 / 37800.0,
            13.0 * n2 / 48.0 - 3.0 * n3 / 5.0 + 557.0 * n4 / 1440.0 + 281.0 * n5 / 630.0 - 1983433.0 * n6 / 1935360.0,
            61.0 * n3 / 240.0 - 103.0 * n4 / 140.0 + 15061.0 * n5 / 26880.0 + 167603.0 * n6 / 181440.0,
            49561.0 * n4 / 161280.0 - 179.0 * n5 / 168.0 + 6601661.0 * n6 / 7257600.0,
            34729.0 * n5 / 80640.0 - 3418889.0 * n6 / 1995840.0,
            212378941.0 * n6 / 319334400.0,
        ];
        let beta = [
            n / 2.0 - 2.0 * n2 / 3.0 + 37.0 * n3 / 96.0 - n4 / 360.0 - 81.0 * n5 / 512.0 + 96199.0 * n6 / 604800.0,
            n2 / 48.0 + n3 / 15.0 - 437.0 * n4 / 1440.0 + 46.0 * n5 / 105.0 - 1118711.0 * n6 / 3870720.0,
            17.0 * n3 / 480.0 - 37.0 * n4 / 840.0 - 209.0 * n5 / 4480.0 + 5569.0 * n6 / 90720.0,
            4397.0 * n4 / 161280.0 - 11.0 * n5 / 504.0 - 830251.0 * n6 / 7257600.0,
            4583.0 * n5 / 161280.0 - 108847.0 * n6 / 3991680.0,
            20648693.0 * n6 / 638668800.0,
        ];
        Utm {
            zone,
            lon0_rad: zone.central_meridian_deg().to_radians(),
            k0a_m: K0 * a,
            alpha,
            beta,
            e: (f * (2.0 - f)).sqrt(),
        }
    }

    /// The projection of an EPSG code 326zz / 327zz.
    pub fn from_epsg(epsg: u32) -> Result<Self, UtmError> {
        let (north, number) = match epsg {
            32601..=32660 => (true, epsg - 32600),
            32701..=32760 => (false, epsg - 32700),
            _ => return Err(UtmError::NotUtm { epsg }),
        };
        Ok(Utm::new(UtmZone { number: number as u8, north }))
    }

    /// The projection of the zone holding a point (the patch centre).
    ///
    /// # Units
    /// Degrees.
    pub fn of_point(lat_deg: f64, lon_deg: f64) -> Result<Self, UtmError> {
        utm_zone(lat_deg, lon_deg).map(Utm::new).ok_or(UtmError::NoZone { lat_deg, lon_deg })
    }

    /// The EPSG code of the grid.
    pub fn epsg(&self) -> u32 {
        self.zone.epsg()
    }

    fn false_northing_m(&self) -> f64 {
        if self.zone.north {
            0.0
        } else {
            FALSE_NORTHING_SOUTH_M
        }
    }

    /// Easting and northing of a point.
    ///
    /// # Units
    /// Degrees in, metres out.
    pub fn forward(&self, lat_deg: f64, lon_deg: f64) -> (f64, f64) {
        let phi = lat_deg.to_radians();
        let lam = ((lon_deg.to_radians() - self.lon0_rad) + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        let s = phi.sin();
        let t = (s.atanh() - self.e * (self.e * s).atanh()).sinh();
        let (sl, cl) = lam.sin_cos();
        let xi_p = t.atan2(cl);
        let eta_p = (sl / t.hypot(1.0)).atanh();
        let (mut xi, mut eta) = (xi_p, eta_p);
        for (j, a) in self.alpha.iter().enumerate() {
            let k = 2.0 * (j + 1) as f64;
            let (s2, c2) = (k * xi_p).sin_cos();
            xi += a * s2 * (k * eta_p).cosh();
            eta += a * c2 * (k * eta_p).sinh();
        }
        (FALSE_EASTING_M + self.k0a_m * eta, self.false_northing_m() + self.k0a_m * xi)
    }

    /// Latitude and longitude of a grid point.
    ///
    /// # Units
    /// Metres in, degrees out.
    pub fn inverse(&self, easting_m: f64, northing_m: f64) -> (f64, f64) {
        let xi = (northing_m - self.false_northing_m()) / self.k0a_m;
        let eta = (easting_m - FALSE_EASTING_M) / self.k0a_m;
        let (mut xi_p, mut eta_p) = (xi, eta);
        for (j, b) in self.beta.iter().enumerate() {
            let k = 2.0 * (j + 1) as f64;
            let (s2, c2) = (k * xi).sin_cos();
            xi_p -= b * s2 * (k * eta).cosh();
            eta_p -= b * c2 * (k * eta).sinh();
        }
        let tau_p = xi_p.sin() / eta_p.sinh().hypot(xi_p.cos());
        let lam = eta_p.sinh().atan2(xi_p.cos());
        // Solve τ'(τ) = tau_p for τ = tan φ by Newton (Karney 2011, eqs. 19–21).
        let e2 = self.e * self.e;
        let mut tau = tau_p;
        for _ in 0..8 {
            let sigma = (self.e * (self.e * tau / tau.hypot(1.0)).atanh()).sinh();
            let tp = tau * sigma.hypot(1.0) - sigma * tau.hypot(1.0);
            let d = (tau_p - tp) / tp.hypot(1.0) * (1.0 + (1.0 - e2) * tau * tau) / ((1.0 - e2) * tau.hypot(1.0));
            tau += d;
            if d.abs() < 1e-15 * tau.abs().max(1.0) {
                break;
            }
        }
        (tau.atan().to_degrees(), (self.lon0_rad + lam).to_degrees())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Golden values from PROJ 9 via GDAL 3.6 (`gdaltransform -s_srs EPSG:4326 -t_srs
    // EPSG:32613`, printed to 1e-8 m), entered as "lon lat":
    const NM: [(f64, f64, f64, f64); 3] = [
        (32.8, -106.25, 382963.60283622, 3629806.92917138),
        (32.85, -106.2, 387708.293746991, 3635296.05204905),
        (33.5, -102.1, 769412.880760173, 3710484.32537634),
    ];

    #[test]
    fn matches_proj_in_zone_13n() {
        let utm = Utm::from_epsg(32613).unwrap();
        for &(lat, lon, e, n) in &NM {
            let (e2, n2) = utm.forward(lat, lon);
            assert!((e2 - e).abs() < 2e-6 && (n2 - n).abs() < 2e-6, "{lat} {lon}: {e2:.6} {n2:.6}");
            let (lat2, lon2) = utm.inverse(e, n);
            assert!((lat2 - lat).abs() < 1e-10 && (lon2 - lon).abs() < 1e-10, "{lat2} {lon2}");
        }
    }

    #[test]
    fn south_and_errors() {
        let utm = Utm::of_point(-33.9, 18.4).unwrap();
        assert_eq!(utm.epsg(), 32734);
        let (e, n) = utm.forward(-33.9, 18.4);
        let (lat, lon) = utm.inverse(e, n);
        assert!((lat + 33.9).abs() < 1e-11 && (lon - 18.4).abs() < 1e-11);
        assert!(n > 6e6 && n < 1e7);
        assert!(matches!(Utm::from_epsg(4326), Err(UtmError::NotUtm { .. })));
    }
}
