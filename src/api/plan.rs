//! Bodies of `POST /v1/plan` and of the service's `POST /v1/evaluate`, and the planning step
//! every shell shares: validate the swarm, plan, force the commands into range, judge the
//! predicted positions with [`super::outcome`].

#![warn(missing_docs)]
use super::{
    outcome, EvaluateRequest, EvaluateResponse, RequestError, SwarmState, UavCommand, UavState,
};
use crate::model::metrics::CoverageMetrics;
use crate::model::reward::RewardTerms;
use crate::model::scenario::Scenario;
use crate::model::swarm::Command;
use crate::model::World;
use crate::planner::{sanitize, Planner};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::time::Instant;

/// The default budget of one request (work units of [`super::cost`]); kept under this name for
/// callers of [`prepare_inline`].
pub const MAX_INLINE_WORK: f64 = super::cost::DEFAULT_WORK_BUDGET;

/// The scenario a request plans in: a name the service knows, or a whole scenario inline.
#[derive(Debug, Clone, PartialEq)]
pub enum ScenarioSpec {
    /// A scenario the service has loaded (`GET /v1/scenarios`).
    Name(String),
    /// A scenario file's JSON object, validated by [`Scenario::from_value`].
    Inline(serde_json::Value),
}

impl<'de> Deserialize<'de> for ScenarioSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        match d.deserialize_any(StrictValue)? {
            serde_json::Value::String(s) => Ok(ScenarioSpec::Name(s)),
            v @ serde_json::Value::Object(_) => Ok(ScenarioSpec::Inline(v)),
            other => Err(serde::de::Error::custom(format!(
                "expected a scenario name (string) or an inline scenario (object), got {}",
                json_kind(&other)
            ))),
        }
    }
}

/// Builds a [`serde_json::Value`] like its own `Deserialize`, except that a key given twice in
/// one object is an error (as everywhere else in a request) instead of the last one winning.
struct StrictValue;

impl<'de> serde::de::Visitor<'de> for StrictValue {
    type Value = serde_json::Value;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("any JSON value")
    }
    fn visit_bool<E>(self, v: bool) -> Result<Self::Value, E> {
        Ok(v.into())
    }
    fn visit_i64<E>(self, v: i64) -> Result<Self::Value, E> {
        Ok(v.into())
    }
    fn visit_u64<E>(self, v: u64) -> Result<Self::Value, E> {
        Ok(v.into())
    }
    fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Self::Value, E> {
        serde_json::Number::from_f64(v)
            .map(serde_json::Value::Number)
            .ok_or_else(|| E::custom("a number must be finite"))
    }
    fn visit_str<E>(self, v: &str) -> Result<Self::Value, E> {
        Ok(v.into())
    }
    fn visit_string<E>(self, v: String) -> Result<Self::Value, E> {
        Ok(v.into())
    }
    fn visit_unit<E>(self) -> Result<Self::Value, E> {
        Ok(serde_json::Value::Null)
    }
    fn visit_none<E>(self) -> Result<Self::Value, E> {
        Ok(serde_json::Value::Null)
    }
    fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_any(StrictValue)
    }
    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut a: A) -> Result<Self::Value, A::Error> {
        let mut v = Vec::new();
        while let Some(x) = a.next_element_seed(StrictValue)? {
            v.push(x);
        }
        Ok(serde_json::Value::Array(v))
    }
    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut a: A) -> Result<Self::Value, A::Error> {
        let mut m = serde_json::Map::new();
        while let Some(k) = a.next_key::<String>()? {
            if m.contains_key(&k) {
                return Err(serde::de::Error::custom(format!(
                    "duplicate field `{k}`: give each key once"
                )));
            }
            let v = a.next_value_seed(StrictValue)?;
            m.insert(k, v);
        }
        Ok(serde_json::Value::Object(m))
    }
}

impl<'de> serde::de::DeserializeSeed<'de> for StrictValue {
    type Value = serde_json::Value;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_any(self)
    }
}

impl Serialize for ScenarioSpec {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            ScenarioSpec::Name(n) => s.serialize_str(n),
            ScenarioSpec::Inline(v) => v.serialize(s),
        }
    }
}

fn json_kind(v: &serde_json::Value) -> &'static str {
    match v {
        serde_json::Value::Null => "null",
        serde_json::Value::Bool(_) => "a boolean",
        serde_json::Value::Number(_) => "a number",
        serde_json::Value::String(_) => "a string",
        serde_json::Value::Array(_) => "an array",
        serde_json::Value::Object(_) => "an object",
    }
}

/// Body of `POST /v1/plan`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanRequest {
    /// The client's name for this swarm (1-64 printable characters); when given, the call is
    /// recorded in the swarm's history (`GET /v1/swarms/{id}/metrics`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub swarm_id: Option<String>,
    /// The scenario: a loaded name, or an inline scenario object.
    pub scenario: ScenarioSpec,
    /// The planner's name (`GET /v1/planners`).
    pub planner: String,
    /// The swarm now.
    pub uavs: Vec<UavState>,
    /// Id of the sink UAV; default: the UAV at the scenario's sink index in `uavs`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sink: Option<String>,
}

/// How the predicted positions (after one period of the plan) score: the evaluate terms, the
/// weighted reward and the coverage metrics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanMetrics {
    /// The scenario's name (`inline` names come from the inline object or default to `inline`).
    pub scenario: String,
    /// The unweighted reward terms.
    pub terms: RewardTerms,
    /// The reward mode the weighted reward uses.
    pub reward_mode: String,
    /// The weighted reward.
    pub reward: f64,
    /// The coverage metrics of the predicted positions.
    pub coverage: CoverageMetrics,
}

/// Response of `POST /v1/plan`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanResponse {
    /// One command per UAV, in request order: finite, speed in [0, v_max], heading in [0, 2 pi).
    pub commands: Vec<UavCommand>,
    /// The planner that produced them.
    pub planner: String,
    /// Set when the planner fell back to a safe plan: why.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fallback: Option<String>,
    /// How the predicted positions score.
    pub metrics: PlanMetrics,
    /// Wall time of validation, planning and scoring (ms).
    pub elapsed_ms: f64,
}

impl PlanResponse {
    /// Whether every number in the response is finite (a scenario with huge weights can
    /// overflow; such a result is refused rather than sent as `null`).
    pub fn is_finite(&self) -> bool {
        self.commands
            .iter()
            .all(|c| c.speed.is_finite() && c.heading.is_finite())
            && self.metrics.reward.is_finite()
            && terms_finite(&self.metrics.terms)
            && coverage_finite(&self.metrics.coverage)
            && self.elapsed_ms.is_finite()
    }
}

/// Whether every number in an evaluate response is finite.
pub fn evaluate_response_is_finite(r: &EvaluateResponse) -> bool {
    r.reward.is_finite()
        && terms_finite(&r.terms)
        && coverage_finite(&r.metrics)
        && r.uavs.iter().all(|u| {
            u.x.is_finite()
                && u.y.is_finite()
                && u.sensed.is_finite()
                && u.path_m.is_none_or(f64::is_finite)
        })
}

fn terms_finite(t: &RewardTerms) -> bool {
    [t.interest, t.spread, t.connected, t.energy_j, t.collisions]
        .iter()
        .all(|v| v.is_finite())
}

fn coverage_finite(m: &CoverageMetrics) -> bool {
    [
        m.coverage_interest,
        m.coverage_area,
        m.connected_fraction,
        m.lloyd_cost,
        m.energy_j,
        m.collisions,
    ]
    .iter()
    .all(|v| v.is_finite())
}

/// The error for a result that overflowed.
pub fn non_finite_error() -> RequestError {
    RequestError::at(
        "non_finite_result",
        "scenario",
        "the scenario's values overflow: a reward term or metric is not a finite number; use smaller field weights (beta) or areas",
    )
}

/// Body of the service's `POST /v1/evaluate`: the CLI's [`EvaluateRequest`] plus the scenario's
/// name. (A separate type, so the CLI's body keeps rejecting a `scenario` field.)
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServiceEvaluateRequest {
    /// A loaded scenario's name; default: the embedded default (`paper-n20`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario: Option<String>,
    /// The swarm before the period.
    pub uavs: Vec<UavState>,
    /// One command per UAV; absent means every UAV hovers.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub commands: Option<Vec<UavCommand>>,
    /// Id of the sink UAV; default: the UAV at the scenario's sink index in `uavs`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sink: Option<String>,
}

impl ServiceEvaluateRequest {
    /// Split into the scenario name and the CLI's body.
    pub fn into_parts(self) -> (Option<String>, EvaluateRequest) {
        (
            self.scenario,
            EvaluateRequest {
                uavs: self.uavs,
                commands: self.commands,
                sink: self.sink,
            },
        )
    }
}

/// Validate an inline scenario and prepare it for a swarm of `uav_count` UAVs, refusing one whose
/// estimated work (planning like hover) exceeds [`MAX_INLINE_WORK`]. Errors name the field under
/// `scenario.`.
pub fn prepare_inline(value: serde_json::Value, uav_count: usize) -> Result<World, RequestError> {
    prepare_inline_within(value, uav_count, MAX_INLINE_WORK, |_| Some(0.0))
}

/// Validate an inline scenario, estimate the request's work (with the planner's own estimate
/// `plan_work` of the validated scenario) and refuse it over `budget` work units before
/// preparing anything (422 `scenario_too_large`, naming the budget); otherwise prepare it.
pub fn prepare_inline_within(
    value: serde_json::Value,
    uav_count: usize,
    budget: f64,
    plan_work: impl FnOnce(&Scenario) -> Option<f64>,
) -> Result<World, RequestError> {
    let s = Scenario::from_value(value, "inline").map_err(|e| {
        let field = if e.path.is_empty() {
            "scenario".to_string()
        } else {
            format!("scenario.{}", e.path)
        };
        RequestError::at(
            "invalid_scenario",
            field,
            format!("inline scenario: {}", e.message),
        )
    })?;
    let work = super::cost::estimate(&s, uav_count, true, plan_work(&s));
    check_budget(&work, &s, uav_count, budget)?;
    Ok(World::new(s))
}

/// The 422 for a request whose estimate exceeds `budget`.
pub fn check_budget(
    w: &super::cost::WorkEstimate,
    s: &Scenario,
    n: usize,
    budget: f64,
) -> Result<(), RequestError> {
    match w.over_budget(s, n, budget) {
        Some(msg) => Err(RequestError::at("scenario_too_large", "scenario", msg)),
        None => Ok(()),
    }
}

/// A plan and the swarm it was made for.
#[derive(Debug, Clone, PartialEq)]
pub struct Planned {
    /// The validated swarm.
    pub state: SwarmState,
    /// The response body.
    pub response: PlanResponse,
    /// Time spent inside [`Planner::plan`] (s).
    pub planning_s: f64,
}

/// Validate the swarm, plan one period with `planner`, force every command into range, and
/// score the predicted positions. A planner error becomes a [`RequestError`] with its code
/// (`swarm_size` when a fixed-N policy gets another N); a planner that returns the wrong number
/// of commands is replaced by hover and says so in `fallback`.
pub fn plan_swarm(
    world: &World,
    planner: &dyn Planner,
    uavs: &[UavState],
    sink: Option<&str>,
) -> Result<Planned, RequestError> {
    let start = Instant::now();
    let state = SwarmState::validate(world, uavs, sink)?;
    if let Some(n) = planner.swarm_size() {
        if n != state.ids.len() {
            return Err(RequestError::at(
                "swarm_size",
                "uavs",
                format!(
                    "planner {:?} plans for exactly N = {n} UAVs; the request lists {}",
                    planner.name(),
                    state.ids.len()
                ),
            ));
        }
    }
    let t0 = Instant::now();
    let plan = planner.plan(world, &state).map_err(|e| RequestError {
        code: e.code,
        field: (e.code == "swarm_size").then(|| "uavs".to_string()),
        message: format!("planner {:?}: {}", planner.name(), e.message),
    })?;
    let planning_s = t0.elapsed().as_secs_f64();
    let v_max = world.scenario.v_max;
    let (commands, fallback) = if plan.commands.len() == state.ids.len() {
        let c: Vec<Command> = plan.commands.iter().map(|c| sanitize(*c, v_max)).collect();
        (c, plan.fallback)
    } else {
        (
            vec![Command::HOVER; state.ids.len()],
            Some(format!(
                "planner returned {} commands for {} UAVs; every UAV hovers",
                plan.commands.len(),
                state.ids.len()
            )),
        )
    };
    let out = outcome(world, &state, &commands);
    let response = PlanResponse {
        commands: state
            .ids
            .iter()
            .zip(&commands)
            .map(|(id, c)| UavCommand {
                id: id.clone(),
                speed: c.speed,
                heading: c.heading,
            })
            .collect(),
        planner: planner.name().to_string(),
        fallback,
        metrics: PlanMetrics {
            scenario: out.scenario,
            terms: out.terms,
            reward_mode: out.reward_mode,
            reward: out.reward,
            coverage: out.metrics,
        },
        elapsed_ms: start.elapsed().as_secs_f64() * 1e3,
    };
    if !response.is_finite() {
        return Err(non_finite_error());
    }
    Ok(Planned {
        state,
        response,
        planning_s,
    })
}
