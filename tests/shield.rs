//! The connectivity shield: a UAV connected before a period stays connected after it, and safe
//! commands pass through untouched.

use proptest::prelude::*;
use skycover::model::connectivity::reach;
use skycover::model::field::Vec2;
use skycover::model::scenario::Scenario;
use skycover::model::shield::shield;
use skycover::model::swarm::Command;
use skycover::model::World;
use std::f64::consts::PI;

fn world() -> World {
    World::new(Scenario::embedded_default())
}

#[test]
fn a_uav_flying_out_of_range_is_slowed_to_the_edge() {
    // Sink at (500, 500), u1 150 m east. r_c = 160. u1 commanded east at 20 m/s would end 170 m
    // away; halved once (10 m/s) it ends exactly 160 m away, which is still a link (d <= r_c).
    let w = world();
    let p = [Vec2::new(500.0, 500.0), Vec2::new(650.0, 500.0)];
    let c = [
        Command::HOVER,
        Command {
            speed: 20.0,
            heading: 0.0,
        },
    ];
    let (out, report) = shield(&w, &p, &c, 0);
    assert_eq!(out[1].speed, 10.0);
    assert_eq!(out[1].heading, 0.0);
    assert!(!report.global);
    // Flying back toward the sink is safe and passes unchanged.
    let c = [
        Command::HOVER,
        Command {
            speed: 20.0,
            heading: PI,
        },
    ];
    let (out, report) = shield(&w, &p, &c, 0);
    assert_eq!(out[1], c[1]);
    assert_eq!(report.slowed, 0);
}

#[test]
fn a_disconnected_uav_may_fly_anywhere() {
    // u1 is 400 m away (no link before the move): the shield has nothing to keep.
    let w = world();
    let p = [Vec2::new(500.0, 500.0), Vec2::new(900.0, 500.0)];
    let c = [
        Command::HOVER,
        Command {
            speed: 20.0,
            heading: 0.0,
        },
    ];
    assert_eq!(shield(&w, &p, &c, 0).0, c.to_vec());
}

/// A connected swarm grown as a random tree (each UAV within 0.95 r_c of an earlier one).
fn connected_swarm() -> impl Strategy<Value = (Vec<Vec2>, Vec<Command>)> {
    (2usize..25).prop_flat_map(|n| {
        (
            prop::collection::vec(
                (0usize..1000, 0.0..(0.95 * 160.0f64), 0.0..(2.0 * PI)),
                n - 1,
            ),
            prop::collection::vec((0.0..=20.0f64, 0.0..(2.0 * PI)), n),
        )
            .prop_map(|(growth, cmds)| {
                let mut p = vec![Vec2::new(500.0, 500.0)];
                for (parent, r, a) in growth {
                    let base = p[parent % p.len()];
                    let q = base + r * Vec2::new(a.cos(), a.sin());
                    p.push(Vec2::new(q.x.clamp(0.0, 1000.0), q.y.clamp(0.0, 1000.0)));
                }
                let c = cmds
                    .into_iter()
                    .map(|(speed, heading)| Command { speed, heading })
                    .collect();
                (p, c)
            })
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn connected_uavs_stay_connected((p, c) in connected_swarm()) {
        let w = world();
        let before = reach(&p, w.scenario.r_c, 0);
        let (out, _) = shield(&w, &p, &c, 0);
        let moved = w.step(&p, &out, 0);
        let after = reach(&moved.positions, w.scenario.r_c, 0);
        for i in 0..p.len() {
            prop_assert!(!before[i].connected || after[i].connected, "UAV {i} was cut off");
            // Only speeds change, never upward, and headings are kept.
            prop_assert!(out[i].speed <= c[i].speed && out[i].speed >= 0.0);
            prop_assert_eq!(out[i].heading, c[i].heading);
        }
    }
}
