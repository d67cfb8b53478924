//! The line scanner: one scan line rendered by casting every sample's ray (the contract's
//! geometry) from the scanner origin through the TRUE pose, boresight and lever arm onto the
//! scene, with sensor noise and 16-bit quantization.
//!
//! Sample i looks at θᵢ = (i + 0.5 − N/2)·ifov, ray d_s = (0, −sin θᵢ, −cos θᵢ) in the scanner
//! frame (FLU), body_from_scanner = Rz(yaw)·Ry(pitch)·Rx(roll), origin = IMU point +
//! R_enu_from_body·lever arm. A sample's DN = dark + (white − dark)·albedo at its ground point,
//! mixed with the retroreflector radiance (`retro_brightness` × saturation) by the fraction
//! of its footprint (across: half-way to the neighbours' ground points; along: range × ifov)
//! a disc covers; then Gaussian read noise, rounding, and clipping to [1, saturation_dn].
//! Must not: use anything but the true pose, or draw noise from a stream shared between lines
//! (each line has its own, so the result does not depend on the thread count).

use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use rand_distr::StandardNormal;

use super::scenario::Scenario;
use super::scene::Scene;
use super::{domain, substream};
use crate::tape::ScannerConfig;

/// The scanner as simulated.
#[derive(Debug, Clone)]
pub struct Scanner {
    pub config: ScannerConfig,
    body_from_scanner: Matrix3<f64>,
    lever_arm_m: Vector3<f64>,
    rays_in_scanner: Vec<Vector3<f64>>,
    noise_dn: f64,
    dark_dn: f64,
    white_dn: f64,
    retro_dn: f64,
}

/// Rz(yaw)·Ry(pitch)·Rx(roll).
pub fn body_from_scanner(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> Matrix3<f64> {
    let (sr, cr) = roll_rad.sin_cos();
    let (sp, cp) = pitch_rad.sin_cos();
    let (sy, cy) = yaw_rad.sin_cos();
    let rz = Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
    let ry = Matrix3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr);
    rz * ry * rx
}

impl Scanner {
    /// The scanner of a scenario.
    pub fn new(s: &Scenario) -> Scanner {
        let c = &s.scanner;
        let config = ScannerConfig {
            pixels: c.pixels,
            ifov_rad: s.ifov_rad,
            boresight_roll_rad: c.boresight_roll_rad,
            boresight_pitch_rad: c.boresight_pitch_rad,
            boresight_yaw_rad: c.boresight_yaw_rad,
            lever_arm_m: c.lever_arm_m,
            saturation_dn: c.saturation_dn,
        };
        let n = c.pixels as f64;
        let rays_in_scanner = (0..c.pixels)
            .map(|i| {
                let theta = (i as f64 + 0.5 - n / 2.0) * s.ifov_rad;
                Vector3::new(0.0, -theta.sin(), -theta.cos())
            })
            .collect();
        Scanner {
            // The true mounting: the recorded boresight plus its error.
            body_from_scanner: body_from_scanner(
                c.boresight_roll_rad + c.boresight_error_rad[0],
                c.boresight_pitch_rad + c.boresight_error_rad[1],
                c.boresight_yaw_rad + c.boresight_error_rad[2],
            ),
            lever_arm_m: Vector3::from(c.lever_arm_m),
            rays_in_scanner,
            noise_dn: c.noise_dn,
            dark_dn: c.dark_dn,
            white_dn: c.white_dn,
            retro_dn: c.retro_brightness * c.saturation_dn as f64,
            config,
        }
    }

    /// Renders line `line_index` seen from the IMU point `imu_tan_m` with attitude
    /// `tan_from_body` (both in the plan's tangent frame).
    pub fn render(
        &self,
        scene: &Scene,
        imu_tan_m: &Vector3<f64>,
        tan_from_body: &Matrix3<f64>,
        seed: u64,
        line_index: u64,
    ) -> Vec<u16> {
        let n = self.rays_in_scanner.len();
        let tan_from_scanner = tan_from_body * self.body_from_scanner;
        let origin = imu_tan_m + tan_from_body * self.lever_arm_m;
        let normal = tan_from_scanner.column(0).into_owned();
        let ifov = self.config.ifov_rad;
        // Ground point and range of every sample (None where the ray misses the ground).
        let hits: Vec<Option<(f64, Vector3<f64>)>> =
            self.rays_in_scanner.iter().map(|d| scene.intersect(&origin, &(tan_from_scanner * d))).collect();
        let centre = hits[n / 2].map(|(_, g)| g).unwrap_or(origin);
        let half_swath = hits.iter().flatten().map(|(_, g)| (g.x - centre.x).hypot(g.y - centre.y)).fold(0.0, f64::max);
        let mut near = Vec::new();
        scene.retros_near(centre.x, centre.y, half_swath + scene.retro_radius_m + 20.0, &mut near);
        let mut rng = substream(seed, domain::SCANNER_NOISE, line_index);
        let sat = self.config.saturation_dn as f64;
        let mut out = Vec::with_capacity(n);
        for i in 0..n {
            let xi: f64 = rng.sample(StandardNormal);
            let Some((range, g)) = hits[i] else {
                out.push(1);
                continue;
            };
            let mut signal = self.dark_dn + (self.white_dn - self.dark_dn) * scene.albedo(g.x, g.y);
            if !near.is_empty() {
                let nb = |j: usize| hits.get(j).copied().flatten().map(|(_, p)| p);
                let (lo, hi) = (nb(i.wrapping_sub(1)).unwrap_or(g), nb(i + 1).unwrap_or(g));
                let span = if i == 0 || i + 1 == n || lo == g || hi == g { 1.0 } else { 0.5 };
                let across = [(hi.x - lo.x) * span, (hi.y - lo.y) * span];
                let d = tan_from_scanner * self.rays_in_scanner[i];
                let k = if d.z.abs() > 1e-9 { normal.z / d.z } else { 0.0 };
                let along = [range * ifov * (normal.x - k * d.x), range * ifov * (normal.y - k * d.y)];
                let reach = 0.5 * (across[0].hypot(across[1]) + along[0].hypot(along[1])) + scene.retro_radius_m;
                for &r in &near {
                    let c = scene.retros_m[r as usize];
                    if (c[0] - g.x).hypot(c[1] - g.y) <= reach {
                        let f = scene.disc_coverage(r, [g.x, g.y], across, along);
                        signal = signal * (1.0 - f) + self.retro_dn * f;
                    }
                }
            }
            let dn = (signal + self.noise_dn * xi).round().clamp(1.0, sat);
            out.push(dn as u16);
        }
        out
    }
}
