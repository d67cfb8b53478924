//! Retroreflector sightings: saturated blobs in the scan lines, their sub-pixel centroid, the
//! association with the survey, and the slant range with its σ from the csc/cot model.
//!
//! A blob is a set of runs of saturated samples (DN ≥ saturation) connected from line to line.
//! Each run is a chord of the disc; its ends are placed to sub-pixel precision from the partly
//! lit neighbours (a neighbour that is not saturated is covered by less than a third, so its
//! coverage is (DN − background)/(3·(saturation − background)); with no lit neighbour the edge
//! is put a third of a sample inside the saturated run). The chord ends are georeferenced and a
//! circle fitted to them (Kåsa's algebraic fit): its centre is the sighting. The fractional line
//! and sample of the centre are the chord-weighted means. The depression angle φ comes from the
//! ray at that image coordinate with the smoothed attitude, h from the scanner origin's height
//! above the terrain, R = h csc φ, σ_R by `navaid::retro::slant_range_sigma_m` with σ_h the
//! trajectory's vertical σ (20 ft when the table has none) and σ_φ the RSS of the centroid's
//! angular standard error (the scanner's effective angular resolution for a centroided target,
//! from the circle-fit residuals) and the smoothed tilt σ. Must not: accept a blob narrower than
//! 2 samples, or associate outside the gate.

use std::path::Path;

use super::ground::LineGeoreferencer;
use super::pose::PoseSource;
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

/// A run of saturated samples in one line, with sub-pixel chord ends (continuous sample
/// coordinates).
#[derive(Debug, Clone, Copy)]
struct Chord {
    line: usize,
    left: f64,
    right: f64,
}

/// A blob being grown or finished.
#[derive(Debug, Clone, Default)]
pub struct Blob {
    chords: Vec<Chord>,
    last_line: usize,
    last_span: (usize, usize),
}

/// Finds saturated blobs line by line, holding only the blobs still open.
#[derive(Debug, Default)]
pub struct BlobTracker {
    open: Vec<Blob>,
    done: Vec<Blob>,
    saturation_dn: u16,
}

fn background(dn: &[u16], s: usize, sat: u16) -> f64 {
    // Median of a few samples beyond the partly lit neighbour, unsaturated only.
    let mut v: Vec<u16> = (s.saturating_sub(4)..(s + 5).min(dn.len())).map(|i| dn[i]).filter(|&d| d < sat).collect();
    v.sort_unstable();
    v.get(v.len() / 2).map(|&d| f64::from(d)).unwrap_or(0.0)
}

impl BlobTracker {
    pub fn new(saturation_dn: u16) -> Self {
        BlobTracker { saturation_dn, ..Default::default() }
    }

    /// Feeds line `line` (tape line index).
    pub fn push(&mut self, line: usize, dn: &[u16]) {
        let sat = self.saturation_dn;
        let mut s = 0;
        let mut runs = Vec::new();
        while s < dn.len() {
            if dn[s] >= sat {
                let a = s;
                while s < dn.len() && dn[s] >= sat {
                    s += 1;
                }
                runs.push((a, s)); // [a, s)
            } else {
                s += 1;
            }
        }
        let cover = |i: Option<usize>, away: isize| -> f64 {
            let Some(i) = i.filter(|&i| i < dn.len()) else { return 1.0 / 3.0 };
            let far = (i as isize + 2 * away).clamp(0, dn.len() as isize - 1) as usize;
            let bg = background(dn, far, sat);
            let f = (f64::from(dn[i]) - bg) / (3.0 * (f64::from(sat) - bg).max(1.0));
            if f > 0.02 {
                -f.min(1.0 / 3.0)
            } else {
                1.0 / 3.0
            }
        };
        let mut still_open = Vec::new();
        let mut taken = vec![false; self.open.len()];
        for &(a, b) in &runs {
            // Chord ends: positive offsets move inwards, negative outwards (lit neighbour).
            let left = a as f64 + cover(a.checked_sub(1), -1);
            let right = b as f64 - cover(Some(b), 1);
            let chord = Chord { line, left, right };
            let hit =
                self.open.iter().enumerate().find(|(k, o)| {
                    !taken[*k] && o.last_line + 1 == line && a < o.last_span.1 + 1 && o.last_span.0 < b + 1
                });
            let mut blob = match hit {
                Some((k, o)) => {
                    taken[k] = true;
                    o.clone()
                }
                None => Blob::default(),
            };
            blob.chords.push(chord);
            blob.last_line = line;
            blob.last_span = (a, b);
            still_open.push(blob);
        }
        for (k, o) in self.open.drain(..).enumerate() {
            if !taken[k] {
                self.done.push(o);
            }
        }
        self.open = still_open;
    }

    /// Closes every blob and returns those at least 2 samples wide that lie whole inside the
    /// swath of `pixels` samples (a disc cut by the swath edge has a biased centroid).
    pub fn finish(&mut self, pixels: usize) -> Vec<Blob> {
        self.done.append(&mut self.open);
        std::mem::take(&mut self.done)
            .into_iter()
            .filter(|b| b.chords.iter().any(|c| c.right - c.left >= 1.3))
            .filter(|b| b.chords.iter().all(|c| c.left > 1.0 && c.right < pixels as f64 - 1.0))
            .collect()
    }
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
}

impl SightingContext<'_> {
    fn stamp_at(&self, line: f64) -> f64 {
        let n = self.stamps_s.len();
        let l0 = (line.floor().max(0.0) as usize).min(n.saturating_sub(2));
        let f = (line - l0 as f64).clamp(0.0, 1.0);
        self.stamps_s[l0] + (self.stamps_s[(l0 + 1).min(n - 1)] - self.stamps_s[l0]) * f
    }

    /// Measures a blob; `None` if it cannot be georeferenced or lies outside the gate.
    pub fn measure(&self, blob: &Blob, row: usize) -> Result<Option<Sighting>, GeorefError> {
        let g = self.georef;
        let mut pts = Vec::new();
        let (mut wsum, mut lsum, mut ssum) = (0.0, 0.0, 0.0);
        for c in &blob.chords {
            let pose = self.poses.pose_at(self.stamps_s[c.line])?;
            for s in [c.left, c.right] {
                let p = g.ground(&g.ray(&pose, s));
                if p.is_hit() {
                    pts.push((p.east_m, p.north_m));
                }
            }
            let w = (c.right - c.left).max(0.0).powi(2);
            wsum += w;
            lsum += w * c.line as f64;
            ssum += w * 0.5 * (c.left + c.right);
        }
        let Some(((east_m, north_m), _r, rms)) = fit_circle(&pts) else { return Ok(None) };
        let Some(sp) = self
            .survey
            .iter()
            .map(|sp| {
                let (e, n) = g.utm.forward(sp.position.lat_deg, sp.position.lon_deg);
                (sp, e, n)
            })
            .min_by(|a, b| (a.1 - east_m).hypot(a.2 - north_m).total_cmp(&(b.1 - east_m).hypot(b.2 - north_m)))
            .filter(|(_, e, n)| (e - east_m).hypot(n - north_m) <= self.gate_m)
        else {
            return Ok(None);
        };
        let (line, sample) = (lsum / wsum.max(1e-12), ssum / wsum.max(1e-12));
        let time_s = self.stamp_at(line);
        let pose = self.poses.pose_at(time_s)?;
        let ray = g.ray(&pose, sample);
        let phi = ray.depression_rad();
        let o = crate::geo::Ecef { x_m: ray.origin_ecef_m.x, y_m: ray.origin_ecef_m.y, z_m: ray.origin_ecef_m.z }
            .to_geodetic();
        let (lat, lon) = g.utm.inverse(east_m, north_m);
        let terrain_m = g.terrain.height_m(lat, lon).unwrap_or(sp.0.position.height_m);
        let h = o.height_m - terrain_m;
        let range_m = crate::navaid::retro::slant_range_m(h, phi)
            .map_err(|e| GeorefError::Invalid { what: "retroreflector range", detail: e.to_string() })?;
        // Centroid standard error from the circle fit, as an angle at the scanner.
        let sigma_centre_m = rms / ((pts.len() as f64 / 2.0).max(1.0)).sqrt();
        let sigma_centroid_rad = sigma_centre_m * phi.sin() / range_m;
        let sigma_phi = sigma_centroid_rad.hypot(pose.sigma_tilt_rad);
        let sigma_h = if self.has_sigmas { pose.sigma_up_m } else { SIGMA_HEIGHT_DEFAULT_M };
        let sigma_range_m = crate::navaid::retro::slant_range_sigma_m(h, phi, sigma_h, sigma_phi.min(1.0))
            .map_err(|e| GeorefError::Invalid { what: "retroreflector range sigma", detail: e.to_string() })?;
        let s_ecef = sp.0.position.to_ecef();
        let survey_range_m = (nalgebra::Vector3::new(s_ecef.x_m, s_ecef.y_m, s_ecef.z_m) - ray.origin_ecef_m).norm();
        Ok(Some(Sighting {
            id: sp.0.id,
            row,
            time_s,
            line,
            sample,
            depression_deg: phi.to_degrees(),
            range_m,
            sigma_range_m,
            east_m,
            north_m,
            residual_e_m: east_m - sp.1,
            residual_n_m: north_m - sp.2,
            survey_range_m,
        }))
    }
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
    fn circle_fit_and_blob_runs() {
        let pts: Vec<(f64, f64)> = (0..8)
            .map(|k| {
                let a = k as f64 * 0.7;
                (10.0 + 1.75 * a.cos(), -5.0 + 1.75 * a.sin())
            })
            .collect();
        let ((x, y), r, rms) = fit_circle(&pts).unwrap();
        assert!((x - 10.0).abs() < 1e-9 && (y + 5.0).abs() < 1e-9 && (r - 1.75).abs() < 1e-9 && rms < 1e-9);
        let mut t = BlobTracker::new(4000);
        let bg = vec![1000u16; 20];
        t.push(0, &bg);
        let mut l = bg.clone();
        l[8..11].fill(4000);
        t.push(1, &l);
        t.push(2, &l);
        t.push(3, &bg);
        let blobs = t.finish(20);
        assert_eq!(blobs.len(), 1);
        assert_eq!(blobs[0].chords.len(), 2);
        // No lit neighbours: the chord is put a third of a sample inside [8, 11).
        assert!((blobs[0].chords[0].left - 8.0 - 1.0 / 3.0).abs() < 1e-12);
    }
}
