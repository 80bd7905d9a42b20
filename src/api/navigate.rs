//! The body of `POST /v1/navigate`: one UAV's position, heading and goal, and either its ray
//! readings or the obstacles (sent, or a scenario's no-fly zones) to cast them from; the answer
//! is the speed and heading to fly for the next step.

use crate::model::city::{City, Obstacle, MAX_OBSTACLES};
use crate::model::navigation::{relative_bearing, step_motion, ShieldConfig};
use crate::model::scenario::{Area, Point, Scenario};
use crate::model::state::{RequestError, MAX_ID_LEN};
use crate::model::swarm::normalize_heading;
use crate::planner::navigate::{command, NavInput, NavMemory, Navigator};
use serde::{Deserialize, Serialize};

/// The navigator used when a request names none.
pub const DEFAULT_NAVIGATOR: &str = "dqn";

/// Body of `POST /v1/navigate`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NavigateRequest {
    /// Navigator: `dqn` (default), `ddpg`, `rdpg`, `astar`, `potential`, or another loaded one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub navigator: Option<String>,
    /// The UAV's id: calls with the same id continue one transit (a recurrent navigator keeps
    /// its history, A* its plan). Without it every call starts afresh.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uav_id: Option<String>,
    /// Forget what was kept for `uav_id` and start a new transit with this call.
    #[serde(default)]
    pub reset: bool,
    /// Position (m).
    pub position: Point,
    /// Heading (radians, counter-clockwise from east).
    pub heading: f64,
    /// Goal (m).
    pub goal: Point,
    /// Ray readings (m), as many as the navigator reads, spread over its fan from the right
    /// (`-fan/2`) to the left (`+fan/2`) of the heading. Either this, `obstacles` or
    /// `scenario`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rays: Option<Vec<f64>>,
    /// Obstacles at the flight level, to cast the rays from (needs `area`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obstacles: Option<Vec<Obstacle>>,
    /// The area whose edges are walls (with `obstacles`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub area: Option<Area>,
    /// A loaded scenario whose area and no-fly zones are the map (added to `obstacles`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario: Option<String>,
    /// Pass the navigator's command through the ray shield (default true): never a step into
    /// a ray shorter than the step plus the UAV's radius plus 0.5 m.
    #[serde(default = "shield_on", skip_serializing_if = "Clone::clone")]
    pub shield: bool,
    /// The airframe's turn rate (radians/s) when it flies arcs rather than turn-then-fly: the
    /// shield checks the arc it will fly. Default: the navigator's own settings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub turn_rate: Option<f64>,
}

fn shield_on() -> bool {
    true
}

/// Response of `POST /v1/navigate`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NavigateResponse {
    /// The navigator used.
    pub navigator: String,
    /// The UAV's id, when sent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uav_id: Option<String>,
    /// Speed to fly (m/s): the navigator's constant speed, less when the ray shield slows the
    /// UAV down, 0 once at the goal.
    pub speed: f64,
    /// Heading to fly (radians, counter-clockwise from east, in [0, 2 pi)).
    pub heading: f64,
    /// Heading change from the reported heading (radians, left positive).
    pub yaw: f64,
    /// The yaw command in [-1, 1] (a fraction of the navigator's largest turn per step), as
    /// the ray shield lets it fly.
    pub yaw_command: f64,
    /// Whether the ray shield changed the navigator's own command (heading or speed).
    pub shielded: bool,
    /// Goal distance (m).
    pub goal_distance: f64,
    /// Goal bearing relative to the reported heading (radians, left positive).
    pub goal_bearing: f64,
    /// Whether the UAV is within the goal radius (it then hovers).
    pub reached: bool,
    /// The ray readings used (m): as sent, or cast from the map.
    pub rays: Vec<f64>,
    /// Steps of this transit the navigator has kept (1 for a fresh start).
    pub steps: usize,
}

/// Largest coordinate, area side and heading magnitude a request may carry (m, m, radians):
/// beyond them distances overflow or the map cannot be gridded.
pub const MAX_COORDINATE: f64 = 1.0e6;
/// Largest area side (m) a request may carry (A* grids it in 2 m cells).
pub const MAX_AREA_SIDE: f64 = 4000.0;

fn finite(v: f64, field: &str) -> Result<f64, RequestError> {
    if v.is_finite() && v.abs() <= MAX_COORDINATE {
        Ok(v)
    } else {
        Err(RequestError::at(
            "invalid_value",
            field,
            format!("{field} must be a finite number of magnitude at most {MAX_COORDINATE}"),
        ))
    }
}

/// Check the parts of a request that do not depend on the navigator: ids, finite numbers, the
/// map. Returns the map (from `obstacles` + `area`, or the scenario) when one was sent.
pub fn request_map(
    req: &NavigateRequest,
    scenario: Option<&Scenario>,
) -> Result<Option<City>, RequestError> {
    if let Some(id) = &req.uav_id {
        if id.is_empty() || id.chars().count() > MAX_ID_LEN || id.chars().any(|c| c.is_control()) {
            return Err(RequestError::at(
                "invalid_value",
                "uav_id",
                format!("a uav_id must be 1-{MAX_ID_LEN} printable characters"),
            ));
        }
    }
    finite(req.position.x, "position.x")?;
    finite(req.position.y, "position.y")?;
    finite(req.goal.x, "goal.x")?;
    finite(req.goal.y, "goal.y")?;
    finite(req.heading, "heading")?;
    if let Some(rays) = &req.rays {
        if req.obstacles.is_some() || req.scenario.is_some() {
            return Err(RequestError::at(
                "invalid_value",
                "rays",
                "send either rays or a map (obstacles or scenario), not both",
            ));
        }
        for (k, &r) in rays.iter().enumerate() {
            if !(r.is_finite() && (0.0..=MAX_COORDINATE).contains(&r)) {
                return Err(RequestError::at(
                    "invalid_value",
                    format!("rays[{k}]"),
                    "a ray reading must be a finite number of metres >= 0",
                ));
            }
        }
    }
    if req.area.is_some() && req.obstacles.is_none() {
        return Err(RequestError::at(
            "invalid_value",
            "area",
            "area goes with obstacles",
        ));
    }
    let mut obstacles = req.obstacles.clone().unwrap_or_default();
    let area = match (scenario, &req.area) {
        (Some(_), Some(_)) => {
            return Err(RequestError::at(
                "invalid_value",
                "area",
                "the scenario gives the area: send area only with obstacles alone",
            ))
        }
        (Some(s), None) => {
            obstacles.extend(City::from_scenario(s).obstacles);
            Some(s.area)
        }
        (None, Some(a)) => Some(*a),
        (None, None) if req.obstacles.is_some() => {
            return Err(RequestError::at(
                "invalid_value",
                "area",
                "obstacles need an area (its edges are walls): {\"width\": .., \"height\": ..}",
            ))
        }
        (None, None) => None,
    };
    let Some(area) = area else { return Ok(None) };
    let sent = req.area.is_some();
    if sent && !(area.width <= MAX_AREA_SIDE && area.height <= MAX_AREA_SIDE) {
        return Err(RequestError::at(
            "invalid_value",
            "area",
            format!("area sides must be at most {MAX_AREA_SIDE} m"),
        ));
    }
    if obstacles.len() > MAX_OBSTACLES {
        return Err(RequestError::at(
            "invalid_value",
            "obstacles",
            format!("at most {MAX_OBSTACLES} obstacles"),
        ));
    }
    for (k, o) in obstacles.iter().enumerate() {
        o.validate()
            .map_err(|m| RequestError::at("invalid_value", format!("obstacles[{k}]"), m))?;
    }
    let city = City::new(area.width, area.height, obstacles)
        .map_err(|m| RequestError::at("invalid_value", "area", m))?;
    if !(0.0..=city.width).contains(&req.position.x)
        || !(0.0..=city.height).contains(&req.position.y)
    {
        return Err(RequestError::at(
            "invalid_value",
            "position",
            format!(
                "position ({}, {}) lies outside the {} x {} m area",
                req.position.x, req.position.y, city.width, city.height
            ),
        ));
    }
    Ok(Some(city))
}

/// One navigation step: validate the request against `nav`, cast the rays from the map when no
/// readings were sent, ask the navigator, and answer. `memory` is the UAV's kept state (fresh
/// for a new transit); `map` is what [`request_map`] returned.
pub fn navigate(
    nav: &dyn Navigator,
    req: &NavigateRequest,
    map: Option<&City>,
    memory: &mut NavMemory,
) -> Result<NavigateResponse, RequestError> {
    let cfg = nav.config();
    let pos = req.position.vec();
    let goal = req.goal.vec();
    let heading = normalize_heading(req.heading);
    let rays = match (&req.rays, map) {
        (Some(r), _) => {
            if r.len() != cfg.rays {
                return Err(RequestError::at(
                    "invalid_value",
                    "rays",
                    format!(
                        "{} ray readings; the {} navigator reads {} over {:.0} degrees",
                        r.len(),
                        nav.name(),
                        cfg.rays,
                        cfg.ray_fan.to_degrees()
                    ),
                ));
            }
            r.iter().map(|v| v.min(cfg.ray_range)).collect()
        }
        (None, Some(city)) => cfg.cast_rays(city, pos, heading),
        (None, None) => {
            return Err(RequestError::at(
                "invalid_value",
                "rays",
                "send the ray readings, or obstacles with an area, or a scenario",
            ))
        }
    };
    if nav.needs_map() && map.is_none() {
        return Err(RequestError::at(
            "map_required",
            "obstacles",
            format!(
                "the {} navigator needs the map: send obstacles with an area, or a scenario",
                nav.name()
            ),
        ));
    }
    let distance = (goal - pos).norm();
    let bearing = relative_bearing(pos, heading, goal);
    let reached = distance <= cfg.goal_radius;
    let sh = ShieldConfig {
        enabled: req.shield,
        ..ShieldConfig::default()
    };
    let mut flown_cfg = cfg.clone();
    if let Some(w) = req.turn_rate {
        if !(w.is_finite() && w > 0.0 && w <= 100.0) {
            return Err(RequestError::at(
                "invalid_value",
                "turn_rate",
                "turn_rate must be a finite number of radians/s in (0, 100]",
            ));
        }
        flown_cfg.turn_rate = Some(w);
    }
    let (flown, fraction, shielded) = if reached {
        (0.0, 0.0, false)
    } else {
        let input = NavInput {
            pos,
            heading,
            goal,
            rays: &rays,
            city: map,
        };
        let (_, k) = command(nav, &flown_cfg, &sh, &input, memory).map_err(|e| RequestError {
            code: e.code,
            field: None,
            message: e.message,
        })?;
        (k.yaw_command, k.speed_fraction, k.changed)
    };
    let yaw = step_motion(&flown_cfg, pos, heading, flown, fraction).yaw;
    memory.steps += 1;
    Ok(NavigateResponse {
        navigator: nav.name().to_string(),
        uav_id: req.uav_id.clone(),
        speed: cfg.speed * fraction,
        heading: normalize_heading(heading + yaw),
        yaw,
        yaw_command: flown,
        shielded,
        goal_distance: distance,
        goal_bearing: bearing,
        reached,
        rays,
        steps: memory.steps,
    })
}
