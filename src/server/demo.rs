//! `skycover serve --demo`: a background task that flies one scenario in a closed loop (plan,
//! then step the swarm to the predicted positions) under swarm_id [`DEMO_SWARM`], through the
//! same code path as `POST /v1/plan` ([`handlers::plan_request`]), so the swarm store, the
//! metrics and the dashboard see it like any client. After `episode_length` periods the episode
//! starts again from the scenario's start positions.

use super::handlers;
use super::state::AppState;
use crate::api::{PlanRequest, ScenarioSpec, UavState};
use crate::model::field::Vec2;
use crate::model::swarm::Command;
use crate::model::World;
use std::sync::Arc;
use std::time::Duration;

/// The swarm_id the demo records under.
pub const DEMO_SWARM: &str = "demo";

/// What the demo flies.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoOptions {
    /// A loaded planner's name.
    pub planner: String,
    /// A loaded scenario's name.
    pub scenario: String,
    /// Wall time between plan calls.
    pub period: Duration,
}

impl Default for DemoOptions {
    fn default() -> Self {
        DemoOptions {
            planner: "convex".into(),
            scenario: "paper-n20".into(),
            period: Duration::from_millis(500),
        }
    }
}

/// Refuse a demo the loaded catalog cannot fly (unknown scenario or planner, or a fixed-N
/// planner for another N), naming what is loaded.
pub fn check(st: &AppState, d: &DemoOptions) -> anyhow::Result<()> {
    let cat = st
        .catalog()
        .ok_or_else(|| anyhow::anyhow!("the catalog is not loaded"))?;
    let world = cat.scenarios.get(&d.scenario).ok_or_else(|| {
        anyhow::anyhow!(
            "--demo-scenario {:?} is not loaded; loaded scenarios: {}",
            d.scenario,
            cat.scenario_names().join(", ")
        )
    })?;
    let entry = cat.planners.get(&d.planner).ok_or_else(|| {
        anyhow::anyhow!(
            "--demo-planner {:?} is not loaded; loaded planners: {}",
            d.planner,
            cat.planners.names().join(", ")
        )
    })?;
    if let Some(n) = entry.n {
        if n != world.scenario.n() {
            anyhow::bail!(
                "--demo-planner {:?} plans for N = {n} UAVs but {:?} has N = {}",
                d.planner,
                d.scenario,
                world.scenario.n()
            );
        }
    }
    if d.period.is_zero() {
        anyhow::bail!("--demo-period-ms must be > 0");
    }
    Ok(())
}

/// Plan the demo's first period once, unrecorded (no swarm_id), so a planner that cannot plan
/// the demo's scenario (no policy for its N, over the work budget, ...) is refused at start
/// with the service's own error instead of failing every period.
pub async fn trial(st: &Arc<AppState>, d: &DemoOptions) -> anyhow::Result<()> {
    let world = st
        .catalog()
        .and_then(|c| c.scenarios.get(&d.scenario).cloned())
        .ok_or_else(|| anyhow::anyhow!("--demo-scenario {:?} is not loaded", d.scenario))?;
    let req = PlanRequest {
        swarm_id: None,
        scenario: ScenarioSpec::Name(d.scenario.clone()),
        planner: d.planner.clone(),
        uavs: start(&world),
        sink: None,
    };
    match handlers::plan_request(st, req).await {
        Ok(_) => Ok(()),
        Err(e) => anyhow::bail!(
            "--demo-planner {:?} cannot plan --demo-scenario {:?}: {} ({})",
            d.planner,
            d.scenario,
            e.message,
            e.code
        ),
    }
}

/// The swarm at the scenario's start, each UAV with what it senses hovering there (a scenario
/// that is not told its field plans from those values).
fn start(world: &World) -> Vec<UavState> {
    let mut uavs = UavState::numbered(&world.scenario.start);
    for (u, p) in uavs.iter_mut().zip(&world.scenario.start) {
        u.sensed = Some(world.sensed_at(*p));
    }
    uavs
}

/// Fly the demo until the task is aborted (on shutdown). A failed plan call is reported on
/// standard error and restarts the episode.
pub async fn run(st: Arc<AppState>, d: DemoOptions) {
    let Some(world) = st
        .catalog()
        .and_then(|c| c.scenarios.get(&d.scenario).cloned())
    else {
        tracing::warn!("demo: scenario {:?} is not loaded", d.scenario);
        return;
    };
    let episode = world.scenario.episode_length.max(1);
    let sink = world.scenario.sink;
    let mut uavs = start(&world);
    let mut period = 0u32;
    let mut ticker = tokio::time::interval(d.period);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut failures = 0u32;
    loop {
        ticker.tick().await;
        if period >= episode {
            uavs = start(&world);
            period = 0;
        }
        let req = PlanRequest {
            swarm_id: Some(DEMO_SWARM.to_string()),
            scenario: ScenarioSpec::Name(d.scenario.clone()),
            planner: d.planner.clone(),
            uavs: uavs.clone(),
            sink: None,
        };
        match handlers::plan_request(&st, req).await {
            Ok(resp) => {
                failures = 0;
                let positions: Vec<Vec2> = uavs.iter().map(|u| Vec2::new(u.x, u.y)).collect();
                let commands: Vec<Command> = resp
                    .commands
                    .iter()
                    .map(|c| Command {
                        speed: c.speed,
                        heading: c.heading,
                    })
                    .collect();
                let moved = world.step(&positions, &commands, sink);
                for (i, u) in uavs.iter_mut().enumerate() {
                    u.x = moved.positions[i].x;
                    u.y = moved.positions[i].y;
                    u.sensed = Some(moved.sensed[i]);
                }
                period += 1;
            }
            Err(e) => {
                failures += 1;
                if failures <= 3 {
                    tracing::warn!("demo: plan call failed ({}): {}", e.code, e.message);
                }
                uavs = start(&world);
                period = 0;
            }
        }
    }
}
