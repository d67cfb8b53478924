//! The terrain a ray meets: flat at one ellipsoidal height (the tape's `terrain_height_m`) or
//! a DEM GeoTIFF of ellipsoidal heights, and the ray–terrain intersection in ECEF.
//!
//! Flat terrain is the ellipsoid raised by h (not a tangent plane: 500 m off nadir the plane
//! would be 2 cm too high); the intersection is Newton's method on f(t) = h(o + t·d) − h_t with
//! f' = up·d, converging in two or three steps. A DEM is ray-marched from the top of its height
//! range down, with steps of half a DEM cell, until f changes sign; the crossing is refined by
//! regula falsi (Illinois) to 0.1 mm along the ray, at most [`MAX_REFINE`] steps. Must not:
//! return a point that did not converge, or fill DEM voids.

use std::path::Path;

use nalgebra::Vector3;

use super::GeorefError;
use crate::geo::Utm;
use crate::geo::{Ecef, Geodetic};

/// Maximum refinement steps of an intersection (the convergence bound).
pub const MAX_REFINE: usize = 60;
/// The intersection is converged when the step along the ray is below this, m.
pub const TOLERANCE_M: f64 = 1e-4;
/// A flat-terrain intersection is converged when its height is this close to the surface, m.
pub const HEIGHT_TOLERANCE_M: f64 = 1e-6;

/// A terrain surface of ellipsoidal heights.
pub trait Terrain: Sync {
    /// Ellipsoidal height at a point, m; `None` outside the model or in a void.
    fn height_m(&self, lat_deg: f64, lon_deg: f64) -> Option<f64>;
    /// The lowest and highest heights of the model, m.
    fn bounds_m(&self) -> (f64, f64);
    /// The horizontal scale of the model's detail, m (marching step is half of it); `None` for
    /// flat terrain.
    fn cell_m(&self) -> Option<f64>;
    /// The height of a terrain that is flat (the ellipsoid raised by it), m; `None` otherwise.
    /// Flat terrain takes the fast per-line path of [`super::flat`].
    fn flat_height_m(&self) -> Option<f64> {
        None
    }
}

/// Flat terrain at one ellipsoidal height.
#[derive(Debug, Clone, Copy)]
pub struct FlatTerrain {
    pub height_m: f64,
}

impl Terrain for FlatTerrain {
    fn height_m(&self, _lat: f64, _lon: f64) -> Option<f64> {
        Some(self.height_m)
    }
    fn bounds_m(&self) -> (f64, f64) {
        (self.height_m, self.height_m)
    }
    fn cell_m(&self) -> Option<f64> {
        None
    }
    fn flat_height_m(&self) -> Option<f64> {
        Some(self.height_m)
    }
}

/// The terrain to georeference a tape on: the DEM GeoTIFF when one is given, else flat at the
/// height of the tape's `dovetail.mission` record.
pub fn tape_terrain(tape: &crate::tape::Tape, dem: Option<&Path>) -> Result<Box<dyn Terrain>, GeorefError> {
    if let Some(dem) = dem {
        return Ok(Box::new(DemTerrain::read(dem)?));
    }
    let mission = tape.mission_config().map_err(|e| GeorefError::Invalid {
        what: "terrain",
        detail: format!("{e}; give a DEM GeoTIFF (`--dem`, or `inputs.dem` in a pipeline)"),
    })?;
    Ok(Box::new(FlatTerrain { height_m: mission.terrain_height_m }))
}

/// Where a ray met the terrain.
#[derive(Debug, Clone, Copy)]
pub struct Hit {
    pub point: Geodetic,
    /// Distance from the ray origin, m.
    pub range_m: f64,
}

/// The local up unit vector (ellipsoid normal) at a geodetic point, in ECEF.
pub fn up_in_ecef(lat_deg: f64, lon_deg: f64) -> Vector3<f64> {
    let (sp, cp) = lat_deg.to_radians().sin_cos();
    let (sl, cl) = lon_deg.to_radians().sin_cos();
    Vector3::new(cp * cl, cp * sl, sp)
}

fn geodetic(p: &Vector3<f64>) -> Geodetic {
    Ecef { x_m: p.x, y_m: p.y, z_m: p.z }.to_geodetic()
}

/// Newton on f(t) = h(o + t·d) − target for a surface of constant height, from `t0`.
/// Newton iteration on the height along the ray towards `target_m`, with the slope taken from
/// `up` (the ellipsoid normal at the ray's origin: within 1e-4 rad of the normal at any ground
/// point a scanner sees, so the iteration still converges in two or three steps). Returns the
/// first iterate whose height is within [`HEIGHT_TOLERANCE_M`] of the target (a point exactly
/// on the ray; no geodetic conversion is spent after convergence).
fn newton_height(
    origin: &Vector3<f64>,
    dir: &Vector3<f64>,
    up: &Vector3<f64>,
    target_m: f64,
    t0: f64,
) -> Option<(f64, Geodetic)> {
    let slope = up.dot(dir);
    if slope > -1e-6 {
        return None;
    }
    let mut t = t0;
    for _ in 0..MAX_REFINE {
        let g = geodetic(&(origin + dir * t));
        if (g.height_m - target_m).abs() < HEIGHT_TOLERANCE_M {
            return (t > 0.0).then_some((t, g));
        }
        t -= (g.height_m - target_m) / slope;
    }
    None
}

/// A ray origin with its geodetic position and ellipsoid normal, computed once for all the
/// rays of a scan line.
#[derive(Debug, Clone, Copy)]
pub struct RayOrigin {
    pub ecef_m: Vector3<f64>,
    pub geodetic: Geodetic,
    pub up_ecef: Vector3<f64>,
}

impl RayOrigin {
    pub fn new(ecef_m: Vector3<f64>) -> Self {
        let geodetic = geodetic(&ecef_m);
        RayOrigin { ecef_m, geodetic, up_ecef: up_in_ecef(geodetic.lat_deg, geodetic.lon_deg) }
    }
}

/// The first point where the ray from `origin` along the unit `dir` (both ECEF) meets the
/// terrain, or `None` (ray above the horizon, outside the DEM, or no convergence).
pub fn intersect(terrain: &dyn Terrain, origin: &Vector3<f64>, dir: &Vector3<f64>) -> Option<Hit> {
    intersect_from(terrain, &RayOrigin::new(*origin), dir)
}

/// [`intersect`] from an origin prepared once per line.
pub fn intersect_from(terrain: &dyn Terrain, o: &RayOrigin, dir: &Vector3<f64>) -> Option<Hit> {
    let (origin, g0, up) = (&o.ecef_m, &o.geodetic, &o.up_ecef);
    let down = -up.dot(dir);
    if down <= 1e-6 {
        return None;
    }
    let (lo_m, hi_m) = terrain.bounds_m();
    let guess = |h: f64| ((g0.height_m - h) / down).max(0.0);
    let Some(cell_m) = terrain.cell_m() else {
        let (t, point) = newton_height(origin, dir, up, lo_m, guess(lo_m))?;
        return Some(Hit { point, range_m: t });
    };
    // Ray marching between the top and the bottom of the DEM's height range.
    let t_top = if g0.height_m > hi_m { newton_height(origin, dir, up, hi_m, guess(hi_m))?.0 } else { 0.0 };
    let t_bottom = newton_height(origin, dir, up, lo_m - 1.0, guess(lo_m - 1.0))?.0;
    let horizontal = (1.0 - down * down).max(0.0).sqrt().max(1e-3);
    let step = (0.5 * cell_m / horizontal).min((t_bottom - t_top).max(TOLERANCE_M));
    let f = |t: f64| -> Option<f64> {
        let g = geodetic(&(origin + dir * t));
        Some(g.height_m - terrain.height_m(g.lat_deg, g.lon_deg)?)
    };
    let (mut ta, mut fa) = (t_top, f(t_top)?);
    if fa < 0.0 {
        return None; // the scanner is under the terrain
    }
    let mut bracket = None;
    let mut t = t_top;
    while t < t_bottom {
        t = (t + step).min(t_bottom);
        let ft = f(t)?;
        if ft <= 0.0 {
            bracket = Some((t, ft));
            break;
        }
        (ta, fa) = (t, ft);
    }
    let (mut tb, mut fb) = bracket?;
    let mut side = 0i8;
    for _ in 0..MAX_REFINE {
        let tc = (ta * fb - tb * fa) / (fb - fa);
        let fc = f(tc)?;
        if (tb - ta).abs() < TOLERANCE_M || fc == 0.0 {
            return Some(Hit { point: geodetic(&(origin + dir * tc)), range_m: tc });
        }
        if fc > 0.0 {
            (ta, fa) = (tc, fc);
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        } else {
            (tb, fb) = (tc, fc);
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        }
    }
    None
}

/// A DEM: one band of ellipsoidal heights on a north-up grid, geographic (EPSG 4326/4979) or
/// UTM (326zz/327zz), bilinear between cell centres (RasterPixelIsArea).
#[derive(Debug, Clone)]
pub struct DemTerrain {
    pub width: usize,
    pub height: usize,
    /// Outer corner (x of the left edge, y of the top edge) and cell size, in the DEM's CRS.
    pub x0: f64,
    pub y0: f64,
    pub dx: f64,
    pub dy: f64,
    pub utm: Option<Utm>,
    pub heights_m: Vec<f32>,
    pub nodata: Option<f64>,
    bounds: (f64, f64),
}

impl DemTerrain {
    /// Reads a single-band GeoTIFF (any integer or float sample type).
    pub fn read(path: &Path) -> Result<Self, GeorefError> {
        let bad = |detail: String| GeorefError::Dem { path: path.to_path_buf(), detail };
        let file = std::fs::File::open(path).map_err(|e| bad(e.to_string()))?;
        let mut dec = tiff::decoder::Decoder::new(std::io::BufReader::new(file)).map_err(|e| bad(e.to_string()))?;
        let (w, h) = dec.dimensions().map_err(|e| bad(e.to_string()))?;
        let tag = tiff::tags::Tag::Unknown;
        let scale =
            dec.get_tag(tag(33550)).and_then(|v| v.into_f64_vec()).map_err(|_| bad("no ModelPixelScale".into()))?;
        let tie = dec.get_tag(tag(33922)).and_then(|v| v.into_f64_vec()).map_err(|_| bad("no ModelTiepoint".into()))?;
        let keys = dec.get_tag_u16_vec(tag(34735)).map_err(|_| bad("no GeoKeyDirectory".into()))?;
        let nodata = dec
            .get_tag(tag(42113))
            .ok()
            .and_then(|v| v.into_string().ok())
            .and_then(|s| s.trim_end_matches('\0').trim().parse::<f64>().ok());
        let key = |id: u16| keys.chunks_exact(4).skip(1).find(|k| k[0] == id).map(|k| k[3]);
        let utm = match (key(3072), key(2048)) {
            (Some(epsg), _) => Some(Utm::from_epsg(u32::from(epsg)).map_err(|e| bad(e.to_string()))?),
            (None, Some(4326 | 4979)) => None,
            other => return Err(bad(format!("CRS {other:?} is neither geographic WGS 84 nor UTM"))),
        };
        if scale.len() < 2 || tie.len() < 6 {
            return Err(bad("short ModelPixelScale or ModelTiepoint".into()));
        }
        use tiff::decoder::DecodingResult as D;
        let data: Vec<f32> = match dec.read_image().map_err(|e| bad(e.to_string()))? {
            D::F32(v) => v,
            D::F64(v) => v.into_iter().map(|x| x as f32).collect(),
            D::I16(v) => v.into_iter().map(f32::from).collect(),
            D::U16(v) => v.into_iter().map(f32::from).collect(),
            D::I32(v) => v.into_iter().map(|x| x as f32).collect(),
            D::U8(v) => v.into_iter().map(f32::from).collect(),
            _ => return Err(bad("unsupported sample type".into())),
        };
        if data.len() != (w as usize) * (h as usize) {
            return Err(bad("more than one band; a DEM has one".into()));
        }
        let valid = |z: &f32| z.is_finite() && nodata.is_none_or(|nd| f64::from(*z) != nd);
        let lo = data.iter().filter(|z| valid(z)).fold(f32::INFINITY, |a, &b| a.min(b));
        let hi = data.iter().filter(|z| valid(z)).fold(f32::NEG_INFINITY, |a, &b| a.max(b));
        if !(lo <= hi) {
            return Err(bad("no valid height".into()));
        }
        Ok(DemTerrain {
            width: w as usize,
            height: h as usize,
            x0: tie[3] - tie[0] * scale[0],
            y0: tie[4] + tie[1] * scale[1],
            dx: scale[0],
            dy: scale[1],
            utm,
            heights_m: data,
            nodata,
            bounds: (f64::from(lo), f64::from(hi)),
        })
    }
}

impl Terrain for DemTerrain {
    fn height_m(&self, lat_deg: f64, lon_deg: f64) -> Option<f64> {
        let (x, y) = match &self.utm {
            Some(u) => u.forward(lat_deg, lon_deg),
            None => (lon_deg, lat_deg),
        };
        let c = (x - self.x0) / self.dx - 0.5;
        let r = (self.y0 - y) / self.dy - 0.5;
        if !(c >= 0.0 && r >= 0.0 && c <= (self.width - 1) as f64 && r <= (self.height - 1) as f64) {
            return None;
        }
        let (c0, r0) = (
            (c.floor() as usize).min(self.width.saturating_sub(2)),
            (r.floor() as usize).min(self.height.saturating_sub(2)),
        );
        let (fc, fr) = (c - c0 as f64, r - r0 as f64);
        let at = |rr: usize, cc: usize| -> Option<f64> {
            let z = f64::from(*self.heights_m.get(rr * self.width + cc)?);
            (z.is_finite() && self.nodata != Some(z)).then_some(z)
        };
        let (c1, r1) = ((c0 + 1).min(self.width - 1), (r0 + 1).min(self.height - 1));
        let top = at(r0, c0)? * (1.0 - fc) + at(r0, c1)? * fc;
        let bottom = at(r1, c0)? * (1.0 - fc) + at(r1, c1)? * fc;
        Some(top * (1.0 - fr) + bottom * fr)
    }
    fn bounds_m(&self) -> (f64, f64) {
        self.bounds
    }
    fn cell_m(&self) -> Option<f64> {
        Some(match &self.utm {
            Some(_) => self.dx.min(self.dy),
            None => self.dx.min(self.dy) * 111_000.0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_hits_the_raised_ellipsoid() {
        let o = Geodetic::new(32.8, -106.25, 1500.0).to_ecef();
        let origin = Vector3::new(o.x_m, o.y_m, o.z_m);
        let up = up_in_ecef(32.8, -106.25);
        let east = Vector3::new(-(-106.25f64).to_radians().sin(), (-106.25f64).to_radians().cos(), 0.0);
        let dir = (east * 3.0 - up).normalize();
        let hit = intersect(&FlatTerrain { height_m: 1190.0 }, &origin, &dir).unwrap();
        assert!((hit.point.height_m - 1190.0).abs() < 1e-6, "{hit:?}");
        // Against the tangent plane (range 310·√10 = 980 m) the curved surface is farther.
        assert!(hit.range_m > 310.0 * 10f64.sqrt(), "{}", hit.range_m);
        assert!(intersect(&FlatTerrain { height_m: 1190.0 }, &origin, &up).is_none());
    }

    struct Ramp;
    impl Terrain for Ramp {
        fn height_m(&self, _lat: f64, lon: f64) -> Option<f64> {
            Some(1190.0 + (lon + 106.25) * 1.0e4)
        }
        fn bounds_m(&self) -> (f64, f64) {
            (1150.0, 1230.0)
        }
        fn cell_m(&self) -> Option<f64> {
            Some(5.0)
        }
    }

    #[test]
    fn marching_converges_on_a_slope() {
        let o = Geodetic::new(32.8, -106.25, 1500.0).to_ecef();
        let origin = Vector3::new(o.x_m, o.y_m, o.z_m);
        let up = up_in_ecef(32.8, -106.25);
        let east = Vector3::new(-(-106.25f64).to_radians().sin(), (-106.25f64).to_radians().cos(), 0.0);
        let dir = (east - up).normalize();
        let hit = intersect(&Ramp, &origin, &dir).unwrap();
        let want = Ramp.height_m(hit.point.lat_deg, hit.point.lon_deg).unwrap();
        assert!((hit.point.height_m - want).abs() < 1e-3, "{hit:?} vs {want}");
    }
}
