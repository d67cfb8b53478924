//! The procedural ground scene: flat terrain at one ellipsoidal height (seen from the plan's
//! tangent frame as the quadric u = h − e²/2R_E − n²/2R_N, exact to well under a millimetre
//! over a 10 km patch), a seeded reflectance texture with structure a strip aligner can lock on
//! (fields with warped borders, tracks, fine grain), and the surveyed retroreflectors as discs.
//!
//! Must not: know the sensor (the scanner turns reflectance and disc coverage into DN), or
//! place a retroreflector anywhere but at its surveyed position.

use std::collections::HashMap;

use nalgebra::Vector3;

use crate::geo::frames::radii_of_curvature_powf_m;
use crate::geo::{Geodetic, LocalFrame};

/// Cell size of the retroreflector lookup grid, m.
const CELL_M: f64 = 64.0;

/// The ground: surface, texture seed and retroreflector discs.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Terrain height above the tangent frame's origin, m, and the surface's radii.
    height_up_m: f64,
    radius_east_m: f64,
    radius_north_m: f64,
    texture_seed: u64,
    /// Disc centres (east, north in the tangent frame) and radius.
    pub retros_m: Vec<[f64; 2]>,
    pub retro_radius_m: f64,
    grid: HashMap<(i64, i64), Vec<u32>>,
}

fn hash2(ix: i64, iy: i64, seed: u64) -> u64 {
    super::mix64(seed ^ super::mix64((ix as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (iy as u64)))
}

fn unit(h: u64) -> f64 {
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Value noise in [0, 1): bilinear between hashed lattice values, smoothstep-faded.
fn value_noise(x: f64, y: f64, seed: u64) -> f64 {
    let (fx, fy) = (x.floor(), y.floor());
    let (ix, iy) = (fx as i64, fy as i64);
    let (tx, ty) = (x - fx, y - fy);
    let (sx, sy) = (tx * tx * (3.0 - 2.0 * tx), ty * ty * (3.0 - 2.0 * ty));
    let v00 = unit(hash2(ix, iy, seed));
    let v10 = unit(hash2(ix + 1, iy, seed));
    let v01 = unit(hash2(ix, iy + 1, seed));
    let v11 = unit(hash2(ix + 1, iy + 1, seed));
    let a = v00 + (v10 - v00) * sx;
    let b = v01 + (v11 - v01) * sx;
    a + (b - a) * sy
}

impl Scene {
    /// The scene over `frame` (origin on the terrain of the plan) at `terrain_height_m`, with
    /// discs of `retro_diameter_m` at the surveyed points.
    pub fn new(
        frame: &LocalFrame,
        terrain_height_m: f64,
        survey: &[Geodetic],
        retro_diameter_m: f64,
        texture_seed: u64,
    ) -> Scene {
        let lat0 = frame.origin.lat_deg.to_radians();
        let radii = radii_of_curvature_powf_m(lat0);
        let retros_m: Vec<[f64; 2]> = survey
            .iter()
            .map(|g| {
                let p = frame.enu_from_geodetic(g);
                [p.east_m, p.north_m]
            })
            .collect();
        let mut grid: HashMap<(i64, i64), Vec<u32>> = HashMap::new();
        for (i, r) in retros_m.iter().enumerate() {
            grid.entry(((r[0] / CELL_M).floor() as i64, (r[1] / CELL_M).floor() as i64)).or_default().push(i as u32);
        }
        Scene {
            height_up_m: terrain_height_m - frame.origin.height_m,
            radius_east_m: radii.prime_vertical_m + terrain_height_m,
            radius_north_m: radii.meridian_m + terrain_height_m,
            texture_seed,
            retros_m,
            retro_radius_m: retro_diameter_m / 2.0,
            grid,
        }
    }

    /// Where the ray `origin + t·dir` (tangent frame, `dir` unit, pointing down) meets the
    /// terrain: (t, ground point), or None if it misses (points up or grazes).
    pub fn intersect(&self, origin: &Vector3<f64>, dir: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
        let (ie, inn) = (0.5 / self.radius_east_m, 0.5 / self.radius_north_m);
        let a = dir.x * dir.x * ie + dir.y * dir.y * inn;
        let b = dir.z + 2.0 * (origin.x * dir.x * ie + origin.y * dir.y * inn);
        let c = origin.z - self.height_up_m + origin.x * origin.x * ie + origin.y * origin.y * inn;
        let disc = b * b - 4.0 * a * c;
        if !(disc >= 0.0) || c <= 0.0 {
            return None;
        }
        let t = 2.0 * c / (-b + disc.sqrt());
        if !(t > 0.0) || !t.is_finite() {
            return None;
        }
        Some((t, origin + dir * t))
    }

    /// Reflectance of the ground at (east, north), in [0.03, 1].
    pub fn albedo(&self, e: f64, n: f64) -> f64 {
        let s = self.texture_seed;
        // Fields of about 150 m × 110 m with borders warped by ±25 m.
        let we = 25.0 * (value_noise(e / 180.0, n / 180.0, s ^ 1) - 0.5) * 2.0;
        let wn = 25.0 * (value_noise(e / 180.0 + 17.3, n / 180.0 - 4.1, s ^ 2) - 0.5) * 2.0;
        let (fe, fn_) = (((e + we) / 150.0).floor() as i64, ((n + wn) / 110.0).floor() as i64);
        let field = unit(hash2(fe, fn_, s ^ 3));
        let mut a = 0.12 + 0.5 * field;
        // Rows of crops inside every other field: stripes 6 m apart.
        if field > 0.55 {
            let stripe = ((e + 0.3 * n) / 6.0 * std::f64::consts::TAU).sin();
            a += 0.06 * stripe;
        }
        // Tracks every 700 m along both axes, 5 m wide, darker.
        let track = |x: f64| {
            let r = x.rem_euclid(700.0);
            r < 5.0
        };
        if track(e + 0.8 * wn) || track(n - 0.8 * we) {
            a = 0.08 + 0.1 * a;
        }
        // Fine grain at 7 m and 2.5 m.
        a += 0.08 * (value_noise(e / 7.0, n / 7.0, s ^ 4) - 0.5) + 0.05 * (value_noise(e / 2.5, n / 2.5, s ^ 5) - 0.5);
        a.clamp(0.03, 1.0)
    }

    /// Indices of the discs within `reach_m` of (east, north).
    pub fn retros_near(&self, e: f64, n: f64, reach_m: f64, out: &mut Vec<u32>) {
        out.clear();
        let (c0, c1) = (((e - reach_m) / CELL_M).floor() as i64, ((e + reach_m) / CELL_M).floor() as i64);
        let (r0, r1) = (((n - reach_m) / CELL_M).floor() as i64, ((n + reach_m) / CELL_M).floor() as i64);
        for ci in c0..=c1 {
            for ri in r0..=r1 {
                if let Some(v) = self.grid.get(&(ci, ri)) {
                    for &i in v {
                        let r = self.retros_m[i as usize];
                        if (r[0] - e).hypot(r[1] - n) <= reach_m {
                            out.push(i);
                        }
                    }
                }
            }
        }
        out.sort_unstable();
    }

    /// Fraction of the footprint `centre ± ½across ± ½along` (ground vectors, m) covered by
    /// disc `i`, by 6 × 6 supersampling.
    pub fn disc_coverage(&self, i: u32, centre: [f64; 2], across: [f64; 2], along: [f64; 2]) -> f64 {
        const N: usize = 6;
        let r = self.retros_m[i as usize];
        let r2 = self.retro_radius_m * self.retro_radius_m;
        let mut hits = 0usize;
        for a in 0..N {
            let fa = (a as f64 + 0.5) / N as f64 - 0.5;
            for b in 0..N {
                let fb = (b as f64 + 0.5) / N as f64 - 0.5;
                let e = centre[0] + fa * across[0] + fb * along[0] - r[0];
                let n = centre[1] + fa * across[1] + fb * along[1] - r[1];
                if e * e + n * n <= r2 {
                    hits += 1;
                }
            }
        }
        hits as f64 / (N * N) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geo::Enu;

    #[test]
    fn the_quadric_is_the_surface_of_constant_height() {
        let frame = LocalFrame::new(Geodetic::new(32.8, -106.25, 1175.0));
        let scene = Scene::new(&frame, 1180.0, &[], 3.5, 7);
        for (e, n) in [(0.0, 0.0), (5000.0, -5000.0), (-7000.0, 3000.0)] {
            let origin = Vector3::new(e - 50.0, n + 20.0, 160.0);
            let target = Vector3::new(e, n, 0.0);
            let dir = (target - origin).normalize();
            let (_, g) = scene.intersect(&origin, &dir).unwrap();
            let h = frame.geodetic_from_enu(&Enu::new(g.x, g.y, g.z)).height_m;
            assert!((h - 1180.0).abs() < 1e-3, "{h}");
        }
    }

    #[test]
    fn albedo_has_structure_and_stays_in_range() {
        let frame = LocalFrame::new(Geodetic::new(32.8, -106.25, 1175.0));
        let scene = Scene::new(&frame, 1175.0, &[], 3.5, 7);
        let v: Vec<f64> = (0..2000).map(|k| scene.albedo(k as f64 * 1.3, 0.7 * k as f64)).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / v.len() as f64;
        assert!(v.iter().all(|a| (0.03..=1.0).contains(a)));
        assert!(var.sqrt() > 0.05, "texture too flat: {}", var.sqrt());
    }
}
