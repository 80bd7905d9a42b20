//! clarabel settings for the convex planner, compared over whole episodes at N = 20 (paper-n20)
//! and N = 200 (large-n200).
//!
//! Two measurements per scenario:
//! - paired: one closed loop flown with the default configuration; at every period the same
//!   state is also solved with each candidate setting, in rotating order, so every candidate is
//!   timed on the same problems under the same machine load. Printed: median solve time and its
//!   ratio to the default, median iterations, status counts, and how often the candidate's
//!   displacements differ from the default's by more than 1 cm.
//! - closed loop: each candidate flies its own episode; printed: fallbacks, AlmostSolved count,
//!   mean coverage_interest over the periods, final coverage, minimum connected count.
//!
//! `cargo bench --bench convex_settings` (PERIODS_N20 and PERIODS_N200 override the episode
//! lengths, default 200 and 60). Prints numbers; asserts nothing.

use skycover::model::field::Vec2;
use skycover::model::scenario::Scenario;
use skycover::model::SwarmState;
use skycover::model::World;
use skycover::planner::{Convex, ConvexConfig};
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

fn candidates() -> Vec<(&'static str, ConvexConfig)> {
    let base = ConvexConfig::default();
    vec![
        (
            "refinement on",
            ConvexConfig {
                iterative_refinement: true,
                ..base.clone()
            },
        ),
        (
            "refinement off",
            ConvexConfig {
                iterative_refinement: false,
                ..base.clone()
            },
        ),
    ]
}

fn env_periods(key: &str, default: usize) -> usize {
    std::env::var(key)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

#[derive(Default)]
struct Paired {
    times: Vec<f64>,
    iterations: Vec<f64>,
    statuses: BTreeMap<String, usize>,
    differs: usize,
}

fn main() {
    let cands = candidates();
    for (name, periods) in [
        ("paper-n20", env_periods("PERIODS_N20", 200)),
        ("large-n200", env_periods("PERIODS_N200", 60)),
    ] {
        let world = World::new(Scenario::bundled(name).expect("bundled"));
        let s = &world.scenario;
        let planners: Vec<Convex> = cands.iter().map(|(_, c)| Convex::new(c.clone())).collect();
        let default = Convex::default();

        // Paired timing on the default's trajectory.
        let mut paired: Vec<Paired> = cands.iter().map(|_| Paired::default()).collect();
        let mut positions = s.start.clone();
        for t in 0..periods {
            let st = state(&world, &positions);
            let reference = default.solve(&world, &st);
            for k in 0..planners.len() {
                let c = (k + t) % planners.len();
                let t0 = Instant::now();
                let r = planners[c].solve(&world, &st);
                let dt = t0.elapsed().as_secs_f64();
                let p = &mut paired[c];
                p.times.push(dt * 1e3);
                p.iterations.push(r.iterations as f64);
                let key = r.status.map(|s| format!("{s:?}")).unwrap_or("none".into());
                *p.statuses.entry(key).or_default() += 1;
                let moved_apart = r.displacements.len() != reference.displacements.len()
                    || r.displacements
                        .iter()
                        .zip(&reference.displacements)
                        .any(|(a, b)| (a - b).norm() > 0.01);
                p.differs += moved_apart as usize;
            }
            positions = world
                .step(&positions, &reference.plan.commands, s.sink)
                .positions;
        }
        println!(
            "{name} (N = {}): paired solves on one trajectory of {periods} periods",
            s.n()
        );
        let t_ref = median(paired[0].times.clone());
        for ((label, _), p) in cands.iter().zip(&mut paired) {
            let t = median(p.times.clone());
            let st: Vec<String> = p.statuses.iter().map(|(k, v)| format!("{k}={v}")).collect();
            println!(
                "  {label:<16} median {t:>8.3} ms ({:>4.2}x of the first)  iterations {:>4.1}  differs >1 cm {:>3}  {}",
                t / t_ref,
                median(p.iterations.clone()),
                p.differs,
                st.join(" ")
            );
        }

        // Each candidate's own episode.
        println!("{name}: closed loops");
        for ((label, _), planner) in cands.iter().zip(&planners) {
            let mut positions = s.start.clone();
            let (mut fallbacks, mut almost, mut cov_sum) = (0, 0, 0.0);
            let mut conn_min = s.n();
            let mut times = Vec::new();
            for _ in 0..periods {
                let st = state(&world, &positions);
                let t0 = Instant::now();
                let r = planner.solve(&world, &st);
                times.push(t0.elapsed().as_secs_f64() * 1e3);
                fallbacks += r.plan.fallback.is_some() as usize;
                almost += matches!(
                    r.status,
                    Some(skycover::planner::ConvexStatus::AlmostSolved)
                ) as usize;
                let moved = world.step(&positions, &r.plan.commands, s.sink);
                let a = world.assess(&moved, s.sink, true);
                cov_sum += a.metrics.expect("asked").coverage_interest;
                conn_min = conn_min.min(a.terms.connected as usize);
                positions = moved.positions;
            }
            let final_cov = world.grid.coverage(&positions, s.r_s).coverage_interest;
            println!(
                "  {label:<16} fallbacks {fallbacks:>3}  AlmostSolved {almost:>3}  coverage mean {:.4} final {final_cov:.4}  connected min {conn_min}/{}  median {:.3} ms",
                cov_sum / periods as f64,
                s.n(),
                median(times)
            );
        }
    }
}
