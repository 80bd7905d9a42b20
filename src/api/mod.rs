//! Request and response bodies shared by the CLI (`skycover evaluate`) and the HTTP service
//! (`POST /v2/evaluate`, and the deprecated `POST /v1/evaluate`). Defined once, here (the per-UAV reports and their validation live in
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
pub mod fleet;
pub mod land;
pub mod memory;
pub mod navigate;
mod plan;
pub mod prepared;
pub use memory::{MissingUav, SwarmMemory};
pub use plan::{
    check_budget, non_finite_error, plan_swarm, plan_swarm_tracked, prepare_inline,
    prepare_inline_within, safe_to_fly, NoFlyUav, PlanMetrics, PlanRequest, PlanResponse,
    PlanTiming, Planned, RecoveringUav, ScenarioSpec, ServiceEvaluateRequest, MAX_INLINE_WORK,
};

/// Body of `skycover evaluate` and of `POST /v2/evaluate` and `/v1/evaluate` (which add
/// `scenario`: [`ServiceEvaluateRequest`]).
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

/// Response of `POST /v1/evaluate` (deprecated) and of `skycover evaluate` (`--api v1`, the
/// default): the scenario, terms, reward mode and reward at the top level and `metrics` the
/// coverage metrics alone. Derived from the [`Evaluation`] (`From`), which `POST /v2/evaluate`
/// answers as it is.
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

/// One period applied and judged: the response of `POST /v2/evaluate` and of `skycover evaluate
/// --api v2`. Its `metrics` is the object `POST /v1/plan` answers ([`PlanMetrics`]: scenario,
/// terms, reward mode, reward, coverage).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// The UAVs after the move, in request order.
    pub uavs: Vec<UavOutcome>,
    /// How the positions after the move score, as in `POST /v1/plan`.
    pub metrics: PlanMetrics,
    /// Reported values accepted after clamping, as in `POST /v1/plan` (an empty list when none).
    #[serde(default)]
    pub warnings: Vec<InputWarning>,
}

impl Evaluation {
    /// Whether every number is finite (a scenario with huge weights can overflow; such a result
    /// is refused rather than sent as `null`).
    pub fn is_finite(&self) -> bool {
        self.metrics.is_finite()
            && self.uavs.iter().all(|u| {
                u.x.is_finite()
                    && u.y.is_finite()
                    && u.sensed.is_finite()
                    && u.path_m.is_none_or(f64::is_finite)
            })
    }
}

impl From<Evaluation> for EvaluateResponse {
    /// The v1 shape of the same result: the plan metrics spread over the top level.
    fn from(e: Evaluation) -> Self {
        let PlanMetrics {
            scenario,
            terms,
            reward_mode,
            reward,
            coverage,
        } = e.metrics;
        EvaluateResponse {
            scenario,
            uavs: e.uavs,
            terms,
            reward_mode,
            reward,
            metrics: coverage,
            warnings: e.warnings,
        }
    }
}

/// Apply one period and judge the positions after it: the body of `evaluate`, in the
/// `POST /v2/evaluate` shape.
pub fn evaluation(world: &World, req: &EvaluateRequest) -> Result<Evaluation, RequestError> {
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

/// [`evaluation`] in the `POST /v1/evaluate` shape (what `skycover evaluate` prints by default).
pub fn evaluate(world: &World, req: &EvaluateRequest) -> Result<EvaluateResponse, RequestError> {
    evaluation(world, req).map(EvaluateResponse::from)
}

/// The evaluation of a validated swarm and its commands (no warnings).
pub fn outcome(world: &World, state: &SwarmState, commands: &[Command]) -> Evaluation {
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
    Evaluation {
        uavs,
        metrics: PlanMetrics {
            scenario: world.scenario.name.clone(),
            terms: a.terms,
            reward_mode: world.scenario.reward_mode.name().to_string(),
            reward: a.reward,
            coverage: a.metrics.expect("assess was asked for metrics"),
        },
        warnings: Vec::new(),
    }
}
