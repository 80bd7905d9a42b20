//! The field belief's cost per control period (`model::belief`): one period's update (every
//! UAV's sensed value taken in, then the conjugate-gradient solve) and the planning world built
//! from it, at N = 20 on the 1 km square and N = 200 on the 3 km one (large-n200), with the swarm
//! wandering as in `benches/model.rs`; and the belief's bytes.
//!
//! Run: `cargo bench --bench belief`. Prints medians over the periods; asserts nothing.

mod common;
use common::{median, wandering_commands};
use skycover::model::belief::{FieldBelief, FieldKnowledge};
use skycover::model::scenario::Scenario;
use skycover::model::World;
use std::hint::black_box;
use std::time::Instant;

fn measure(name: &str, periods: usize) {
    let mut s = Scenario::bundled(name).expect("bundled scenario");
    s.field_knowledge = FieldKnowledge::Sensed;
    let world = World::new(s);
    let s = &world.scenario;
    let commands = wandering_commands(s);
    let mut belief = FieldBelief::new(&s.area, s.belief);
    let mut positions = s.start.clone();
    let (mut update, mut planning, mut iterations) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..periods {
        let moved = world.step(&positions, &commands, s.sink);
        let t = Instant::now();
        let it = belief.observe_period(
            &s.area,
            &positions,
            &moved.positions,
            &moved.sensed,
            s.samples_per_period(),
            None,
        );
        update.push(t.elapsed().as_secs_f64() * 1e3);
        iterations.push(it as f64);
        let t = Instant::now();
        black_box(belief.planning_world(&world, FieldKnowledge::Sensed));
        planning.push(t.elapsed().as_secs_f64() * 1e3);
        positions = moved.positions;
    }
    println!(
        "{name}: N = {}, lattice {:?}, {} kB: update {:.3} ms (median of {periods}; {:.0} CG iterations), planning world {:.3} ms",
        s.n(),
        belief.lattice(),
        belief.bytes() / 1000,
        median(update),
        median(iterations),
        median(planning)
    );
}

fn main() {
    println!(
        "load: {}",
        std::fs::read_to_string("/proc/loadavg")
            .unwrap_or_default()
            .trim()
    );
    measure("paper-n20", 200);
    measure("large-n200", 50);
}
