//! The route handlers: parse, look up, run the library off the async threads, answer.

use super::admission::{run_job, Lane};
use super::error::{quote, ApiError, ApiJson};
use super::state::{AppState, Catalog};
use super::store::{RecordedCall, StoreError, StoreHealth};
use super::swarms::{SwarmRecord, SwarmView, TrackView, MAX_LINKS, MAX_ZONES};
use super::telemetry::{self, RequestFacts};
use crate::api::{
    check_budget, cost, evaluation, non_finite_error, plan_swarm_tracked, prepare_inline_within,
    prepared::{content_key, ContentKey},
    EvaluateResponse, Evaluation, PlanRequest, PlanResponse, PlanTiming, RequestError,
    ScenarioSpec, ServiceEvaluateRequest, SwarmState, UavCommand, UavState, MAX_ID_LEN,
};
use crate::model::connectivity;
use crate::model::scenario::NoFlyZone;
use crate::model::scenario::ScenarioFile;
use crate::model::World;
use axum::extract::{Path, RawQuery, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::time::{SystemTime, UNIX_EPOCH};

type Shared = State<Arc<AppState>>;

/// `GET /healthz` and `GET /readyz` body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Health {
    /// `ok` (alive) or `ready`.
    pub status: String,
    /// The swarm store's state (`/readyz` only). Planning answers whatever it is, so a store
    /// that is down does not make the service unready.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub swarm_store: Option<StoreHealth>,
}

/// One entry of `GET /v1/scenarios`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioSummary {
    /// The name requests use.
    pub name: String,
    /// Number of UAVs N.
    pub n: usize,
    /// Free-text description.
    pub description: String,
}

/// `GET /v1/scenarios` body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioList {
    /// The scenario the deprecated `POST /v1/evaluate` uses when it names none
    /// (`/v2/evaluate` requires one).
    pub default: String,
    /// Every loaded scenario, by name.
    pub scenarios: Vec<ScenarioSummary>,
}

/// `GET /v1/scenarios/{name}/start` body: the scenario's start as the `uavs` of a first
/// `POST /v1/plan`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioStart {
    /// The scenario.
    pub scenario: String,
    /// One report per UAV at its start position, ids `u0`, `u1`, ... in the scenario's order.
    pub uavs: Vec<UavState>,
    /// The id of the sink UAV (the one at the scenario's sink index).
    pub sink: String,
}

/// One entry of `GET /v1/planners`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannerInfo {
    /// The name requests use.
    pub name: String,
    /// What it does.
    pub description: String,
    /// The one swarm size it accepts (a policy), absent when any size is accepted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n: Option<usize>,
}

/// `GET /v1/planners` body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannerList {
    /// Every loaded planner, by name.
    pub planners: Vec<PlannerInfo>,
}

/// One entry of `GET /v1/swarms`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SwarmSummary {
    /// The client's swarm id.
    pub swarm_id: String,
    /// Scenario of the last call.
    pub scenario: String,
    /// Calls recorded.
    pub calls: u64,
    /// The last call.
    pub last: SwarmRecord,
}

/// `GET /v1/swarms` body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SwarmList {
    /// Swarms held, most recently used first.
    pub swarms: Vec<SwarmSummary>,
    /// Most swarms held; beyond it the least recently used is evicted.
    pub max_swarms: usize,
    /// Calls kept per swarm.
    pub history_len: usize,
    /// Swarms evicted so far.
    pub evicted: u64,
}

/// `GET /v1/swarms/{id}/metrics` body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SwarmMetrics {
    /// The client's swarm id.
    pub swarm_id: String,
    /// Scenario of the last call.
    pub scenario: String,
    /// Calls recorded (the history keeps the last `history_len`).
    pub calls: u64,
    /// The most recent calls, oldest first.
    pub history: Vec<SwarmRecord>,
    /// The positions reported in the last call.
    pub last_positions: Vec<UavState>,
    /// The commands returned by the last call.
    pub last_commands: Vec<UavCommand>,
}

fn catalog(st: &AppState) -> Result<Arc<Catalog>, ApiError> {
    st.catalog().cloned().ok_or_else(|| {
        ApiError::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "not_ready",
            "the service is still loading its scenarios and policies",
        )
    })
}

fn unknown_scenario(cat: &Catalog, name: &str, field: Option<&str>) -> ApiError {
    let msg = format!(
        "unknown scenario {}; known scenarios: {}",
        quote(name),
        cat.scenario_names().join(", ")
    );
    match field {
        Some(f) => RequestError::at("unknown_scenario", f, msg).into(),
        None => ApiError::new(StatusCode::NOT_FOUND, "unknown_scenario", msg),
    }
}

/// The loaded scenario a route's path names (404 listing the loaded ones when none).
fn path_scenario(st: &AppState, name: &str) -> Result<Arc<World>, ApiError> {
    let cat = catalog(st)?;
    let w = cat.scenarios.get(name).cloned();
    w.ok_or_else(|| unknown_scenario(&cat, name, None))
}

fn named_world(cat: &Catalog, name: &str, field: &str) -> Result<Arc<World>, ApiError> {
    cat.scenarios
        .get(name)
        .cloned()
        .ok_or_else(|| unknown_scenario(cat, name, Some(field)))
}

/// A request's scenario as the handler finds it.
enum Resolved {
    /// A loaded scenario, or an inline one an earlier call prepared.
    Ready(Arc<World>),
    /// An inline scenario seen for the first time: validated, estimated and prepared on the
    /// job's thread, then kept under its content key.
    New(serde_json::Value, ContentKey),
}

/// Look a request's scenario up: by name in the catalog, or inline among the prepared ones.
fn resolve_scenario(
    st: &AppState,
    cat: &Catalog,
    spec: ScenarioSpec,
) -> Result<Resolved, ApiError> {
    match spec {
        ScenarioSpec::Name(name) => named_world(cat, &name, "scenario").map(Resolved::Ready),
        ScenarioSpec::Inline(v) => {
            let key = content_key(&v);
            let cached = st.prepared.get(&key);
            telemetry::record_inline_scenario(cached.is_some());
            Ok(match cached {
                Some(w) => Resolved::Ready(w),
                None => Resolved::New(v, key),
            })
        }
    }
}

/// Check a ready scenario's request against the work budget with its preparation counted when
/// the scenario came inline (as on its first call, so whether a request is accepted never
/// depends on what the service keeps), and answer the estimate of the work left to do.
fn budget_ready(
    w: &World,
    inline: bool,
    n: usize,
    plan_work: Option<f64>,
    budget: f64,
) -> Result<cost::WorkEstimate, ApiError> {
    let s = &w.scenario;
    check_budget(&cost::estimate(s, n, inline, plan_work), s, n, budget)?;
    Ok(cost::estimate(s, n, false, plan_work))
}

/// Run `f` on a blocking thread of the costly lane (see [`super::admission::run_job`]): for
/// routes whose work the service cannot estimate.
pub async fn blocking<T: Send + 'static>(
    st: &AppState,
    f: impl FnOnce() -> T + Send + 'static,
) -> Result<T, ApiError> {
    run_job(st, Lane::Costly, f).await
}

fn now_ms() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_millis() as u64)
        .unwrap_or(0)
}

fn check_swarm_id(id: &str) -> Result<(), ApiError> {
    if id.is_empty() || id.chars().count() > MAX_ID_LEN || id.chars().any(|c| c.is_control()) {
        return Err(RequestError::at(
            "invalid_value",
            "swarm_id",
            format!(
                "a swarm_id must be 1-{MAX_ID_LEN} printable characters, got {}",
                quote(id)
            ),
        )
        .into());
    }
    Ok(())
}

/// `POST /v1/plan`.
pub async fn plan(State(st): Shared, ApiJson(req): ApiJson<PlanRequest>) -> Response {
    let facts = RequestFacts {
        planner: Some(req.planner.clone()),
        n: Some(req.uavs.len()),
    };
    facts.attach(plan_request(&st, req).await.map(Json).into_response())
}

/// The answer's `memory_note` for a call without a `swarm_id`.
const NO_MEMORY_NOTE: &str = "no swarm_id: nothing is remembered between calls, so the reports were planned as they are (no position track, no margin adapted to their noise, no missing UAVs planned around); send the same swarm_id every period";

/// The body of `POST /v1/plan` (also what `serve --demo` calls each period): validate, plan on
/// a blocking thread, record the call under its `swarm_id`.
pub async fn plan_request(st: &Arc<AppState>, req: PlanRequest) -> Result<PlanResponse, ApiError> {
    let arrived = std::time::Instant::now();
    let cat = catalog(st)?;
    if let Some(id) = &req.swarm_id {
        check_swarm_id(id)?;
    }
    let entry = cat.planners.get(&req.planner).ok_or_else(|| {
        ApiError::from(RequestError::at(
            "unknown_planner",
            "planner",
            format!(
                "unknown planner {}; loaded planners: {}",
                quote(&req.planner),
                cat.planners.names().join(", ")
            ),
        ))
    })?;
    // With a swarm_id, missing UAVs may make up the policy's N; plan_swarm_tracked checks it.
    if let (Some(n), None) = (entry.n, &req.swarm_id) {
        if n != req.uavs.len() {
            return Err(RequestError::at(
                "swarm_size",
                "uavs",
                format!(
                    "planner {:?} plans for exactly N = {n} UAVs; the request lists {}",
                    req.planner,
                    req.uavs.len()
                ),
            )
            .into());
        }
    }
    let n = req.uavs.len();
    let budget = st.config.max_request_work;
    // A loaded scenario is estimated here, before queueing, and so is an inline one prepared
    // by an earlier call; a new inline one once it is validated on the costly lane, before its
    // grid is prepared.
    let PlanRequest {
        swarm_id,
        scenario,
        planner: planner_name,
        uavs,
        sink,
    } = req;
    let inline = matches!(scenario, ScenarioSpec::Inline(_));
    let resolved = resolve_scenario(st, &cat, scenario)?;
    let (lane, inline_key) = match &resolved {
        Resolved::Ready(w) => {
            let plan_work = entry.planner.work(&w.scenario, n);
            let est = budget_ready(w, inline, n, plan_work, budget)?;
            (Lane::of_plan(entry.planner.as_ref(), &est), None)
        }
        Resolved::New(_, key) => (Lane::Costly, Some(*key)),
    };
    let planner = entry.planner.clone();
    let record_view = swarm_id.is_some();
    // A store that cannot answer (within its short timeout) is no reason to refuse the plan:
    // the swarm is planned as a new one.
    let memory = match &swarm_id {
        Some(id) => st.swarms.memory(id).await.ok().flatten(),
        None => None,
    };
    let (planned, uavs, view, world, queued, prepared) = run_job(st, lane, move || {
        let queued = arrived.elapsed();
        let mut prepared = std::time::Duration::ZERO;
        let world = match resolved {
            Resolved::Ready(w) => w,
            Resolved::New(v, _) => {
                let n = uavs.len();
                let w = Arc::new(prepare_inline_within(v, n, budget, |s| planner.work(s, n))?);
                prepared = arrived.elapsed() - queued;
                w
            }
        };
        let p = plan_swarm_tracked(
            &world,
            planner.as_ref(),
            &uavs,
            sink.as_deref(),
            memory.as_ref(),
        )?;
        let view = record_view.then(|| swarm_view(&world, &p.state, &p.memory));
        Ok::<_, RequestError>((p, uavs, view, world, queued, prepared))
    })
    .await?
    .map_err(ApiError::from)?;
    if let Some(key) = inline_key {
        st.prepared.insert(key, world);
    }
    let mut resp = planned.response;
    resp.timing = Some(PlanTiming {
        queued_ms: queued.as_secs_f64() * 1e3,
        prepare_ms: prepared.as_secs_f64() * 1e3,
        plan_ms: resp.elapsed_ms,
    });
    if !record_view {
        resp.memory_note = Some(NO_MEMORY_NOTE.to_string());
        // A track of one report says nothing.
        resp.track = None;
    }
    telemetry::record_plan(&planner_name, planned.planning_s, resp.fallback.is_some());
    telemetry::record_reports(&resp);
    if let (Some(id), Some(view)) = (swarm_id, view) {
        let c = &resp.metrics.coverage;
        let record = SwarmRecord {
            time_ms: now_ms(),
            planner: resp.planner.clone(),
            coverage_interest: c.coverage_interest,
            connected_fraction: c.connected_fraction,
            energy_j: c.energy_j,
            reward: resp.metrics.reward,
        };
        st.swarms
            .record(RecordedCall {
                swarm_id: id,
                scenario: resp.metrics.scenario.clone(),
                record,
                positions: uavs,
                commands: resp.commands.clone(),
                view,
                memory: planned.memory,
            })
            .await;
    }
    Ok(resp)
}

/// The map data of a validated swarm: radii, area, sink, and the connectivity of its positions.
fn swarm_view(world: &World, state: &SwarmState, memory: &crate::api::SwarmMemory) -> SwarmView {
    let sc = &world.scenario;
    let reach = connectivity::reach(&state.positions, sc.r_c, state.sink);
    let mut links = connectivity::links(&state.positions, sc.r_c);
    let links_truncated = links.len() > MAX_LINKS;
    links.truncate(MAX_LINKS);
    SwarmView {
        r_s: sc.r_s,
        r_c: sc.r_c,
        width: sc.area.width,
        height: sc.area.height,
        sink: state.sink,
        connected: reach.iter().map(|r| r.connected).collect(),
        links: links
            .into_iter()
            .map(|(a, b)| (a as u32, b as u32))
            .collect(),
        links_truncated,
        no_fly_zones: sc.no_fly_zones.iter().take(MAX_ZONES).copied().collect(),
        tracks: TrackView::of_memory(memory),
    }
}

/// `POST /v2/evaluate`: the swarm after one period, scored with the `metrics` object of
/// `POST /v1/plan`.
pub async fn evaluate_v2(state: Shared, body: ApiJson<ServiceEvaluateRequest>) -> Response {
    evaluate_as(state, body, false, |e| e).await
}

/// `POST /v1/evaluate`, deprecated ([`super::deprecation`]): the same evaluation as
/// `/v2/evaluate`, answered in the v1 shape.
pub async fn evaluate_v1(state: Shared, body: ApiJson<ServiceEvaluateRequest>) -> Response {
    evaluate_as(state, body, true, EvaluateResponse::from).await
}

/// One evaluation, answered in the shape `shape` gives it.
async fn evaluate_as<T: Serialize>(
    State(st): Shared,
    ApiJson(req): ApiJson<ServiceEvaluateRequest>,
    default_scenario: bool,
    shape: fn(Evaluation) -> T,
) -> Response {
    let facts = RequestFacts {
        planner: None,
        n: Some(req.uavs.len()),
    };
    let answer = evaluate_request(&st, req, default_scenario)
        .await
        .map(|e| Json(shape(e)));
    facts.attach(answer.into_response())
}

async fn evaluate_request(
    st: &Arc<AppState>,
    req: ServiceEvaluateRequest,
    default_scenario: bool,
) -> Result<Evaluation, ApiError> {
    let cat = catalog(st)?;
    let (spec, body) = req.into_parts();
    let spec = match spec {
        Some(spec) => spec,
        None if default_scenario => ScenarioSpec::Name(cat.default_scenario.clone()),
        None => {
            return Err(RequestError::at(
                "invalid_body",
                "scenario",
                format!(
                    "missing field `scenario`: name one of {} (GET /v1/scenarios), or send your own scenario inline as an object",
                    cat.scenario_names().join(", ")
                ),
            )
            .into())
        }
    };
    let inline = matches!(spec, ScenarioSpec::Inline(_));
    let n = body.uavs.len();
    let budget = st.config.max_request_work;
    let resp = match resolve_scenario(st, &cat, spec)? {
        Resolved::Ready(world) => {
            let est = budget_ready(&world, inline, n, Some(0.0), budget)?;
            run_job(st, Lane::of(est.is_cheap()), move || {
                evaluation(&world, &body)
            })
            .await??
        }
        Resolved::New(v, key) => {
            let (resp, world) = run_job(st, Lane::Costly, move || {
                let world = Arc::new(prepare_inline_within(v, n, budget, |_| Some(0.0))?);
                Ok::<_, RequestError>((evaluation(&world, &body)?, world))
            })
            .await??;
            st.prepared.insert(key, world);
            resp
        }
    };
    if !resp.is_finite() {
        return Err(non_finite_error().into());
    }
    Ok(resp)
}

/// `GET /v1/scenarios`.
pub async fn scenarios(State(st): Shared) -> Result<Json<ScenarioList>, ApiError> {
    let cat = catalog(&st)?;
    Ok(Json(ScenarioList {
        default: cat.default_scenario.clone(),
        scenarios: cat
            .scenarios
            .values()
            .map(|w| ScenarioSummary {
                name: w.scenario.name.clone(),
                n: w.scenario.n(),
                description: w.scenario.description.clone(),
            })
            .collect(),
    }))
}

/// `GET /v1/scenarios/{name}`: the resolved scenario file.
pub async fn scenario(
    State(st): Shared,
    Path(name): Path<String>,
) -> Result<Json<ScenarioFile>, ApiError> {
    let w = path_scenario(&st, &name)?;
    Ok(Json(w.scenario.to_file()))
}

/// `GET /v1/scenarios/{name}/start`: the scenario's start as a plan request's `uavs`.
pub async fn scenario_start(
    State(st): Shared,
    Path(name): Path<String>,
) -> Result<Json<ScenarioStart>, ApiError> {
    let w = path_scenario(&st, &name)?;
    let s = &w.scenario;
    Ok(Json(ScenarioStart {
        scenario: s.name.clone(),
        uavs: UavState::numbered(&s.start),
        sink: format!("u{}", s.sink),
    }))
}

/// `GET /v1/planners`.
pub async fn planners(State(st): Shared) -> Result<Json<PlannerList>, ApiError> {
    let cat = catalog(&st)?;
    Ok(Json(PlannerList {
        planners: cat
            .planners
            .iter()
            .map(|(name, e)| PlannerInfo {
                name: name.to_string(),
                description: e.description.clone(),
                n: e.n,
            })
            .collect(),
    }))
}

/// The dashboard routes' answer when the swarm store cannot be read: 503, never stale or
/// empty data.
pub(super) fn store_unavailable(e: StoreError) -> ApiError {
    ApiError::new(
        StatusCode::SERVICE_UNAVAILABLE,
        "swarm_store_unavailable",
        format!(
            "{e}; swarm histories cannot be read until it answers again (planning still answers)"
        ),
    )
}

/// `GET /v1/swarms`.
pub async fn swarms(State(st): Shared) -> Result<Json<SwarmList>, ApiError> {
    st.swarms.list().await.map(Json).map_err(store_unavailable)
}

/// `GET /v1/swarms/{id}/metrics`.
pub async fn swarm_metrics(
    State(st): Shared,
    Path(id): Path<String>,
) -> Result<Json<SwarmMetrics>, ApiError> {
    let e = st
        .swarms
        .swarm(&id, true)
        .await
        .map_err(store_unavailable)?
        .ok_or_else(|| unknown_swarm(&id))?;
    Ok(Json(SwarmMetrics {
        swarm_id: id,
        scenario: e.scenario,
        calls: e.calls,
        history: e.history,
        last_positions: e.last_positions,
        last_commands: e.last_commands,
    }))
}

/// Area extent in `GET /v1/swarms/{id}/state`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AreaView {
    /// Extent east (m).
    pub width: f64,
    /// Extent north (m).
    pub height: f64,
}

/// `GET /v1/swarms/{id}/state` body: what a live map of the swarm draws.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SwarmStateView {
    /// The client's swarm id.
    pub swarm_id: String,
    /// Scenario of the last call.
    pub scenario: String,
    /// Calls recorded.
    pub calls: u64,
    /// The last call's record.
    pub last: SwarmRecord,
    /// The area.
    pub area: AreaView,
    /// Sensing radius r_s (m).
    pub r_s: f64,
    /// Radio range r_c (m).
    pub r_c: f64,
    /// Index of the sink in `positions`.
    pub sink: usize,
    /// The positions reported in the last call.
    pub positions: Vec<UavState>,
    /// The commands returned by the last call.
    pub commands: Vec<UavCommand>,
    /// Per UAV of `positions`: whether it reaches the sink over radio links.
    pub connected: Vec<bool>,
    /// Radio links between `positions` (pairs of indices i < j, d_ij <= r_c).
    pub links: Vec<[u32; 2]>,
    /// Whether links were dropped to bound memory.
    pub links_truncated: bool,
    /// The scenario's no-fly zones.
    pub no_fly_zones: Vec<NoFlyZone>,
    /// Where the swarm's position tracks put each UAV after the last call (the positions the
    /// next plan starts from, missing UAVs included) and each estimate's standard deviation per
    /// axis; empty when the swarm keeps no tracks (`position_filter` raw or smoothing).
    pub tracks: Vec<TrackView>,
}

pub(super) fn unknown_swarm(id: &str) -> ApiError {
    ApiError::new(
        StatusCode::NOT_FOUND,
        "unknown_swarm",
        format!(
            "no plan call has been recorded for swarm_id {} (or it was evicted)",
            quote(id)
        ),
    )
}

/// `GET /v1/swarms/{id}/state`.
pub async fn swarm_state(
    State(st): Shared,
    Path(id): Path<String>,
) -> Result<Json<SwarmStateView>, ApiError> {
    let mut e = st
        .swarms
        .swarm(&id, false)
        .await
        .map_err(store_unavailable)?
        .ok_or_else(|| unknown_swarm(&id))?;
    let last = e.history.pop().ok_or_else(|| unknown_swarm(&id))?;
    let v = e.view;
    let n = e.last_positions.len();
    let mut connected = v.connected;
    connected.resize(n, false);
    Ok(Json(SwarmStateView {
        swarm_id: id,
        scenario: e.scenario,
        calls: e.calls,
        last,
        area: AreaView {
            width: v.width,
            height: v.height,
        },
        r_s: v.r_s,
        r_c: v.r_c,
        sink: v.sink.min(n.saturating_sub(1)),
        positions: e.last_positions,
        commands: e.last_commands,
        connected,
        links: v.links.iter().map(|&(a, b)| [a, b]).collect(),
        links_truncated: v.links_truncated,
        no_fly_zones: v.no_fly_zones,
        tracks: v.tracks,
    }))
}

/// Default and largest side of the coarse field grid.
pub const FIELD_CELLS_DEFAULT: usize = 50;
/// Largest `cells` of `GET /v1/scenarios/{name}/field`.
pub const FIELD_CELLS_MAX: usize = 200;

/// `GET /v1/scenarios/{name}/field` body: the interest field on a coarse grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FieldGrid {
    /// The scenario.
    pub scenario: String,
    /// The area.
    pub area: AreaView,
    /// Cells along x (east).
    pub nx: usize,
    /// Cells along y (north).
    pub ny: usize,
    /// Cell width (m).
    pub cell_w: f64,
    /// Cell height (m).
    pub cell_h: f64,
    /// Largest value in `values` (0 when the field is zero).
    pub max: f64,
    /// delta at each cell centre, row-major with y outer (row 0 is the southern edge).
    pub values: Vec<f64>,
    /// The scenario's no-fly zones.
    pub no_fly_zones: Vec<NoFlyZone>,
    /// The hub (where the sink holds).
    pub hub: crate::model::scenario::Point,
}

/// `GET /v1/scenarios/{name}/field?cells=N`.
pub async fn scenario_field(
    State(st): Shared,
    Path(name): Path<String>,
    RawQuery(query): RawQuery,
) -> Result<Json<FieldGrid>, ApiError> {
    // Parsed by hand so a repeated `cells` is the same 422 as any other bad value (axum's
    // `Query` would answer a 400 of its own). Other parameters are ignored.
    let values: Vec<&str> = query
        .as_deref()
        .unwrap_or("")
        .split('&')
        .filter_map(|kv| kv.split_once('=').or(Some((kv, ""))))
        .filter(|(k, _)| *k == "cells")
        .map(|(_, v)| v)
        .collect();
    if values.len() > 1 {
        return Err(RequestError::at(
            "invalid_value",
            "cells",
            format!("cells is given {} times; give it once", values.len()),
        )
        .into());
    }
    let cells = match values.first().copied() {
        None => FIELD_CELLS_DEFAULT,
        Some(t) => match t.trim().parse::<usize>() {
            Ok(c) if (1..=FIELD_CELLS_MAX).contains(&c) => c,
            _ => {
                return Err(RequestError::at(
                    "invalid_value",
                    "cells",
                    format!(
                        "cells must be an integer in 1-{FIELD_CELLS_MAX} (default {FIELD_CELLS_DEFAULT}), got {t:?}"
                    ),
                )
                .into())
            }
        },
    };
    let w = path_scenario(&st, &name)?;
    let work = cost::field_work(&w.scenario, cells * cells);
    if work > st.config.max_request_work {
        return Err(RequestError::at(
            "invalid_value",
            "cells",
            format!(
                "{cells} x {cells} cells of a field of {} basis functions is {work:.3e} work units, above the service's budget of {:.3e}; ask for fewer cells",
                w.scenario.field.bases().len(),
                st.config.max_request_work
            ),
        )
        .into());
    }
    let lane = Lane::of(work <= cost::CHEAP_WORK);
    let grid = run_job(&st, lane, move || field_grid(&w, cells)).await?;
    if !(grid.max.is_finite() && grid.values.iter().all(|v| v.is_finite())) {
        return Err(non_finite_error().into());
    }
    Ok(Json(grid))
}

/// The field of `world` on a grid of at most `cells` cells along the longer side.
pub fn field_grid(world: &World, cells: usize) -> FieldGrid {
    let sc = &world.scenario;
    let (w, h) = (sc.area.width, sc.area.height);
    let cells = cells.max(1) as f64;
    let (nx, ny) = if w >= h {
        (cells, (cells * h / w).round().clamp(1.0, cells))
    } else {
        ((cells * w / h).round().clamp(1.0, cells), cells)
    };
    let (nx, ny) = (nx as usize, ny as usize);
    let (cw, ch) = (w / nx as f64, h / ny as f64);
    let mut values = Vec::with_capacity(nx * ny);
    for iy in 0..ny {
        for ix in 0..nx {
            let p = crate::model::field::Vec2::new((ix as f64 + 0.5) * cw, (iy as f64 + 0.5) * ch);
            values.push(sc.field.value(p));
        }
    }
    let max = values.iter().cloned().fold(0.0_f64, f64::max);
    FieldGrid {
        scenario: sc.name.clone(),
        area: AreaView {
            width: w,
            height: h,
        },
        nx,
        ny,
        cell_w: cw,
        cell_h: ch,
        max,
        values,
        no_fly_zones: sc.no_fly_zones.clone(),
        hub: crate::model::scenario::Point {
            x: sc.hub.x,
            y: sc.hub.y,
        },
    }
}

/// The dashboard page (`GET /`), its script and style, embedded at build time.
pub const DASHBOARD_HTML: &str = include_str!("../../web/index.html");
/// The dashboard's script.
pub const DASHBOARD_JS: &str = include_str!("../../web/dashboard.js");
/// The dashboard's style.
pub const DASHBOARD_CSS: &str = include_str!("../../web/dashboard.css");

/// `GET /`: the live dashboard (HTML with its script and style inlined; no external requests).
pub async fn dashboard() -> Response {
    let page = DASHBOARD_HTML
        .replace("/*DASHBOARD_CSS*/", DASHBOARD_CSS)
        .replace("/*DASHBOARD_JS*/", DASHBOARD_JS);
    (
        [
            (header::CONTENT_TYPE, "text/html; charset=utf-8"),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        page,
    )
        .into_response()
}

/// `GET /metrics`: Prometheus text format.
pub async fn metrics(State(st): Shared) -> Response {
    let gauges = st.swarms.gauges(st.config.gauge_swarms).await;
    let text = telemetry::render(&gauges);
    (
        [(
            header::CONTENT_TYPE,
            "text/plain; version=0.0.4; charset=utf-8",
        )],
        text,
    )
        .into_response()
}

/// `GET /healthz`: the process is alive.
pub async fn healthz() -> Json<Health> {
    Json(Health {
        status: "ok".into(),
        swarm_store: None,
    })
}

/// `GET /readyz`: scenarios and policies are loaded; the body says how the swarm store is.
pub async fn readyz(State(st): Shared) -> Result<Json<Health>, ApiError> {
    catalog(&st)?;
    Ok(Json(Health {
        status: "ready".into(),
        swarm_store: Some(st.swarms.health().await),
    }))
}

/// The OpenAPI document this service implements.
pub const OPENAPI_YAML: &str = include_str!("../../api/openapi.yaml");

/// `GET /openapi.yaml`.
pub async fn openapi() -> Response {
    ([(header::CONTENT_TYPE, "application/yaml")], OPENAPI_YAML).into_response()
}

/// The OpenAPI document as JSON, converted once from the YAML (the one source). Through YAML's
/// own value, which keeps the order of every mapping, so `/docs` lists paths, responses and
/// properties in the order the YAML gives them (a `serde_json::Value` would sort them).
pub fn openapi_json_text() -> &'static str {
    static JSON: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    JSON.get_or_init(|| {
        let doc: serde_norway::Value =
            serde_norway::from_str(OPENAPI_YAML).expect("api/openapi.yaml is valid YAML");
        serde_json::to_string(&doc).expect("api/openapi.yaml's keys are strings")
    })
}

/// `GET /openapi.json`.
pub async fn openapi_json() -> Response {
    (
        [(header::CONTENT_TYPE, "application/json")],
        openapi_json_text(),
    )
        .into_response()
}

/// The API documentation page: Redoc over `/openapi.json`.
pub const DOCS_HTML: &str = include_str!("../../web/docs.html");
/// Redoc's standalone bundle (web/vendor/redoc, MIT), served so `/docs` works offline.
pub const REDOC_JS: &str = include_str!("../../web/vendor/redoc/redoc.standalone.js");

/// `GET /docs`.
pub async fn docs() -> Response {
    (
        [(header::CONTENT_TYPE, "text/html; charset=utf-8")],
        DOCS_HTML,
    )
        .into_response()
}

/// `GET /docs/redoc.standalone.js`.
pub async fn redoc_js() -> Response {
    (
        [
            (header::CONTENT_TYPE, "text/javascript; charset=utf-8"),
            (header::CACHE_CONTROL, "public, max-age=86400"),
        ],
        REDOC_JS,
    )
        .into_response()
}

/// Fallback: JSON 404.
pub async fn not_found(method: axum::http::Method, uri: axum::http::Uri) -> ApiError {
    ApiError::new(
        StatusCode::NOT_FOUND,
        "not_found",
        format!("no such resource: {method} {}", uri.path()),
    )
}
