//! The dashboard's endpoints through the router (`oneshot`): `GET /` serves the page with its
//! script inlined, `GET /v1/swarms/{id}/state` and `GET /v1/scenarios/{name}/field` answer
//! what the page draws (checked against the OpenAPI schemas), their bounds give JSON 4xx, the
//! swarm store keeps the map data bounded, and the `serve --demo` loop records a moving swarm.
//! (The page itself is checked in a real browser by scripts/dashboard-test.sh.)

use crate::common;

use axum::http::StatusCode;
use common::{conforms, get, post, start_uavs, Resp};
use serde_json::{json, Value};
use skycover::model::scenario::Scenario;
use skycover::server::demo::{self, DemoOptions, DEMO_SWARM};
use skycover::server::swarms::{SwarmRecord, SwarmStore, SwarmView, MAX_LINKS};
use skycover::server::{app, load_catalog, AppState, Catalog, PlannerRegistry, ServerConfig};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn ready_state() -> Arc<AppState> {
    AppState::with_catalog(
        ServerConfig::default(),
        load_catalog(None, None).expect("bundled catalog"),
    )
}

fn assert_error(r: &Resp, status: StatusCode, code: &str) -> Value {
    assert_eq!(r.status, status, "body: {}", r.text);
    assert!(r.content_type().starts_with("application/json"));
    let v = r.json();
    assert_eq!(v["error"]["code"], code, "body: {}", r.text);
    assert!(v["error"]["message"].as_str().is_some());
    assert_eq!(v.as_object().unwrap().len(), 1, "only `error`: {}", r.text);
    v["error"].clone()
}

// ---------------------------------------------------------------------------------------------
// Schema checks against api/openapi.yaml.

// ---------------------------------------------------------------------------------------------

#[tokio::test]
async fn the_page_is_served_with_its_script_and_style_inlined() {
    let app = app(ready_state());
    let r = get(&app, "/").await;
    assert_eq!(r.status, StatusCode::OK);
    assert!(
        r.content_type().starts_with("text/html"),
        "{}",
        r.content_type()
    );
    conforms("GET", "/", &r);
    let html = &r.text;
    assert!(html.starts_with("<!doctype html>"));
    assert!(html.contains(r#"<canvas id="map""#));
    assert_eq!(html.matches(r#"class="chart""#).count(), 4);
    // The script and style are inlined (no placeholders left, no second request).
    assert!(!html.contains("/*DASHBOARD_JS*/") && !html.contains("/*DASHBOARD_CSS*/"));
    assert!(html.contains("data-rendered"));
    assert!(html.contains("'/v1/swarms'") && html.contains("/state") && html.contains("/field"));
    assert!(html.contains("getContext('2d')"));
    // Offline: nothing fetched from elsewhere (no CDN, no web fonts).
    assert!(!html.contains("http://") && !html.contains("https://"));
    // The one <link> is an inline icon, so the browser asks for no /favicon.ico either.
    let rest = html.replace(r#"<link rel="icon" href="data:,">"#, "");
    assert!(!rest.contains("<script src") && !rest.contains("<link"));
    assert!(html.contains(r#"<link rel="icon" href="data:,">"#));
    // The page is GET only.
    let r = post(&app, "/", &json!({})).await;
    assert_error(&r, StatusCode::METHOD_NOT_ALLOWED, "method_not_allowed");
}

#[tokio::test]
async fn swarm_state_has_positions_connectivity_and_links() {
    let app = app(ready_state());
    let r = get(&app, "/v1/swarms/nobody/state").await;
    assert_error(&r, StatusCode::NOT_FOUND, "unknown_swarm");
    conforms("GET", "/v1/swarms/{id}/state", &r);

    // The start ring: everyone within 20 m of each other, so all 190 pairs are linked.
    let uavs = start_uavs("paper-n20");
    let body =
        json!({"swarm_id": "ring", "scenario": "paper-n20", "planner": "hover", "uavs": uavs});
    let p = post(&app, "/v1/plan", &body).await;
    assert_eq!(p.status, StatusCode::OK, "{}", p.text);
    let r = get(&app, "/v1/swarms/ring/state").await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    conforms("GET", "/v1/swarms/{id}/state", &r);
    let v = r.json();
    assert_eq!(v["swarm_id"], "ring");
    assert_eq!(v["scenario"], "paper-n20");
    assert_eq!(v["calls"], 1);
    assert_eq!(v["r_s"], 80.0);
    assert_eq!(v["r_c"], 160.0);
    assert_eq!(v["sink"], 0);
    assert_eq!(v["area"], json!({"width": 1000.0, "height": 1000.0}));
    assert_eq!(v["positions"].as_array().unwrap().len(), 20);
    assert_eq!(v["commands"].as_array().unwrap().len(), 20);
    assert!(v["connected"]
        .as_array()
        .unwrap()
        .iter()
        .all(|c| c == &json!(true)));
    assert_eq!(v["links"].as_array().unwrap().len(), 190);
    assert_eq!(v["links_truncated"], false);
    assert_eq!(v["last"]["planner"], "hover");

    // UAV 7 reported far away: a jump no UAV can fly in a period, so the position track keeps
    // it where it was and flags the report; reported there again, the track follows it, and
    // the state shows it disconnected, in no link.
    let mut uavs = start_uavs("paper-n20");
    uavs[7]["x"] = json!(990.0);
    uavs[7]["y"] = json!(10.0);
    let body =
        json!({"swarm_id": "ring", "scenario": "paper-n20", "planner": "hover", "uavs": uavs});
    let first = post(&app, "/v1/plan", &body).await;
    assert_eq!(first.status, StatusCode::OK);
    let track = &first.json()["track"]["uavs"][7];
    assert_eq!(track["report"], "rejected", "{track}");
    assert_ne!(track["x"], 990.0);
    // The state's tracks are the answer's: the rejected report left UAV 7's estimate at the
    // ring, away from the report the map draws.
    let v = get(&app, "/v1/swarms/ring/state").await.json();
    let tracks = v["tracks"].as_array().unwrap();
    assert_eq!(tracks.len(), 20);
    let t7 = tracks.iter().find(|t| t["id"] == "u7").unwrap();
    assert_eq!(
        (&t7["x"], &t7["y"], &t7["sd_m"]),
        (&track["x"], &track["y"], &track["sd_m"])
    );
    assert_eq!(v["positions"][7]["x"], 990.0);
    assert!(tracks.iter().all(|t| t["sd_m"].as_f64().unwrap() > 0.0));
    let second = post(&app, "/v1/plan", &body).await;
    assert_eq!(second.json()["track"]["uavs"][7]["report"], "restarted");
    let v = get(&app, "/v1/swarms/ring/state").await.json();
    assert_eq!(v["calls"], 3);
    let connected: Vec<bool> = v["connected"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_bool().unwrap())
        .collect();
    assert_eq!(connected.iter().filter(|c| !**c).count(), 1);
    assert!(!connected[7]);
    let links = v["links"].as_array().unwrap();
    assert_eq!(links.len(), 190 - 19);
    assert!(links.iter().all(|l| l[0] != 7 && l[1] != 7));
    assert!(links.iter().all(|l| l[0].as_u64() < l[1].as_u64()));
    assert_eq!(v["positions"][7]["x"], 990.0);

    // No-fly zones come along for the map.
    let uavs = start_uavs("urban-nofly-n20");
    let body = json!({"swarm_id": "urban", "scenario": "urban-nofly-n20", "planner": "hover", "uavs": uavs});
    assert_eq!(post(&app, "/v1/plan", &body).await.status, StatusCode::OK);
    let r = get(&app, "/v1/swarms/urban/state").await;
    conforms("GET", "/v1/swarms/{id}/state", &r);
    let zones = Scenario::bundled("urban-nofly-n20").unwrap().no_fly_zones;
    assert!(!zones.is_empty());
    assert_eq!(
        r.json()["no_fly_zones"].as_array().unwrap().len(),
        zones.len()
    );
}

#[tokio::test]
async fn field_grid_is_coarse_bounded_and_exact_at_cell_centres() {
    let app = app(ready_state());
    let r = get(&app, "/v1/scenarios/paper-n20/field").await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    conforms("GET", "/v1/scenarios/{name}/field", &r);
    let v = r.json();
    assert_eq!((v["nx"].as_u64(), v["ny"].as_u64()), (Some(50), Some(50)));
    assert_eq!(v["cell_w"], 20.0);
    let values: Vec<f64> = v["values"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(values.len(), 2500);
    let max = v["max"].as_f64().unwrap();
    assert!(max > 0.0 && max.is_finite());
    assert_eq!(values.iter().cloned().fold(0.0, f64::max), max);
    // Cell (ix = 3, iy = 11) is centred at (70, 230): row-major with y outer, row 0 south.
    let s = Scenario::bundled("paper-n20").unwrap();
    let want = s
        .field
        .value(skycover::model::field::Vec2::new(70.0, 230.0));
    assert!((values[11 * 50 + 3] - want).abs() < 1e-12);
    assert_eq!(v["hub"], json!({"x": 500.0, "y": 500.0}));

    for (cells, n) in [("1", 1), ("200", 200), ("7", 7)] {
        let r = get(
            &app,
            &format!("/v1/scenarios/large-n200/field?cells={cells}"),
        )
        .await;
        assert_eq!(r.status, StatusCode::OK, "{}", r.text);
        conforms("GET", "/v1/scenarios/{name}/field", &r);
        let v = r.json();
        let (nx, ny) = (v["nx"].as_u64().unwrap(), v["ny"].as_u64().unwrap());
        assert_eq!(nx.max(ny), n);
        assert_eq!(v["values"].as_array().unwrap().len() as u64, nx * ny);
    }
    // A repeated `cells` (schemathesis sent `cells=null&cells=null`) is a bad value like any other.
    for bad in [
        "201",
        "0",
        "-1",
        "abc",
        "1e3",
        "100000000000000000000000",
        "5&cells=6",
        "null&cells=null",
    ] {
        let r = get(&app, &format!("/v1/scenarios/paper-n20/field?cells={bad}")).await;
        let e = assert_error(&r, StatusCode::UNPROCESSABLE_ENTITY, "invalid_value");
        assert_eq!(e["field"], "cells");
        conforms("GET", "/v1/scenarios/{name}/field", &r);
    }
    let r = get(&app, "/v1/scenarios/nope/field").await;
    assert_error(&r, StatusCode::NOT_FOUND, "unknown_scenario");
    conforms("GET", "/v1/scenarios/{name}/field", &r);
}

#[test]
fn the_store_bounds_the_links_it_keeps() {
    let mut s = SwarmStore::new(4, 4);
    let rec = SwarmRecord {
        time_ms: 1,
        planner: "hover".into(),
        coverage_interest: 0.0,
        connected_fraction: 1.0,
        energy_j: 0.0,
        reward: 0.0,
    };
    let view = SwarmView {
        links: (0..(MAX_LINKS as u32 + 100)).map(|i| (i, i + 1)).collect(),
        ..Default::default()
    };
    s.record_with_view("x", "paper-n20", rec, vec![], vec![], view);
    let e = s.get("x").unwrap();
    assert_eq!(e.view.links.len(), MAX_LINKS);
    assert!(e.view.links_truncated);
}

#[test]
fn demo_options_are_checked_against_the_catalog() {
    let st = ready_state();
    assert!(demo::check(&st, &DemoOptions::default()).is_ok());
    let bad = |planner: &str, scenario: &str| {
        demo::check(
            &st,
            &DemoOptions {
                planner: planner.into(),
                scenario: scenario.into(),
                ..Default::default()
            },
        )
        .unwrap_err()
        .to_string()
    };
    assert!(bad("nope", "paper-n20").contains("--demo-planner"));
    assert!(bad("convex", "nope").contains("--demo-scenario"));
    assert!(bad("ddpg:paper-n15", "paper-n20").contains("N = 15"));
}

#[tokio::test]
async fn the_demo_flies_through_the_plan_path_and_restarts_its_episode() {
    // A three-period episode so the restart is seen quickly.
    let mut sc = Scenario::bundled("paper-n20").unwrap();
    sc.name = "short-episode".into();
    sc.episode_length = 3;
    let start = sc.start.clone();
    let catalog = Catalog::new(vec![sc], PlannerRegistry::builtin()).unwrap();
    let st = AppState::with_catalog(ServerConfig::default(), catalog);
    let opts = DemoOptions {
        planner: "lloyd".into(),
        scenario: "short-episode".into(),
        period: Duration::from_millis(60),
    };
    demo::check(&st, &opts).unwrap();
    let task = tokio::spawn(demo::run(st.clone(), opts));
    let app = app(st.clone());
    let deadline = Instant::now() + Duration::from_secs(60);
    let (mut moved, mut restarted) = (false, false);
    while Instant::now() < deadline && !(moved && restarted) {
        tokio::time::sleep(Duration::from_millis(10)).await;
        let r = get(&app, &format!("/v1/swarms/{DEMO_SWARM}/state")).await;
        if r.status != StatusCode::OK {
            continue;
        }
        let v = r.json();
        let calls = v["calls"].as_u64().unwrap();
        let at_start = v["positions"]
            .as_array()
            .unwrap()
            .iter()
            .zip(&start)
            .all(|(p, s)| p["x"] == s.x && p["y"] == s.y);
        if calls >= 2 && !at_start {
            moved = true;
        }
        // Calls 1, 4, 7, ... start an episode from the start positions, each UAV with what it
        // senses hovering there (a scenario that is not told its field needs them).
        if calls > 1 && at_start {
            assert!(
                v["positions"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .all(|p| p["sensed"].as_f64().is_some_and(|x| x >= 0.0)),
                "{v}"
            );
            assert_eq!(calls % 3, 1, "restarts after episode_length periods");
            restarted = true;
        }
    }
    task.abort();
    let _ = task.await;
    assert!(moved, "the demo swarm moved");
    assert!(restarted, "the demo restarted its episode");
    let m = get(&app, &format!("/v1/swarms/{DEMO_SWARM}/metrics"))
        .await
        .json();
    assert!(m["history"].as_array().unwrap().len() >= 4);
    assert!(m["history"]
        .as_array()
        .unwrap()
        .iter()
        .all(|h| h["planner"] == "lloyd"));
}

#[tokio::test]
async fn the_demo_flies_a_scenario_that_is_not_told_its_field() {
    let mut sc = Scenario::bundled("paper-n20").unwrap();
    sc.name = "blind".into();
    sc.field_knowledge = skycover::model::belief::FieldKnowledge::Sensed;
    let catalog = Catalog::new(vec![sc], PlannerRegistry::builtin()).unwrap();
    let st = AppState::with_catalog(ServerConfig::default(), catalog);
    let opts = DemoOptions {
        planner: "convex".into(),
        scenario: "blind".into(),
        period: Duration::from_millis(50),
    };
    demo::check(&st, &opts).unwrap();
    // Its first period plans from the start's sensed values (it was refused without them).
    demo::trial(&st, &opts).await.unwrap();
}
