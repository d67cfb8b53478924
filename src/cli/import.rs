//! `dovetail import --config IMPORT.toml --out TAPE.mcap [--json]`: builds a flight tape from
//! an IMU CSV, GNSS positions (CSV or NMEA GGA) and an optional recorded INS solution CSV,
//! as the import file describes them, and reports what it wrote.
//! Must not: read or convert anything itself (`dovetail::import` does) or print errors.

use std::path::PathBuf;

use anyhow::Context;

use crate::exit;
use crate::import::{import, ImportConfig};

#[derive(Debug, clap::Args)]
#[command(after_help = "The import file (TOML; every key, unit and default in docs/import.md) names \
the inputs and how to read them:\n\
  [imu]   file = IMU CSV: a time column and three gyro and three accelerometer columns \
(default names time_s, gyro_x.., accel_x..); quantity = \"rates\" (angular rates and specific \
forces: gyro_unit rad/s, deg/s or deg/h; accel_unit m/s2 or g) or \"increments\" (angle and \
velocity increments since the previous row: rad or deg; m/s); frame = \"FLU\" or \"FRD\"; \
axes = the CSV axis of body x, y, z with a sign, e.g. [\"y\", \"x\", \"-z\"].\n\
  [gnss]  file = a CSV (time_s, lat_deg, lon_deg, height_m ellipsoidal; optional \
sigma_east_m, sigma_north_m, sigma_up_m, status) or an NMEA log of GGA sentences (.nmea/.txt: \
needs date = \"YYYY-MM-DD\"; uere_m turns HDOP into sigmas); lever_arm_m (antenna from the IMU, \
body FLU), sigma_horizontal_m, sigma_vertical_m.\n\
  [ins]   optional: the recorded INS solution CSV (time_s, lat_deg, lon_deg, height_m, \
vel_e_mps, vel_n_mps, vel_u_mps or NED, roll_deg, pitch_deg, heading_deg) -> /ins/fix, \
/ins/velocity and the attitude on /ins/imu; its stamps are the tape's INS epochs, each with the \
IMU's mean rate and specific force over its interval. Without it the IMU's own rows are the epochs \
(and `dovetail process` needs a solution to correct).\n\
  [time]  format = \"unix_s\" (UTC s since 1970, default), \"gps_s\" or \"gps_week_s\" (with \
gps_week; gps_minus_utc_s = 18); offset_s.\n\
  [mission] optional: name, terrain_height_m, utm_epsg.\n\
Relative paths are taken from the import file's folder. The tape (no scanner channel) is written \
under a temporary name and renamed when complete.\n\nExit codes: 0 done; 1 an input is invalid (the \
message names the file, the line and the column, and what to do) or the tape could not be written; \
3 done, but INS rows outside the IMU record were left out.")]
pub struct ImportArgs {
    /// The import file (TOML) naming the inputs, their units, frames and the metadata.
    #[arg(long, value_name = "IMPORT.toml")]
    pub config: PathBuf,
    /// The tape to write (MCAP; its folder is created if missing).
    #[arg(long, value_name = "TAPE.mcap")]
    pub out: PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: &ImportArgs) -> anyhow::Result<i32> {
    let config = ImportConfig::load(&a.config)?;
    let report = import(&config, &a.out)
        .with_context(|| format!("importing {} into {}", a.config.display(), a.out.display()))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "wrote {}: {} INS epochs ({:.3} to {:.3} s, orientation: {}), {} GNSS fixes ({} no-fix)",
            report.tape.display(),
            report.ins_epochs,
            report.first_stamp_s,
            report.last_stamp_s,
            report.orientation,
            report.gnss_fixes,
            report.gnss_no_fix
        );
        if report.imu_gaps > 0 {
            println!("  {} gaps in the IMU record (steps over 1.5 times the median)", report.imu_gaps);
        }
        if report.nmea_skipped_lines > 0 {
            println!("  {} lines of the NMEA log are not GGA sentences (skipped)", report.nmea_skipped_lines);
        }
        if report.data_loss() {
            println!(
                "  {} INS rows left out: the IMU record does not cover their interval",
                report.ins_rows_without_imu
            );
        }
    }
    Ok(if report.data_loss() { exit::DATA_LOSS } else { exit::SUCCESS })
}
