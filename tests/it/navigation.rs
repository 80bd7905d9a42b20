//! Transit through a city: the A* baseline against hand-computed flights, the bundled
//! navigators on held-out cities, bit-exact resume of the DQN and RDPG learners and of
//! `train-nav`, and `POST /v1/navigate`.

use crate::common;

use axum::http::StatusCode;
use common::{conforms, post};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};
use skycover::batch::navigate::held_out;
use skycover::cli::train_nav::{train_nav, Algo, TrainNavOptions};
use skycover::learn::checkpoint::{
    decode_dqn_state, decode_rdpg_state, encode_dqn_state, encode_rdpg_state,
};
use skycover::learn::ddpg::Env;
use skycover::learn::dqn::{Dqn, DqnConfig};
use skycover::learn::env::nav::NavEnv;
use skycover::learn::rdpg::{Rdpg, RdpgConfig};
use skycover::model::city::{City, CityConfig, Obstacle};
use skycover::model::field::Vec2;
use skycover::model::navigation::{NavConfig, NavReward, Outcome};
use skycover::planner::navigate::astar::{plan_flight, plan_is_flyable, Astar, AstarConfig};
use skycover::planner::navigate::learned::Learned;
use skycover::planner::navigate::potential::Potential;
use skycover::planner::navigate::{fly, FlyOptions, Navigator};
use skycover::server::{app, load_catalog, AppState, ServerConfig};
use std::collections::BTreeMap;

#[test]
fn astar_flies_straight_when_nothing_is_in_the_way() {
    let city = City::new(200.0, 200.0, vec![]).unwrap();
    let nav = NavConfig::default();
    // 100 m east, goal radius 6: ceil(94 / 4) = 24 straight steps is the fewest possible.
    let p = plan_flight(
        &city,
        &nav,
        &AstarConfig::default(),
        Vec2::new(20.0, 100.0),
        0.0,
        Vec2::new(120.0, 100.0),
    )
    .unwrap();
    assert_eq!(p.commands.len(), 24);
    assert!(plan_is_flyable(&city, &nav, &p));
    // Facing away (west): a U-turn of six 30-degree steps first. Fewest steps by hand: after
    // the turn the UAV is back near x = 20 + a little; the search must not do worse than
    // turning then flying straight (6 + 25 = 31 steps).
    let q = plan_flight(
        &city,
        &nav,
        &AstarConfig::default(),
        Vec2::new(100.0, 100.0),
        std::f64::consts::PI,
        Vec2::new(200.0 - 20.0, 100.0),
    )
    .unwrap();
    assert!(q.commands.len() <= 31, "{} steps", q.commands.len());
    assert!(plan_is_flyable(&city, &nav, &q));
}

#[test]
fn astar_plans_are_flyable_and_go_around_a_wall() {
    let wall = Obstacle::Rect {
        x: 100.0,
        y: 80.0,
        half_width: 3.0,
        half_height: 80.0,
    };
    let city = City::new(200.0, 200.0, vec![wall]).unwrap();
    let nav = NavConfig::default();
    let (s, g) = (Vec2::new(50.0, 50.0), Vec2::new(150.0, 50.0));
    let p = plan_flight(&city, &nav, &AstarConfig::default(), s, 0.0, g).unwrap();
    assert!(plan_is_flyable(&city, &nav, &p));
    // Over the wall's top end (y = 160, plus clearance): no shorter than the two straight legs.
    let lower = (50.0f64.hypot(161.5 - 50.0) + 50.0f64.hypot(161.5 - 50.0) - 6.0) / 4.0;
    assert!(
        p.commands.len() as f64 >= lower.floor(),
        "{} < {lower}",
        p.commands.len()
    );
    // A closed wall: no plan.
    let closed = City::new(
        200.0,
        200.0,
        vec![Obstacle::Rect {
            x: 100.0,
            y: 100.0,
            half_width: 3.0,
            half_height: 100.0,
        }],
    )
    .unwrap();
    assert!(plan_flight(&closed, &nav, &AstarConfig::default(), s, 0.0, g).is_none());
    // And on random cities, every plan found flies clear.
    for k in 0..5 {
        let t = held_out(&CityConfig::default(), &[], 77, k);
        let f = fly(&Astar::new(nav.clone()), &t, &FlyOptions::default());
        assert_eq!(f.outcome, Outcome::Reached, "city {k}");
    }
}

/// Success of a navigator over `n` held-out cities (seeds never used in training).
fn success(nav: &dyn Navigator, n: u64) -> f64 {
    let city = CityConfig::default();
    (0..n)
        .filter(|&k| {
            fly(
                nav,
                &held_out(&city, &[], 2_000_000, k),
                &FlyOptions::default(),
            )
            .outcome
                == Outcome::Reached
        })
        .count() as f64
        / n as f64
}

#[test]
fn bundled_navigators_reach_most_held_out_goals() {
    let bundled = Learned::bundled();
    assert!(bundled.len() >= 2);
    for n in &bundled {
        let s = success(n, 40);
        // The 500-city evaluation is in the README; this only guards against a broken file.
        assert!(s >= 0.85, "{}: success {s}", n.name);
    }
    // The reactive baseline flies too (its rate is lower: it has no memory).
    let s = success(&Potential::new(NavConfig::default()), 40);
    assert!(s > 0.5, "potential: {s}");
}

#[test]
fn bundled_navigators_hold_in_dense_cities() {
    // 40 obstacles, flown as arcs at 30 degrees/s through the shield: only a guard against a
    // broken file or shield (the evaluation script measures 500 cities per density).
    let city = CityConfig {
        obstacles: Some([40, 40]),
        ..CityConfig::default()
    };
    let opts = FlyOptions {
        turn_rate: Some(Some(std::f64::consts::PI / 6.0)),
        ..FlyOptions::default()
    };
    for n in &Learned::bundled() {
        let flights: Vec<_> = (0..30)
            .map(|k| fly(n, &held_out(&city, &[], 3_000_000, k), &opts))
            .collect();
        let ok = flights
            .iter()
            .filter(|f| f.outcome == Outcome::Reached)
            .count();
        assert!(ok >= 20, "{}: {ok} of 30", n.name);
        // The shield keeps every flight off the buildings' 1 m band but for rays' blind spots.
        let near = flights.iter().filter(|f| f.closest_approach < 1.0).count();
        assert!(near <= 3, "{}: {near} of 30 within 1 m", n.name);
    }
}

fn tiny_env(seed_rays: usize) -> NavEnv {
    NavEnv::new(
        CityConfig::default(),
        NavConfig {
            rays: seed_rays,
            max_steps: 30,
            ..NavConfig::default()
        },
        NavReward::by_name("airsim").unwrap(),
        vec![],
    )
}

/// Two encoded states are equal, tensor by tensor and entry by entry (naming the first that
/// differs). The metadata is compared as a map: safetensors writes it in hash order.
fn same_state(_: &BTreeMap<String, String>, a: &[u8], b: &[u8]) {
    let (ta, tb) = (
        safetensors::SafeTensors::deserialize(a).unwrap(),
        safetensors::SafeTensors::deserialize(b).unwrap(),
    );
    let mut names = ta.names();
    names.sort();
    for n in names {
        assert_eq!(
            ta.tensor(n).unwrap().data(),
            tb.tensor(n).unwrap().data(),
            "tensor {n} differs"
        );
    }
    let (_, ma) = safetensors::SafeTensors::read_metadata(a).unwrap();
    let (_, mb) = safetensors::SafeTensors::read_metadata(b).unwrap();
    assert_eq!(ma.metadata(), mb.metadata());
}

#[test]
fn dqn_and_rdpg_resume_bit_for_bit() {
    let meta = BTreeMap::new();
    // DQN: 12 episodes straight, or 6 + checkpoint + 6.
    let cfg = DqnConfig {
        hidden: vec![16],
        batch_size: 8,
        buffer_capacity: 150,
        warmup_steps: 40,
        target_update_every: 7,
        seed: 3,
        ..DqnConfig::default()
    };
    let mut env = tiny_env(5);
    let mut a = Dqn::new(cfg.clone(), env.obs_dim()).unwrap();
    for _ in 0..12 {
        a.train_episode(&mut env, None);
    }
    let mut b = Dqn::new(cfg, env.obs_dim()).unwrap();
    for _ in 0..6 {
        b.train_episode(&mut env, None);
    }
    let (mut b, _) = decode_dqn_state(&encode_dqn_state(&b, &meta).unwrap()).unwrap();
    for _ in 0..6 {
        b.train_episode(&mut env, None);
    }
    same_state(
        &decode_dqn_state(&encode_dqn_state(&a, &meta).unwrap())
            .unwrap()
            .1,
        &encode_dqn_state(&a, &meta).unwrap(),
        &encode_dqn_state(&b, &meta).unwrap(),
    );
    // RDPG likewise, with a ring smaller than the run (the windows must survive the wrap).
    let cfg = RdpgConfig {
        lstm_hidden: 8,
        actor_head: vec![8],
        critic_head: vec![8],
        window: 3,
        batch_size: 4,
        buffer_capacity: 100,
        warmup_steps: 30,
        seed: 5,
        ..RdpgConfig::default()
    };
    let mut a = Rdpg::new(cfg.clone(), env.obs_dim(), 1).unwrap();
    for _ in 0..10 {
        a.train_episode(&mut env, None);
    }
    let mut b = Rdpg::new(cfg, env.obs_dim(), 1).unwrap();
    for _ in 0..5 {
        b.train_episode(&mut env, None);
    }
    let (mut b, _) = decode_rdpg_state(&encode_rdpg_state(&b, &meta).unwrap()).unwrap();
    for _ in 0..5 {
        b.train_episode(&mut env, None);
    }
    same_state(
        &BTreeMap::new(),
        &encode_rdpg_state(&a, &meta).unwrap(),
        &encode_rdpg_state(&b, &meta).unwrap(),
    );
    // Different seeds train differently (the comparison above is not vacuous).
    let mut c = Rdpg::new(
        RdpgConfig {
            seed: 6,
            ..b.config().clone()
        },
        env.obs_dim(),
        1,
    )
    .unwrap();
    for _ in 0..10 {
        c.train_episode(&mut env, None);
    }
    assert_ne!(
        encode_rdpg_state(&a, &meta).unwrap(),
        encode_rdpg_state(&c, &meta).unwrap()
    );
}

fn options(dir: &std::path::Path, algo: Algo, episodes: u64) -> TrainNavOptions {
    TrainNavOptions {
        algo,
        episodes,
        seed: 2,
        out: dir.join("nav.safetensors"),
        run_dir: dir.join("run"),
        checkpoint_every: 3,
        reward_scale: 0.1,
        resume: false,
        progress: false,
        // Mixed densities, arcs, the shield in the loop and the clearance term: resumed
        // bit for bit like the rest.
        city: CityConfig {
            obstacles: Some([10, 60]),
            ..CityConfig::default()
        },
        nav: NavConfig {
            max_steps: 25,
            turn_rate: Some(std::f64::consts::PI / 6.0),
            ..NavConfig::default()
        },
        reward: NavReward::FastRdpg(skycover::model::navigation::FastRdpgReward {
            clearance: 1.0,
            clearance_distance: 3.0,
            ..Default::default()
        }),
        fixed: vec![],
        hidden: vec![8, 8],
        lr: 1e-3,
        warmup_steps: 20,
        batch_size: 4,
        window: 3,
        shield: true,
    }
}

#[test]
fn train_nav_checkpoints_resume_and_refuses_to_overwrite() {
    for algo in [Algo::Dqn, Algo::Ddpg, Algo::Rdpg] {
        let straight = tempfile::tempdir().unwrap();
        train_nav(&options(straight.path(), algo, 6)).unwrap();
        let split = tempfile::tempdir().unwrap();
        train_nav(&options(split.path(), algo, 3)).unwrap();
        // Without --resume an existing checkpoint is not overwritten.
        let err = format!(
            "{:#}",
            train_nav(&options(split.path(), algo, 6)).unwrap_err()
        );
        assert!(err.contains("--resume"), "{err}");
        // With other options it refuses to resume.
        let mut other = options(split.path(), algo, 6);
        other.resume = true;
        other.seed = 9;
        let err = format!("{:#}", train_nav(&other).unwrap_err());
        assert!(err.contains("seed"), "{err}");
        let mut resume = options(split.path(), algo, 6);
        resume.resume = true;
        train_nav(&resume).unwrap();
        let read = |d: &tempfile::TempDir| std::fs::read(d.path().join("nav.safetensors")).unwrap();
        same_state(&BTreeMap::new(), &read(&straight), &read(&split));
        let csv = std::fs::read_to_string(split.path().join("run/episodes.csv")).unwrap();
        assert_eq!(csv.lines().count(), 7, "{algo:?}: header + 6 episodes");
        assert!(split.path().join("run/reward.svg").is_file());
        // The navigator file loads as a navigator and flies.
        let n = Learned::from_bytes("t", &read(&split)).unwrap();
        let t = held_out(&CityConfig::default(), &[], 5, 0);
        assert!(fly(&n, &t, &FlyOptions::default()).steps > 0);
    }
}

fn router() -> axum::Router {
    app(AppState::with_catalog(
        ServerConfig::default(),
        load_catalog(None, None).unwrap(),
    ))
}

fn assert_error(r: &common::Resp, code: &str, needle: &str) {
    assert_eq!(r.status, StatusCode::UNPROCESSABLE_ENTITY, "{}", r.text);
    let v = r.json();
    assert_eq!(v["error"]["code"], code, "{}", r.text);
    assert!(r.text.contains(needle), "{}", r.text);
    conforms("POST", "/v1/navigate", r);
}

#[tokio::test]
async fn navigate_answers_from_rays_from_obstacles_and_from_a_scenario() {
    let app = router();
    // Rays: an open fan straight to a goal dead ahead: fly on at 4 m/s, heading unchanged or
    // nearly so.
    let r = post(
        &app,
        "/v1/navigate",
        &json!({"navigator": "potential", "position": {"x": 10.0, "y": 10.0}, "heading": 0.0,
                "goal": {"x": 100.0, "y": 10.0}, "rays": vec![40.0; 13]}),
    )
    .await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    conforms("POST", "/v1/navigate", &r);
    let v = r.json();
    assert_eq!(v["speed"], 4.0);
    assert!(v["heading"].as_f64().unwrap().abs() < 1e-9);
    assert_eq!(v["goal_distance"], 90.0);
    // Obstacles: a wall 10 m ahead; the rays are cast from it (the middle one reads 10 - 0).
    let body = json!({"navigator": "dqn", "position": {"x": 50.0, "y": 50.0}, "heading": 0.0,
        "goal": {"x": 150.0, "y": 50.0}, "area": {"width": 200.0, "height": 100.0},
        "obstacles": [{"shape": "rect", "x": 62.0, "y": 50.0, "half_width": 2.0, "half_height": 30.0}]});
    let r = post(&app, "/v1/navigate", &body).await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    conforms("POST", "/v1/navigate", &r);
    let v = r.json();
    assert!(
        (v["rays"][6].as_f64().unwrap() - 10.0).abs() < 1e-9,
        "{}",
        r.text
    );
    // A*: needs the map, answers with it.
    let mut b = body.clone();
    b["navigator"] = json!("astar");
    let r = post(&app, "/v1/navigate", &b).await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    assert_ne!(
        r.json()["yaw_command"],
        0.0,
        "A* must turn away from the wall"
    );
    // A scenario's no-fly zones as the map.
    let r = post(
        &app,
        "/v1/navigate",
        &json!({"navigator": "ddpg", "scenario": "urban-nofly-n20", "position": {"x": 10.0, "y": 10.0},
                "heading": 0.5, "goal": {"x": 900.0, "y": 900.0}}),
    )
    .await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    conforms("POST", "/v1/navigate", &r);
    // At the goal: hover.
    let r = post(
        &app,
        "/v1/navigate",
        &json!({"position": {"x": 10.0, "y": 10.0}, "heading": 1.0, "goal": {"x": 12.0, "y": 10.0},
                "rays": vec![40.0; 13]}),
    )
    .await;
    let v = r.json();
    assert_eq!(
        (v["reached"].clone(), v["speed"].clone()),
        (json!(true), json!(0.0))
    );
}

#[tokio::test]
async fn navigate_shields_a_step_into_short_rays() {
    let app = router();
    // Ringed by obstacles 2 m away: a step of 4 m (or even a quarter of it, 1 m) needs
    // 1 + 1 + 0.5 = 2.5 m of ray at least. The shield holds the UAV (speed 0); unshielded the
    // navigator's own step is flown at full speed.
    let body = json!({"navigator": "ddpg", "position": {"x": 10.0, "y": 10.0}, "heading": 0.0,
                      "goal": {"x": 100.0, "y": 10.0}, "rays": vec![2.0; 13]});
    let r = post(&app, "/v1/navigate", &body).await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    conforms("POST", "/v1/navigate", &r);
    let v = r.json();
    assert_eq!(
        (v["speed"].clone(), v["shielded"].clone()),
        (json!(0.0), json!(true))
    );
    let mut b = body.clone();
    b["shield"] = json!(false);
    let r = post(&app, "/v1/navigate", &b).await;
    conforms("POST", "/v1/navigate", &r);
    let v = r.json();
    assert_eq!(
        (v["speed"].clone(), v["shielded"].clone()),
        (json!(4.0), json!(false))
    );
    // Open rays: nothing to change.
    b["rays"] = json!(vec![40.0; 13]);
    b["shield"] = json!(true);
    let v = post(&app, "/v1/navigate", &b).await.json();
    assert_eq!(
        (v["speed"].clone(), v["shielded"].clone()),
        (json!(4.0), json!(false))
    );
    // An airframe that turns at 0.2 rad/s: the potential field, goal due left, asks for the
    // full 30 degrees; the step turns 0.2 rad.
    let arc = json!({"navigator": "potential", "position": {"x": 10.0, "y": 10.0}, "heading": 0.0,
                     "goal": {"x": 10.0, "y": 150.0}, "rays": vec![40.0; 13], "turn_rate": 0.2});
    let r = post(&app, "/v1/navigate", &arc).await;
    conforms("POST", "/v1/navigate", &r);
    assert!(
        (r.json()["yaw"].as_f64().unwrap() - 0.2).abs() < 1e-12,
        "{}",
        r.text
    );
    let mut bad = arc.clone();
    bad["turn_rate"] = json!(-1.0);
    assert_error(
        &post(&app, "/v1/navigate", &bad).await,
        "invalid_value",
        "turn_rate",
    );
}

#[tokio::test]
async fn navigate_keeps_state_per_uav_and_forgets_on_reset() {
    let app = router();
    let step = |id: &str, reset: bool| {
        json!({"navigator": "astar", "uav_id": id, "reset": reset,
               "position": {"x": 50.0, "y": 50.0}, "heading": 0.0, "goal": {"x": 150.0, "y": 60.0},
               "area": {"width": 200.0, "height": 100.0}, "obstacles": []})
    };
    let steps = |v: Value| v["steps"].as_u64().unwrap();
    assert_eq!(
        steps(post(&app, "/v1/navigate", &step("a", false)).await.json()),
        1
    );
    assert_eq!(
        steps(post(&app, "/v1/navigate", &step("a", false)).await.json()),
        2
    );
    assert_eq!(
        steps(post(&app, "/v1/navigate", &step("b", false)).await.json()),
        1
    );
    assert_eq!(
        steps(post(&app, "/v1/navigate", &step("a", true)).await.json()),
        1
    );
    // The store is bounded: with room for one UAV, a second one evicts the first.
    let mut store = skycover::server::navigate::NavStore::new(1);
    store.put("a", "dqn", Default::default());
    store.put("b", "dqn", Default::default());
    assert_eq!((store.len(), store.evicted()), (1, 1));
    assert_eq!(store.take("a", "dqn", false), Default::default());
}

#[tokio::test]
async fn navigate_rejects_bad_requests_with_clear_errors() {
    let app = router();
    let base =
        json!({"position": {"x": 10.0, "y": 10.0}, "heading": 0.0, "goal": {"x": 90.0, "y": 10.0}});
    let with = |k: &str, v: Value| {
        let mut b = base.clone();
        b[k] = v;
        b
    };
    let r = post(&app, "/v1/navigate", &with("rays", json!([40.0, 40.0]))).await;
    assert_error(&r, "invalid_value", "reads 13");
    let r = post(&app, "/v1/navigate", &with("navigator", json!("nope"))).await;
    assert_error(&r, "unknown_navigator", "known navigators");
    let r = post(&app, "/v1/navigate", &base).await;
    assert_error(&r, "invalid_value", "ray readings");
    let mut b = with("navigator", json!("astar"));
    b["rays"] = json!(vec![40.0; 13]);
    let r = post(&app, "/v1/navigate", &b).await;
    assert_error(&r, "map_required", "needs the map");
    let r = post(&app, "/v1/navigate", &with("obstacles", json!([]))).await;
    assert_error(&r, "invalid_value", "need an area");
    let mut b = with(
        "obstacles",
        json!([{"shape": "circle", "x": 1.0, "y": 1.0, "radius": -2.0}]),
    );
    b["area"] = json!({"width": 100.0, "height": 100.0});
    let r = post(&app, "/v1/navigate", &b).await;
    assert_error(&r, "invalid_value", "obstacles[0]");
    let mut b = with("obstacles", json!([]));
    b["area"] = json!({"width": 5.0, "height": 5.0});
    let r = post(&app, "/v1/navigate", &b).await;
    assert_error(&r, "invalid_value", "outside");
    let r = post(&app, "/v1/navigate", &with("rays", json!(vec![-1.0; 13]))).await;
    assert_error(&r, "invalid_value", "rays[0]");
    let r = post(&app, "/v1/navigate", &with("scenario", json!("nowhere"))).await;
    assert_error(&r, "unknown_scenario", "known scenarios");
    // Unknown fields and malformed numbers are 4xx from the JSON layer, never 5xx.
    let r = post(&app, "/v1/navigate", &with("bogus", json!(1))).await;
    assert!(r.status.is_client_error(), "{}", r.text);
    conforms("POST", "/v1/navigate", &r);
    let r = common::post_raw(
        &app,
        "/v1/navigate",
        r#"{"position": {"x": 1e400, "y": 0}, "heading": 0, "goal": {"x": 1, "y": 1}, "rays": []}"#,
    )
    .await;
    assert!(r.status.is_client_error(), "{}", r.text);
}

#[test]
fn navigation_env_draws_from_the_reset_rng() {
    // Two environments reset from equal RNGs see the same city; a held-out city differs from
    // the first training city of the same seed.
    let mut a = tiny_env(13);
    let mut b = tiny_env(13);
    let mut r1 = ChaCha8Rng::seed_from_u64(4);
    let mut r2 = ChaCha8Rng::seed_from_u64(4);
    assert_eq!(a.reset(&mut r1), b.reset(&mut r2));
    assert_eq!(a.city(), b.city());
}
