//! How well the service's work estimate (`api::cost`, in work units) predicts the time of a whole
//! plan request as the service computes it (validation, planning, scoring, the JSON response),
//! per planner at N = 20 (paper-n20) and N = 200 (large-n200). Prints, for each, the estimate,
//! the median time, the nanoseconds per unit and the lane the service runs it in. The inline
//! threshold (`api::cost::INLINE_WORK`) and the weight of a network's multiply-add
//! (`planner::MAC_UNITS`) are read from this table. Asserts nothing.
//!
//! `cargo bench --bench cost_calibration` (SECONDS=s per row overrides the default 1).

use skycover::api::cost;
use skycover::api::plan_swarm_tracked;
use skycover::model::scenario::Scenario;
use skycover::model::state::UavState;
use skycover::model::World;
use skycover::planner::Planner;
use std::sync::Arc;
use std::time::Instant;

mod common;
use common::median;

/// Median seconds of one request's work, over about `secs` seconds.
fn time_plan(world: &World, planner: &dyn Planner, uavs: &[UavState], secs: f64) -> f64 {
    let mut times = Vec::new();
    let t = Instant::now();
    while t.elapsed().as_secs_f64() < secs || times.len() < 5 {
        let t1 = Instant::now();
        let planned = plan_swarm_tracked(world, planner, uavs, None, None).expect("plans");
        let body = serde_json::to_vec(&planned.response).expect("serialises");
        std::hint::black_box(body);
        times.push(t1.elapsed().as_secs_f64());
    }
    median(times)
}

fn main() {
    let secs: f64 = std::env::var("SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1.0);
    println!(
        "{:<11} {:<16} {:>11} {:>10} {:>8}  lane",
        "scenario", "planner", "est_units", "median_us", "ns/unit"
    );
    for name in ["paper-n20", "large-n200"] {
        let world = World::new(Scenario::bundled(name).expect("bundled"));
        let s = &world.scenario;
        let n = s.start.len();
        let uavs = UavState::numbered(&s.start);
        // `ddpg` is the general policy; the fixed-N policy of the scenario where there is one.
        let fixed = format!("ddpg:{name}");
        let planners: Vec<(&str, Arc<dyn Planner>)> = [
            "hover",
            "lloyd",
            "lawnmower",
            "ddpg",
            fixed.as_str(),
            "convex",
        ]
        .into_iter()
        .filter_map(|p| Some((p, skycover::planner::bundled_by_name(p)?)))
        .collect();
        for (label, planner) in &planners {
            let est = cost::estimate(s, n, false, planner.work(s, n));
            let t = time_plan(&world, planner.as_ref(), &uavs, secs);
            println!(
                "{:<11} {:<16} {:>11.3e} {:>10.1} {:>8.2}  {:?}",
                name,
                label,
                est.total(),
                t * 1e6,
                t * 1e9 / est.total(),
                cost::Lane::of_plan(planner.as_ref(), &est),
            );
        }
    }
}
