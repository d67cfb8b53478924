//! One scan line to the ground: the pose at the line's stamp, every pixel's ray through the
//! boresight and attitude into ECEF from the scanner origin at the lever arm, the terrain
//! intersection, and the UTM coordinates of the ground point.
//!
//! Frames: R_ecef_from_scanner = R_ecef_from_enu(IMU lat, lon) · R_enu_from_body ·
//! R_body_from_scanner; origin = IMU point + R_ecef_from_enu · R_enu_from_body · lever arm.
//! Lines are independent, so blocks of lines run in parallel (rayon) and the result does not
//! depend on the thread count. Must not: rasterize, or hide a sample whose ray missed the
//! terrain (its coordinates are NaN).

use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

use super::flat::FlatPatch;
use super::pose::{Pose, PoseSource};
use super::scanner::ScannerGeometry;
use super::terrain::{intersect, intersect_from, up_in_ecef, FlatTerrain, Hit, RayOrigin, Terrain};
use super::GeorefError;
use crate::geo::frames::ecef_from_enu;
use crate::geo::Utm;

/// The ground point of one raw sample in the output grid's CRS.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundPoint {
    pub east_m: f64,
    pub north_m: f64,
    /// Ellipsoidal height, m.
    pub height_m: f64,
    /// Slant range from the scanner origin, m.
    pub range_m: f64,
}

impl GroundPoint {
    /// A sample whose ray met no terrain.
    pub const MISS: GroundPoint =
        GroundPoint { east_m: f64::NAN, north_m: f64::NAN, height_m: f64::NAN, range_m: f64::NAN };

    pub fn is_hit(&self) -> bool {
        self.east_m.is_finite()
    }
}

/// The ray of one sample: scanner origin and unit direction in ECEF, and the local up there.
#[derive(Debug, Clone, Copy)]
pub struct Ray {
    pub origin_ecef_m: Vector3<f64>,
    pub dir_ecef: Vector3<f64>,
    pub up_at_origin: Vector3<f64>,
}

impl Ray {
    /// Depression angle below the local horizontal at the scanner origin, rad.
    pub fn depression_rad(&self) -> f64 {
        (-self.up_at_origin.dot(&self.dir_ecef)).clamp(-1.0, 1.0).asin()
    }
}

/// The heights whose flat surfaces bound the terrain: its lowest and highest (one if flat).
fn terrain_heights(terrain: &dyn Terrain) -> Vec<f64> {
    let (lo_m, hi_m) = terrain.bounds_m();
    if lo_m == hi_m {
        vec![lo_m]
    } else {
        vec![lo_m, hi_m]
    }
}

/// The box of a line's edge hits (east, north), widened by [`LINE_BOX_MARGIN_M`].
fn widened_box(hits: &[(f64, f64)]) -> [f64; 4] {
    let m = LINE_BOX_MARGIN_M;
    let b = hits.iter().fold([f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY], |b, p| {
        [b[0].min(p.0), b[1].min(p.1), b[2].max(p.0), b[3].max(p.1)]
    });
    [b[0] - m, b[1] - m, b[2] + m, b[3] + m]
}

/// Lines of a block that share one flat-terrain model ([`LineGeoreferencer::block`]).
pub const LINES_PER_PATCH: usize = 16;

/// Widening of a line's box ([`LineGeoreferencer::line_box`]) for the chord's sag (2 mm over
/// 300 m on the Earth's curvature) and rounding, m.
pub const LINE_BOX_MARGIN_M: f64 = 0.05;

/// Georeferences lines of one tape: scanner, terrain and output projection.
pub struct LineGeoreferencer<'a> {
    pub scanner: &'a ScannerGeometry,
    pub terrain: &'a dyn Terrain,
    pub utm: Utm,
}

impl LineGeoreferencer<'_> {
    /// R_ecef_from_body and the scanner origin (ECEF) of a pose.
    fn frame(&self, pose: &Pose) -> (Matrix3<f64>, Vector3<f64>) {
        let p = pose.position.to_ecef();
        let ecef_from_body = ecef_from_enu(pose.position.lat_deg.to_radians(), pose.position.lon_deg.to_radians())
            * pose.enu_from_body.to_rotation_matrix().matrix();
        let origin = Vector3::new(p.x_m, p.y_m, p.z_m) + ecef_from_body * self.scanner.lever_arm_in_body_m;
        (ecef_from_body, origin)
    }

    /// The ray at a continuous sample coordinate for a pose.
    pub fn ray(&self, pose: &Pose, sample: f64) -> Ray {
        self.ray_tilted(pose, sample, 0.0)
    }

    /// The ray at a continuous sample coordinate tilted along track by `along_rad`
    /// ([`ScannerGeometry::ray_in_body_tilted`]).
    pub fn ray_tilted(&self, pose: &Pose, sample: f64, along_rad: f64) -> Ray {
        let (ecef_from_body, origin) = self.frame(pose);
        let o = crate::geo::Ecef { x_m: origin.x, y_m: origin.y, z_m: origin.z }.to_geodetic();
        Ray {
            origin_ecef_m: origin,
            dir_ecef: ecef_from_body * self.scanner.ray_in_body_tilted(sample, along_rad),
            up_at_origin: up_in_ecef(o.lat_deg, o.lon_deg),
        }
    }

    /// The ground point of a ray.
    pub fn ground(&self, ray: &Ray) -> GroundPoint {
        self.ground_point(intersect(self.terrain, &ray.origin_ecef_m, &ray.dir_ecef))
    }

    /// A terrain hit in grid coordinates, or the miss marker.
    fn ground_point(&self, hit: Option<Hit>) -> GroundPoint {
        match hit {
            Some(hit) => {
                let (east_m, north_m) = self.utm.forward(hit.point.lat_deg, hit.point.lon_deg);
                GroundPoint { east_m, north_m, height_m: hit.point.height_m, range_m: hit.range_m }
            }
            None => GroundPoint::MISS,
        }
    }

    /// The ground points of every pixel of one line seen from `pose`, into `out` (cleared).
    pub fn line_into(&self, pose: &Pose, out: &mut Vec<GroundPoint>) {
        out.clear();
        out.resize(self.scanner.pixels, GroundPoint::MISS);
        self.line_into_slice(pose, out);
    }

    /// [`Self::line_into`] into a slice of `pixels` points.
    fn line_into_slice(&self, pose: &Pose, out: &mut [GroundPoint]) {
        self.line_with_patch(pose, &mut None, out);
    }

    /// The ground points of a line into `out`. Over flat terrain every ray goes through a local
    /// model ([`FlatPatch`]) — `patch`, made at this line's origin when it is `None` — and only
    /// the rays it cannot answer (far off nadir, grazing) take the exact path.
    fn line_with_patch(&self, pose: &Pose, patch: &mut Option<FlatPatch>, out: &mut [GroundPoint]) {
        let (ecef_from_body, origin_ecef_m) = self.frame(pose);
        let origin = RayOrigin::new(origin_ecef_m);
        let exact = |dir_ecef: &Vector3<f64>| self.ground_point(intersect_from(self.terrain, &origin, dir_ecef));
        let rays = self.scanner.rays_in_body.iter().zip(out.iter_mut());
        let Some(height_m) = self.terrain.flat_height_m() else {
            rays.for_each(|(r, p)| *p = exact(&(ecef_from_body * r)));
            return;
        };
        let patch = patch.get_or_insert_with(|| FlatPatch::new(&self.utm, &origin.geodetic, height_m));
        let enu_from_body = patch.enu_from_ecef * ecef_from_body;
        let origin_local = patch.local_of(&origin_ecef_m);
        for (r, p) in rays {
            let dir_enu = enu_from_body * r;
            *p = match patch.intersect_from(&origin_local, &dir_enu) {
                Some(hit) => {
                    let (east_m, north_m) = patch.utm_of(hit.east_m, hit.north_m);
                    GroundPoint { east_m, north_m, height_m, range_m: hit.range_m }
                }
                None => exact(&(ecef_from_body * r)),
            };
        }
    }

    /// A box (east/north min and max, grid CRS, m) that holds every ground point of the line
    /// seen from `pose`: the rays of one line lie in a plane through the origin, which meets a
    /// surface of constant height in a curve within millimetres of the chord between the edge
    /// hits, and each ray meets the terrain between its hits on the flat surfaces at the
    /// terrain's lowest and highest heights; so the box of those four edge hits, widened by
    /// [`LINE_BOX_MARGIN_M`], holds the line. `None` when an edge ray misses (the caller then
    /// cannot bound the line).
    pub fn line_box(&self, pose: &Pose) -> Option<[f64; 4]> {
        let (ecef_from_body, origin) = self.frame(pose);
        let origin = RayOrigin::new(origin);
        let edges = [self.scanner.rays_in_body.first()?, self.scanner.rays_in_body.last()?];
        let mut hits = Vec::with_capacity(4);
        for height_m in terrain_heights(self.terrain) {
            let flat = FlatTerrain { height_m };
            for r in edges {
                let hit = intersect_from(&flat, &origin, &(ecef_from_body * r))?;
                hits.push(self.utm.forward(hit.point.lat_deg, hit.point.lon_deg));
            }
        }
        Some(widened_box(&hits))
    }

    /// [`Self::line_box`] of every line (stamps in UTC seconds), in parallel; each run of
    /// [`LINES_PER_PATCH`] lines shares one local model per terrain height (its edge hits agree
    /// with the exact path to 0.1 mm, far inside the box's margin); a line the model cannot
    /// answer takes the exact path.
    pub fn line_boxes(&self, poses: &dyn PoseSource, stamps_s: &[f64]) -> Result<Vec<Option<[f64; 4]>>, GeorefError> {
        let heights = terrain_heights(self.terrain);
        let (Some(first), Some(last)) = (self.scanner.rays_in_body.first(), self.scanner.rays_in_body.last()) else {
            return Ok(vec![None; stamps_s.len()]);
        };
        let chunks: Vec<Vec<Option<[f64; 4]>>> = stamps_s
            .par_chunks(LINES_PER_PATCH)
            .map(|stamps| -> Result<Vec<Option<[f64; 4]>>, GeorefError> {
                let mut patches: Vec<Option<FlatPatch>> = vec![None; heights.len()];
                let mut boxes = Vec::with_capacity(stamps.len());
                for &t in stamps {
                    let pose = poses.pose_at(t)?;
                    let (ecef_from_body, origin) = self.frame(&pose);
                    let mut hits = Vec::with_capacity(4);
                    let mut answered = true;
                    for (patch, &height_m) in patches.iter_mut().zip(&heights) {
                        let patch = patch.get_or_insert_with(|| {
                            let g = crate::geo::Ecef { x_m: origin.x, y_m: origin.y, z_m: origin.z }.to_geodetic();
                            FlatPatch::new(&self.utm, &g, height_m)
                        });
                        let local = patch.local_of(&origin);
                        for r in [first, last] {
                            let Some(hit) = patch.intersect_from(&local, &(patch.enu_from_ecef * ecef_from_body * r))
                            else {
                                answered = false;
                                continue;
                            };
                            hits.push(patch.utm_of(hit.east_m, hit.north_m));
                        }
                    }
                    boxes.push(if answered { Some(widened_box(&hits)) } else { self.line_box(&pose) });
                }
                Ok(boxes)
            })
            .collect::<Result<_, _>>()?;
        Ok(chunks.into_iter().flatten().collect())
    }

    /// The ground points of a block of lines (stamps in UTC seconds), in parallel; row-major,
    /// `pixels` per line. Over flat terrain each run of [`LINES_PER_PATCH`] lines from the
    /// block's start shares the local model of its first line (≈ 16 m along track).
    pub fn block(&self, poses: &dyn PoseSource, stamps_s: &[f64]) -> Result<Vec<GroundPoint>, GeorefError> {
        let n = self.scanner.pixels.max(1);
        let mut out = vec![GroundPoint::MISS; stamps_s.len() * self.scanner.pixels];
        out.par_chunks_mut(n * LINES_PER_PATCH).zip(stamps_s.par_chunks(LINES_PER_PATCH)).try_for_each(
            |(chunk, stamps)| -> Result<(), GeorefError> {
                let mut patch = None;
                for (line, &t) in chunk.chunks_mut(n).zip(stamps) {
                    self.line_with_patch(&poses.pose_at(t)?, &mut patch, line);
                }
                Ok(())
            },
        )?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geo::Geodetic;
    use crate::georef::pose::TrajectoryTable;
    use crate::georef::terrain::FlatTerrain;
    use crate::tape::ScannerConfig;

    #[test]
    fn nadir_pixel_lands_below_the_scanner_origin() {
        let c = ScannerConfig {
            pixels: 2,
            ifov_rad: 1e-9,
            boresight_roll_rad: 0.0,
            boresight_pitch_rad: 0.0,
            boresight_yaw_rad: 0.0,
            lever_arm_m: [2.0, 0.0, 0.0],
            saturation_dn: 4095,
        };
        let s = ScannerGeometry::new(&c);
        let terrain = FlatTerrain { height_m: 1190.0 };
        let utm = Utm::from_epsg(32613).unwrap();
        let g = LineGeoreferencer { scanner: &s, terrain: &terrain, utm };
        let p = Geodetic::new(32.8, -106.25, 1342.4);
        // Heading east: the lever arm puts the origin 2 m east of the IMU point.
        let t = TrajectoryTable::from_euler(&[(0.0, p, [0.0, 0.0, 90.0]), (1.0, p, [0.0, 0.0, 90.0])]).unwrap();
        let pts = g.block(&t, &[0.5]).unwrap();
        let (e, n) = utm.forward(32.8, -106.25);
        // Grid east differs from true east by the meridian convergence (~0.68° here).
        let d = ((pts[0].east_m - e) - 2.0).hypot(pts[0].north_m - n);
        assert!(d < 0.03, "{:?} vs {e} {n}", pts[0]);
        assert!((pts[0].range_m - 152.4).abs() < 1e-3);
        let ray = g.ray(&t.pose_at(0.5).unwrap(), 1.0);
        assert!((ray.depression_rad() - std::f64::consts::FRAC_PI_2).abs() < 1e-6);
    }

    /// The per-line path (the flat-terrain model) and the exact single-ray path agree on every
    /// pixel of a wide, rolled, pitched and yawed line, and a DEM-like terrain without the flat
    /// shortcut gives the same points as well.
    #[test]
    fn a_line_matches_its_rays_one_by_one() {
        let c = ScannerConfig {
            pixels: 512,
            ifov_rad: 2.5e-3,
            boresight_roll_rad: 0.01,
            boresight_pitch_rad: -0.02,
            boresight_yaw_rad: 0.03,
            lever_arm_m: [1.2, -0.4, 0.7],
            saturation_dn: 4095,
        };
        let s = ScannerGeometry::new(&c);
        let utm = Utm::from_epsg(32613).unwrap();
        let p = Geodetic::new(32.8, -106.25, 1342.4);
        let t = TrajectoryTable::from_euler(&[(0.0, p, [25.0, -9.0, 130.0]), (1.0, p, [25.0, -9.0, 130.0])]).unwrap();
        let pose = t.pose_at(0.5).unwrap();
        struct Sloped;
        impl Terrain for Sloped {
            fn height_m(&self, _lat: f64, _lon: f64) -> Option<f64> {
                Some(1175.0)
            }
            fn bounds_m(&self) -> (f64, f64) {
                (1175.0, 1175.0)
            }
            fn cell_m(&self) -> Option<f64> {
                None
            }
        }
        for terrain in [&FlatTerrain { height_m: 1175.0 } as &dyn Terrain, &Sloped] {
            let g = LineGeoreferencer { scanner: &s, terrain, utm };
            let mut line = Vec::new();
            g.line_into(&pose, &mut line);
            let mut worst: f64 = 0.0;
            for (i, q) in line.iter().enumerate() {
                let one = g.ground(&g.ray(&pose, i as f64 + 0.5));
                assert_eq!(q.is_hit(), one.is_hit(), "pixel {i}");
                worst = worst.max((q.east_m - one.east_m).hypot(q.north_m - one.north_m));
                worst = worst.max((q.range_m - one.range_m).abs()).max((q.height_m - one.height_m).abs());
            }
            assert!(worst < 1e-4, "worst {worst:.2e} m");
            let b = g.line_box(&pose).unwrap();
            let shared = g.line_boxes(&t, &[0.5, 0.6]).unwrap();
            for s in shared {
                let s = s.unwrap();
                assert!((0..4).all(|k| (s[k] - b[k]).abs() < 1e-3), "{s:?} vs {b:?}");
            }
            assert!(line.iter().all(|p| p.east_m > b[0] && p.north_m > b[1] && p.east_m < b[2] && p.north_m < b[3]));
            // Tight: the edges are within the margin of the box.
            let (first, last) = (line[0], line[line.len() - 1]);
            let e_lo = first.east_m.min(last.east_m);
            assert!(e_lo - b[0] <= LINE_BOX_MARGIN_M + 1e-6, "{e_lo} vs {}", b[0]);
        }
    }
}
