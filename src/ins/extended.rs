//! The extended error model for post-processing: the briefing's 12 horizontal states plus the
//! vertical channel — height error δh, vertical velocity error δv_U, vertical accelerometer
//! bias E_U — and a barometric altimeter bias, 16 states ([`super::state`] has the layout).
//!
//! The vertical rows, same conventions as the horizontal ones (computed − true, ENU):
//!
//! ```text
//! δh'   = δv_U
//! δv_U' = (2g/R) δh + E_U − f_N ψ_E + f_E ψ_N + (2Ω cos L + 2 v_E/R) δv_E + (2 v_N/R) δv_N
//! E_U'  = 0
//! b'    = −b/τ + w_b          (first-order Gauss–Markov baro bias, steady σ_b)
//! ```
//!
//! plus the couplings of δh and δv_U into the horizontal rows (R = R₀ + h in δlat', δlon';
//! −(2Ω cos L + v_E/R) δv_U in δv_E', −(v_N/R) δv_U in δv_N'). Unaided, δh has the real pair
//! ±√(2g/R): the vertical channel diverges, which is why it needs baro or GNSS height aiding
//! ([`ExtendedModel::baro_height`], [`ExtendedModel::gnss_height`]). The tape smoother builds
//! F(t) and G·Qc·Gᵀ here and discretizes with `kf::discretize`. Must not: run a filter.

use nalgebra::{DMatrix, DVector, Matrix3};

use super::model::{fill_horizontal, metres_per_rad, FrameRates, NavPoint};
use super::params::LasernavParams;
use super::state::*;
use super::{ErrorModel, InsError, EARTH_RATE_RADPS, GRAVITY_MPS2};

/// A trajectory point with the vertical channel: position, ENU velocity and ENU specific force.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NavPoint3 {
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub height_m: f64,
    pub v_enu_mps: [f64; 3],
    /// Specific force in ENU (≈ [0, 0, +g] at rest).
    pub f_enu_mps2: [f64; 3],
    /// The attitude enu_from_body (body axes forward-left-up) of a strapdown INS. `Some`: the
    /// gyro drifts and accelerometer biases are fixed in the body (states DRIFT_E/N/A and
    /// ACC_E/N/U hold the body x, y, z components) and enter the level-frame rows through this
    /// rotation, so a turn separates a tilt from the bias it was levelled against. `None`: the
    /// briefing's local-level platform (instrument errors fixed in E, N, A).
    pub enu_from_body: Option<Matrix3<f64>>,
}

impl NavPoint3 {
    fn horizontal(&self) -> NavPoint {
        NavPoint {
            lat_rad: self.lat_rad,
            height_m: self.height_m,
            v_east_mps: self.v_enu_mps[0],
            v_north_mps: self.v_enu_mps[1],
            f_east_mps2: self.f_enu_mps2[0],
            f_north_mps2: self.f_enu_mps2[1],
        }
    }
}

/// The level-frame rows (E, N, U) of the velocity errors and of the ψ angles, in state order.
const V_ROWS: [usize; 3] = [VE, VN, VU];
const PSI_ROWS: [usize; 3] = [PSI_E, PSI_N, PSI_A];
/// The instrument-error columns: accelerometer biases and gyro drifts, x (E), y (N), z (A/U).
const ACC_COLS: [usize; 3] = [ACC_E, ACC_N, ACC_U];
const DRIFT_COLS: [usize; 3] = [DRIFT_E, DRIFT_N, DRIFT_A];

/// Vertical-channel figures the LASERNAV II file does not hold (they belong to the aiding).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VerticalConfig {
    /// Vertical accelerometer white noise, m/s/√s (velocity random walk).
    pub vrw_up_mps_per_rs: f64,
    /// Steady-state 1σ of the baro bias, m (the briefing's 20 ft baro uncertainty is 6.1 m).
    pub baro_bias_sigma_m: f64,
    /// Correlation time of the baro bias, s.
    pub baro_bias_tau_s: f64,
    /// Initial 1σ height and vertical velocity errors, m and m/s.
    pub height_p0_m: f64,
    pub v_up_p0_mps: f64,
}

impl Default for VerticalConfig {
    fn default() -> Self {
        VerticalConfig {
            vrw_up_mps_per_rs: 1e-4,
            baro_bias_sigma_m: 20.0 * 0.3048,
            baro_bias_tau_s: 3600.0,
            height_p0_m: 10.0,
            v_up_p0_mps: 0.1,
        }
    }
}

/// The 16-state model.
#[derive(Debug, Clone)]
pub struct ExtendedModel {
    pub horizontal: ErrorModel,
    /// Initial 1σ vertical accelerometer bias, m/s².
    pub acc_bias_up_p0_mps2: f64,
    pub vertical: VerticalConfig,
}

/// Number of noise inputs: ψ_E, ψ_N, ψ_A, δv_U, baro bias.
pub const N_NOISE: usize = 5;

impl ExtendedModel {
    pub fn new(params: &LasernavParams, vertical: VerticalConfig) -> Self {
        ExtendedModel {
            horizontal: ErrorModel::new(params),
            acc_bias_up_p0_mps2: params.acc_bias_p0_mps2()[2],
            vertical,
        }
    }

    /// F (16×16) at a point.
    pub fn f(&self, p: &NavPoint3) -> Result<DMatrix<f64>, InsError> {
        let mut f = DMatrix::zeros(N16, N16);
        fill_horizontal(&mut f, &p.horizontal())?;
        let w = FrameRates::at(&p.horizontal())?;
        let r = w.radius_m;
        let [ve, vn, _] = p.v_enu_mps;
        let [fe, fn_, _] = p.f_enu_mps2;
        let cos_lat = p.lat_rad.cos();
        f[(LAT, HEIGHT)] = -vn / (r * r);
        f[(LON, HEIGHT)] = -ve / (r * r * cos_lat);
        f[(VE, VU)] = -(2.0 * EARTH_RATE_RADPS * cos_lat + ve / r);
        f[(VN, VU)] = -vn / r;
        f[(HEIGHT, VU)] = 1.0;
        f[(VU, HEIGHT)] = 2.0 * GRAVITY_MPS2 / r;
        f[(VU, ACC_U)] = 1.0;
        f[(VU, PSI_E)] = -fn_;
        f[(VU, PSI_N)] = fe;
        f[(VU, VE)] = 2.0 * EARTH_RATE_RADPS * cos_lat + 2.0 * ve / r;
        f[(VU, VN)] = 2.0 * vn / r;
        f[(BARO_BIAS, BARO_BIAS)] = -1.0 / self.vertical.baro_bias_tau_s;
        if let Some(c) = p.enu_from_body {
            for (i, (&v, &psi)) in V_ROWS.iter().zip(&PSI_ROWS).enumerate() {
                for j in 0..3 {
                    f[(v, ACC_COLS[j])] = c[(i, j)];
                    f[(psi, DRIFT_COLS[j])] = c[(i, j)];
                }
            }
        }
        Ok(f)
    }

    /// The initial covariance after a levelling alignment: [`Self::p0`] with the tilts
    /// absorbing the level-frame accelerometer bias at the start (ψ_E = ψ⁰_E − b_N/g,
    /// ψ_N = ψ⁰_N + b_E/g, b = the bias in E, N at the attitude `p.enu_from_body`), so that
    /// δv' = 0 when the flight begins: the INS cannot tell a tilt from a bias while it
    /// stands, and an alignment leaves exactly that correlation.
    pub fn p0_levelled(
        &self,
        p: &NavPoint3,
        position_m: f64,
        velocity_mps: f64,
        tilt_rad: f64,
        azimuth_rad: f64,
    ) -> DMatrix<f64> {
        let independent = self.p0(p.lat_rad, position_m, velocity_mps, tilt_rad, azimuth_rad);
        let c = p.enu_from_body.unwrap_or_else(Matrix3::identity);
        let mut t = DMatrix::identity(N16, N16);
        for j in 0..3 {
            t[(PSI_E, ACC_COLS[j])] = -c[(1, j)] / GRAVITY_MPS2;
            t[(PSI_N, ACC_COLS[j])] = c[(0, j)] / GRAVITY_MPS2;
        }
        let p = &t * independent * t.transpose();
        (&p + p.transpose()) * 0.5
    }

    /// Noise input G (16×5) and intensity Qc (5×5): angle random walk on ψ, vertical
    /// velocity random walk, and the baro bias's driving noise 2σ_b²/τ.
    pub fn noise(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        let mut g = DMatrix::zeros(N16, N_NOISE);
        for (k, i) in [PSI_E, PSI_N, PSI_A, VU, BARO_BIAS].into_iter().enumerate() {
            g[(i, k)] = 1.0;
        }
        let a = self.horizontal.arw_rad_per_rs;
        let v = &self.vertical;
        let q = [
            a[0] * a[0],
            a[1] * a[1],
            a[2] * a[2],
            v.vrw_up_mps_per_rs.powi(2),
            2.0 * v.baro_bias_sigma_m.powi(2) / v.baro_bias_tau_s,
        ];
        (g, DMatrix::from_diagonal(&DVector::from_row_slice(&q)))
    }

    /// G·Qc·Gᵀ (16×16), the continuous process-noise covariance.
    pub fn process_noise(&self) -> DMatrix<f64> {
        let (g, qc) = self.noise();
        crate::kf::linalg::congruence(&g, &qc)
    }

    /// Initial covariance after an alignment that left the given horizontal position (m),
    /// velocity (m/s) and misalignment (rad: level, azimuth) uncertainties, at `lat_rad`.
    pub fn p0(
        &self,
        lat_rad: f64,
        position_m: f64,
        velocity_mps: f64,
        tilt_rad: f64,
        azimuth_rad: f64,
    ) -> DMatrix<f64> {
        let (m_lat, m_lon) = metres_per_rad(lat_rad, 0.0);
        let mut p = DMatrix::zeros(N16, N16);
        p.view_mut((0, 0), (N12, N12)).copy_from(&self.horizontal.instrument_p0());
        let diag = [
            (LAT, position_m / m_lat),
            (LON, position_m / m_lon),
            (VN, velocity_mps),
            (VE, velocity_mps),
            (PSI_E, tilt_rad),
            (PSI_N, tilt_rad),
            (PSI_A, azimuth_rad),
            (HEIGHT, self.vertical.height_p0_m),
            (VU, self.vertical.v_up_p0_mps),
            (ACC_U, self.acc_bias_up_p0_mps2),
            (BARO_BIAS, self.vertical.baro_bias_sigma_m),
        ];
        for (i, s) in diag {
            p[(i, i)] = s * s;
        }
        p
    }

    /// Baro height aiding: z = h_INS − h_baro = δh − b, with white noise σ (m). Returns (H, R).
    pub fn baro_height(&self, sigma_m: f64) -> (DMatrix<f64>, DMatrix<f64>) {
        let mut h = DMatrix::zeros(1, N16);
        h[(0, HEIGHT)] = 1.0;
        h[(0, BARO_BIAS)] = -1.0;
        (h, DMatrix::from_element(1, 1, sigma_m * sigma_m))
    }

    /// GNSS height aiding: z = h_INS − h_GNSS = δh. Returns (H, R).
    pub fn gnss_height(&self, sigma_m: f64) -> (DMatrix<f64>, DMatrix<f64>) {
        let mut h = DMatrix::zeros(1, N16);
        h[(0, HEIGHT)] = 1.0;
        (h, DMatrix::from_element(1, 1, sigma_m * sigma_m))
    }

    /// GNSS 3-D position aiding in metres, rows (north, east, up), isotropic horizontal σ and
    /// vertical σ (m), at the point's latitude and height. Returns (H, R).
    pub fn gnss_position(
        &self,
        p: &NavPoint3,
        sigma_horizontal_m: f64,
        sigma_up_m: f64,
    ) -> (DMatrix<f64>, DMatrix<f64>) {
        let (m_lat, m_lon) = metres_per_rad(p.lat_rad, p.height_m);
        let mut h = DMatrix::zeros(3, N16);
        h[(0, LAT)] = m_lat;
        h[(1, LON)] = m_lon;
        h[(2, HEIGHT)] = 1.0;
        let r = DMatrix::from_diagonal(&DVector::from_row_slice(&[
            sigma_horizontal_m.powi(2),
            sigma_horizontal_m.powi(2),
            sigma_up_m.powi(2),
        ]));
        (h, r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ins::modes::summarize;

    #[test]
    fn vertical_channel_diverges_unaided_and_horizontal_block_is_the_12_state_model() {
        let params = LasernavParams::builtin();
        let m = ExtendedModel::new(&params, VerticalConfig::default());
        let p = NavPoint3 { lat_rad: 0.6, f_enu_mps2: [0.0, 0.0, GRAVITY_MPS2], ..Default::default() };
        let f = m.f(&p).unwrap();
        let f12 = ErrorModel::new(&params).f(&p.horizontal()).unwrap();
        assert_eq!(f.view((0, 0), (N12, N12)).clone_owned(), f12);
        // The vertical pair ≈ ±√(2g/R) = ±1.751e-3 s⁻¹ (the Coriolis coupling to δv_E shifts it by < 1%).
        let s = summarize(&f);
        let want = (2.0 * GRAVITY_MPS2 / crate::ins::EARTH_RADIUS_M).sqrt();
        assert!((s.max_real_per_s - want).abs() < 0.01 * want, "{}", s.max_real_per_s);
        let q = m.process_noise();
        assert_eq!(q.shape(), (N16, N16));
        assert!(q[(BARO_BIAS, BARO_BIAS)] > 0.0);
    }
}
