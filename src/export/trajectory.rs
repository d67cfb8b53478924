//! The trajectory table of `shared/contracts/outputs.md` — also the layout of a simulated
//! tape's truth table — as one list of column names that every writer and reader shares.
//! Must not: change an order or a name (other tools read these columns).

/// The trajectory table's columns, in order.
pub const COLUMNS: [&str; 17] = [
    "time_s",
    "lat_deg",
    "lon_deg",
    "height_m",
    "vel_e_mps",
    "vel_n_mps",
    "vel_u_mps",
    "roll_deg",
    "pitch_deg",
    "heading_deg",
    "sigma_e_m",
    "sigma_n_m",
    "sigma_u_m",
    "sigma_roll_deg",
    "sigma_pitch_deg",
    "sigma_heading_deg",
    "gnss_used",
];
