//! UTM (WGS 84): the zone of a point and its EPSG code ([`zone`]), and the projection of a
//! zone, forward and inverse, by Krüger's series ([`projection`]). One home for everything
//! UTM; georeferencing, strips, the simulator and the planner use it from here.
//! Must not: pretend a point in the polar caps has a UTM zone (those use UPS), or pick a zone
//! for a point far outside it without saying so.

pub mod projection;
pub mod zone;

pub use projection::Utm;
pub use zone::{utm_epsg, utm_zone, UtmZone};

/// What can go wrong choosing a UTM projection.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UtmError {
    #[error("EPSG:{epsg} is not a WGS 84 / UTM zone (326zz or 327zz)")]
    NotUtm { epsg: u32 },
    #[error("the point ({lat_deg:.6}, {lon_deg:.6}) has no UTM zone (polar caps use UPS)")]
    NoZone { lat_deg: f64, lon_deg: f64 },
}
