//! The briefing's 4-hour survey mission as a reference trajectory at 1 s steps: transit north
//! from the airport, back-and-forth 10 km rows across the patch joined by constant-rate
//! 180° turns, transit back ("RECOMMENDED DATA COLLECTION DESIGN": 70 m/s, 3 min per turn,
//! 1 h to leave and return).
//!
//! F is piecewise constant: a straight row is one segment, a transit leg is split into pieces
//! of `transit_piece_s`, a turn is one segment per second (its velocity and centripetal
//! specific force turn by π/turn_s each second). A constant-rate 180° turn of `turn_s` at
//! 70 m/s is a semicircle 8 km across, but the next row is `row_spacing_m` (280 m) away: the
//! real manoeuvre is a procedure turn whose net displacement is the row spacing. The turn's F
//! (velocity, centripetal force) stays the constant-rate turn's; its ground track — which only
//! the position-dependent navaids (VOR/DME geometry) see — is that semicircle compressed
//! north–south to the row spacing, so every row lies on the patch. On station every segment
//! uses the patch centre's latitude (the patch spans < 0.1°), so all turns of one direction are
//! the same segment and the study caches one Φ/Qd per distinct segment. Must not: know about
//! fixes.

use crate::ins::model::metres_per_rad;
use crate::ins::NavPoint;

use super::config::MissionConfig;

/// One piece of constant dynamics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    pub point: NavPoint,
    /// Where in the mission it is, for plots and logs.
    pub phase: Phase,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Phase {
    TransitOut,
    Row,
    Turn,
    TransitBack,
}

/// The trajectory: for each 1-s step k (from t = k to t = k + 1 s) its segment, and the
/// aircraft's position at the end of the step relative to the patch centre.
#[derive(Debug, Clone)]
pub struct Mission {
    pub step_s: f64,
    pub segments: Vec<Segment>,
    pub step_segment: Vec<usize>,
    pub north_m: Vec<f64>,
    pub east_m: Vec<f64>,
    pub height_m: f64,
    pub rows: usize,
}

impl Mission {
    pub fn steps(&self) -> usize {
        self.step_segment.len()
    }

    /// Builds the mission from its configuration (validated beforehand).
    pub fn build(c: &MissionConfig) -> Mission {
        let height_m = c.height_ft * 0.3048;
        let lat0 = c.latitude_deg.to_radians();
        let v = c.speed_mps;
        let total = (c.duration_h * 3600.0).round() as usize;
        let out_s = (c.transit_out_min * 60.0).round() as usize;
        let back_s = (c.transit_back_min * 60.0).round() as usize;
        let row_s = (c.row_length_km * 1000.0 / v).round().max(1.0) as usize;
        let turn_s = c.turn_s.round().max(1.0) as usize;
        let station_s = total.saturating_sub(out_s + back_s);
        let rows = ((station_s + turn_s) / (row_s + turn_s)).max(usize::from(station_s > 0));
        let mut b = Builder {
            m: Mission {
                step_s: 1.0,
                segments: Vec::new(),
                step_segment: Vec::with_capacity(total),
                north_m: Vec::with_capacity(total),
                east_m: Vec::with_capacity(total),
                height_m,
                rows,
            },
            north_m: 0.0,
            east_m: 0.0,
            lat0,
            height_m,
            piece_s: c.transit_piece_s.round().max(1.0) as usize,
            row_spacing_m: c.row_spacing_m,
            total,
        };
        // The airport is due south of the patch's west end; the transit ends at the first row.
        let half = c.row_length_km * 500.0;
        let north_start = -(out_s as f64) * v - (rows as f64 - 1.0) * c.row_spacing_m * 0.5;
        b.north_m = north_start;
        b.east_m = -half;
        b.straight(out_s, 0.0, v, Phase::TransitOut, true);
        for r in 0..rows {
            let east_bound = r % 2 == 0;
            b.straight(row_s, if east_bound { v } else { -v }, 0.0, Phase::Row, false);
            if r + 1 < rows {
                b.turn(turn_s, v, east_bound);
            }
        }
        let left = total.saturating_sub(b.m.steps());
        b.straight(left, 0.0, -v, Phase::TransitBack, true);
        b.m
    }
}

struct Builder {
    m: Mission,
    north_m: f64,
    east_m: f64,
    lat0: f64,
    height_m: f64,
    piece_s: usize,
    /// North offset between adjacent rows, m: a turn's ground track ends this far north.
    row_spacing_m: f64,
    total: usize,
}

impl Builder {
    fn lat_at(&self, north_m: f64) -> f64 {
        self.lat0 + north_m / metres_per_rad(self.lat0, self.height_m).0
    }

    fn push(&mut self, seg: Segment) -> usize {
        match self.m.segments.iter().position(|s| *s == seg) {
            Some(i) => i,
            None => {
                self.m.segments.push(seg);
                self.m.segments.len() - 1
            }
        }
    }

    /// One step of `seg`, moving the ground track by (d_east, d_north) m.
    fn step(&mut self, seg: usize, d_east_m: f64, d_north_m: f64) {
        if self.m.steps() >= self.total {
            return;
        }
        self.north_m += d_north_m;
        self.east_m += d_east_m;
        self.m.step_segment.push(seg);
        self.m.north_m.push(self.north_m);
        self.m.east_m.push(self.east_m);
    }

    /// A straight leg; transit legs follow the latitude piece by piece.
    fn straight(&mut self, seconds: usize, v_e: f64, v_n: f64, phase: Phase, follow_latitude: bool) {
        let piece = if follow_latitude { self.piece_s } else { seconds.max(1) };
        let mut done = 0;
        while done < seconds {
            let n = piece.min(seconds - done);
            let mid_north = self.north_m + v_n * n as f64 * 0.5;
            let lat = if follow_latitude { self.lat_at(mid_north) } else { self.lat0 };
            let point = NavPoint {
                lat_rad: lat,
                height_m: self.height_m,
                v_east_mps: v_e,
                v_north_mps: v_n,
                f_east_mps2: 0.0,
                f_north_mps2: 0.0,
            };
            let seg = self.push(Segment { point, phase });
            for _ in 0..n {
                self.step(seg, v_e * self.m.step_s, v_n * self.m.step_s);
            }
            done += n;
        }
    }

    /// A constant-rate 180° turn towards the north, from east-bound (counter-clockwise) or
    /// from west-bound (clockwise); each second uses the mid-step heading. The ground track's
    /// north steps are scaled so the turn ends `row_spacing_m` north of where it began.
    fn turn(&mut self, seconds: usize, v: f64, from_east_bound: bool) {
        let rate = std::f64::consts::PI / seconds as f64 * if from_east_bound { 1.0 } else { -1.0 };
        let diameter_m: f64 = (0..seconds).map(|k| v * (rate * (k as f64 + 0.5)).sin().abs() * self.m.step_s).sum();
        let north_scale = if diameter_m > 0.0 { self.row_spacing_m / diameter_m } else { 0.0 };
        let start = if from_east_bound { 0.0 } else { std::f64::consts::PI };
        for k in 0..seconds {
            // Not a heading (clockwise from north): the angle of v from east, counter-clockwise.
            let from_east_ccw_rad = start + rate * (k as f64 + 0.5);
            let (v_e, v_n) = (v * from_east_ccw_rad.cos(), v * from_east_ccw_rad.sin());
            let (f_e, f_n) = (-v * rate * from_east_ccw_rad.sin(), v * rate * from_east_ccw_rad.cos());
            let point = NavPoint {
                lat_rad: self.lat0,
                height_m: self.height_m,
                v_east_mps: v_e,
                v_north_mps: v_n,
                f_east_mps2: f_e,
                f_north_mps2: f_n,
            };
            let seg = self.push(Segment { point, phase: Phase::Turn });
            self.step(seg, v_e * self.m.step_s, v_n * self.m.step_s * north_scale);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The mission of pipelines/lasernav-study.toml.
    fn briefing_config() -> MissionConfig {
        MissionConfig {
            latitude_deg: 35.0,
            height_ft: 500.0,
            speed_mps: 70.0,
            duration_h: 4.0,
            transit_out_min: 30.0,
            transit_back_min: 30.0,
            row_length_km: 10.0,
            row_spacing_m: 280.0,
            turn_s: 180.0,
            transit_piece_s: 60.0,
        }
    }

    #[test]
    fn briefing_mission_is_four_hours_with_repeating_turns() {
        let c = briefing_config();
        let m = Mission::build(&c);
        assert_eq!(m.steps(), 14_400);
        assert_eq!(m.rows, 33); // 33 × 143 s + 32 × 180 s fill the 3 h on station
                                // 2 row directions + 2 × 180 turn seconds + transit pieces.
        assert!(m.segments.len() < 2 + 360 + 70, "{}", m.segments.len());
    }

    #[test]
    fn rows_lie_on_the_patch_row_spacing_apart() {
        // 33 rows of 10 km, 280 m apart, centred on the patch: the turns' ground tracks must
        // end on the next row (not 8 km north, the constant-rate semicircle's diameter).
        let c = briefing_config();
        let m = Mission::build(&c);
        let (out_s, row_s, turn_s) = (1800, 143, 180);
        for r in 0..m.rows {
            let k = out_s + r * (row_s + turn_s) + row_s / 2; // mid-row step
            let want_north = (r as f64 - (m.rows as f64 - 1.0) / 2.0) * 280.0;
            assert!((m.north_m[k] - want_north).abs() < 1e-6, "row {r}: north {} vs {want_north}", m.north_m[k]);
            assert!(m.east_m[k].abs() < 100.0, "row {r}: mid-row east {}", m.east_m[k]);
        }
        let on_station = out_s..out_s + m.rows * (row_s + turn_s) - turn_s;
        let max_north = on_station.clone().map(|k| m.north_m[k].abs()).fold(0.0, f64::max);
        let max_east = on_station.map(|k| m.east_m[k].abs()).fold(0.0, f64::max);
        assert!(max_north <= 16.0 * 280.0 + 1e-6, "{max_north}");
        assert!(max_east < 5000.0 + 4100.0, "{max_east}"); // row ends ± the turn radius (4.0 km)
    }
}
