//! Request and response bodies shared by the CLI (`skycover evaluate`) and the HTTP service
//! (`POST /v1/evaluate`), and their validation. Defined once, here; the plan bodies
//! (`POST /v1/plan`) live beside them in `api/plan.rs`.

use crate::field::Vec2;
use crate::metrics::CoverageMetrics;
use crate::model::World;
use crate::reward::RewardTerms;
use crate::scenario::MAX_UAVS;
use crate::swarm::Command;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::f64::consts::TAU;

mod plan;
pub use plan::{
    evaluate_response_is_finite, non_finite_error, plan_swarm, prepare_inline, PlanMetrics,
    PlanRequest, PlanResponse, Planned, ScenarioSpec, ServiceEvaluateRequest, MAX_INLINE_WORK,
};

/// Longest UAV id accepted.
pub const MAX_ID_LEN: usize = 64;

/// One UAV's state as a client reports it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UavState {
    /// The client's id for this UAV (unique in the request, 1-64 characters).
    pub id: String,
    /// East (m), inside the area.
    pub x: f64,
    /// North (m), inside the area.
    pub y: f64,
    /// phi, the interest sensed over the last period (Eq. 7); computed as a hover when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensed: Option<f64>,
}

/// A command for one UAV, matched by id.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UavCommand {
    /// The UAV's id.
    pub id: String,
    /// Speed (m/s) in [0, v_max].
    pub speed: f64,
    /// Heading (rad) in [0, 2 pi), counter-clockwise from east.
    pub heading: f64,
}

/// Body of `skycover evaluate` and `POST /v1/evaluate`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluateRequest {
    /// The swarm before the period.
    pub uavs: Vec<UavState>,
    /// One command per UAV; absent means every UAV hovers.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub commands: Option<Vec<UavCommand>>,
    /// Id of the sink UAV; default: the UAV at the scenario's sink index in `uavs`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sink: Option<String>,
}

/// One UAV after the period.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UavOutcome {
    /// The UAV's id.
    pub id: String,
    /// East after the move (m).
    pub x: f64,
    /// North after the move (m).
    pub y: f64,
    /// phi_i sensed along the path (Eq. 7).
    pub sensed: f64,
    /// Whether it reaches the sink over radio links.
    pub connected: bool,
    /// Hops to the sink on the shortest path; null when disconnected.
    pub hops: Option<u32>,
    /// Shortest path length to the sink (m); null when disconnected.
    pub path_m: Option<f64>,
    /// Whether it ended inside a no-fly zone.
    pub in_no_fly_zone: bool,
}

/// Response of `skycover evaluate` and `POST /v1/evaluate`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvaluateResponse {
    /// The scenario's name.
    pub scenario: String,
    /// The UAVs after the move, in request order.
    pub uavs: Vec<UavOutcome>,
    /// The unweighted reward terms.
    pub terms: RewardTerms,
    /// The reward mode the weighted reward uses.
    pub reward_mode: String,
    /// The weighted reward.
    pub reward: f64,
    /// The coverage metrics of the positions after the move.
    pub metrics: CoverageMetrics,
}

/// A request that cannot be served: what was wrong, and where.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct RequestError {
    /// Machine-readable kind: `invalid_value`, `duplicate_id`, `unknown_id`, `missing_id`,
    /// `swarm_size`, ...
    pub code: &'static str,
    /// JSON path of the offending field, when there is one (`uavs[3].x`).
    pub field: Option<String>,
    /// What was wrong and what was expected.
    pub message: String,
}

impl RequestError {
    /// An error about one field.
    pub fn at(code: &'static str, field: impl Into<String>, message: impl Into<String>) -> Self {
        RequestError {
            code,
            field: Some(field.into()),
            message: message.into(),
        }
    }
}

/// A validated swarm: positions in request order and the sink's index.
#[derive(Debug, Clone, PartialEq)]
pub struct SwarmState {
    /// Ids in request order.
    pub ids: Vec<String>,
    /// Positions (m).
    pub positions: Vec<Vec2>,
    /// phi of each UAV (reported, or computed as a hover at its position).
    pub sensed: Vec<f64>,
    /// Index of the sink in `ids`.
    pub sink: usize,
}

impl SwarmState {
    /// Check a reported swarm against a scenario: size, ids, finite positions inside the area,
    /// finite non-negative sensed values, and the sink.
    pub fn validate(
        world: &World,
        uavs: &[UavState],
        sink: Option<&str>,
    ) -> Result<SwarmState, RequestError> {
        let s = &world.scenario;
        if uavs.is_empty() {
            return Err(RequestError::at(
                "swarm_size",
                "uavs",
                "the swarm is empty: list at least one UAV",
            ));
        }
        if uavs.len() > MAX_UAVS {
            return Err(RequestError::at(
                "swarm_size",
                "uavs",
                format!(
                    "the swarm has {} UAVs; at most {MAX_UAVS} are accepted",
                    uavs.len()
                ),
            ));
        }
        let mut seen: HashMap<&str, usize> = HashMap::with_capacity(uavs.len());
        let mut positions = Vec::with_capacity(uavs.len());
        let mut sensed = Vec::with_capacity(uavs.len());
        for (i, u) in uavs.iter().enumerate() {
            check_id(&u.id, &format!("uavs[{i}].id"))?;
            if let Some(j) = seen.insert(u.id.as_str(), i) {
                return Err(RequestError::at(
                    "duplicate_id",
                    format!("uavs[{i}].id"),
                    format!("UAV id {:?} appears twice (uavs[{j}] and uavs[{i}])", u.id),
                ));
            }
            for (name, v, limit) in [("x", u.x, s.area.width), ("y", u.y, s.area.height)] {
                if !v.is_finite() {
                    return Err(RequestError::at(
                        "invalid_value",
                        format!("uavs[{i}].{name}"),
                        format!("UAV {:?}: {name} must be a finite number (m)", u.id),
                    ));
                }
                if !(0.0..=limit).contains(&v) {
                    return Err(RequestError::at(
                        "invalid_value",
                        format!("uavs[{i}].{name}"),
                        format!(
                            "UAV {:?}: {name} = {v} lies outside the area (expected 0 to {limit} m)",
                            u.id
                        ),
                    ));
                }
            }
            let p = Vec2::new(u.x, u.y);
            let phi = match u.sensed {
                None => world.sensed_at(p),
                Some(v) if v.is_finite() && v >= 0.0 => v,
                Some(v) => {
                    return Err(RequestError::at(
                        "invalid_value",
                        format!("uavs[{i}].sensed"),
                        format!(
                            "UAV {:?}: sensed must be a finite number >= 0, got {v}",
                            u.id
                        ),
                    ))
                }
            };
            positions.push(p);
            sensed.push(phi);
        }
        let sink = match sink {
            Some(id) => *seen.get(id).ok_or_else(|| {
                RequestError::at("unknown_id", "sink", format!("sink {id:?} is not one of the listed UAV ids"))
            })?,
            None if s.sink < uavs.len() => s.sink,
            None => {
                return Err(RequestError::at(
                    "swarm_size",
                    "uavs",
                    format!(
                        "the scenario's sink is UAV index {} but only {} UAVs are listed; list it or name it with \"sink\"",
                        s.sink,
                        uavs.len()
                    ),
                ))
            }
        };
        Ok(SwarmState {
            ids: uavs.iter().map(|u| u.id.clone()).collect(),
            positions,
            sensed,
            sink,
        })
    }

    /// Match commands to UAVs by id: exactly one per UAV, speeds in [0, v_max], headings in
    /// [0, 2 pi] (2 pi is read as 0).
    pub fn match_commands(
        &self,
        world: &World,
        commands: &[UavCommand],
    ) -> Result<Vec<Command>, RequestError> {
        let v_max = world.scenario.v_max;
        let index: HashMap<&str, usize> = self
            .ids
            .iter()
            .enumerate()
            .map(|(i, id)| (id.as_str(), i))
            .collect();
        let mut out: Vec<Option<Command>> = vec![None; self.ids.len()];
        for (k, c) in commands.iter().enumerate() {
            let i = *index.get(c.id.as_str()).ok_or_else(|| {
                RequestError::at(
                    "unknown_id",
                    format!("commands[{k}].id"),
                    format!(
                        "command for {:?}, which is not one of the listed UAV ids",
                        c.id
                    ),
                )
            })?;
            if out[i].is_some() {
                return Err(RequestError::at(
                    "duplicate_id",
                    format!("commands[{k}].id"),
                    format!("UAV {:?} has more than one command", c.id),
                ));
            }
            if !(c.speed.is_finite() && (0.0..=v_max).contains(&c.speed)) {
                return Err(RequestError::at(
                    "invalid_value",
                    format!("commands[{k}].speed"),
                    format!(
                        "UAV {:?}: speed must be a finite number in [0, {v_max}] m/s, got {}",
                        c.id, c.speed
                    ),
                ));
            }
            if !(c.heading.is_finite() && (0.0..=TAU).contains(&c.heading)) {
                return Err(RequestError::at(
                    "invalid_value",
                    format!("commands[{k}].heading"),
                    format!(
                        "UAV {:?}: heading must be a finite angle in [0, 2*pi) rad, got {}",
                        c.id, c.heading
                    ),
                ));
            }
            let heading = if c.heading >= TAU { 0.0 } else { c.heading };
            out[i] = Some(Command {
                speed: c.speed,
                heading,
            });
        }
        out.into_iter()
            .enumerate()
            .map(|(i, c)| {
                c.ok_or_else(|| {
                    RequestError::at(
                        "missing_id",
                        "commands",
                        format!("no command for UAV {:?}: give one per UAV, or omit \"commands\" to hover", self.ids[i]),
                    )
                })
            })
            .collect()
    }
}

fn check_id(id: &str, field: &str) -> Result<(), RequestError> {
    if id.is_empty() || id.chars().count() > MAX_ID_LEN || id.chars().any(|c| c.is_control()) {
        return Err(RequestError::at(
            "invalid_value",
            field,
            format!("a UAV id must be 1-{MAX_ID_LEN} printable characters, got {id:?}"),
        ));
    }
    Ok(())
}

/// Apply one period and judge the positions after it: the body of `evaluate`.
pub fn evaluate(world: &World, req: &EvaluateRequest) -> Result<EvaluateResponse, RequestError> {
    let state = SwarmState::validate(world, &req.uavs, req.sink.as_deref())?;
    let commands = match &req.commands {
        Some(c) => state.match_commands(world, c)?,
        None => vec![Command::HOVER; state.ids.len()],
    };
    Ok(outcome(world, &state, &commands))
}

/// The evaluate response for a validated swarm and its commands.
pub fn outcome(world: &World, state: &SwarmState, commands: &[Command]) -> EvaluateResponse {
    let moved = world.step(&state.positions, commands, state.sink);
    let a = world.assess(&moved, state.sink, true);
    let uavs = state
        .ids
        .iter()
        .enumerate()
        .map(|(i, id)| UavOutcome {
            id: id.clone(),
            x: moved.positions[i].x,
            y: moved.positions[i].y,
            sensed: moved.sensed[i],
            connected: a.reach[i].connected,
            hops: a.reach[i].hops,
            path_m: a.reach[i].path_m,
            in_no_fly_zone: a.in_no_fly_zone[i],
        })
        .collect();
    EvaluateResponse {
        scenario: world.scenario.name.clone(),
        uavs,
        terms: a.terms,
        reward_mode: world.scenario.reward_mode.name().to_string(),
        reward: a.reward,
        metrics: a.metrics.expect("assess was asked for metrics"),
    }
}
