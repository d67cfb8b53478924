//! The fast ray path over flat terrain: one small local model per scan line instead of the
//! iterative geodesy per sample.
//!
//! For a line, the foot point F is the terrain point on the ellipsoid normal through the
//! scanner origin (geodetic latitude and longitude of the origin, the terrain height). In the
//! east/north/up frame at F the origin is (0, 0, H) with H its height above the terrain, and
//! the terrain (the ellipsoid raised by h) is the quadratic surface
//! z = −x²/(2(N + h)) − y²/(2(M + h)) with N, M the prime-vertical and meridian radii at F:
//! east and north are the principal directions there, and the next terms are of order
//! d³·e²/M², below 1e-8 m within 2 km of F. A ray from the origin meets that surface where a
//! quadratic in the range vanishes (closed form, no iteration). The UTM coordinates of a
//! surface point are a smooth function of its local (x, y); the model holds its second-order
//! Taylor polynomial, fitted exactly to six points converted the exact way (ECEF → geodetic
//! → Krüger series) at ±[`FIT_M`]; the neglected third-order terms are of order d³/R², below
//! 1e-5 m within [`REACH_M`]. A ray whose hit falls farther than [`REACH_M`] from F, or that
//! the model misses, is left to the exact path by the caller. Neighbouring lines a few metres
//! away can share one model: their origins are then general points of its frame
//! ([`FlatPatch::intersect_from`]).
//! Must not: be used for a DEM, or answer beyond [`REACH_M`].

use nalgebra::{Matrix3, Vector3};

use crate::geo::frames::{ecef_from_enu, radii_of_curvature_m};
use crate::geo::Utm;
use crate::geo::{Ecef, Geodetic};

/// Half-spacing of the six points the UTM polynomial is fitted to, m.
pub const FIT_M: f64 = 150.0;
/// Hits farther than this from the foot point go to the exact path, m.
pub const REACH_M: f64 = 2000.0;

/// A scan line's local model of flat terrain and the UTM projection.
#[derive(Debug, Clone)]
pub struct FlatPatch {
    /// R_enu_from_ecef at the foot point (ENU at F; the same axes as at the origin above it).
    pub enu_from_ecef: Matrix3<f64>,
    /// Height of the scanner origin above the terrain, m.
    // Read by the tests' ray intersection (`intersect`) and Debug.
    #[cfg_attr(not(test), allow(dead_code))]
    pub origin_height_m: f64,
    /// The foot point F in ECEF, m.
    foot_ecef_m: Vector3<f64>,
    /// 1/(2(N + h)) and 1/(2(M + h)), 1/m: the surface's drop per x² and y².
    drop_per_east2: f64,
    drop_per_north2: f64,
    /// UTM easting and northing as c0 + c1 x + c2 y + c3 x² + c4 x y + c5 y² (x east, y north, m).
    easting: [f64; 6],
    northing: [f64; 6],
}

/// Where a ray met the modelled surface: local east/north of the hit from F, and the range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PatchHit {
    pub east_m: f64,
    pub north_m: f64,
    pub range_m: f64,
}

impl FlatPatch {
    /// The model for a scanner origin at geodetic `origin` over flat terrain at `terrain_height_m`.
    pub fn new(utm: &Utm, origin: &Geodetic, terrain_height_m: f64) -> Self {
        let (lat_deg, lon_deg) = (origin.lat_deg, origin.lon_deg);
        let radii = radii_of_curvature_m(lat_deg.to_radians());
        let (prime_vertical_m, meridian_m) = (radii.prime_vertical_m, radii.meridian_m);
        let ecef_from_local = ecef_from_enu(lat_deg.to_radians(), lon_deg.to_radians());
        let foot = Geodetic::new(lat_deg, lon_deg, terrain_height_m).to_ecef();
        let foot = Vector3::new(foot.x_m, foot.y_m, foot.z_m);
        let mut patch = FlatPatch {
            enu_from_ecef: ecef_from_local.transpose(),
            origin_height_m: origin.height_m - terrain_height_m,
            foot_ecef_m: foot,
            drop_per_east2: 0.5 / (prime_vertical_m + terrain_height_m),
            drop_per_north2: 0.5 / (meridian_m + terrain_height_m),
            easting: [0.0; 6],
            northing: [0.0; 6],
        };
        let exact = |x: f64, y: f64| -> (f64, f64) {
            let p = foot + ecef_from_local * Vector3::new(x, y, patch.surface_up_m(x, y));
            let g = Ecef { x_m: p.x, y_m: p.y, z_m: p.z }.to_geodetic();
            utm.forward(g.lat_deg, g.lon_deg)
        };
        let d = FIT_M;
        let [o, xp, xm, yp, ym, xy] =
            [(0.0, 0.0), (d, 0.0), (-d, 0.0), (0.0, d), (0.0, -d), (d, d)].map(|(x, y)| exact(x, y));
        let fit = |f: fn(&(f64, f64)) -> f64| -> [f64; 6] {
            let c0 = f(&o);
            let c1 = (f(&xp) - f(&xm)) / (2.0 * d);
            let c3 = (f(&xp) + f(&xm) - 2.0 * c0) / (2.0 * d * d);
            let c2 = (f(&yp) - f(&ym)) / (2.0 * d);
            let c5 = (f(&yp) + f(&ym) - 2.0 * c0) / (2.0 * d * d);
            let c4 = (f(&xy) - c0 - (c1 + c2) * d - (c3 + c5) * d * d) / (d * d);
            [c0, c1, c2, c3, c4, c5]
        };
        patch.easting = fit(|p| p.0);
        patch.northing = fit(|p| p.1);
        patch
    }

    /// Height of the terrain surface above F's tangent plane at local (x, y), m (negative).
    pub fn surface_up_m(&self, east_m: f64, north_m: f64) -> f64 {
        -(self.drop_per_east2 * east_m * east_m + self.drop_per_north2 * north_m * north_m)
    }

    /// The hit of a ray from the origin along the unit direction `dir_enu` (ENU at F), or `None`
    /// when the modelled surface is missed or the hit lies beyond [`REACH_M`].
    #[cfg(test)]
    pub fn intersect(&self, dir_enu: &Vector3<f64>) -> Option<PatchHit> {
        self.intersect_from(&Vector3::new(0.0, 0.0, self.origin_height_m), dir_enu)
    }

    /// A point given in ECEF in this model's frame (ENU at F), m.
    pub fn local_of(&self, ecef_m: &Vector3<f64>) -> Vector3<f64> {
        self.enu_from_ecef * (ecef_m - self.foot_ecef_m)
    }

    /// The hit of a ray from `origin_local` (ENU at F, m) along the unit `dir_enu`, as
    /// [`Self::intersect`].
    pub fn intersect_from(&self, origin_local: &Vector3<f64>, dir_enu: &Vector3<f64>) -> Option<PatchHit> {
        // a (ox + t dx)² + b (oy + t dy)² + oz + t dz = 0: the root nearest the origin, stably.
        let (o, d) = (origin_local, dir_enu);
        let (ke, kn) = (self.drop_per_east2, self.drop_per_north2);
        let a = ke * d.x * d.x + kn * d.y * d.y;
        let b = d.z + 2.0 * (ke * o.x * d.x + kn * o.y * d.y);
        let c = o.z + ke * o.x * o.x + kn * o.y * o.y;
        let disc = b * b - 4.0 * a * c;
        if b >= -1e-6 || c <= 0.0 || disc < 0.0 {
            return None;
        }
        let range_m = 2.0 * c / (-b + disc.sqrt());
        let (east_m, north_m) = (o.x + range_m * d.x, o.y + range_m * d.y);
        (east_m * east_m + north_m * north_m < REACH_M * REACH_M).then_some(PatchHit { east_m, north_m, range_m })
    }

    /// UTM easting and northing of the surface point at local (x, y), m.
    pub fn utm_of(&self, east_m: f64, north_m: f64) -> (f64, f64) {
        let (x, y) = (east_m, north_m);
        let terms = [1.0, x, y, x * x, x * y, y * y];
        let dot = |c: &[f64; 6]| c.iter().zip(&terms).map(|(c, t)| c * t).sum::<f64>();
        (dot(&self.easting), dot(&self.northing))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::georef::terrain::{intersect, FlatTerrain};

    /// Every ray of a wide fan from a tilted scanner lands where the exact path (Newton on the
    /// geodetic height, Krüger series per point) puts it, to 0.1 mm, at three latitudes and
    /// both ends of a UTM zone.
    #[test]
    fn the_local_model_matches_the_exact_path_across_a_wide_fan() {
        let terrain = FlatTerrain { height_m: 1175.0 };
        let mut worst: f64 = 0.0;
        for (lat, lon, epsg) in [(32.8, -106.25, 32613), (61.0, -102.1, 32613), (-12.0, -101.9, 32713)] {
            let utm = Utm::from_epsg(epsg).unwrap();
            let origin = Geodetic::new(lat, lon, 1175.0 + 152.4);
            let o = origin.to_ecef();
            let o = Vector3::new(o.x_m, o.y_m, o.z_m);
            let patch = FlatPatch::new(&utm, &origin, terrain.height_m);
            let ecef_from_local = patch.enu_from_ecef.transpose();
            for k in 0..=40 {
                // Across ±75° from nadir in a plane turned by 37°, tilted 8° along.
                let across = (-75.0 + 3.75 * k as f64).to_radians();
                let (sa, ca) = across.sin_cos();
                let (sh, ch) = 37f64.to_radians().sin_cos();
                let along = 8f64.to_radians().tan();
                let dir = Vector3::new(sa * ch + along * sh * ca, -sa * sh + along * ch * ca, -ca).normalize();
                let exact = intersect(&terrain, &o, &(ecef_from_local * dir)).unwrap();
                let (e, n) = utm.forward(exact.point.lat_deg, exact.point.lon_deg);
                let Some(hit) = patch.intersect(&dir) else {
                    assert!(exact.range_m > REACH_M * 0.9, "{lat}: model missed a ray at {:.0} m", exact.range_m);
                    continue;
                };
                let (fe, fn_) = patch.utm_of(hit.east_m, hit.north_m);
                worst = worst.max((fe - e).hypot(fn_ - n)).max((hit.range_m - exact.range_m).abs());
            }
        }
        assert!(worst < 1e-4, "worst difference {worst:.2e} m");
    }

    /// A model shared by a neighbouring line: an origin 14 m east, 9 m south and 3 m higher
    /// than the model's own still lands every ray of a wide fan within 0.1 mm of the exact path.
    #[test]
    fn a_shared_model_serves_a_neighbouring_origin() {
        let terrain = FlatTerrain { height_m: 1175.0 };
        let utm = Utm::from_epsg(32613).unwrap();
        let own = Geodetic::new(32.8, -106.25, 1175.0 + 152.4);
        let patch = FlatPatch::new(&utm, &own, terrain.height_m);
        let ecef_from_local = patch.enu_from_ecef.transpose();
        let o = own.to_ecef();
        let o = Vector3::new(o.x_m, o.y_m, o.z_m) + ecef_from_local * Vector3::new(14.0, -9.0, 3.0);
        let local = patch.local_of(&o);
        assert!((local - Vector3::new(14.0, -9.0, 155.4)).norm() < 1e-6, "{local}");
        let mut worst: f64 = 0.0;
        for k in 0..=30 {
            let across = (-60.0 + 4.0 * k as f64).to_radians();
            let dir = Vector3::new(across.sin(), 0.05, -across.cos()).normalize();
            let exact = intersect(&terrain, &o, &(ecef_from_local * dir)).unwrap();
            let (e, n) = utm.forward(exact.point.lat_deg, exact.point.lon_deg);
            let hit = patch.intersect_from(&local, &dir).unwrap();
            let (fe, fn_) = patch.utm_of(hit.east_m, hit.north_m);
            worst = worst.max((fe - e).hypot(fn_ - n)).max((hit.range_m - exact.range_m).abs());
        }
        assert!(worst < 1e-4, "worst difference {worst:.2e} m");
    }

    #[test]
    fn rays_at_or_above_the_horizon_and_origins_below_the_terrain_miss() {
        let utm = Utm::from_epsg(32613).unwrap();
        let patch = FlatPatch::new(&utm, &Geodetic::new(32.8, -106.25, 1300.0), 1175.0);
        assert!(patch.intersect(&Vector3::new(1.0, 0.0, 0.0)).is_none());
        assert!(patch.intersect(&Vector3::new(0.0, 0.6, 0.8)).is_none());
        assert!(patch.intersect(&Vector3::new(0.0, 0.0, -1.0)).is_some());
        let under = FlatPatch::new(&utm, &Geodetic::new(32.8, -106.25, 1100.0), 1175.0);
        assert!(under.intersect(&Vector3::new(0.0, 0.0, -1.0)).is_none());
    }
}
