//! The line scanner's geometry of the tape contract: pixel angles, rays in the scanner frame,
//! the boresight rotation into the body and the lever arm.
//!
//! Pixel i (0-based, N pixels) looks at θᵢ = (i + 0.5 − N/2)·ifov, θ > 0 to starboard; its ray
//! in the scanner frame (FLU axes) is d_s = (0, −sin θᵢ, −cos θᵢ); body_from_scanner =
//! Rz(yaw)·Ry(pitch)·Rx(roll) of the boresight angles; the scanner origin sits at the lever arm
//! (body FLU) from the IMU point. Must not: know about poses or terrain.

use nalgebra::{Matrix3, Vector3};

use crate::geo::frames::rotation_zyx;
use crate::tape::ScannerConfig;

/// The scanner, with every pixel's ray precomputed in the body frame.
#[derive(Debug, Clone)]
pub struct ScannerGeometry {
    pub pixels: usize,
    pub ifov_rad: f64,
    pub saturation_dn: u16,
    pub body_from_scanner: Matrix3<f64>,
    /// Scanner origin from the IMU point, body FLU, m.
    pub lever_arm_in_body_m: Vector3<f64>,
    /// Unit ray of each pixel in body FLU.
    pub rays_in_body: Vec<Vector3<f64>>,
}

impl ScannerGeometry {
    /// The geometry of the tape's `dovetail.scanner` record.
    pub fn new(c: &ScannerConfig) -> Self {
        let body_from_scanner = rotation_zyx(c.boresight_roll_rad, c.boresight_pitch_rad, c.boresight_yaw_rad);
        let pixels = c.pixels as usize;
        let rays_in_body =
            (0..pixels).map(|i| body_from_scanner * Self::ray_in_scanner(pixels, c.ifov_rad, i as f64 + 0.5)).collect();
        ScannerGeometry {
            pixels,
            ifov_rad: c.ifov_rad,
            saturation_dn: c.saturation_dn,
            body_from_scanner,
            lever_arm_in_body_m: Vector3::from(c.lever_arm_m),
            rays_in_body,
        }
    }

    /// Whether every pixel's ray points below the body's horizontal plane (a line scanner's
    /// swath, |θ| < 90° about a boresight that keeps it looking down).
    pub fn looks_down(&self) -> bool {
        self.rays_in_body.iter().all(|r| r.z < 0.0)
    }

    /// The look angle θ at continuous sample coordinate `sample` (pixel i spans [i, i + 1),
    /// its centre at i + 0.5), rad.
    pub fn theta_rad(&self, sample: f64) -> f64 {
        (sample - self.pixels as f64 / 2.0) * self.ifov_rad
    }

    /// The unit ray in the scanner frame at continuous sample coordinate `sample`.
    pub fn ray_in_scanner(pixels: usize, ifov_rad: f64, sample: f64) -> Vector3<f64> {
        let theta = (sample - pixels as f64 / 2.0) * ifov_rad;
        Vector3::new(0.0, -theta.sin(), -theta.cos())
    }

    /// The unit ray in the body frame at a continuous sample coordinate.
    pub fn ray_in_body(&self, sample: f64) -> Vector3<f64> {
        self.body_from_scanner * Self::ray_in_scanner(self.pixels, self.ifov_rad, sample)
    }

    /// The ray at a continuous sample coordinate tilted forward (along track, about the
    /// scanner's across axis) by `along_rad`: the edges of a sample's along-track footprint
    /// are at ±ifov/2.
    ///
    /// # Units
    /// `along_rad` in radians, positive towards the scanner's +x (forward).
    pub fn ray_in_body_tilted(&self, sample: f64, along_rad: f64) -> Vector3<f64> {
        let theta = self.theta_rad(sample);
        let (sa, ca) = along_rad.sin_cos();
        self.body_from_scanner * Vector3::new(sa, -theta.sin() * ca, -theta.cos() * ca)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> ScannerConfig {
        ScannerConfig {
            pixels: 4,
            ifov_rad: 0.01,
            boresight_roll_rad: 0.0,
            boresight_pitch_rad: 0.0,
            boresight_yaw_rad: 0.0,
            lever_arm_m: [0.5, 0.0, -0.2],
            saturation_dn: 4095,
        }
    }

    #[test]
    fn pixel_angles_and_starboard_sign() {
        let g = ScannerGeometry::new(&config());
        assert!((g.theta_rad(0.5) + 0.015).abs() < 1e-15 && (g.theta_rad(3.5) - 0.015).abs() < 1e-15);
        // θ > 0 looks to starboard: body y (left) component negative.
        assert!(g.rays_in_body[3].y < 0.0 && g.rays_in_body[0].y > 0.0);
        assert!(g.rays_in_body.iter().all(|r| r.z < 0.0 && (r.norm() - 1.0).abs() < 1e-15));
    }

    #[test]
    fn boresight_roll_turns_the_fan() {
        let mut c = config();
        c.boresight_roll_rad = 0.015;
        let g = ScannerGeometry::new(&c);
        // Rx(+0.015) (right side down) turns the starboard ray of θ = +0.015 onto body down.
        let r = g.rays_in_body[3];
        assert!((r - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12, "{r:?}");
    }
}
