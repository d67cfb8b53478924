//! Dovetail analysis: how adjacent rows meet on the ground. Each row's footprint is bounded
//! by the ground tracks of its two edge samples (sample centres 0.5 and N − 0.5, the aligned
//! coordinates). Rows are ordered across track; for each adjacent pair the facing edges are
//! compared at stations every `STATION_M` along the pair's common length: the across-track
//! distance between them is the overlap width (negative: a gap). The report gives the width
//! (min, mean, max), overlap and gap areas, and the planned overlap when known;
//! `coverage.geojson` (WGS-84 lon/lat, RFC 7946) holds the footprints and every contiguous
//! overlap and gap as polygons with their area and widths.
//! Must not: fill a gap, or read pixels (it works on the edge tracks).

use crate::geo::Utm;

/// Along-track spacing of the comparison stations, m.
const STATION_M: f64 = 5.0;

/// The ground track of a row's two edges, grid metres, in line order.
#[derive(Debug, Clone, Default)]
pub struct RowEdges {
    pub row: usize,
    pub left: Vec<(f64, f64)>,
    pub right: Vec<(f64, f64)>,
}

/// Figures of one adjacent row pair.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PairCoverage {
    pub rows: (usize, usize),
    pub length_m: f64,
    pub min_width_m: f64,
    pub mean_width_m: f64,
    pub max_width_m: f64,
    pub overlap_area_m2: f64,
    pub gap_area_m2: f64,
    pub planned_overlap_m: Option<f64>,
}

/// A contiguous overlap or gap.
struct Piece {
    kind: &'static str,
    rows: (usize, usize),
    polygon: Vec<(f64, f64)>,
    area_m2: f64,
    min_width_m: f64,
    max_width_m: f64,
}

fn interp(track: &[(f64, f64)], u: f64) -> Option<f64> {
    // `track` as (along, across), sorted by along.
    let k = track.partition_point(|p| p.0 < u);
    if k == 0 || k == track.len() {
        return None;
    }
    let (a, b) = (track[k - 1], track[k]);
    let f = if b.0 > a.0 { (u - a.0) / (b.0 - a.0) } else { 0.0 };
    Some(a.1 + (b.1 - a.1) * f)
}

/// Points along an edge, east and north, m.
type Polyline = Vec<(f64, f64)>;

/// The pair figures and coverage.geojson text.
pub fn analyse(rows: &[RowEdges], utm: &Utm, planned_overlap_m: Option<f64>) -> (Vec<PairCoverage>, String) {
    // One along-track axis for the patch: the mean direction of the rows' centre tracks
    // (rows flown in opposite directions count the same).
    let mut axis = (0.0, 0.0);
    for r in rows {
        if let (Some(a), Some(b)) = (r.left.first(), r.left.last()) {
            let (de, dn) = (b.0 - a.0, b.1 - a.1);
            let s = if axis.0 * de + axis.1 * dn < 0.0 { -1.0 } else { 1.0 };
            axis = (axis.0 + s * de, axis.1 + s * dn);
        }
    }
    let norm = axis.0.hypot(axis.1).max(1e-12);
    let (ue, un) = (axis.0 / norm, axis.1 / norm);
    let to_uv = |p: &(f64, f64)| (p.0 * ue + p.1 * un, -p.0 * un + p.1 * ue);
    let from_uv = |u: f64, v: f64| (u * ue - v * un, u * un + v * ue);
    let sorted = |t: &[(f64, f64)]| {
        let mut v: Vec<(f64, f64)> = t.iter().map(to_uv).collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    };
    // Rows ordered across track; each with its lower (smaller v) and upper edge.
    let mut order: Vec<(f64, usize, Polyline, Polyline)> = rows
        .iter()
        .enumerate()
        .filter(|(_, r)| r.left.len() >= 2 && r.right.len() >= 2)
        .map(|(k, r)| {
            let (l, rt) = (sorted(&r.left), sorted(&r.right));
            let mean = |t: &[(f64, f64)]| t.iter().map(|p| p.1).sum::<f64>() / t.len() as f64;
            let (lo, hi) = if mean(&l) < mean(&rt) { (l, rt) } else { (rt, l) };
            (0.5 * (mean(&lo) + mean(&hi)), k, lo, hi)
        })
        .collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut pairs = Vec::new();
    let mut pieces = Vec::new();
    for w in order.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let (ra, rb) = (rows[a.1].row, rows[b.1].row);
        let (a_up, b_lo) = (&a.3, &b.2);
        let u0 = a_up[0].0.max(b_lo[0].0);
        let u1 = a_up[a_up.len() - 1].0.min(b_lo[b_lo.len() - 1].0);
        if u1 <= u0 {
            continue;
        }
        let n = ((u1 - u0) / STATION_M).ceil() as usize + 1;
        let step = (u1 - u0) / (n - 1) as f64;
        let st: Vec<(f64, f64, f64)> = (0..n)
            .filter_map(|i| {
                let u = u0 + step * i as f64;
                Some((u, interp(a_up, u)?, interp(b_lo, u)?))
            })
            .collect();
        if st.len() < 2 {
            continue;
        }
        let width = |s: &(f64, f64, f64)| s.1 - s.2;
        let (mut overlap, mut gap) = (0.0, 0.0);
        for p in st.windows(2) {
            let (w0, w1) = (width(&p[0]), width(&p[1]));
            let du = p[1].0 - p[0].0;
            overlap += 0.5 * (w0.max(0.0) + w1.max(0.0)) * du;
            gap += 0.5 * ((-w0).max(0.0) + (-w1).max(0.0)) * du;
        }
        let widths: Vec<f64> = st.iter().map(width).collect();
        pairs.push(PairCoverage {
            rows: (ra, rb),
            length_m: st[st.len() - 1].0 - st[0].0,
            min_width_m: widths.iter().copied().fold(f64::INFINITY, f64::min),
            mean_width_m: widths.iter().sum::<f64>() / widths.len() as f64,
            max_width_m: widths.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            overlap_area_m2: overlap,
            gap_area_m2: gap,
            planned_overlap_m,
        });
        // Contiguous runs of one sign become polygons between the facing edges.
        let mut i = 0;
        while i < st.len() {
            let positive = width(&st[i]) >= 0.0;
            let mut j = i;
            while j + 1 < st.len() && (width(&st[j + 1]) >= 0.0) == positive {
                j += 1;
            }
            if j > i {
                let run = &st[i..=j];
                let mut poly: Vec<(f64, f64)> = run.iter().map(|s| from_uv(s.0, s.1)).collect();
                poly.extend(run.iter().rev().map(|s| from_uv(s.0, s.2)));
                let area: f64 =
                    run.windows(2).map(|p| 0.5 * (width(&p[0]) + width(&p[1])).abs() * (p[1].0 - p[0].0)).sum();
                let ws: Vec<f64> = run.iter().map(|s| width(s).abs()).collect();
                pieces.push(Piece {
                    kind: if positive { "overlap" } else { "gap" },
                    rows: (ra, rb),
                    polygon: poly,
                    area_m2: area,
                    min_width_m: ws.iter().copied().fold(f64::INFINITY, f64::min),
                    max_width_m: ws.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                });
            }
            i = j + 1;
        }
    }
    (pairs, geojson(rows, &pieces, utm))
}

fn ring(points: &[(f64, f64)], utm: &Utm) -> serde_json::Value {
    let mut ring: Vec<serde_json::Value> = points
        .iter()
        .map(|&(e, n)| {
            let (lat, lon) = utm.inverse(e, n);
            serde_json::json!([(lon * 1e9).round() / 1e9, (lat * 1e9).round() / 1e9])
        })
        .collect();
    if let Some(first) = ring.first().cloned() {
        ring.push(first);
    }
    serde_json::json!([ring])
}

fn geojson(rows: &[RowEdges], pieces: &[Piece], utm: &Utm) -> String {
    let mut features = Vec::new();
    for r in rows.iter().filter(|r| r.left.len() >= 2) {
        let mut poly = r.left.clone();
        poly.extend(r.right.iter().rev());
        features.push(serde_json::json!({
            "type": "Feature",
            "properties": {"kind": "footprint", "row": r.row},
            "geometry": {"type": "Polygon", "coordinates": ring(&poly, utm)},
        }));
    }
    for p in pieces {
        features.push(serde_json::json!({
            "type": "Feature",
            "properties": {
                "kind": p.kind,
                "row_a": p.rows.0,
                "row_b": p.rows.1,
                "area_m2": (p.area_m2 * 100.0).round() / 100.0,
                "min_width_m": (p.min_width_m * 1000.0).round() / 1000.0,
                "max_width_m": (p.max_width_m * 1000.0).round() / 1000.0,
            },
            "geometry": {"type": "Polygon", "coordinates": ring(&p.polygon, utm)},
        }));
    }
    let doc = serde_json::json!({"type": "FeatureCollection", "features": features});
    serde_json::to_string_pretty(&doc).unwrap_or_default() + "\n"
}
