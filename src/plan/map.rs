//! The plan as maps: GeoJSON (RFC 7946, one FeatureCollection, a `kind` property on every
//! feature) for QGIS and KML (one folder per kind, balloon colours as icon colours) for Google
//! Earth. Both hold the patch outline, the rows, the waypoints, the fiducial retroreflectors
//! and the end-of-row markers, on the terrain, in WGS-84 longitude/latitude.
//! Must not: compute any part of the plan, or write files (`output.rs` does).

use std::fmt::Write as _;

use serde_json::{json, Value};

use super::rows::{PatchAxes, PlanPoint};
use super::validate::BALLOON_COLOURS;
use super::Plan;

/// Decimal places of degrees in the maps (1e-9° ≈ 0.1 mm).
const DEG_DECIMALS: usize = 9;

/// The patch outline, counter-clockwise, closed.
fn patch_ring(plan: &Plan) -> Vec<PlanPoint> {
    let axes = PatchAxes::new(&plan.spec);
    let (a, c) = (plan.spec.along_m / 2.0, plan.spec.across_m / 2.0);
    [(-a, -c), (a, -c), (a, c), (-a, c), (-a, -c)].iter().map(|&(along, across)| axes.point(along, across)).collect()
}

fn round_deg(x: f64) -> f64 {
    let scale = 10f64.powi(DEG_DECIMALS as i32);
    (x * scale).round() / scale
}

fn position(p: &PlanPoint) -> Value {
    json!([round_deg(p.lon_deg), round_deg(p.lat_deg)])
}

fn feature(geometry: Value, properties: Value) -> Value {
    json!({ "type": "Feature", "geometry": geometry, "properties": properties })
}

fn point_feature(p: &PlanPoint, properties: Value) -> Value {
    feature(json!({ "type": "Point", "coordinates": position(p) }), properties)
}

/// The plan as a GeoJSON FeatureCollection: 1 patch polygon, one LineString per row, one
/// Point per waypoint, fiducial retroreflector and end-of-row marker.
pub fn geojson(plan: &Plan) -> Value {
    let mut features = Vec::new();
    let ring: Vec<Value> = patch_ring(plan).iter().map(position).collect();
    features.push(feature(
        json!({ "type": "Polygon", "coordinates": [ring] }),
        json!({ "kind": "patch", "name": plan.name, "along_m": plan.spec.along_m, "across_m": plan.spec.across_m }),
    ));
    for r in &plan.rows {
        features.push(feature(
            json!({ "type": "LineString", "coordinates": [position(&r.start), position(&r.end)] }),
            json!({ "kind": "row", "row": r.index, "direction": r.direction, "heading_deg": r.heading_deg,
                    "balloon_colour": r.balloon_colour }),
        ));
    }
    for w in &plan.waypoints {
        features.push(point_feature(
            &w.point,
            json!({ "kind": "waypoint", "id": w.id, "row": w.row, "flight_plan": w.flight_plan,
                    "index_in_plan": w.index_in_plan, "store": w.store }),
        ));
    }
    for f in &plan.fiducials {
        features.push(point_feature(&f.point, json!({ "kind": "fiducial", "id": f.id, "border": f.border })));
    }
    for m in &plan.end_markers {
        features.push(point_feature(
            &m.point,
            json!({ "kind": "end_of_row", "id": m.id, "row": m.row, "end": m.end, "balloon_colour": m.balloon_colour }),
        ));
    }
    json!({ "type": "FeatureCollection", "name": plan.name, "features": features })
}

/// Escapes text for XML.
fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;").replace('\'', "&apos;")
}

fn kml_coordinates(points: &[PlanPoint]) -> String {
    let coords: Vec<String> =
        points.iter().map(|p| format!("{:.*},{:.*},0", DEG_DECIMALS, p.lon_deg, DEG_DECIMALS, p.lat_deg)).collect();
    coords.join(" ")
}

fn kml_point(out: &mut String, name: &str, style: &str, description: &str, p: &PlanPoint) {
    let _ = writeln!(
        out,
        "<Placemark><name>{}</name><description>{}</description><styleUrl>#{style}</styleUrl>\
<Point><coordinates>{}</coordinates></Point></Placemark>",
        xml_escape(name),
        xml_escape(description),
        kml_coordinates(std::slice::from_ref(p))
    );
}

/// The plan as a KML document: folders "Patch", "Rows", "Waypoints", "Fiducial
/// retroreflectors" and "End-of-row markers".
pub fn kml(plan: &Plan) -> String {
    let mut out = String::new();
    out.push_str(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<kml xmlns=\"http://www.opengis.net/kml/2.2\">\n<Document>\n",
    );
    let _ = writeln!(out, "<name>{}</name>", xml_escape(&plan.name));
    out.push_str("<Style id=\"patch\"><LineStyle><color>ff00ffff</color><width>2</width></LineStyle><PolyStyle><color>2000ffff</color></PolyStyle></Style>\n");
    out.push_str("<Style id=\"row\"><LineStyle><color>ffff8000</color><width>1.5</width></LineStyle></Style>\n");
    out.push_str("<Style id=\"waypoint\"><IconStyle><color>ffff8000</color><scale>0.5</scale></IconStyle></Style>\n");
    out.push_str("<Style id=\"fiducial\"><IconStyle><color>ffffffff</color><scale>0.4</scale></IconStyle></Style>\n");
    for (name, colour) in BALLOON_COLOURS {
        let _ = writeln!(out, "<Style id=\"balloon-{name}\"><IconStyle><color>{colour}</color></IconStyle></Style>");
    }

    out.push_str("<Folder><name>Patch</name>\n");
    let _ = writeln!(
        out,
        "<Placemark><name>{}</name><styleUrl>#patch</styleUrl><Polygon><outerBoundaryIs><LinearRing><coordinates>{}</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark>",
        xml_escape(&plan.name),
        kml_coordinates(&patch_ring(plan))
    );
    out.push_str("</Folder>\n<Folder><name>Rows</name>\n");
    for r in &plan.rows {
        let _ = writeln!(
            out,
            "<Placemark><name>Row {}</name><description>heading {:.1} deg, {:?}, balloons {}</description><styleUrl>#row</styleUrl><LineString><coordinates>{}</coordinates></LineString></Placemark>",
            r.index,
            r.heading_deg,
            r.direction,
            r.balloon_colour,
            kml_coordinates(&[r.start, r.end])
        );
    }
    out.push_str("</Folder>\n<Folder><name>Waypoints</name>\n");
    for w in &plan.waypoints {
        let description = format!("row {}, flight plan {} #{} ({:?})", w.row, w.flight_plan, w.index_in_plan, w.store);
        kml_point(&mut out, &format!("WP {}", w.id), "waypoint", &description, &w.point);
    }
    out.push_str("</Folder>\n<Folder><name>Fiducial retroreflectors</name>\n");
    for f in &plan.fiducials {
        kml_point(&mut out, &format!("R {}", f.id), "fiducial", &format!("border {}", f.border), &f.point);
    }
    out.push_str("</Folder>\n<Folder><name>End-of-row markers</name>\n");
    for m in &plan.end_markers {
        let style = format!("balloon-{}", m.balloon_colour);
        let description = format!("row {} {:?}, {} balloons", m.row, m.end, m.balloon_colour);
        kml_point(&mut out, &format!("End {}", m.id), &style, &description, &m.point);
    }
    out.push_str("</Folder>\n</Document>\n</kml>\n");
    out
}
