//! Control periods per second of the core model (step + reward terms, with and without the
//! coverage metrics) at N = 20 (paper-n20) and N = 200 (large-n200), and the cost of scoring a
//! configuration in one pass over the grid against the composition it replaced (a covered-cell
//! mask for the coverage shares, a second mask for the connected coverage, then the Lloyd-cost
//! search), interleaved in one run; and the position track's cost per period (predict and
//! fuse every UAV's report, `SwarmMemory::track`) at N = 20 and 200.
//!
//! Run: `cargo bench --bench model`. Prints medians over repeated batches; asserts nothing.

mod common;
use common::wandering_commands;
use skycover::model::scenario::Scenario;
use skycover::model::World;
use std::hint::black_box;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Periods per second of a closed loop where every UAV wanders on a fixed pseudo-random heading.
fn periods_per_second(world: &World, with_metrics: bool, periods: usize, batches: usize) -> f64 {
    let s = &world.scenario;
    let commands = wandering_commands(s);
    let mut rates = Vec::new();
    for _ in 0..batches {
        let mut positions = s.start.clone();
        let t = Instant::now();
        for _ in 0..periods {
            let moved = world.step(&positions, &commands, s.sink);
            let a = world.assess(&moved, s.sink, with_metrics);
            black_box(&a);
            positions = moved.positions;
        }
        rates.push(periods as f64 / t.elapsed().as_secs_f64());
    }
    median(rates)
}

/// Seconds per scoring of `positions` (median of interleaved rounds): the one-pass
/// `CoverageGrid::coverage` (all UAVs connected, so it also gives Q_c), and the former
/// composition of two masks and the Lloyd-cost search. Checks that both give the same numbers.
fn scoring_times(world: &World, positions: &[skycover::model::field::Vec2]) -> (f64, f64) {
    let (grid, r_s) = (&world.grid, world.scenario.r_s);
    let one = grid.coverage(positions, r_s);
    let mask = grid.covered_mask(positions, r_s);
    let mass: f64 = mask
        .iter()
        .zip(grid.density())
        .filter(|(c, _)| **c)
        .map(|(_, d)| d)
        .sum();
    assert_eq!(one.coverage_interest, (mass / grid.total_mass()).min(1.0));
    assert_eq!(one.coverage_interest, grid.interest_share(positions, r_s));
    let reps = if positions.len() > 100 { 20 } else { 200 };
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for _ in 0..15 {
        let t = Instant::now();
        for _ in 0..reps {
            black_box(grid.coverage(black_box(positions), r_s));
        }
        a.push(t.elapsed().as_secs_f64() / reps as f64);
        let t = Instant::now();
        for _ in 0..reps {
            let m = grid.covered_mask(black_box(positions), r_s);
            let covered: f64 = m
                .iter()
                .zip(grid.density())
                .filter(|(c, _)| **c)
                .map(|(_, d)| d)
                .sum();
            black_box(covered);
            black_box(grid.interest_share(positions, r_s));
            black_box(grid.lloyd_cost(positions));
        }
        b.push(t.elapsed().as_secs_f64() / reps as f64);
    }
    (median(a), median(b))
}

fn main() {
    println!("core model: control periods per second (median of 7 batches)");
    println!(
        "{:<12} {:>5} {:>10} {:>18} {:>18} {:>8}",
        "scenario", "N", "cells", "terms only", "terms + metrics", "ratio"
    );
    for name in ["paper-n20", "large-n200"] {
        let world = World::new(Scenario::bundled(name).unwrap());
        let (nx, ny) = world.grid.dims();
        let periods = if world.scenario.n() > 100 { 100 } else { 400 };
        let fast = periods_per_second(&world, false, periods * 10, 7);
        let full = periods_per_second(&world, true, periods, 7);
        println!(
            "{:<12} {:>5} {:>10} {:>16.0}/s {:>16.0}/s {:>7.1}x",
            name,
            world.scenario.n(),
            nx * ny,
            fast,
            full,
            fast / full
        );
    }
    println!();
    println!("scoring one configuration (the scenario's start spread by 40 periods of wandering)");
    println!(
        "{:<12} {:>5} {:>14} {:>16} {:>8}",
        "scenario", "N", "one pass", "masks + Lloyd", "speed-up"
    );
    for name in ["paper-n20", "large-n200"] {
        let world = World::new(Scenario::bundled(name).unwrap());
        let s = &world.scenario;
        let commands = wandering_commands(s);
        let mut positions = s.start.clone();
        for _ in 0..40 {
            positions = world.step(&positions, &commands, s.sink).positions;
        }
        let (one, old) = scoring_times(&world, &positions);
        println!(
            "{:<12} {:>5} {:>11.1} us {:>13.1} us {:>7.2}x",
            name,
            s.n(),
            one * 1e6,
            old * 1e6,
            old / one
        );
    }
    println!();
    println!("position track: one period's reports fused (median of 7 batches of 200 periods)");
    println!("{:<12} {:>5} {:>14}", "scenario", "N", "per period");
    for name in ["paper-n20", "large-n200"] {
        let world = World::new(Scenario::bundled(name).unwrap());
        println!(
            "{:<12} {:>5} {:>11.1} us",
            name,
            world.scenario.n(),
            track_time(&world) * 1e6
        );
    }
}

/// Seconds per period of the position track on a wandering swarm with 5 m report noise.
fn track_time(world: &World) -> f64 {
    use skycover::api::plan_swarm_tracked;
    use skycover::planner::Hover;
    let s = &world.scenario;
    let ids = s.default_ids();
    let reports = |positions: &[skycover::model::field::Vec2], k: usize| {
        positions
            .iter()
            .enumerate()
            .map(|(i, p)| skycover::api::UavState {
                id: ids[i].clone(),
                // A fixed pseudo-random 5 m error per UAV and period (no RNG in the loop).
                x: (p.x + 5.0 * ((i * 7919 + k * 104729) as f64).sin()).clamp(0.0, s.area.width),
                y: (p.y + 5.0 * ((i * 6271 + k * 15485863) as f64).cos()).clamp(0.0, s.area.height),
                sensed: None,
                accuracy_m: None,
                holds: false,
            })
            .collect::<Vec<_>>()
    };
    let first = plan_swarm_tracked(world, &Hover, &reports(&s.start, 0), None, None).unwrap();
    let memory = first.memory;
    // The reports are made before the clock starts: only the track is timed.
    let periods: Vec<Vec<skycover::model::field::Vec2>> = (0..200)
        .map(|k| {
            reports(&s.start, k)
                .iter()
                .map(|u| skycover::model::field::Vec2::new(u.x, u.y))
                .collect()
        })
        .collect();
    let acc = vec![None; s.n()];
    let mut times = Vec::new();
    for _ in 0..7 {
        let t = Instant::now();
        for pos in &periods {
            black_box(memory.track(world, &memory.ids, pos, &acc));
        }
        times.push(t.elapsed().as_secs_f64() / periods.len() as f64);
    }
    median(times)
}
