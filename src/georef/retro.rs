//! Retroreflector sightings: the sub-pixel centroid of a saturated blob ([`super::blobs`]), the
//! association with the survey, and the slant range with its σ from the csc/cot model.
//!
//! The chord ends of a blob are georeferenced and a circle fitted to them (Kåsa's algebraic fit): its centre is the sighting. The fractional line
//! and sample of the centre are the chord-weighted means. The depression angle φ comes from the
//! ray at that image coordinate with the smoothed attitude, h from the scanner origin's height
//! above the terrain, R = h csc φ, σ_R by `navaid::retro::slant_range_sigma_m` with σ_h the
//! trajectory's vertical σ (20 ft when the table has none) and σ_φ the RSS of the centroid's
//! angular standard error (the scanner's effective angular resolution for a centroided target:
//! the disc fit's own error RSS'd with `centroid_resolution_ifov` × ifov) and the smoothed
//! tilt σ. The circle through the chord ends is only the first guess: the sighting is the disc
//! fitted to the coverages of every sample around the blob ([`super::disc`]).
//! [`find_sightings`] runs the detection over a whole tape (pass one of [`super::layout`], then
//! every blob inside a row measured) for the smoother's retroreflector aiding.
//! Must not: accept a blob narrower than 2 samples, or associate outside the gate.

use std::path::Path;

use super::blobs::{Blob, WINDOW_MARGIN};
use super::disc::{DiscFit, FootprintObs};
use super::ground::LineGeoreferencer;
use super::layout::{open_lines, LayoutOptions, TapeLayout};
use super::pose::PoseSource;
use super::scanner::ScannerGeometry;
use super::terrain::Terrain;
use super::GeorefError;
use crate::geo::Geodetic;

/// Briefing default of the baro height σ when the trajectory has none: 20 ft.
pub const SIGMA_HEIGHT_DEFAULT_M: f64 = 20.0 * 0.3048;

/// One surveyed retroreflector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurveyPoint {
    pub id: i64,
    pub position: Geodetic,
    pub sigma_horizontal_m: f64,
    pub sigma_vertical_m: f64,
}

/// Reads the survey CSV of the tape contract.
pub fn read_survey(path: &Path) -> Result<Vec<SurveyPoint>, GeorefError> {
    let bad = |line: usize, detail: String| GeorefError::Survey { path: path.to_path_buf(), line, detail };
    let mut rdr = csv::Reader::from_path(path).map_err(|e| bad(0, e.to_string()))?;
    let header = rdr.headers().map_err(|e| bad(1, e.to_string()))?.clone();
    let want = ["id", "lat_deg", "lon_deg", "height_m", "sigma_horizontal_m", "sigma_vertical_m"];
    let idx: Vec<usize> = want
        .iter()
        .map(|w| header.iter().position(|h| h.trim() == *w).ok_or_else(|| bad(1, format!("column `{w}` is missing"))))
        .collect::<Result<_, _>>()?;
    let mut out = Vec::new();
    for (k, rec) in rdr.records().enumerate() {
        let line = k + 2;
        let rec = rec.map_err(|e| bad(line, e.to_string()))?;
        let num = |i: usize| -> Result<f64, GeorefError> {
            rec.get(idx[i])
                .and_then(|v| v.trim().parse::<f64>().ok())
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(line, format!("`{}` is not a number", want[i])))
        };
        let id = rec
            .get(idx[0])
            .and_then(|v| v.trim().parse::<i64>().ok())
            .ok_or_else(|| bad(line, "`id` is not an integer".into()))?;
        out.push(SurveyPoint {
            id,
            position: Geodetic::new(num(1)?, num(2)?, num(3)?),
            sigma_horizontal_m: num(4)?,
            sigma_vertical_m: num(5)?,
        });
    }
    Ok(out)
}

/// One sighting, the row of retro.csv.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Sighting {
    pub id: i64,
    pub row: usize,
    pub time_s: f64,
    pub line: f64,
    pub sample: f64,
    pub depression_deg: f64,
    pub range_m: f64,
    pub sigma_range_m: f64,
    pub east_m: f64,
    pub north_m: f64,
    pub residual_e_m: f64,
    pub residual_n_m: f64,
    /// Slant range from the scanner origin to the surveyed point, m (for the consistency check).
    pub survey_range_m: f64,
    /// Standard error of the fitted centre east and north, m.
    pub sigma_e_m: f64,
    pub sigma_n_m: f64,
    /// The surveyed position in the grid's CRS, m.
    pub survey_east_m: f64,
    pub survey_north_m: f64,
}

/// Kåsa circle fit: centre, radius and RMS radial residual.
fn fit_circle(pts: &[(f64, f64)]) -> Option<((f64, f64), f64, f64)> {
    if pts.len() < 3 {
        return None;
    }
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / pts.len() as f64,
        pts.iter().map(|p| p.1).sum::<f64>() / pts.len() as f64,
    );
    let mut a = nalgebra::Matrix3::<f64>::zeros();
    let mut b = nalgebra::Vector3::<f64>::zeros();
    for &(x, y) in pts {
        let (u, v) = (x - mx, y - my);
        let row = nalgebra::Vector3::new(u, v, 1.0);
        a += row * row.transpose();
        b += row * (u * u + v * v);
    }
    let sol = a.lu().solve(&b)?;
    let (cu, cv) = (sol[0] / 2.0, sol[1] / 2.0);
    let r2 = sol[2] + cu * cu + cv * cv;
    if !(r2 > 0.0) {
        return None;
    }
    let r = r2.sqrt();
    let rms = (pts.iter().map(|&(x, y)| ((x - mx - cu).hypot(y - my - cv) - r).powi(2)).sum::<f64>()
        / pts.len() as f64)
        .sqrt();
    Some(((mx + cu, my + cv), r, rms))
}

/// Everything a sighting needs to be measured.
pub struct SightingContext<'a> {
    pub georef: &'a LineGeoreferencer<'a>,
    pub poses: &'a dyn PoseSource,
    /// Stamp of every tape line, UTC s.
    pub stamps_s: &'a [f64],
    pub survey: &'a [SurveyPoint],
    /// Association gate (horizontal distance to the survey point), m.
    pub gate_m: f64,
    /// Whether the trajectory carries vertical sigmas (else the 20 ft default is used).
    pub has_sigmas: bool,
    /// Radiance of a retroreflector disc as a multiple of the saturation DN.
    pub retro_brightness: f64,
    /// The scanner's angular resolution for a centroided disc, in IFOVs (RSS'd with the fit's
    /// own standard error, which sees only the coverage misfit).
    pub centroid_resolution_ifov: f64,
}

/// A footprint's ground geometry: centre, across and along vectors (m).
struct Footprint {
    centre: [f64; 2],
    across: [f64; 2],
    along: [f64; 2],
}

impl SightingContext<'_> {
    fn stamp_at(&self, line: f64) -> f64 {
        let n = self.stamps_s.len();
        let l0 = (line.floor().max(0.0) as usize).min(n.saturating_sub(2));
        let f = (line - l0 as f64).clamp(0.0, 1.0);
        self.stamps_s[l0] + (self.stamps_s[(l0 + 1).min(n - 1)] - self.stamps_s[l0]) * f
    }

    /// The footprint of sample `i` (0-based) seen from `pose`: the contract's sample centre
    /// i + 0.5, across half-way to the neighbours' centres, along the ray tilted by ±ifov/2.
    fn footprint(&self, pose: &crate::georef::Pose, i: usize) -> Option<Footprint> {
        let g = self.georef;
        let at = |s: f64, tilt: f64| {
            let p = g.ground(&g.ray_tilted(pose, s, tilt));
            p.is_hit().then_some([p.east_m, p.north_m])
        };
        let s = i as f64 + 0.5;
        let half = 0.5 * g.scanner.ifov_rad;
        let (c, lo, hi, back, front) = (at(s, 0.0)?, at(s - 1.0, 0.0)?, at(s + 1.0, 0.0)?, at(s, -half)?, at(s, half)?);
        Some(Footprint {
            centre: c,
            across: [0.5 * (hi[0] - lo[0]), 0.5 * (hi[1] - lo[1])],
            along: [front[0] - back[0], front[1] - back[1]],
        })
    }

    /// Measures a blob; `None` if it cannot be georeferenced or lies outside the gate.
    pub fn measure(&self, blob: &Blob, row: usize) -> Result<Option<Sighting>, GeorefError> {
        let Some(((e0, n0), r0)) = self.chord_circle(blob)? else { return Ok(None) };
        let (obs, prints) = self.coverages(blob, (e0, n0))?;
        let Some(fit) = super::disc::fit_disc(&obs, [0.0, 0.0], r0) else { return Ok(None) };
        let (east_m, north_m) = (e0 + fit.centre_m[0], n0 + fit.centre_m[1]);
        let Some(sp) = self.associate(east_m, north_m) else { return Ok(None) };
        let Some((line, sample)) = image_coordinate(&prints, east_m, north_m) else { return Ok(None) };
        let centre = Centre { east_m, north_m, line, sample, fit };
        self.sighting(&centre, sp, row).map(Some)
    }

    /// The first guess of a blob's disc: the circle through its georeferenced chord ends
    /// (centre east/north, radius, m).
    fn chord_circle(&self, blob: &Blob) -> Result<Option<Circle>, GeorefError> {
        let g = self.georef;
        let mut pts = Vec::new();
        for c in &blob.chords {
            let pose = self.poses.pose_at(self.stamps_s[c.line])?;
            for s in [c.left, c.right] {
                let p = g.ground(&g.ray(&pose, s));
                if p.is_hit() {
                    pts.push((p.east_m, p.north_m));
                }
            }
        }
        Ok(fit_circle(&pts).map(|(centre, r, _)| (centre, r)))
    }

    /// The coverage of every sample around a blob as the disc fit sees it (footprint centres
    /// relative to `origin`), and where each footprint is (line, sample, ground geometry).
    fn coverages(&self, blob: &Blob, origin: (f64, f64)) -> Result<(Vec<FootprintObs>, Vec<Placed>), GeorefError> {
        let sat = f64::from(self.georef.scanner.saturation_dn);
        let bright = self.retro_brightness * sat;
        let mut obs = Vec::new();
        let mut prints = Vec::new();
        for w in &blob.window {
            let pose = self.poses.pose_at(self.stamps_s[w.line])?;
            let m = w.dn.len();
            if m < 2 * WINDOW_MARGIN {
                continue;
            }
            // Background: the two outermost samples on either side, linear in between.
            let side = |k: &[usize]| {
                let v: Vec<f64> = k.iter().map(|&i| f64::from(w.dn[i])).filter(|&d| d < sat).collect();
                (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
            };
            let (Some(bl), Some(br)) = (side(&[0, 1]), side(&[m - 2, m - 1])) else { continue };
            for k in 2..m - 2 {
                let bg = bl + (br - bl) * (k as f64 - 0.5) / (m as f64 - 3.0);
                let Some(fp) = self.footprint(&pose, w.first_sample + k) else { continue };
                let dn = f64::from(w.dn[k]);
                let span = (bright - bg).max(1.0);
                let saturated = dn >= sat;
                let coverage = if saturated { (sat - bg) / span } else { ((dn - bg) / span).max(0.0) };
                obs.push(FootprintObs {
                    centre_m: [fp.centre[0] - origin.0, fp.centre[1] - origin.1],
                    across_m: fp.across,
                    along_m: fp.along,
                    coverage,
                    saturated,
                });
                prints.push((w.line, w.first_sample + k, fp));
            }
        }
        Ok((obs, prints))
    }

    /// The surveyed point nearest a fitted centre, with its grid position, if within the gate.
    fn associate(&self, east_m: f64, north_m: f64) -> Option<(&SurveyPoint, f64, f64)> {
        let g = self.georef;
        self.survey
            .iter()
            .map(|sp| {
                let (e, n) = g.utm.forward(sp.position.lat_deg, sp.position.lon_deg);
                (sp, e, n)
            })
            .min_by(|a, b| (a.1 - east_m).hypot(a.2 - north_m).total_cmp(&(b.1 - east_m).hypot(b.2 - north_m)))
            .filter(|(_, e, n)| (e - east_m).hypot(n - north_m) <= self.gate_m)
    }

    /// The sighting of a fitted centre associated with survey point `sp` (and its grid
    /// position): the depression angle, the csc/cot range and the σ.
    fn sighting(&self, c: &Centre, sp: (&SurveyPoint, f64, f64), row: usize) -> Result<Sighting, GeorefError> {
        let g = self.georef;
        let (east_m, north_m) = (c.east_m, c.north_m);
        let time_s = self.stamp_at(c.line);
        let pose = self.poses.pose_at(time_s)?;
        let ray = g.ray(&pose, c.sample);
        let (lat, lon) = g.utm.inverse(east_m, north_m);
        let terrain_m = g.terrain.height_m(lat, lon).unwrap_or(sp.0.position.height_m);
        // Depression angle of the fitted centre seen from the scanner origin.
        let c_ecef = crate::geo::Geodetic::new(lat, lon, terrain_m).to_ecef();
        let to_centre = (nalgebra::Vector3::new(c_ecef.x_m, c_ecef.y_m, c_ecef.z_m) - ray.origin_ecef_m).normalize();
        let phi = (-ray.up_at_origin.dot(&to_centre)).clamp(-1.0, 1.0).asin();
        let o = crate::geo::Ecef { x_m: ray.origin_ecef_m.x, y_m: ray.origin_ecef_m.y, z_m: ray.origin_ecef_m.z }
            .to_geodetic();
        let h = o.height_m - terrain_m;
        let range_m = crate::navaid::retro::slant_range_m(h, phi)
            .map_err(|e| GeorefError::Invalid { what: "retroreflector range", detail: e.to_string() })?;
        // The centroid's standard error towards the nadir point, as an angle at the scanner
        // (dφ/dρ = −sin²φ / h for ground distance ρ from nadir).
        let (oe, on) = g.utm.forward(o.lat_deg, o.lon_deg);
        let u = super::disc::unit([east_m - oe, north_m - on]);
        let sigma_fit_rad = c.fit.sigma_along_m(u) * phi.sin().powi(2) / h.max(1e-6);
        let sigma_centroid_rad = sigma_fit_rad.hypot(self.centroid_resolution_ifov * g.scanner.ifov_rad);
        let sigma_phi = sigma_centroid_rad.hypot(pose.sigma_tilt_rad);
        // The resolution floor as a ground distance, for the centre's east/north σ.
        let floor_m = self.centroid_resolution_ifov * g.scanner.ifov_rad * h / phi.sin().powi(2).max(1e-6);
        let sigma_h = if self.has_sigmas { pose.sigma_up_m } else { SIGMA_HEIGHT_DEFAULT_M };
        let sigma_range_m = crate::navaid::retro::slant_range_sigma_m(h, phi, sigma_h, sigma_phi.min(1.0))
            .map_err(|e| GeorefError::Invalid { what: "retroreflector range sigma", detail: e.to_string() })?;
        let s_ecef = sp.0.position.to_ecef();
        let survey_range_m = (nalgebra::Vector3::new(s_ecef.x_m, s_ecef.y_m, s_ecef.z_m) - ray.origin_ecef_m).norm();
        Ok(Sighting {
            id: sp.0.id,
            row,
            time_s,
            line: c.line,
            sample: c.sample,
            depression_deg: phi.to_degrees(),
            range_m,
            sigma_range_m,
            east_m,
            north_m,
            residual_e_m: east_m - sp.1,
            residual_n_m: north_m - sp.2,
            survey_range_m,
            sigma_e_m: c.fit.sigma_along_m([1.0, 0.0]).hypot(floor_m),
            sigma_n_m: c.fit.sigma_along_m([0.0, 1.0]).hypot(floor_m),
            survey_east_m: sp.1,
            survey_north_m: sp.2,
        })
    }

    /// The sightings of the blobs of `layout` that start inside a row, in row and line order.
    pub fn measure_blobs(&self, layout: &TapeLayout) -> Result<Vec<Sighting>, GeorefError> {
        let mut sightings: Vec<Sighting> = Vec::new();
        for b in &layout.blobs {
            let Some(k) = layout.row_of(b.first_line()) else { continue };
            if let Some(s) = self.measure(b, layout.rows[k].number)? {
                sightings.push(s);
            }
        }
        sightings.sort_by(|a, b| a.row.cmp(&b.row).then(a.line.total_cmp(&b.line)));
        Ok(sightings)
    }
}

/// A circle: centre (east, north) and radius, m.
type Circle = ((f64, f64), f64);

/// A footprint and where it is: tape line and sample.
type Placed = (usize, usize, Footprint);

/// A blob's fitted disc and where its centre is in the grid and the image.
struct Centre {
    east_m: f64,
    north_m: f64,
    /// Fractional tape line and sample of the centre.
    line: f64,
    sample: f64,
    fit: DiscFit,
}

/// The image coordinates (line, sample) of a ground point from the nearest footprint, solving
/// across·ds + along·dl = point − footprint centre.
fn image_coordinate(prints: &[Placed], east_m: f64, north_m: f64) -> Option<(f64, f64)> {
    let (l0, s0, fp) = prints
        .iter()
        .min_by(|a, b| {
            (a.2.centre[0] - east_m)
                .hypot(a.2.centre[1] - north_m)
                .total_cmp(&(b.2.centre[0] - east_m).hypot(b.2.centre[1] - north_m))
        })
        .map(|(l, s, f)| (*l, *s, f))?;
    let basis = nalgebra::Matrix2::new(fp.across[0], fp.along[0], fp.across[1], fp.along[1]);
    let d = nalgebra::Vector2::new(east_m - fp.centre[0], north_m - fp.centre[1]);
    let ds_dl = basis.lu().solve(&d)?;
    Some((l0 as f64 + ds_dl[1], s0 as f64 + 0.5 + ds_dl[0]))
}

/// What finding a tape's sightings needs besides the tape, trajectory, terrain and survey
/// (the defaults are `dovetail georef`'s).
#[derive(Debug, Clone, PartialEq)]
pub struct SightingOptions {
    /// Rows shorter than this many lines are turn fragments, dropped.
    pub min_row_lines: usize,
    /// The EPSG code of the grid (before the mission's).
    pub epsg: Option<u32>,
    /// Association gate (horizontal distance to the survey point), m.
    pub gate_m: f64,
    /// The trajectory carries vertical and tilt sigmas.
    pub has_sigmas: bool,
    /// Radiance of a retroreflector disc as a multiple of the saturation DN.
    pub retro_brightness: f64,
    /// Angular resolution of a disc centroid in IFOVs.
    pub centroid_resolution_ifov: f64,
    /// The tape's topic names (the contract's unless a pipeline renames them).
    pub topics: crate::tape::TopicNames,
}

impl Default for SightingOptions {
    fn default() -> Self {
        SightingOptions {
            min_row_lines: 200,
            epsg: None,
            gate_m: 10.0,
            has_sigmas: true,
            retro_brightness: 3.0,
            centroid_resolution_ifov: 1.0 / 40.0,
            topics: crate::tape::TopicNames::default(),
        }
    }
}

impl SightingOptions {
    /// What pass one over the tape needs of these.
    pub fn layout(&self) -> LayoutOptions {
        LayoutOptions { min_row_lines: self.min_row_lines, epsg: self.epsg }
    }
}

impl<'a> SightingContext<'a> {
    /// The context of the lines stamped `stamps_s` seen through `georef` on `poses`.
    pub fn new(
        georef: &'a LineGeoreferencer<'a>,
        poses: &'a dyn PoseSource,
        stamps_s: &'a [f64],
        survey: &'a [SurveyPoint],
        opts: &SightingOptions,
    ) -> Self {
        SightingContext {
            georef,
            poses,
            stamps_s,
            survey,
            gate_m: opts.gate_m,
            has_sigmas: opts.has_sigmas,
            retro_brightness: opts.retro_brightness,
            centroid_resolution_ifov: opts.centroid_resolution_ifov,
        }
    }
}

/// The retroreflector sightings of a tape seen with `poses`, without writing anything (the
/// detection of `strips::georeference_tape`: same rows, blobs, gate and σ), and the tape's
/// scanner.
pub fn find_sightings(
    tape_path: &Path,
    poses: &dyn PoseSource,
    terrain: &dyn Terrain,
    survey: &[SurveyPoint],
    opts: &SightingOptions,
) -> Result<(Vec<Sighting>, ScannerGeometry), GeorefError> {
    let tape = open_lines(tape_path, &opts.topics)?;
    let scanner = ScannerGeometry::new(tape.scanner_config()?);
    let layout = TapeLayout::read(tape_path, &tape, &scanner, poses, &opts.layout())?;
    let georef = LineGeoreferencer { scanner: &scanner, terrain, utm: layout.utm };
    let sightings = SightingContext::new(&georef, poses, &layout.stamps_s, survey, opts).measure_blobs(&layout)?;
    Ok((sightings, scanner))
}

/// retro.csv per outputs.md.
pub fn retro_csv(sightings: &[Sighting]) -> String {
    let mut s = String::from(
        "id,row,time_s,line,sample,depression_deg,range_m,sigma_range_m,east_m,north_m,residual_e_m,residual_n_m\n",
    );
    for k in sightings {
        s.push_str(&format!(
            "{},{},{:.6},{:.3},{:.3},{:.6},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4}\n",
            k.id,
            k.row,
            k.time_s,
            k.line,
            k.sample,
            k.depression_deg,
            k.range_m,
            k.sigma_range_m,
            k.east_m,
            k.north_m,
            k.residual_e_m,
            k.residual_n_m
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circle_fit() {
        let pts: Vec<(f64, f64)> = (0..8)
            .map(|k| {
                let a = k as f64 * 0.7;
                (10.0 + 1.75 * a.cos(), -5.0 + 1.75 * a.sin())
            })
            .collect();
        let ((x, y), r, rms) = fit_circle(&pts).unwrap();
        assert!((x - 10.0).abs() < 1e-9 && (y + 5.0).abs() < 1e-9 && (r - 1.75).abs() < 1e-9 && rms < 1e-9);
    }
}
