//! The laws of `geo::frames` (issue 18, item 1): every round trip between the frames dovetail
//! uses, by property test — Euler ZYX ↔ unit quaternion (both variants, away from ±90°
//! pitch), ENU ↔ NED, body FLU ↔ FRD, geodetic ↔ ECEF, ECEF ↔ ENU (the point map of
//! `LocalFrame` and the rotation of `frames::ecef_from_enu`), and the radii of curvature and
//! metres per radian against a central difference of the geodetic → ECEF map (`map_3d`).

use dovetail::geo::frames::{
    ecef_from_enu, enu_from_ecef, enu_from_flu_of_euler_rad, enu_from_ned, euler_deg_of_enu_from_flu,
    euler_deg_of_quat_enu_from_flu, euler_rad_of_enu_from_flu, flu_from_frd, frd_from_flu, frd_of_flu, metres_per_rad,
    ned_from_enu, ned_of_enu, quat_enu_from_flu_of_euler_deg, quat_from_xyzw, radii_of_curvature_m,
    radii_of_curvature_powf_m, xyzw_of_quat,
};
use dovetail::geo::{Ecef, Enu, Geodetic, LocalFrame};
use nalgebra::{UnitQuaternion, Vector3};
use proptest::prelude::*;

/// The difference of two angles in degrees, wrapped into [−180, 180).
fn angle_diff_deg(a: f64, b: f64) -> f64 {
    (a - b + 180.0).rem_euclid(360.0) - 180.0
}

fn vector() -> impl Strategy<Value = Vector3<f64>> {
    (-1e4f64..1e4, -1e4f64..1e4, -1e4f64..1e4).prop_map(|(x, y, z)| Vector3::new(x, y, z))
}

fn ecef_vector(e: &Ecef) -> Vector3<f64> {
    Vector3::new(e.x_m, e.y_m, e.z_m)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, .. ProptestConfig::default() })]

    /// Euler (degrees) → unit quaternion → Euler, for the quaternion pair and for the matrix
    /// pair, and the two pairs agree; pitch within ±89.5°, where roll and heading are defined.
    #[test]
    fn euler_to_quaternion_and_back(roll in -179.9f64..179.9, pitch in -89.5f64..89.5, heading in 0.0f64..360.0) {
        let q = quat_enu_from_flu_of_euler_deg(roll, pitch, heading);
        let (r1, p1, h1) = euler_deg_of_quat_enu_from_flu(&q);
        let m = enu_from_flu_of_euler_rad(roll.to_radians(), pitch.to_radians(), heading.to_radians());
        let q2 = UnitQuaternion::from_matrix(&m);
        let [r2, p2, h2] = euler_rad_of_enu_from_flu(&q2.to_rotation_matrix().into_inner()).map(f64::to_degrees);
        let (r3, p3, h3) = euler_deg_of_enu_from_flu(&m);
        for (r, p, h) in [(r1, p1, h1), (r2, p2, h2), (r3, p3, h3)] {
            prop_assert!(angle_diff_deg(r, roll).abs() < 1e-8, "roll {r} vs {roll}");
            prop_assert!((p - pitch).abs() < 1e-8, "pitch {p} vs {pitch}");
            prop_assert!(angle_diff_deg(h, heading).abs() < 1e-8, "heading {h} vs {heading}");
            prop_assert!((0.0..360.0).contains(&h), "heading {h} outside [0, 360)");
        }
        prop_assert!(q.angle_to(&q2) < 1e-12, "the two Euler → rotation variants differ");
        // The tape's (x, y, z, w) order.
        prop_assert!(quat_from_xyzw(xyzw_of_quat(&q)).angle_to(&q) < 1e-15);
    }

    /// ENU → NED → ENU and FLU → FRD → FLU are exact, as matrices and as vector maps.
    #[test]
    fn axis_changes_round_trip(v in vector()) {
        prop_assert_eq!(enu_from_ned() * (ned_from_enu() * v), v);
        prop_assert_eq!(flu_from_frd() * (frd_from_flu() * v), v);
        let [n, e, d] = ned_of_enu([v.x, v.y, v.z]);
        prop_assert_eq!(Vector3::new(n, e, d), ned_from_enu() * v);
        let [f, r, dn] = frd_of_flu([v.x, v.y, v.z]);
        prop_assert_eq!(Vector3::new(f, r, dn), frd_from_flu() * v);
        prop_assert_eq!(ned_of_enu(ned_of_enu([v.x, v.y, v.z])), [v.x, v.y, v.z]);
        prop_assert_eq!(frd_of_flu(frd_of_flu([v.x, v.y, v.z])), [v.x, v.y, v.z]);
    }

    /// Geodetic → ECEF → geodetic.
    #[test]
    fn geodetic_to_ecef_and_back(lat in -89.0f64..89.0, lon in -180.0f64..180.0, h in -500.0f64..20_000.0) {
        let g = Geodetic::new(lat, lon, h);
        let back = g.to_ecef().to_geodetic();
        prop_assert!((back.lat_deg - lat).abs() < 1e-10, "{back:?}");
        prop_assert!(angle_diff_deg(back.lon_deg, lon).abs() < 1e-10, "{back:?}");
        prop_assert!((back.height_m - h).abs() < 1e-6, "{back:?}");
    }

    /// ECEF → ENU → ECEF about a random origin, for points and for the rotation; the rotation's
    /// columns are the local axes of the point map.
    #[test]
    fn ecef_to_enu_and_back(lat in -89.0f64..89.0, lon in -180.0f64..180.0, h in -500.0f64..5000.0, d in vector()) {
        let frame = LocalFrame::new(Geodetic::new(lat, lon, h));
        let origin = frame.origin.to_ecef();
        let p = Ecef { x_m: origin.x_m + d.x * 5.0, y_m: origin.y_m + d.y * 5.0, z_m: origin.z_m + d.z * 5.0 };
        let back = frame.ecef_from_enu(&frame.enu_from_ecef(&p));
        prop_assert!((ecef_vector(&back) - ecef_vector(&p)).norm() < 1e-6, "{back:?} vs {p:?}");
        let (lat_rad, lon_rad) = (lat.to_radians(), lon.to_radians());
        let r = ecef_from_enu(lat_rad, lon_rad);
        prop_assert!((r * (enu_from_ecef(lat_rad, lon_rad) * d) - d).norm() < 1e-9 * d.norm().max(1.0));
        let local = frame.enu_from_ecef(&p);
        let rotated = enu_from_ecef(lat_rad, lon_rad) * (ecef_vector(&p) - ecef_vector(&origin));
        let mapped = Vector3::new(local.east_m, local.north_m, local.up_m);
        prop_assert!((rotated - mapped).norm() < 1e-6, "{rotated} vs {mapped}");
        let up = frame.ecef_from_enu(&Enu::new(0.0, 0.0, 1.0));
        prop_assert!((ecef_vector(&up) - ecef_vector(&origin) - r.column(2)).norm() < 1e-6);
    }

    /// The radii of curvature and metres per radian are the lengths of the derivatives of the
    /// geodetic → ECEF map along latitude (M + h) and longitude ((N + h) cos φ).
    #[test]
    fn radii_are_the_derivatives_of_the_ecef_map(lat in -85.0f64..85.0, lon in -180.0f64..180.0, h in -500.0f64..20_000.0) {
        let step_rad = 1e-6;
        let at = |dlat_rad: f64, dlon_rad: f64| {
            ecef_vector(&Geodetic::new(lat + dlat_rad.to_degrees(), lon + dlon_rad.to_degrees(), h).to_ecef())
        };
        let m_fd = (at(step_rad, 0.0) - at(-step_rad, 0.0)).norm() / (2.0 * step_rad);
        let n_cos_fd = (at(0.0, step_rad) - at(0.0, -step_rad)).norm() / (2.0 * step_rad);
        let lat_rad = lat.to_radians();
        let (m, n_cos) = metres_per_rad(lat_rad, h);
        let tol = 1e-8 * 6.4e6;
        prop_assert!((m - m_fd).abs() < tol, "M + h = {m} vs {m_fd}");
        prop_assert!((n_cos - n_cos_fd).abs() < tol, "(N + h) cos φ = {n_cos} vs {n_cos_fd}");
        for radii in [radii_of_curvature_m(lat_rad), radii_of_curvature_powf_m(lat_rad)] {
            let (north, east) = radii.north_east_m(h);
            prop_assert!((north - m_fd).abs() < tol, "{north} vs {m_fd}");
            prop_assert!((east * lat_rad.cos() - n_cos_fd).abs() < tol, "{east} vs {n_cos_fd}");
        }
    }
}
