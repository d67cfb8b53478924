//! The `--ins raw` tables of report.html: each pass's correction of the start (the in-flight
//! alignment) and the sensor errors estimated. Must not: judge or compute results.

use std::fmt::Write;

use super::html::{esc, table, Cell};
use super::report_tables::h3;
use crate::smooth::report::ProcessReport;

/// `--ins raw`: each pass's correction of the start (the in-flight alignment) and the sensor
/// errors estimated.
pub(crate) fn raw_imu(out: &mut String, r: &ProcessReport) {
    let Some(raw) = &r.raw_imu else { return };
    h3(out, "Raw IMU: in-flight alignment");
    let rows = raw
        .alignment
        .iter()
        .enumerate()
        .map(|(i, a)| {
            vec![
                Cell::text(format!("{}", i + 1)),
                Cell::num(a.horizontal_m),
                Cell::num(a.up_m),
                Cell::num(a.velocity_mps),
                Cell::num(a.tilt_rad.to_degrees()),
                Cell::num(a.azimuth_rad.to_degrees()),
            ]
        })
        .collect();
    out.push_str(&table(
        None,
        &["pass", "start moved, horizontal m", "up m", "velocity m/s", "tilt °", "heading °"],
        rows,
    ));
    h3(out, "Raw IMU: sensor errors estimated (measured − true)");
    let rows = raw
        .sensors
        .iter()
        .map(|s| vec![Cell::text(s.name), Cell::text(s.unit), Cell::num(s.value), Cell::num(s.sigma)])
        .collect();
    out.push_str(&table(None, &["sensor error", "unit", "estimate", "1σ"], rows));
    let _ = writeln!(
        out,
        "<p>{} passes, the first from the {} start: {}.</p>",
        raw.passes,
        match raw.alignment_seed {
            crate::smooth::raw::Alignment::Recorded => "recorded INS solution's",
            crate::smooth::raw::Alignment::Gnss => "GNSS's",
        },
        esc(raw.note)
    );
}
