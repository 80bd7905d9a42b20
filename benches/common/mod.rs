//! What the benchmarks share. (Each bench compiles this module and uses a part of it.)
#![allow(dead_code)]

use skycover::model::scenario::Scenario;
use skycover::model::swarm::Command;

/// The median of `v` (the mean of the two middle values for an even count; NaN when empty).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// A command per UAV of `s` at half speed on a fixed pseudo-random heading (the golden angle
/// apart): a swarm that wanders without a planner.
pub fn wandering_commands(s: &Scenario) -> Vec<Command> {
    (0..s.n())
        .map(|i| Command {
            speed: 0.5 * s.v_max,
            heading: (i as f64 * 2.399963).rem_euclid(std::f64::consts::TAU),
        })
        .collect()
}
