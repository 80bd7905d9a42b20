//! Plans that survive a real sink's data: tolerant input at its exact boundaries, recovery of
//! lost and loosely connected UAVs (worked examples solved by hand), and missing telemetry.

use skycover::api::{plan_swarm, plan_swarm_tracked, UavState};
use skycover::model::connectivity::reach;
use skycover::model::field::Vec2;
use skycover::model::recovery::{classify, RecoveryKind};
use skycover::model::scenario::Scenario;
use skycover::model::shield::shield;
use skycover::model::swarm::Command;
use skycover::model::{SwarmState, World};
use skycover::planner::{Convex, Planner};
use std::f64::consts::PI;

/// The embedded default scenario: 1 km x 1 km, r_c = 160 m, link_margin = 10 m, tau = 1 s,
/// v_max = 20 m/s, M = 4 samples a period.
fn world() -> World {
    World::new(Scenario::embedded_default())
}

fn uav(id: &str, x: f64, y: f64) -> UavState {
    UavState {
        id: id.into(),
        x,
        y,
        sensed: None,
        accuracy_m: None,
        holds: false,
    }
}

fn three(x: f64, y: f64, sensed: Option<f64>) -> Vec<UavState> {
    vec![
        uav("u0", 500.0, 500.0),
        uav("u1", 510.0, 500.0),
        UavState {
            id: "u2".into(),
            x,
            y,
            sensed,
            accuracy_m: None,
            holds: false,
        },
    ]
}

/// M delta_max computed here from the field's own definition on the cell centres of the 10 m
/// metrics grid (a second computation, independent of the code under test).
fn phi_max(w: &World) -> f64 {
    let s = &w.scenario;
    let mut peak: f64 = 0.0;
    for ix in 0..100 {
        for iy in 0..100 {
            let p = Vec2::new(5.0 + 10.0 * ix as f64, 5.0 + 10.0 * iy as f64);
            let v: f64 = s
                .field
                .bases()
                .iter()
                .map(|b| {
                    b.beta
                        * (-((p.x - b.x).powi(2) + (p.y - b.y).powi(2)) / (2.0 * b.sigma * b.sigma))
                            .exp()
                })
                .sum();
            peak = peak.max(v);
        }
    }
    4.0 * peak
}

#[test]
fn positions_up_to_one_period_of_flight_outside_are_clamped_with_a_warning() {
    let w = world();
    // One period of flight: tau v_max = 1 s x 20 m/s = 20 m.
    for (x, y, field, used) in [
        (-20.0, 500.0, "uavs[2].x", 0.0),
        (1020.0, 500.0, "uavs[2].x", 1000.0),
        (500.0, -20.0, "uavs[2].y", 0.0),
        (500.0, 1020.0, "uavs[2].y", 1000.0),
        (1000.5, 500.0, "uavs[2].x", 1000.0),
    ] {
        let v = SwarmState::validate_reports(&w, &three(x, y, None), None)
            .unwrap_or_else(|e| panic!("({x}, {y}) is within the tolerance: {e}"));
        assert_eq!(v.warnings.len(), 1, "{:?}", v.warnings);
        let warn = &v.warnings[0];
        assert_eq!((warn.id.as_str(), warn.field.as_str()), ("u2", field));
        assert_eq!(warn.used, used);
        assert_eq!(warn.reported, if field.ends_with('x') { x } else { y });
        let p = v.state.positions[2];
        assert!(p.x >= 0.0 && p.x <= 1000.0 && p.y >= 0.0 && p.y <= 1000.0);
    }
    for (x, y, field) in [
        (-20.001, 500.0, "uavs[2].x"),
        (1020.001, 500.0, "uavs[2].x"),
        (500.0, -20.001, "uavs[2].y"),
        (500.0, 1020.001, "uavs[2].y"),
        (f64::NAN, 500.0, "uavs[2].x"),
        (500.0, f64::INFINITY, "uavs[2].y"),
    ] {
        let e = SwarmState::validate_reports(&w, &three(x, y, None), None).unwrap_err();
        assert_eq!(e.code, "invalid_value");
        assert_eq!(e.field.as_deref(), Some(field), "{e}");
    }
    // Inside the area: no warning at all.
    let v = SwarmState::validate_reports(&w, &three(0.0, 1000.0, None), None).unwrap();
    assert!(v.warnings.is_empty());
}

#[test]
fn sensed_values_down_to_a_tenth_of_full_scale_below_zero_are_read_as_zero() {
    let w = world();
    let tol = 0.1 * phi_max(&w);
    // paper-n20's peak on the grid is about 2.03, so the line is near -0.81.
    assert!((0.7..0.9).contains(&tol), "tolerance {tol}");
    for s in [-0.01, -tol * (1.0 - 1e-9)] {
        let v = SwarmState::validate_reports(&w, &three(520.0, 500.0, Some(s)), None).unwrap();
        assert_eq!(v.warnings.len(), 1);
        assert_eq!(v.warnings[0].field, "uavs[2].sensed");
        assert_eq!((v.warnings[0].reported, v.warnings[0].used), (s, 0.0));
        assert_eq!(v.state.sensed[2], 0.0);
    }
    for s in [-tol * (1.0 + 1e-6), -1.0, f64::NEG_INFINITY, f64::NAN] {
        let e = SwarmState::validate_reports(&w, &three(520.0, 500.0, Some(s)), None).unwrap_err();
        assert_eq!(
            (e.code, e.field.as_deref()),
            ("invalid_value", Some("uavs[2].sensed"))
        );
    }
}

/// Fly `commands` through the shield for `periods`, returning every position.
fn fly_shielded(w: &World, mut p: Vec<Vec2>, wanted: &[Command], periods: usize) -> Vec<Vec<Vec2>> {
    let mut out = vec![p.clone()];
    for _ in 0..periods {
        let (c, _) = shield(w, &p, wanted, 0);
        p = w.step(&p, &c, 0).positions;
        out.push(p.clone());
    }
    out
}

#[test]
fn a_lost_uav_flies_back_through_the_shield_on_the_hand_computed_path() {
    // Sink u0 (500, 500), u1 (520, 500), u2 lost at (800, 500): 280 m from u1, its nearest
    // tightly connected UAV. The policy wants u2 to fly away east at full speed. Recovery flies
    // it west at 20 m/s (it aims to end r_plan - link_margin = 140 m from u1, farther than a
    // period away): after period 6 it is at x = 680, 160 m from u1, connected again but beyond
    // the margin, so it now aims at r_plan - link_margin / 20 = 149.5 m: x = 669.5 after period
    // 7, inside r_plan = 150 m. (From then on the shield keeps it inside the margin, slowing the
    // policy's eastward command.)
    let w = world();
    let p = vec![
        Vec2::new(500.0, 500.0),
        Vec2::new(520.0, 500.0),
        Vec2::new(800.0, 500.0),
    ];
    let east = Command {
        speed: 20.0,
        heading: 0.0,
    };
    let wanted = [Command::HOVER, Command::HOVER, east];
    let r = classify(&w, &p, 0);
    assert_eq!(r.len(), 1);
    assert_eq!(
        (r[0].uav, r[0].kind, r[0].toward),
        (2, RecoveryKind::Disconnected, 1)
    );
    let (c, report) = shield(&w, &p, &wanted, 0);
    assert_eq!(report.recovering, 1);
    assert!((c[2].speed - 20.0).abs() < 1e-12 && (c[2].heading - PI).abs() < 1e-12);
    let path = fly_shielded(&w, p, &wanted, 7);
    for (k, ps) in path.iter().enumerate() {
        let expect_x = if k <= 6 {
            800.0 - 20.0 * k as f64
        } else {
            669.5
        };
        assert!(
            (ps[2].x - expect_x).abs() < 1e-9,
            "period {k}: x = {}",
            ps[2].x
        );
        assert!((ps[2].y - 500.0).abs() < 1e-9);
        let connected = reach(ps, 160.0, 0)[2].connected;
        assert_eq!(connected, k >= 6, "period {k}");
        assert_eq!(reach(ps, 150.0, 0)[2].connected, k >= 7, "period {k}");
    }
}

#[test]
fn a_loosely_connected_chain_is_pulled_inside_the_margin_without_cutting_anyone_off() {
    // u1 155 m east of the sink (a link beyond r_plan = 150 m, within r_c), u2 150 m beyond u1:
    // both only loosely connected. Recovery pulls u1 toward the sink to end
    // r_plan - link_margin / 20 = 149.5 m from it (5.5 m west) and u2 toward the sink, its
    // nearest tightly connected UAV, at full speed (305 m away): u2 ends at x = 785, 135.5 m from
    // u1. After one period both are connected within r_plan.
    let w = world();
    let p = vec![
        Vec2::new(500.0, 500.0),
        Vec2::new(655.0, 500.0),
        Vec2::new(805.0, 500.0),
    ];
    let r = classify(&w, &p, 0);
    assert_eq!(
        r.iter().map(|r| (r.uav, r.kind)).collect::<Vec<_>>(),
        vec![
            (1, RecoveryKind::BeyondMargin),
            (2, RecoveryKind::BeyondMargin)
        ]
    );
    let (c, _) = shield(&w, &p, &[Command::HOVER; 3], 0);
    let q = w.step(&p, &c, 0).positions;
    assert!((q[1].x - 649.5).abs() < 1e-9, "u1 at {}", q[1].x);
    assert!((q[2].x - 785.0).abs() < 1e-9, "u2 at {}", q[2].x);
    assert!(reach(&q, 150.0, 0).iter().all(|r| r.connected));
    assert!(classify(&w, &q, 0).is_empty());
}

#[test]
fn the_convex_planner_brings_a_lost_uav_back_within_ten_periods() {
    // The same lost UAV under the convex planner: its own commands for the connected UAVs, the
    // shared recovery for u2. Nobody connected is ever cut off, and u2 rejoins (within r_c)
    // by period 10 and is inside the margin right after.
    let w = world();
    let planner = Convex::default();
    let mut state = SwarmState {
        ids: vec!["u0".into(), "u1".into(), "u2".into()],
        positions: vec![
            Vec2::new(500.0, 500.0),
            Vec2::new(520.0, 500.0),
            Vec2::new(800.0, 500.0),
        ],
        sensed: vec![0.0; 3],
        sink: 0,
    };
    let mut rejoined = None;
    for period in 1..=12 {
        let plan = planner.plan(&w, &state).unwrap();
        assert!(plan.fallback.is_none(), "{:?}", plan.fallback);
        let moved = w.step(&state.positions, &plan.commands, 0);
        let r = reach(&moved.positions, 160.0, 0);
        assert!(r[1].connected, "u1 cut off in period {period}");
        if r[2].connected && rejoined.is_none() {
            rejoined = Some(period);
        }
        state.positions = moved.positions;
        state.sensed = moved.sensed;
    }
    let rejoined = rejoined.expect("u2 rejoined");
    assert!(rejoined <= 10, "rejoined in period {rejoined}");
    assert!(reach(&state.positions, 150.0, 0)
        .iter()
        .all(|r| r.connected));
}

#[test]
fn responses_list_recovering_uavs_and_say_how_long_commands_hold() {
    let w = world();
    let uavs = vec![
        uav("u0", 500.0, 500.0),
        uav("u1", 520.0, 500.0),
        uav("u2", 800.0, 500.0),
    ];
    let p = plan_swarm(&w, &Convex::default(), &uavs, None).unwrap();
    let r = &p.response;
    assert_eq!(r.valid_for_s, 1.0);
    assert_eq!(r.recovering.len(), 1);
    assert_eq!(r.recovering[0].id, "u2");
    assert_eq!(r.recovering[0].reason, RecoveryKind::Disconnected);
    assert_eq!(r.recovering[0].toward, "u1");
    assert!((r.recovering[0].distance_m - 280.0).abs() < 1e-9);
    let hover = skycover::planner::Hover;
    assert!(plan_swarm(&w, &hover, &uavs, None)
        .unwrap()
        .response
        .recovering
        .is_empty());
}

#[test]
fn a_missing_uav_is_planned_around_where_its_last_command_took_it() {
    // A chain sink - u1 - u2 at 140 m spacing. Call 1 reports all three; call 2 lacks u1. The
    // planner sees u1 where its call-1 command took it, hovering; u2's command keeps its link
    // to that u1 within r_plan, so u2 stays connected through the missing relay.
    let w = world();
    let planner = Convex::default();
    let uavs = vec![
        uav("u0", 500.0, 500.0),
        uav("u1", 640.0, 500.0),
        uav("u2", 780.0, 500.0),
    ];
    let first = plan_swarm_tracked(&w, &planner, &uavs, None, None).unwrap();
    assert!(first.response.missing.is_empty());
    let c1 = &first.response.commands[1];
    let u1_after =
        Vec2::new(640.0, 500.0) + Vec2::new(c1.heading.cos(), c1.heading.sin()) * c1.speed;
    let moved = w.step(
        &[
            Vec2::new(500.0, 500.0),
            Vec2::new(640.0, 500.0),
            Vec2::new(780.0, 500.0),
        ],
        &first
            .response
            .commands
            .iter()
            .map(|c| Command {
                speed: c.speed,
                heading: c.heading,
            })
            .collect::<Vec<_>>(),
        0,
    );
    let reports = vec![
        uav("u0", 500.0, 500.0),
        uav("u2", moved.positions[2].x, moved.positions[2].y),
    ];
    let second = plan_swarm_tracked(&w, &planner, &reports, None, Some(&first.memory)).unwrap();
    let r = &second.response;
    assert_eq!(r.commands.len(), 2);
    assert_eq!(r.missing.len(), 1);
    assert_eq!((r.missing[0].id.as_str(), r.missing[0].calls), ("u1", 1));
    assert!(
        (r.missing[0].x - u1_after.x).abs() < 1e-9 && (r.missing[0].y - u1_after.y).abs() < 1e-9
    );
    let c2 = &r.commands[1];
    assert_eq!(c2.id, "u2");
    let u2_next = moved.positions[2] + Vec2::new(c2.heading.cos(), c2.heading.sin()) * c2.speed;
    assert!(
        (u2_next - u1_after).norm() <= 150.0 + 1e-6,
        "u2 ends {} m from the missing relay",
        (u2_next - u1_after).norm()
    );
    // The memory still holds all three, u1 marked missing once; without memory the same
    // reports plan for two UAVs only.
    assert_eq!(second.memory.ids, vec!["u0", "u1", "u2"]);
    assert_eq!(second.memory.missing_calls, vec![0, 1, 0]);
    assert!(plan_swarm(&w, &planner, &reports, None)
        .unwrap()
        .response
        .missing
        .is_empty());
}

#[test]
fn a_uav_missing_for_more_than_ten_calls_is_forgotten() {
    let w = world();
    let planner = skycover::planner::Hover;
    let all = vec![uav("u0", 500.0, 500.0), uav("u1", 600.0, 500.0)];
    let mut memory = plan_swarm_tracked(&w, &planner, &all, None, None)
        .unwrap()
        .memory;
    for call in 1..=11 {
        let p = plan_swarm_tracked(&w, &planner, &all[..1], None, Some(&memory)).unwrap();
        let listed = p.response.missing.len();
        assert_eq!(listed, usize::from(call <= 10), "call {call}");
        if call <= 10 {
            assert_eq!(p.response.missing[0].calls, call);
        }
        memory = p.memory;
    }
}

#[test]
fn twenty_metre_noise_and_lost_reports_never_crash_or_give_non_finite_commands() {
    // 30 periods of paper-n20 at sigma = 20 m, 10% sensed noise and 10% lost reports, convex
    // and the bundled N = 20 policy: every call is answered (none refused) with finite
    // commands, and the true swarm stays inside the area.
    use skycover::batch::{run_noisy, NoiseLevel};
    use skycover::planner::ddpg::{DdpgPolicy, BUNDLED_POLICIES};
    let mut s = Scenario::bundled("paper-n20").unwrap();
    s.episode_length = 30;
    let w = World::new(s);
    let bytes = BUNDLED_POLICIES
        .iter()
        .find(|(n, _)| *n == "paper-n20")
        .unwrap()
        .1;
    let ddpg = DdpgPolicy::from_bytes("ddpg:paper-n20", bytes).unwrap();
    let level = NoiseLevel {
        position_m: 20.0,
        sensed_rel: 0.1,
        telemetry_loss: 0.1,
    };
    let planners: [&dyn Planner; 2] = [&Convex::default(), &ddpg];
    for planner in planners {
        let (steps, trajectory) = run_noisy(&w, planner, 7, level, true).unwrap();
        assert_eq!(steps.len(), 30);
        // Until one call has been answered the service has no memory of the swarm, so a
        // fixed-N policy refuses a swarm with a lost report; after that, never.
        let first = steps
            .iter()
            .position(|st| !st.robustness.unwrap().refused)
            .expect("some call answered");
        for st in &steps[first..] {
            assert!(
                !st.robustness.unwrap().refused,
                "{} period {}",
                planner.name(),
                st.period
            );
        }
        for st in &steps {
            assert!(st.values.as_array().iter().all(|v| v.is_finite()));
        }
        for ps in trajectory.unwrap() {
            assert!(ps
                .iter()
                .all(|p| (0.0..=1000.0).contains(&p[0]) && (0.0..=1000.0).contains(&p[1])));
        }
    }
}

#[test]
fn a_fixed_n_policy_with_all_its_uavs_reported_ignores_the_remembered_ones() {
    // A client that renames its 20 UAVs between calls: the old names are not added as missing
    // UAVs (that would make 40 for an N = 20 policy).
    use skycover::planner::ddpg::{DdpgPolicy, BUNDLED_POLICIES};
    let w = World::new(Scenario::bundled("paper-n20").unwrap());
    let bytes = BUNDLED_POLICIES
        .iter()
        .find(|(n, _)| *n == "paper-n20")
        .unwrap()
        .1;
    let policy = DdpgPolicy::from_bytes("ddpg:paper-n20", bytes).unwrap();
    let named = |prefix: &str| -> Vec<UavState> {
        w.scenario
            .start
            .iter()
            .enumerate()
            .map(|(i, p)| uav(&format!("{prefix}{i}"), p.x, p.y))
            .collect()
    };
    let first = plan_swarm_tracked(&w, &policy, &named("u"), None, None).unwrap();
    let renamed = plan_swarm_tracked(&w, &policy, &named("v"), None, Some(&first.memory)).unwrap();
    assert!(renamed.response.missing.is_empty());
    assert_eq!(renamed.response.commands.len(), 20);
}

/// A UAV 15 m inside a 30 m zone (reported at 615, 500; zone at 600, 500), by hand: the
/// shortest way out is east, 15 m to the edge plus the 1 m clearance, so 16 m/s for one 1 s
/// period (v_max is 20). Every planner's command is the same, and the answer names the UAV.
#[test]
fn a_uav_reported_inside_a_zone_is_steered_straight_out_and_named() {
    let mut s = Scenario::embedded_default();
    s.no_fly_zones = vec![skycover::model::scenario::NoFlyZone {
        x: 600.0,
        y: 500.0,
        radius: 30.0,
    }];
    let w = World::new(s);
    let uavs = vec![
        uav("u0", 500.0, 500.0),
        uav("u1", 540.0, 500.0),
        uav("u2", 615.0, 500.0),
    ];
    let general = skycover::planner::general::GeneralPolicy::from_bytes(
        skycover::planner::general::BUNDLED_GENERAL.0,
        skycover::planner::general::BUNDLED_GENERAL.1,
    )
    .unwrap();
    let planners: [&dyn Planner; 5] = [
        &skycover::planner::Hover,
        &skycover::planner::Lloyd,
        &skycover::planner::Lawnmower,
        &Convex::default(),
        &general,
    ];
    for planner in planners {
        let r = plan_swarm(&w, planner, &uavs, None).unwrap().response;
        let name = planner.name();
        assert_eq!(r.no_fly.len(), 1, "{name}: {:?}", r.no_fly);
        let z = &r.no_fly[0];
        assert_eq!((z.id.as_str(), z.zone), ("u2", 0), "{name}");
        assert!((z.depth_m - 15.0).abs() < 1e-9, "{name}: {}", z.depth_m);
        assert!(!z.inside_after, "{name}");
        assert!(
            z.message.contains("no_fly_zones[0]"),
            "{name}: {}",
            z.message
        );
        let c = r.commands.iter().find(|c| c.id == "u2").unwrap();
        assert!((c.speed - 16.0).abs() < 1e-9, "{name}: speed {}", c.speed);
        assert!(c.heading.abs() < 1e-9, "{name}: heading {}", c.heading);
        assert_eq!(r.metrics.terms.collisions, 0.0, "{name}");
    }
}

/// Whether p is strictly inside one of the zones, computed here from the circles.
fn in_a_zone(zones: &[skycover::model::scenario::NoFlyZone], p: [f64; 2]) -> bool {
    zones
        .iter()
        .any(|z| (p[0] - z.x).powi(2) + (p[1] - z.y).powi(2) < z.radius * z.radius)
}

/// Whether the straight segment a-b passes strictly inside one of the zones.
fn crosses_a_zone(
    zones: &[skycover::model::scenario::NoFlyZone],
    a: [f64; 2],
    b: [f64; 2],
) -> bool {
    (0..=200).any(|k| {
        let t = k as f64 / 200.0;
        in_a_zone(zones, [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t])
    })
}

/// Closed loop on the bundled urban field (8 zones) through the service's code, every report
/// with Gaussian position noise of 0, 1 and 5 m per axis, scored on the true positions: no
/// planner's UAV ends a period inside a zone or crosses one on the way.
#[test]
fn no_planner_flies_into_a_no_fly_zone_with_noisy_reports() {
    use skycover::batch::{run_noisy, NoiseLevel};
    use skycover::planner::ddpg::{DdpgPolicy, BUNDLED_POLICIES};
    let mut s = Scenario::bundled("urban-nofly-n20").unwrap();
    s.episode_length = 80;
    let zones = s.no_fly_zones.clone();
    let w = World::new(s);
    let paper = BUNDLED_POLICIES
        .iter()
        .find(|(n, _)| *n == "paper-n20")
        .unwrap()
        .1;
    let paper = DdpgPolicy::from_bytes("ddpg:paper-n20", paper).unwrap();
    let general = skycover::planner::general::GeneralPolicy::from_bytes(
        skycover::planner::general::BUNDLED_GENERAL.0,
        skycover::planner::general::BUNDLED_GENERAL.1,
    )
    .unwrap();
    let planners: [&dyn Planner; 6] = [
        &skycover::planner::Hover,
        &skycover::planner::Lloyd,
        &skycover::planner::Lawnmower,
        &Convex::default(),
        &general,
        &paper,
    ];
    for planner in planners {
        for sigma in [0.0, 1.0, 5.0] {
            let level = NoiseLevel {
                position_m: sigma,
                sensed_rel: 0.0,
                telemetry_loss: 0.0,
            };
            let (_, trajectory) = run_noisy(&w, planner, 3, level, true).unwrap();
            let trajectory = trajectory.unwrap();
            assert_eq!(trajectory.len(), 81);
            for (t, pair) in trajectory.windows(2).enumerate() {
                for (i, (a, b)) in pair[0].iter().zip(&pair[1]).enumerate() {
                    assert!(
                        !in_a_zone(&zones, *b) && !crosses_a_zone(&zones, *a, *b),
                        "{} at {sigma} m: UAV {i} in or through a zone in period {}: {a:?} -> {b:?}",
                        planner.name(),
                        t + 1
                    );
                }
            }
        }
    }
}

/// Closed loop on paper-n20 with 5 m of Gaussian report noise per axis: the positions planned
/// with (the position track's) are off by at most half the reports' error, and by no more than
/// the filter's steady state worked out by hand for the true report error (process noise 1 m,
/// measurement 5 m: predicted variance (1 + sqrt(101)) / 2 = 5.52, posterior 5.52 x 25 / 30.52
/// = 4.52 m^2, 2.13 m), which bounds it here: the UAVs fly exactly as commanded and the track
/// takes the report error at least as large as it is. With `position_filter` raw they are the
/// reports.
#[test]
fn the_position_track_halves_the_error_of_5_m_reports() {
    use skycover::batch::{run_noisy, run_robustness, NoiseLevel};
    use skycover::model::track::PositionFilter;
    let mut s = Scenario::bundled("paper-n20").unwrap();
    s.episode_length = 120;
    let level = NoiseLevel {
        position_m: 5.0,
        sensed_rel: 0.0,
        telemetry_loss: 0.0,
    };
    let tracked = World::new(s.clone());
    let (steps, _) = run_noisy(&tracked, &Convex::default(), 7, level, false).unwrap();
    let r = run_robustness(&steps).unwrap();
    assert!((r.report_error_m - 5.0).abs() < 0.3, "{r:?}");
    assert!(r.estimate_error_m <= 0.5 * r.report_error_m, "{r:?}");
    assert!(r.estimate_error_m <= 2.13, "{r:?}");
    s.position_filter = PositionFilter::Raw;
    let raw = World::new(s);
    let (steps, _) = run_noisy(&raw, &Convex::default(), 7, level, false).unwrap();
    let r = run_robustness(&steps).unwrap();
    assert!(
        (r.estimate_error_m - r.report_error_m).abs() < 1e-9,
        "{r:?}"
    );
}

/// A report's `accuracy_m` sets its weight (by hand: both tracks start at the first report
/// with the prior report variance 3^2 = 9 and hover, so the prediction is the first report with
/// variance 9 + 1 = 10; a 3 m jump of accuracy 0.05 m, floored at 0.1 m, moves the track by
/// 3 x 10 / 10.01 = 2.997 m, one of accuracy 10 m by 3 x 10 / 110 = 0.273 m); a bad accuracy is
/// refused with its field.
#[test]
fn a_reported_accuracy_weighs_the_report() {
    let w = world();
    let first = vec![
        uav("u0", 500.0, 500.0),
        uav("u1", 510.0, 500.0),
        uav("u2", 520.0, 500.0),
    ];
    let hover = skycover::planner::Hover;
    let p1 = plan_swarm_tracked(&w, &hover, &first, None, None).unwrap();
    let mut second = first.clone();
    second[1].x += 3.0;
    second[1].accuracy_m = Some(0.05);
    second[2].x += 3.0;
    second[2].accuracy_m = Some(10.0);
    let p2 = plan_swarm_tracked(&w, &hover, &second, None, Some(&p1.memory)).unwrap();
    let track = p2.response.track.expect("tracked by default");
    assert!(
        (track.uavs[1].x - (510.0 + 2.997)).abs() < 1e-3,
        "{:?}",
        track.uavs[1]
    );
    assert!(
        (track.uavs[2].x - (520.0 + 0.2727)).abs() < 1e-3,
        "{:?}",
        track.uavs[2]
    );
    assert_eq!(p2.state.positions[2].x, track.uavs[2].x);
    let mut bad = second.clone();
    bad[2].accuracy_m = Some(-1.0);
    let e = plan_swarm_tracked(&w, &hover, &bad, None, Some(&p1.memory)).unwrap_err();
    assert_eq!(e.field.as_deref(), Some("uavs[2].accuracy_m"), "{e:?}");
}

/// The position filter's settings are checked with the field named: smoothing without a
/// weight, a weight with another filter, and a process noise out of range are refused.
#[test]
fn position_filter_settings_that_contradict_each_other_are_refused() {
    use skycover::model::scenario::ScenarioFile;
    let resolve = |extra: serde_json::Value| {
        let mut v = serde_json::to_value(Scenario::embedded_default().to_file()).unwrap();
        for (k, x) in extra.as_object().unwrap() {
            v[k] = x.clone();
        }
        let file: ScenarioFile = serde_json::from_value(v).unwrap();
        Scenario::resolve(file, "t")
    };
    let e = resolve(serde_json::json!({"position_filter": "smoothing", "report_smoothing": 0.0}))
        .unwrap_err();
    assert_eq!(e.path, "position_filter", "{e}");
    let e = resolve(serde_json::json!({"position_filter": "track", "report_smoothing": 0.7}))
        .unwrap_err();
    assert_eq!(e.path, "report_smoothing", "{e}");
    let e = resolve(serde_json::json!({"track_process_sd": 0.0})).unwrap_err();
    assert_eq!(e.path, "track_process_sd", "{e}");
    use skycover::model::track::PositionFilter;
    let s = resolve(serde_json::json!({"report_smoothing": 0.7})).unwrap();
    assert_eq!(s.position_filter, PositionFilter::Smoothing);
    let s = resolve(serde_json::json!({"position_filter": "raw"})).unwrap();
    assert_eq!(s.position_filter, PositionFilter::Raw);
    assert_eq!(
        Scenario::embedded_default().position_filter,
        PositionFilter::Track
    );
}
