//! The report's map as inline SVG: the smoothed track, and when the tape was georeferenced the
//! rows' footprints (their grid boxes), the retroreflector sightings with their residual vectors
//! (exaggerated, the factor printed), a scale bar and north; and a small thumbnail of the track
//! for the batch's index. Coordinates are the grid's UTM metres when there is a grid, else east
//! and north of a local frame at the track's first point.
//! Must not: read files or compute results; it draws what the reports hold.

use std::fmt::Write;

use crate::geo::Utm;
use crate::geo::{Geodetic, LocalFrame};
use crate::smooth::report::TrackPoint;
use crate::strips::GeorefSummary;

/// Width of the map, SVG user units (CSS pixels at 100 %).
const MAP_WIDTH: f64 = 1000.0;
/// The tallest the map is drawn; a track taller than wide is scaled to fit.
const MAP_MAX_HEIGHT: f64 = 640.0;
/// The longest residual vector drawn, user units (the exaggeration is chosen for it).
const RESIDUAL_DRAWN: f64 = 45.0;
/// Height of the band below the drawing with the scale bar and the legend.
const LEGEND_BAND: f64 = 30.0;

/// Map metres: UTM of the grid, or a local ENU frame.
enum Projection {
    Utm(Utm),
    Local(LocalFrame),
}

impl Projection {
    fn of(track: &[TrackPoint], georef: Option<&GeorefSummary>) -> Projection {
        if let Some(utm) = georef.and_then(|g| Utm::from_epsg(g.epsg).ok()) {
            return Projection::Utm(utm);
        }
        let (lat, lon) = track.first().map_or((0.0, 0.0), |p| (p.lat_deg, p.lon_deg));
        Projection::Local(LocalFrame::new(Geodetic::new(lat, lon, 0.0)))
    }
    fn east_north_m(&self, p: &TrackPoint) -> (f64, f64) {
        match self {
            Projection::Utm(u) => u.forward(p.lat_deg, p.lon_deg),
            Projection::Local(f) => {
                let e = f.enu_from_geodetic(&Geodetic::new(p.lat_deg, p.lon_deg, 0.0));
                (e.east_m, e.north_m)
            }
        }
    }
    fn caption(&self) -> String {
        match self {
            Projection::Utm(u) => format!("EPSG:{} (UTM), m", u.epsg()),
            Projection::Local(_) => "east / north of the first epoch, m".into(),
        }
    }
}

/// Metres to the SVG's user units: equal scale on both axes, north up.
struct View {
    e0: f64,
    n1: f64,
    scale: f64,
    margin: f64,
    width: f64,
    height: f64,
}

impl View {
    fn fit(points: &[(f64, f64)], width: f64, max_height: f64, margin: f64) -> View {
        let (mut e0, mut e1, mut n0, mut n1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for &(e, n) in points.iter().filter(|(e, n)| e.is_finite() && n.is_finite()) {
            (e0, e1, n0, n1) = (e0.min(e), e1.max(e), n0.min(n), n1.max(n));
        }
        if !e0.is_finite() {
            (e0, e1, n0, n1) = (0.0, 1.0, 0.0, 1.0);
        }
        let pad = 0.03 * (e1 - e0).max(n1 - n0).max(1.0);
        (e0, e1, n0, n1) = (e0 - pad, e1 + pad, n0 - pad, n1 + pad);
        let inner_w = width - 2.0 * margin;
        let inner_h = max_height - 2.0 * margin;
        let scale = (inner_w / (e1 - e0)).min(inner_h / (n1 - n0));
        let height = (n1 - n0) * scale + 2.0 * margin;
        // Centre horizontally when the height limited the scale.
        let e0 = e0 - (inner_w / scale - (e1 - e0)) / 2.0;
        View { e0, n1, scale, margin, width, height }
    }
    fn xy(&self, e: f64, n: f64) -> (f64, f64) {
        (self.margin + (e - self.e0) * self.scale, self.margin + (self.n1 - n) * self.scale)
    }
}

/// 1, 2 or 5 × 10ⁿ, the largest not above `x`.
fn nice_below(x: f64) -> f64 {
    if x <= 0.0 || !x.is_finite() {
        return 1.0;
    }
    let p = 10f64.powf(x.log10().floor());
    [5.0, 2.0, 1.0].into_iter().map(|m| m * p).find(|v| *v <= x).unwrap_or(p)
}

fn polyline(out: &mut String, view: &View, points: &[(f64, f64)], style: &str) {
    out.push_str("<polyline fill=\"none\" ");
    out.push_str(style);
    out.push_str(" points=\"");
    for (i, &(e, n)) in points.iter().enumerate() {
        let (x, y) = view.xy(e, n);
        let _ = write!(out, "{}{x:.1},{y:.1}", if i == 0 { "" } else { " " });
    }
    out.push_str("\"/>\n");
}

/// The map of a tape: the track, and the georeferencing's footprints and sightings.
pub fn map_svg(track: &[TrackPoint], georef: Option<&GeorefSummary>) -> String {
    let proj = Projection::of(track, georef);
    let line: Vec<(f64, f64)> = track.iter().map(|p| proj.east_north_m(p)).collect();
    let mut extent = line.clone();
    let boxes: Vec<(usize, f64, f64, f64, f64)> = georef.map_or(Vec::new(), |g| {
        g.rows
            .iter()
            .map(|r| {
                let (w, h) = (r.cols as f64 * g.pixel_m, r.rows as f64 * g.pixel_m);
                (r.row.number, r.grid_left_m, r.grid_top_m - h, r.grid_left_m + w, r.grid_top_m)
            })
            .collect()
    });
    for b in &boxes {
        extent.extend([(b.1, b.2), (b.3, b.4)]);
    }
    let sightings = georef.map_or(&[][..], |g| &g.sightings[..]);
    extent.extend(sightings.iter().map(|s| (s.survey_east_m, s.survey_north_m)));
    let view = View::fit(&extent, MAP_WIDTH, MAP_MAX_HEIGHT, 36.0);
    let mut out = format!(
        "<svg class=\"map\" xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 {w:.0} {h:.0}\" width=\"{w:.0}\" height=\"{h:.0}\" role=\"img\" aria-label=\"map of the track\">\n\
         <rect x=\"0\" y=\"0\" width=\"{w:.0}\" height=\"{h:.0}\" fill=\"#fff\"/>\
         <rect x=\"0\" y=\"0\" width=\"{w:.0}\" height=\"{hm:.0}\" fill=\"#fafaf7\" stroke=\"#ccc\"/>\n",
        w = view.width,
        h = view.height + LEGEND_BAND,
        hm = view.height
    );
    for &(number, e0, n0, e1, n1) in &boxes {
        let (x0, y0) = view.xy(e0, n1);
        let (x1, y1) = view.xy(e1, n0);
        let _ = writeln!(
            out,
            "<rect x=\"{x0:.1}\" y=\"{y0:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"#4a90d9\" fill-opacity=\"0.13\" stroke=\"#4a90d9\" stroke-width=\"1\"/>\
             <text x=\"{:.1}\" y=\"{:.1}\" font-size=\"12\" fill=\"#2a5d99\">row {number}</text>",
            x1 - x0,
            y1 - y0,
            x0 + 4.0,
            y0 + 14.0
        );
    }
    polyline(&mut out, &view, &line, "stroke=\"#333\" stroke-width=\"1.5\"");
    if let (Some(a), Some(b)) = (line.first(), line.last()) {
        let ((xa, ya), (xb, yb)) = (view.xy(a.0, a.1), view.xy(b.0, b.1));
        let _ = writeln!(
            out,
            "<circle cx=\"{xa:.1}\" cy=\"{ya:.1}\" r=\"5\" fill=\"#2ca02c\"/><rect x=\"{:.1}\" y=\"{:.1}\" width=\"9\" height=\"9\" fill=\"#d62728\"/>",
            xb - 4.5,
            yb - 4.5
        );
    }
    let largest = sightings.iter().map(|s| s.residual_e_m.hypot(s.residual_n_m)).fold(0.0, f64::max);
    let exaggeration = if largest > 0.0 { nice_below(RESIDUAL_DRAWN / (largest * view.scale)).max(1.0) } else { 1.0 };
    for s in sightings {
        let (x, y) = view.xy(s.survey_east_m, s.survey_north_m);
        let (x1, y1) =
            view.xy(s.survey_east_m + exaggeration * s.residual_e_m, s.survey_north_m + exaggeration * s.residual_n_m);
        let _ = writeln!(
            out,
            "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"4\" fill=\"none\" stroke=\"#d62728\" stroke-width=\"1.5\"/>\
             <line x1=\"{x:.1}\" y1=\"{y:.1}\" x2=\"{x1:.1}\" y2=\"{y1:.1}\" stroke=\"#d62728\" stroke-width=\"2\"/>\
             <circle cx=\"{x1:.1}\" cy=\"{y1:.1}\" r=\"2\" fill=\"#d62728\"/>"
        );
    }
    // North and the frame, top; below the drawing a band with the scale bar and the legend.
    let _ = writeln!(
        out,
        "<g font-size=\"12\" fill=\"#333\"><text x=\"{:.1}\" y=\"22\" text-anchor=\"end\" font-weight=\"bold\">N ↑</text>\
         <text x=\"{:.1}\" y=\"22\">{}</text></g>",
        view.width - 12.0,
        view.margin,
        proj.caption()
    );
    let band_y = view.height + LEGEND_BAND / 2.0 + 4.0;
    let bar_m = nice_below(0.15 * (view.width - 2.0 * view.margin) / view.scale);
    let bar = bar_m * view.scale;
    let bx = view.margin;
    let _ = writeln!(
        out,
        "<g font-size=\"12\" fill=\"#333\"><rect x=\"{bx:.1}\" y=\"{:.1}\" width=\"{bar:.1}\" height=\"5\" fill=\"#333\"/>\
         <text x=\"{:.1}\" y=\"{band_y:.1}\">{} m</text></g>",
        band_y - 8.0,
        bx + bar + 6.0,
        crate::export::qc::number(bar_m),
    );
    let mut legend = vec![("#333", "smoothed track (● start, ■ end)".to_string())];
    if !boxes.is_empty() {
        legend.push(("#4a90d9", "row footprints (grid boxes)".into()));
    }
    if !sightings.is_empty() {
        legend.push((
            "#d62728",
            format!("retroreflectors (○ surveyed), residuals × {}", crate::export::qc::number(exaggeration)),
        ));
    }
    let mut x = bx + bar + 80.0;
    for (colour, text) in &legend {
        let _ = writeln!(
            out,
            "<rect x=\"{x:.1}\" y=\"{:.1}\" width=\"14\" height=\"4\" fill=\"{colour}\"/><text x=\"{:.1}\" y=\"{band_y:.1}\" font-size=\"12\" fill=\"#333\">{text}</text>",
            band_y - 5.0,
            x + 20.0
        );
        x += 20.0 + 6.6 * text.chars().count() as f64 + 24.0;
    }
    out.push_str("</svg>\n");
    out
}

/// A small drawing of the track (no text) for the batch's index.
pub fn thumbnail_svg(track: &[TrackPoint]) -> String {
    let proj = Projection::of(track, None);
    let line: Vec<(f64, f64)> = track.iter().map(|p| proj.east_north_m(p)).collect();
    let view = View::fit(&line, 180.0, 120.0, 6.0);
    let mut out = format!(
        "<svg class=\"thumb\" xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 {w:.0} {h:.0}\" width=\"{w:.0}\" height=\"{h:.0}\" role=\"img\" aria-label=\"track\">\n\
         <rect x=\"0\" y=\"0\" width=\"{w:.0}\" height=\"{h:.0}\" fill=\"#fafaf7\" stroke=\"#ccc\"/>\n",
        w = view.width,
        h = view.height
    );
    polyline(&mut out, &view, &line, "stroke=\"#1f77b4\" stroke-width=\"1.2\"");
    if let Some(a) = line.first() {
        let (x, y) = view.xy(a.0, a.1);
        let _ = writeln!(out, "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"3\" fill=\"#2ca02c\"/>");
    }
    out.push_str("</svg>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_lengths() {
        assert_eq!(nice_below(730.0), 500.0);
        assert_eq!(nice_below(0.3), 0.2);
        assert_eq!(nice_below(1.0), 1.0);
        assert_eq!(nice_below(19.0), 10.0);
    }

    #[test]
    fn the_map_is_north_up_with_equal_scales() {
        let v = View::fit(&[(0.0, 0.0), (1000.0, 500.0)], 1000.0, 640.0, 36.0);
        let (x0, y0) = v.xy(0.0, 0.0);
        let (x1, y1) = v.xy(1000.0, 500.0);
        assert!(y1 < y0, "north is up");
        assert!(((x1 - x0) / (y0 - y1) - 2.0).abs() < 1e-9, "equal scales");
    }
}
