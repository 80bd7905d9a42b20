//! The core model against values worked out by hand or by a second, independent method.

use proptest::prelude::*;
use skycover::api::{evaluate, EvaluateRequest, UavCommand, UavState};
use skycover::model::connectivity::{radio_graph, reach, reach_in_graph};
use skycover::model::field::{InterestField, Rbf, Vec2};
use skycover::model::scenario::{Scenario, BUNDLED};
use skycover::model::swarm::Command;
use skycover::model::World;
use std::f64::consts::{FRAC_PI_2, PI};

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + b.abs())
}

#[test]
fn field_value_at_a_known_point() {
    // delta(p) = 0.8 exp(-||p - (0,0)||^2 / (2 * 100^2)) + 0.5 exp(-||p - (300,0)||^2 / (2 * 50^2))
    // at p = (100, 0): 0.8 exp(-10000/20000) + 0.5 exp(-40000/5000)
    //                = 0.8 * 0.6065306597 + 0.5 * 0.0003354626 = 0.4852245278 + 0.0001677313
    //                = 0.4853922591
    let field = InterestField::new(vec![
        Rbf {
            x: 0.0,
            y: 0.0,
            sigma: 100.0,
            beta: 0.8,
        },
        Rbf {
            x: 300.0,
            y: 0.0,
            sigma: 50.0,
            beta: 0.5,
        },
    ]);
    let v = field.value(Vec2::new(100.0, 0.0));
    assert!((v - 0.4853922591).abs() < 1e-9, "got {v}");
    // At a centre a lone Gaussian is worth beta.
    assert!((field.value(Vec2::new(0.0, 0.0)) - (0.8 + 0.5 * (-18.0f64).exp())).abs() < 1e-12);
    // d/dx at (100, 0) of the first term: -0.8 f (100 - 0) / 100^2 = -0.8 * 0.60653066 * 0.01
    //   = -0.0048522453; second term: -0.5 f2 (100 - 300) / 2500 = +0.5 * 0.00033546 * 0.08
    //   = +0.0000134185. Sum -0.0048388268; y-component 0.
    let g = field.gradient(Vec2::new(100.0, 0.0));
    assert!((g.x - (-0.0048388268)).abs() < 1e-9, "got {}", g.x);
    assert!(g.y.abs() < 1e-15);
}

#[test]
fn field_gradient_matches_central_differences() {
    let world = World::new(Scenario::bundled("paper-n20").unwrap());
    let field = &world.scenario.field;
    let h = 1e-3;
    for p in [
        Vec2::new(123.0, 456.0),
        Vec2::new(700.5, 20.25),
        Vec2::new(999.0, 999.0),
    ] {
        let g = field.gradient(p);
        let gx =
            (field.value(p + Vec2::new(h, 0.0)) - field.value(p - Vec2::new(h, 0.0))) / (2.0 * h);
        let gy =
            (field.value(p + Vec2::new(0.0, h)) - field.value(p - Vec2::new(0.0, h))) / (2.0 * h);
        assert!(
            (g.x - gx).abs() < 1e-9 && (g.y - gy).abs() < 1e-9,
            "{g:?} vs ({gx}, {gy})"
        );
    }
}

#[test]
fn dijkstra_on_a_hand_drawn_graph() {
    // r_c = 150. Positions and the links they make:
    //
    //        3 (100,100)
    //       /  |   \            0-1: 100   1-2: 100   1-3: 100
    //  0 (0,0)-1 (100,0)-2 (200,0)   0-3: 141.42   2-3: 141.42   0-2: 200 (no link)
    //                                4 at (900, 900): no link
    //
    // Shortest paths to the sink 0: 1 = 100 (1 hop); 2 = 0-1-2 = 200 (2 hops), shorter than
    // 0-3-2 = 282.84; 3 = direct 141.42 (1 hop), shorter than 0-1-3 = 200; 4 unreachable.
    let p = [
        Vec2::new(0.0, 0.0),
        Vec2::new(100.0, 0.0),
        Vec2::new(200.0, 0.0),
        Vec2::new(100.0, 100.0),
        Vec2::new(900.0, 900.0),
    ];
    let r = reach(&p, 150.0, 0);
    let expect = [
        (true, Some(0), Some(0.0)),
        (true, Some(1), Some(100.0)),
        (true, Some(2), Some(200.0)),
    ];
    for (i, (c, h, l)) in expect.iter().enumerate() {
        assert_eq!(r[i].connected, *c, "UAV {i}");
        assert_eq!(r[i].hops, *h, "UAV {i}");
        assert!((r[i].path_m.unwrap() - l.unwrap()).abs() < 1e-9, "UAV {i}");
    }
    assert!(r[3].connected && r[3].hops == Some(1));
    assert!((r[3].path_m.unwrap() - 20000f64.sqrt()).abs() < 1e-9);
    assert!(!r[4].connected && r[4].hops.is_none() && r[4].path_m.is_none());
    // From another sink the same graph gives other paths: from 2, UAV 0 is 200 m away in 2 hops.
    let r2 = reach(&p, 150.0, 2);
    assert_eq!(r2[0].hops, Some(2));
    assert!((r2[0].path_m.unwrap() - 200.0).abs() < 1e-9);
}

/// A small scenario for hand computation: one Gaussian at the centre, M = 2 samples a period.
fn three_uav_scenario() -> World {
    let text = r#"{
        "name": "three", "uav_count": 3, "f": 2, "tau": 1,
        "field": [{"x": 500, "y": 500, "sigma": 100, "beta": 1}],
        "no_fly_zones": [{"x": 500, "y": 750, "radius": 40}]
    }"#;
    World::new(Scenario::from_json(text, "three.json").unwrap())
}

#[test]
fn three_uav_reward_worked_by_hand() {
    // Sink u0 at the centre (500, 500), hovering (the sink never moves by default).
    // u1 at (600, 500) flies west at 10 m/s; samples at k/M of the path: (595, 500), (590, 500);
    //    ends at (590, 500).
    // u2 at (500, 700) flies north at 20 m/s; samples (500, 710), (500, 720); ends at (500, 720),
    //    inside the no-fly zone centred (500, 750) of radius 40 (30 m from its centre).
    //
    // delta(p) = exp(-d^2 / 20000), d the distance to (500, 500):
    //   phi0 = 2 * exp(0) = 2
    //   phi1 = exp(-95^2/20000) + exp(-90^2/20000) = exp(-0.45125) + exp(-0.405)
    //        = 0.6368316 + 0.6669768 = 1.3038084
    //   phi2 = exp(-210^2/20000) + exp(-220^2/20000) = exp(-2.205) + exp(-2.42)
    //        = 0.1102505 + 0.0889216 = 0.1991721
    //   I = 3.5029806
    // Distances after the move: d01 = 90, d02 = 220, d12 = sqrt(90^2 + 220^2) = 237.6972865.
    //   d_th = sqrt(3) * 80 = 138.5640646
    //   S = 2 * (0 + (220 - 138.5640646) + (237.6972865 - 138.5640646)) = 2 * 180.5691573
    //     = 361.1383145
    // Links (r_c = 160): only 0-1 (90 m); C = 2.
    // E = tau e0 v = 8 * 10 + 8 * 20 = 240 J (the sink hovers: 0 J). K = 1 (u2 in the zone).
    // r = 1 * 3.5029806 + 0.001 * 361.1383145 + 1 * 2 - 0.001 * 240 - 10 * 1 = -4.3758811
    let world = three_uav_scenario();
    let req = EvaluateRequest {
        uavs: vec![
            UavState {
                id: "u0".into(),
                x: 500.0,
                y: 500.0,
                sensed: None,
                accuracy_m: None,
                holds: false,
            },
            UavState {
                id: "u1".into(),
                x: 600.0,
                y: 500.0,
                sensed: None,
                accuracy_m: None,
                holds: false,
            },
            UavState {
                id: "u2".into(),
                x: 500.0,
                y: 700.0,
                sensed: None,
                accuracy_m: None,
                holds: false,
            },
        ],
        commands: Some(vec![
            UavCommand {
                id: "u2".into(),
                speed: 20.0,
                heading: FRAC_PI_2,
            },
            UavCommand {
                id: "u0".into(),
                speed: 5.0,
                heading: 0.0,
            }, // forced to hover
            UavCommand {
                id: "u1".into(),
                speed: 10.0,
                heading: PI,
            },
        ]),
        sink: None,
    };
    let r = evaluate(&world, &req).unwrap();
    let t = r.terms;
    assert!(close(t.interest, 3.5029806, 1e-7), "I = {}", t.interest);
    assert!(close(t.spread, 361.1383145, 1e-9), "S = {}", t.spread);
    assert_eq!(t.connected, 2.0);
    assert!(close(t.energy_j, 240.0, 1e-12), "E = {}", t.energy_j);
    assert_eq!(t.collisions, 1.0);
    assert!(close(r.reward, -4.3758811, 1e-7), "r = {}", r.reward);
    assert!(close(r.uavs[1].x, 590.0, 1e-12) && close(r.uavs[2].y, 720.0, 1e-12));
    assert!(close(r.uavs[1].sensed, 1.3038084, 1e-7));
    assert!(r.uavs[2].in_no_fly_zone && !r.uavs[2].connected && r.uavs[1].hops == Some(1));
    assert!(close(r.metrics.connected_fraction, 2.0 / 3.0, 1e-12));

    // The `coverage` mode on the same period: Q_c is the share of interest mass within r_s of
    // the connected UAVs u0 (500, 500) and u1 (590, 500); computed independently below by brute
    // force over the grid. r = 1 * N * Q_c + 1 * 2 - 0.001 * 240 - 10 * 1 with N = 3.
    let g = &world.grid;
    let (nx, ny) = g.dims();
    let (mut covered, mut total) = (0.0, 0.0);
    for iy in 0..ny {
        for ix in 0..nx {
            let q = g.centre(ix, iy);
            let d = world.scenario.field.value(q);
            total += d;
            if [Vec2::new(500.0, 500.0), Vec2::new(590.0, 500.0)]
                .iter()
                .any(|p| (p - q).norm() <= 80.0)
            {
                covered += d;
            }
        }
    }
    let q_c = covered / total;
    assert!(
        q_c > 0.2 && q_c < 0.9,
        "a 100 m Gaussian is mostly but not all within 80 m of two UAVs: {q_c}"
    );
    assert!(
        close(t.coverage_connected, q_c, 1e-12),
        "Q_c = {} vs {q_c}",
        t.coverage_connected
    );
    let w = skycover::model::reward::RewardWeights::default();
    let rc = t.reward(skycover::model::reward::RewardMode::Coverage, &w, 3);
    assert!(
        close(rc, 3.0 * q_c + 2.0 - 0.24 - 10.0, 1e-12),
        "coverage r = {rc}"
    );
}

#[test]
fn moves_are_clamped_to_the_area_and_sampled_inside_it() {
    // u1 at (990, 500) flies east at 20 m/s for 1 s: it would reach 1010, and is clamped to 1000.
    // Its M = 2 samples sit at (1000, 500) (the clamped half-way point 1000) and (1000, 500).
    let world = three_uav_scenario();
    let req = EvaluateRequest {
        uavs: vec![
            UavState {
                id: "s".into(),
                x: 500.0,
                y: 500.0,
                sensed: None,
                accuracy_m: None,
                holds: false,
            },
            UavState {
                id: "e".into(),
                x: 990.0,
                y: 500.0,
                sensed: None,
                accuracy_m: None,
                holds: false,
            },
        ],
        commands: Some(vec![
            UavCommand {
                id: "s".into(),
                speed: 0.0,
                heading: 0.0,
            },
            UavCommand {
                id: "e".into(),
                speed: 20.0,
                heading: 0.0,
            },
        ]),
        sink: None,
    };
    let r = evaluate(&world, &req).unwrap();
    assert_eq!(r.uavs[1].x, 1000.0);
    let edge = (-(500.0f64 * 500.0) / 20000.0).exp();
    assert!(close(r.uavs[1].sensed, 2.0 * edge, 1e-12));
    // Energy is charged on the commanded speed (Eq. 5), not the clamped distance.
    assert!(close(r.terms.energy_j, 160.0, 1e-12));
}

/// Brute force: every cell against every UAV.
fn brute_force_metrics(world: &World, positions: &[Vec2]) -> (f64, f64, f64) {
    let g = &world.grid;
    let (nx, ny) = g.dims();
    let (cw, ch) = g.cell_size();
    let r_s = world.scenario.r_s;
    let (mut mass, mut total, mut count, mut lloyd) = (0.0, 0.0, 0usize, 0.0);
    for iy in 0..ny {
        for ix in 0..nx {
            let q = Vec2::new((ix as f64 + 0.5) * cw, (iy as f64 + 0.5) * ch);
            let d = world.scenario.field.value(q);
            total += d;
            let nearest = positions
                .iter()
                .map(|p| (p - q).norm_squared())
                .fold(f64::INFINITY, f64::min);
            if nearest <= r_s * r_s {
                mass += d;
                count += 1;
            }
            lloyd += nearest * d * cw * ch;
        }
    }
    (mass / total, count as f64 / (nx * ny) as f64, lloyd)
}

#[test]
fn coverage_metrics_match_brute_force() {
    for name in ["paper-n20", "large-n200"] {
        let world = World::new(Scenario::bundled(name).unwrap());
        let s = &world.scenario;
        // Spread the swarm over the area on a deterministic pseudo-random pattern.
        let positions: Vec<Vec2> = (0..s.n())
            .map(|i| {
                let a = (i as f64 * 0.618034).fract();
                let b = (i as f64 * 0.414214 + 0.3).fract();
                Vec2::new(a * s.area.width, b * s.area.height)
            })
            .collect();
        let got = world.grid.coverage(&positions, s.r_s);
        let (ci, ca, lc) = brute_force_metrics(&world, &positions);
        assert!(
            close(got.coverage_interest, ci, 1e-12),
            "{name}: {} vs {ci}",
            got.coverage_interest
        );
        assert!(
            close(got.coverage_area, ca, 1e-12),
            "{name}: {} vs {ca}",
            got.coverage_area
        );
        assert!(
            close(got.lloyd_cost, lc, 1e-9),
            "{name}: {} vs {lc}",
            got.lloyd_cost
        );
        // The start cluster too (all UAVs in one bucket: the worst case for the bucket search).
        let got = world.grid.coverage(&s.start, s.r_s);
        let (ci, ca, lc) = brute_force_metrics(&world, &s.start);
        assert!(close(got.coverage_interest, ci, 1e-12) && close(got.coverage_area, ca, 1e-12));
        assert!(
            close(got.lloyd_cost, lc, 1e-9),
            "{name} start: {} vs {lc}",
            got.lloyd_cost
        );
    }
}

/// The metrics and the Voronoi centroids summed run by run give, bit for bit, the sums of a
/// visit per cell in row-major order (`CoverageGrid::for_each_nearest`): the same additions
/// in the same order. Swarms with UAVs sharing a column, a duplicate position and UAVs on cell
/// centres (ties between parabolas) included.
#[test]
fn run_sums_equal_per_cell_sums_bit_for_bit() {
    for name in ["paper-n20", "large-n200"] {
        let world = World::new(Scenario::bundled(name).unwrap());
        let s = &world.scenario;
        let g = &world.grid;
        let (nx, _) = g.dims();
        let (cw, ch) = g.cell_size();
        let spread: Vec<Vec2> = (0..s.n())
            .map(|i| {
                let a = (i as f64 * 0.618034).fract();
                let b = (i as f64 * 0.414214 + 0.3).fract();
                Vec2::new(a * s.area.width, b * s.area.height)
            })
            .collect();
        let mut columns = spread.clone();
        for i in 1..s.n() / 3 {
            columns[i].x = columns[0].x;
        }
        columns[s.n() - 1] = columns[1];
        let centres: Vec<Vec2> = spread
            .iter()
            .map(|p| Vec2::new((p.x / cw).floor() * cw + 0.5 * cw, (p.y / ch).floor() * ch))
            .collect();
        for positions in [&s.start, &spread, &columns, &centres] {
            let r2 = s.r_s * s.r_s;
            let (mut mass, mut count, mut h) = (0.0, 0usize, 0.0);
            let n = positions.len();
            let (mut m, mut moment) = (vec![0.0; n], vec![Vec2::zeros(); n]);
            g.for_each_nearest(positions, |cell, owner, d2| {
                let d = g.density()[cell];
                h += d2 * d;
                if d2 <= r2 {
                    mass += d;
                    count += 1;
                }
                m[owner] += d;
                moment[owner] += g.centre(cell % nx, cell / nx) * d;
            });
            let got = g.coverage(positions, s.r_s);
            let total = g.total_mass();
            assert_eq!(got.coverage_interest, (mass / total).min(1.0), "{name}");
            assert_eq!(got.coverage_area, count as f64 / g.density().len() as f64);
            assert_eq!(got.lloyd_cost, h * cw * ch, "{name}");
            let cells = g.cell_centroids_and_masses(positions);
            for (i, (c, mi)) in cells.iter().enumerate() {
                assert_eq!(mi.to_bits(), m[i].to_bits(), "{name} UAV {i}");
                assert_eq!(*c, (m[i] > 0.0).then(|| moment[i] / m[i]), "{name} UAV {i}");
            }
        }
    }
}

#[test]
fn one_uav_coverage_by_hand() {
    // A 100 m x 100 m area in 10 m cells, one UAV at (50, 50) with r_s = 20: cell centres
    // (45|55, 45|55) are 7.07 m away, (35|65, 45|55) and (45|55, 35|65) 15.8 m, (35|65, 35|65)
    // 21.2 m (outside). Covered: 4 + 8 = 12 of 100 cells.
    let text = r#"{"uav_count": 1, "area": {"width": 100, "height": 100}, "r_s": 20,
                   "field": [{"x": 50, "y": 50, "sigma": 1000, "beta": 1}]}"#;
    let world = World::new(Scenario::from_json(text, "one").unwrap());
    let g = world.grid.coverage(&[Vec2::new(50.0, 50.0)], 20.0);
    assert!(
        (g.coverage_area - 0.12).abs() < 1e-12,
        "{}",
        g.coverage_area
    );
}

#[test]
fn every_bundled_scenario_loads_and_round_trips() {
    for (name, text) in BUNDLED {
        let s = Scenario::from_json(text, name).unwrap();
        assert_eq!(&s.name, name);
        let printed = serde_json::to_string(&s.to_file()).unwrap();
        let again = Scenario::from_json(&printed, name).unwrap();
        assert_eq!(s, again, "{name} does not round-trip");
    }
    let d = Scenario::embedded_default();
    assert_eq!((d.name.as_str(), d.n()), ("paper-n20", 20));
    // docs/model.md's defaults and start ring.
    let s = Scenario::bundled("paper-n15").unwrap();
    assert_eq!(
        (s.r_s, s.r_c, s.e0, s.tau, s.v_max, s.f, s.episode_length),
        (80.0, 160.0, 8.0, 1.0, 20.0, 4.0, 200)
    );
    assert_eq!(s.field.bases().len(), 10);
    assert_eq!(s.start[0], Vec2::new(500.0, 500.0));
    // UAV j = 1..N-1 at hub + 10 (cos, sin)(2 pi (j - 1) / (N - 1)); j = 8 of 14 is at angle 2 pi 7/14 = pi.
    assert!((s.start[8] - Vec2::new(490.0, 500.0)).norm() < 1e-9);
    let big = Scenario::bundled("large-n200").unwrap();
    assert_eq!(big.n(), 200);
    assert!(!Scenario::bundled("urban-nofly-n20")
        .unwrap()
        .no_fly_zones
        .is_empty());
}

/// A base scenario text to break field by field.
const BASE: &str =
    r#"{"name": "t", "uav_count": 3, "field": [{"x": 1, "y": 2, "sigma": 50, "beta": 1}]}"#;

fn with(key: &str, value: serde_json::Value) -> String {
    let mut v: serde_json::Value = serde_json::from_str(BASE).unwrap();
    let mut cur = &mut v;
    let parts: Vec<&str> = key.split('.').collect();
    for p in &parts[..parts.len() - 1] {
        cur = cur
            .as_object_mut()
            .unwrap()
            .entry(p.to_string())
            .or_insert(serde_json::json!({}));
    }
    cur[parts[parts.len() - 1]] = value;
    v.to_string()
}

#[test]
fn every_scenario_validation_error_names_file_field_and_expectation() {
    use serde_json::json;
    let cases: Vec<(String, &str, &str)> = vec![
        (
            r#"{"uav_count": 3, "field": [], "bogus": 1}"#.into(),
            "bogus",
            "unknown field `bogus`",
        ),
        (
            with("area.depth", json!(3)),
            "area.depth",
            "unknown field `depth`",
        ),
        (
            r#"{"uav_count": 3, "field": [{"x":1,"y":2,"sigma":5,"beta":1,"z":0}]}"#.into(),
            "field[0].z",
            "unknown field `z`",
        ),
        ("{not json".into(), "", "key must be a string"),
        (with("r_s", json!("80")), "r_s", "invalid type"),
        (with("name", json!("bad name!")), "name", "1-64 characters"),
        (
            with("area", json!({"width": -1.0, "height": 1000})),
            "area.width",
            "> 0",
        ),
        (
            with("area.width", json!(5)),
            "area",
            "missing field `height`",
        ),
        (
            with("area", json!({"width": 1000, "height": 0})),
            "area.height",
            "> 0",
        ),
        (with("r_s", json!(0)), "r_s", "> 0 (m)"),
        (with("r_c", json!(-5)), "r_c", "> 0 (m)"),
        (with("e0", json!(-1)), "e0", ">= 0 (J/m)"),
        (with("tau", json!(0)), "tau", "> 0 (s)"),
        (with("v_max", json!(-1)), "v_max", "> 0 (m/s)"),
        (with("f", json!(0.1)), "f", "round to between 1 and 10000"),
        (with("episode_length", json!(0)), "episode_length", "1..="),
        (
            with("field", json!([])),
            "field",
            "1..=10000 basis functions",
        ),
        (r#"{"uav_count": 3}"#.into(), "field", "missing"),
        (
            with("field", json!([{"x": 1, "y": 2, "sigma": 0, "beta": 1}])),
            "field[0].sigma",
            "sigma must be",
        ),
        (
            with("field", json!([{"x": 1, "y": 2, "sigma": 1, "beta": -1}])),
            "field[0].beta",
            "beta must be",
        ),
        (
            with("field", json!([{"x": 1, "y": 2, "sigma": 1}])),
            "field[0]",
            "missing field `beta`",
        ),
        (
            with("no_fly_zones", json!([{"x": 1, "y": 2, "radius": 0}])),
            "no_fly_zones[0].radius",
            "radius must be",
        ),
        (
            with("no_fly_zones", json!([{"x": 500, "y": 500, "radius": 50}])),
            "start.ring.radius",
            "inside no_fly_zones[0]",
        ),
        (
            with("reward.w_spread", json!(-0.1)),
            "reward.w_spread",
            "weight >= 0",
        ),
        (
            with("reward.mode", json!("greedy")),
            "reward.mode",
            "unknown variant `greedy`",
        ),
        (
            with("metrics.cell", json!(0)),
            "metrics.cell",
            "cell must be",
        ),
        (
            with("metrics.cell", json!(0.1)),
            "metrics.cell",
            "use a larger cell",
        ),
        (with("uav_count", json!(0)), "uav_count", "1..=1000"),
        (with("uav_count", json!(5000)), "uav_count", "1..=1000"),
        (
            r#"{"field": [{"x":1,"y":2,"sigma":5,"beta":1}]}"#.into(),
            "uav_count",
            "missing",
        ),
        (with("sink", json!(3)), "sink", "0..3"),
        (
            with("hub", json!({"x": 2000, "y": 10})),
            "hub",
            "outside the area",
        ),
        (
            with("start", json!({"ring": {"radius": 600}})),
            "start.ring.radius",
            "outside the area",
        ),
        (
            with("start", json!({"grid": {"spacing": 0}})),
            "start.grid.spacing",
            "spacing must be",
        ),
        (
            with(
                "start",
                json!({"positions": [{"x": 1, "y": 1}, {"x": 2, "y": 1}]}),
            ),
            "uav_count",
            "lists 2 positions",
        ),
        (
            with(
                "start",
                json!({"positions": [{"x": 1, "y": 1}, {"x": 2, "y": 1}, {"x": 1200, "y": 1}]}),
            ),
            "start.positions[2]",
            "outside the area",
        ),
        (
            r#"{"uav_count": 2, "hub": {"x": 5, "y": 5}, "start": {"positions": [{"x": 1, "y": 1}, {"x": 2, "y": 1}]}, "field": [{"x":1,"y":2,"sigma":5,"beta":1}]}"#.into(),
            "hub",
            "must agree",
        ),
        (
            with("start", json!({"spiral": {}})),
            "start",
            "unknown variant `spiral`",
        ),
        (
            with("r_s", json!(12345)).replace("12345", "1e400"),
            "r_s",
            "number out of range",
        ),
    ];
    for (text, path, needle) in cases {
        let e = Scenario::from_json(&text, "bad.json").expect_err(&text);
        assert_eq!(e.source_name, "bad.json");
        assert_eq!(e.path, path, "path for {text}: {e}");
        assert!(
            e.message.contains(needle),
            "message for {text}: {e} (wanted {needle:?})"
        );
        let shown = e.to_string();
        assert!(shown.starts_with("bad.json: "), "{shown}");
        if !path.is_empty() {
            assert!(shown.contains(&format!("field `{path}`")), "{shown}");
        }
    }
    // A tiny value that JSON rounds to zero is caught by the range check, not accepted.
    let e = Scenario::from_json(&with("r_s", json!(12345)).replace("12345", "1e-400"), "x")
        .unwrap_err();
    assert_eq!(e.path, "r_s");
}

#[test]
fn evaluate_rejects_bad_requests_with_the_field_named() {
    let world = World::new(Scenario::embedded_default());
    let ok = || EvaluateRequest {
        uavs: vec![
            UavState {
                id: "a".into(),
                x: 500.0,
                y: 500.0,
                sensed: None,
                accuracy_m: None,
                holds: false,
            },
            UavState {
                id: "b".into(),
                x: 510.0,
                y: 500.0,
                sensed: Some(1.0),
                accuracy_m: None,
                holds: false,
            },
        ],
        commands: Some(vec![
            UavCommand {
                id: "a".into(),
                speed: 0.0,
                heading: 0.0,
            },
            UavCommand {
                id: "b".into(),
                speed: 1.0,
                heading: 1.0,
            },
        ]),
        sink: None,
    };
    assert!(evaluate(&world, &ok()).is_ok());
    type Mutation = Box<dyn Fn(&mut EvaluateRequest)>;
    let cases: Vec<(Mutation, &str, &str)> = vec![
        (Box::new(|r| r.uavs.clear()), "swarm_size", "uavs"),
        (
            Box::new(|r| r.uavs[1].id = "a".into()),
            "duplicate_id",
            "uavs[1].id",
        ),
        (
            Box::new(|r| r.uavs[1].id = String::new()),
            "invalid_value",
            "uavs[1].id",
        ),
        (
            Box::new(|r| r.uavs[0].x = f64::NAN),
            "invalid_value",
            "uavs[0].x",
        ),
        (
            Box::new(|r| r.uavs[0].y = f64::INFINITY),
            "invalid_value",
            "uavs[0].y",
        ),
        (
            Box::new(|r| r.uavs[1].x = -23.0), // beyond the 20 m tolerance
            "invalid_value",
            "uavs[1].x",
        ),
        (
            Box::new(|r| r.uavs[1].y = 1020.5),
            "invalid_value",
            "uavs[1].y",
        ),
        (
            Box::new(|r| r.uavs[1].sensed = Some(-1.0)),
            "invalid_value",
            "uavs[1].sensed",
        ),
        (
            Box::new(|r| r.commands.as_mut().unwrap()[1].speed = 20.5),
            "invalid_value",
            "commands[1].speed",
        ),
        (
            Box::new(|r| r.commands.as_mut().unwrap()[1].speed = -0.1),
            "invalid_value",
            "commands[1].speed",
        ),
        (
            Box::new(|r| r.commands.as_mut().unwrap()[1].heading = -0.1),
            "invalid_value",
            "commands[1].heading",
        ),
        (
            Box::new(|r| r.commands.as_mut().unwrap()[1].heading = 7.0),
            "invalid_value",
            "commands[1].heading",
        ),
        (
            Box::new(|r| r.commands.as_mut().unwrap()[1].id = "zz".into()),
            "unknown_id",
            "commands[1].id",
        ),
        (
            Box::new(|r| r.commands.as_mut().unwrap()[1].id = "a".into()),
            "duplicate_id",
            "commands[1].id",
        ),
        (
            Box::new(|r| {
                r.commands.as_mut().unwrap().pop();
            }),
            "missing_id",
            "commands",
        ),
        (
            Box::new(|r| r.sink = Some("nobody".into())),
            "unknown_id",
            "sink",
        ),
        (
            Box::new(|r| {
                r.uavs = (0..1001)
                    .map(|i| UavState {
                        id: format!("u{i}"),
                        x: 1.0,
                        y: 1.0,
                        sensed: None,
                        accuracy_m: None,
                        holds: false,
                    })
                    .collect()
            }),
            "swarm_size",
            "uavs",
        ),
    ];
    for (i, (mutate, code, field)) in cases.iter().enumerate() {
        let mut r = ok();
        mutate(&mut r);
        let e = evaluate(&world, &r).expect_err(&format!("case {i}"));
        assert_eq!(
            (e.code, e.field.as_deref()),
            (*code, Some(*field)),
            "case {i}: {}",
            e.message
        );
        assert!(!e.message.is_empty());
    }
}

#[test]
fn evaluate_cli_reads_stdin_and_reports_errors() {
    use std::io::Write;
    use std::process::{Command as Proc, Stdio};
    let run = |body: &str, args: &[&str]| {
        let mut child = Proc::new(env!("CARGO_BIN_EXE_skycover"))
            .args(["evaluate"])
            .args(args)
            .args(["--input", "-"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // The CLI may exit (bad scenario) before reading its input: a broken pipe is fine.
        let _ = child.stdin.take().unwrap().write_all(body.as_bytes());
        child.wait_with_output().unwrap()
    };
    let out = run(
        r#"{"uavs":[{"id":"u0","x":500,"y":500},{"id":"u1","x":600,"y":500}]}"#,
        &["paper-n15"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["scenario"], "paper-n15");
    assert_eq!(v["terms"]["energy_j"], 0.0); // no commands: everybody hovers
    assert_eq!(v["uavs"][1]["x"], 600.0);
    for k in [
        "coverage_interest",
        "coverage_area",
        "connected_fraction",
        "lloyd_cost",
        "energy_j",
        "collisions",
    ] {
        assert!(v["metrics"][k].is_number(), "{k}");
    }
    let out = run(r#"{"uavs":[{"id":"u0","x":500,"y":500,"z":1}]}"#, &[]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("unknown field `z`") && err.contains("uavs[0]"),
        "{err}"
    );
    let out = run("{}", &["no-such-scenario"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown scenario \"no-such-scenario\""));
}

/// A swarm state inside the paper area and commands within bounds.
type Pairs = Vec<(f64, f64)>;

fn swarm_and_commands() -> impl Strategy<Value = (Pairs, Pairs)> {
    (1usize..25).prop_flat_map(|n| {
        (
            prop::collection::vec((0.0..=1000.0f64, 0.0..=1000.0f64), n),
            prop::collection::vec((0.0..=20.0f64, 0.0..std::f64::consts::TAU), n),
        )
    })
}

/// Swarms for comparing the two shortest-path searches: scattered, or snapped to a lattice whose
/// spacing divides r_c (many equal-cost paths, links exactly r_c long, UAVs sharing a point), with
/// some UAVs far outside radio range.
fn swarm_for_search() -> impl Strategy<Value = (Pairs, f64, usize)> {
    (
        1usize..40,
        prop::bool::ANY,
        prop::sample::select(vec![50.0, 100.0, 150.0]),
    )
        .prop_flat_map(|(n, lattice, r_c)| {
            let step = r_c / 2.0;
            (
                prop::collection::vec((0.0..=400.0f64, 0.0..=400.0f64, 0u8..10), n).prop_map(
                    move |pts| {
                        pts.into_iter()
                            .map(|(x, y, far)| {
                                let (x, y) = if lattice {
                                    ((x / step).round() * step, (y / step).round() * step)
                                } else {
                                    (x, y)
                                };
                                // One UAV in ten is out of everyone's range.
                                if far == 0 {
                                    (x + 5000.0, y)
                                } else {
                                    (x, y)
                                }
                            })
                            .collect::<Pairs>()
                    },
                ),
                Just(r_c),
                0..n,
            )
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn field_value_is_the_plain_sum_bit_for_bit(
        bases in prop::collection::vec(
            (0.0..3000.0f64, 0.0..3000.0f64, 1.0..400.0f64, prop::sample::select(vec![1e-300, 1e-12, 0.01, 1.0, 7.5, 1e6, -3.0])),
            1..40,
        ),
        points in prop::collection::vec((-100.0..3100.0f64, -100.0..3100.0f64), 1..20),
    ) {
        // value() skips terms too small to change the sum; it must give the float the plain
        // sum of every term gives, on fields mixing huge, tiny and negative weights.
        let field = InterestField::new(
            bases.iter().map(|&(x, y, sigma, beta)| Rbf { x, y, sigma, beta }).collect(),
        );
        for &(x, y) in &points {
            let p = Vec2::new(x, y);
            let plain: f64 = field
                .bases()
                .iter()
                .map(|b| {
                    let (dx, dy) = (p.x - b.x, p.y - b.y);
                    b.beta * (-(dx * dx + dy * dy) / (2.0 * b.sigma * b.sigma)).exp()
                })
                .sum();
            prop_assert_eq!(field.value(p).to_bits(), plain.to_bits(), "at {:?}", p);
        }
    }

    #[test]
    fn reach_is_petgraphs_dijkstra_bit_for_bit((pos, r_c, sink) in swarm_for_search()) {
        // reach() is a hand-rolled search that must settle ties in petgraph's order: every path
        // length must be the same float, not merely close.
        let positions: Vec<Vec2> = pos.iter().map(|(x, y)| Vec2::new(*x, *y)).collect();
        let fast = reach(&positions, r_c, sink);
        let graph = reach_in_graph(&radio_graph(&positions, r_c), sink);
        prop_assert_eq!(fast.len(), graph.len());
        for (i, (a, b)) in fast.iter().zip(&graph).enumerate() {
            prop_assert_eq!(a.connected, b.connected, "UAV {}", i);
            prop_assert_eq!(a.hops, b.hops, "UAV {}", i);
            prop_assert_eq!(a.path_m.map(f64::to_bits), b.path_m.map(f64::to_bits), "UAV {}", i);
        }
    }

    #[test]
    fn invariants_of_one_period((pos, cmd) in swarm_and_commands()) {
        let world = World::new(Scenario::embedded_default());
        let s = &world.scenario;
        let positions: Vec<Vec2> = pos.iter().map(|(x, y)| Vec2::new(*x, *y)).collect();
        let commands: Vec<Command> = cmd.iter().map(|(v, h)| Command { speed: *v, heading: *h }).collect();
        let moved = world.step(&positions, &commands, 0);
        let a = world.assess(&moved, 0, true);
        let m = a.metrics.unwrap();
        for p in &moved.positions {
            prop_assert!(s.area.contains(*p), "{p:?} left the area");
        }
        prop_assert!(a.terms.connected >= 1.0 && a.terms.connected <= positions.len() as f64);
        for v in [m.coverage_interest, m.coverage_area, m.connected_fraction] {
            prop_assert!((0.0..=1.0).contains(&v), "{v}");
        }
        prop_assert!(m.lloyd_cost >= 0.0 && m.lloyd_cost.is_finite() && a.reward.is_finite());
        // Energy is linear in speed: doubling every (halved) speed doubles E.
        let half: Vec<Command> = commands.iter().map(|c| Command { speed: c.speed / 2.0, heading: c.heading }).collect();
        let e_half: f64 = world.step(&positions, &half, 0).energy_j.iter().sum();
        prop_assert!((2.0 * e_half - a.terms.energy_j).abs() <= 1e-9 * (1.0 + a.terms.energy_j));
        // The sink (index 0) holds its position and costs nothing.
        prop_assert_eq!(moved.positions[0], positions[0]);
        prop_assert_eq!(moved.energy_j[0], 0.0);
        // A hovering swarm does not move, spends nothing and senses M samples where it is.
        let still = world.step(&positions, &vec![Command::HOVER; positions.len()], 0);
        prop_assert_eq!(&still.positions, &positions);
        prop_assert_eq!(still.energy_j.iter().sum::<f64>(), 0.0);
        for (p, phi) in positions.iter().zip(&still.sensed) {
            prop_assert!((phi - 4.0 * s.field.value(*p)).abs() < 1e-12);
        }
    }
}
