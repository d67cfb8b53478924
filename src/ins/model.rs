//! The briefing's 12-state linearized error model, F(t) built from latitude, velocity and
//! specific force at one trajectory point, with its noise input and initial covariance.
//!
//! With R = R₀ + h, ω the rate of the true local-level frame (ω_E = −v_N/R,
//! ω_N = Ω cos L + v_E/R, ω_A = Ω sin L + v_E tan L / R, the briefing's ω_A = ω_N tan L) and
//! c = ω_A + Ω sin L the Coriolis-plus-transport coefficient:
//!
//! ```text
//! δlat' = δv_N / R
//! δlon' = δv_E / (R cos L) + v_E tan L sec L / R · δlat
//! δv_N' = +g ψ_E − f_E ψ_A + E_N − c δv_E − v_E δc
//! δv_E' = −g ψ_N + f_N ψ_A + E_E + c δv_N + v_N δc,   δc = (2Ω cos L + v_E sec²L / R) δlat + tan L / R · δv_E
//! ψ_E'  = −ω_N ψ_A + ω_A ψ_N + D_E + δω_E,            δω_E = −δv_N / R
//! ψ_N'  = −ω_A ψ_E + ω_E ψ_A + D_N + δω_N,            δω_N = −Ω sin L δlat + δv_E / R
//! ψ_A'  = +ω_N ψ_E − ω_E ψ_N + D_A + δω_A,            δω_A = (Ω cos L + v_E sec²L / R) δlat + tan L / R · δv_E
//! D' = E' = 0
//! ```
//!
//! The ψ rows are the briefing's with its torquing terms T_i − ω_i read as δω_i (the platform is
//! torqued at the *computed* rate). Two of the briefing's signs are not used as printed — its
//! δv_E row has −(ω_A + Ω sin L) v_N, which would make the Coriolis coupling symmetric (a real
//! pair ±2Ω sin L instead of the Foucault modulation), and its ψ × f terms have the signs of the
//! true-minus-computed convention; see `docs/lasernav.md`. Must not: allocate more than the
//! matrices it returns, or know about fixes.

use nalgebra::DMatrix;

use super::params::LasernavParams;
use super::state::*;
use super::{InsError, EARTH_RADIUS_M, EARTH_RATE_RADPS, GRAVITY_MPS2};

/// One point of the reference trajectory: where the aircraft is and what it senses.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NavPoint {
    pub lat_rad: f64,
    pub height_m: f64,
    pub v_east_mps: f64,
    pub v_north_mps: f64,
    /// Horizontal specific force (what the accelerometers sense; 0 in straight, level,
    /// unaccelerated flight; the centripetal acceleration in a turn).
    pub f_east_mps2: f64,
    pub f_north_mps2: f64,
}

/// Rates of the true local-level frame at a point (the briefing's ω and c).
#[derive(Debug, Clone, Copy)]
pub struct FrameRates {
    pub radius_m: f64,
    pub omega_e: f64,
    pub omega_n: f64,
    pub omega_a: f64,
    /// c = ω_A + Ω sin L, the coefficient of the Coriolis-plus-transport terms.
    pub coriolis: f64,
    /// ∂c/∂lat and ∂c/∂v_E.
    pub dc_dlat: f64,
    pub dc_dve: f64,
}

impl FrameRates {
    pub fn at(p: &NavPoint) -> Result<Self, InsError> {
        let cos_lat = p.lat_rad.cos();
        if !(cos_lat > 1e-6) || !p.height_m.is_finite() || !p.v_east_mps.is_finite() || !p.v_north_mps.is_finite() {
            return Err(InsError::BadPoint {
                what: "latitude within 0.00006° of a pole, or a non-finite height or velocity".into(),
                lat_deg: p.lat_rad.to_degrees(),
            });
        }
        let r = EARTH_RADIUS_M + p.height_m;
        let tan_lat = p.lat_rad.tan();
        let (sin_lat, sec2) = (p.lat_rad.sin(), 1.0 / (cos_lat * cos_lat));
        let omega_a = EARTH_RATE_RADPS * sin_lat + p.v_east_mps * tan_lat / r;
        Ok(FrameRates {
            radius_m: r,
            omega_e: -p.v_north_mps / r,
            omega_n: EARTH_RATE_RADPS * cos_lat + p.v_east_mps / r,
            omega_a,
            coriolis: omega_a + EARTH_RATE_RADPS * sin_lat,
            dc_dlat: 2.0 * EARTH_RATE_RADPS * cos_lat + p.v_east_mps * sec2 / r,
            dc_dve: tan_lat / r,
        })
    }
}

/// The 12-state model with its LASERNAV II noise and initial-condition figures in SI.
#[derive(Debug, Clone)]
pub struct ErrorModel {
    /// Angle random walk (x→E, y→N, z→A), rad/√s.
    pub arw_rad_per_rs: [f64; 3],
    /// Initial gyro drift 1σ (E, N, A), rad/s.
    pub drift_p0_radps: [f64; 3],
    /// Initial accelerometer bias 1σ (E, N), m/s².
    pub acc_bias_p0_mps2: [f64; 2],
}

impl ErrorModel {
    /// The model for a parameter set: platform axes x, y, z taken as E, N, A (local level).
    pub fn new(params: &LasernavParams) -> Self {
        let acc = params.acc_bias_p0_mps2();
        ErrorModel {
            arw_rad_per_rs: params.arw_rad_per_rs(),
            drift_p0_radps: params.drift_p0_radps(),
            acc_bias_p0_mps2: [acc[0], acc[1]],
        }
    }

    /// The system matrix F (12×12, units of the state layout per second) at a point.
    pub fn f(&self, p: &NavPoint) -> Result<DMatrix<f64>, InsError> {
        let mut f = DMatrix::zeros(N12, N12);
        fill_horizontal(&mut f, p)?;
        Ok(f)
    }

    /// Noise input G (12×3, onto ψ_E, ψ_N, ψ_A) and its intensity Qc (3×3, rad²/s).
    pub fn noise(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        let mut g = DMatrix::zeros(N12, 3);
        g[(PSI_E, 0)] = 1.0;
        g[(PSI_N, 1)] = 1.0;
        g[(PSI_A, 2)] = 1.0;
        let qc =
            DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(3, self.arw_rad_per_rs.iter().map(|a| a * a)));
        (g, qc)
    }

    /// The instrument part of P0: drift and accelerometer-bias variances; position, velocity
    /// and ψ entries are zero (the alignment decides them).
    pub fn instrument_p0(&self) -> DMatrix<f64> {
        let mut p = DMatrix::zeros(N12, N12);
        for (i, s) in [DRIFT_E, DRIFT_N, DRIFT_A].into_iter().zip(self.drift_p0_radps) {
            p[(i, i)] = s * s;
        }
        for (i, s) in [ACC_E, ACC_N].into_iter().zip(self.acc_bias_p0_mps2) {
            p[(i, i)] = s * s;
        }
        p
    }
}

/// Writes the 12 horizontal rows and columns of F into `f` (which may be larger: the extended
/// model shares this block). Entries outside the block are left untouched.
pub fn fill_horizontal(f: &mut DMatrix<f64>, p: &NavPoint) -> Result<(), InsError> {
    let w = FrameRates::at(p)?;
    let r = w.radius_m;
    let (cos_lat, tan_lat) = (p.lat_rad.cos(), p.lat_rad.tan());
    let (ve, vn) = (p.v_east_mps, p.v_north_mps);
    let g = GRAVITY_MPS2;
    let sec2 = 1.0 / (cos_lat * cos_lat);

    f[(LAT, VN)] = 1.0 / r;
    f[(LON, VE)] = 1.0 / (r * cos_lat);
    f[(LON, LAT)] = ve * tan_lat / (r * cos_lat);

    f[(VN, PSI_E)] = g;
    f[(VN, PSI_A)] = -p.f_east_mps2;
    f[(VN, ACC_N)] = 1.0;
    f[(VN, VE)] = -w.coriolis - ve * w.dc_dve;
    f[(VN, LAT)] = -ve * w.dc_dlat;

    f[(VE, PSI_N)] = -g;
    f[(VE, PSI_A)] = p.f_north_mps2;
    f[(VE, ACC_E)] = 1.0;
    f[(VE, VN)] = w.coriolis;
    f[(VE, VE)] = vn * w.dc_dve;
    f[(VE, LAT)] = vn * w.dc_dlat;

    f[(PSI_E, PSI_A)] = -w.omega_n;
    f[(PSI_E, PSI_N)] = w.omega_a;
    f[(PSI_E, VN)] = -1.0 / r;
    f[(PSI_E, DRIFT_E)] = 1.0;

    f[(PSI_N, PSI_E)] = -w.omega_a;
    f[(PSI_N, PSI_A)] = w.omega_e;
    f[(PSI_N, LAT)] = -EARTH_RATE_RADPS * p.lat_rad.sin();
    f[(PSI_N, VE)] = 1.0 / r;
    f[(PSI_N, DRIFT_N)] = 1.0;

    f[(PSI_A, PSI_E)] = w.omega_n;
    f[(PSI_A, PSI_N)] = -w.omega_e;
    f[(PSI_A, LAT)] = EARTH_RATE_RADPS * cos_lat + ve * sec2 / r;
    f[(PSI_A, VE)] = tan_lat / r;
    f[(PSI_A, DRIFT_A)] = 1.0;
    Ok(())
}

/// Metres per radian of latitude and of longitude at a point: (R, R cos L).
pub fn metres_per_rad(lat_rad: f64, height_m: f64) -> (f64, f64) {
    crate::geo::frames::metres_per_rad_on_sphere(EARTH_RADIUS_M, lat_rad, height_m)
}

/// H (2×n) of a horizontal position fix in metres, rows (north, east), for a state vector of
/// length `n` ≥ 12 using this layout.
pub fn position_h(lat_rad: f64, height_m: f64, n: usize) -> DMatrix<f64> {
    let (m_lat, m_lon) = metres_per_rad(lat_rad, height_m);
    let mut h = DMatrix::zeros(2, n);
    h[(0, LAT)] = m_lat;
    h[(1, LON)] = m_lon;
    h
}
