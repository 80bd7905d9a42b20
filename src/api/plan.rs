//! Bodies of `POST /v1/plan` and of the service's `POST /v2/evaluate` (and `/v1/evaluate`),
//! and the planning step every shell shares: validate the swarm, plan, force the commands into
//! range, judge the predicted positions with [`super::outcome`].

#![warn(missing_docs)]
use super::memory::{MissingUav, SwarmMemory, TrackReport};
use super::{outcome, EvaluateRequest, RequestError, SwarmState, UavCommand, UavState};
use crate::model::belief::{FieldBelief, FieldKnowledge};
use crate::model::field::Vec2;
use crate::model::metrics::CoverageMetrics;
use crate::model::recovery::{self, RecoveryKind};
use crate::model::reward::RewardTerms;
use crate::model::scenario::Scenario;
use crate::model::shield;
use crate::model::state::{swarm_size_warning, InputWarning};
use crate::model::swarm::Command;
use crate::model::track::{PositionFilter, TrackUpdate};
use crate::model::zones;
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
/// weighted reward and the coverage metrics. `POST /v2/evaluate` answers the same object for
/// the positions after the period it applies.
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

/// Where a plan request's time went in the service, so a client can tell waiting from working
/// (the rest of what it measures is the network and reading the body).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlanTiming {
    /// From the request's handler starting (its body read) to its job starting: reading the
    /// swarm's memory from the store, waiting for a thread of its lane and the hop to it (ms).
    pub queued_ms: f64,
    /// Validating and preparing an inline scenario seen for the first time (0 otherwise) (ms).
    pub prepare_ms: f64,
    /// Validation of the reports, planning and scoring: `elapsed_ms` (ms).
    pub plan_ms: f64,
}

/// Response of `POST /v1/plan`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanResponse {
    /// One command per UAV, in request order: finite, speed in [0, v_max], heading in [0, 2 pi).
    pub commands: Vec<UavCommand>,
    /// The planner that produced them.
    pub planner: String,
    /// The trained policy that planned (`ddpg:general`, `ddpg:paper-n20`, ...), for planners
    /// that run one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy: Option<String>,
    /// Set when the planner fell back to a safe plan: why.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fallback: Option<String>,
    /// How the predicted positions score.
    pub metrics: PlanMetrics,
    /// Wall time of validation, planning and scoring (ms); the same as `timing.plan_ms`.
    pub elapsed_ms: f64,
    /// Where the service spent the request's time (the service fills it in; absent from
    /// answers computed elsewhere, such as `skycover plan`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timing: Option<PlanTiming>,
    /// How long the commands are valid (s): one control period, tau. A UAV whose command is
    /// older should hold position (as PX4's offboard mode does when setpoints stop).
    #[serde(default)]
    pub valid_for_s: f64,
    /// The link margin planned with (m): the scenario's, or wider when its `adaptive_margin`
    /// widened it to the spread of the swarm's reports.
    #[serde(default)]
    pub link_margin_m: f64,
    /// Reported values accepted after clamping (a position up to one period of flight outside
    /// the area, a slightly negative sensed value): which UAV, which field, what was done.
    #[serde(default)]
    pub warnings: Vec<InputWarning>,
    /// UAVs the planner is steering back (planners that keep the swarm connected): cut off from
    /// the sink in the reported positions, or connected only over a link beyond the margin.
    #[serde(default)]
    pub recovering: Vec<RecoveringUav>,
    /// UAVs of the swarm's previous call (same `swarm_id`) absent from this one, planned around
    /// at their assumed positions (see [`super::memory`]); no command is returned for them.
    #[serde(default)]
    pub missing: Vec<MissingUav>,
    /// What the plan knew of the field, when the scenario does not know it (`field_knowledge`
    /// `sensed` or `prior`); absent when the field is known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub field: Option<FieldSummary>,
    /// UAVs reported inside a no-fly zone, each steered out by the shortest way (a fixed sink
    /// only reported): the warning that comes with every collision the metrics predict.
    #[serde(default)]
    pub no_fly: Vec<NoFlyUav>,
    /// The position track (scenario `position_filter` `track`, the default): each reported
    /// UAV's estimated position, the position planned with, and its uncertainty; absent under
    /// another filter.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub track: Option<TrackReport>,
    /// Set when the call carried no `swarm_id`: nothing is remembered between such calls, so
    /// the reports were planned as they are (no track, no adaptive margin, no missing UAVs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub memory_note: Option<String>,
}

/// A UAV reported inside a no-fly zone ([`crate::model::zones`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NoFlyUav {
    /// The UAV's id.
    pub id: String,
    /// Index of the zone it is deepest in (`no_fly_zones[k]` of the scenario).
    pub zone: usize,
    /// How far inside the zone's edge it was reported (m).
    pub depth_m: f64,
    /// Whether its command leaves it inside after this period (a zone deeper than a period's
    /// flight, or a sink that does not move).
    pub inside_after: bool,
    /// What was done.
    pub message: String,
}

impl NoFlyUav {
    fn new(world: &World, planning: &SwarmState, z: &zones::InsideZone) -> Self {
        let fixed_sink = z.uav == planning.sink && !world.scenario.sink_moves;
        let done = if fixed_sink {
            "the sink does not move, so it stays inside".to_string()
        } else if z.inside_after {
            "steered out radially at v_max; still inside after this period".to_string()
        } else {
            "steered out radially; outside after this period".to_string()
        };
        NoFlyUav {
            id: planning.ids[z.uav].clone(),
            zone: z.zone,
            depth_m: z.depth_m,
            inside_after: z.inside_after,
            message: format!(
                "reported {:.1} m inside no_fly_zones[{}]: {done}",
                z.depth_m, z.zone
            ),
        }
    }
}

/// How much of an unknown field a plan had learned ([`crate::model::belief`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FieldSummary {
    /// The scenario's `field_knowledge`: `sensed` or `prior`.
    pub knowledge: FieldKnowledge,
    /// Share of the area whose belief is still about as uncertain as the prior (standard
    /// deviation above half the prior's): ground the swarm has not explored.
    pub unexplored_share: f64,
    /// Control periods the belief has taken in (this call's included).
    pub periods: u64,
    /// Sensed values it has taken in.
    pub observations: u64,
    /// Whether the belief came from this swarm's earlier calls (a `swarm_id` with memory of
    /// the same scenario); `false`: it holds this call's values alone.
    pub remembered: bool,
}

/// A UAV being steered back toward the swarm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecoveringUav {
    /// The UAV's id.
    pub id: String,
    /// `disconnected` (no path to the sink within r_c) or `beyond_margin` (a path within r_c,
    /// none within r_c - link_margin).
    pub reason: RecoveryKind,
    /// Id of the tightly connected UAV it is steered toward.
    pub toward: String,
    /// Its reported distance to that UAV (m).
    pub distance_m: f64,
}

impl PlanResponse {
    /// Whether every number in the response is finite (a scenario with huge weights can
    /// overflow; such a result is refused rather than sent as `null`).
    pub fn is_finite(&self) -> bool {
        self.commands
            .iter()
            .all(|c| c.speed.is_finite() && c.heading.is_finite())
            && self.metrics.is_finite()
            && self.elapsed_ms.is_finite()
            && self.timing.is_none_or(|t| {
                t.queued_ms.is_finite() && t.prepare_ms.is_finite() && t.plan_ms.is_finite()
            })
            && self.valid_for_s.is_finite()
            && self.link_margin_m.is_finite()
            && self.recovering.iter().all(|r| r.distance_m.is_finite())
            && self.no_fly.iter().all(|z| z.depth_m.is_finite())
            && self
                .missing
                .iter()
                .all(|m| m.x.is_finite() && m.y.is_finite())
            && self
                .warnings
                .iter()
                .all(|w| w.reported.is_finite() && w.used.is_finite())
            && self.track.as_ref().is_none_or(|t| {
                t.measurement_sd_m.is_finite()
                    && t.uavs
                        .iter()
                        .all(|u| u.x.is_finite() && u.y.is_finite() && u.sd_m.is_finite())
            })
    }
}

impl PlanMetrics {
    /// Whether the reward, every term and every metric are finite.
    pub fn is_finite(&self) -> bool {
        self.reward.is_finite() && terms_finite(&self.terms) && coverage_finite(&self.coverage)
    }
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

/// Body of the service's `POST /v2/evaluate` and `/v1/evaluate`: the CLI's [`EvaluateRequest`]
/// plus the scenario's name. (A separate type, so the CLI's body keeps rejecting a `scenario` field.)
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServiceEvaluateRequest {
    /// The scenario: a loaded name, or an inline scenario object, as in `POST /v1/plan`.
    /// Required by `/v2/evaluate`; the deprecated `/v1/evaluate` still reads its absence as
    /// the embedded default (`paper-n20`), as it always did.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario: Option<ScenarioSpec>,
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
    /// Split into the scenario and the CLI's body.
    pub fn into_parts(self) -> (Option<ScenarioSpec>, EvaluateRequest) {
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
    /// The validated swarm in request order, at the positions planned with (clamped, and
    /// smoothed when the scenario's `report_smoothing` asks); missing UAVs are not in it.
    pub state: SwarmState,
    /// The response body.
    pub response: PlanResponse,
    /// Time spent inside [`Planner::plan`] (s).
    pub planning_s: f64,
    /// The swarm as planned, missing UAVs included: what the next call of the same swarm needs.
    pub memory: SwarmMemory,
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
    plan_swarm_tracked(world, planner, uavs, sink, None)
}

/// The link margin to plan with (m): the scenario's, or with `adaptive_margin` z > 0, `z`
/// standard deviations of a link's length error (`link_error_sd`, m: from the position tracks'
/// variances, or under another filter from the swarm's innovations,
/// [`SwarmMemory::link_error_sd`]) when that is larger, at most r_c / 2.
pub fn adapted_margin(world: &World, link_error_sd: f64) -> f64 {
    let s = &world.scenario;
    let want = s.adaptive_margin * link_error_sd;
    s.link_margin.max(want.min(0.5 * s.r_c))
}

/// A planner's commands (in range, [`sanitize`]d) made safe to fly: out of the no-fly zones,
/// with a UAV inside one flying out ([`zones::keep_out`]), the UAVs of `hold` hovering (they did
/// not report), and for a planner that keeps the swarm connected, the connectivity repair run
/// again after any change (it only slows UAVs along their paths, which keeps them out of the
/// zones).
pub fn safe_to_fly(
    world: &World,
    planner: &dyn Planner,
    state: &SwarmState,
    commands: Vec<Command>,
    hold: &[usize],
) -> (Vec<Command>, zones::ZoneReport) {
    let (mut guarded, report) = zones::keep_out(world, &state.positions, &commands, state.sink);
    for &k in hold {
        guarded[k] = Command::HOVER;
    }
    if planner.recovers() && guarded != commands {
        guarded = shield::protect(world, &state.positions, &guarded, state.sink).0;
    }
    (guarded, report)
}

/// The no-fly clearance to plan with (m): the scenario's, or with `adaptive_margin` z > 0, z
/// standard deviations `sd` of a position's error along a line (m) when that is larger, at
/// most r_c / 2.
pub fn adapted_clearance(world: &World, sd: f64) -> f64 {
    let s = &world.scenario;
    s.no_fly_clearance
        .max((s.adaptive_margin * sd).min(0.5 * s.r_c))
}

/// The swarm's field belief after this call's reports, or `None` when the scenario knows its
/// field. Each reported UAV's sensed value is taken as sampled along the straight path from
/// where the swarm's memory last had it to where it reports now (at its report alone when it is
/// not remembered). In `sensed` and `prior` mode every report must carry `sensed` (422
/// `sensed_required`): without it there is nothing to learn the field from.
fn believe(
    world: &World,
    memory: Option<&SwarmMemory>,
    reported: &SwarmState,
    uavs: &[UavState],
) -> Result<Option<FieldBelief>, RequestError> {
    let s = &world.scenario;
    if s.field_knowledge == FieldKnowledge::Known {
        return Ok(None);
    }
    if let Some(i) = uavs.iter().position(|u| u.sensed.is_none()) {
        return Err(RequestError::at(
            "sensed_required",
            format!("uavs[{i}].sensed"),
            format!(
                "scenario {:?} plans with field_knowledge {:?}: the field is learned from what the UAVs sense, so every report needs its sensed value (UAV {:?} has none)",
                s.name,
                s.field_knowledge.name(),
                uavs[i].id
            ),
        ));
    }
    let mut belief = memory
        .and_then(|m| m.belief.clone())
        .unwrap_or_else(|| FieldBelief::new(&s.area, s.belief));
    // Where the memory last had each UAV, by id (one pass each way: N may be a thousand).
    let last: std::collections::HashMap<&str, Vec2> = memory
        .map(|m| {
            m.ids
                .iter()
                .map(String::as_str)
                .zip(m.positions.iter().copied())
                .collect()
        })
        .unwrap_or_default();
    let from: Vec<Vec2> = reported
        .ids
        .iter()
        .zip(&reported.positions)
        .map(|(id, p)| last.get(id.as_str()).copied().unwrap_or(*p))
        .collect();
    let prior = (s.field_knowledge == FieldKnowledge::Prior).then_some(&s.field);
    belief.observe_period(
        &s.area,
        &from,
        &reported.positions,
        &reported.sensed,
        s.samples_per_period(),
        prior,
    );
    Ok(Some(belief))
}

/// [`plan_swarm`] for a swarm whose previous call is remembered: UAVs of `memory` absent from
/// `uavs` are planned around as [`super::memory`] says and listed in `missing`.
pub fn plan_swarm_tracked(
    world: &World,
    planner: &dyn Planner,
    uavs: &[UavState],
    sink: Option<&str>,
    memory: Option<&SwarmMemory>,
) -> Result<Planned, RequestError> {
    let start = Instant::now();
    let validated = SwarmState::validate_reports(world, uavs, sink)?;
    let mut reported = validated.state;
    // The positions planned with; the standard deviation of a link's length error they imply
    // (m); that of one position along a line, for the no-fly clearance, when it is not the
    // link's over sqrt 2; and the swarm's innovation estimate to remember.
    let mut tracked = None;
    let (link_error_sd, clearance_sd, innovation_ms) = match world.scenario.position_filter {
        PositionFilter::Track => {
            let fresh = SwarmMemory::default();
            let t = memory.unwrap_or(&fresh).track(
                world,
                &reported.ids,
                &reported.positions,
                &validated.accuracy_m,
            );
            reported.positions.clone_from(&t.positions);
            // A link's length error is the difference of its two ends' errors along it. A zone
            // is a hard limit: its clearance is sized from what one report may be off by, not
            // from the tighter track. Nothing is widened before the swarm has a memory: its
            // first call's tracks hold the prior alone.
            let mean_var = t.variances.iter().sum::<f64>() / t.variances.len().max(1) as f64;
            let (link_sd, clearance_sd) = if memory.is_some() {
                ((2.0 * mean_var).sqrt(), Some(t.report.measurement_sd_m))
            } else {
                (0.0, None)
            };
            let ms = t.innovation_ms;
            tracked = Some(t);
            (link_sd, clearance_sd, ms)
        }
        filter => {
            // The swarm's innovation estimate: how far reports land from their predictions.
            let ms = memory
                .map(|m| m.observe(world, &reported.ids, &reported.positions))
                .unwrap_or(0.0);
            let smoothing = if filter == PositionFilter::Smoothing {
                if let Some(m) = memory {
                    reported.positions = m.smooth(world, &reported.ids, &reported.positions, ms);
                }
                world.scenario.report_smoothing
            } else {
                0.0
            };
            (SwarmMemory::link_error_sd(ms, smoothing), None, ms)
        }
    };
    // A margin and a no-fly clearance widened to the spread the swarm's reports show, when the
    // scenario asks.
    let widened;
    let margin = adapted_margin(world, link_error_sd);
    let clearance = adapted_clearance(
        world,
        clearance_sd.unwrap_or(link_error_sd / std::f64::consts::SQRT_2),
    );
    let world =
        if margin > world.scenario.link_margin || clearance > world.scenario.no_fly_clearance {
            let mut w = world.clone();
            w.scenario.link_margin = margin;
            w.scenario.no_fly_clearance = clearance;
            widened = w;
            &widened
        } else {
            world
        };
    // What the planners are told of the field: in `sensed` and `prior` mode they plan on the
    // swarm's belief, updated with this call's sensed values (and so does the scoring of the
    // predicted positions, the service having no other field).
    let remembered = memory.filter(|m| m.scenario == world.scenario.name);
    let belief = believe(world, remembered, &reported, uavs)?;
    let believed;
    let (world, field_summary) = match &belief {
        Some(b) => {
            let s = &world.scenario;
            let maps = b.maps(&s.area, s.cell);
            let summary = FieldSummary {
                knowledge: s.field_knowledge,
                unexplored_share: maps.unexplored_share(),
                periods: b.periods(),
                observations: b.observations(),
                remembered: remembered.is_some_and(|m| m.belief.is_some()),
            };
            believed = b.planning_world_on(&maps, world, s.field_knowledge);
            (&believed, Some(summary))
        }
        None => (world, None),
    };
    // A fixed-N planner that already has its N reported needs no missing UAVs (a client that
    // renamed its UAVs would otherwise be refused until the old names are forgotten).
    let full = planner
        .swarm_size()
        .is_some_and(|n| reported.ids.len() >= n);
    let ghosts = match memory {
        Some(m) if !full => m.ghosts(world, &reported.ids),
        _ => Vec::new(),
    };
    // The planning swarm and, per reported UAV, its index in it.
    let (planning, index) = if let (false, Some(m)) = (ghosts.is_empty(), memory) {
        // Slots in planning order: Ok(reported index) or Err(ghost index).
        let mut slots: Vec<Result<usize, usize>> = Vec::new();
        for (k, id) in m.ids.iter().enumerate() {
            if let Some(i) = reported.ids.iter().position(|r| r == id) {
                slots.push(Ok(i));
            } else if let Some(g) = ghosts.iter().position(|g| g.order == k) {
                slots.push(Err(g));
            }
        }
        for i in 0..reported.ids.len() {
            if !slots.contains(&Ok(i)) {
                slots.push(Ok(i));
            }
        }
        let mut ids = Vec::with_capacity(slots.len());
        let mut positions = Vec::with_capacity(slots.len());
        let mut sensed = Vec::with_capacity(slots.len());
        let mut index = vec![0; reported.ids.len()];
        for slot in slots {
            match slot {
                Ok(i) => {
                    index[i] = ids.len();
                    ids.push(reported.ids[i].clone());
                    positions.push(reported.positions[i]);
                    sensed.push(reported.sensed[i]);
                }
                Err(g) => {
                    let g = &ghosts[g];
                    ids.push(g.id.clone());
                    positions.push(g.position);
                    sensed.push(world.sensed_at(g.position));
                }
            }
        }
        let sink_id = match sink {
            Some(id) => id,
            None if ids.contains(&m.sink) => m.sink.as_str(),
            None => reported.ids[reported.sink].as_str(),
        };
        let sink = ids
            .iter()
            .position(|id| id == sink_id)
            .expect("the sink is reported or remembered");
        (
            SwarmState {
                ids,
                positions,
                sensed,
                sink,
            },
            index,
        )
    } else {
        let index = (0..reported.ids.len()).collect();
        (reported.clone(), index)
    };
    let n = planning.ids.len();
    if let Some(want) = planner.swarm_size() {
        if want != n {
            return Err(RequestError::at(
                "swarm_size",
                "uavs",
                format!(
                    "planner {:?} plans for exactly N = {want} UAVs; the request lists {}{}",
                    planner.name(),
                    reported.ids.len(),
                    if ghosts.is_empty() {
                        String::new()
                    } else {
                        format!(" and {} are missing", ghosts.len())
                    }
                ),
            ));
        }
    }
    let t0 = Instant::now();
    let plan = planner.plan(world, &planning).map_err(|e| RequestError {
        code: e.code,
        field: (e.code == "swarm_size").then(|| "uavs".to_string()),
        message: format!("planner {:?}: {}", planner.name(), e.message),
    })?;
    let planning_s = t0.elapsed().as_secs_f64();
    let v_max = world.scenario.v_max;
    let (commands, fallback) = if plan.commands.len() == n {
        let c: Vec<Command> = plan.commands.iter().map(|c| sanitize(*c, v_max)).collect();
        (c, plan.fallback)
    } else {
        (
            vec![Command::HOVER; n],
            Some(format!(
                "planner returned {} commands for {} UAVs; every UAV hovers",
                plan.commands.len(),
                n
            )),
        )
    };
    let mut missing_calls = vec![0u32; n];
    let mut hold = Vec::with_capacity(ghosts.len());
    for g in &ghosts {
        // A UAV that did not report gets no command: it holds position.
        let k = planning
            .ids
            .iter()
            .position(|id| *id == g.id)
            .expect("planned");
        hold.push(k);
        missing_calls[k] = g.calls;
    }
    // A reported UAV that `holds` gets hover too (its index in the planning swarm).
    hold.extend(
        uavs.iter()
            .enumerate()
            .filter(|(_, u)| u.holds)
            .map(|(i, _)| index[i]),
    );
    let (commands, zone_report) = safe_to_fly(world, planner, &planning, commands, &hold);
    let no_fly = zone_report
        .inside
        .iter()
        .filter(|z| missing_calls[z.uav] == 0)
        .map(|z| NoFlyUav::new(world, &planning, z))
        .collect();
    let out = outcome(world, &planning, &commands);
    let recovering = if planner.recovers() {
        recovery::classify(world, &planning.positions, planning.sink)
            .into_iter()
            .filter(|r| missing_calls[r.uav] == 0)
            .map(|r| RecoveringUav {
                id: planning.ids[r.uav].clone(),
                reason: r.kind,
                toward: planning.ids[r.toward].clone(),
                distance_m: r.distance_m,
            })
            .collect()
    } else {
        Vec::new()
    };
    let response = PlanResponse {
        commands: index
            .iter()
            .map(|&k| UavCommand {
                id: planning.ids[k].clone(),
                speed: commands[k].speed,
                heading: commands[k].heading,
            })
            .collect(),
        planner: planner.name().to_string(),
        policy: planner.policy(&world.scenario, planning.ids.len()),
        fallback,
        metrics: out.metrics,
        elapsed_ms: 0.0,
        timing: None,
        valid_for_s: world.scenario.tau,
        link_margin_m: world.scenario.link_margin,
        warnings: {
            let mut w = validated.warnings;
            w.extend(swarm_size_warning(&world.scenario, planning.ids.len()));
            w
        },
        recovering,
        missing: ghosts
            .iter()
            .map(|g| MissingUav {
                id: g.id.clone(),
                calls: g.calls,
                x: g.position.x,
                y: g.position.y,
            })
            .collect(),
        field: field_summary,
        no_fly,
        track: tracked.as_ref().map(|t| t.report.clone()),
        memory_note: None,
    };
    // The tracks in planning order: a missing UAV's grown by a period of process noise.
    let (variances, rejected) = match &tracked {
        Some(t) => {
            let q2 = world.scenario.track_process_sd.powi(2);
            let mut variances = vec![q2; n];
            let mut rejected = vec![false; n];
            for (i, &k) in index.iter().enumerate() {
                variances[k] = t.variances[i];
                rejected[k] = t.report.uavs[i].report == TrackUpdate::Rejected;
            }
            if let Some(m) = memory {
                for (g, &k) in ghosts.iter().zip(&hold) {
                    variances[k] = m.ghost_variance(world, g.order).unwrap_or(q2);
                }
            }
            (variances, rejected)
        }
        None => (Vec::new(), Vec::new()),
    };
    let memory = SwarmMemory {
        variances,
        rejected,
        belief,
        scenario: world.scenario.name.clone(),
        sink: planning.ids[planning.sink].clone(),
        ids: planning.ids,
        positions: planning.positions,
        commands,
        missing_calls,
        innovation_ms,
    };
    let mut response = response;
    response.elapsed_ms = start.elapsed().as_secs_f64() * 1e3;
    if !response.is_finite() {
        return Err(non_finite_error());
    }
    Ok(Planned {
        state: reported,
        response,
        planning_s,
        memory,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::field::{InterestField, Rbf};
    use crate::planner::{Convex, Lloyd};

    fn blind_world(field: InterestField) -> World {
        let mut s = Scenario::embedded_default();
        s.field = field;
        s.field_knowledge = FieldKnowledge::Sensed;
        World::new(s)
    }

    fn reports(world: &World) -> Vec<UavState> {
        let mut uavs = UavState::numbered(&world.scenario.start);
        for (u, p) in uavs.iter_mut().zip(&world.scenario.start) {
            u.sensed = Some(world.sensed_at(*p));
        }
        uavs
    }

    #[test]
    fn a_uav_that_holds_is_sent_hover_and_the_rest_still_fly() {
        let world = World::new(Scenario::embedded_default());
        let mut uavs = UavState::numbered(&world.scenario.start);
        let free = plan_swarm(&world, &Lloyd, &uavs, None).unwrap().response;
        assert!(
            free.commands[3].speed > 0.0,
            "Lloyd moves u3 from the start"
        );
        uavs[3].holds = true;
        let held = plan_swarm(&world, &Lloyd, &uavs, None).unwrap().response;
        assert_eq!(held.commands[3].speed, 0.0);
        assert!(held.commands.iter().filter(|c| c.speed > 0.0).count() >= 15);
        // It is a field of the body: a client sends it as JSON.
        let body: UavState =
            serde_json::from_str(r#"{"id": "a", "x": 1, "y": 2, "holds": true}"#).unwrap();
        assert!(body.holds);
    }

    #[test]
    fn a_forgotten_uav_is_neither_predicted_nor_a_relay() {
        let world = World::new(Scenario::embedded_default());
        let uavs = UavState::numbered(&world.scenario.start);
        let first = plan_swarm(&world, &Lloyd, &uavs, None).unwrap();
        // u4 stops reporting: the memory plans around it at its predicted position.
        let without: Vec<UavState> = uavs.iter().filter(|u| u.id != "u4").cloned().collect();
        let ghosted =
            plan_swarm_tracked(&world, &Lloyd, &without, None, Some(&first.memory)).unwrap();
        assert_eq!(ghosted.memory.ids.len(), uavs.len());
        assert!(ghosted.memory.ids.iter().any(|i| i == "u4"));
        // Forgotten, it is gone from the next plan at once (not after MAX_MISSING_CALLS), and
        // the memory's parallel lists stay the same length.
        let mut memory = first.memory.clone();
        memory.forget("u4");
        assert_eq!(memory.ids.len(), uavs.len() - 1);
        assert_eq!(memory.positions.len(), memory.ids.len());
        assert_eq!(memory.commands.len(), memory.ids.len());
        assert_eq!(memory.missing_calls.len(), memory.ids.len());
        let after = plan_swarm_tracked(&world, &Lloyd, &without, None, Some(&memory)).unwrap();
        assert!(after.memory.ids.iter().all(|i| i != "u4"));
        assert!(after.response.missing.is_empty());
        // The sink is never forgotten; an unknown id is no error.
        let sink = memory.sink.clone();
        memory.forget(&sink);
        memory.forget("no-such-uav");
        assert_eq!(memory.ids.len(), uavs.len() - 1);
    }

    #[test]
    fn a_blind_plan_needs_every_sensed_value() {
        let world = blind_world(Scenario::embedded_default().field);
        let mut uavs = reports(&world);
        uavs[3].sensed = None;
        let e = plan_swarm(&world, &Lloyd, &uavs, None).unwrap_err();
        assert_eq!(e.code, "sensed_required");
        assert_eq!(e.field.as_deref(), Some("uavs[3].sensed"));
    }

    #[test]
    fn a_blind_plan_depends_on_the_reports_not_on_the_true_field() {
        // Two worlds whose true fields differ, and the same reports (the values the first
        // field gives): a planner that cannot see the field plans the same in both.
        let a = blind_world(Scenario::embedded_default().field);
        let b = blind_world(InterestField::new(vec![Rbf {
            x: 900.0,
            y: 100.0,
            sigma: 60.0,
            beta: 1.0,
        }]));
        let uavs = reports(&a);
        for planner in [&Lloyd as &dyn Planner, &Convex::default()] {
            let pa = plan_swarm(&a, planner, &uavs, None).unwrap();
            let pb = plan_swarm(&b, planner, &uavs, None).unwrap();
            assert_eq!(
                pa.response.commands,
                pb.response.commands,
                "{}",
                planner.name()
            );
        }
        // Knowing its field, the same planner does see the difference.
        let mut known_a = a.clone();
        known_a.scenario.field_knowledge = FieldKnowledge::Known;
        let mut known_b = b.clone();
        known_b.scenario.field_knowledge = FieldKnowledge::Known;
        let ka = plan_swarm(&known_a, &Lloyd, &uavs, None).unwrap();
        let kb = plan_swarm(&known_b, &Lloyd, &uavs, None).unwrap();
        assert_ne!(ka.response.commands, kb.response.commands);
    }

    #[test]
    fn the_belief_is_remembered_between_calls() {
        let world = blind_world(Scenario::embedded_default().field);
        let uavs = reports(&world);
        let first = plan_swarm(&world, &Lloyd, &uavs, None).unwrap();
        let f = first
            .response
            .field
            .clone()
            .expect("a blind plan says what it knew");
        assert_eq!(
            (f.periods, f.observations, f.remembered),
            (1, uavs.len() as u64, false)
        );
        assert!(
            f.unexplored_share > 0.5 && f.unexplored_share <= 1.0,
            "{f:?}"
        );
        let second = plan_swarm_tracked(&world, &Lloyd, &uavs, None, Some(&first.memory)).unwrap();
        let f = second.response.field.expect("field block");
        assert_eq!(
            (f.periods, f.observations, f.remembered),
            (2, 2 * uavs.len() as u64, true)
        );
        // A known field gives no field block and keeps no belief.
        let mut known = world.clone();
        known.scenario.field_knowledge = FieldKnowledge::Known;
        let k = plan_swarm(&known, &Lloyd, &uavs, None).unwrap();
        assert!(k.response.field.is_none() && k.memory.belief.is_none());
    }
}
