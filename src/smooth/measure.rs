//! The measurements the forward filter applies, as one typed set: a GNSS fix (`model`) and a
//! retroreflector sighting (`aid`), each with its stamp, degrees of freedom and measurement
//! (z, H, R at a node's linearization point); one merged stamp list; one tagged innovation
//! record. Adding a measurement is its model's file plus one arm in [`Aiding`].
//!
//! They live in `smooth/`, not `navaid/`, because their Jacobians are written against the
//! smoother's state layout (`smooth::model`); `navaid/` holds the layout-free navaid models.
//! Must not: run the filter, gate, or read a tape.

use crate::time::UtcNs;

use super::aid::{self, RetroFix};
use super::ingest::GnssFix;
use super::model::{Measurement, NodePoint, System};

/// What an innovation (or a stamp) belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    Gnss,
    Retro,
}

/// One measurement, borrowed from its list.
#[derive(Debug, Clone, Copy)]
pub enum Aiding<'a> {
    Gnss(&'a GnssFix),
    Retro(&'a RetroFix),
}

impl Aiding<'_> {
    /// The measurement's stamp (the merged list is checked against it in the tests).
    #[cfg(test)]
    pub fn stamp(&self) -> UtcNs {
        match self {
            Aiding::Gnss(f) => f.t,
            Aiding::Retro(f) => f.t,
        }
    }

    /// Rows of z: a fix is north, east, up; a sighting north and east (docs/smoother.md).
    pub fn dof(&self) -> usize {
        match self {
            Aiding::Gnss(_) => 3,
            Aiding::Retro(_) => 2,
        }
    }

    /// z, H, R at `point`, or `None` where it cannot be formed (a sighting whose ray does not
    /// point down there).
    pub fn measurement(&self, system: &System, point: &NodePoint) -> Option<Measurement> {
        match self {
            Aiding::Gnss(f) => Some(system.measurement(point, f)),
            Aiding::Retro(f) => aid::measurement(point, f, system.layout.n),
        }
    }
}

/// A measurement's place in the merged list: its stamp, kind and index into its own list.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stamped {
    pub t: UtcNs,
    pub kind: Kind,
    pub index: u32,
}

/// The measurements of both lists in stamp order (stable: a GNSS fix before a sighting at the
/// same stamp).
pub fn merged(fixes: &[GnssFix], retro: &[RetroFix]) -> Vec<Stamped> {
    let mut out: Vec<Stamped> =
        fixes.iter().enumerate().map(|(k, f)| Stamped { t: f.t, kind: Kind::Gnss, index: k as u32 }).collect();
    out.extend(retro.iter().enumerate().map(|(k, f)| Stamped { t: f.t, kind: Kind::Retro, index: k as u32 }));
    out.sort_by_key(|s| s.t);
    out
}

/// The lists a merged stamp indexes into.
#[derive(Debug, Clone, Copy)]
pub struct Sources<'a> {
    pub fixes: &'a [GnssFix],
    pub retro: &'a [RetroFix],
}

impl<'a> Sources<'a> {
    /// The measurement a stamp stands for.
    pub fn get(&self, s: &Stamped) -> Aiding<'a> {
        match s.kind {
            Kind::Gnss => Aiding::Gnss(&self.fixes[s.index as usize]),
            Kind::Retro => Aiding::Retro(&self.retro[s.index as usize]),
        }
    }
}

/// One measurement as the filter saw it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Innovation {
    pub kind: Kind,
    /// Index into the measurement's own list (GNSS fixes or sightings).
    pub fix: u32,
    pub time_s: f64,
    /// Innovation z − Hx⁻, north, east, up, m, and its predicted 1σ √S_ii (a sighting has no
    /// up row: 0 there).
    pub innovation_m: [f64; 3],
    pub sigma_m: [f64; 3],
    pub nis: f64,
    /// ln det S of the innovation covariance (the likelihood's other term, `smooth::tune`).
    pub log_det_s: f64,
    pub accepted: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_merged_list_is_in_stamp_order_a_fix_before_a_sighting_at_the_same_stamp() {
        let fix = |t: i64| GnssFix {
            t: UtcNs(t),
            lat_deg: 0.0,
            lon_deg: 0.0,
            height_m: 0.0,
            status: 2,
            cov_enu_m2: None,
            index: 0,
        };
        let sighting = |t: i64| RetroFix {
            t: UtcNs(t),
            id: 1,
            survey_lat_rad: 0.0,
            survey_lon_rad: 0.0,
            survey_height_m: 0.0,
            survey_sigma_horizontal_m: 0.05,
            survey_sigma_vertical_m: 0.05,
            ray_flu: [0.0, 0.0, -1.0],
            scanner_lever_arm_flu_m: [0.0; 3],
            sigma_ground_en_m: [0.1, 0.1],
        };
        let (fixes, retro) = ([fix(10), fix(30)], [sighting(20), sighting(30), sighting(5)]);
        let m = merged(&fixes, &retro);
        let got: Vec<(i64, Kind, u32)> = m.iter().map(|s| (s.t.0, s.kind, s.index)).collect();
        assert_eq!(
            got,
            [(5, Kind::Retro, 2), (10, Kind::Gnss, 0), (20, Kind::Retro, 0), (30, Kind::Gnss, 1), (30, Kind::Retro, 1)]
        );
        let src = Sources { fixes: &fixes, retro: &retro };
        assert_eq!(src.get(&m[0]).dof(), 2);
        assert_eq!(src.get(&m[1]).dof(), 3);
        assert_eq!(src.get(&m[4]).stamp(), UtcNs(30));
    }
}
