//! WGS-84 geodesy: geodetic ↔ ECEF ↔ local east/north/up about a reference point, the one
//! home of frames and Earth figures ([`frames`]: ECEF/ENU/NED rotations, body FLU/FRD, Euler
//! angles ↔ quaternions, radii of curvature, metres per radian, normal gravity), and UTM (the
//! zone and EPSG code of a point, and the projection of a zone: [`utm`]).
//!
//! The planner lays rows out in a local tangent plane about the patch centre and reports them
//! in latitude/longitude; georeferencing and the tape simulator will use the same frames. The
//! conversions themselves are the `map_3d` crate's (a port of pymap3d); this module gives them
//! names that carry frames and units, and checks them against PROJ (see the tests).
//! Must not: project onto a map grid other than UTM, know about survey plans, or take angles in radians at its public boundary without saying so.

// `frames` is public: the integration tests and benches call it by path.
pub mod frames;
pub(crate) mod utm;

use serde::{Deserialize, Serialize};

pub use frames::{
    ecef_from_enu, enu_from_ecef, enu_from_ned, euler_deg_of_quat_enu_from_flu, euler_rad_of_enu_from_flu,
    flu_from_frd, frd_from_flu, heading_deg_of, metres_per_rad, ned_from_enu, normal_gravity_mps2,
    quat_enu_from_flu_of_euler_deg, radii_of_curvature_m, unit_from_heading, Radii,
};
pub use utm::{utm_epsg, utm_zone, Utm, UtmError, UtmZone};

/// WGS-84 semi-major axis, m.
pub const WGS84_A_M: f64 = 6_378_137.0;
/// WGS-84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;

/// A point on or above the WGS-84 ellipsoid: latitude and longitude in degrees, ellipsoidal
/// height in metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Geodetic {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub height_m: f64,
}

/// Earth-centred, Earth-fixed Cartesian coordinates (WGS-84), metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Ecef {
    pub x_m: f64,
    pub y_m: f64,
    pub z_m: f64,
}

/// Local east/north/up coordinates, metres, in the tangent frame of some [`LocalFrame`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Enu {
    pub east_m: f64,
    pub north_m: f64,
    pub up_m: f64,
}

impl Geodetic {
    /// A geodetic point.
    ///
    /// # Units
    /// `lat_deg`, `lon_deg` in degrees; `height_m` ellipsoidal height in metres.
    pub fn new(lat_deg: f64, lon_deg: f64, height_m: f64) -> Self {
        Self { lat_deg, lon_deg, height_m }
    }

    /// The ECEF coordinates of this point.
    pub fn to_ecef(&self) -> Ecef {
        let (x_m, y_m, z_m) = map_3d::geodetic2ecef(
            self.lat_deg.to_radians(),
            self.lon_deg.to_radians(),
            self.height_m,
            map_3d::Ellipsoid::WGS84,
        );
        Ecef { x_m, y_m, z_m }
    }
}

impl Ecef {
    /// The geodetic coordinates of this point (latitude, longitude in degrees).
    pub fn to_geodetic(&self) -> Geodetic {
        let (lat_rad, lon_rad, height_m) =
            map_3d::ecef2geodetic(self.x_m, self.y_m, self.z_m, map_3d::Ellipsoid::WGS84);
        Geodetic { lat_deg: lat_rad.to_degrees(), lon_deg: lon_rad.to_degrees(), height_m }
    }
}

impl Enu {
    /// A local point from its east, north and up offsets in metres.
    pub fn new(east_m: f64, north_m: f64, up_m: f64) -> Self {
        Self { east_m, north_m, up_m }
    }
}

/// A local tangent frame: east/north/up axes at a reference point on the ellipsoid, origin at
/// that point. East/north distances are in the tangent plane, so a point on the ellipsoid
/// 10 km away lies about 8 m below it (`up_m` < 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LocalFrame {
    /// The origin of the frame.
    pub origin: Geodetic,
}

impl LocalFrame {
    /// The local frame about `origin`.
    pub fn new(origin: Geodetic) -> Self {
        Self { origin }
    }

    /// ENU coordinates of an ECEF point.
    pub fn enu_from_ecef(&self, p: &Ecef) -> Enu {
        let (east_m, north_m, up_m) = map_3d::ecef2enu(
            p.x_m,
            p.y_m,
            p.z_m,
            self.origin.lat_deg.to_radians(),
            self.origin.lon_deg.to_radians(),
            self.origin.height_m,
            map_3d::Ellipsoid::WGS84,
        );
        Enu { east_m, north_m, up_m }
    }

    /// ECEF coordinates of a local point.
    pub fn ecef_from_enu(&self, p: &Enu) -> Ecef {
        let (x_m, y_m, z_m) = map_3d::enu2ecef(
            p.east_m,
            p.north_m,
            p.up_m,
            self.origin.lat_deg.to_radians(),
            self.origin.lon_deg.to_radians(),
            self.origin.height_m,
            map_3d::Ellipsoid::WGS84,
        );
        Ecef { x_m, y_m, z_m }
    }

    /// ENU coordinates of a geodetic point.
    pub fn enu_from_geodetic(&self, p: &Geodetic) -> Enu {
        self.enu_from_ecef(&p.to_ecef())
    }

    /// Geodetic coordinates of a local point.
    pub fn geodetic_from_enu(&self, p: &Enu) -> Geodetic {
        self.ecef_from_enu(p).to_geodetic()
    }

    /// The point of the ellipsoidal surface at height `height_m` that lies at local east/north
    /// (`east_m`, `north_m`) of the tangent plane, i.e. the tangent-plane point moved along
    /// the ellipsoid normal until its height is `height_m`. This is how a surveyor's flat
    /// map of a 10 km patch is laid on the ground: the tangent plane is about 8 m above the
    /// ellipsoid 10 km out, and the normal there leans by 1.6 mrad, so the horizontal position
    /// moves by about a centimetre against the tangent-plane point.
    pub fn on_surface(&self, east_m: f64, north_m: f64, height_m: f64) -> Geodetic {
        let g = self.geodetic_from_enu(&Enu::new(east_m, north_m, 0.0));
        Geodetic { height_m, ..g }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Golden values from PROJ 9 via GDAL 3.6.2 (`gdaltransform`), printed to 1e-8 m:
    //   echo "-106.25 32.8 1190" | gdaltransform -s_srs EPSG:4979 -t_srs EPSG:4978
    //   echo "-106.2 32.85 1200" | gdaltransform -s_srs EPSG:4979 -t_srs EPSG:4978
    //   echo "-106.2 32.85 1200" | gdaltransform -ct "+proj=pipeline +step +proj=unitconvert
    //     +xy_in=deg +xy_out=rad +step +proj=cart +ellps=WGS84 +step +proj=topocentric
    //     +ellps=WGS84 +lat_0=32.8 +lon_0=-106.25 +h_0=1190"
    const REF_ECEF: [f64; 3] = [-1501988.65645928, -5153089.63195412, 3435980.06492085];
    const P_ECEF: [f64; 3] = [-1496654.74965693, -5151519.43779836, 3440646.04920743];
    const P_ENU: [f64; 3] = [4681.43056646393, 5547.2204122003, 5.86305651299335];

    fn reference() -> Geodetic {
        Geodetic::new(32.8, -106.25, 1190.0)
    }

    #[test]
    fn ecef_matches_proj() {
        for (g, want) in [(reference(), REF_ECEF), (Geodetic::new(32.85, -106.2, 1200.0), P_ECEF)] {
            let e = g.to_ecef();
            assert!((e.x_m - want[0]).abs() < 1e-6 && (e.y_m - want[1]).abs() < 1e-6 && (e.z_m - want[2]).abs() < 1e-6);
        }
    }

    #[test]
    fn enu_matches_proj_topocentric() {
        let frame = LocalFrame::new(reference());
        let p = frame.enu_from_geodetic(&Geodetic::new(32.85, -106.2, 1200.0));
        assert!((p.east_m - P_ENU[0]).abs() < 1e-6, "{p:?}");
        assert!((p.north_m - P_ENU[1]).abs() < 1e-6, "{p:?}");
        assert!((p.up_m - P_ENU[2]).abs() < 1e-6, "{p:?}");
    }

    #[test]
    fn round_trips() {
        let frame = LocalFrame::new(reference());
        for &(e, n, u) in &[(0.0, 0.0, 0.0), (5000.0, -5000.0, 152.4), (-7071.0, 7071.0, -8.0), (12.5, 0.25, 3000.0)] {
            let p = Enu::new(e, n, u);
            let back = frame.enu_from_geodetic(&frame.geodetic_from_enu(&p));
            assert!((back.east_m - e).abs() < 1e-6 && (back.north_m - n).abs() < 1e-6 && (back.up_m - u).abs() < 1e-6);
        }
        let g = Geodetic::new(-45.5, 170.25, -20.0);
        let back = g.to_ecef().to_geodetic();
        assert!((back.lat_deg - g.lat_deg).abs() < 1e-11 && (back.lon_deg - g.lon_deg).abs() < 1e-11);
        assert!((back.height_m - g.height_m).abs() < 1e-6);
    }

    #[test]
    fn surface_points_keep_their_plane_position() {
        let frame = LocalFrame::new(reference());
        let g = frame.on_surface(5000.0, 5000.0, 1190.0);
        assert_eq!(g.height_m, 1190.0);
        let back = frame.enu_from_geodetic(&g);
        // The tangent plane is ~3.9 m above the ellipsoid 7.07 km out; the horizontal shift
        // of moving along the normal is tiny.
        assert!((back.east_m - 5000.0).abs() < 1e-2 && (back.north_m - 5000.0).abs() < 1e-2, "{back:?}");
        assert!(back.up_m < -3.0 && back.up_m > -5.0, "{back:?}");
    }
}
