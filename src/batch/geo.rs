//! Geodetic exports of batch episodes (`skycover run --export-geo`): every episode's
//! trajectories as GeoJSON (RFC 7946, WGS84) and, per UAV, a QGroundControl mission plan
//! (`.plan`), for scenarios that carry a geodetic origin ([`Geodetic`]).
//!
//! The documents are built by pure functions ([`geojson_episode`], [`qgc_plan`]);
//! [`write_episode`] writes them.
//!
//! The `.plan` follows QGroundControl's plan file format (version 1; mission, geofence and rally
//! point sections version 2), as `api/qgc-plan.schema.json` describes it:
//! - mission: a takeoff (MAV_CMD_NAV_TAKEOFF, 22) at the UAV's start, then a waypoint
//!   (MAV_CMD_NAV_WAYPOINT, 16) every `every` control periods and at the end of the episode, all
//!   at the flight altitude relative to home (frame 3, MAV_FRAME_GLOBAL_RELATIVE_ALT; altitude
//!   mode 1, relative); home is the UAV's start at ground level; cruise and hover speed v_max;
//! - geofence: the area as an inclusion polygon (its four corners, clockwise as QGroundControl
//!   wants them; QGroundControl closes the ring itself, so the first corner is not repeated) and
//!   each no-fly zone as an exclusion circle;
//! - one rally point at the sink's start (the hub), at the flight altitude above home.
//!
//! The plan reproduces the path at the waypoints' resolution, not its timing: a vehicle flies
//! from waypoint to waypoint at its own speed (at most v_max).

use crate::io::files::write_atomic;
use crate::model::field::Vec2;
use crate::model::geodesy::{Geodetic, LatLonAlt};
use crate::model::scenario::Scenario;
use anyhow::Result;
use serde_json::{json, Value};
use std::path::Path;

/// Vertices of the polygon that stands for a no-fly zone's circle in GeoJSON.
pub const CIRCLE_VERTICES: usize = 72;

/// MAV_CMD_NAV_TAKEOFF.
const CMD_TAKEOFF: u32 = 22;
/// MAV_CMD_NAV_WAYPOINT.
const CMD_WAYPOINT: u32 = 16;
/// MAV_FRAME_GLOBAL_RELATIVE_ALT.
const FRAME_RELATIVE_ALT: u32 = 3;
/// QGroundControl's altitude mode "relative to home".
const ALTITUDE_MODE_RELATIVE: u32 = 1;
/// MAV_AUTOPILOT_PX4.
const FIRMWARE_PX4: u32 = 12;
/// MAV_TYPE_QUADROTOR.
const VEHICLE_QUADROTOR: u32 = 2;

/// What an exported episode is: the run it comes from.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeLabel {
    /// Planner name.
    pub planner: String,
    /// Episode k.
    pub episode: u32,
    /// Seed S + k.
    pub seed: u64,
}

fn lon_lat_alt(g: LatLonAlt) -> Value {
    json!([g.lon, g.lat, g.alt])
}

/// The area's corners in local coordinates, counter-clockwise from the south-west corner.
fn area_corners(s: &Scenario) -> [Vec2; 4] {
    let (w, h) = (s.area.width, s.area.height);
    [
        Vec2::new(0.0, 0.0),
        Vec2::new(w, 0.0),
        Vec2::new(w, h),
        Vec2::new(0.0, h),
    ]
}

/// A closed GeoJSON ring (counter-clockwise, first position repeated last) through `points`.
fn ring(geo: &Geodetic, points: &[Vec2]) -> Value {
    let mut r: Vec<Value> = points
        .iter()
        .map(|p| lon_lat_alt(geo.to_wgs84(*p)))
        .collect();
    r.push(r[0].clone());
    Value::Array(r)
}

/// The GeoJSON FeatureCollection of one episode: a LineString per UAV (its position at the
/// start and after every period, `period_s` apart), the area and each no-fly zone as polygons,
/// and the hub as a point. Coordinates are `[longitude, latitude, ellipsoidal height]`.
pub fn geojson_episode(
    s: &Scenario,
    geo: &Geodetic,
    ids: &[String],
    sink: usize,
    trajectory: &[Vec<[f64; 2]>],
    label: &EpisodeLabel,
) -> Value {
    let mut features = Vec::new();
    for (i, id) in ids.iter().enumerate() {
        let coords: Vec<Value> = trajectory
            .iter()
            .map(|ps| lon_lat_alt(geo.to_wgs84(Vec2::new(ps[i][0], ps[i][1]))))
            .collect();
        features.push(json!({
            "type": "Feature",
            "geometry": {"type": "LineString", "coordinates": coords},
            "properties": {
                "kind": "trajectory", "uav": id, "index": i, "sink": i == sink,
                "scenario": s.name, "planner": label.planner, "episode": label.episode,
                "seed": label.seed, "period_s": s.tau,
            },
        }));
    }
    features.push(json!({
        "type": "Feature",
        "geometry": {"type": "Polygon", "coordinates": [ring(geo, &area_corners(s))]},
        "properties": {"kind": "area", "scenario": s.name, "width_m": s.area.width, "height_m": s.area.height},
    }));
    for (k, z) in s.no_fly_zones.iter().enumerate() {
        let pts: Vec<Vec2> = (0..CIRCLE_VERTICES)
            .map(|j| {
                let a = std::f64::consts::TAU * j as f64 / CIRCLE_VERTICES as f64;
                Vec2::new(z.x + z.radius * a.cos(), z.y + z.radius * a.sin())
            })
            .collect();
        features.push(json!({
            "type": "Feature",
            "geometry": {"type": "Polygon", "coordinates": [ring(geo, &pts)]},
            "properties": {"kind": "no_fly_zone", "index": k, "radius_m": z.radius},
        }));
    }
    features.push(json!({
        "type": "Feature",
        "geometry": {"type": "Point", "coordinates": lon_lat_alt(geo.to_wgs84(s.hub))},
        "properties": {"kind": "hub"},
    }));
    json!({"type": "FeatureCollection", "features": features})
}

/// The periods at which a plan has a waypoint: every `every` periods and the last one.
pub fn waypoint_periods(periods: usize, every: usize) -> Vec<usize> {
    let every = every.max(1);
    let mut v: Vec<usize> = (1..=periods).filter(|t| t % every == 0).collect();
    if periods > 0 && v.last() != Some(&periods) {
        v.push(periods);
    }
    v
}

fn simple_item(command: u32, jump_id: usize, g: LatLonAlt, rel_alt: f64) -> Value {
    json!({
        "AMSLAltAboveTerrain": null,
        "Altitude": rel_alt,
        "AltitudeMode": ALTITUDE_MODE_RELATIVE,
        "autoContinue": true,
        "command": command,
        "doJumpId": jump_id,
        "frame": FRAME_RELATIVE_ALT,
        "params": [0, 0, 0, null, g.lat, g.lon, rel_alt],
        "type": "SimpleItem",
    })
}

/// The QGroundControl `.plan` of UAV `uav` in one episode (see the module doc): `trajectory`
/// holds every UAV's position at the start and after each period.
pub fn qgc_plan(
    s: &Scenario,
    geo: &Geodetic,
    uav: usize,
    trajectory: &[Vec<[f64; 2]>],
    every: usize,
) -> Value {
    let at = |t: usize| Vec2::new(trajectory[t][uav][0], trajectory[t][uav][1]);
    let alt = geo.flight_altitude;
    let mut items = vec![simple_item(CMD_TAKEOFF, 1, geo.to_wgs84(at(0)), alt)];
    for (k, t) in waypoint_periods(trajectory.len().saturating_sub(1), every)
        .into_iter()
        .enumerate()
    {
        items.push(simple_item(CMD_WAYPOINT, k + 2, geo.to_wgs84(at(t)), alt));
    }
    let home = geo.to_wgs84_at(at(0), 0.0);
    // QGroundControl wants fence polygons clockwise: south-west, north-west, north-east, south-east.
    let corners = area_corners(s);
    let fence: Vec<Value> = [0, 3, 2, 1]
        .iter()
        .map(|&c| {
            let g = geo.to_wgs84(corners[c]);
            json!([g.lat, g.lon])
        })
        .collect();
    let circles: Vec<Value> = s
        .no_fly_zones
        .iter()
        .map(|z| {
            let g = geo.to_wgs84(Vec2::new(z.x, z.y));
            json!({"circle": {"center": [g.lat, g.lon], "radius": z.radius}, "inclusion": false, "version": 1})
        })
        .collect();
    let rally = geo.to_wgs84(s.hub);
    json!({
        "fileType": "Plan",
        "geoFence": {
            "circles": circles,
            "polygons": [{"inclusion": true, "polygon": fence, "version": 1}],
            "version": 2,
        },
        "groundStation": "skycover",
        "mission": {
            "cruiseSpeed": s.v_max,
            "firmwareType": FIRMWARE_PX4,
            "globalPlanAltitudeMode": ALTITUDE_MODE_RELATIVE,
            "hoverSpeed": s.v_max,
            "items": items,
            "plannedHomePosition": [home.lat, home.lon, home.alt],
            "vehicleType": VEHICLE_QUADROTOR,
            "version": 2,
        },
        "rallyPoints": {"points": [[rally.lat, rally.lon, alt]], "version": 2},
        "version": 1,
    })
}

/// Write one episode's exports under `dir`: `episode-<k>.geojson` and
/// `episode-<k>/<uav id>.plan` for every UAV.
pub fn write_episode(
    dir: &Path,
    s: &Scenario,
    geo: &Geodetic,
    ids: &[String],
    trajectory: &[Vec<[f64; 2]>],
    label: &EpisodeLabel,
    every: usize,
) -> Result<()> {
    let k = label.episode;
    let gj = geojson_episode(s, geo, ids, s.sink, trajectory, label);
    write_atomic(
        &dir.join(format!("episode-{k}.geojson")),
        serde_json::to_string(&gj)?.as_bytes(),
    )?;
    for (i, id) in ids.iter().enumerate() {
        let plan = qgc_plan(s, geo, i, trajectory, every);
        write_atomic(
            &dir.join(format!("episode-{k}"))
                .join(format!("{}.plan", super::file_safe(id))),
            serde_json::to_string_pretty(&plan)?.as_bytes(),
        )?;
    }
    Ok(())
}
