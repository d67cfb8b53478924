//! Retroreflector sightings as fixes for the smoother (`--aid retro`, issue 7).
//!
//! A sighting says: at stamp t the scanner saw the surveyed point S along the ray of its
//! (fractional) sample. With the INS point P, the attitude C = enu_from_body, the scanner's
//! lever arm ℓ and the unit ray r of the sample (body FLU), the scanner origin is
//! O = P + C·ℓ and the ray u = C·r (ENU). Followed from O to S's height, the ray meets the
//! ground at g = O + s·u, s = −(O − S)_U / u_U (the slant range R = h csc φ, h the origin's
//! height above S, φ the depression); the IMU position that sighting implies is
//! S − s·u − C·ℓ — a position fix with lever arm L = C·ℓ + s·u.
//!
//! The range is h csc φ with h the INS's own height, so along the ray the fix repeats the
//! state instead of measuring it: counting σ_R (the csc/cot model) as independent noise
//! along the ray would count the INS height twice. The measurement is therefore the fix seen
//! where it is independent: the ground point g − S, north and east (m), which is the 3-D
//! fix error z₃ = δP + L × ψ moved along the ray to S's height,
//! δg = M z₃ with M = I − u e_Uᵀ / u_U. The height still enters — through M, a height error
//! moves the ground point by cot φ along the ray's azimuth, which is the csc/cot range error
//! — but as a function of the state, with its own σ. Noise: the sighting's ground σ east and
//! north (the disc fit and the centroid's angular resolution, `georef::retro`) and the
//! survey's σ moved by the same M (a vertical survey error moves g by cot φ).
//! Frames: local ENU at S (a flat-Earth patch: over the ≤ 200 m from nadir to a sighting the
//! curvature is a few mm), errors computed minus true as everywhere in the smoother.
//! Must not: read a tape or detect sightings (that is `georef::retro`).

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use crate::time::UtcNs;

use super::model::{position_and_lever_rows, Measurement, NodePoint};
use crate::geo::metres_per_rad;

/// One retroreflector sighting as the filter takes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RetroFix {
    pub t: UtcNs,
    /// Survey id of the retroreflector.
    pub id: i64,
    /// The surveyed point: latitude, longitude (rad), ellipsoidal height (m).
    pub survey_lat_rad: f64,
    pub survey_lon_rad: f64,
    pub survey_height_m: f64,
    pub survey_sigma_horizontal_m: f64,
    pub survey_sigma_vertical_m: f64,
    /// Unit ray of the sighting's sample, body FLU.
    pub ray_flu: [f64; 3],
    /// Scanner origin from the IMU point, body FLU, m.
    pub scanner_lever_arm_flu_m: [f64; 3],
    /// 1σ of the sighted centre on the ground (image measurement only), east and north, m.
    pub sigma_ground_en_m: [f64; 2],
}

/// Steepest ray the model takes: u_U must be below −0.05 (depression ≥ 2.9°).
const MIN_DOWN: f64 = 0.05;

/// The measurement of `fix` at node point `p`: rows north, east (m). `None` when the ray does
/// not point down.
pub fn measurement(p: &NodePoint, fix: &RetroFix, n: usize) -> Option<Measurement> {
    let (m_lat, m_lon) = metres_per_rad(p.nav.lat_rad, p.nav.height_m);
    let c = &p.enu_from_flu;
    let a_enu_m = c * Vector3::from(fix.scanner_lever_arm_flu_m);
    let u_enu = c * Vector3::from(fix.ray_flu).normalize();
    if !(u_enu.z < -MIN_DOWN) {
        return None;
    }
    let imu_from_survey_enu_m = Vector3::new(
        (p.nav.lon_rad - fix.survey_lon_rad) * m_lon,
        (p.nav.lat_rad - fix.survey_lat_rad) * m_lat,
        p.nav.height_m - fix.survey_height_m,
    );
    let origin_enu_m = imu_from_survey_enu_m + a_enu_m;
    let slant_m = -origin_enu_m.z / u_enu.z;
    let ground_enu_m = origin_enu_m + u_enu * slant_m;
    let lever_enu_m = a_enu_m + u_enu * slant_m;
    // z₃ = δP + L × ψ, rows E, N, U.
    let mut h3 = DMatrix::zeros(3, n);
    position_and_lever_rows(&mut h3, [1, 0, 2], (m_lat, m_lon), &lever_enu_m);
    // M = I − u e_Uᵀ / u_U: along the ray onto S's height.
    let mut m = Matrix3::identity();
    for i in 0..3 {
        m[(i, 2)] -= u_enu[i] / u_enu.z;
    }
    // Rows north, east of M (ENU indices 1, 0).
    let m_ne = DMatrix::from_fn(2, 3, |i, j| m[([1usize, 0][i], j)]);
    let h = crate::kf::linalg::mul(&m_ne, &h3);
    let (sh, sv) = (fix.survey_sigma_horizontal_m, fix.survey_sigma_vertical_m);
    let survey = DMatrix::from_diagonal(&DVector::from_row_slice(&[sh * sh, sh * sh, sv * sv]));
    let mut r = crate::kf::linalg::mul(&m_ne, &crate::kf::linalg::mul_adj(&survey, &m_ne));
    let [se, sn] = fix.sigma_ground_en_m;
    r[(0, 0)] += sn * sn;
    r[(1, 1)] += se * se;
    crate::kf::linalg::hermitian_part_in_place(&mut r);
    let z = DVector::from_row_slice(&[ground_enu_m.y, ground_enu_m.x]);
    Some(Measurement { h, r, z })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ins::extended::NavPoint3;
    use crate::ins::state::{HEIGHT, PSI_E};
    use crate::smooth::model::N;

    fn point(lat: f64, lon: f64, h: f64, c: Matrix3<f64>) -> NodePoint {
        NodePoint {
            nav: NavPoint3 {
                lat_rad: lat,
                lon_rad: lon,
                height_m: h,
                v_enu_mps: [70.0, 0.0, 0.0],
                f_enu_mps2: [0.0, 0.0, 9.8],
                enu_from_body: Some(c),
            },
            enu_from_flu: c,
            rate_flu_radps: [0.0; 3],
        }
    }

    #[test]
    fn the_ground_point_of_the_true_pose_is_the_survey_and_h_is_its_derivative() {
        // Heading east (body x = E, y = N, z = U), a sample 0.3 rad to starboard (south).
        let c = Matrix3::identity();
        let theta: f64 = 0.3;
        let ray = [0.0, -theta.sin(), -theta.cos()];
        let lever = [0.4, 0.0, -0.3];
        let (lat0, lon0, h0) = (32.8f64.to_radians(), (-106.25f64).to_radians(), 1175.0);
        let (m_lat, m_lon) = metres_per_rad(lat0, h0 + 152.0);
        // The IMU where the ray through the scanner origin meets S exactly.
        let agl = 152.4;
        let origin_from_s = Vector3::new(0.0, agl * theta.tan(), agl); // north of S, above it
        let imu = origin_from_s - Vector3::from(lever);
        let (lat, lon, h) = (lat0 + imu.y / m_lat, lon0 + imu.x / m_lon, h0 + imu.z);
        let fix = RetroFix {
            t: UtcNs(0),
            id: 1,
            survey_lat_rad: lat0,
            survey_lon_rad: lon0,
            survey_height_m: h0,
            survey_sigma_horizontal_m: 0.05,
            survey_sigma_vertical_m: 0.1,
            ray_flu: ray,
            scanner_lever_arm_flu_m: lever,
            sigma_ground_en_m: [0.04, 0.04],
        };
        let m = measurement(&point(lat, lon, h, c), &fix, N).unwrap();
        assert!(m.z.norm() < 2e-4, "{}", m.z);
        // H against finite differences of the ground point: a height error of 1 m moves the
        // ground point by cot φ = tan θ towards the ray's azimuth (south: north row −).
        let dh = measurement(&point(lat, lon, h + 1.0, c), &fix, N).unwrap();
        // (1e-4: the metres per radian change with the height, 1.6e-7 relative over ~50 m.)
        assert!(((dh.z[0] - m.z[0]) - m.h[(0, HEIGHT)]).abs() < 1e-4, "{} vs {}", dh.z[0] - m.z[0], m.h[(0, HEIGHT)]);
        assert!((m.h[(0, HEIGHT)] + theta.tan()).abs() < 1e-9, "{}", m.h[(0, HEIGHT)]);
        // A roll error ψ_E (INS attitude = Rot(−ψ)·true) of 1e-5 rad.
        let psi = 1e-5;
        let c_ins = nalgebra::Rotation3::new(Vector3::new(-psi, 0.0, 0.0)).into_inner() * c;
        let dr = measurement(&point(lat, lon, h, c_ins), &fix, N).unwrap();
        let want = m.h[(0, PSI_E)] * psi;
        // (Second order: R ψ² ≈ 2e-8 m.)
        assert!(
            want.abs() > 1e-3 && ((dr.z[0] - m.z[0]) - want).abs() < 1e-3 * want.abs(),
            "{} vs {want}",
            dr.z[0] - m.z[0]
        );
        // Survey σ: the vertical part moves the ground point by cot φ along the azimuth.
        let want_nn = 0.05f64.powi(2) + (0.1 * theta.tan()).powi(2) + 0.04f64.powi(2);
        assert!((m.r[(0, 0)] - want_nn).abs() < 1e-12);
    }
}
