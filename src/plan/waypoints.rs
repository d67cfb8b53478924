//! INS waypoints and LASERNAV II flight plans: the waypoints that point the aircraft down each
//! row (row start, every `spacing_m`, row end), in flight order, grouped into flight plans of
//! 2–20 waypoints that are strung together; the first 255 (at most 20 plans) live in
//! LASERNAV II, the rest in the supplementary navaid (the GPS receiver).
//! Must not: judge whether the load is acceptable (`budget.rs` does), or know about markers.

use serde::{Deserialize, Serialize};

use super::rows::{stations_m, PatchAxes, PlanPoint, Row};
use super::validate::Spec;

/// The waypoint limits of LASERNAV II (the briefing's "constraints on use").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct LasernavLimits {
    /// Total waypoint capacity.
    pub max_waypoints: usize,
    /// Flight plans the waypoints can be distributed over.
    pub max_flight_plans: usize,
    pub min_waypoints_per_flight_plan: usize,
    pub max_waypoints_per_flight_plan: usize,
}

/// LASERNAV II: 255 waypoints in up to 20 flight plans of 2 to 20 waypoints each.
pub const LASERNAV: LasernavLimits = LasernavLimits {
    max_waypoints: 255,
    max_flight_plans: 20,
    min_waypoints_per_flight_plan: 2,
    max_waypoints_per_flight_plan: 20,
};

/// Where a waypoint is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Store {
    /// LASERNAV II's own waypoint memory.
    Ins,
    /// The supplementary navaid's (GPS receiver's) waypoint memory.
    Supplementary,
}

/// One waypoint, in flight order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Waypoint {
    /// 1-based number in flight order.
    pub id: usize,
    /// Row index (0-based) the waypoint belongs to.
    pub row: usize,
    /// Distance from the row's start, m.
    pub along_row_m: f64,
    pub point: PlanPoint,
    pub store: Store,
    /// 1-based number of the flight plan holding it (plans are numbered across both stores).
    pub flight_plan: usize,
    /// 1-based position within its flight plan.
    pub index_in_plan: usize,
}

/// One flight plan: a run of consecutive waypoints.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FlightPlan {
    /// 1-based number; plans are flown in order, each strung to the next.
    pub number: usize,
    pub store: Store,
    /// Id of its first waypoint.
    pub first_waypoint: usize,
    pub waypoint_count: usize,
}

/// How the waypoints load LASERNAV II and the supplementary navaid.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct WaypointLoad {
    pub per_row: usize,
    pub total: usize,
    pub per_flight_plan: usize,
    /// What LASERNAV II can hold with plans of this size: min(255, 20 × per plan).
    pub ins_capacity: usize,
    pub ins_used: usize,
    pub ins_flight_plans: usize,
    /// Waypoints beyond LASERNAV II's capacity (the briefing's "additional GPS waypoints").
    pub supplementary_needed: usize,
    pub supplementary_capacity: usize,
    pub supplementary_flight_plans: usize,
}

/// Sizes of consecutive flight plans for `count` waypoints, `per_plan` each, the last one
/// taking the rest; a last plan of a single waypoint (below the minimum of 2) takes one from
/// the plan before it, or joins it when that plan has only 2.
pub fn plan_sizes(count: usize, per_plan: usize) -> Vec<usize> {
    let mut sizes = vec![per_plan; count / per_plan];
    if !count.is_multiple_of(per_plan) {
        sizes.push(count % per_plan);
    }
    let n = sizes.len();
    if n >= 2 && sizes[n - 1] < LASERNAV.min_waypoints_per_flight_plan {
        if sizes[n - 2] > LASERNAV.min_waypoints_per_flight_plan {
            sizes[n - 2] -= 1;
            sizes[n - 1] += 1;
        } else {
            let last = sizes.pop().unwrap_or(0);
            sizes[n - 2] += last;
        }
    }
    sizes
}

/// Places the waypoints of every row and groups them into flight plans.
pub fn place_waypoints(spec: &Spec, axes: &PatchAxes, rows: &[Row]) -> (Vec<Waypoint>, Vec<FlightPlan>, WaypointLoad) {
    let stations = stations_m(spec.along_m, spec.waypoint_spacing_m);
    let half_m = spec.along_m / 2.0;
    let mut waypoints = Vec::with_capacity(rows.len() * stations.len());
    for row in rows {
        let sign = if row.index % 2 == 0 { 1.0 } else { -1.0 };
        for &d in &stations {
            let point = axes.point(sign * (d - half_m), row.across_m);
            waypoints.push(Waypoint {
                id: waypoints.len() + 1,
                row: row.index,
                along_row_m: d,
                point,
                store: Store::Ins,
                flight_plan: 0,
                index_in_plan: 0,
            });
        }
    }

    let per_plan = spec.waypoints_per_flight_plan;
    let total = waypoints.len();
    let ins_capacity = LASERNAV.max_waypoints.min(LASERNAV.max_flight_plans * per_plan);
    let mut ins_used = total.min(ins_capacity);
    // Keep a supplementary share of one waypoint from forming a one-point plan.
    if total - ins_used == 1 && ins_used > LASERNAV.min_waypoints_per_flight_plan {
        ins_used -= 1;
    }
    let ins_sizes = plan_sizes(ins_used, per_plan);
    let supplementary_sizes = plan_sizes(total - ins_used, per_plan);

    let mut plans = Vec::with_capacity(ins_sizes.len() + supplementary_sizes.len());
    let mut next = 0usize;
    for (store, sizes) in [(Store::Ins, &ins_sizes), (Store::Supplementary, &supplementary_sizes)] {
        for &size in sizes {
            let number = plans.len() + 1;
            for (k, w) in waypoints[next..next + size].iter_mut().enumerate() {
                w.store = store;
                w.flight_plan = number;
                w.index_in_plan = k + 1;
            }
            plans.push(FlightPlan { number, store, first_waypoint: next + 1, waypoint_count: size });
            next += size;
        }
    }

    let load = WaypointLoad {
        per_row: stations.len(),
        total,
        per_flight_plan: per_plan,
        ins_capacity,
        ins_used,
        ins_flight_plans: ins_sizes.len(),
        supplementary_needed: total - ins_used,
        supplementary_capacity: spec.supplementary_waypoint_capacity,
        supplementary_flight_plans: supplementary_sizes.len(),
    };
    (waypoints, plans, load)
}

/// The most waypoints per row that fit `capacity` waypoints over `rows` rows, and the spacing
/// that gives that many on a row of `length_m`: `None` when even two per row (start and end)
/// do not fit.
pub fn spacing_to_fit(capacity: usize, rows: usize, length_m: f64) -> Option<(usize, f64)> {
    let per_row = capacity / rows.max(1);
    if per_row < 2 {
        return None;
    }
    Some((per_row, length_m / (per_row - 1) as f64))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn briefing_flight_plans() {
        // The briefing: 255 waypoints "using 13 (≈ 255/20) mission plans"; 165 in 9; 253 in 13.
        assert_eq!(plan_sizes(255, 20).len(), 13);
        assert_eq!(plan_sizes(255, 20)[12], 15);
        assert_eq!(plan_sizes(165, 20).len(), 9);
        assert_eq!(plan_sizes(253, 20).len(), 13);
        assert_eq!(plan_sizes(141, 20).len(), 8);
    }

    #[test]
    fn no_single_waypoint_plan() {
        assert_eq!(plan_sizes(41, 20), vec![20, 19, 2]);
        assert_eq!(plan_sizes(40, 20), vec![20, 20]);
        // Plans of 2 cannot give one away: the lone waypoint joins the plan before it.
        assert_eq!(plan_sizes(5, 2), vec![2, 3]);
        assert_eq!(plan_sizes(0, 20), Vec::<usize>::new());
    }

    #[test]
    fn spacing_that_fits() {
        // 24 rows in 255 waypoints: 10 per row, 9 intervals of 1111.1 m on a 10 km row.
        let (per_row, spacing_m) = spacing_to_fit(255, 24, 10_000.0).unwrap();
        assert_eq!(per_row, 10);
        assert!((spacing_m - 1111.111).abs() < 1e-3);
        assert_eq!(spacing_to_fit(255, 200, 10_000.0), None);
    }
}
