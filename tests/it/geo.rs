//! Geodetic anchoring and the exports of `skycover run --export-geo`: the conversion against
//! values worked out by hand, the scenario's `geodetic` validation, and the exported
//! QGroundControl plans against `api/qgc-plan.schema.json` (the geofence a closed, clockwise
//! polygon around every waypoint; no-fly zones as exclusion circles; the rally point at the hub)
//! and the GeoJSON (closed rings, one trajectory per UAV and period). The Python tests check the
//! coordinates against pyproj's independent conversion.

use serde_json::Value;
use skycover::model::field::Vec2;
use skycover::model::geodesy::{Geodetic, WGS84_A};
use skycover::model::scenario::Scenario;
use std::path::PathBuf;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_skycover");

fn origin(lat: f64, lon: f64, alt: f64) -> Geodetic {
    Geodetic {
        lat,
        lon,
        alt,
        flight_altitude: 50.0,
    }
}

/// On the equator at longitude 0 the local frame's east axis is ECEF y and up is ECEF x, so
/// (east e, up u) lies at ECEF (a + u, e, 0): latitude 0, longitude atan(e / (a + u)), height
/// sqrt((a + u)^2 + e^2) - a.
#[test]
fn equator_east_and_up_match_the_closed_form() {
    let g = origin(0.0, 0.0, 0.0);
    for (e, u) in [(1000.0, 0.0), (2500.0, 50.0), (10.0, 120.0)] {
        let p = g.to_wgs84_at(Vec2::new(e, 0.0), u);
        let lon = (e / (WGS84_A + u)).atan().to_degrees();
        let h = ((WGS84_A + u).powi(2) + e * e).sqrt() - WGS84_A;
        assert!(p.lat.abs() < 1e-12, "lat {}", p.lat);
        assert!((p.lon - lon).abs() < 1e-12, "lon {} vs {lon}", p.lon);
        assert!((p.alt - h).abs() < 1e-6, "h {} vs {h}", p.alt);
    }
}

/// Straight up from the origin, anywhere: the same latitude and longitude, height + up.
#[test]
fn up_keeps_latitude_and_longitude() {
    for (lat, lon, alt) in [
        (47.3977, 8.5456, 488.0),
        (-33.86, 151.21, 0.0),
        (78.2, -15.6, 30.0),
    ] {
        let g = origin(lat, lon, alt);
        let p = g.to_wgs84_at(Vec2::new(0.0, 0.0), 75.0);
        assert!(
            (p.lat - lat).abs() < 1e-11 && (p.lon - lon).abs() < 1e-11,
            "{p:?}"
        );
        assert!((p.alt - (alt + 75.0)).abs() < 1e-6, "{p:?}");
    }
}

/// North along the meridian by d metres: latitude grows by d / M(lat) radians to first order,
/// M = a (1 - e^2) / (1 - e^2 sin^2 lat)^1.5 the meridian radius of curvature.
#[test]
fn north_follows_the_meridian_radius() {
    let f = 1.0 / 298.257_223_563;
    let e2 = f * (2.0 - f);
    for lat in [0.0f64, 30.0, 60.0] {
        let g = origin(lat, 10.0, 0.0);
        let p = g.to_wgs84_at(Vec2::new(0.0, 100.0), 0.0);
        let s = lat.to_radians().sin();
        let m = WGS84_A * (1.0 - e2) / (1.0 - e2 * s * s).powf(1.5);
        let expected = lat + (100.0 / m).to_degrees();
        // 100 m: the second-order terms are below 1e-9 degrees (0.1 mm).
        assert!(
            (p.lat - expected).abs() < 1e-9,
            "lat {lat}: {} vs {expected}",
            p.lat
        );
        assert!((p.lon - 10.0).abs() < 1e-12);
    }
}

#[test]
fn geodetic_fields_are_optional_and_checked() {
    let base = r#""uav_count": 3, "field": [{"x": 500, "y": 500, "sigma": 100, "beta": 1}]"#;
    let s = Scenario::from_json(&format!("{{{base}}}"), "t").unwrap();
    assert_eq!(s.geodetic, None);
    let s = Scenario::from_json(
        &format!(r#"{{{base}, "geodetic": {{"lat": 47.4, "lon": 8.5}}}}"#),
        "t",
    )
    .unwrap();
    let g = s.geodetic.unwrap();
    assert_eq!(
        (g.lat, g.lon, g.alt, g.flight_altitude),
        (47.4, 8.5, 0.0, 50.0)
    );
    // Printed back, it is still there.
    let again = serde_json::to_string(&s.to_file()).unwrap();
    assert!(again.contains("\"geodetic\""), "{again}");
    for (geo, field) in [
        (r#"{"lat": 91, "lon": 8}"#, "geodetic.lat"),
        (r#"{"lat": 10, "lon": 181}"#, "geodetic.lon"),
        (
            r#"{"lat": 10, "lon": 8, "flight_altitude": 0}"#,
            "geodetic.flight_altitude",
        ),
        (r#"{"lat": 10, "lon": 8, "alt": -20000}"#, "geodetic.alt"),
        (r#"{"lon": 8}"#, "geodetic"),
        (r#"{"lat": 1, "lon": 8, "height": 3}"#, "geodetic"),
    ] {
        let e = Scenario::from_json(&format!(r#"{{{base}, "geodetic": {geo}}}"#), "t").unwrap_err();
        assert!(e.path.starts_with(field), "{geo}: path {:?} ({e})", e.path);
    }
}

/// An anchored scenario with two no-fly zones, N = 4, 23 periods.
const ANCHORED: &str = r#"{"name": "anchored", "uav_count": 4, "episode_length": 23,
  "area": {"width": 600, "height": 400}, "r_s": 40, "r_c": 100,
  "geodetic": {"lat": 47.397742, "lon": 8.545594, "alt": 488, "flight_altitude": 60},
  "field": [{"x": 450, "y": 300, "sigma": 60, "beta": 1}, {"x": 100, "y": 80, "sigma": 50, "beta": 0.7}],
  "no_fly_zones": [{"x": 100, "y": 300, "radius": 40}, {"x": 500, "y": 100, "radius": 30}]}"#;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("skycover-geo-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn read_json(p: &std::path::Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// Twice the signed area of a polygon of (x, y) points (positive: counter-clockwise).
fn signed_area2(pts: &[(f64, f64)]) -> f64 {
    (0..pts.len())
        .map(|i| {
            let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
            a.0 * b.1 - b.0 * a.1
        })
        .sum()
}

fn inside(pts: &[(f64, f64)], q: (f64, f64)) -> bool {
    let mut c = false;
    for i in 0..pts.len() {
        let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
        if (a.1 > q.1) != (b.1 > q.1) && q.0 < a.0 + (q.1 - a.1) * (b.0 - a.0) / (b.1 - a.1) {
            c = !c;
        }
    }
    c
}

#[test]
fn exported_plans_are_schema_valid_and_fenced() {
    let d = tmp("export");
    std::fs::write(d.join("anchored.json"), ANCHORED).unwrap();
    let out = d.join("out");
    let o = Command::new(BIN)
        .args([
            "run",
            "anchored.json",
            "--planners",
            "convex,lawnmower",
            "--episodes",
            "2",
        ])
        .args([
            "--seed",
            "3",
            "--export-geo",
            "--waypoint-period",
            "5",
            "--out",
        ])
        .arg(&out)
        .current_dir(&d)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let schema: Value =
        serde_json::from_str(include_str!("../../api/qgc-plan.schema.json")).unwrap();
    let validator = jsonschema::options()
        .with_draft(jsonschema::Draft::Draft202012)
        .build(&schema)
        .unwrap();
    let s = Scenario::from_json(ANCHORED, "anchored.json").unwrap();
    let g = s.geodetic.unwrap();
    let hub = g.to_wgs84(s.hub);
    for planner in ["convex", "lawnmower"] {
        for k in 0..2 {
            let dir = out.join(format!("geo/anchored/{planner}"));
            let gj = read_json(&dir.join(format!("episode-{k}.geojson")));
            assert_eq!(gj["type"], "FeatureCollection");
            let feats = gj["features"].as_array().unwrap();
            let tracks: Vec<&Value> = feats
                .iter()
                .filter(|f| f["properties"]["kind"] == "trajectory")
                .collect();
            assert_eq!(tracks.len(), 4);
            for t in &tracks {
                // The start and one position per period, [lon, lat, height] at ~60 m.
                let c = t["geometry"]["coordinates"].as_array().unwrap();
                assert_eq!(c.len(), 24);
                for p in c {
                    let h = p[2].as_f64().unwrap();
                    assert!((h - 548.0).abs() < 0.1, "height {h}");
                }
            }
            for f in feats.iter().filter(|f| f["geometry"]["type"] == "Polygon") {
                let r = f["geometry"]["coordinates"][0].as_array().unwrap();
                assert_eq!(r.first(), r.last(), "GeoJSON rings are closed");
                let pts: Vec<(f64, f64)> = r[..r.len() - 1]
                    .iter()
                    .map(|p| (p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
                    .collect();
                assert!(
                    signed_area2(&pts) > 0.0,
                    "exterior rings run counter-clockwise"
                );
            }
            assert_eq!(
                feats
                    .iter()
                    .filter(|f| f["properties"]["kind"] == "no_fly_zone")
                    .count(),
                2
            );

            for uav in ["u0", "u1", "u2", "u3"] {
                let plan = read_json(&dir.join(format!("episode-{k}/{uav}.plan")));
                let errors: Vec<String> = validator
                    .iter_errors(&plan)
                    .map(|e| format!("{} at {}", e, e.instance_path))
                    .collect();
                assert!(errors.is_empty(), "{planner} {k} {uav}: {errors:?}");
                // Takeoff, then waypoints at periods 5, 10, 15, 20 and 23.
                let items = plan["mission"]["items"].as_array().unwrap();
                let commands: Vec<u64> = items
                    .iter()
                    .map(|i| i["command"].as_u64().unwrap())
                    .collect();
                assert_eq!(commands, [22, 16, 16, 16, 16, 16]);
                let ids: Vec<u64> = items
                    .iter()
                    .map(|i| i["doJumpId"].as_u64().unwrap())
                    .collect();
                assert_eq!(ids, [1, 2, 3, 4, 5, 6]);
                let fences = plan["geoFence"]["polygons"].as_array().unwrap();
                assert_eq!(fences.len(), 1);
                assert_eq!(fences[0]["inclusion"], true);
                // (lon, lat) so that the signed area reads as on a map, north up.
                let poly: Vec<(f64, f64)> = fences[0]["polygon"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|p| (p[1].as_f64().unwrap(), p[0].as_f64().unwrap()))
                    .collect();
                assert_eq!(poly.len(), 4);
                assert!(
                    poly.iter()
                        .enumerate()
                        .all(|(i, p)| poly[..i].iter().all(|q| q != p)),
                    "distinct corners"
                );
                assert!(
                    signed_area2(&poly) < 0.0,
                    "QGroundControl wants clockwise polygons"
                );
                for it in items {
                    let p = it["params"].as_array().unwrap();
                    let q = (p[5].as_f64().unwrap(), p[4].as_f64().unwrap());
                    assert!(
                        inside(&poly, q),
                        "{planner} {k} {uav}: waypoint {q:?} outside the geofence"
                    );
                    assert_eq!(p[6].as_f64().unwrap(), 60.0);
                    assert_eq!(it["frame"], 3);
                }
                let circles = plan["geoFence"]["circles"].as_array().unwrap();
                assert_eq!(circles.len(), 2);
                assert!(circles.iter().all(|c| c["inclusion"] == false));
                assert_eq!(circles[0]["circle"]["radius"], 40.0);
                let rally = &plan["rallyPoints"]["points"][0];
                assert_eq!(rally[0].as_f64().unwrap(), hub.lat);
                assert_eq!(rally[1].as_f64().unwrap(), hub.lon);
            }
        }
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn export_without_an_origin_is_a_clear_error() {
    let d = tmp("no-origin");
    let text = ANCHORED.replace(
        r#""geodetic": {"lat": 47.397742, "lon": 8.545594, "alt": 488, "flight_altitude": 60},"#,
        "",
    );
    std::fs::write(d.join("plain.json"), text).unwrap();
    let o = Command::new(BIN)
        .args([
            "run",
            "plain.json",
            "--planners",
            "hover",
            "--episodes",
            "1",
            "--export-geo",
        ])
        .current_dir(&d)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "exit status");
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("has no geodetic origin") && e.contains("\"geodetic\""),
        "{e}"
    );
    // A waypoint period that is not a positive number of seconds.
    std::fs::write(d.join("anchored.json"), ANCHORED).unwrap();
    let o = Command::new(BIN)
        .args([
            "run",
            "anchored.json",
            "--planners",
            "hover",
            "--episodes",
            "1",
        ])
        .args(["--export-geo", "--waypoint-period", "0"])
        .current_dir(&d)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "exit status");
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("--waypoint-period must be a finite number of seconds > 0"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&d);
}
