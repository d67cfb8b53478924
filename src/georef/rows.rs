//! Flight rows from the trajectory: the scan lines are cut into straight segments between
//! turns. A line is straight when the heading changes by less than 1.5° over the second
//! around it (a rate-one turn is 3°/s). A row is a run of straight lines; it breaks where the
//! line stamps jump (the recorder paused, > 1 s), where lines stop being straight for more
//! than 2 s, or where the heading leaves the row’s heading by more than 30° for more than 2 s
//! (a short attitude manoeuvre inside a row stays in it). Segments shorter than `min_lines` (turn
//! fragments) are dropped and counted.
//! Must not: read the tape (the caller passes the stamps).

use super::PoseSource;
use crate::geo::frames::euler_deg_of_quat_enu_from_flu;

/// A row: a half-open range of scan-line indices (tape line numbers) and its mean heading.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RowSpan {
    /// 1-based row number (`row_NN`).
    pub number: usize,
    pub first_line: usize,
    pub end_line: usize,
    pub heading_deg: f64,
}

impl RowSpan {
    pub fn lines(&self) -> usize {
        self.end_line - self.first_line
    }
}

fn angle_diff_deg(a: f64, b: f64) -> f64 {
    ((a - b + 540.0).rem_euclid(360.0) - 180.0).abs()
}

/// Cuts the lines (stamps in UTC seconds) into rows.
pub fn find_rows(stamps_s: &[f64], poses: &dyn PoseSource, min_lines: usize) -> Vec<RowSpan> {
    let heading: Vec<Option<f64>> = stamps_s
        .iter()
        .map(|&t| poses.pose_at(t).ok().map(|p| euler_deg_of_quat_enu_from_flu(&p.enu_from_body).2))
        .collect();
    let (t0, t1) = poses.span_s();
    let heading_at =
        |t: f64| poses.pose_at(t.clamp(t0, t1)).ok().map(|p| euler_deg_of_quat_enu_from_flu(&p.enu_from_body).2);
    let straight: Vec<bool> = stamps_s
        .iter()
        .map(|&t| match (heading_at(t - 0.5), heading_at(t + 0.5)) {
            (Some(a), Some(b)) => angle_diff_deg(a, b) < 1.5,
            _ => false,
        })
        .collect();
    let mut rows = Vec::new();
    let mut i = 0;
    while i < stamps_s.len() {
        let Some(h0) = heading[i].filter(|_| straight[i]) else {
            i += 1;
            continue;
        };
        let start = i;
        let (mut sum_e, mut sum_n) = (0.0, 0.0);
        let mut reference = h0;
        let mut last_good = i;
        let mut j = i;
        while j < stamps_s.len() {
            if j > start && stamps_s[j] - stamps_s[j - 1] > 1.0 {
                break;
            }
            let Some(h) = heading[j] else { break };
            if straight[j] && angle_diff_deg(h, reference) <= 30.0 {
                last_good = j;
                if j - start < 50 {
                    sum_e += h.to_radians().sin();
                    sum_n += h.to_radians().cos();
                    reference = crate::geo::heading_deg_of(sum_e, sum_n);
                }
            } else if stamps_s[j] - stamps_s[last_good] > 2.0 {
                break;
            }
            j += 1;
        }
        let end = last_good + 1;
        if end - start >= min_lines {
            rows.push(RowSpan { number: rows.len() + 1, first_line: start, end_line: end, heading_deg: reference });
        }
        i = end.max(i + 1);
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geo::Geodetic;
    use crate::georef::TrajectoryTable;

    #[test]
    fn two_rows_and_a_turn() {
        let p = Geodetic::new(32.8, -106.25, 1350.0);
        // North for 10 s, a 180° turn over 20 s, south for 10 s; a 0.5 s yaw jolt in row 1.
        let mut epochs = Vec::new();
        for k in 0..=2000 {
            let t = k as f64 * 0.02;
            let h = if t < 10.0 {
                if (4.0..4.5).contains(&t) {
                    40.0
                } else {
                    0.0
                }
            } else if t < 30.0 {
                (t - 10.0) * 9.0
            } else {
                180.0
            };
            epochs.push((t, p, [0.0, 0.0, h]));
        }
        let table = TrajectoryTable::from_euler(&epochs).unwrap();
        let stamps: Vec<f64> = (0..2800).map(|k| k as f64 / 70.0).collect();
        let rows = find_rows(&stamps, &table, 100);
        assert_eq!(rows.len(), 2, "{rows:?}");
        assert!(rows[0].first_line == 0 && rows[0].end_line >= 650 && rows[0].end_line < 760, "{rows:?}");
        assert!((rows[1].heading_deg - 180.0).abs() < 1.0 && rows[1].end_line == 2800, "{rows:?}");
    }
}
