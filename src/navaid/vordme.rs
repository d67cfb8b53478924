//! VOR/DME fixes: a DME slant range and a VOR bearing from a station of known position give
//! a horizontal fix whose covariance depends on where the aircraft is.
//!
//! With horizontal distance d, slant range ρ = √(d² + Δh²), bearing β from north (unit radial
//! u = (sin β, cos β) in (E, N)), the radial error is the DME error projected to the
//! horizontal, σ_d = σ_ρ ρ/d, and the cross-radial error is d σ_β; so
//! `P_EN = σ_d² u uᵀ + (d σ_β)² u⊥ u⊥ᵀ`, returned in (north, east) order. Over the station
//! (d < the cone-of-confusion radius) the fix is unusable and [`VorDme::fix_cov_ne_m2`]
//! returns `None`. Must not: decide fix timing.

use nalgebra::Matrix2;

use super::{check, FixCovNeM2, NavaidError};

/// One nautical mile, m.
pub const NMI_M: f64 = 1852.0;

/// A VOR/DME station and its error figures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VorDme {
    /// Station position north and east of the local origin, m.
    pub station_north_m: f64,
    pub station_east_m: f64,
    /// Station height above the aircraft's reference, m.
    pub station_height_m: f64,
    /// DME slant-range 1σ (the briefing's setting: 0.1 nmi).
    pub dme_sigma_m: f64,
    /// VOR bearing 1σ (1°).
    pub bearing_sigma_rad: f64,
    /// Horizontal distances below this are inside the cone of confusion, m.
    pub min_distance_m: f64,
}

impl VorDme {
    pub fn validate(&self) -> Result<(), NavaidError> {
        check("station_north_m", self.station_north_m, -1e8, 1e8, "finite")?;
        check("station_east_m", self.station_east_m, -1e8, 1e8, "finite")?;
        check("dme_sigma_m", self.dme_sigma_m, 0.0, 1e6, "finite, ≥ 0")?;
        check("bearing_sigma_rad", self.bearing_sigma_rad, 0.0, 1.0, "in [0, 1] rad")?;
        check("min_distance_m", self.min_distance_m, 0.0, 1e6, "finite, ≥ 0")?;
        Ok(())
    }

    /// Fix covariance (north, east), m², for an aircraft at (north, east, height) m.
    pub fn fix_cov_ne_m2(&self, north_m: f64, east_m: f64, height_m: f64) -> Option<FixCovNeM2> {
        let (dn, de) = (north_m - self.station_north_m, east_m - self.station_east_m);
        let d = dn.hypot(de);
        if !(d >= self.min_distance_m.max(1.0)) {
            return None;
        }
        let dh = height_m - self.station_height_m;
        let rho = d.hypot(dh);
        let sigma_radial = self.dme_sigma_m * rho / d;
        let sigma_cross = d * self.bearing_sigma_rad;
        let radial_ne = [dn / d, de / d];
        let cross_ne = [-radial_ne[1], radial_ne[0]];
        let outer = |v: [f64; 2]| Matrix2::new(v[0] * v[0], v[0] * v[1], v[1] * v[0], v[1] * v[1]);
        Some(outer(radial_ne) * sigma_radial.powi(2) + outer(cross_ne) * sigma_cross.powi(2))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn due_north_of_the_station_radial_is_north() {
        let s = VorDme {
            station_north_m: 0.0,
            station_east_m: 0.0,
            station_height_m: 0.0,
            dme_sigma_m: 0.1 * NMI_M,
            bearing_sigma_rad: 1f64.to_radians(),
            min_distance_m: 500.0,
        };
        let p = s.fix_cov_ne_m2(20_000.0, 0.0, 0.0).unwrap();
        assert!((p[(0, 0)].sqrt() - 185.2).abs() < 1e-9);
        assert!((p[(1, 1)].sqrt() - 20_000.0 * 1f64.to_radians()).abs() < 1e-9);
        assert!(p[(0, 1)].abs() < 1e-9);
        assert!(s.fix_cov_ne_m2(100.0, 0.0, 0.0).is_none());
    }
}
