//! `skycover mavlink`: the sink's planner flying real autopilots (PX4, ArduPilot) over MAVLink.
//!
//! One thread per endpoint reads messages (the `mavlink` crate's framing and common dialect)
//! into the fleet ([`crate::api::fleet`]): heartbeats (the autopilot's mode), positions
//! (`GLOBAL_POSITION_INT`, converted to the scenario's frame exactly through its geodetic
//! origin), sensor readings (`NAMED_VALUE_FLOAT` under a configured name) and, from a
//! simulator, true positions (`HIL_STATE_QUATERNION`, scored, never planned with). The main
//! thread closes a period every `period_s`, plans it as `POST /v1/plan` would for a swarm with
//! a `swarm_id` (`api::plan_swarm_tracked` with the swarm's memory: position tracks, missing
//! vehicles, the zone guard, the field belief of a blind scenario) and streams each
//! commandable vehicle's velocity set-point (`SET_POSITION_TARGET_LOCAL_NED`) at
//! `setpoint_hz` until the next plan. A set-point is never older than its period: when no plan
//! replaces it in time the vehicle is sent zero velocity (hold). A GCS heartbeat goes out every
//! second on every endpoint.

use crate::api::fleet::{Fleet, FleetConfig, FleetEvent, FleetPeriod, FleetSink, Heartbeat};
use crate::api::{
    evaluation, plan_swarm_tracked, EvaluateRequest, PlanRequest, PlanResponse, ScenarioSpec,
    SwarmMemory,
};
use crate::model::field::Vec2;
use crate::model::geodesy::{Geodetic, LatLonAlt};
use crate::model::World;
use crate::planner::Planner;
use anyhow::{bail, Context, Result};
use mavlink::dialects::common::{self as mav, MavMessage};
use mavlink::{MavConnection, MavHeader};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::io::Write;
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// What the bridge does when it stops (after `--periods`, or on SIGINT / SIGTERM).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Finish {
    /// Send zero velocity for a moment, then stop streaming: the autopilot's own offboard-loss
    /// failsafe takes over.
    Hold,
    /// `MAV_CMD_NAV_LAND` at each commanded vehicle's position.
    Land,
    /// `MAV_CMD_NAV_RETURN_TO_LAUNCH`.
    Rtl,
}

/// Everything a bridge run needs, checked by the CLI.
pub struct BridgeConfig {
    /// MAVLink endpoints (`udpin:HOST:PORT`, `udpout:HOST:PORT`, `tcpout:...`, `serial:DEV:BAUD`).
    pub endpoints: Vec<String>,
    /// The scenario prepared for planning.
    pub world: World,
    /// The geodetic origin of the scenario's frame.
    pub origin: Geodetic,
    /// Where the plans come from.
    pub planning: Planning,
    /// The planner's name (sent to a service, and in the log).
    pub planner_name: String,
    /// How long a control period lasts on the wall clock (s).
    pub period_s: f64,
    /// How often each set-point is sent (Hz); PX4 leaves offboard below 2 Hz.
    pub setpoint_hz: f64,
    /// Stop after this many periods (none: until SIGINT / SIGTERM).
    pub periods: Option<u64>,
    /// Plan and log, but send no set-point or command (heartbeats still go out).
    pub dry_run: bool,
    /// The fleet's names and sink.
    pub fleet: FleetConfig,
    /// System id to UAV id.
    pub names: BTreeMap<u8, String>,
    /// The `NAMED_VALUE_FLOAT` name of the interest sensor's readings.
    pub sensor_name: String,
    /// The JSON-lines period log.
    pub log: Option<Box<dyn Write + Send>>,
    /// What to do when stopping.
    pub finish: Finish,
    /// The bridge's own MAVLink system and component id.
    pub system_id: u8,
    /// The bridge's component id.
    pub component_id: u8,
    /// Wait this long for vehicles before the first period (s).
    pub wait_s: f64,
}

/// Where the bridge's plans come from.
pub enum Planning {
    /// This process, by the service's own planning step (the swarm's memory kept here).
    Local(Arc<dyn Planner>),
    /// A running skycover service's `POST /v1/plan` under a `swarm_id`: the service keeps the
    /// swarm's memory, and its metrics and dashboard show the fleet like any HTTP swarm.
    Service {
        /// The service's base URL (`http://HOST:PORT`).
        url: String,
        /// The swarm's id there.
        swarm_id: String,
        /// A bearer token, for a service started with `--tokens`.
        token: Option<String>,
        /// The scenario as the request names it: a name the service knows, or inline.
        scenario: ScenarioSpec,
    },
}

/// A plan that could not be had: the service's error, or why the service could not be asked.
struct PlanError {
    code: String,
    field: Option<String>,
    message: String,
}

/// The largest plan answer read from a service (bytes): N = 1000 answers are about 1 MB.
const MAX_ANSWER_BYTES: usize = 32 << 20;

/// What a run did, printed at its end.
#[derive(Debug, Clone, Default, Serialize)]
pub struct BridgeSummary {
    /// Periods planned.
    pub periods: u64,
    /// Periods with no vehicle to plan for.
    pub idle_periods: u64,
    /// Vehicles heard from.
    pub vehicles: usize,
    /// Mean coverage_interest of the planned positions.
    pub planned_coverage_interest: f64,
    /// Mean coverage_interest of the simulator's true positions (periods that had them).
    pub truth_coverage_interest: Option<f64>,
    /// Lowest connected_fraction of the true positions over the periods that had them.
    pub truth_min_connected_fraction: Option<f64>,
    /// Lowest connected_fraction of the planned positions.
    pub planned_min_connected_fraction: f64,
    /// Set-point messages sent.
    pub setpoints_sent: u64,
    /// Hold set-points sent because a plan did not come in time.
    pub holds_sent: u64,
    /// Set-points sent to a vehicle whose last heartbeat was not offboard / guided (always 0:
    /// counted where it would happen, as a check).
    pub setpoints_to_uncommandable: u64,
    /// Periods whose plan failed (logged with the reason).
    pub failed_periods: u64,
    /// Periods whose planning took longer than the period.
    pub late_periods: u64,
}

/// One line of the period log.
#[derive(Serialize)]
struct PeriodLog<'a> {
    period: u64,
    t_s: f64,
    unix_s: f64,
    planner: &'a str,
    uavs: usize,
    commanded: usize,
    not_commanded: Vec<&'a str>,
    missing: Vec<String>,
    events: &'a [FleetEvent],
    positions: Vec<[f64; 2]>,
    ids: Vec<&'a str>,
    planned: Option<Scores>,
    truth: Option<Scores>,
    truth_positions: Option<Vec<[f64; 2]>>,
    truth_ids: Option<Vec<&'a str>>,
    elapsed_ms: f64,
    fallback: Option<String>,
    warnings: usize,
    error: Option<String>,
}

#[derive(Serialize, Clone, Copy)]
struct Scores {
    coverage_interest: f64,
    connected_fraction: f64,
    energy_j: f64,
}

/// Shared between the readers and the main loop.
struct Shared {
    fleet: Fleet,
    /// Which endpoint each system was heard on last, and its autopilot's component id.
    routes: HashMap<u8, (usize, u8)>,
}

type Link = Arc<dyn MavConnection<MavMessage> + Send + Sync>;

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

/// Stop at the next tick on SIGINT or SIGTERM (setting an atomic is async-signal-safe).
fn install_stop_handler() {
    let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
    // SAFETY: the handler only stores to an atomic.
    unsafe {
        libc::signal(libc::SIGINT, handler);
        libc::signal(libc::SIGTERM, handler);
    }
}

struct Sender {
    links: Vec<Link>,
    system_id: u8,
    component_id: u8,
    sequence: AtomicU8,
    start: Instant,
}

impl Sender {
    fn header(&self) -> MavHeader {
        MavHeader {
            system_id: self.system_id.into(),
            component_id: self.component_id,
            sequence: self.sequence.fetch_add(1, Ordering::Relaxed),
        }
    }

    fn send(&self, link: usize, msg: &MavMessage) {
        // A send error (no peer yet on a udpin endpoint, a full buffer) loses one message of a
        // stream that repeats it; it is not worth stopping for.
        let _ = self.links[link].send(&self.header(), msg);
    }

    fn heartbeat(&self) {
        let msg = MavMessage::HEARTBEAT(mav::HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: mav::MavType::MAV_TYPE_GCS,
            autopilot: mav::MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: mav::MavModeFlag::empty(),
            system_status: mav::MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        });
        for i in 0..self.links.len() {
            self.send(i, &msg);
        }
    }

    fn setpoint(&self, route: (usize, u8), system_id: u8, north: f64, east: f64) {
        use mav::PositionTargetTypemask as M;
        // Velocity only, held level: position, acceleration and yaw ignored.
        let mask = M::POSITION_TARGET_TYPEMASK_X_IGNORE
            | M::POSITION_TARGET_TYPEMASK_Y_IGNORE
            | M::POSITION_TARGET_TYPEMASK_Z_IGNORE
            | M::POSITION_TARGET_TYPEMASK_AX_IGNORE
            | M::POSITION_TARGET_TYPEMASK_AY_IGNORE
            | M::POSITION_TARGET_TYPEMASK_AZ_IGNORE
            | M::POSITION_TARGET_TYPEMASK_YAW_IGNORE
            | M::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE;
        let msg =
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(mav::SET_POSITION_TARGET_LOCAL_NED_DATA {
                time_boot_ms: self.start.elapsed().as_millis() as u32,
                x: 0.0,
                y: 0.0,
                z: 0.0,
                vx: north as f32,
                vy: east as f32,
                vz: 0.0,
                afx: 0.0,
                afy: 0.0,
                afz: 0.0,
                yaw: 0.0,
                yaw_rate: 0.0,
                type_mask: mask,
                target_system: system_id,
                target_component: route.1,
                coordinate_frame: mav::MavFrame::MAV_FRAME_LOCAL_NED,
            });
        self.send(route.0, &msg);
    }

    fn command(&self, route: (usize, u8), system_id: u8, command: mav::MavCmd) {
        let msg = MavMessage::COMMAND_LONG(mav::COMMAND_LONG_DATA {
            // NaN latitude and longitude: land where the vehicle is.
            param1: 0.0,
            param2: 0.0,
            param3: 0.0,
            param4: f32::NAN,
            param5: f32::NAN,
            param6: f32::NAN,
            param7: f32::NAN,
            command,
            target_system: system_id,
            target_component: route.1,
            confirmation: 0,
        });
        self.send(route.0, &msg);
    }
}

/// Read one endpoint's messages into the fleet until the process ends.
fn read_endpoint(
    index: usize,
    link: Link,
    shared: Arc<Mutex<Shared>>,
    origin: Geodetic,
    sensor: String,
    own_system: u8,
    start: Instant,
) {
    let mut failures = 0u32;
    loop {
        let (header, msg) = match link.recv() {
            Ok(m) => {
                failures = 0;
                m
            }
            Err(e) => {
                // A corrupt or unknown frame is skipped; a dead socket is retried slowly (a TCP
                // peer may come back), saying so once.
                failures += 1;
                if failures == 50 {
                    eprintln!("mavlink endpoint {index}: receiving fails repeatedly: {e}");
                }
                if failures > 10 {
                    std::thread::sleep(Duration::from_millis(100));
                }
                continue;
            }
        };
        let Ok(sysid) = u8::try_from(header.system_id) else {
            continue;
        };
        if sysid == own_system {
            continue;
        }
        let now = start.elapsed().as_secs_f64();
        let local = |lat: i32, lon: i32, relative_alt_mm: f64| {
            let at = LatLonAlt {
                lat: lat as f64 * 1e-7,
                lon: lon as f64 * 1e-7,
                alt: origin.alt + relative_alt_mm * 1e-3,
            };
            origin.to_local(at).0
        };
        let mut s = shared
            .lock()
            .expect("no reader panics while holding the lock");
        match msg {
            MavMessage::HEARTBEAT(hb) => {
                // Only the autopilot's heartbeat says the vehicle's mode; ground stations and
                // onboard computers of the same network are not vehicles.
                if header.component_id != 1
                    || matches!(
                        hb.mavtype,
                        mav::MavType::MAV_TYPE_GCS | mav::MavType::MAV_TYPE_ONBOARD_CONTROLLER
                    )
                {
                    continue;
                }
                s.routes.insert(sysid, (index, header.component_id));
                let beat = Heartbeat {
                    autopilot: hb.autopilot as u8,
                    mav_type: hb.mavtype as u8,
                    base_mode: hb.base_mode.bits(),
                    custom_mode: hb.custom_mode,
                };
                s.fleet.heartbeat(sysid, beat, now);
            }
            MavMessage::GLOBAL_POSITION_INT(p) => {
                s.routes
                    .entry(sysid)
                    .or_insert((index, header.component_id));
                let q = local(p.lat, p.lon, p.relative_alt as f64);
                s.fleet.position(sysid, q, now);
            }
            MavMessage::HIL_STATE_QUATERNION(t) => {
                let q = local(t.lat, t.lon, 0.0);
                s.fleet.truth(sysid, q, now);
            }
            MavMessage::NAMED_VALUE_FLOAT(v) => {
                if v.name.to_str().is_ok_and(|n| n == sensor) {
                    s.fleet.reading(sysid, v.value as f64, now);
                }
            }
            _ => {}
        }
    }
}

fn scores(c: &crate::model::metrics::CoverageMetrics) -> Scores {
    Scores {
        coverage_interest: c.coverage_interest,
        connected_fraction: c.connected_fraction,
        energy_j: c.energy_j,
    }
}

fn unix_now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

/// The index of the UAV a request error names (`uavs[3].x`), if it names one.
fn named_uav(field: Option<&str>) -> Option<usize> {
    let rest = field?.strip_prefix("uavs[")?;
    rest[..rest.find(']')?].parse().ok()
}

/// The plan of one period and what it scored.
struct PeriodPlan {
    setpoints: Vec<crate::api::fleet::Setpoint>,
    log_planned: Option<Scores>,
    log_truth: Option<Scores>,
    missing: Vec<String>,
    elapsed_ms: f64,
    fallback: Option<String>,
    warnings: usize,
    error: Option<String>,
    used: FleetPeriod,
}

/// One plan of `uavs`: in this process (updating the swarm's memory) or from the service.
fn plan_once(
    config: &BridgeConfig,
    view: &FleetPeriod,
    memory: &mut Option<SwarmMemory>,
) -> Result<PlanResponse, PlanError> {
    match &config.planning {
        Planning::Local(planner) => {
            let planned = plan_swarm_tracked(
                &config.world,
                planner.as_ref(),
                &view.uavs,
                view.sink.as_deref(),
                memory.as_ref(),
            )
            .map_err(|e| PlanError {
                code: e.code.to_string(),
                field: e.field,
                message: e.message,
            })?;
            *memory = Some(planned.memory);
            Ok(planned.response)
        }
        Planning::Service {
            url,
            swarm_id,
            token,
            scenario,
        } => {
            let request = PlanRequest {
                swarm_id: Some(swarm_id.clone()),
                scenario: scenario.clone(),
                planner: config.planner_name.clone(),
                uavs: view.uavs.clone(),
                sink: view.sink.clone(),
            };
            let body = serde_json::to_vec(&request).expect("a plan request serialises");
            // A plan that comes later than its period is of no use: wait at most one period
            // (and at least half a second, for connecting).
            let timeout = Duration::from_secs_f64(config.period_s.max(0.5));
            let endpoint = format!("{}/v1/plan", url.trim_end_matches('/'));
            let unreachable = |message: String| PlanError {
                code: "service_unreachable".into(),
                field: None,
                message,
            };
            let (status, answer) = crate::io::http::post_json(
                &endpoint,
                &body,
                token.as_deref(),
                timeout,
                MAX_ANSWER_BYTES,
            )
            .map_err(|e| unreachable(format!("{e:#}")))?;
            if (200..300).contains(&status) {
                return serde_json::from_slice(&answer).map_err(|e| {
                    unreachable(format!(
                        "{endpoint} answered {status} with a body that is not a plan: {e}"
                    ))
                });
            }
            #[derive(serde::Deserialize)]
            struct ErrorBody {
                error: ErrorDetail,
            }
            #[derive(serde::Deserialize)]
            struct ErrorDetail {
                code: String,
                message: String,
                field: Option<String>,
            }
            match serde_json::from_slice::<ErrorBody>(&answer) {
                Ok(b) => Err(PlanError {
                    code: b.error.code,
                    field: b.error.field,
                    message: format!("{endpoint} answered {status}: {}", b.error.message),
                }),
                Err(_) => Err(unreachable(format!(
                    "{endpoint} answered {status}: {}",
                    String::from_utf8_lossy(&answer[..answer.len().min(300)])
                ))),
            }
        }
    }
}

/// Plan one period. A report the planner refuses (a position far outside the area) drops that
/// one vehicle from the period rather than the whole plan.
fn plan_period(
    config: &BridgeConfig,
    mut view: FleetPeriod,
    memory: &mut Option<SwarmMemory>,
) -> PeriodPlan {
    let mut dropped = Vec::new();
    let outcome = loop {
        match plan_once(config, &view, memory) {
            Err(e) if dropped.len() < 3 => match named_uav(e.field.as_deref()) {
                Some(i) if i < view.uavs.len() && view.system_ids[i].is_some() => {
                    dropped.push(format!("{}: {}", view.uavs[i].id, e.message));
                    view.uavs.remove(i);
                    view.system_ids.remove(i);
                    view.commandable.remove(i);
                    if let Some(t) = view.truth.as_mut() {
                        t.remove(i);
                    }
                }
                _ => break Err(e),
            },
            other => break other,
        }
    };
    let dropped_note = (!dropped.is_empty()).then(|| format!("left out: {}", dropped.join("; ")));
    match outcome {
        Ok(r) => {
            let truth = view.truth.as_ref().and_then(|t| {
                let req = EvaluateRequest {
                    uavs: t.clone(),
                    commands: None,
                    sink: view.sink.clone(),
                };
                evaluation(&config.world, &req).ok()
            });
            let setpoints = view.setpoints(&r.commands);
            PeriodPlan {
                setpoints,
                log_planned: Some(scores(&r.metrics.coverage)),
                log_truth: truth.map(|t| scores(&t.metrics.coverage)),
                missing: r.missing.iter().map(|m| m.id.clone()).collect(),
                elapsed_ms: r.elapsed_ms,
                fallback: r.fallback,
                warnings: r.warnings.len(),
                error: dropped_note,
                used: view,
            }
        }
        Err(e) => PeriodPlan {
            setpoints: Vec::new(),
            log_planned: None,
            log_truth: None,
            missing: Vec::new(),
            elapsed_ms: 0.0,
            fallback: None,
            warnings: 0,
            error: Some(match &e.field {
                Some(f) => format!("{f}: {} ({})", e.message, e.code),
                None => format!("{} ({})", e.message, e.code),
            }),
            used: view,
        },
    }
}

/// Run the bridge until `periods` are flown or a signal stops it.
pub fn run(mut config: BridgeConfig) -> Result<BridgeSummary> {
    if config.endpoints.is_empty() {
        bail!("give at least one --connect endpoint (for example udpin:0.0.0.0:14550)");
    }
    if !(config.setpoint_hz.is_finite() && config.setpoint_hz >= 2.0 && config.setpoint_hz <= 100.0)
    {
        bail!(
            "--setpoint-hz must be in [2, 100] (PX4 leaves offboard mode below 2 Hz), got {}",
            config.setpoint_hz
        );
    }
    let fleet =
        Fleet::new(config.fleet.clone(), config.names.clone()).map_err(|e| anyhow::anyhow!(e))?;
    let mut links: Vec<Link> = Vec::new();
    for url in &config.endpoints {
        let link = mavlink::connect::<MavMessage>(url)
            .with_context(|| format!("cannot open MAVLink endpoint {url:?}"))?;
        links.push(Arc::new(link));
    }
    install_stop_handler();
    let start = Instant::now();
    let shared = Arc::new(Mutex::new(Shared {
        fleet,
        routes: HashMap::new(),
    }));
    for (i, link) in links.iter().enumerate() {
        let (link, shared, origin, sensor) = (
            link.clone(),
            shared.clone(),
            config.origin,
            config.sensor_name.clone(),
        );
        let own = config.system_id;
        std::thread::Builder::new()
            .name(format!("mavlink-{i}"))
            .spawn(move || read_endpoint(i, link, shared, origin, sensor, own, start))
            .context("cannot start a reader thread")?;
    }
    let sender = Sender {
        links,
        system_id: config.system_id,
        component_id: config.component_id,
        sequence: AtomicU8::new(0),
        start,
    };
    let tick = Duration::from_secs_f64(1.0 / config.setpoint_hz);
    let period = Duration::from_secs_f64(config.period_s);
    let mut summary = BridgeSummary::default();
    let mut memory: Option<SwarmMemory> = None;
    // The set-points in force and when their period ends.
    let mut current: Vec<crate::api::fleet::Setpoint> = Vec::new();
    let mut current_until = start;
    let mut next_period = start + Duration::from_secs_f64(config.wait_s.max(0.0));
    let mut next_heartbeat = start;
    let mut planned_sum = 0.0;
    let mut truth_sum = 0.0;
    let mut truth_periods = 0u64;
    let mut planned_min = 1.0f64;
    let mut truth_min: Option<f64> = None;
    let mut seen = std::collections::BTreeSet::new();
    sender.heartbeat();
    loop {
        let now = Instant::now();
        if STOP.load(Ordering::SeqCst)
            || config
                .periods
                .is_some_and(|n| summary.periods + summary.idle_periods >= n)
        {
            break;
        }
        if now >= next_heartbeat {
            sender.heartbeat();
            next_heartbeat += Duration::from_secs(1);
        }
        if now >= next_period {
            next_period += period;
            let t_s = now.duration_since(start).as_secs_f64();
            let view = shared
                .lock()
                .expect("no reader panics while holding the lock")
                .fleet
                .period(t_s);
            for e in &view.events {
                if let FleetEvent::Discovered { system_id, .. } = e {
                    seen.insert(*system_id);
                }
                eprintln!(
                    "period {}: {}",
                    summary.periods + summary.idle_periods,
                    describe(e)
                );
            }
            if view.system_ids.iter().all(Option::is_none) {
                summary.idle_periods += 1;
                current.clear();
                continue;
            }
            // A vehicle whose link is lost may have lost its radio too: in process, the plan
            // stops counting on it as a relay at once instead of after the memory's ten calls.
            if let Some(m) = memory.as_mut() {
                for e in &view.events {
                    if let FleetEvent::Lost { uav_id, .. } = e {
                        m.forget(uav_id);
                    }
                }
            }
            let plan = plan_period(&config, view, &mut memory);
            let k = summary.periods;
            summary.periods += 1;
            if plan.elapsed_ms > config.period_s * 1e3 {
                summary.late_periods += 1;
            }
            match &plan.log_planned {
                Some(p) => {
                    planned_sum += p.coverage_interest;
                    planned_min = planned_min.min(p.connected_fraction);
                }
                None => summary.failed_periods += 1,
            }
            if let Some(t) = &plan.log_truth {
                truth_sum += t.coverage_interest;
                truth_periods += 1;
                truth_min =
                    Some(truth_min.map_or(t.connected_fraction, |m| m.min(t.connected_fraction)));
            }
            if let Some(e) = &plan.error {
                eprintln!("period {k}: {e}");
            }
            current = if config.dry_run {
                Vec::new()
            } else {
                plan.setpoints.clone()
            };
            current_until = now + period;
            if let Some(log) = config.log.as_mut() {
                let used = &plan.used;
                let line = PeriodLog {
                    period: k,
                    t_s,
                    unix_s: unix_now(),
                    planner: &config.planner_name,
                    uavs: used.uavs.len(),
                    commanded: plan.setpoints.len(),
                    not_commanded: used
                        .uavs
                        .iter()
                        .zip(&used.system_ids)
                        .zip(&used.commandable)
                        .filter(|((_, s), c)| s.is_some() && !**c)
                        .map(|((u, _), _)| u.id.as_str())
                        .collect(),
                    missing: plan.missing.clone(),
                    events: &used.events,
                    positions: used.uavs.iter().map(|u| [u.x, u.y]).collect(),
                    ids: used.uavs.iter().map(|u| u.id.as_str()).collect(),
                    planned: plan.log_planned,
                    truth: plan.log_truth,
                    truth_positions: used
                        .truth
                        .as_ref()
                        .map(|t| t.iter().map(|u| [u.x, u.y]).collect()),
                    truth_ids: used
                        .truth
                        .as_ref()
                        .map(|t| t.iter().map(|u| u.id.as_str()).collect()),
                    elapsed_ms: plan.elapsed_ms,
                    fallback: plan.fallback.clone(),
                    warnings: plan.warnings,
                    error: plan.error.clone(),
                };
                let text = serde_json::to_string(&line)?;
                writeln!(log, "{text}").context("cannot write the period log")?;
                log.flush().context("cannot write the period log")?;
            }
        }
        // The set-point stream: the plan in force, or hold once its period is over.
        if !config.dry_run {
            let s = shared
                .lock()
                .expect("no reader panics while holding the lock");
            let fresh = Instant::now() < current_until;
            for sp in &current {
                // The mode is checked at each send, not only when the plan was made: a
                // vehicle switched out of offboard mid-period gets nothing more.
                if !s.fleet.takes_setpoints(sp.system_id) {
                    continue;
                }
                let Some(&route) = s.routes.get(&sp.system_id) else {
                    continue;
                };
                if fresh {
                    sender.setpoint(route, sp.system_id, sp.north, sp.east);
                    summary.setpoints_sent += 1;
                } else {
                    sender.setpoint(route, sp.system_id, 0.0, 0.0);
                    summary.holds_sent += 1;
                }
            }
        }
        let wake = (Instant::now() + tick).min(next_period).min(next_heartbeat);
        std::thread::sleep(wake.saturating_duration_since(Instant::now()));
    }
    finish(&config, &sender, &shared, &current);
    summary.vehicles = seen.len();
    if summary.periods > 0 {
        summary.planned_coverage_interest = planned_sum / summary.periods as f64;
    }
    summary.planned_min_connected_fraction = planned_min;
    if truth_periods > 0 {
        summary.truth_coverage_interest = Some(truth_sum / truth_periods as f64);
    }
    summary.truth_min_connected_fraction = truth_min;
    Ok(summary)
}

fn finish(
    config: &BridgeConfig,
    sender: &Sender,
    shared: &Mutex<Shared>,
    current: &[crate::api::fleet::Setpoint],
) {
    if config.dry_run {
        return;
    }
    let s = shared
        .lock()
        .expect("no reader panics while holding the lock");
    let targets: Vec<(u8, (usize, u8))> = current
        .iter()
        .filter(|sp| s.fleet.takes_setpoints(sp.system_id))
        .filter_map(|sp| s.routes.get(&sp.system_id).map(|r| (sp.system_id, *r)))
        .collect();
    drop(s);
    // Each message three times, 100 ms apart: one lost datagram must not leave a vehicle flying.
    for _ in 0..3 {
        for &(sysid, route) in &targets {
            match config.finish {
                Finish::Hold => sender.setpoint(route, sysid, 0.0, 0.0),
                Finish::Land => sender.command(route, sysid, mav::MavCmd::MAV_CMD_NAV_LAND),
                Finish::Rtl => {
                    sender.command(route, sysid, mav::MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH)
                }
            }
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn describe(e: &FleetEvent) -> String {
    match e {
        FleetEvent::Discovered { uav_id, system_id } => {
            format!("vehicle {system_id} reports; planned as {uav_id:?}")
        }
        FleetEvent::Lost {
            uav_id,
            system_id,
            silent_s,
        } => format!(
            "vehicle {system_id} ({uav_id:?}) stopped reporting {silent_s:.1} s ago: left out of the plan and sent nothing until it reports again"
        ),
        FleetEvent::Back { uav_id, system_id } => {
            format!("vehicle {system_id} ({uav_id:?}) reports again")
        }
        FleetEvent::Mode {
            uav_id,
            system_id,
            mode,
            commanded,
        } => format!(
            "vehicle {system_id} ({uav_id:?}) is in {mode}: {}",
            if *commanded { "commanded" } else { "planned around, not commanded" }
        ),
    }
}

/// The sink a fleet plans with: a vehicle's UAV id, or the ground station at the scenario's
/// sink start position.
pub fn fleet_sink(world: &World, sink_vehicle: Option<String>) -> FleetSink {
    match sink_vehicle {
        Some(id) => FleetSink::Vehicle(id),
        None => {
            let s = &world.scenario;
            let p: Vec2 = s.start.get(s.sink).copied().unwrap_or(s.hub);
            FleetSink::Ground(p)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_uav_a_request_error_names() {
        assert_eq!(named_uav(Some("uavs[3].x")), Some(3));
        assert_eq!(named_uav(Some("uavs[12]")), Some(12));
        assert_eq!(named_uav(Some("sink")), None);
        assert_eq!(named_uav(None), None);
    }
}
