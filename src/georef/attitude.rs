//! Attitude conventions at the boundary of georeferencing.
//!
//! The trajectory table (outputs.md) gives aerospace Euler angles Z-Y-X of body FRD (x forward,
//! y right, z down) relative to local NED: R_ned_from_frd = Rz(heading)·Ry(pitch)·Rx(roll).
//! The tape and this stage work in body FLU (x forward, y left, z up) and local ENU (REP-103),
//! so
//!
//! ```text
//! R_enu_from_flu = R_enu_from_ned · R_ned_from_frd · R_frd_from_flu,
//! R_enu_from_ned = [[0,1,0],[1,0,0],[0,0,-1]],  R_frd_from_flu = diag(1,-1,-1).
//! ```
//!
//! Level flight heading north gives body x → north, body y (left) → west, body z → up.
//! Interpolation between epochs is done on these unit quaternions (slerp), never on the
//! angles. Must not: interpolate Euler angles, or take degrees without saying so.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion};

fn rx(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}
fn ry(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}
fn rz(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// R_enu_from_ned (an involution: it is also R_ned_from_enu).
pub fn enu_from_ned() -> Matrix3<f64> {
    Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0)
}

/// R_frd_from_flu (also R_flu_from_frd).
pub fn frd_from_flu() -> Matrix3<f64> {
    Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, -1.0, -1.0))
}

/// Rz(yaw)·Ry(pitch)·Rx(roll): the Z-Y-X composition used both by the trajectory's Euler angles
/// and by the scanner boresight of the tape contract.
///
/// # Units
/// Radians.
pub fn zyx(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> Matrix3<f64> {
    rz(yaw_rad) * ry(pitch_rad) * rx(roll_rad)
}

/// The rotation taking body FLU vectors into local ENU, from the trajectory's aerospace angles.
///
/// # Units
/// Degrees: roll right wing down positive, pitch nose up positive, heading clockwise from
/// true north.
pub fn enu_from_body_of_euler(roll_deg: f64, pitch_deg: f64, heading_deg: f64) -> UnitQuaternion<f64> {
    let ned_from_frd = zyx(roll_deg.to_radians(), pitch_deg.to_radians(), heading_deg.to_radians());
    let m = enu_from_ned() * ned_from_frd * frd_from_flu();
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

/// The aerospace angles (roll, pitch, heading in degrees; heading in [0, 360)) of a body-FLU to
/// ENU rotation: the inverse of [`enu_from_body_of_euler`].
pub fn euler_of_enu_from_body(enu_from_body: &UnitQuaternion<f64>) -> (f64, f64, f64) {
    let m = enu_from_ned() * enu_from_body.to_rotation_matrix().matrix() * frd_from_flu();
    let (roll, pitch, yaw) = Rotation3::from_matrix_unchecked(m).euler_angles();
    let heading = yaw.to_degrees().rem_euclid(360.0);
    (roll.to_degrees(), pitch.to_degrees(), if heading >= 360.0 { 0.0 } else { heading })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn level_north_and_east() {
        let q = enu_from_body_of_euler(0.0, 0.0, 0.0);
        assert!((q * Vector3::x() - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-15);
        assert!((q * Vector3::y() - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-15);
        assert!((q * Vector3::z() - Vector3::z()).norm() < 1e-15);
        let q = enu_from_body_of_euler(0.0, 0.0, 90.0);
        assert!((q * Vector3::x() - Vector3::x()).norm() < 1e-15, "heading 90° flies east");
        assert!((q * Vector3::y() - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-15, "left is north");
    }

    #[test]
    fn signs_of_roll_and_pitch() {
        // Nose up: body x gains an up component.
        let q = enu_from_body_of_euler(0.0, 10.0, 0.0);
        assert!((q * Vector3::x()).z > 0.17);
        // Right wing down: body y (left wing) goes up.
        let q = enu_from_body_of_euler(10.0, 0.0, 0.0);
        assert!((q * Vector3::y()).z > 0.17);
    }

    #[test]
    fn round_trip() {
        for &(r, p, h) in &[(1.0, 2.0, 3.0), (-25.0, 8.0, 359.5), (40.0, -30.0, 181.0), (0.0, 0.0, 270.0)] {
            let (r2, p2, h2) = euler_of_enu_from_body(&enu_from_body_of_euler(r, p, h));
            assert!((r2 - r).abs() < 1e-10 && (p2 - p).abs() < 1e-10 && (h2 - h).abs() < 1e-10, "{r2} {p2} {h2}");
        }
    }
}
