//! GNSS fixes of the antenna phase centre: the true IMU position moved by the lever arm
//! through the true attitude, plus a time-correlated error — per ENU axis a first-order
//! Gauss–Markov process (correlation time τ) carrying `1 − white_fraction` of the variance
//! and white noise carrying the rest — plus seeded outliers, with dropout intervals that
//! record no-fix messages (status −1) or nothing.
//!
//! Status and covariance follow the contract: status 2 (differential) for post-processed and
//! real-time DGPS, 0 for standalone; `position_covariance` diagonal (σ_h², σ_h², σ_v²), type 2
//! (diagonal known) — an outlier keeps the nominal covariance, which is what makes it one.
//! Must not: look at the INS errors (GNSS errors are independent of them).

use nalgebra::Vector3;
use rand::Rng;
use rand_distr::StandardNormal;
use rand_pcg::Pcg64;

use super::motion::TruthState;
use super::scenario::{DropoutStyle, GnssMode, Scenario};
use super::{domain, substream};
use crate::geo::{Enu, Geodetic, LocalFrame};

/// One fix as recorded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fix {
    /// `status.status` (−1 no fix).
    pub status: i8,
    /// The recorded position (meaningless when `status` is −1).
    pub position: Geodetic,
    /// The error added, ENU m (zero for a no-fix message).
    pub error_enu_m: [f64; 3],
    pub outlier: bool,
}

/// The receiver: its configuration and the running Gauss–Markov state.
#[derive(Debug, Clone)]
pub struct Receiver {
    mode: GnssMode,
    lever_arm_m: Vector3<f64>,
    sigma_m: [f64; 3],
    white_fraction: f64,
    tau_s: f64,
    dropouts: Vec<[f64; 2]>,
    style: DropoutStyle,
    outlier_probability: f64,
    outlier_sigma_m: f64,
    outliers_at_s: Vec<f64>,
    state_m: Option<[f64; 3]>,
    last_t_s: f64,
    rng: Pcg64,
}

impl Receiver {
    /// The receiver of a scenario, seeded.
    pub fn new(s: &Scenario, seed: u64) -> Receiver {
        let g = &s.gnss;
        let (h, v) = s.gnss_sigma_m;
        Receiver {
            mode: g.mode,
            lever_arm_m: Vector3::from(g.lever_arm_m),
            sigma_m: [h, h, v],
            white_fraction: s.gnss_white_fraction,
            tau_s: s.gnss_tau_s,
            dropouts: g.dropouts.clone(),
            style: g.dropout_style,
            outlier_probability: g.outlier_probability,
            outlier_sigma_m: g.outlier_sigma_m,
            outliers_at_s: g.outliers_at_s.clone(),
            state_m: None,
            last_t_s: 0.0,
            rng: substream(seed, domain::GNSS, 0),
        }
    }

    /// True when the receiver records nothing at all.
    pub fn silent(&self) -> bool {
        self.mode == GnssMode::None
    }

    /// The nominal 1σ (horizontal, vertical), m.
    pub fn sigma_m(&self) -> (f64, f64) {
        (self.sigma_m[0], self.sigma_m[2])
    }

    /// The fix at `st.t_s` (None: nothing recorded). Call in time order, once per fix epoch;
    /// the errors advance even through dropouts.
    pub fn fix(&mut self, st: &TruthState, frame: &LocalFrame) -> Option<Fix> {
        if self.silent() {
            return None;
        }
        let t = st.t_s;
        let mut xi = [0.0; 10];
        for v in xi.iter_mut().take(9) {
            *v = self.rng.sample(StandardNormal);
        }
        xi[9] = self.rng.random::<f64>();
        let gm_var: Vec<f64> = self.sigma_m.iter().map(|s| s * s * (1.0 - self.white_fraction)).collect();
        let state = match self.state_m {
            None => [gm_var[0].sqrt() * xi[0], gm_var[1].sqrt() * xi[1], gm_var[2].sqrt() * xi[2]],
            Some(prev) => {
                let phi = (-(t - self.last_t_s) / self.tau_s).exp();
                let q = (1.0 - phi * phi).max(0.0).sqrt();
                [0, 1, 2].map(|i| phi * prev[i] + q * gm_var[i].sqrt() * xi[i])
            }
        };
        self.state_m = Some(state);
        self.last_t_s = t;
        if self.dropouts.iter().any(|[a, b]| t >= *a && t < *b) {
            return match self.style {
                DropoutStyle::Missing => None,
                DropoutStyle::NoFix => Some(Fix {
                    status: -1,
                    position: Geodetic::new(0.0, 0.0, 0.0),
                    error_enu_m: [0.0; 3],
                    outlier: false,
                }),
            };
        }
        let outlier = xi[9] < self.outlier_probability || self.outliers_at_s.iter().any(|o| (o - t).abs() < 0.5e-3);
        let mut err = [0.0; 3];
        for i in 0..3 {
            err[i] = state[i] + self.sigma_m[i] * self.white_fraction.sqrt() * xi[3 + i];
            if outlier {
                err[i] += self.outlier_sigma_m * xi[6 + i];
            }
        }
        // Antenna in the tangent frame, then the error (local ENU) rotated into it.
        let antenna = st.position_tan_m + st.tan_from_body() * self.lever_arm_m;
        let p = antenna + st.enu_from_tan.transpose() * Vector3::from(err);
        let position = frame.geodetic_from_enu(&Enu::new(p.x, p.y, p.z));
        Some(Fix { status: self.mode.status(), position, error_enu_m: err, outlier })
    }
}
