//! The connectivity shield: a UAV connected before a period stays connected after it, and safe
//! commands pass through untouched.

use proptest::prelude::*;
use skycover::model::connectivity::reach;
use skycover::model::field::Vec2;
use skycover::model::recovery::classify;
use skycover::model::scenario::Scenario;
use skycover::model::shield::{protect, shield};
use skycover::model::swarm::Command;
use skycover::model::World;
use std::f64::consts::PI;

/// The embedded default scenario (r_c = 160 m, the default link margin of 10 m).
fn world() -> World {
    World::new(Scenario::embedded_default())
}

/// The same with no link margin: links may be planned up to r_c itself.
fn world_without_margin() -> World {
    let mut s = Scenario::embedded_default();
    s.link_margin = 0.0;
    World::new(s)
}

#[test]
fn a_uav_flying_out_of_range_is_slowed_to_the_edge() {
    // Sink at (500, 500), u1 150 m east. r_c = 160, no margin. u1 commanded east at 20 m/s would
    // end 170 m away; halved once (10 m/s) it ends exactly 160 m away, which is still a link
    // (d <= r_c).
    let w = world_without_margin();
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
fn a_uav_flying_out_of_the_margin_is_slowed_to_its_edge() {
    // With the default 10 m margin the edge is r_plan = 150 m: u1 140 m east, commanded east at
    // 20 m/s, would end 160 m away (a link, but outside the margin); halved once it ends exactly
    // 150 m away.
    let w = world();
    assert_eq!(w.scenario.link_margin, 10.0);
    let p = [Vec2::new(500.0, 500.0), Vec2::new(640.0, 500.0)];
    let c = [
        Command::HOVER,
        Command {
            speed: 20.0,
            heading: 0.0,
        },
    ];
    let (out, report) = shield(&w, &p, &c, 0);
    assert_eq!(out[1].speed, 10.0);
    assert!(!report.global);
    // A UAV already in the margin (155 m): the repair alone lets it get no looser (east at any
    // speed lengthens its only link, so it hovers) and lets it hover there; the shield also
    // recovers it, west to r_plan - link_margin / 20 = 149.5 m (5.5 m/s), whatever the policy
    // wanted. Flying back toward the sink passes the repair unchanged.
    let p = [Vec2::new(500.0, 500.0), Vec2::new(655.0, 500.0)];
    let (out, _) = protect(&w, &p, &c, 0);
    assert_eq!(out[1].speed, 0.0);
    let west = [
        Command::HOVER,
        Command {
            speed: 3.0,
            heading: PI,
        },
    ];
    assert_eq!(protect(&w, &p, &west, 0).0, west.to_vec());
    let hover = [Command::HOVER, Command::HOVER];
    assert_eq!(protect(&w, &p, &hover, 0).0, hover.to_vec());
    for wanted in [c, hover] {
        let (out, report) = shield(&w, &p, &wanted, 0);
        assert!((out[1].speed - 5.5).abs() < 1e-12 && (out[1].heading - PI).abs() < 1e-12);
        assert_eq!(report.recovering, 1);
    }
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
    assert_eq!(protect(&w, &p, &c, 0).0, c.to_vec());
    // The shield itself also recovers it: back west toward the sink at full speed.
    let (out, report) = shield(&w, &p, &c, 0);
    assert_eq!((out[1].speed, out[1].heading), (20.0, PI));
    assert_eq!(report.recovering, 1);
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
    fn connected_uavs_stay_connected(
        (p, c) in connected_swarm(),
        jitter in prop::collection::vec((0.0..=1.0f64, 0.0..(2.0 * PI)), 25),
    ) {
        let w = world();
        let (r_c, margin) = (w.scenario.r_c, w.scenario.link_margin);
        let r_plan = r_c - margin;
        let before = reach(&p, r_c, 0);
        let before_plan = reach(&p, r_plan, 0);
        let recovering: Vec<usize> = classify(&w, &p, 0).iter().map(|r| r.uav).collect();
        let (out, _) = shield(&w, &p, &c, 0);
        let (repaired, _) = protect(&w, &p, &c, 0);
        let moved = w.step(&p, &out, 0);
        let after = reach(&moved.positions, r_c, 0);
        let after_plan = reach(&moved.positions, r_plan, 0);
        // Where the UAVs really are: each up to margin / 2 off the predicted position, so no link
        // changes by more than the margin.
        let truth: Vec<Vec2> = moved
            .positions
            .iter()
            .zip(&jitter)
            .map(|(q, (f, a))| q + (0.5 * margin * f) * Vec2::new(a.cos(), a.sin()))
            .collect();
        let after_truth = reach(&truth, r_c, 0);
        for i in 0..p.len() {
            prop_assert!(!before[i].connected || after[i].connected, "UAV {i} was cut off");
            prop_assert!(
                !before_plan[i].connected || after_plan[i].connected,
                "UAV {i} left the margin"
            );
            prop_assert!(
                !after_plan[i].connected || after_truth[i].connected,
                "UAV {i} was cut off by an error smaller than the margin"
            );
            // The repair alone only lowers speeds and keeps headings; with recovery, so does
            // every UAV that is not being recovered.
            prop_assert!(repaired[i].speed <= c[i].speed && repaired[i].speed >= 0.0);
            prop_assert_eq!(repaired[i].heading, c[i].heading);
            if !recovering.contains(&i) {
                prop_assert!(out[i].speed <= c[i].speed && out[i].speed >= 0.0);
                prop_assert_eq!(out[i].heading, c[i].heading);
            }
        }
    }
}
