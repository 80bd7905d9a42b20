//! Control periods per second of the core model (step + reward terms, with and without the
//! coverage metrics) at N = 20 (paper-n20) and N = 200 (large-n200).
//!
//! Run: `cargo bench --bench model`. Prints medians over repeated batches; asserts nothing.

use skycover::model::scenario::Scenario;
use skycover::model::swarm::Command;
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
    let commands: Vec<Command> = (0..s.n())
        .map(|i| Command {
            speed: 0.5 * s.v_max,
            heading: (i as f64 * 2.399963).rem_euclid(std::f64::consts::TAU),
        })
        .collect();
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
}
