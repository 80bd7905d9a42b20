//! The baseline planners behind the `Planner` interface: connectivity of the convex planner in
//! closed loop, hand-solved convex instances, Lloyd's fixed point against an independently
//! integrated centroid, and command validity for every planner up to N = 200.

use proptest::prelude::*;
use skycover::model::field::Vec2;
use skycover::model::scenario::Scenario;
use skycover::model::SwarmState;
use skycover::model::World;
use skycover::planner::{by_name, Convex, ConvexConfig, Hover, Lloyd, Planner, BUILT_IN};
use std::f64::consts::TAU;

fn state(world: &World, positions: &[Vec2]) -> SwarmState {
    SwarmState {
        ids: (0..positions.len()).map(|i| format!("u{i}")).collect(),
        positions: positions.to_vec(),
        sensed: positions.iter().map(|p| world.sensed_at(*p)).collect(),
        sink: world.scenario.sink,
    }
}

/// Connected count straight from the definition (BFS over d <= r_c), independent of the crate.
fn connected_count(positions: &[Vec2], r_c: f64, sink: usize) -> usize {
    let n = positions.len();
    let mut seen = vec![false; n];
    seen[sink] = true;
    let mut stack = vec![sink];
    while let Some(a) = stack.pop() {
        for b in 0..n {
            if !seen[b] && (positions[a] - positions[b]).norm() <= r_c {
                seen[b] = true;
                stack.push(b);
            }
        }
    }
    seen.iter().filter(|s| **s).count()
}

/// The smallest radio range at which the whole swarm is connected (m): the longest edge of a
/// minimum spanning tree (Prim, O(N^2)), computed here from the definition.
fn bottleneck(positions: &[Vec2]) -> f64 {
    let n = positions.len();
    let mut in_tree = vec![false; n];
    let mut best = vec![f64::INFINITY; n];
    best[0] = 0.0;
    let mut longest: f64 = 0.0;
    for _ in 0..n {
        let k = (0..n)
            .filter(|&k| !in_tree[k])
            .min_by(|&a, &b| best[a].total_cmp(&best[b]))
            .unwrap();
        in_tree[k] = true;
        longest = longest.max(best[k]);
        for m in 0..n {
            best[m] = best[m].min((positions[m] - positions[k]).norm());
        }
    }
    longest
}

struct Episode {
    fallbacks: Vec<(u32, String)>,
    min_connected: usize,
    /// Largest over the periods of the swarm's bottleneck after the move (m).
    max_bottleneck: f64,
    final_positions: Vec<Vec2>,
}

/// Closed loop: plan, step, assess, for `periods` periods.
fn run(world: &World, planner: &dyn Planner, start: &[Vec2], periods: u32) -> Episode {
    let n = start.len();
    let sink = world.scenario.sink;
    let mut positions = start.to_vec();
    let mut ep = Episode {
        fallbacks: vec![],
        min_connected: n,
        max_bottleneck: 0.0,
        final_positions: vec![],
    };
    for t in 0..periods {
        let plan = planner.plan(world, &state(world, &positions)).unwrap();
        assert_eq!(plan.commands.len(), n);
        if let Some(r) = plan.fallback {
            ep.fallbacks.push((t, r));
        }
        let moved = world.step(&positions, &plan.commands, sink);
        ep.max_bottleneck = ep.max_bottleneck.max(bottleneck(&moved.positions));
        let a = world.assess(&moved, sink, false);
        let own = connected_count(&moved.positions, world.scenario.r_c, sink);
        assert_eq!(
            a.terms.connected as usize, own,
            "assess agrees with a plain BFS"
        );
        ep.min_connected = ep.min_connected.min(own);
        positions = moved.positions;
    }
    ep.final_positions = positions;
    ep
}

fn closed_loop_stays_connected(name: &str) {
    let world = World::new(Scenario::bundled(name).unwrap());
    let n = world.scenario.n();
    let start = world.scenario.start.clone();
    assert_eq!(
        connected_count(&start, world.scenario.r_c, world.scenario.sink),
        n
    );
    let ep = run(&world, &Convex::default(), &start, 200);
    eprintln!(
        "{name}: convex 200 periods, min connected {} / {n}, fallbacks {}: {:?}",
        ep.min_connected,
        ep.fallbacks.len(),
        ep.fallbacks.iter().take(5).collect::<Vec<_>>()
    );
    assert_eq!(ep.min_connected, n, "{name}: the swarm lost a UAV");
    // Fallbacks (hover) are safe but must stay rare (measured: none on both scenarios).
    assert!(
        ep.fallbacks.len() <= 10,
        "{name}: {} fallbacks",
        ep.fallbacks.len()
    );
    // The link margin holds: from a start connected within r_plan = r_c - link_margin, the
    // swarm stays connected over links no longer than r_plan in every period. And the cones were
    // exercised: in some period the swarm needed a link stretched to r_plan (without the cones
    // it would have lost UAVs, or the verifier would hover).
    let r_plan = world.scenario.r_c - world.scenario.link_margin;
    assert!(world.scenario.link_margin > 0.0);
    assert!(
        ep.max_bottleneck <= r_plan,
        "{name}: a period needed a link of {} m > r_plan = {r_plan} m",
        ep.max_bottleneck
    );
    assert!(
        ep.max_bottleneck >= 0.999 * r_plan,
        "{name}: the longest needed link was {} m; the cones never bound",
        ep.max_bottleneck
    );
    // And the plan is worth having: it covers far more interest than the start (measured 0.73
    // on paper-n20 after 200 periods; hovering at the start covers 0.03).
    let cov = world.grid.coverage(&ep.final_positions, world.scenario.r_s);
    eprintln!("{name}: coverage_interest {:.3}", cov.coverage_interest);
    assert!(
        cov.coverage_interest > 0.5,
        "{name}: coverage {}",
        cov.coverage_interest
    );
    // The swarm must actually have moved out of the 10 m start ring (hovering is trivially safe).
    let spread = ep
        .final_positions
        .iter()
        .map(|p| (p - world.scenario.hub).norm())
        .fold(0.0, f64::max);
    assert!(
        spread > 200.0,
        "{name}: the swarm barely moved ({spread} m)"
    );
}

#[test]
fn convex_keeps_paper_n15_connected_for_an_episode() {
    closed_loop_stays_connected("paper-n15");
}

#[test]
fn convex_keeps_paper_n20_connected_for_an_episode() {
    closed_loop_stays_connected("paper-n20");
}

#[test]
fn convex_keeps_urban_nofly_n20_connected_and_out_of_zones() {
    let world = World::new(Scenario::bundled("urban-nofly-n20").unwrap());
    let s = &world.scenario;
    let mut positions = s.start.clone();
    let mut fallbacks = 0;
    for _ in 0..200 {
        let plan = Convex::default()
            .plan(&world, &state(&world, &positions))
            .unwrap();
        fallbacks += plan.fallback.is_some() as u32;
        let moved = world.step(&positions, &plan.commands, s.sink);
        let a = world.assess(&moved, s.sink, false);
        assert_eq!(a.terms.connected as usize, s.n());
        assert_eq!(a.terms.collisions, 0.0, "a UAV entered a no-fly zone");
        positions = moved.positions;
    }
    eprintln!("urban-nofly-n20: convex fallbacks {fallbacks} / 200");
}

/// A small scenario as JSON: sink first, then the listed UAVs.
fn custom(positions: &[(f64, f64)], field: &[(f64, f64, f64, f64)], extra: &str) -> World {
    let pos: Vec<String> = positions
        .iter()
        .map(|(x, y)| format!("{{\"x\": {x}, \"y\": {y}}}"))
        .collect();
    let f: Vec<String> = field
        .iter()
        .map(|(x, y, s, b)| format!("{{\"x\": {x}, \"y\": {y}, \"sigma\": {s}, \"beta\": {b}}}"))
        .collect();
    let text = format!(
        "{{\"name\": \"t\", \"start\": {{\"positions\": [{}]}}, \"field\": [{}]{extra}}}",
        pos.join(", "),
        f.join(", ")
    );
    World::new(Scenario::from_json(&text, "test").unwrap())
}

/// The displacement a command produces in one period.
fn displacement(world: &World, c: &skycover::model::swarm::Command) -> Vec2 {
    c.direction() * (c.speed * world.scenario.tau)
}

fn assert_near(a: Vec2, b: Vec2, tol: f64, what: &str) {
    assert!(
        (a - b).norm() <= tol,
        "{what}: got ({:.6}, {:.6}), expected ({:.6}, {:.6})",
        a.x,
        a.y,
        b.x,
        b.y
    );
}

/// Sink at (500, 500), UAV 1 at (600, 500), one Gaussian at (800, 500) with sigma 200, beta 1.
/// grad delta at UAV 1 = exp(-200^2 / (2 200^2)) * 200 / 200^2 = 0.6065 * 0.005 = 0.003033 along
/// +x; times M = 4 samples: a gain of 0.01213 per metre along +x. With the linear objective
/// (curvature 0, no spreading) the problem is: max (0.01213 - w_E e0) |u| along +x over the disc
/// |u| <= tau v_max = 20 intersected with the r_c disc around the (fixed) sink.
fn two_uav_world(r_c: f64) -> World {
    two_uav_world_with_margin(r_c, 0.0)
}

fn two_uav_world_with_margin(r_c: f64, link_margin: f64) -> World {
    custom(
        &[(500.0, 500.0), (600.0, 500.0)],
        &[(800.0, 500.0, 200.0, 1.0)],
        &format!(", \"r_c\": {r_c}, \"link_margin\": {link_margin}"),
    )
}

fn linear_config(w_energy: f64) -> ConvexConfig {
    ConvexConfig {
        w_energy,
        w_spread: 0.0,
        w_coverage: 0.0,
        curvature: 0.0,
        ..ConvexConfig::default()
    }
}

#[test]
fn convex_two_uavs_hand_optima() {
    // Gain per metre along +x, computed here from the Gaussian.
    let g = 4.0 * (-0.5f64).exp() * 200.0 / (200.0 * 200.0);
    assert!((g - 0.012131).abs() < 1e-5);

    // (1) Energy 1e-4 * 8 = 0.0008 per metre < g; the r_c = 160 cone is slack (100 + 20 = 120 <=
    // 160): the optimum is the trust-region boundary along the gradient, u = (20, 0).
    let w = two_uav_world(160.0);
    let r = Convex::new(linear_config(1e-4)).solve(&w, &state(&w, &w.scenario.start));
    assert_eq!(r.plan.fallback, None);
    assert_near(
        r.displacements[1],
        Vec2::new(20.0, 0.0),
        1e-3,
        "trust region binds",
    );
    assert_near(
        displacement(&w, &r.plan.commands[1]),
        Vec2::new(20.0, 0.0),
        1e-3,
        "command",
    );
    assert_near(r.displacements[0], Vec2::zeros(), 1e-9, "the sink stays");
    assert_eq!(r.plan.commands[0].speed, 0.0);

    // (2) r_c = 110 binds: the feasible set is the 20 m disc around (600, 500) cut by the 110 m
    // disc around the sink; the point of largest x is (610, 500): u = (10, 0). (The cone uses
    // r_c (1 - shrink); with shrink 1e-9 here that is 1.1e-7 m less.)
    let w = two_uav_world(110.0);
    let cfg = ConvexConfig {
        r_c_shrink: 1e-9,
        ..linear_config(1e-4)
    };
    let r = Convex::new(cfg).solve(&w, &state(&w, &w.scenario.start));
    assert_eq!(r.plan.fallback, None);
    assert_near(r.displacements[1], Vec2::new(10.0, 0.0), 1e-3, "r_c binds");
    // With the default shrink 1e-5 the link is 110 (1 - 1e-5) = 109.9989 m: u_x = 9.9989.
    let r = Convex::new(linear_config(1e-4)).solve(&w, &state(&w, &w.scenario.start));
    assert_near(
        r.displacements[1],
        Vec2::new(10.0 - 110.0e-5, 0.0),
        2e-4,
        "shrunk r_c binds",
    );
    let next = w.scenario.start[1] + displacement(&w, &r.plan.commands[1]);
    assert!((next - w.scenario.start[0]).norm() <= 110.0);

    // (2b) The link margin: r_c = 125 with a 15 m margin plans the link within r_plan = 110 m,
    // so the same optimum as (2), u = (10, 0), though r_c alone would allow 20.
    let w = two_uav_world_with_margin(125.0, 15.0);
    let cfg = ConvexConfig {
        r_c_shrink: 1e-9,
        ..linear_config(1e-4)
    };
    let r = Convex::new(cfg.clone()).solve(&w, &state(&w, &w.scenario.start));
    assert_eq!(r.plan.fallback, None);
    assert_near(
        r.displacements[1],
        Vec2::new(10.0, 0.0),
        1e-3,
        "r_plan binds",
    );
    // (2c) A link already beyond r_plan (120 m, r_c = 125, margin 15) is pulled back by
    // margin_approach * tau * v_max = 0.25 * 20 = 5 m a period: u = (-5, 0) along the link, the
    // best the gradient (+x) allows under the bound 115 m.
    let w = custom(
        &[(500.0, 500.0), (620.0, 500.0)],
        &[(800.0, 500.0, 200.0, 1.0)],
        ", \"r_c\": 125, \"link_margin\": 15",
    );
    let r = Convex::new(cfg).solve(&w, &state(&w, &w.scenario.start));
    assert_eq!(r.plan.fallback, None);
    assert_near(
        r.displacements[1],
        Vec2::new(-5.0, 0.0),
        1e-3,
        "the margin is restored",
    );

    // (3) Energy 0.01 * 8 = 0.08 per metre > g = 0.0121: every move loses, u = 0 (hover).
    let w = two_uav_world(160.0);
    let r = Convex::new(linear_config(0.01)).solve(&w, &state(&w, &w.scenario.start));
    assert_eq!(r.plan.fallback, None);
    assert_near(r.displacements[1], Vec2::zeros(), 1e-4, "energy dominates");
    assert_eq!(r.plan.commands[1].speed, 0.0);
}

/// With the curvature term on, near a peak the optimum is the Newton-like step of the minorant.
/// Sink at (700, 500), UAV 1 at (790, 500), Gaussian at (800, 500), sigma 200, beta 1. UAV 1 is
/// 10 m from the centre, inside the trust radius, so the Hessian bound is L = beta / sigma^2 =
/// 2.5e-5 (the Gaussian's Hessian norm at its centre). 1-D problem along +x:
/// max M (g u - L u^2 / 2) - w_E e0 u  =>  u* = (M g - w_E e0) / (M L),
/// with g = exp(-10^2 / (2 200^2)) * 10 / 200^2.
#[test]
fn convex_curvature_step_near_a_peak() {
    let w = custom(
        &[(700.0, 500.0), (790.0, 500.0)],
        &[(800.0, 500.0, 200.0, 1.0)],
        "",
    );
    let m = 4.0;
    let g = (-100.0f64 / (2.0 * 200.0 * 200.0)).exp() * 10.0 / (200.0 * 200.0);
    let l = 1.0 / (200.0 * 200.0);
    let w_e = 1e-5;
    let expected = (m * g - w_e * 8.0) / (m * l);
    assert!(expected > 9.0 && expected < 10.0, "{expected}");
    let cfg = ConvexConfig {
        w_energy: w_e,
        w_spread: 0.0,
        w_coverage: 0.0,
        ..ConvexConfig::default()
    };
    let r = Convex::new(cfg).solve(&w, &state(&w, &w.scenario.start));
    assert_eq!(r.plan.fallback, None);
    assert_near(
        r.displacements[1],
        Vec2::new(expected, 0.0),
        1e-3,
        "curvature step",
    );
}

/// A UAV next to a no-fly zone does not cut into it, and one inside is pushed out.
#[test]
fn convex_no_fly_zone_half_plane() {
    // UAV 1 at (600, 500) pulled toward +x; a zone of radius 30 centred at (640, 500): the
    // half-plane x <= 640 - 30 - margin(1) = 609 binds before the trust radius: u = (9, 0).
    let w = custom(
        &[(500.0, 500.0), (600.0, 500.0)],
        &[(800.0, 500.0, 200.0, 1.0)],
        ", \"no_fly_zones\": [{\"x\": 640.0, \"y\": 500.0, \"radius\": 30.0}]",
    );
    let r = Convex::new(linear_config(1e-4)).solve(&w, &state(&w, &w.scenario.start));
    assert_eq!(r.plan.fallback, None);
    assert_near(r.displacements[1], Vec2::new(9.0, 0.0), 1e-3, "zone binds");

    // UAV 1 at (600, 500) inside a zone centred at (605, 500), radius 20: it must move along
    // -x by at least min(20 + 1 - 5, T / 2 = 10) = 10 m; the gradient pulls +x, so exactly 10.
    // (A scenario may not start inside a zone, so the state puts UAV 1 there.)
    let w = custom(
        &[(500.0, 500.0), (560.0, 500.0)],
        &[(800.0, 500.0, 200.0, 1.0)],
        ", \"no_fly_zones\": [{\"x\": 605.0, \"y\": 500.0, \"radius\": 20.0}]",
    );
    let inside = [Vec2::new(500.0, 500.0), Vec2::new(600.0, 500.0)];
    let r = Convex::new(linear_config(1e-4)).solve(&w, &state(&w, &inside));
    assert_eq!(r.plan.fallback, None);
    assert_near(
        r.displacements[1],
        Vec2::new(-10.0, 0.0),
        1e-3,
        "pushed out",
    );
}

/// When the solver cannot be used the plan is hover, with the reason.
#[test]
fn convex_falls_back_to_hover_when_infeasible_or_out_of_time() {
    // Infeasible: UAV 1 at (659, 500), 159 m from the fixed sink, inside a zone centred at
    // (654, 500) with radius 20; it must move out along +x by min(21 - 5, 20 / 2) = 10 m, to at
    // least x = 669, 169 m from the sink > r_c = 160: no feasible displacement.
    let w = custom(
        &[(500.0, 500.0), (620.0, 500.0)],
        &[(800.0, 500.0, 200.0, 1.0)],
        ", \"no_fly_zones\": [{\"x\": 654.0, \"y\": 500.0, \"radius\": 20.0}]",
    );
    let inside = [Vec2::new(500.0, 500.0), Vec2::new(659.0, 500.0)];
    let r = Convex::default().solve(&w, &state(&w, &inside));
    eprintln!(
        "infeasible: status {:?}, fallback {:?}",
        r.status, r.plan.fallback
    );
    assert!(r.plan.fallback.is_some());
    assert_ne!(r.status, Some(skycover::planner::ConvexStatus::Solved));
    assert!(r.plan.commands.iter().all(|c| c.speed == 0.0));

    // Out of time: a time limit far below one iteration on N = 200.
    let w = World::new(Scenario::bundled("large-n200").unwrap());
    let cfg = ConvexConfig {
        time_limit_s: 1e-9,
        ..ConvexConfig::default()
    };
    let r = Convex::new(cfg).solve(&w, &state(&w, &w.scenario.start));
    assert_eq!(r.status, Some(skycover::planner::ConvexStatus::MaxTime));
    let reason = r.plan.fallback.expect("a fallback");
    assert!(reason.contains("MaxTime"), "{reason}");
    assert!(r.plan.commands.iter().all(|c| c.speed == 0.0));
    assert_eq!(r.plan.commands.len(), 200);
}

/// A disconnected UAV flies back toward the swarm at full speed.
#[test]
fn convex_disconnected_uav_rejoins() {
    let w = custom(
        &[(500.0, 500.0), (500.0, 600.0), (900.0, 600.0)],
        &[(100.0, 100.0, 100.0, 1.0)],
        "",
    );
    let mut positions = w.scenario.start.clone();
    assert_eq!(connected_count(&positions, 160.0, 0), 2);
    let mut rejoined = None;
    for t in 0..30 {
        let plan = Convex::default().plan(&w, &state(&w, &positions)).unwrap();
        assert_eq!(plan.fallback, None);
        positions = w.step(&positions, &plan.commands, 0).positions;
        if connected_count(&positions, 160.0, 0) == 3 {
            rejoined = Some(t);
            break;
        }
    }
    // 400 m to UAV 1, 160 m of it covered by r_c, 20 m a period (UAV 1 itself may drift).
    let t = rejoined.expect("UAV 2 never rejoined");
    assert!(t <= 20, "rejoined only after {t} periods");
}

/// A random connected start: each new UAV within 0.9 r_c of an earlier one, inside the area.
fn connected_start() -> impl Strategy<Value = Vec<Vec2>> {
    connected_start_within(0.9 * 160.0)
}

/// A random connected start: each new UAV within `link` of an earlier one, inside the area.
fn connected_start_within(link: f64) -> impl Strategy<Value = Vec<Vec2>> {
    (3usize..12, any::<u64>()).prop_map(move |(n, seed)| {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut pts = vec![Vec2::new(
            rng.random_range(100.0..900.0),
            rng.random_range(100.0..900.0),
        )];
        while pts.len() < n {
            let base = pts[rng.random_range(0..pts.len())];
            let r = rng.random_range(0.0..link);
            let a = rng.random_range(0.0..TAU);
            let p = base + Vec2::new(r * a.cos(), r * a.sin());
            if (0.0..=1000.0).contains(&p.x) && (0.0..=1000.0).contains(&p.y) {
                pts.push(p);
            }
        }
        pts
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn convex_random_connected_starts_stay_connected(start in connected_start()) {
        let base = Scenario::bundled("paper-n20").unwrap();
        let mut s = base.clone();
        s.start = start.clone();
        s.hub = start[0];
        let world = World::new(s);
        let n = start.len();
        prop_assert_eq!(connected_count(&start, 160.0, 0), n);
        let ep = run(&world, &Convex::default(), &start, 20);
        prop_assert_eq!(ep.min_connected, n);
        // Connected by the cones themselves, not by the verifier's hover fallback.
        prop_assert!(ep.fallbacks.is_empty(), "fallbacks: {:?}", ep.fallbacks);
        // Started within 144 m < r_plan = 150 m, it never needs a link beyond r_plan.
        prop_assert!(ep.max_bottleneck <= 150.0, "needed a {} m link", ep.max_bottleneck);
    }

    #[test]
    fn convex_restores_the_margin_from_loose_starts(start in connected_start_within(160.0)) {
        // Links anywhere up to r_c at the start (as after a noisy report): the swarm stays
        // connected, and within a few periods it needs no link beyond r_plan = 150 m.
        let mut s = Scenario::bundled("paper-n20").unwrap();
        s.start = start.clone();
        s.hub = start[0];
        let world = World::new(s);
        let n = start.len();
        let ep = run(&world, &Convex::default(), &start, 6);
        prop_assert_eq!(ep.min_connected, n);
        prop_assert!(
            bottleneck(&ep.final_positions) <= 150.0,
            "after 6 periods the swarm still needs a {} m link",
            bottleneck(&ep.final_positions)
        );
    }
}

fn check_commands(world: &World, planner: &dyn Planner, positions: &[Vec2]) {
    let v_max = world.scenario.v_max;
    let plan = planner.plan(world, &state(world, positions)).unwrap();
    assert_eq!(plan.commands.len(), positions.len(), "{}", planner.name());
    for c in &plan.commands {
        assert!(
            c.speed.is_finite() && (0.0..=v_max).contains(&c.speed),
            "{} speed {}",
            planner.name(),
            c.speed
        );
        assert!(
            c.heading.is_finite() && (0.0..TAU).contains(&c.heading),
            "{} heading {}",
            planner.name(),
            c.heading
        );
    }
}

#[test]
fn every_planner_gives_valid_commands() {
    assert_eq!(BUILT_IN, &["hover", "lloyd", "convex", "lawnmower"]);
    assert!(by_name("nope").is_none());
    for name in ["paper-n15", "paper-n20", "urban-nofly-n20"] {
        let world = World::new(Scenario::bundled(name).unwrap());
        for p in BUILT_IN {
            let planner = by_name(p).unwrap();
            assert_eq!(planner.name(), *p);
            // The start, and a few periods into the planner's own closed loop.
            let mut positions = world.scenario.start.clone();
            for _ in 0..5 {
                check_commands(&world, planner.as_ref(), &positions);
                let plan = planner.plan(&world, &state(&world, &positions)).unwrap();
                positions = world
                    .step(&positions, &plan.commands, world.scenario.sink)
                    .positions;
            }
        }
    }
    // Coincident UAVs and UAVs on the area's corners.
    let world = World::new(Scenario::bundled("paper-n20").unwrap());
    let mut positions = vec![Vec2::new(500.0, 500.0); 20];
    positions[1] = Vec2::new(0.0, 0.0);
    positions[2] = Vec2::new(1000.0, 1000.0);
    for p in BUILT_IN {
        check_commands(&world, by_name(p).unwrap().as_ref(), &positions);
    }
}

#[test]
fn every_planner_handles_n200() {
    let world = World::new(Scenario::bundled("large-n200").unwrap());
    let start = world.scenario.start.clone();
    assert_eq!(start.len(), 200);
    for p in BUILT_IN {
        let planner = by_name(p).unwrap();
        check_commands(&world, planner.as_ref(), &start);
    }
    let r = Convex::default().solve(&world, &state(&world, &start));
    assert_eq!(r.plan.fallback, None, "status {:?}", r.status);
    assert_eq!(r.tree_edges.len(), 199);
}

/// Lloyd's fixed point on a field symmetric about x = W/2 (and y = H/2): two equal Gaussians at
/// (250, 500) and (750, 500), sigma 120. With the sink free to move, two UAVs settle at the
/// interest-weighted centroids of the two half-planes x < 500 and x > 500, (x_c, 500) and
/// (1000 - x_c, 500), with x_c integrated here on a 1 m grid (the planner uses 10 m cells).
#[test]
fn lloyd_settles_at_half_plane_centroids() {
    let world = custom(
        &[(200.0, 300.0), (800.0, 700.0)],
        &[(250.0, 500.0, 120.0, 1.0), (750.0, 500.0, 120.0, 1.0)],
        ", \"sink_moves\": true",
    );
    let delta = |x: f64, y: f64| {
        let g = |cx: f64| (-((x - cx).powi(2) + (y - 500.0).powi(2)) / (2.0 * 120.0 * 120.0)).exp();
        g(250.0) + g(750.0)
    };
    let (mut m, mut mx, mut my) = (0.0, 0.0, 0.0);
    for iy in 0..1000 {
        for ix in 0..500 {
            let (x, y) = (ix as f64 + 0.5, iy as f64 + 0.5);
            let d = delta(x, y);
            m += d;
            mx += d * x;
            my += d * y;
        }
    }
    let left = Vec2::new(mx / m, my / m);
    let right = Vec2::new(1000.0 - left.x, left.y);
    assert!((left.y - 500.0).abs() < 1e-6);
    // The other Gaussian's tail pulls the left centroid east of 250.
    assert!(left.x > 250.0 && left.x < 300.0, "{left:?}");

    let mut positions = world.scenario.start.clone();
    for _ in 0..150 {
        let plan = Lloyd.plan(&world, &state(&world, &positions)).unwrap();
        positions = world.step(&positions, &plan.commands, 0).positions;
    }
    eprintln!(
        "lloyd: settled at {:?} and {:?}; integrated centroids {left:?}, {right:?}",
        positions[0], positions[1]
    );
    assert_near(positions[0], left, 0.5, "left UAV");
    assert_near(positions[1], right, 0.5, "right UAV");
    // And it stays there: the next commands are (almost) hover.
    let plan = Lloyd.plan(&world, &state(&world, &positions)).unwrap();
    assert!(
        plan.commands.iter().all(|c| c.speed < 0.5),
        "{:?}",
        plan.commands
    );
}

#[test]
fn lloyd_sink_hovers_and_massless_cells_hover() {
    let world = World::new(Scenario::bundled("paper-n20").unwrap());
    let plan = Lloyd
        .plan(&world, &state(&world, &world.scenario.start))
        .unwrap();
    assert_eq!(plan.commands[0].speed, 0.0, "the fixed sink hovers");
    assert!(plan.commands[1..].iter().any(|c| c.speed > 0.0));
    // A UAV that owns no grid cell hovers.
    let mut positions = world.scenario.start.clone();
    positions[5] = Vec2::new(1000.0, 1000.0);
    positions[6] = Vec2::new(1000.0, 1000.0); // coincident with 5: owns nothing (ties go to 5)
    let plan = Lloyd.plan(&world, &state(&world, &positions)).unwrap();
    assert_eq!(plan.commands[6].speed, 0.0);
    let hover = Hover.plan(&world, &state(&world, &positions)).unwrap();
    assert!(hover.commands.iter().all(|c| c.speed == 0.0));
}

/// Fly `planner` in closed loop for `periods` periods from `start`; every position, start first.
fn closed_loop(
    world: &World,
    planner: &dyn Planner,
    start: &[Vec2],
    periods: usize,
) -> Vec<Vec<Vec2>> {
    let mut positions = start.to_vec();
    let mut out = vec![positions.clone()];
    for _ in 0..periods {
        let plan = planner.plan(world, &state(world, &positions)).unwrap();
        positions = world
            .step(&positions, &plan.commands, world.scenario.sink)
            .positions;
        out.push(positions.clone());
    }
    out
}

/// One surveying UAV on a 640 m x 640 m area with r_s = 80 m: one strip 640 m wide, so
/// L = 2 ceil(640 / 320) = 4 lanes 160 m (= 2 r_s) apart at x = 80, 240, 400, 560, from y = 80 to
/// 560, and the way back at y = 40. The loop: 4 lanes x 480 m + 3 turns x 160 m + 40 + 480 + 40 m
/// back = 2960 m, flown at 20 m/s in 148 periods. Positions worked out by hand along it.
#[test]
fn lawnmower_flies_the_hand_computed_loop() {
    let world = custom(
        &[(320.0, 320.0), (80.0, 80.0)],
        &[(320.0, 320.0, 100.0, 1.0)],
        ", \"area\": {\"width\": 640, \"height\": 640}",
    );
    let start = world.scenario.start.clone();
    let path = closed_loop(&world, &skycover::planner::Lawnmower, &start, 148);
    for (t, x, y) in [
        (10, 80.0, 280.0),   // 200 m up lane 0
        (24, 80.0, 560.0),   // top of lane 0
        (32, 240.0, 560.0),  // top of lane 1 after the 160 m turn
        (56, 240.0, 80.0),   // bottom of lane 1
        (100, 560.0, 480.0), // s = 2000 m: 80 m down lane 3
        (122, 560.0, 40.0),  // bottom of lane 3 (s = 2400) and 40 m down
        (146, 80.0, 40.0),   // s = 2920: the end of the way back west
        (148, 80.0, 80.0),   // back at the start of the loop
    ] {
        assert_near(path[t][1], Vec2::new(x, y), 1e-6, &format!("period {t}"));
    }
    // The sink hovers.
    assert!(path.iter().all(|p| p[0] == Vec2::new(320.0, 320.0)));
}

/// Three surveyors (the sink hovers) on 1 km x 1 km: strips 333.3 m wide, each flown with
/// L = 2 ceil(333.3 / 320) = 4 lanes 83.3 m apart. Starting from the 10 m ring at the hub, each UAV
/// flies to its own strip and, once there, never leaves it; its lanes are at 41.7, 125, 208.3 and
/// 291.7 m into the strip.
#[test]
fn lawnmower_keeps_each_uav_in_its_strip() {
    let world = World::new(
        Scenario::from_json(
            r#"{"name": "t", "uav_count": 4, "field": [{"x": 500, "y": 500, "sigma": 100, "beta": 1}]}"#,
            "test",
        )
        .unwrap(),
    );
    let path = closed_loop(
        &world,
        &skycover::planner::Lawnmower,
        &world.scenario.start.clone(),
        400,
    );
    let w = 1000.0 / 3.0;
    let lanes: Vec<f64> = (0..4).map(|k| (k as f64 + 0.5) * w / 4.0).collect();
    for (strip, i) in [1usize, 2, 3].iter().enumerate() {
        let x_west = strip as f64 * w;
        // Within 40 periods (800 m) every UAV has reached its strip.
        for p in &path[40..] {
            let x = p[*i].x;
            assert!(
                x >= x_west - 1e-9 && x <= x_west + w + 1e-9,
                "UAV {i} left strip {strip}: x = {x}"
            );
        }
        // Where it flies north or south it does so on one of its lanes.
        let on_lane = path[40..]
            .windows(2)
            .filter(|q| (q[0][*i].x - q[1][*i].x).abs() < 1e-9)
            .all(|q| lanes.iter().any(|l| (q[0][*i].x - x_west - l).abs() < 1e-6));
        assert!(on_lane, "UAV {i} flew north-south off its lanes");
    }
}

/// Natural id order, by hand: digit runs compare as numbers, so `u2` comes before `u10`.
#[test]
fn ids_are_ordered_naturally() {
    let ids: Vec<String> = ["u10", "u2", "b", "u02", "a9", "a10", "u1"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let sorted: Vec<&str> = skycover::planner::id_order(&ids)
        .into_iter()
        .map(|i| ids[i].as_str())
        .collect();
    assert_eq!(sorted, ["a9", "a10", "b", "u1", "u02", "u2", "u10"]);
}

/// Every planner gives each UAV the same command whatever the order of the request's list:
/// paper-n20 from a jittered start with names that do not sort as they are listed, the list
/// shuffled five times (the sink named, so it moves in the list too).
#[test]
fn shuffling_the_request_list_changes_no_uavs_command() {
    use rand::seq::SliceRandom;
    use rand::{Rng, SeedableRng};
    use skycover::api::{plan_swarm, UavState};
    use skycover::planner::ddpg::{DdpgPolicy, BUNDLED_POLICIES};
    use skycover::planner::general::{GeneralPolicy, BUNDLED_GENERAL};
    let w = World::new(Scenario::bundled("paper-n20").unwrap());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let uavs: Vec<UavState> = w
        .scenario
        .start
        .iter()
        .enumerate()
        .map(|(i, p)| UavState {
            id: format!("uav-{}", (i * 7) % 20),
            x: p.x + rng.random_range(-5.0..5.0),
            y: p.y + rng.random_range(-5.0..5.0),
            sensed: None,
            accuracy_m: None,
            holds: false,
        })
        .collect();
    let sink = uavs[w.scenario.sink].id.clone();
    let paper = BUNDLED_POLICIES
        .iter()
        .find(|(n, _)| *n == "paper-n20")
        .unwrap()
        .1;
    let paper = DdpgPolicy::from_bytes("ddpg:paper-n20", paper).unwrap();
    let general = GeneralPolicy::from_bytes(BUNDLED_GENERAL.0, BUNDLED_GENERAL.1).unwrap();
    let planners: [(&dyn Planner, f64); 6] = [
        (&Hover, 0.0),
        (&Lloyd, 1e-9),
        (&skycover::planner::Lawnmower, 0.0),
        (&Convex::default(), 1e-4),
        // Sums over neighbours in another order: equal to a micrometre per second.
        (&general, 1e-5),
        (&paper, 0.0),
    ];
    for (planner, tol) in planners {
        let by_id = |list: &[UavState]| {
            let r = plan_swarm(&w, planner, list, Some(&sink)).unwrap().response;
            let mut m: Vec<(String, f64, f64)> = r
                .commands
                .iter()
                .map(|c| (c.id.clone(), c.speed, c.heading))
                .collect();
            m.sort_by(|a, b| a.0.cmp(&b.0));
            m
        };
        let want = by_id(&uavs);
        for _ in 0..5 {
            let mut shuffled = uavs.clone();
            shuffled.shuffle(&mut rng);
            for ((id, s, h), (id2, s2, h2)) in want.iter().zip(by_id(&shuffled)) {
                assert_eq!(*id, id2);
                // Headings compared on the circle.
                let dh = (h - h2).rem_euclid(TAU).min((h2 - h).rem_euclid(TAU));
                assert!(
                    (s - s2).abs() <= tol && (dh * s.max(s2)) <= tol.max(1e-12) * 20.0,
                    "{}: {id} got ({s2}, {h2}) after shuffling, ({s}, {h}) before",
                    planner.name()
                );
            }
        }
    }
}
