//! The state layouts: one const index per state, in the briefing's order ("SPECIFYING STATE
//! VARIABLES FOR THE MODEL", x₁…x₁₂), and the three the extended model appends.
//!
//! Units are SI throughout: latitude and longitude errors in rad, velocity errors in m/s, ψ
//! angles in rad, gyro drift rates in rad/s, accelerometer biases in m/s². Must not: hold
//! anything but layout (names, indices, units).

/// x₁ δlat: latitude error, rad.
pub const LAT: usize = 0;
/// x₂ δlon: longitude error, rad.
pub const LON: usize = 1;
/// x₃ δv_N: north velocity error, m/s.
pub const VN: usize = 2;
/// x₄ δv_E: (ground) east velocity error, m/s.
pub const VE: usize = 3;
/// x₅ ψ_E: platform misalignment about East, rad.
pub const PSI_E: usize = 4;
/// x₆ ψ_N: platform misalignment about North, rad.
pub const PSI_N: usize = 5;
/// x₇ ψ_A: platform misalignment about the vertical (azimuth), rad.
pub const PSI_A: usize = 6;
/// x₈ D_E: gyro drift-rate bias, East, rad/s.
pub const DRIFT_E: usize = 7;
/// x₉ D_N: gyro drift-rate bias, North, rad/s.
pub const DRIFT_N: usize = 8;
/// x₁₀ D_A: gyro drift-rate bias, azimuth, rad/s.
pub const DRIFT_A: usize = 9;
/// x₁₁ E_E: accelerometer bias, East, m/s².
pub const ACC_E: usize = 10;
/// x₁₂ E_N: accelerometer bias, North, m/s².
pub const ACC_N: usize = 11;
/// Size of the briefing's model.
pub const N12: usize = 12;

/// Extended model x₁₃ δh: height error, m.
pub const HEIGHT: usize = 12;
/// Extended model x₁₄ δv_U: vertical velocity error, m/s.
pub const VU: usize = 13;
/// Extended model x₁₅ E_U: vertical accelerometer bias, m/s².
pub const ACC_U: usize = 14;
/// Extended model x₁₆ b_baro: barometric altimeter bias, m.
pub const BARO_BIAS: usize = 15;
/// Size of the extended model.
pub const N16: usize = 16;

/// Name and unit of each state of the extended layout (the first 12 are the briefing's).
pub const NAMES: [(&str, &str); N16] = [
    ("dlat", "rad"),
    ("dlon", "rad"),
    ("dv_n", "m/s"),
    ("dv_e", "m/s"),
    ("psi_e", "rad"),
    ("psi_n", "rad"),
    ("psi_a", "rad"),
    ("drift_e", "rad/s"),
    ("drift_n", "rad/s"),
    ("drift_a", "rad/s"),
    ("acc_bias_e", "m/s^2"),
    ("acc_bias_n", "m/s^2"),
    ("dh", "m"),
    ("dv_u", "m/s"),
    ("acc_bias_u", "m/s^2"),
    ("baro_bias", "m"),
];
