//! The IMU CSV: one row per sample with a time and three gyro and three accelerometer columns,
//! turned into body FLU rad/s and m/s² by the configured units, frame and axis map, and held
//! as *cells* — intervals over which the rate and specific force are constant means:
//!
//! - rates: a row is the mean over the interval centred on its stamp, so its cell runs from
//!   the midpoint with the previous row to the midpoint with the next (the first and last
//!   cells as wide on their open side as on the other);
//! - increments: a row's Δθ, Δv cover the time since the previous row, so its cell is
//!   [previous stamp, stamp) with the means Δθ/Δt, Δv/Δt; the first row only marks the start.
//!
//! [`means_at`] gives the tape's `/ins/imu` values at any stamps: the mean of the cells over
//! each output interval (midpoints between neighbouring stamps), i.e. the exact integral of
//! the piecewise-constant record divided by the interval — a cell that is the interval is
//! copied as it is.
//!
//! Must not: interpolate (an integral of means is a mean; a sample in between is not), or
//! hold more than the file's samples.

use super::config::{ImuConfig, ImuQuantity, TimeBase};
use super::table::Table;
use super::ImportError;

/// One interval of constant means, body FLU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ImuCell {
    /// The cell's start and end, and the stamp the tape gives it (its centre for increments,
    /// the row's stamp for rates), UTC ns since 1970.
    pub start_ns: i64,
    pub end_ns: i64,
    pub stamp_ns: i64,
    pub rate_flu_radps: [f64; 3],
    pub force_flu_mps2: [f64; 3],
}

/// What the IMU file held.
#[derive(Debug, Clone, Default)]
pub(crate) struct ImuRecord {
    pub cells: Vec<ImuCell>,
    /// Steps between rows longer than 1.5 times the median step.
    pub gaps: usize,
}

/// One row in SI units and body FLU.
struct Row {
    t_ns: i64,
    gyro_flu: [f64; 3],
    accel_flu: [f64; 3],
}

fn to_flu(csv: [f64; 3], factor: f64, map: &[(usize, f64); 3]) -> [f64; 3] {
    map.map(|(column, sign)| sign * factor * csv[column])
}

fn read_rows(cfg: &ImuConfig, time: TimeBase) -> Result<Vec<Row>, ImportError> {
    let mut table = Table::open(&cfg.file)?;
    let c = &cfg.columns;
    let t_col = table.column(&c.time)?;
    let gyro = [table.column(&c.gyro[0])?, table.column(&c.gyro[1])?, table.column(&c.gyro[2])?];
    let accel = [table.column(&c.accel[0])?, table.column(&c.accel[1])?, table.column(&c.accel[2])?];
    let mut rows = Vec::new();
    while table.next_row()? {
        let t_ns = table.stamp(t_col, time)?;
        rows.push(Row {
            t_ns,
            gyro_flu: to_flu(table.vector(&gyro)?, cfg.gyro_to_si, &cfg.flu_from_csv),
            accel_flu: to_flu(table.vector(&accel)?, cfg.accel_to_si, &cfg.flu_from_csv),
        });
    }
    let needed = if cfg.quantity == ImuQuantity::Increments { 3 } else { 2 };
    if rows.len() < needed {
        return Err(super::table::data(
            table.path(),
            table.line(),
            "",
            format!("{} data rows; an IMU file needs at least {needed}", rows.len()),
        ));
    }
    Ok(rows)
}

/// Reads the IMU file into cells.
pub(crate) fn read(cfg: &ImuConfig, time: TimeBase) -> Result<ImuRecord, ImportError> {
    let rows = read_rows(cfg, time)?;
    let cells = match cfg.quantity {
        ImuQuantity::Rates => rate_cells(&rows),
        ImuQuantity::Increments => increment_cells(&rows),
    };
    let mut steps: Vec<i64> = rows.windows(2).map(|w| w[1].t_ns - w[0].t_ns).collect();
    let gaps_over = {
        let mut sorted = steps.clone();
        sorted.sort_unstable();
        sorted[sorted.len() / 2] as f64 * 1.5
    };
    steps.retain(|&s| s as f64 > gaps_over);
    Ok(ImuRecord { cells, gaps: steps.len() })
}

fn rate_cells(rows: &[Row]) -> Vec<ImuCell> {
    let n = rows.len();
    let mid = |a: i64, b: i64| a + (b - a) / 2;
    (0..n)
        .map(|k| {
            let t = rows[k].t_ns;
            let start_ns = if k == 0 { t - (mid(t, rows[1].t_ns) - t) } else { mid(rows[k - 1].t_ns, t) };
            let end_ns = if k + 1 == n { t + (t - mid(rows[k - 1].t_ns, t)) } else { mid(t, rows[k + 1].t_ns) };
            ImuCell {
                start_ns,
                end_ns,
                stamp_ns: t,
                rate_flu_radps: rows[k].gyro_flu,
                force_flu_mps2: rows[k].accel_flu,
            }
        })
        .collect()
}

fn increment_cells(rows: &[Row]) -> Vec<ImuCell> {
    rows.windows(2)
        .map(|w| {
            let (start_ns, end_ns) = (w[0].t_ns, w[1].t_ns);
            let dt_s = (end_ns - start_ns) as f64 * 1e-9;
            ImuCell {
                start_ns,
                end_ns,
                stamp_ns: start_ns + (end_ns - start_ns) / 2,
                rate_flu_radps: w[1].gyro_flu.map(|v| v / dt_s),
                force_flu_mps2: w[1].accel_flu.map(|v| v / dt_s),
            }
        })
        .collect()
}

/// The output interval of each stamp: from the midpoint with the previous stamp to the
/// midpoint with the next (the ends mirrored).
fn intervals(stamps_ns: &[i64]) -> Vec<(i64, i64)> {
    let n = stamps_ns.len();
    let mid = |a: i64, b: i64| a + (b - a) / 2;
    (0..n)
        .map(|k| {
            let t = stamps_ns[k];
            match (k.checked_sub(1).map(|p| stamps_ns[p]), stamps_ns.get(k + 1)) {
                (Some(p), Some(&q)) => (mid(p, t), mid(t, q)),
                (None, Some(&q)) => (t - (mid(t, q) - t), mid(t, q)),
                (Some(p), None) => (mid(p, t), t + (t - mid(p, t))),
                (None, None) => (t, t),
            }
        })
        .collect()
}

/// The mean rate (rad/s) and specific force (m/s²), body FLU, over the output interval of each
/// of `stamps_ns` (increasing); `None` where the cells do not cover the interval.
pub(crate) fn means_at(cells: &[ImuCell], stamps_ns: &[i64]) -> Vec<Option<([f64; 3], [f64; 3])>> {
    let mut first = 0usize;
    intervals(stamps_ns)
        .into_iter()
        .map(|(c, d)| {
            while first < cells.len() && cells[first].end_ns <= c {
                first += 1;
            }
            let cell = cells.get(first)?;
            if cell.start_ns == c && cell.end_ns == d {
                return Some((cell.rate_flu_radps, cell.force_flu_mps2));
            }
            let (mut rate, mut force, mut covered_ns) = ([0.0; 3], [0.0; 3], 0i64);
            for cell in cells[first..].iter().take_while(|cell| cell.start_ns < d) {
                let overlap_ns = cell.end_ns.min(d) - cell.start_ns.max(c);
                if overlap_ns <= 0 {
                    continue;
                }
                covered_ns += overlap_ns;
                for i in 0..3 {
                    rate[i] += cell.rate_flu_radps[i] * overlap_ns as f64;
                    force[i] += cell.force_flu_mps2[i] * overlap_ns as f64;
                }
            }
            let width_ns = d - c;
            (width_ns > 0 && covered_ns == width_ns)
                .then(|| (rate.map(|v| v / width_ns as f64), force.map(|v| v / width_ns as f64)))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cell(start_ns: i64, end_ns: i64, w: f64) -> ImuCell {
        ImuCell {
            start_ns,
            end_ns,
            stamp_ns: (start_ns + end_ns) / 2,
            rate_flu_radps: [w; 3],
            force_flu_mps2: [2.0 * w; 3],
        }
    }

    #[test]
    fn a_cell_that_is_the_interval_is_copied_and_others_are_integrated() {
        // Four 5 ms cells of rates 1, 2, 3, 4; output stamps every 10 ms at the cells' joins.
        let cells: Vec<ImuCell> = (0..4).map(|k| cell(k * 5, (k + 1) * 5, (k + 1) as f64)).collect();
        let m = means_at(&cells, &[5, 15]);
        assert_eq!(m[0].unwrap().0, [1.5; 3]); // [0, 10): cells 1 and 2
        assert_eq!(m[1].unwrap().1, [7.0; 3]); // [10, 20): cells 3 and 4, force 2×3.5
        let m = means_at(&cells, &[0, 10, 20]);
        assert!(m[0].is_none(), "[−5, 5) starts before the record");
        assert_eq!(m[1].unwrap().0, [2.5; 3]); // [5, 15): cells 2 and 3
        assert!(m[2].is_none(), "[15, 25) ends after the record");
        let wide: Vec<ImuCell> = (0..3).map(|k| cell(k * 10, (k + 1) * 10, 0.1 * (k + 1) as f64)).collect();
        let m = means_at(&wide, &[5, 15, 25]);
        assert_eq!(m[1].unwrap().0, [0.2; 3], "[10, 20) is the second cell, copied bit for bit");
    }

    #[test]
    fn rate_cells_meet_at_midpoints() {
        let rows: Vec<Row> =
            [0, 10, 30].iter().map(|&t| Row { t_ns: t, gyro_flu: [0.0; 3], accel_flu: [0.0; 3] }).collect();
        let c = rate_cells(&rows);
        let bounds: Vec<(i64, i64)> = c.iter().map(|c| (c.start_ns, c.end_ns)).collect();
        assert_eq!(bounds, [(-5, 5), (5, 20), (20, 40)]);
        assert_eq!(intervals(&[0, 10, 30]), bounds);
    }
}
