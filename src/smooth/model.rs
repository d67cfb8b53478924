//! The error-state system the smoother runs, built along the recorded trajectory.
//!
//! State (19): the 16 states of `ins::extended` (layout in `ins::state`: δlat, δlon, δv_N,
//! δv_E, ψ_E, ψ_N, ψ_A, gyro drifts, accelerometer biases, δh, δv_U, E_U, baro bias — every
//! error *computed minus true*), then the Gauss–Markov part of the GNSS error (fix minus true
//! antenna, m) east, north, up at [`GM_E`], [`GM_N`], [`GM_U`], and the accelerometer
//! scale-factor errors (body x, y, z) at [`SF_X`], [`SF_Y`], [`SF_Z`], and the x and y
//! accelerometers' misalignment towards z at [`MA_XZ`], [`MA_YZ`], the z gyro's scale factor at
//! [`SG_Z`]: 25. F is the extended model's at
//! the INS point of the node (specific force f_enu = enu_from_body · f_body), plus the INS's
//! baro-inertial loop (δh' −= k₁(δh − b), δv_U' −= k₂(δh − b), k₁ = 2ζω, k₂ = ω² + 2g/R), plus
//! −1/τ on the GNSS states. The INS is strapdown: gyro drifts and accelerometer biases are
//! body-fixed (`NavPoint3::enu_from_body` is the recorded attitude), so turns make the tilts
//! observable apart from the biases they were levelled against. Φ = I + FΔ + (FΔ)²/2 and Qd = G Qc Gᵀ Δ over the short steps
//! between nodes (≤ one INS interval, 20 ms at 50 Hz; the neglected terms are O(Δ³) in Φ and
//! O(Δ²) in Qd, far below the model's own accuracy).
//!
//! GNSS measurement (rows north, east, up, metres): z = (INS position + enu_from_body ·
//! lever_arm_flu) − fix. With enu_from_body_INS = (I − [ψ×]) enu_from_body_true and a =
//! enu_from_body · lever arm, z = δp + a × ψ − e_gnss + v: H has the metres-per-radian of
//! WGS-84 on δlat, δlon, 1 on δh, [a×] on ψ and −1 on the GNSS states; the white part of the
//! fix variance goes to R. Must not: run the filter or touch files.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use crate::geo::frames::{metres_per_rad, quat_from_xyzw};
use crate::ins::extended::{ExtendedModel, NavPoint3};
use crate::ins::state::*;
use crate::ins::{EARTH_RADIUS_M, GRAVITY_MPS2};
use crate::kf::linalg::mul_into;

use super::ingest::{GnssFix, GnssSetup, InsEpoch};
use super::inputs::VerticalInputs;
use super::ProcessConfig;

/// GNSS Gauss–Markov error, east, north, up (m).
pub const GM_E: usize = 16;
pub const GM_N: usize = 17;
pub const GM_U: usize = 18;
/// Accelerometer scale-factor errors, body x, y, z (FLU), dimensionless (measured − true over
/// true): δf_body = bias + diag(s)·f_body. The LASERNAV II's vertical accelerometer is
/// specified at 1500 ppm, which in level flight is a 1.5 mg bias and in a 25° bank tilts
/// 0.6 mg into the horizontal; a bias alone cannot hold both.
pub const SF_X: usize = 19;
pub const SF_Y: usize = 20;
pub const SF_Z: usize = 21;
/// Accelerometer axis misalignment: how much of the body-z specific force the x and y
/// accelerometers see, rad (δf_x += m_xz·f_z, δf_y += m_yz·f_z). In level flight it is a tilt
/// of the accelerometer triad, which no fix can tell from the attitude error; in a turn f_z
/// grows by 1/cos(bank) and they part. Without it the tilt sigmas claim what the data cannot
/// give.
pub const MA_XZ: usize = 22;
pub const MA_YZ: usize = 23;
/// Gyro scale-factor error of the body z axis, dimensionless: δω_z += s_g·ω_z. The LASERNAV II
/// gyro is specified at 5 ppm, 16 µrad of heading per 180° turn — as much as the INS's whole
/// heading error after alignment, so without it the turns pull the heading estimate off.
pub const SG_Z: usize = 24;
/// Size of the smoother's state.
pub const N: usize = 25;

/// Where the optional states sit after the [`N`] fixed ones (`Layout::of`): the specific
/// force's frame skew (`--ins raw`), then the GNSS lever arm (`--estimate-lever-arm`).
///
/// *Frame skew* τ, s: the recorded specific force is expressed in the body frame of a moment
/// τ off the one its rates integrate to, δf = τ·(ω × f). A physical accelerometer has none
/// (dovetail's simulator neither); a recorder or simulator that rotates each sample's force
/// with the attitude at the start of its interval has τ = half that interval — measured on
/// the other simulator's three tapes: with ½·5 ms removed, `--ins raw` pitch 0.0054 → 0.0015°
/// and the lever arm estimate back on the surveyed one (docs/smoother.md). In level flight it
/// is zero; in a banked turn it is Ω·g·tan φ·τ along body x.
///
/// *Lever arm* δl: the GNSS lever arm's error (configured minus true), body x, y, z (FLU), m:
/// z += C·δl, so a turn (the heading rotates the horizontal part) and a bank (the lateral and
/// vertical parts trade) observe it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Size of the state.
    pub n: usize,
    pub frame_skew: Option<usize>,
    pub lever_arm: Option<[usize; 3]>,
}

impl Layout {
    /// The layout `config` asks for.
    pub fn of(config: &ProcessConfig) -> Layout {
        let mut n = N;
        let mut next = |k: usize| {
            let at = n;
            n += k;
            at
        };
        let frame_skew = config.frame_skew_sigma_s.map(|_| next(1));
        let lever_arm = config.lever_arm_sigma_m.map(|_| {
            let a = next(3);
            [a, a + 1, a + 2]
        });
        Layout { n, frame_skew, lever_arm }
    }
}

/// Writes into rows `north`, `east`, `up` of `h` the sensitivity of a point held at the ENU
/// offset `lever_enu_m` from the IMU point to the position error (metres per radian of latitude
/// and longitude, `m_lat`, `m_lon`) and to the tilt error ψ: δp + L × ψ.
pub fn position_and_lever_rows(
    h: &mut DMatrix<f64>,
    [north, east, up]: [usize; 3],
    (m_lat, m_lon): (f64, f64),
    l: &Vector3<f64>,
) {
    h[(north, LAT)] = m_lat;
    h[(east, LON)] = m_lon;
    h[(up, HEIGHT)] = 1.0;
    h[(north, PSI_E)] += l.z;
    h[(north, PSI_A)] -= l.x;
    h[(east, PSI_A)] += l.y;
    h[(east, PSI_N)] -= l.z;
    h[(up, PSI_N)] += l.x;
    h[(up, PSI_E)] -= l.y;
}

/// The INS attitude as a rotation matrix enu_from_body (FLU).
pub fn enu_from_flu(e: &InsEpoch) -> Matrix3<f64> {
    quat_from_xyzw(e.q_enu_from_flu).to_rotation_matrix().into_inner()
}

/// A node's linearization point: the INS point and attitude (interpolated between epochs
/// for a fix that falls between them).
#[derive(Debug, Clone, Copy)]
pub struct NodePoint {
    pub nav: NavPoint3,
    pub enu_from_flu: Matrix3<f64>,
    /// The recorded body rate, FLU, rad/s.
    pub rate_flu_radps: [f64; 3],
}

impl NodePoint {
    /// The point of an INS epoch.
    pub fn at_epoch(e: &InsEpoch) -> Self {
        let r = enu_from_flu(e);
        let f = r * Vector3::from(e.accel_flu_mps2);
        NodePoint {
            nav: NavPoint3 {
                lat_rad: e.lat_rad,
                lon_rad: e.lon_rad,
                height_m: e.height_m,
                v_enu_mps: e.v_enu_mps,
                f_enu_mps2: [f.x, f.y, f.z],
                enu_from_body: Some(r),
            },
            enu_from_flu: r,
            rate_flu_radps: e.gyro_flu_radps,
        }
    }

    /// Between epochs `a` and `b` at fraction `u` ∈ [0, 1] (linear position and velocity,
    /// slerped attitude; specific force of the nearer epoch).
    pub fn between(a: &InsEpoch, b: &InsEpoch, u: f64) -> Self {
        let pa = Self::at_epoch(a);
        let pb = Self::at_epoch(b);
        let lerp = |x: f64, y: f64| x + (y - x) * u;
        let (qa, qb) = (quat_from_xyzw(a.q_enu_from_flu), quat_from_xyzw(b.q_enu_from_flu));
        let q = qa.try_slerp(&qb, u, 1e-12).unwrap_or(qa);
        let near = if u < 0.5 { pa } else { pb };
        let enu_from_flu = q.to_rotation_matrix().into_inner();
        NodePoint {
            nav: NavPoint3 {
                lat_rad: lerp(a.lat_rad, b.lat_rad),
                lon_rad: lerp(a.lon_rad, b.lon_rad),
                height_m: lerp(a.height_m, b.height_m),
                v_enu_mps: [0, 1, 2].map(|i| lerp(a.v_enu_mps[i], b.v_enu_mps[i])),
                f_enu_mps2: near.nav.f_enu_mps2,
                enu_from_body: Some(enu_from_flu),
            },
            enu_from_flu,
            rate_flu_radps: near.rate_flu_radps,
        }
    }
}

/// The system: the extended model and the configuration it was built with.
#[derive(Debug, Clone)]
pub struct System {
    /// Where the states sit: [`N`] and the optional ones (`layout.n` in all).
    pub layout: Layout,
    pub model: ExtendedModel,
    k1_per_s: f64,
    k2_per_s2: f64,
    gm_tau_s: f64,
    /// Steady 1σ of the GNSS Gauss–Markov states (E, N, U), m.
    pub gm_sigma_m: [f64; 3],
    /// The white part of a fix's covariance: white fraction × variance scale.
    white_scale: f64,
    /// G Qc Gᵀ, 19×19.
    q: DMatrix<f64>,
    pub lever_arm_flu_m: Vector3<f64>,
    /// Configured sigmas when a fix has no covariance: horizontal, vertical, m.
    pub sigma_default_m: (f64, f64),
    /// Variance of the IMU's mounting misalignment to the body frame, rad² per axis (the
    /// LASERNAV II gyro misalignment figure): a constant attitude offset no fix can see —
    /// the INS navigates in its sensors' frame — so it is added to the reported attitude
    /// covariance, not estimated.
    pub mount_var_rad2: f64,
    /// The INS's own vertical-channel corrections read from the tape (`smooth::inputs`);
    /// when present they replace the modelled baro loop.
    pub inputs: Option<VerticalInputs>,
}

/// A GNSS measurement ready for the update.
#[derive(Debug, Clone)]
pub struct Measurement {
    pub h: DMatrix<f64>,
    pub r: DMatrix<f64>,
    pub z: DVector<f64>,
}

impl System {
    /// The system for `config` and the receiver `gnss` (its lever arm and default sigmas) over
    /// the tape's `epochs`: with `config.vertical_inputs`, the vertical channel's corrections
    /// are read from them and the baro loop is not modelled.
    pub fn new(config: &ProcessConfig, gnss: &GnssSetup, epochs: &[InsEpoch]) -> Self {
        let layout = Layout::of(config);
        let mut model = ExtendedModel::new(&config.lasernav, config.vertical);
        // The data sheet's 1σ widened by `instrument_prior_scale`: another lab's unit of the same
        // grade can be a few times off it, and the turns and fixes pin the biases anyway.
        let k = config.instrument_prior_scale;
        model.horizontal.drift_p0_radps = model.horizontal.drift_p0_radps.map(|v| v * k);
        model.horizontal.acc_bias_p0_mps2 = model.horizontal.acc_bias_p0_mps2.map(|v| v * k);
        model.acc_bias_up_p0_mps2 *= k;
        let inputs = config.vertical_inputs.then(|| VerticalInputs::from_epochs(epochs)).flatten();
        let (k1_per_s, k2_per_s2) = match (config.baro_loop, &inputs) {
            (Some((w, zeta)), None) => (2.0 * zeta * w, w * w + 2.0 * GRAVITY_MPS2 / EARTH_RADIUS_M),
            _ => (0.0, 0.0),
        };
        // Some of the variance always stays in the Gauss–Markov state (a zero-variance state
        // would make the smoother gain singular).
        let wf = config.gnss_white_fraction.clamp(0.0, 0.99);
        let scale = config.gnss_variance_scale.max(1e-6);
        let gm = ((1.0 - wf) * scale).sqrt();
        let (sh, sv) = (gnss.sigma_horizontal_m, gnss.sigma_vertical_m);
        let gm_sigma_m = [sh * gm, sh * gm, sv * gm];
        let tau = config.gnss_correlation_time_s.max(1e-3);
        let mut q = DMatrix::zeros(layout.n, layout.n);
        q.view_mut((0, 0), (N16, N16)).copy_from(&model.process_noise());
        // The gyro and accelerometer white noise as tuned; the horizontal accelerometers have
        // the vertical one's velocity random walk (the 16-state model gives only the vertical).
        for s in [PSI_E, PSI_N, PSI_A] {
            q[(s, s)] *= config.gyro_noise_scale;
        }
        let vrw2 = config.vertical.vrw_up_mps_per_rs.powi(2) * config.accel_noise_scale;
        for s in [VE, VN, VU] {
            q[(s, s)] = vrw2;
        }
        for (k, i) in [GM_E, GM_N, GM_U].into_iter().enumerate() {
            q[(i, i)] = 2.0 * gm_sigma_m[k].powi(2) / tau;
        }
        System {
            layout,
            model,
            k1_per_s,
            k2_per_s2,
            gm_tau_s: tau,
            gm_sigma_m,
            white_scale: wf * scale,
            q,
            lever_arm_flu_m: Vector3::from(gnss.lever_arm_flu_m),
            sigma_default_m: (sh, sv),
            mount_var_rad2: (config.lasernav.gyro.misalignment_urad * 1e-6).powi(2),
            inputs,
        }
    }

    /// Initial covariance at the first node: a levelling alignment's (the tilts correlated with
    /// the accelerometer biases, `ExtendedModel::p0_levelled`).
    pub fn p0(&self, config: &ProcessConfig, start: &NodePoint) -> DMatrix<f64> {
        let p16 = self.model.p0_levelled(
            &start.nav,
            config.initial_position_m,
            config.initial_velocity_mps,
            config.initial_tilt_rad,
            config.initial_azimuth_rad,
        );
        let mut p = DMatrix::zeros(self.layout.n, self.layout.n);
        p.view_mut((0, 0), (N16, N16)).copy_from(&p16);
        for (k, i) in [GM_E, GM_N, GM_U].into_iter().enumerate() {
            p[(i, i)] = self.gm_sigma_m[k].powi(2);
        }
        let a = &config.lasernav.accelerometer;
        let k = config.instrument_prior_scale;
        for (i, ppm) in [(SF_X, a.scale_factor_x_ppm), (SF_Y, a.scale_factor_y_ppm), (SF_Z, a.scale_factor_z_ppm)] {
            p[(i, i)] = (k * ppm * 1e-6).powi(2);
        }
        for (i, urad) in [(MA_XZ, a.orthogonality_x_urad), (MA_YZ, a.orthogonality_y_urad)] {
            p[(i, i)] = (k * urad * 1e-6).powi(2);
        }
        p[(SG_Z, SG_Z)] = (k * config.lasernav.gyro.scale_factor_ppm * 1e-6).powi(2);
        if let (Some(states), Some(sigma)) = (self.layout.lever_arm, config.lever_arm_sigma_m) {
            for i in states {
                p[(i, i)] = sigma * sigma;
            }
        }
        if let (Some(i), Some(sigma)) = (self.layout.frame_skew, config.frame_skew_sigma_s) {
            p[(i, i)] = sigma * sigma;
        }
        p
    }

    /// F (19×19) at a node.
    pub fn f(&self, p: &NodePoint) -> Result<DMatrix<f64>, crate::ins::InsError> {
        let f16 = self.model.f(&p.nav)?;
        let mut f = DMatrix::zeros(self.layout.n, self.layout.n);
        f.view_mut((0, 0), (N16, N16)).copy_from(&f16);
        f[(HEIGHT, HEIGHT)] -= self.k1_per_s;
        f[(HEIGHT, BARO_BIAS)] += self.k1_per_s;
        f[(VU, HEIGHT)] -= self.k2_per_s2;
        f[(VU, BARO_BIAS)] += self.k2_per_s2;
        for i in [GM_E, GM_N, GM_U] {
            f[(i, i)] = -1.0 / self.gm_tau_s;
        }
        // δv̇_enu += C · diag(f_body) · s.
        let c = &p.enu_from_flu;
        let f_body = c.transpose() * Vector3::from(p.nav.f_enu_mps2);
        for (i, v) in [VE, VN, VU].into_iter().enumerate() {
            for (j, sf) in [SF_X, SF_Y, SF_Z].into_iter().enumerate() {
                f[(v, sf)] = c[(i, j)] * f_body[j];
            }
            f[(v, MA_XZ)] = c[(i, 0)] * f_body[2];
            f[(v, MA_YZ)] = c[(i, 1)] * f_body[2];
        }
        // δv̇_enu += C · (ω × f_body) · τ.
        if let Some(skew) = self.layout.frame_skew {
            let wf = c * Vector3::from(p.rate_flu_radps).cross(&f_body);
            for (i, v) in [VE, VN, VU].into_iter().enumerate() {
                f[(v, skew)] = wf[i];
            }
        }
        // ψ̇ += C · e_z · s_g ω_z, as the body-fixed drifts enter.
        for (i, psi) in [PSI_E, PSI_N, PSI_A].into_iter().enumerate() {
            f[(psi, SG_Z)] = c[(i, 2)] * p.rate_flu_radps[2];
        }
        Ok(f)
    }

    /// Φ = I + FΔ + (FΔ)²/2 and Qd = QΔ from node point `p` over `dt_s`, into `phi`, `qd`
    /// (`scratch` is N×N).
    pub fn transition_into(
        &self,
        p: &NodePoint,
        dt_s: f64,
        phi: &mut DMatrix<f64>,
        qd: &mut DMatrix<f64>,
        scratch: &mut DMatrix<f64>,
    ) -> Result<(), crate::ins::InsError> {
        let mut fd = self.f(p)?;
        fd *= dt_s;
        mul_into(scratch, &fd, &fd);
        phi.fill_with_identity();
        *phi += &fd;
        phi.zip_apply(&*scratch, |a, b| *a += 0.5 * b);
        qd.copy_from(&self.q);
        *qd *= dt_s;
        Ok(())
    }

    /// The measurement of `fix` at node point `p`.
    pub fn measurement(&self, p: &NodePoint, fix: &GnssFix) -> Measurement {
        let (m_lat, m_lon) = metres_per_rad(p.nav.lat_rad, p.nav.height_m);
        let a = p.enu_from_flu * self.lever_arm_flu_m; // antenna from IMU point, ENU, m
        let z = DVector::from_row_slice(&[
            (p.nav.lat_rad - fix.lat_deg.to_radians()) * m_lat + a.y,
            (p.nav.lon_rad - fix.lon_deg.to_radians()) * m_lon + a.x,
            p.nav.height_m + a.z - fix.height_m,
        ]);
        let mut h = DMatrix::zeros(3, self.layout.n);
        position_and_lever_rows(&mut h, [0, 1, 2], (m_lat, m_lon), &a);
        h[(0, GM_N)] = -1.0;
        h[(1, GM_E)] = -1.0;
        h[(2, GM_U)] = -1.0;
        if let Some(states) = self.layout.lever_arm {
            // Rows north, east, up of C = enu_from_body.
            for (row, enu) in [1usize, 0, 2].into_iter().enumerate() {
                for (k, la) in states.into_iter().enumerate() {
                    h[(row, la)] = p.enu_from_flu[(enu, k)];
                }
            }
        }
        // Covariance, ENU → NEU order, white part only (the Gauss–Markov part is in the state).
        let cov = match fix.cov_enu_m2 {
            Some(c) => {
                let idx = [1usize, 0, 2];
                DMatrix::from_fn(3, 3, |i, j| c[idx[i] * 3 + idx[j]])
            }
            None => {
                let (sh, sv) = self.sigma_default_m;
                DMatrix::from_diagonal(&DVector::from_row_slice(&[sh * sh, sh * sh, sv * sv]))
            }
        };
        let mut r = cov * self.white_scale.max(1e-6);
        crate::kf::linalg::hermitian_part_in_place(&mut r);
        Measurement { h, r, z }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::UtcNs;

    fn epoch(q_enu_from_flu: [f64; 4]) -> InsEpoch {
        InsEpoch {
            t: UtcNs(0),
            lat_rad: 0.7,
            lon_rad: -1.9,
            height_m: 1500.0,
            v_enu_mps: [50.0, 40.0, 0.0],
            q_enu_from_flu,
            gyro_flu_radps: [0.0; 3],
            accel_flu_mps2: [0.0, 0.0, 9.8],
        }
    }

    #[test]
    fn the_lever_arm_columns_are_the_change_of_z_with_the_configured_arm() {
        // A banked, turned attitude, so that every element of C is non-zero.
        let q = nalgebra::UnitQuaternion::from_euler_angles(0.4, -0.1, 2.2).into_inner();
        let e = epoch([q.i, q.j, q.k, q.w]);
        let fix = GnssFix {
            t: UtcNs(0),
            lat_deg: 40.1,
            lon_deg: -108.9,
            height_m: 1501.0,
            status: 2,
            cov_enu_m2: None,
            index: 0,
        };
        let config = ProcessConfig { lever_arm_sigma_m: Some(0.5), ..Default::default() };
        let gnss = |arm: [f64; 3]| GnssSetup { lever_arm_flu_m: arm, sigma_horizontal_m: 0.02, sigma_vertical_m: 0.03 };
        let arm = [0.3, -0.2, 1.1];
        let s = System::new(&config, &gnss(arm), std::slice::from_ref(&e));
        assert_eq!((s.layout.n, s.layout.frame_skew), (N + 3, None));
        let states = s.layout.lever_arm.unwrap();
        let p = NodePoint::at_epoch(&e);
        let m = s.measurement(&p, &fix);
        for (k, la) in states.into_iter().enumerate() {
            let mut moved = arm;
            moved[k] += 0.01;
            let dz =
                (System::new(&config, &gnss(moved), std::slice::from_ref(&e)).measurement(&p, &fix).z - &m.z) / 0.01;
            for row in 0..3 {
                assert!(
                    (dz[row] - m.h[(row, la)]).abs() < 1e-9,
                    "row {row}, axis {k}: dz {} against H {}",
                    dz[row],
                    m.h[(row, la)]
                );
            }
            assert!(m.h.column(la).norm() > 0.99, "axis {k}: a unit vector of C");
        }
        // Not estimated: 25 states, no such columns.
        let plain = System::new(&ProcessConfig::default(), &gnss(arm), std::slice::from_ref(&e));
        assert_eq!((plain.layout.n, plain.measurement(&p, &fix).h.ncols()), (N, N));
        let p0 = s.p0(&config, &p);
        assert_eq!((p0[(states[0], states[0])], p0[(states[2], states[2])]), (0.25, 0.25));
    }
}
