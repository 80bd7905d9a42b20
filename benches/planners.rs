//! Planning time per control period for hover, lloyd, convex and the general policy (`general`:
//! features, network, projection and shield, as `ddpg` plans) at N = 20 (paper-n20) and N = 200
//! (large-n200), over a closed loop, with the convex solver's status counts and what the
//! loop achieved (coverage, connectivity, longest tree link). Prints numbers; asserts nothing.
//!
//! `cargo bench --bench planners` (PERIODS=n overrides the number of periods, default 30).

use skycover::model::field::Vec2;
use skycover::model::scenario::Scenario;
use skycover::model::SwarmState;
use skycover::model::World;
use skycover::planner::{Convex, Hover, Lloyd, Plan, Planner};
use std::collections::BTreeMap;
use std::time::Instant;

mod common;
use common::median;

fn state(world: &World, positions: &[Vec2]) -> SwarmState {
    SwarmState {
        ids: (0..positions.len()).map(|i| format!("u{i}")).collect(),
        positions: positions.to_vec(),
        sensed: positions.iter().map(|p| world.sensed_at(*p)).collect(),
        sink: world.scenario.sink,
    }
}

fn main() {
    let periods: usize = std::env::var("PERIODS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(30);
    println!(
        "{:<11} {:<8} {:>7} {:>11} {:>11} {:>9} {:>9} {:>10} {:>9}  statuses",
        "scenario",
        "planner",
        "periods",
        "median_ms",
        "max_ms",
        "cov_int",
        "conn_min",
        "fallbacks",
        "link_max"
    );
    for name in ["paper-n20", "large-n200"] {
        let world = World::new(Scenario::bundled(name).expect("bundled"));
        let s = &world.scenario;
        let convex = Convex::default();
        // The bundled DDPG policy of this scenario, when there is one (policies exist for N = 15
        // and N = 20 only), flown through its connectivity shield as the service flies it.
        let ddpg = skycover::planner::ddpg::BUNDLED_POLICIES
            .iter()
            .find(|(stem, _)| *stem == name)
            .map(|(stem, bytes)| {
                skycover::planner::ddpg::DdpgPolicy::from_bytes(stem, bytes)
                    .expect("bundled policy")
            });
        let (stem, bytes) = skycover::planner::general::BUNDLED_GENERAL;
        let general = skycover::planner::general::GeneralPolicy::from_bytes(stem, bytes)
            .expect("bundled general policy");
        let planners: &[&str] = if ddpg.is_some() {
            &["hover", "lloyd", "convex", "general", "ddpg"]
        } else {
            &["hover", "lloyd", "convex", "general"]
        };
        for &planner in planners {
            let mut positions = s.start.clone();
            let mut times = Vec::with_capacity(periods);
            let mut statuses: BTreeMap<String, usize> = BTreeMap::new();
            let mut fallbacks = 0;
            let mut conn_min = s.n();
            let mut link_max: f64 = 0.0;
            for _ in 0..periods {
                let st = state(&world, &positions);
                let t0 = Instant::now();
                let plan: Plan = match planner {
                    "hover" => Hover.plan(&world, &st).unwrap(),
                    "lloyd" => Lloyd.plan(&world, &st).unwrap(),
                    "general" => general.plan(&world, &st).unwrap(),
                    "ddpg" => ddpg
                        .as_ref()
                        .expect("listed only when loaded")
                        .plan(&world, &st)
                        .unwrap(),
                    _ => {
                        let r = convex.solve(&world, &st);
                        let key = r
                            .status
                            .map(|s| format!("{s:?}"))
                            .unwrap_or_else(|| "none".into());
                        *statuses.entry(key).or_default() += 1;
                        // Longest link of the constrained tree after the move.
                        let next = world.step(&positions, &r.plan.commands, s.sink).positions;
                        for (i, j) in &r.tree_edges {
                            link_max = link_max.max((next[*i] - next[*j]).norm());
                        }
                        r.plan
                    }
                };
                times.push(t0.elapsed().as_secs_f64() * 1e3);
                fallbacks += plan.fallback.is_some() as usize;
                let moved = world.step(&positions, &plan.commands, s.sink);
                let a = world.assess(&moved, s.sink, false);
                conn_min = conn_min.min(a.terms.connected as usize);
                positions = moved.positions;
            }
            let cov = world.grid.coverage(&positions, s.r_s).coverage_interest;
            let max = times.iter().cloned().fold(0.0, f64::max);
            let statuses: Vec<String> = statuses.iter().map(|(k, v)| format!("{k}={v}")).collect();
            println!(
                "{:<11} {:<8} {:>7} {:>11.3} {:>11.3} {:>9.3} {:>9} {:>10} {:>9}  {}",
                name,
                planner,
                periods,
                median(times),
                max,
                cov,
                format!("{conn_min}/{}", s.n()),
                fallbacks,
                if planner == "convex" {
                    format!("{link_max:.2}")
                } else {
                    "-".into()
                },
                statuses.join(" ")
            );
        }
    }
}
