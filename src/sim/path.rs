//! The planned ground track as a smooth function of time, in the plan's tangent plane (east,
//! north metres about the patch centre): straight transit in, the rows at the planned ground
//! speed, an end-of-row turn of exactly the planned duration between rows, straight transit
//! out.
//!
//! A turn is a straight run-out, a smooth "omega" reversal and a straight run-in: turn away
//! from the next row, turn 180° + twice that towards it, turn back onto its centreline, with
//! the turn rate rising and falling through quintic smooth steps (continuous roll and roll
//! rate) and never above the bank limit's rate g·tan(bank)/v. A time-symmetric rate profile
//! ends the reversal exactly abeam its start, so only the turn-away angle is solved for (by
//! bisection) to land on the next row; the straight legs take up the rest of the planned turn
//! time. Must not: add gusts or attitude (`motion.rs` does), or leave the track discontinuous.

use super::SimError;
use crate::plan::Row;

/// What the aircraft is doing on a segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "row")]
pub enum SegmentKind {
    TransitIn,
    /// A plan row (its index in flight order); the scanner records here.
    Row(usize),
    Turn,
    TransitOut,
}

/// Horizontal kinematics at one instant, tangent plane (east, north): m, m/s, m/s².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    pub position_m: [f64; 2],
    pub velocity_mps: [f64; 2],
    pub acceleration_mps2: [f64; 2],
    pub segment: usize,
}

/// The smooth 180° reversal, in its own frame: starts at the origin heading +x, ends at
/// (0, side·d) heading −x.
#[derive(Debug, Clone)]
struct Reversal {
    speed_mps: f64,
    /// Turn rate magnitude, rad/s, and the side the next row is on (+1 left, −1 right).
    omega_radps: f64,
    side: f64,
    ramp_s: f64,
    /// Centres of the four rate steps and their sizes (rad/s).
    centres_s: [f64; 4],
    steps_radps: [f64; 4],
    duration_s: f64,
    /// Positions at knots every `KNOT_S`.
    knots: Vec<[f64; 2]>,
}

const KNOT_S: f64 = 0.25;
/// Gauss–Legendre 4-point nodes and weights on [−1, 1].
const GL4: [(f64, f64); 4] = [
    (-0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
    (-0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
];

/// Quintic smooth step on u ∈ [−½, ½] (0 below, 1 above) and its integral from −½.
fn step(u: f64) -> (f64, f64) {
    if u <= -0.5 {
        (0.0, 0.0)
    } else if u >= 0.5 {
        (1.0, u)
    } else {
        let x = u + 0.5;
        let s = x * x * x * (10.0 + x * (-15.0 + 6.0 * x));
        let i = x * x * x * x * (2.5 + x * (-3.0 + x));
        (s, i)
    }
}

impl Reversal {
    fn new(speed_mps: f64, omega_radps: f64, side: f64, ramp_s: f64, turn_away_s: f64) -> Reversal {
        let b = std::f64::consts::PI / omega_radps + 2.0 * turn_away_s;
        let c1 = ramp_s / 2.0;
        let centres_s = [c1, c1 + turn_away_s, c1 + turn_away_s + b, c1 + 2.0 * turn_away_s + b];
        let w = side * omega_radps;
        let mut r = Reversal {
            speed_mps,
            omega_radps,
            side,
            ramp_s,
            centres_s,
            steps_radps: [-w, 2.0 * w, -2.0 * w, w],
            duration_s: centres_s[3] + ramp_s / 2.0,
            knots: Vec::new(),
        };
        let n = (r.duration_s / KNOT_S).ceil() as usize + 1;
        let mut p = [0.0, 0.0];
        r.knots.reserve(n + 1);
        r.knots.push(p);
        for k in 0..n {
            let d = r.displacement(k as f64 * KNOT_S, (k + 1) as f64 * KNOT_S);
            p = [p[0] + d[0], p[1] + d[1]];
            r.knots.push(p);
        }
        r
    }

    /// (heading from +x, rad; turn rate, rad/s) at `t_s` from the start of the reversal.
    fn heading(&self, t_s: f64) -> (f64, f64) {
        let (mut chi, mut rate) = (0.0, 0.0);
        for (c, dl) in self.centres_s.iter().zip(self.steps_radps) {
            let (s, i) = step((t_s - c) / self.ramp_s);
            rate += dl * s;
            chi += dl * self.ramp_s * i;
        }
        (chi, rate)
    }

    fn displacement(&self, t0_s: f64, t1_s: f64) -> [f64; 2] {
        let (mid, half) = ((t0_s + t1_s) / 2.0, (t1_s - t0_s) / 2.0);
        let mut d = [0.0, 0.0];
        for (x, w) in GL4 {
            let (chi, _) = self.heading(mid + half * x);
            d[0] += w * half * self.speed_mps * chi.cos();
            d[1] += w * half * self.speed_mps * chi.sin();
        }
        d
    }

    /// Position, velocity, acceleration in the reversal's frame.
    fn at(&self, t_s: f64) -> ([f64; 2], [f64; 2], [f64; 2]) {
        let t = t_s.clamp(0.0, self.duration_s);
        let k = ((t / KNOT_S) as usize).min(self.knots.len() - 2);
        let d = self.displacement(k as f64 * KNOT_S, t);
        let p = [self.knots[k][0] + d[0], self.knots[k][1] + d[1]];
        let (chi, rate) = self.heading(t);
        let (s, c) = chi.sin_cos();
        let v = self.speed_mps;
        (p, [v * c, v * s], [-v * rate * s, v * rate * c])
    }

    /// Lateral offset (toward `side`) at the end.
    fn lateral_m(&self) -> f64 {
        self.side * self.at(self.duration_s).0[1]
    }
}

/// Integral of the smooth step written directly: ∫_{−∞}^{t} S((τ − c)/ramp) dτ.
#[cfg(test)]
fn step_integral(t: f64, c: f64, ramp: f64) -> f64 {
    ramp * step((t - c) / ramp).1
}

#[derive(Debug, Clone)]
enum Shape {
    /// Straight at constant velocity from `start`.
    Line { start_m: [f64; 2], velocity_mps: [f64; 2] },
    /// Run-out, reversal, run-in: `origin` and unit `along` of the row just ended.
    Turn { origin_m: [f64; 2], along: [f64; 2], run_s: f64, reversal: Box<Reversal> },
}

/// One segment of the flight, `[t0_s, t1_s)` from the start of the flight.
#[derive(Debug, Clone)]
pub struct Segment {
    pub kind: SegmentKind,
    pub t0_s: f64,
    pub t1_s: f64,
    shape: Shape,
}

/// The whole ground track.
#[derive(Debug, Clone)]
pub struct FlightPath {
    pub segments: Vec<Segment>,
    pub duration_s: f64,
}

/// Design inputs of the path.
#[derive(Debug, Clone, Copy)]
pub struct PathDesign {
    pub speed_mps: f64,
    pub turn_time_s: f64,
    pub transit_in_s: f64,
    pub transit_out_s: f64,
    pub max_bank_deg: f64,
    pub roll_in_s: f64,
}

fn unit(v: [f64; 2]) -> [f64; 2] {
    let n = v[0].hypot(v[1]);
    [v[0] / n, v[1] / n]
}

/// Solves the reversal that lands `lateral_m` to the side, at the bank-limited rate.
fn design_reversal(d: &PathDesign, side: f64, lateral_m: f64) -> Result<Reversal, SimError> {
    let omega_max = crate::ins::GRAVITY_MPS2 * d.max_bank_deg.to_radians().tan() / d.speed_mps;
    let plain = Reversal::new(d.speed_mps, omega_max, side, d.roll_in_s, 0.0);
    if plain.lateral_m() <= lateral_m {
        // Wide rows: a plain 180° turn at a gentler rate.
        let (mut lo, mut hi) = (omega_max * 1e-3, omega_max);
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            if Reversal::new(d.speed_mps, mid, side, d.roll_in_s, 0.0).lateral_m() > lateral_m {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        return Ok(Reversal::new(d.speed_mps, 0.5 * (lo + hi), side, d.roll_in_s, 0.0));
    }
    let (mut lo, mut hi) = (0.0, std::f64::consts::FRAC_PI_2 / omega_max);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if Reversal::new(d.speed_mps, omega_max, side, d.roll_in_s, mid).lateral_m() > lateral_m {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(Reversal::new(d.speed_mps, omega_max, side, d.roll_in_s, 0.5 * (lo + hi)))
}

impl FlightPath {
    /// Lays out transit, `rows` (in flight order) and the turns between them.
    pub fn new(rows: &[&Row], d: &PathDesign) -> Result<FlightPath, SimError> {
        let mut segments = Vec::new();
        let v = d.speed_mps;
        let ends = |r: &Row| ([r.start.east_m, r.start.north_m], [r.end.east_m, r.end.north_m]);
        let Some(first) = rows.first() else { return Err(SimError::Path("no rows to fly".into())) };
        let (s0, e0) = ends(first);
        let dir0 = unit([e0[0] - s0[0], e0[1] - s0[1]]);
        let mut t = 0.0;
        if d.transit_in_s > 0.0 {
            let start_m = [s0[0] - dir0[0] * v * d.transit_in_s, s0[1] - dir0[1] * v * d.transit_in_s];
            let shape = Shape::Line { start_m, velocity_mps: [v * dir0[0], v * dir0[1]] };
            segments.push(Segment { kind: SegmentKind::TransitIn, t0_s: 0.0, t1_s: d.transit_in_s, shape });
            t = d.transit_in_s;
        }
        for (k, row) in rows.iter().enumerate() {
            let (s, e) = ends(row);
            let dir = unit([e[0] - s[0], e[1] - s[1]]);
            let row_s = row.length_m / v;
            let shape = Shape::Line { start_m: s, velocity_mps: [v * dir[0], v * dir[1]] };
            segments.push(Segment { kind: SegmentKind::Row(row.index), t0_s: t, t1_s: t + row_s, shape });
            t += row_s;
            let Some(next) = rows.get(k + 1) else { continue };
            let (ns, ne) = ends(next);
            let ndir = unit([ne[0] - ns[0], ne[1] - ns[1]]);
            let rel = [ns[0] - e[0], ns[1] - e[1]];
            let along_m = rel[0] * dir[0] + rel[1] * dir[1];
            let left_m = -rel[0] * dir[1] + rel[1] * dir[0];
            let reversed = ndir[0] * dir[0] + ndir[1] * dir[1] < -0.999_999;
            if !reversed || along_m.abs() > 1e-3 * left_m.abs().max(1.0) || left_m.abs() < 1.0 {
                return Err(SimError::Path(format!(
                    "rows {} and {} are not a back-sweep pair side by side (along {along_m:.3} m, across {left_m:.3} m)",
                    row.index, next.index
                )));
            }
            let side = left_m.signum();
            let reversal = design_reversal(d, side, left_m.abs())?;
            let run_s = (d.turn_time_s - reversal.duration_s) / 2.0;
            if run_s < 0.0 {
                return Err(SimError::Path(format!(
                    "the planned turn of {:.0} s is shorter than the {:.0} s a reversal over {:.0} m takes at \
                     {:.0}° bank; raise flight.max_bank_deg or the plan's turn_time_s",
                    d.turn_time_s,
                    reversal.duration_s,
                    left_m.abs(),
                    d.max_bank_deg
                )));
            }
            let shape = Shape::Turn { origin_m: e, along: dir, run_s, reversal: Box::new(reversal) };
            segments.push(Segment { kind: SegmentKind::Turn, t0_s: t, t1_s: t + d.turn_time_s, shape });
            t += d.turn_time_s;
        }
        let last = rows[rows.len() - 1];
        let (s, e) = ends(last);
        let dir = unit([e[0] - s[0], e[1] - s[1]]);
        let shape = Shape::Line { start_m: e, velocity_mps: [v * dir[0], v * dir[1]] };
        segments.push(Segment { kind: SegmentKind::TransitOut, t0_s: t, t1_s: t + d.transit_out_s, shape });
        t += d.transit_out_s;
        Ok(FlightPath { segments, duration_s: t })
    }

    /// The segment index at `t_s` (the last one beyond the end).
    pub fn segment_at(&self, t_s: f64) -> usize {
        self.segments.partition_point(|s| s.t1_s <= t_s).min(self.segments.len() - 1)
    }

    /// Horizontal kinematics at `t_s` from the start of the flight.
    pub fn at(&self, t_s: f64) -> Kinematics {
        let segment = self.segment_at(t_s);
        let seg = &self.segments[segment];
        let tau = t_s - seg.t0_s;
        let (position_m, velocity_mps, acceleration_mps2) = match &seg.shape {
            Shape::Line { start_m, velocity_mps } => {
                ([start_m[0] + velocity_mps[0] * tau, start_m[1] + velocity_mps[1] * tau], *velocity_mps, [0.0, 0.0])
            }
            Shape::Turn { origin_m, along, run_s, reversal } => {
                let v = reversal.speed_mps;
                let (p, vel, acc) = if tau < *run_s {
                    ([v * tau, 0.0], [v, 0.0], [0.0, 0.0])
                } else if tau < run_s + reversal.duration_s {
                    let (p, vel, acc) = reversal.at(tau - run_s);
                    ([p[0] + v * run_s, p[1]], vel, acc)
                } else {
                    let (p, _, _) = reversal.at(reversal.duration_s);
                    let back = tau - run_s - reversal.duration_s;
                    ([p[0] + v * run_s - v * back, p[1]], [-v, 0.0], [0.0, 0.0])
                };
                // Turn frame (x along the row just ended, y to its left) to east/north.
                let rot = |q: [f64; 2]| [q[0] * along[0] - q[1] * along[1], q[0] * along[1] + q[1] * along[0]];
                let pr = rot(p);
                ([origin_m[0] + pr[0], origin_m[1] + pr[1]], rot(vel), rot(acc))
            }
        };
        Kinematics { position_m, velocity_mps, acceleration_mps2, segment }
    }

    /// The turn's peak rate (rad/s) and its turn-away time (s), for reports.
    pub fn turn_figures(&self) -> Option<(f64, f64)> {
        self.segments.iter().find_map(|s| match &s.shape {
            Shape::Turn { reversal, .. } => Some((reversal.omega_radps, reversal.centres_s[1] - reversal.centres_s[0])),
            _ => None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heading_is_the_integral_of_the_rate() {
        let r = Reversal::new(70.0, 0.0653, 1.0, 5.0, 12.0);
        let total = r.heading(r.duration_s + 10.0).0;
        assert!((total - std::f64::consts::PI).abs() < 1e-12, "{total}");
        // Heading by the step integrals directly, and a numerical derivative against the rate.
        for t in [0.5, 3.0, 17.2, 40.0, r.duration_s - 1.0] {
            let direct: f64 =
                r.centres_s.iter().zip(r.steps_radps).map(|(c, dl)| dl * step_integral(t, *c, r.ramp_s)).sum();
            assert!((direct - r.heading(t).0).abs() < 1e-12);
            let h = 1e-4;
            let num = (r.heading(t + h).0 - r.heading(t - h).0) / (2.0 * h);
            assert!((num - r.heading(t).1).abs() < 1e-7);
        }
    }

    #[test]
    fn reversal_ends_abeam_on_the_next_row() {
        let d = PathDesign {
            speed_mps: 70.0,
            turn_time_s: 180.0,
            transit_in_s: 0.0,
            transit_out_s: 0.0,
            max_bank_deg: 25.0,
            roll_in_s: 5.0,
        };
        for (side, lateral) in [(1.0, 280.0), (-1.0, 280.0), (1.0, 3000.0)] {
            let r = design_reversal(&d, side, lateral).unwrap();
            let (p, v, _) = r.at(r.duration_s);
            assert!(p[0].abs() < 1e-6 && (side * p[1] - lateral).abs() < 1e-6, "{p:?}");
            assert!((v[0] + 70.0).abs() < 1e-9 && v[1].abs() < 1e-9);
        }
    }
}
