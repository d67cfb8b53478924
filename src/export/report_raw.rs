//! The `--ins raw` tables of report.html: each pass's correction of the start (the in-flight
//! alignment) and the sensor errors estimated; and the estimated GNSS lever arm
//! (`--estimate-lever-arm`). Must not: judge or compute results.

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

/// `--estimate-lever-arm`: the configured and the estimated GNSS lever arm per body axis.
pub(crate) fn lever_arm(out: &mut String, r: &ProcessReport) {
    let Some(la) = &r.lever_arm else { return };
    h3(out, "GNSS lever arm estimated (antenna from the IMU point, body FLU)");
    let rows = ["x (forward)", "y (left)", "z (up)"]
        .iter()
        .enumerate()
        .map(|(k, axis)| {
            vec![
                Cell::text(*axis),
                Cell::num(la.configured_flu_m[k]),
                Cell::num(la.estimated_flu_m[k]),
                Cell::num(la.sigma_flu_m[k]),
                Cell::num(la.estimated_flu_m[k] - la.configured_flu_m[k]),
            ]
        })
        .collect();
    out.push_str(&table(None, &["axis", "configured m", "estimated m", "1σ m", "estimated − configured m"], rows));
    let _ = writeln!(out, "<p>Prior 1σ {} m per axis: {}.</p>", la.prior_sigma_m, esc(la.note));
}
