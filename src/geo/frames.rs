//! One home for frames: every rotation between the frames dovetail uses, the Euler angles of
//! the outputs contract, the WGS-84 radii of curvature and metres per radian, and normal
//! gravity. Every stage calls these; none writes its own.
//!
//! # Frames
//! - **ECEF**: WGS-84 Earth-centred, Earth-fixed, metres.
//! - **ENU**: local-level east, north, up at a point (REP-103; the tape's navigation frame).
//! - **NED**: local-level north, east, down (the outputs contract's Euler angles and SBET).
//! - **FLU**: body x forward, y left, z up (the tape's body frame, REP-103).
//! - **FRD**: body x forward, y right, z down (the outputs contract's body frame).
//!
//! Rotations are named `b_from_a`: `ned_from_enu() * v_in_enu` is `v_in_ned`. The two axis
//! changes are involutions: [`ned_from_enu`] and [`enu_from_ned`] are the same matrix, as are
//! [`frd_from_flu`] and [`flu_from_frd`]; both names exist so that compositions read right.
//! The ECEF ↔ ENU rotation is orthonormal: [`enu_from_ecef`] is the transpose of
//! [`ecef_from_enu`] (no inverse is formed).
//!
//! # Euler angles (outputs contract)
//! Aerospace Z-Y-X angles of body FRD relative to NED: R_ned_from_frd = Rz(heading) ·
//! Ry(pitch) · Rx(roll); heading clockwise from true north in [0, 360°), pitch nose up
//! positive, roll right wing down positive. From the tape's attitude (enu_from_flu):
//! R_ned_from_frd = R_ned_from_enu · R_enu_from_flu · R_flu_from_frd ([`ned_from_frd`]).
//!
//! # Variants kept for byte-identical outputs
//! Several stages computed the same quantity with a different order of floating-point
//! operations; the outputs (tapes, truth tables, trajectories, rasters) are hashed byte for
//! byte, so each order is kept here under its own name rather than merged:
//! - Euler ↔ rotation: [`enu_from_flu_of_euler_rad`] (nalgebra's closed-form
//!   `Rotation3::from_euler_angles`, the smoother's truth comparison) and
//!   [`quat_enu_from_flu_of_euler_deg`] (the product Rz·Ry·Rx of [`rotation_zyx`], georef's
//!   pose source); back: [`euler_rad_of_enu_from_flu`] and [`euler_deg_of_enu_from_flu`]
//!   (atan2/asin of the matrix, the smoother's corrected attitude and the simulator's truth;
//!   they differ only in where the heading is wrapped, in radians or in degrees) and
//!   [`euler_deg_of_quat_enu_from_flu`] (nalgebra's `euler_angles`, which divides by
//!   cos(pitch) first; georeferencing).
//! - Radii of curvature: [`radii_of_curvature_m`] (M = a(1−e²)/(W²·W), W² = 1 − e² sin²φ;
//!   the strapdown navigator and the flat-patch model), [`radii_of_curvature_powf_m`]
//!   (M = a(1−e²)/(W²)^1.5; the simulator's truth motion and scene) and [`metres_per_rad`]
//!   (M = a(1−e²)/(W·W·W) with W = √(1 − e² sin²φ); the smoother). They agree to a few
//!   parts in 10¹⁶; the tests check it.
//!
//! Must not: convert without naming both frames, take angles without saying their unit, or
//! form an explicit inverse.

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

use super::{WGS84_A_M, WGS84_F};

/// WGS-84 first eccentricity squared, e² = f(2 − f).
pub const WGS84_E2: f64 = WGS84_F * (2.0 - WGS84_F);

// --- Axis changes -------------------------------------------------------------------------

/// R_ned_from_enu: swaps east and north, negates up. Its own inverse ([`enu_from_ned`]).
pub fn ned_from_enu() -> Matrix3<f64> {
    Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0)
}

/// R_enu_from_ned: the same matrix as [`ned_from_enu`].
pub fn enu_from_ned() -> Matrix3<f64> {
    ned_from_enu()
}

/// R_frd_from_flu = diag(1, −1, −1). Its own inverse ([`flu_from_frd`]).
pub fn frd_from_flu() -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0))
}

/// R_flu_from_frd: the same matrix as [`frd_from_flu`].
pub fn flu_from_frd() -> Matrix3<f64> {
    frd_from_flu()
}

/// A body vector given in FLU, in FRD axes (x, −y, −z); exact.
pub fn frd_of_flu(v_in_flu: [f64; 3]) -> [f64; 3] {
    [v_in_flu[0], -v_in_flu[1], -v_in_flu[2]]
}

/// A local-level vector given in ENU, in NED axes (north, east, −up); exact.
pub fn ned_of_enu(v_in_enu: [f64; 3]) -> [f64; 3] {
    [v_in_enu[1], v_in_enu[0], -v_in_enu[2]]
}

/// R_ecef_from_enu at geodetic latitude and longitude: its columns are the local east, north
/// and up unit vectors in ECEF.
///
/// # Units
/// Radians.
pub fn ecef_from_enu(lat_rad: f64, lon_rad: f64) -> Matrix3<f64> {
    let (sl, cl) = lat_rad.sin_cos();
    let (so, co) = lon_rad.sin_cos();
    Matrix3::new(-so, -sl * co, cl * co, co, -sl * so, cl * so, 0.0, cl, sl)
}

/// R_enu_from_ecef at geodetic latitude and longitude: the transpose of [`ecef_from_enu`].
///
/// # Units
/// Radians.
pub fn enu_from_ecef(lat_rad: f64, lon_rad: f64) -> Matrix3<f64> {
    ecef_from_enu(lat_rad, lon_rad).transpose()
}

// --- Quaternions and Euler angles ---------------------------------------------------------

/// The unit quaternion of a tape's `(x, y, z, w)` array (`geometry_msgs/Quaternion` order),
/// normalized.
pub fn quat_from_xyzw([x, y, z, w]: [f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z))
}

/// The `(x, y, z, w)` array of a unit quaternion (the tape's order).
pub fn xyzw_of_quat(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.i, q.j, q.k, q.w]
}

/// Rz(yaw) · Ry(pitch) · Rx(roll), as a product of the three elementary rotations: the Z-Y-X
/// composition of the trajectory's Euler angles and of the tape contract's scanner boresight.
///
/// # Units
/// Radians.
pub fn rotation_zyx(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> Matrix3<f64> {
    let (sr, cr) = roll_rad.sin_cos();
    let (sp, cp) = pitch_rad.sin_cos();
    let (sy, cy) = yaw_rad.sin_cos();
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr);
    let ry = Matrix3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
    let rz = Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
    rz * ry * rx
}

/// R_ned_from_frd of a body attitude enu_from_flu (module doc): the matrix the contract's
/// Euler angles describe.
pub fn ned_from_frd(enu_from_flu: &Matrix3<f64>) -> Matrix3<f64> {
    ned_from_enu() * enu_from_flu * flu_from_frd()
}

/// Roll, pitch and heading of R_ned_from_frd by atan2 and asin, heading in (−π, π].
fn zyx_angles_rad(c: &Matrix3<f64>) -> [f64; 3] {
    let heading = c[(1, 0)].atan2(c[(0, 0)]);
    let pitch = (-c[(2, 0)]).clamp(-1.0, 1.0).asin();
    let roll = c[(2, 1)].atan2(c[(2, 2)]);
    [roll, pitch, heading]
}

/// The contract's roll, pitch and heading of an attitude enu_from_flu, heading in [0, 2π).
///
/// # Units
/// Radians.
pub fn euler_rad_of_enu_from_flu(enu_from_flu: &Matrix3<f64>) -> [f64; 3] {
    let [roll, pitch, heading] = zyx_angles_rad(&ned_from_frd(enu_from_flu));
    [roll, pitch, heading.rem_euclid(std::f64::consts::TAU)]
}

/// The contract's roll, pitch and heading of an attitude enu_from_flu: the angles of
/// [`euler_rad_of_enu_from_flu`] converted to degrees before the heading is wrapped into
/// [0, 360) (the simulator's truth table).
///
/// # Units
/// Degrees.
pub fn euler_deg_of_enu_from_flu(enu_from_flu: &Matrix3<f64>) -> (f64, f64, f64) {
    let [roll, pitch, heading] = zyx_angles_rad(&ned_from_frd(enu_from_flu)).map(f64::to_degrees);
    let heading = if heading < 0.0 { heading + 360.0 } else { heading };
    (roll, pitch, if heading >= 360.0 { 0.0 } else { heading })
}

/// The attitude enu_from_flu of the contract's roll, pitch and heading, through nalgebra's
/// closed-form `Rotation3::from_euler_angles` — the inverse of [`euler_rad_of_enu_from_flu`].
///
/// # Units
/// Radians.
pub fn enu_from_flu_of_euler_rad(roll_rad: f64, pitch_rad: f64, heading_rad: f64) -> Matrix3<f64> {
    let ned_from_frd = Rotation3::from_euler_angles(roll_rad, pitch_rad, heading_rad).into_inner();
    enu_from_ned() * ned_from_frd * frd_from_flu()
}

/// The attitude enu_from_flu, as a unit quaternion, of the contract's roll, pitch and heading
/// through the product of [`rotation_zyx`] (georeferencing's pose source).
///
/// # Units
/// Degrees: roll right wing down positive, pitch nose up positive, heading clockwise from
/// true north.
pub fn quat_enu_from_flu_of_euler_deg(roll_deg: f64, pitch_deg: f64, heading_deg: f64) -> UnitQuaternion<f64> {
    let ned_from_frd = rotation_zyx(roll_deg.to_radians(), pitch_deg.to_radians(), heading_deg.to_radians());
    let m = enu_from_ned() * ned_from_frd * frd_from_flu();
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

/// The contract's roll, pitch and heading (heading in [0, 360)) of a unit quaternion
/// enu_from_flu, through nalgebra's `Rotation3::euler_angles` — the inverse of
/// [`quat_enu_from_flu_of_euler_deg`].
///
/// # Units
/// Degrees.
pub fn euler_deg_of_quat_enu_from_flu(enu_from_flu: &UnitQuaternion<f64>) -> (f64, f64, f64) {
    let m = ned_from_frd(enu_from_flu.to_rotation_matrix().matrix());
    let (roll, pitch, yaw) = Rotation3::from_matrix_unchecked(m).euler_angles();
    let heading = yaw.to_degrees().rem_euclid(360.0);
    (roll.to_degrees(), pitch.to_degrees(), if heading >= 360.0 { 0.0 } else { heading })
}

/// A horizontal direction as a unit vector (east, north) from a heading; cardinal headings
/// give exact axes.
///
/// # Units
/// `heading_deg`: degrees clockwise from true north.
pub fn unit_from_heading(heading_deg: f64) -> (f64, f64) {
    let (sin, cos) = heading_deg.to_radians().sin_cos();
    // cos(90°) evaluates to 6e-17, not 0: snap such residues so that cardinal rows lie
    // exactly on the axes.
    let snap = |x: f64| if x.abs() < 1e-15 { 0.0 } else { x };
    (snap(sin), snap(cos))
}

/// The heading of the horizontal vector (`east_m`, `north_m`) in degrees clockwise from
/// true north, in [0, 360).
pub fn heading_deg_of(east_m: f64, north_m: f64) -> f64 {
    let h = east_m.atan2(north_m).to_degrees();
    if h < 0.0 {
        h + 360.0
    } else {
        h
    }
}

// --- WGS-84 radii, metres per radian, gravity ----------------------------------------------

/// The WGS-84 radii of curvature at a latitude, on the ellipsoid (height 0), m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Radii {
    /// M: the meridian (north–south) radius.
    pub meridian_m: f64,
    /// N: the prime-vertical (east–west) radius.
    pub prime_vertical_m: f64,
}

impl Radii {
    /// (M + h, N + h): the radii at height `height_m`, north then east, m.
    pub fn north_east_m(&self, height_m: f64) -> (f64, f64) {
        (self.meridian_m + height_m, self.prime_vertical_m + height_m)
    }
}

/// The radii of curvature as M = a(1−e²)/(W²·√W²), N = a/√W², W² = 1 − e² sin²φ (the
/// strapdown navigator, the flat-patch model).
///
/// # Units
/// `lat_rad`: geodetic latitude, radians.
pub fn radii_of_curvature_m(lat_rad: f64) -> Radii {
    let den = 1.0 - WGS84_E2 * lat_rad.sin().powi(2);
    Radii { meridian_m: WGS84_A_M * (1.0 - WGS84_E2) / (den * den.sqrt()), prime_vertical_m: WGS84_A_M / den.sqrt() }
}

/// The radii of curvature as M = a(1−e²)/(W²)^1.5, N = a/√W² (the simulator's truth motion
/// and scene; see the module doc for why this variant is kept).
///
/// # Units
/// `lat_rad`: geodetic latitude, radians.
pub fn radii_of_curvature_powf_m(lat_rad: f64) -> Radii {
    let den = 1.0 - WGS84_E2 * lat_rad.sin().powi(2);
    Radii { meridian_m: WGS84_A_M * (1.0 - WGS84_E2) / den.powf(1.5), prime_vertical_m: WGS84_A_M / den.sqrt() }
}

/// Metres per radian of latitude and of longitude at a point: (M + h, (N + h) cos φ), with
/// M = a(1−e²)/W³, N = a/W, W = √(1 − e² sin²φ) (the smoother's).
///
/// # Units
/// `lat_rad` radians, `height_m` ellipsoidal height in metres; returns metres per radian.
pub fn metres_per_rad(lat_rad: f64, height_m: f64) -> (f64, f64) {
    let s = lat_rad.sin();
    let w = (1.0 - WGS84_E2 * s * s).sqrt();
    let m = WGS84_A_M * (1.0 - WGS84_E2) / (w * w * w) + height_m;
    let n = WGS84_A_M / w + height_m;
    (m, n * lat_rad.cos())
}

/// Metres per radian of latitude and of longitude on a sphere of radius `radius_m`:
/// (R + h, (R + h) cos φ) — the LASERNAV II error model's spherical Earth.
///
/// # Units
/// `radius_m`, `height_m` metres; `lat_rad` radians.
pub fn metres_per_rad_on_sphere(radius_m: f64, lat_rad: f64, height_m: f64) -> (f64, f64) {
    let r = radius_m + height_m;
    (r, r * lat_rad.cos())
}

/// Normal gravity (Somigliana, WGS-84, with the second-order free-air term), m/s², pointing
/// down along the ellipsoid normal.
///
/// # Units
/// `lat_rad`: geodetic latitude, radians; `height_m`: ellipsoidal height, metres.
pub fn normal_gravity_mps2(lat_rad: f64, height_m: f64) -> f64 {
    let s2 = lat_rad.sin().powi(2);
    let g0 = 9.780_325_335_9 * (1.0 + 0.001_931_852_652_41 * s2) / (1.0 - 0.006_694_379_990_13 * s2).sqrt();
    let m = 0.003_449_786_506_84;
    g0 * (1.0 - 2.0 / WGS84_A_M * (1.0 + WGS84_F + m - 2.0 * WGS84_F * s2) * height_m
        + 3.0 * height_m * height_m / (WGS84_A_M * WGS84_A_M))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn level_north_and_east() {
        let q = quat_enu_from_flu_of_euler_deg(0.0, 0.0, 0.0);
        assert!((q * Vector3::x() - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-15);
        assert!((q * Vector3::y() - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-15);
        assert!((q * Vector3::z() - Vector3::z()).norm() < 1e-15);
        let q = quat_enu_from_flu_of_euler_deg(0.0, 0.0, 90.0);
        assert!((q * Vector3::x() - Vector3::x()).norm() < 1e-15, "heading 90° flies east");
        assert!((q * Vector3::y() - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-15, "left is north");
        let m = enu_from_flu_of_euler_rad(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        assert!((m * Vector3::x() - Vector3::x()).norm() < 1e-15);
    }

    #[test]
    fn signs_of_roll_and_pitch() {
        // Nose up: body x gains an up component; right wing down: body y (left wing) goes up.
        assert!((quat_enu_from_flu_of_euler_deg(0.0, 10.0, 0.0) * Vector3::x()).z > 0.17);
        assert!((quat_enu_from_flu_of_euler_deg(10.0, 0.0, 0.0) * Vector3::y()).z > 0.17);
        assert!((enu_from_flu_of_euler_rad(0.0, 0.1, 0.0) * Vector3::x()).z > 0.0);
        assert!((enu_from_flu_of_euler_rad(0.1, 0.0, 0.0) * Vector3::y()).z > 0.0);
    }

    #[test]
    fn variants_agree() {
        for &(r, p, h) in &[(1.0, 2.0, 3.0), (-25.0, 8.0, 359.5), (40.0, -30.0, 181.0), (0.0, 0.0, 270.0)] {
            let q = quat_enu_from_flu_of_euler_deg(r, p, h);
            let m = enu_from_flu_of_euler_rad(f64::to_radians(r), f64::to_radians(p), f64::to_radians(h));
            assert!((q.to_rotation_matrix().matrix() - m).norm() < 1e-14);
            let (r1, p1, h1) = euler_deg_of_enu_from_flu(&m);
            let (r2, p2, h2) = euler_deg_of_quat_enu_from_flu(&q);
            let [r3, p3, h3] = euler_rad_of_enu_from_flu(&m).map(f64::to_degrees);
            for (a, b) in [(r1, r), (p1, p), (h1, h), (r2, r), (p2, p), (h2, h), (r3, r), (p3, p), (h3, h)] {
                assert!((a - b).abs() < 1e-10, "{a} {b}");
            }
        }
        for lat_deg in [-89.0, -45.0, 0.0, 12.5, 32.8, 60.0, 89.9] {
            let lat = f64::to_radians(lat_deg);
            let (a, b) = (radii_of_curvature_m(lat), radii_of_curvature_powf_m(lat));
            let (m, n_cos) = metres_per_rad(lat, 100.0);
            assert!((a.meridian_m - b.meridian_m).abs() < 1e-8 && a.prime_vertical_m == b.prime_vertical_m);
            assert!((a.meridian_m + 100.0 - m).abs() < 1e-8);
            assert!(((a.prime_vertical_m + 100.0) * lat.cos() - n_cos).abs() < 1e-8);
        }
    }

    #[test]
    fn radii_at_the_equator_and_pole() {
        let eq = radii_of_curvature_m(0.0);
        assert!((eq.prime_vertical_m - WGS84_A_M).abs() < 1e-9);
        assert!((eq.meridian_m - 6_335_439.327).abs() < 1e-3);
        let pole = radii_of_curvature_m(std::f64::consts::FRAC_PI_2);
        assert!((pole.meridian_m - pole.prime_vertical_m).abs() < 1e-6);
        assert!((pole.meridian_m - 6_399_593.626).abs() < 1e-3);
    }

    #[test]
    fn gravity_matches_somigliana() {
        assert!((normal_gravity_mps2(0.0, 0.0) - 9.780_325_335_9).abs() < 1e-12);
        assert!((normal_gravity_mps2(std::f64::consts::FRAC_PI_2, 0.0) - 9.832_184_937_8).abs() < 1e-9);
        assert!((normal_gravity_mps2(0.7, 0.0) - normal_gravity_mps2(0.7, 1000.0) - 3.08e-3).abs() < 2e-5);
    }

    #[test]
    fn axis_changes() {
        assert_eq!(ned_from_enu() * ned_from_enu(), Matrix3::identity());
        assert_eq!(frd_from_flu() * flu_from_frd(), Matrix3::identity());
        assert_eq!(ned_of_enu([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0]);
        assert_eq!(frd_of_flu([1.0, 2.0, 3.0]), [1.0, -2.0, -3.0]);
        let r = ecef_from_enu(0.3, -1.2);
        assert!((r * enu_from_ecef(0.3, -1.2) - Matrix3::identity()).norm() < 1e-15);
        assert!((r.determinant() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn headings() {
        assert_eq!(unit_from_heading(90.0), (1.0, 0.0));
        assert_eq!(unit_from_heading(180.0), (0.0, -1.0));
        assert!((heading_deg_of(-1.0, 0.0) - 270.0).abs() < 1e-12);
        assert!((heading_deg_of(0.0, 1.0)).abs() < 1e-12);
        assert!((heading_deg_of(1.0, -1.0) - 135.0).abs() < 1e-12);
    }
}
