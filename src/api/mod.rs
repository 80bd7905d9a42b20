//! Request and response bodies shared by the CLI (`skycover evaluate`) and the HTTP service
//! (`POST /v1/evaluate`). Defined once, here (the per-UAV reports and their validation live in
//! [`crate::model::state`]); the plan bodies
//! (`POST /v1/plan`) live beside them in `src/api/plan.rs`, and the landing bodies
//! (`POST /v1/land`) in [`land`].

use crate::model::metrics::CoverageMetrics;
use crate::model::reward::RewardTerms;
use crate::model::swarm::Command;
use crate::model::World;
use serde::{Deserialize, Serialize};

// The reports a request carries and the validated state, defined in the model; re-exported here
// because they are part of the request bodies.
pub use crate::model::state::{
    InputWarning, RequestError, SwarmState, UavCommand, UavState, MAX_ID_LEN,
};

pub mod cost;
pub mod land;
pub mod memory;
pub mod navigate;
mod plan;
pub use memory::{MissingUav, SwarmMemory};
pub use plan::{
    check_budget, evaluate_response_is_finite, non_finite_error, plan_swarm, plan_swarm_tracked,
    prepare_inline, prepare_inline_within, PlanMetrics, PlanRequest, PlanResponse, Planned,
    RecoveringUav, ScenarioSpec, ServiceEvaluateRequest, MAX_INLINE_WORK,
};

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
    /// Reported values accepted after clamping (as in `POST /v1/plan`); absent when none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<InputWarning>,
}

/// Apply one period and judge the positions after it: the body of `evaluate`.
pub fn evaluate(world: &World, req: &EvaluateRequest) -> Result<EvaluateResponse, RequestError> {
    let validated = SwarmState::validate_reports(world, &req.uavs, req.sink.as_deref())?;
    let state = validated.state;
    let commands = match &req.commands {
        Some(c) => state.match_commands(world, c)?,
        None => vec![Command::HOVER; state.ids.len()],
    };
    let mut out = outcome(world, &state, &commands);
    out.warnings = validated.warnings;
    Ok(out)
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
        warnings: Vec::new(),
    }
}
