//! The planner service: every route and robustness case through the router without a socket
//! (`oneshot`), one real server on 127.0.0.1:0 (graceful shutdown, header-read timeout), the
//! Prometheus output checked by `promtool`, and the OpenAPI document checked against the router
//! and against real responses.

use crate::common;

use axum::body::Body;
use axum::http::{header, Request, StatusCode};
use axum::Router;
use common::{conforms, get, openapi, post, post_raw, send, start_uavs, Resp};
use rand::{Rng, SeedableRng};
use serde_json::{json, Value};
use skycover::api::{EvaluateRequest, SwarmState};
use skycover::model::scenario::Scenario;
use skycover::model::swarm::Command;
use skycover::model::World;
use skycover::planner::{Plan, PlanError, Planner};
use skycover::server::swarms::{SwarmRecord, SwarmStore};
use skycover::server::{
    app, load_catalog, run, AppState, Catalog, PlannerRegistry, ServerConfig, ROUTES,
};
use std::collections::{BTreeSet, HashMap};
use std::f64::consts::TAU;
use std::sync::Arc;
use std::time::{Duration, Instant};

// ---------------------------------------------------------------------------------------------
// Test planners (never registered by the service itself).

/// A fixed-N planner standing in for a loaded policy (the registry refuses other sizes).
struct FixedN(usize);
impl Planner for FixedN {
    fn name(&self) -> &str {
        "fixed3"
    }
    fn plan(&self, _w: &World, s: &SwarmState) -> Result<Plan, PlanError> {
        Ok(Plan {
            commands: vec![
                Command {
                    speed: 1.0,
                    heading: 0.5
                };
                s.ids.len()
            ],
            fallback: None,
        })
    }
    fn description(&self) -> String {
        "test policy with a fixed N".into()
    }
    fn swarm_size(&self) -> Option<usize> {
        Some(self.0)
    }
}

/// A policy that checks N itself (registered without a fixed n): its PlanError reaches the client.
struct SelfChecking;
impl Planner for SelfChecking {
    fn name(&self) -> &str {
        "selfcheck5"
    }
    fn plan(&self, _w: &World, s: &SwarmState) -> Result<Plan, PlanError> {
        if s.ids.len() != 5 {
            return Err(PlanError {
                code: "swarm_size",
                message: format!("trained for N = 5, got {}", s.ids.len()),
            });
        }
        Ok(Plan {
            commands: vec![Command::HOVER; 5],
            fallback: None,
        })
    }
}

/// Returns out-of-range and non-finite commands: the service must sanitize them.
struct Wild;
impl Planner for Wild {
    fn name(&self) -> &str {
        "wild"
    }
    fn plan(&self, _w: &World, s: &SwarmState) -> Result<Plan, PlanError> {
        let bad = [
            Command {
                speed: f64::NAN,
                heading: 1.0,
            },
            Command {
                speed: 1e9,
                heading: -1.0,
            },
            Command {
                speed: -5.0,
                heading: 100.0,
            },
            Command {
                speed: 3.0,
                heading: f64::INFINITY,
            },
        ];
        Ok(Plan {
            commands: (0..s.ids.len()).map(|i| bad[i % 4]).collect(),
            fallback: None,
        })
    }
}

/// Returns no commands at all.
struct Short;
impl Planner for Short {
    fn name(&self) -> &str {
        "short"
    }
    fn plan(&self, _w: &World, _s: &SwarmState) -> Result<Plan, PlanError> {
        Ok(Plan {
            commands: vec![],
            fallback: None,
        })
    }
}

/// Panics.
struct Panicky;
impl Planner for Panicky {
    fn name(&self) -> &str {
        "panicky"
    }
    fn plan(&self, _w: &World, _s: &SwarmState) -> Result<Plan, PlanError> {
        panic!("planner bug")
    }
}

/// Sleeps, then hovers (for timeouts, shedding and graceful shutdown).
struct Slow(Duration);
impl Planner for Slow {
    fn name(&self) -> &str {
        "slow"
    }
    fn plan(&self, _w: &World, s: &SwarmState) -> Result<Plan, PlanError> {
        std::thread::sleep(self.0);
        Ok(Plan {
            commands: vec![Command::HOVER; s.ids.len()],
            fallback: Some("slept".into()),
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Helpers.

fn test_catalog(slow: Duration) -> Catalog {
    let mut c = load_catalog(None, None).expect("bundled catalog");
    let mut r: PlannerRegistry = c.planners.clone();
    r.add(Arc::new(FixedN(3))).unwrap();
    r.add(Arc::new(Wild)).unwrap();
    r.add(Arc::new(SelfChecking)).unwrap();
    r.add(Arc::new(Short)).unwrap();
    r.add(Arc::new(Panicky)).unwrap();
    r.add(Arc::new(Slow(slow))).unwrap();
    c.planners = r;
    c
}

fn state_with(config: ServerConfig) -> Arc<AppState> {
    AppState::with_catalog(config, test_catalog(Duration::from_millis(400)))
}

fn router() -> Router {
    app(state_with(ServerConfig::default()))
}

/// Assert an error: status, JSON error body with this code, message containing `needle`.
fn assert_error(r: &Resp, status: StatusCode, code: &str, needle: &str) -> Value {
    assert_eq!(r.status, status, "body: {}", r.text);
    let v = r.json();
    let e = &v["error"];
    assert_eq!(e["code"], code, "body: {}", r.text);
    let msg = e["message"].as_str().expect("message");
    assert!(
        msg.contains(needle),
        "message {msg:?} should mention {needle:?}"
    );
    assert!(
        v.as_object().unwrap().len() == 1,
        "only `error` at the top: {}",
        r.text
    );
    e.clone()
}

fn plan_body(planner: &str, uavs: Vec<Value>) -> Value {
    json!({"scenario": "paper-n20", "planner": planner, "uavs": uavs})
}

// ---------------------------------------------------------------------------------------------
// Routes.

#[tokio::test]
async fn health_and_readiness() {
    let app = router();
    let r = get(&app, "/healthz").await;
    assert_eq!(r.status, StatusCode::OK);
    assert_eq!(r.json(), json!({"status": "ok"}));
    let r = get(&app, "/readyz").await;
    assert_eq!(
        r.json(),
        json!({"status": "ready", "swarm_store": {"backend": "memory", "state": "up"}})
    );

    // Before the catalog is loaded: alive, not ready, the API says so.
    let loading = app_loading();
    assert_eq!(get(&loading, "/healthz").await.status, StatusCode::OK);
    assert_error(
        &get(&loading, "/readyz").await,
        StatusCode::SERVICE_UNAVAILABLE,
        "not_ready",
        "loading",
    );
    assert_error(
        &post(
            &loading,
            "/v1/plan",
            &plan_body("hover", start_uavs("paper-n20")),
        )
        .await,
        StatusCode::SERVICE_UNAVAILABLE,
        "not_ready",
        "loading",
    );
}

fn app_loading() -> Router {
    app(AppState::new(ServerConfig::default()))
}

#[tokio::test]
async fn scenarios_are_listed_and_resolved() {
    let app = router();
    let v = get(&app, "/v1/scenarios").await.json();
    assert_eq!(v["default"], "paper-n20");
    let ns: HashMap<String, u64> = v["scenarios"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            (
                s["name"].as_str().unwrap().to_string(),
                s["n"].as_u64().unwrap(),
            )
        })
        .collect();
    // docs/model.md: paper-n15, paper-n20 (N = 15, 20); the bundled urban and large scenarios.
    assert_eq!(ns["paper-n15"], 15);
    assert_eq!(ns["paper-n20"], 20);
    assert_eq!(ns["urban-nofly-n20"], 20);
    assert_eq!(ns["large-n200"], 200);

    let r = get(&app, "/v1/scenarios/paper-n20").await;
    assert_eq!(r.status, StatusCode::OK);
    let expected = serde_json::to_value(Scenario::bundled("paper-n20").unwrap().to_file()).unwrap();
    assert_eq!(r.json(), expected);
    // The served file is itself a valid scenario with docs/model.md's paper values.
    let s = Scenario::from_value(r.json(), "served").unwrap();
    assert_eq!(
        (s.r_s, s.r_c, s.e0, s.v_max, s.n()),
        (80.0, 160.0, 8.0, 20.0, 20)
    );

    let e = assert_error(
        &get(&app, "/v1/scenarios/nope").await,
        StatusCode::NOT_FOUND,
        "unknown_scenario",
        "\"nope\"",
    );
    assert!(
        e["message"].as_str().unwrap().contains("paper-n20"),
        "lists the known ones"
    );
}

/// `GET /v1/scenarios/{name}/start` answers the `uavs` of a first plan call: docs/model.md's
/// ring (the sink u0 at the hub (500, 500), UAV j at 10 m and angle 2 pi (j - 1) / (N - 1)),
/// which `POST /v1/plan` takes as it is, without a size warning.
#[tokio::test]
async fn a_scenarios_start_is_served_as_the_uavs_of_a_plan() {
    let app = router();
    let r = get(&app, "/v1/scenarios/paper-n15/start").await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    conforms("GET", "/v1/scenarios/{name}/start", &r);
    let v = r.json();
    assert_eq!(
        (v["scenario"].as_str(), v["sink"].as_str()),
        (Some("paper-n15"), Some("u0"))
    );
    let uavs = v["uavs"].as_array().unwrap();
    assert_eq!(uavs.len(), 15);
    for (j, u) in uavs.iter().enumerate() {
        assert_eq!(u["id"], format!("u{j}"));
        let (x, y) = (u["x"].as_f64().unwrap(), u["y"].as_f64().unwrap());
        let want = if j == 0 {
            (500.0, 500.0)
        } else {
            let t = 2.0 * std::f64::consts::PI * (j - 1) as f64 / 14.0;
            (500.0 + 10.0 * t.cos(), 500.0 + 10.0 * t.sin())
        };
        assert!(
            (x - want.0).abs() < 1e-9 && (y - want.1).abs() < 1e-9,
            "u{j}: ({x}, {y})"
        );
    }
    let plan = post(
        &app,
        "/v1/plan",
        &json!({"scenario": "paper-n15", "planner": "hover", "uavs": v["uavs"]}),
    )
    .await;
    assert_eq!(plan.status, StatusCode::OK, "{}", plan.text);
    assert_eq!(plan.json()["warnings"], json!([]));
    assert_error(
        &get(&app, "/v1/scenarios/nope/start").await,
        StatusCode::NOT_FOUND,
        "unknown_scenario",
        "\"nope\"",
    );
}

/// A plan for a swarm of another size than the scenario's `uav_count` is planned for the UAVs
/// listed, with a warning that says both numbers.
#[tokio::test]
async fn a_swarm_of_another_size_than_the_scenarios_is_planned_with_a_warning() {
    let app = router();
    let inline = json!({"name": "three", "uav_count": 3, "area": {"width": 200.0, "height": 100.0},
        "field": [{"x": 50.0, "y": 50.0, "sigma": 30.0, "beta": 1.0}]});
    let body = json!({"scenario": inline, "planner": "hover",
        "uavs": [{"id": "a", "x": 50.0, "y": 50.0}, {"id": "b", "x": 150.0, "y": 50.0}]});
    let r = post(&app, "/v1/plan", &body).await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    conforms("POST", "/v1/plan", &r);
    let w = &r.json()["warnings"];
    assert_eq!(w.as_array().unwrap().len(), 1, "{w}");
    assert_eq!(
        (w[0]["field"].as_str(), w[0]["id"].as_str()),
        (Some("uavs"), Some(""))
    );
    assert_eq!(w[0]["reported"], 2.0);
    let msg = w[0]["message"].as_str().unwrap();
    assert!(
        msg.contains("made for 3 UAVs") && msg.contains("has 2"),
        "{msg}"
    );
    assert_eq!(r.json()["commands"].as_array().unwrap().len(), 2);
}

#[tokio::test]
async fn scenario_directory_is_loaded_and_errors_name_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let mut file = Scenario::bundled("paper-n15").unwrap().to_file();
    file.name = Some("extra-n15".into());
    std::fs::write(
        dir.path().join("extra.json"),
        serde_json::to_string(&file).unwrap(),
    )
    .unwrap();
    std::fs::write(dir.path().join("notes.txt"), "ignored").unwrap();
    let cat = load_catalog(Some(dir.path()), None).unwrap();
    assert!(cat.scenarios.contains_key("extra-n15"));
    assert_eq!(cat.scenarios.len(), 5);

    let mut bad = serde_json::to_value(&file).unwrap();
    bad["r_s"] = json!(-1.0);
    std::fs::write(dir.path().join("bad.json"), bad.to_string()).unwrap();
    let err = format!("{:#}", load_catalog(Some(dir.path()), None).unwrap_err());
    assert!(err.contains("bad.json") && err.contains("r_s"), "{err}");

    // The policy hook accepts a directory and loads nothing yet; a missing one is an error.
    assert!(skycover::server::load_policies(dir.path())
        .unwrap()
        .is_empty());
    assert!(skycover::server::load_policies(&dir.path().join("missing")).is_err());
}

#[tokio::test]
async fn planners_are_listed_with_fixed_n() {
    let r = get(&router(), "/v1/planners").await;
    let v = r.json();
    let list = v["planners"].as_array().unwrap();
    let hover = list.iter().find(|p| p["name"] == "hover").unwrap();
    assert!(hover.get("n").is_none(), "hover plans for any N");
    let fixed = list.iter().find(|p| p["name"] == "fixed3").unwrap();
    assert_eq!(fixed["n"], 3);
    assert_eq!(fixed["description"], "test policy with a fixed N");
    // The service's own registry: the built-in planners, each bundled policy with its N, and
    // the `ddpg` selector.
    let real = app(AppState::with_catalog(
        ServerConfig::default(),
        load_catalog(None, None).unwrap(),
    ));
    let v = get(&real, "/v1/planners").await.json();
    let names: Vec<&str> = v["planners"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "convex",
            "convex-disc",
            "ddpg",
            "ddpg:general",
            "ddpg:paper-n15",
            "ddpg:paper-n20",
            "hover",
            "lawnmower",
            "lloyd"
        ],
        "{names:?}"
    );
    let listed = v["planners"].as_array().unwrap();
    let n_of = |name: &str| listed.iter().find(|p| p["name"] == name).unwrap()["n"].clone();
    assert_eq!(n_of("ddpg:paper-n15"), 15);
    assert_eq!(n_of("ddpg:paper-n20"), 20);
    assert!(n_of("ddpg").is_null(), "the general policy takes any N");
    assert!(n_of("ddpg:general").is_null());
    let ddpg = listed.iter().find(|p| p["name"] == "ddpg").unwrap();
    assert!(
        ddpg["description"]
            .as_str()
            .unwrap()
            .contains("general policy ddpg:general"),
        "{ddpg}"
    );
}

#[tokio::test]
async fn hover_plan_matches_the_model() {
    let app = router();
    let uavs = start_uavs("paper-n20");
    let r = post(&app, "/v1/plan", &plan_body("hover", uavs.clone())).await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    let v = r.json();
    assert_eq!(v["planner"], "hover");
    assert!(v.get("fallback").is_none());
    let cmds = v["commands"].as_array().unwrap();
    assert_eq!(cmds.len(), 20);
    for (c, u) in cmds.iter().zip(&uavs) {
        assert_eq!(c["id"], u["id"], "request order");
        assert_eq!(c["speed"], 0.0);
    }
    // Independent expectations (docs/model.md): hovering costs nothing; M = 4 samples at each
    // position, so I = 4 sum delta(p_i); the 10 m ring is connected (r_c = 160 m) and no pair
    // is farther than d_th = sqrt(3) 80 m, so S = 0, C = 20 and r = I + 20.
    let s = Scenario::bundled("paper-n20").unwrap();
    let interest: f64 = s.start.iter().map(|p| 4.0 * s.field.value(*p)).sum();
    let m = &v["metrics"];
    assert_eq!(m["scenario"], "paper-n20");
    assert!((m["terms"]["interest"].as_f64().unwrap() - interest).abs() < 1e-9 * interest.max(1.0));
    assert_eq!(m["terms"]["spread"], 0.0);
    assert_eq!(m["terms"]["connected"], 20.0);
    assert_eq!(m["terms"]["energy_j"], 0.0);
    assert!((m["reward"].as_f64().unwrap() - (interest + 20.0)).abs() < 1e-9 * interest.max(1.0));
    assert_eq!(m["coverage"]["connected_fraction"], 1.0);
    assert_eq!(m["coverage"]["energy_j"], 0.0);
    let ci = m["coverage"]["coverage_interest"].as_f64().unwrap();
    assert!(
        ci > 0.0 && ci < 1.0,
        "a 20 m cluster covers part of a 1 km field: {ci}"
    );
    assert!(v["elapsed_ms"].as_f64().unwrap() >= 0.0);

    // N = 200 (large-n200) plans too.
    let big =
        json!({"scenario": "large-n200", "planner": "hover", "uavs": start_uavs("large-n200")});
    let r = post(&app, "/v1/plan", &big).await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    assert_eq!(r.json()["commands"].as_array().unwrap().len(), 200);
}

#[tokio::test]
async fn noisy_reports_within_the_tolerance_are_warnings_and_beyond_it_422() {
    let app = router();
    let uavs = start_uavs("paper-n20");
    // One period of flight outside the area (tau v_max = 20 m): just inside the line is a
    // warning with the clamped value, just beyond it a 422 naming the field.
    for (field, value, used) in [("x", 1020.0, 1000.0), ("y", -20.0, 0.0)] {
        let mut body = plan_body("convex", uavs.clone());
        body["uavs"][3][field] = json!(value);
        let r = post(&app, "/v1/plan", &body).await;
        assert_eq!(r.status, StatusCode::OK, "{}", r.text);
        let w = &r.json()["warnings"];
        assert_eq!(w.as_array().unwrap().len(), 1, "{w}");
        assert_eq!(w[0]["id"], "u3");
        assert_eq!(w[0]["field"], format!("uavs[3].{field}"));
        assert_eq!(w[0]["reported"], value);
        assert_eq!(w[0]["used"], used);
        let beyond = if value > 0.0 {
            value + 0.01
        } else {
            value - 0.01
        };
        body["uavs"][3][field] = json!(beyond);
        let e = assert_error(
            &post(&app, "/v1/plan", &body).await,
            StatusCode::UNPROCESSABLE_ENTITY,
            "invalid_value",
            "outside the area",
        );
        assert_eq!(e["field"], format!("uavs[3].{field}"));
    }
    // A slightly negative sensed value (the issue's -0.01) is read as 0.
    let mut body = plan_body("hover", uavs.clone());
    body["uavs"][2]["sensed"] = json!(-0.01);
    let r = post(&app, "/v1/plan", &body).await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    let v = r.json();
    assert_eq!(v["warnings"][0]["field"], "uavs[2].sensed");
    assert_eq!(v["warnings"][0]["used"], 0.0);
    // A clean request has an empty list, and every response says how long its commands hold.
    let r = post(&app, "/v1/plan", &plan_body("hover", uavs.clone())).await;
    let v = r.json();
    assert_eq!(v["warnings"], json!([]));
    assert_eq!(v["missing"], json!([]));
    assert_eq!(v["valid_for_s"], 1.0);
}

#[tokio::test]
async fn missing_uavs_are_planned_around_listed_and_counted() {
    let app = router();
    let uavs = start_uavs("paper-n20");
    // A fixed-N policy: the missing UAV must be made up for it to plan at all.
    let mut body = plan_body("ddpg:paper-n20", uavs.clone());
    body["swarm_id"] = json!("lossy");
    let r = post(&app, "/v1/plan", &body).await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    let first = r.json();
    // u7's report is lost: the N = 20 policy still plans (19 reported, 1 remembered), and no
    // command is returned for u7.
    let c7 = first["commands"][7].clone();
    let mut lossy: Vec<Value> = uavs.clone();
    lossy.remove(7);
    let mut body = plan_body("ddpg:paper-n20", lossy.clone());
    body["swarm_id"] = json!("lossy");
    let r = post(&app, "/v1/plan", &body).await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    let v = r.json();
    assert_eq!(v["commands"].as_array().unwrap().len(), 19);
    assert!(v["commands"]
        .as_array()
        .unwrap()
        .iter()
        .all(|c| c["id"] != "u7"));
    assert_eq!(
        v["missing"].as_array().unwrap().len(),
        1,
        "{}",
        v["missing"]
    );
    assert_eq!(v["missing"][0]["id"], "u7");
    assert_eq!(v["missing"][0]["calls"], 1);
    // Assumed where its first command took it (one period of it, then holding).
    let (speed, heading) = (
        c7["speed"].as_f64().unwrap(),
        c7["heading"].as_f64().unwrap(),
    );
    let x = uavs[7]["x"].as_f64().unwrap() + speed * heading.cos();
    let y = uavs[7]["y"].as_f64().unwrap() + speed * heading.sin();
    assert!((v["missing"][0]["x"].as_f64().unwrap() - x).abs() < 1e-9);
    assert!((v["missing"][0]["y"].as_f64().unwrap() - y).abs() < 1e-9);
    // Without a swarm_id there is nothing to remember: the fixed-N policy refuses 19 UAVs.
    assert_error(
        &post(&app, "/v1/plan", &plan_body("ddpg:paper-n20", lossy)).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "swarm_size",
        "N = 20",
    );
    let text = get(&app, "/metrics").await.text;
    let total = text
        .lines()
        .find(|l| l.starts_with("skycover_missing_uavs_total"))
        .unwrap_or_else(|| panic!("no missing counter in:\n{text}"));
    assert!(
        total.split(' ').nth(1).unwrap().parse::<f64>().unwrap() >= 1.0,
        "{total}"
    );
    assert!(
        text.contains("skycover_swarm_missing_uavs{swarm_id=\"lossy\"} 1"),
        "per-swarm gauge missing:\n{text}"
    );
}

#[tokio::test]
async fn planner_output_is_forced_into_range() {
    let app = router();
    let uavs = start_uavs("paper-n20");
    let v = post(&app, "/v1/plan", &plan_body("wild", uavs.clone()))
        .await
        .json();
    for c in v["commands"].as_array().unwrap() {
        let (s, h) = (c["speed"].as_f64().unwrap(), c["heading"].as_f64().unwrap());
        assert!((0.0..=20.0).contains(&s), "speed {s}");
        assert!((0.0..TAU).contains(&h), "heading {h}");
    }
    let e = v["metrics"]["coverage"]["energy_j"].as_f64().unwrap();
    assert!(e.is_finite() && e > 0.0);

    let v = post(&app, "/v1/plan", &plan_body("short", uavs))
        .await
        .json();
    assert_eq!(v["commands"].as_array().unwrap().len(), 20);
    assert!(v["fallback"]
        .as_str()
        .unwrap()
        .contains("returned 0 commands for 20 UAVs"));
}

/// An inline scenario posted again, in any key order, is prepared once: the later calls find it
/// ready and answer exactly what a service that keeps nothing answers; a changed scenario is
/// prepared anew, and a budget of 0 keeps nothing.
#[tokio::test]
async fn an_inline_scenario_posted_again_is_prepared_once() {
    let st = state_with(ServerConfig::default());
    let cached = app(st.clone());
    let uncached_state = state_with(ServerConfig {
        inline_cache_bytes: 0,
        ..Default::default()
    });
    let uncached = app(uncached_state.clone());
    let uavs = r#"[{"id": "a", "x": 50.0, "y": 50.0}, {"id": "b", "x": 150.0, "y": 50.0}]"#;
    let body = |scenario: &str| -> Value {
        serde_json::from_str(&format!(
            r#"{{"planner": "lloyd", "uavs": {uavs}, "scenario": {scenario}}}"#
        ))
        .unwrap()
    };
    let first = body(
        r#"{"name": "tiny", "uav_count": 2, "area": {"width": 200.0, "height": 100.0},
            "field": [{"x": 50.0, "y": 50.0, "sigma": 30.0, "beta": 1.0}]}"#,
    );
    let reordered = body(
        r#"{"field": [{"beta": 1.0, "sigma": 30.0, "y": 50.0, "x": 50.0}],
            "area": {"height": 100.0, "width": 200.0}, "uav_count": 2, "name": "tiny"}"#,
    );
    let changed = body(
        r#"{"name": "tiny", "uav_count": 2, "area": {"width": 200.0, "height": 100.0},
            "field": [{"x": 50.0, "y": 50.0, "sigma": 30.0, "beta": 2.0}]}"#,
    );
    // The answer without its timings, and the time spent preparing the scenario.
    let answer = |r: Resp| -> (Value, f64) {
        assert_eq!(r.status, StatusCode::OK, "{}", r.text);
        let mut v = r.json();
        let o = v.as_object_mut().unwrap();
        let elapsed = o.remove("elapsed_ms").unwrap();
        let timing = o.remove("timing").unwrap();
        assert_eq!(timing["plan_ms"], elapsed);
        assert!(timing["queued_ms"].as_f64().unwrap() >= 0.0, "{timing}");
        (v, timing["prepare_ms"].as_f64().unwrap())
    };
    for (call, b) in [&first, &reordered, &reordered, &changed]
        .into_iter()
        .enumerate()
    {
        let (a, prepare_ms) = answer(post(&cached, "/v1/plan", b).await);
        let (fresh, fresh_prepare_ms) = answer(post(&uncached, "/v1/plan", b).await);
        assert_eq!(a, fresh, "call {call}");
        assert!(
            fresh_prepare_ms > 0.0,
            "call {call}: a new scenario is prepared"
        );
        let new = call == 0 || call == 3;
        assert_eq!(
            prepare_ms > 0.0,
            new,
            "call {call}: {prepare_ms} ms preparing"
        );
    }
    let s = st.prepared.stats();
    assert_eq!((s.entries, s.hits, s.misses), (2, 2, 2));
    assert_eq!(uncached_state.prepared.stats().entries, 0);
}

#[tokio::test]
async fn inline_scenarios_are_validated_and_bounded() {
    let app = router();
    let inline = json!({"name": "tiny", "uav_count": 2, "area": {"width": 200.0, "height": 100.0},
        "field": [{"x": 50.0, "y": 50.0, "sigma": 30.0, "beta": 1.0}]});
    let body = json!({"scenario": inline, "planner": "hover",
        "uavs": [{"id": "a", "x": 50.0, "y": 50.0}, {"id": "b", "x": 150.0, "y": 50.0}]});
    let r = post(&app, "/v1/plan", &body).await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    let v = r.json();
    assert_eq!(v["metrics"]["scenario"], "tiny");
    // 100 m apart with r_c = 160 m: both connected.
    assert_eq!(v["metrics"]["coverage"]["connected_fraction"], 1.0);

    let mut bad = body.clone();
    bad["scenario"]["field"][0]["sigma"] = json!(-1.0);
    let e = assert_error(
        &post(&app, "/v1/plan", &bad).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "invalid_scenario",
        "sigma",
    );
    assert_eq!(e["field"], "scenario.field[0].sigma");

    let mut unknown = body.clone();
    unknown["scenario"]["colour"] = json!("red");
    assert_error(
        &post(&app, "/v1/plan", &unknown).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "invalid_scenario",
        "colour",
    );

    // 2000 x 2000 cells x (100 bases + 2 UAVs) is past the work limit: refused before any work.
    let mut huge = body.clone();
    huge["scenario"]["area"] = json!({"width": 2000.0, "height": 2000.0});
    huge["scenario"]["metrics"] = json!({"cell": 1.0});
    huge["scenario"]["field"] = json!((0..100)
        .map(|k| json!({"x": k as f64, "y": 10.0, "sigma": 50.0, "beta": 1.0}))
        .collect::<Vec<_>>());
    let t = Instant::now();
    assert_error(
        &post(&app, "/v1/plan", &huge).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "scenario_too_large",
        "cell",
    );
    assert!(t.elapsed() < Duration::from_secs(2));

    let mut num = body.clone();
    num["scenario"] = json!(42);
    assert_error(
        &post(&app, "/v1/plan", &num).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "invalid_body",
        "scenario name (string) or an inline scenario (object)",
    );

    // Weights that overflow: refused, never sent as null.
    let mut over = body.clone();
    over["scenario"]["field"][0]["beta"] = json!(1e308);
    over["scenario"]["reward"] = json!({"w_interest": 1e308});
    let r = post(&app, "/v1/plan", &over).await;
    assert_error(
        &r,
        StatusCode::UNPROCESSABLE_ENTITY,
        "non_finite_result",
        "finite",
    );
}

#[tokio::test]
async fn evaluate_matches_the_cli_body() {
    let app = router();
    let uavs = start_uavs("paper-n20");
    let body = json!({"uavs": uavs});
    let r = post(&app, "/v1/evaluate", &body).await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    let v = r.json();
    assert_eq!(v["scenario"], "paper-n20", "the embedded default");
    // Same as the library's evaluate on the CLI's body.
    let world = World::new(Scenario::bundled("paper-n20").unwrap());
    let req: EvaluateRequest = serde_json::from_value(body.clone()).unwrap();
    let lib = serde_json::to_value(skycover::api::evaluate(&world, &req).unwrap()).unwrap();
    assert_eq!(v, lib);

    // One UAV east at full speed for one period: 20 m, 8 J/m -> 160 J.
    let mut cmds: Vec<Value> = (0..20)
        .map(|i| json!({"id": format!("u{i}"), "speed": 0.0, "heading": 0.0}))
        .collect();
    cmds[1] = json!({"id": "u1", "speed": 20.0, "heading": 0.0});
    let r = post(
        &app,
        "/v1/evaluate",
        &json!({"scenario": "paper-n15", "uavs": start_uavs("paper-n15"), "commands": cmds[..15]}),
    )
    .await;
    let v = r.json();
    assert_eq!(v["scenario"], "paper-n15");
    assert_eq!(v["terms"]["energy_j"], 160.0);
    let x1 = v["uavs"][1]["x"].as_f64().unwrap();
    assert!((x1 - 530.0).abs() < 1e-9, "510 + 20 m: {x1}");

    // The CLI's body still refuses a `scenario` field (deny_unknown_fields contract).
    assert!(serde_json::from_value::<EvaluateRequest>(
        json!({"scenario": "paper-n20", "uavs": []})
    )
    .is_err());

    assert_error(
        &post(
            &app,
            "/v1/evaluate",
            &json!({"scenario": "mars", "uavs": uavs}),
        )
        .await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "unknown_scenario",
        "mars",
    );
    let mut missing = cmds.clone();
    missing.pop();
    assert_error(
        &post(
            &app,
            "/v1/evaluate",
            &json!({"uavs": uavs, "commands": missing}),
        )
        .await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "missing_id",
        "u19",
    );
    let mut unknown = cmds.clone();
    unknown[0]["id"] = json!("zz");
    assert_error(
        &post(
            &app,
            "/v1/evaluate",
            &json!({"uavs": uavs, "commands": unknown}),
        )
        .await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "unknown_id",
        "zz",
    );
    let mut fast = cmds.clone();
    fast[2]["speed"] = json!(21.0);
    let e = assert_error(
        &post(
            &app,
            "/v1/evaluate",
            &json!({"uavs": uavs, "commands": fast}),
        )
        .await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "invalid_value",
        "speed",
    );
    assert_eq!(e["field"], "commands[2].speed");
    assert_error(
        &post(&app, "/v1/evaluate", &json!({"uavs": uavs, "extra": 1})).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "invalid_body",
        "unknown field `extra`",
    );
}

// ---------------------------------------------------------------------------------------------
// Robustness.

#[tokio::test]
async fn malformed_requests_get_json_4xx_naming_the_problem() {
    let app = router();
    let uavs = start_uavs("paper-n20");
    let good = plan_body("hover", uavs.clone());

    assert_error(
        &post_raw(&app, "/v1/plan", "{\"scenario\":").await,
        StatusCode::BAD_REQUEST,
        "malformed_json",
        "EOF",
    );
    assert_error(
        &post_raw(&app, "/v1/plan", &format!("{good} x")).await,
        StatusCode::BAD_REQUEST,
        "malformed_json",
        "trailing",
    );
    assert_error(
        &post_raw(&app, "/v1/plan", "[1,2").await,
        StatusCode::BAD_REQUEST,
        "malformed_json",
        "malformed JSON",
    );
    let e = assert_error(
        &post_raw(
            &app,
            "/v1/plan",
            r#"{"scenario":"paper-n20","planner":"hover","uavs":[{"id":"a","x":1e400,"y":1}]}"#,
        )
        .await,
        StatusCode::BAD_REQUEST,
        "number_out_of_range",
        "number out of range",
    );
    assert_eq!(e["field"], "uavs[0].x");
    assert_error(
        &post_raw(&app, "/v1/plan", "NaN").await,
        StatusCode::BAD_REQUEST,
        "malformed_json",
        "malformed JSON",
    );

    assert_error(
        &send(
            &app,
            "POST",
            "/v1/plan",
            Some("text/plain"),
            good.to_string(),
        )
        .await,
        StatusCode::UNSUPPORTED_MEDIA_TYPE,
        "unsupported_media_type",
        "text/plain",
    );
    assert_error(
        &send(&app, "POST", "/v1/plan", None, good.to_string()).await,
        StatusCode::UNSUPPORTED_MEDIA_TYPE,
        "unsupported_media_type",
        "missing Content-Type",
    );
    assert_eq!(
        send(
            &app,
            "POST",
            "/v1/plan",
            Some("application/json; charset=utf-8"),
            good.to_string()
        )
        .await
        .status,
        StatusCode::OK
    );

    let mut wrong = good.clone();
    wrong["uavs"][0]["x"] = json!("east");
    let e = assert_error(
        &post(&app, "/v1/plan", &wrong).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "invalid_body",
        "invalid type",
    );
    assert_eq!(e["field"], "uavs[0].x");
    let mut wrong = good.clone();
    wrong["uavs"] = json!({"id": "a"});
    assert_error(
        &post(&app, "/v1/plan", &wrong).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "invalid_body",
        "expected a sequence",
    );

    let mut missing = good.clone();
    missing.as_object_mut().unwrap().remove("planner");
    assert_error(
        &post(&app, "/v1/plan", &missing).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "invalid_body",
        "missing field `planner`",
    );
    let mut missing = good.clone();
    missing["uavs"][3].as_object_mut().unwrap().remove("y");
    let e = assert_error(
        &post(&app, "/v1/plan", &missing).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "invalid_body",
        "missing field `y`",
    );
    assert_eq!(e["field"], "uavs[3]");

    let mut unknown = good.clone();
    unknown["priority"] = json!(1);
    assert_error(
        &post(&app, "/v1/plan", &unknown).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "invalid_body",
        "unknown field `priority`",
    );
    let mut unknown = good.clone();
    unknown["uavs"][0]["z"] = json!(100.0);
    assert_error(
        &post(&app, "/v1/plan", &unknown).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "invalid_body",
        "unknown field `z`",
    );

    // One period of flight (20 m) outside is tolerated; beyond is an error.
    let mut out = good.clone();
    out["uavs"][2]["x"] = json!(1020.5);
    let e = assert_error(
        &post(&app, "/v1/plan", &out).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "invalid_value",
        "outside the area",
    );
    assert_eq!(e["field"], "uavs[2].x");
    let mut neg = good.clone();
    neg["uavs"][2]["y"] = json!(-20.1);
    assert_error(
        &post(&app, "/v1/plan", &neg).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "invalid_value",
        "outside the area",
    );
    let mut neg = good.clone();
    neg["uavs"][2]["sensed"] = json!(-1.0);
    assert_error(
        &post(&app, "/v1/plan", &neg).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "invalid_value",
        "sensed",
    );

    let mut dup = good.clone();
    dup["uavs"][5]["id"] = json!("u1");
    assert_error(
        &post(&app, "/v1/plan", &dup).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "duplicate_id",
        "\"u1\" appears twice",
    );
    let mut noid = good.clone();
    noid["uavs"][5]["id"] = json!("");
    assert_error(
        &post(&app, "/v1/plan", &noid).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "invalid_value",
        "id must be",
    );
    let mut sink = good.clone();
    sink["sink"] = json!("nobody");
    assert_error(
        &post(&app, "/v1/plan", &sink).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "unknown_id",
        "nobody",
    );

    assert_error(
        &post(&app, "/v1/plan", &plan_body("hover", vec![])).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "swarm_size",
        "empty",
    );
    let many: Vec<Value> = (0..1001)
        .map(|i| json!({"id": format!("u{i}"), "x": 500.0, "y": 500.0}))
        .collect();
    assert_error(
        &post(&app, "/v1/plan", &plan_body("hover", many)).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "swarm_size",
        "at most 1000",
    );
    let e = assert_error(
        &post(&app, "/v1/plan", &plan_body("fixed3", uavs.clone())).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "swarm_size",
        "N = 3",
    );
    assert!(e["message"].as_str().unwrap().contains("lists 20"));
    assert_eq!(
        post(&app, "/v1/plan", &plan_body("fixed3", uavs[..3].to_vec()))
            .await
            .status,
        StatusCode::OK
    );

    let mut sc = good.clone();
    sc["scenario"] = json!("atlantis");
    let e = assert_error(
        &post(&app, "/v1/plan", &sc).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "unknown_scenario",
        "atlantis",
    );
    assert!(e["message"]
        .as_str()
        .unwrap()
        .contains("paper-n20, urban-nofly-n20"));
    let e = assert_error(
        &post(&app, "/v1/plan", &plan_body("ddpg-mk2", uavs.clone())).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "unknown_planner",
        "\"ddpg-mk2\"",
    );
    assert!(
        e["message"].as_str().unwrap().contains("hover"),
        "lists the loaded planners"
    );
    // `ddpg` is the general policy, for any N (and says so); a fixed-N policy named explicitly
    // refuses a swarm of another size.
    let seven: Vec<Value> = uavs[..7].to_vec();
    let r = post(&app, "/v1/plan", &plan_body("ddpg", seven.clone())).await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    assert_eq!(r.json()["policy"], "ddpg:general", "{}", r.text);
    assert_eq!(r.json()["planner"], "ddpg");
    assert_error(
        &post(&app, "/v1/plan", &plan_body("ddpg:paper-n15", seven)).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "swarm_size",
        "15",
    );

    let mut id = good.clone();
    id["swarm_id"] = json!("");
    assert_error(
        &post(&app, "/v1/plan", &id).await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "invalid_value",
        "swarm_id",
    );

    // 3 MiB body: 413 (limit 2 MiB).
    let pad = " ".repeat(3 << 20);
    let big = format!("{{\"scenario\":\"paper-n20\",{pad}\"planner\":\"hover\",\"uavs\":[]}}");
    assert_error(
        &post_raw(&app, "/v1/plan", &big).await,
        StatusCode::PAYLOAD_TOO_LARGE,
        "body_too_large",
        "body limit",
    );

    // Routing errors.
    assert_error(
        &get(&app, "/v2/plan").await,
        StatusCode::NOT_FOUND,
        "not_found",
        "GET /v2/plan",
    );
    let r = get(&app, "/v1/plan").await;
    assert_error(
        &r,
        StatusCode::METHOD_NOT_ALLOWED,
        "method_not_allowed",
        "allowed: POST",
    );
    assert_error(
        &send(&app, "DELETE", "/v1/scenarios", None, Body::empty()).await,
        StatusCode::METHOD_NOT_ALLOWED,
        "method_not_allowed",
        "allowed: GET",
    );
}

#[tokio::test]
async fn a_planner_panic_is_a_json_500_and_the_service_goes_on() {
    let app = router();
    let r = post(
        &app,
        "/v1/plan",
        &plan_body("panicky", start_uavs("paper-n20")),
    )
    .await;
    let e = assert_error(
        &r,
        StatusCode::INTERNAL_SERVER_ERROR,
        "internal",
        "internal error",
    );
    assert!(
        !e["message"].as_str().unwrap().contains("planner bug"),
        "panic text is not leaked"
    );
    assert_eq!(
        post(
            &app,
            "/v1/plan",
            &plan_body("hover", start_uavs("paper-n20"))
        )
        .await
        .status,
        StatusCode::OK
    );
}

/// Random requests, valid and not, against every real planner path: never a 5xx, and every
/// 200 carries finite, in-range commands, one per UAV.
#[tokio::test]
async fn random_requests_never_fail_on_the_server_side() {
    let app = router();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for case in 0..300 {
        let n = rng.random_range(0..30usize);
        let uavs: Vec<Value> = (0..n)
            .map(|i| {
                let id = if rng.random_bool(0.03) { "dup".to_string() } else { format!("u{i}") };
                let mut u = json!({"id": id, "x": rng.random_range(-50.0..1050.0), "y": rng.random_range(-50.0..1050.0)});
                if rng.random_bool(0.2) {
                    u["sensed"] = json!(rng.random_range(-1.0..10.0));
                }
                u
            })
            .collect();
        let planner = ["hover", "wild", "short", "fixed3"][rng.random_range(0..4)];
        let scenario = ["paper-n20", "urban-nofly-n20", "paper-n15"][rng.random_range(0..3)];
        let mut body = json!({"scenario": scenario, "planner": planner, "uavs": uavs});
        if rng.random_bool(0.2) && n > 0 {
            body["sink"] = json!(format!("u{}", rng.random_range(0..n + 2)));
        }
        let r = post(&app, "/v1/plan", &body).await;
        assert!(
            r.status.is_success() || r.status.is_client_error(),
            "case {case}: {} {}",
            r.status,
            r.text
        );
        let v = r.json();
        if r.status == StatusCode::OK {
            let cmds = v["commands"].as_array().unwrap();
            assert_eq!(cmds.len(), n);
            for c in cmds {
                let (s, h) = (c["speed"].as_f64().unwrap(), c["heading"].as_f64().unwrap());
                assert!(
                    (0.0..=20.0).contains(&s) && (0.0..TAU).contains(&h),
                    "case {case}: {c}"
                );
            }
        } else {
            assert!(v["error"]["code"].is_string() && v["error"]["message"].is_string());
        }
    }
}

#[tokio::test]
async fn requests_past_the_timeout_get_503_timeout() {
    let cfg = ServerConfig {
        request_timeout: Duration::from_millis(150),
        ..Default::default()
    };
    let app = app(state_with(cfg));
    let r = post(
        &app,
        "/v1/plan",
        &plan_body("slow", start_uavs("paper-n20")),
    )
    .await;
    assert_error(
        &r,
        StatusCode::SERVICE_UNAVAILABLE,
        "timeout",
        "request timeout",
    );
    assert!(r.headers.contains_key(header::RETRY_AFTER));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn overload_is_shed_with_503_not_queued() {
    let cfg = ServerConfig {
        max_in_flight: 2,
        ..Default::default()
    };
    let app = app(state_with(cfg));
    let body = plan_body("slow", start_uavs("paper-n20"));
    let t = Instant::now();
    let tasks: Vec<_> = (0..6)
        .map(|_| {
            let (app, body) = (app.clone(), body.clone());
            tokio::spawn(async move { post(&app, "/v1/plan", &body).await })
        })
        .collect();
    // While the API is saturated, probes and scrapes still answer.
    tokio::time::sleep(Duration::from_millis(100)).await;
    assert_eq!(get(&app, "/healthz").await.status, StatusCode::OK);
    assert_eq!(get(&app, "/metrics").await.status, StatusCode::OK);
    let mut ok = 0;
    let mut shed = 0;
    for t in tasks {
        let r = t.await.unwrap();
        match r.status {
            StatusCode::OK => ok += 1,
            StatusCode::SERVICE_UNAVAILABLE => {
                assert_error(&r, StatusCode::SERVICE_UNAVAILABLE, "overloaded", "limit");
                assert_eq!(r.headers[header::RETRY_AFTER], "1");
                shed += 1;
            }
            s => panic!("unexpected {s}: {}", r.text),
        }
    }
    assert_eq!((ok, shed), (2, 4), "2 in flight, the rest shed");
    // Shed requests did not wait for the slow ones: everything took about one slow plan.
    assert!(
        t.elapsed() < Duration::from_millis(1500),
        "{:?}",
        t.elapsed()
    );
}

// ---------------------------------------------------------------------------------------------
// Swarm history and metrics.

fn rec(t: u64) -> SwarmRecord {
    SwarmRecord {
        time_ms: t,
        planner: "hover".into(),
        coverage_interest: 0.5,
        connected_fraction: 1.0,
        energy_j: 0.0,
        reward: 1.0,
    }
}

#[test]
fn swarm_store_is_a_bounded_lru_of_bounded_rings() {
    let mut s = SwarmStore::new(3, 4);
    for t in 0..10 {
        s.record("a", "paper-n20", rec(t), vec![], vec![]);
    }
    let a = s.get("a").unwrap();
    assert_eq!(a.calls, 10);
    assert_eq!(
        a.history.iter().map(|r| r.time_ms).collect::<Vec<_>>(),
        vec![6, 7, 8, 9]
    );
    s.record("b", "x", rec(0), vec![], vec![]);
    s.record("c", "x", rec(0), vec![], vec![]);
    s.record("a", "x", rec(11), vec![], vec![]); // a is now the most recent
    s.record("d", "x", rec(0), vec![], vec![]); // evicts b, the least recently used
    assert!(s.get("b").is_none());
    assert_eq!(s.len(), 3);
    assert_eq!(s.evicted(), 1);
    let order: Vec<&str> = s.recent(10).into_iter().map(|(k, _)| k).collect();
    assert_eq!(order, vec!["d", "a", "c"]);
    // However many ids clients invent, the store holds at most 3.
    for i in 0..10_000 {
        s.record(&format!("x{i}"), "x", rec(0), vec![], vec![]);
    }
    assert_eq!(s.len(), 3);
}

#[tokio::test]
async fn swarm_history_is_recorded_bounded_and_evicted() {
    let cfg = ServerConfig {
        swarm_history: 5,
        max_swarms: 3,
        ..Default::default()
    };
    let app = app(state_with(cfg));
    let uavs = start_uavs("paper-n20");
    for _ in 0..8 {
        let mut b = plan_body("hover", uavs.clone());
        b["swarm_id"] = json!("alpha");
        assert_eq!(post(&app, "/v1/plan", &b).await.status, StatusCode::OK);
    }
    let r = get(&app, "/v1/swarms/alpha/metrics").await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    let v = r.json();
    assert_eq!(v["calls"], 8);
    let hist = v["history"].as_array().unwrap();
    assert_eq!(hist.len(), 5, "ring of 5");
    assert!(hist
        .windows(2)
        .all(|w| w[0]["time_ms"].as_u64() <= w[1]["time_ms"].as_u64()));
    assert_eq!(hist[0]["planner"], "hover");
    assert_eq!(hist[0]["energy_j"], 0.0);
    assert_eq!(hist[0]["connected_fraction"], 1.0);
    assert_eq!(v["last_positions"].as_array().unwrap().len(), 20);
    assert_eq!(v["last_positions"][3], uavs[3]);
    assert_eq!(v["last_commands"][3]["speed"], 0.0);
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_millis() as u64;
    assert!(
        hist[4]["time_ms"].as_u64().unwrap().abs_diff(now) < 60_000,
        "unix ms"
    );

    for id in ["beta", "gamma", "delta"] {
        let mut b = plan_body("hover", uavs.clone());
        b["swarm_id"] = json!(id);
        post(&app, "/v1/plan", &b).await;
    }
    let v = get(&app, "/v1/swarms").await.json();
    let ids: Vec<&str> = v["swarms"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["swarm_id"].as_str().unwrap())
        .collect();
    assert_eq!(
        ids,
        vec!["delta", "gamma", "beta"],
        "alpha evicted, most recent first"
    );
    assert_eq!(v["max_swarms"], 3);
    assert_eq!(v["evicted"], 1);
    assert_error(
        &get(&app, "/v1/swarms/alpha/metrics").await,
        StatusCode::NOT_FOUND,
        "unknown_swarm",
        "alpha",
    );
}

async fn metrics_text(swarms: usize, gauge_swarms: usize) -> String {
    let cfg = ServerConfig {
        gauge_swarms,
        ..Default::default()
    };
    let app = app(state_with(cfg));
    let uavs = start_uavs("paper-n20");
    for i in 0..swarms {
        let mut b = plan_body("hover", uavs.clone());
        b["swarm_id"] = json!(format!("swarm \"{i}\"\\"));
        post(&app, "/v1/plan", &b).await;
    }
    post(&app, "/v1/plan", &plan_body("short", uavs.clone())).await; // a fallback
    get(&app, "/v1/swarms/nobody/metrics").await;
    get(&app, "/nowhere").await;
    let r = get(&app, "/metrics").await;
    assert_eq!(r.status, StatusCode::OK);
    assert!(r.headers[header::CONTENT_TYPE]
        .to_str()
        .unwrap()
        .starts_with("text/plain"));
    r.text
}

#[tokio::test]
async fn metrics_use_route_templates_and_bounded_swarm_labels() {
    let text = metrics_text(5, 2).await;
    assert!(
        text.contains(
            r#"skycover_http_requests_total{method="POST",path="/v1/plan",status="200"}"#
        ),
        "{text}"
    );
    assert!(
        text.contains(r#"path="/v1/swarms/{id}/metrics",status="404""#),
        "route template, not the raw id"
    );
    assert!(
        !text.contains("nobody") && !text.contains("nowhere"),
        "raw paths never become labels"
    );
    assert!(text.contains(r#"path="unmatched",status="404""#));
    assert!(text.contains("skycover_http_request_duration_seconds_bucket{"));
    assert!(text.contains(r#"skycover_planning_duration_seconds_bucket{planner="hover""#));
    assert!(text.contains("skycover_http_requests_in_flight"));
    let fallbacks = text
        .lines()
        .find(|l| l.starts_with(r#"skycover_plan_fallbacks_total{planner="short"}"#))
        .unwrap();
    assert!(fallbacks.split(' ').nth(1).unwrap().parse::<f64>().unwrap() >= 1.0);
    // Only the 2 most recent swarms get gauges; label values are escaped.
    let gauges: Vec<&str> = text
        .lines()
        .filter(|l| l.starts_with("skycover_swarm_reward{"))
        .collect();
    assert_eq!(gauges.len(), 2, "{gauges:?}");
    assert!(
        gauges
            .iter()
            .any(|l| l.contains(r#"swarm_id="swarm \"4\"\\""#)),
        "{gauges:?}"
    );
    assert!(text.contains("skycover_swarms_tracked 5"));
}

#[tokio::test]
async fn metrics_pass_promtool() {
    let text = metrics_text(3, 32).await;
    if !common::outside_tool(
        common::runs("promtool", &["--version"]),
        "promtool",
        "`apt-get update && apt-get install -y --no-install-recommends prometheus`: Debian ships promtool only in that package",
        "the promtool check of /metrics",
    ) {
        return;
    }
    let mut check = std::process::Command::new("promtool");
    check.args(["check", "metrics"]);
    let out = common::output_with_stdin(check, text.as_bytes());
    assert!(
        out.status.success(),
        "promtool check metrics failed:\n{}{}\n--- metrics ---\n{text}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

// ---------------------------------------------------------------------------------------------
// OpenAPI agreement.

#[tokio::test]
async fn openapi_documents_exactly_the_routes() {
    let doc = openapi();
    assert!(doc["openapi"].as_str().unwrap().starts_with("3.1"));
    let documented: BTreeSet<(String, String)> = doc["paths"]
        .as_object()
        .unwrap()
        .iter()
        .flat_map(|(p, ops)| {
            ops.as_object()
                .unwrap()
                .keys()
                .map(move |m| (m.to_ascii_uppercase(), p.clone()))
        })
        .collect();
    let served: BTreeSet<(String, String)> = ROUTES
        .iter()
        .map(|(m, p)| (m.to_string(), p.to_string()))
        .collect();
    assert_eq!(documented, served);

    // Every operation sits under one of the document's tags, and the first tag a reader meets
    // in /docs is planning, with POST /v1/plan in it (the plumbing comes last).
    let tags: Vec<&str> = doc["tags"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["name"].as_str().unwrap())
        .collect();
    for (p, ops) in doc["paths"].as_object().unwrap() {
        for (m, op) in ops.as_object().unwrap() {
            let t = op["tags"]
                .as_array()
                .unwrap_or_else(|| panic!("{m} {p}: no tags"));
            assert!(
                t.iter().all(|t| tags.contains(&t.as_str().unwrap())),
                "{m} {p}: {t:?} not among {tags:?}"
            );
        }
    }
    assert_eq!(tags.first(), Some(&"Planning"));
    assert_eq!(
        doc["paths"]["/v1/plan"]["post"]["tags"],
        json!(["Planning"])
    );
    assert_eq!(
        doc["paths"]["/healthz"]["get"]["tags"],
        json!(["Operations"])
    );

    // The router serves exactly ROUTES: each route answers its method (not the 404 fallback),
    // and every other method on its path gets 405.
    let app = router();
    for (method, path) in ROUTES {
        let uri = path
            .replace("{name}", "paper-n20")
            .replace("{id}", "nobody");
        let body = if *method == "POST" { "{}" } else { "" };
        let ct = (*method == "POST").then_some("application/json");
        let r = send(&app, method, &uri, ct, body.to_string()).await;
        assert_ne!(r.status, StatusCode::METHOD_NOT_ALLOWED, "{method} {path}");
        if r.status == StatusCode::NOT_FOUND {
            assert_ne!(
                r.json()["error"]["code"],
                "not_found",
                "{method} {path} is not routed"
            );
        }
        for other in ["GET", "POST", "PUT", "DELETE"] {
            if ROUTES.iter().any(|(m, p)| m == &other && p == path) {
                continue;
            }
            let r = send(&app, other, &uri, None, Body::empty()).await;
            assert_eq!(r.status, StatusCode::METHOD_NOT_ALLOWED, "{other} {path}");
            conforms(
                method,
                path,
                &Resp {
                    status: StatusCode::METHOD_NOT_ALLOWED,
                    ..r
                },
            );
        }
    }
}

#[tokio::test]
async fn real_responses_match_the_openapi_schemas() {
    let app = router();
    let uavs = start_uavs("paper-n20");
    let mut plan = plan_body("hover", uavs.clone());
    plan["swarm_id"] = json!("doc");
    let check = |m: &'static str, p: &'static str| move |r: Resp| conforms(m, p, &r);

    check("POST", "/v1/plan")(post(&app, "/v1/plan", &plan).await);
    check("POST", "/v1/plan")(post(&app, "/v1/plan", &plan_body("short", uavs.clone())).await);
    check("POST", "/v1/plan")(post(&app, "/v1/plan", &plan_body("nope", uavs.clone())).await);
    check("POST", "/v1/plan")(post_raw(&app, "/v1/plan", "{").await);
    check("POST", "/v1/plan")(send(&app, "POST", "/v1/plan", Some("text/plain"), "{}").await);
    check("POST", "/v1/plan")(post_raw(&app, "/v1/plan", &" ".repeat(3 << 20)).await);
    check("POST", "/v1/plan")(post(&app, "/v1/plan", &plan_body("panicky", uavs.clone())).await);
    check("POST", "/v1/evaluate")(post(&app, "/v1/evaluate", &json!({"uavs": uavs})).await);
    check("POST", "/v1/evaluate")(post(&app, "/v1/evaluate", &json!({"uavs": []})).await);
    check("POST", "/v2/evaluate")(post(&app, "/v2/evaluate", &json!({"uavs": uavs})).await);
    check("POST", "/v2/evaluate")(post(&app, "/v2/evaluate", &json!({"uavs": []})).await);
    check("GET", "/v1/scenarios")(get(&app, "/v1/scenarios").await);
    for name in [
        "paper-n15",
        "paper-n20",
        "urban-nofly-n20",
        "large-n200",
        "nope",
    ] {
        check("GET", "/v1/scenarios/{name}")(get(&app, &format!("/v1/scenarios/{name}")).await);
    }
    check("GET", "/v1/planners")(get(&app, "/v1/planners").await);
    check("GET", "/v1/swarms")(get(&app, "/v1/swarms").await);
    check("GET", "/v1/swarms/{id}/metrics")(get(&app, "/v1/swarms/doc/metrics").await);
    check("GET", "/v1/swarms/{id}/metrics")(get(&app, "/v1/swarms/none/metrics").await);
    check("GET", "/metrics")(get(&app, "/metrics").await);
    check("GET", "/healthz")(get(&app, "/healthz").await);
    check("GET", "/readyz")(get(&app, "/readyz").await);
    check("GET", "/readyz")(get(&app_loading(), "/readyz").await);
    check("GET", "/openapi.yaml")(get(&app, "/openapi.yaml").await);

    let slow = app_with_timeout(Duration::from_millis(100));
    check("POST", "/v1/plan")(post(&slow, "/v1/plan", &plan_body("slow", uavs.clone())).await);

    // The served document is the file.
    let served: Value = serde_norway::from_str(&get(&app, "/openapi.yaml").await.text).unwrap();
    assert_eq!(&served, openapi());
}

fn app_with_timeout(t: Duration) -> Router {
    app(state_with(ServerConfig {
        request_timeout: t,
        ..Default::default()
    }))
}

// ---------------------------------------------------------------------------------------------
// A real server.

async fn http(
    addr: std::net::SocketAddr,
    method: &str,
    path: &str,
    body: Option<String>,
) -> (StatusCode, String) {
    use http_body_util::{BodyExt, Full};
    use hyper_util::client::legacy::Client;
    let client: Client<_, Full<axum::body::Bytes>> =
        Client::builder(hyper_util::rt::TokioExecutor::new()).build_http();
    let mut b = Request::builder()
        .method(method)
        .uri(format!("http://{addr}{path}"));
    if body.is_some() {
        b = b.header(header::CONTENT_TYPE, "application/json");
    }
    let req = b.body(Full::new(body.unwrap_or_default().into())).unwrap();
    let resp = client.request(req).await.expect("request");
    let status = resp.status();
    let bytes = resp.into_body().collect().await.unwrap().to_bytes();
    (status, String::from_utf8(bytes.to_vec()).unwrap())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_server_serves_and_shuts_down_gracefully() {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let cfg = ServerConfig {
        header_read_timeout: Duration::from_millis(300),
        ..Default::default()
    };
    let state = state_with(cfg); // the slow planner sleeps 400 ms
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let server = tokio::spawn(run(listener, state, async {
        let _ = rx.await;
    }));

    let (s, text) = http(addr, "GET", "/healthz", None).await;
    assert_eq!((s, text.as_str()), (StatusCode::OK, r#"{"status":"ok"}"#));
    let (s, text) = http(
        addr,
        "POST",
        "/v1/plan",
        Some(plan_body("hover", start_uavs("paper-n20")).to_string()),
    )
    .await;
    assert_eq!(s, StatusCode::OK, "{text}");
    let (s, text) = http(addr, "POST", "/v1/plan", Some("{".into())).await;
    assert_eq!(s, StatusCode::BAD_REQUEST, "{text}");

    // A slow client that never finishes its headers is cut off by the header-read timeout.
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut slow = tokio::net::TcpStream::connect(addr).await.unwrap();
    slow.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n")
        .await
        .unwrap();
    let mut buf = Vec::new();
    let read = tokio::time::timeout(Duration::from_secs(3), slow.read_to_end(&mut buf)).await;
    assert!(
        read.is_ok(),
        "the server kept a half-sent request open past the header timeout"
    );
    assert!(!String::from_utf8_lossy(&buf).contains("200 OK"));

    // Shutdown during a slow plan: the plan finishes, then the server stops.
    let inflight = tokio::spawn(http(
        addr,
        "POST",
        "/v1/plan",
        Some(plan_body("slow", start_uavs("paper-n20")).to_string()),
    ));
    tokio::time::sleep(Duration::from_millis(100)).await;
    tx.send(()).unwrap();
    let (s, text) = inflight.await.unwrap();
    assert_eq!(s, StatusCode::OK, "the in-flight request finished: {text}");
    assert!(text.contains("\"fallback\":\"slept\""));
    tokio::time::timeout(Duration::from_secs(5), server)
        .await
        .expect("server stopped")
        .unwrap()
        .unwrap();
    assert!(
        tokio::net::TcpStream::connect(addr).await.is_err(),
        "no longer listening"
    );
}

#[tokio::test]
async fn a_blind_swarm_learns_its_field_keeps_it_between_calls_and_serves_it() {
    let app = router();
    let mut scenario = serde_json::to_value(Scenario::embedded_default().to_file()).unwrap();
    scenario["name"] = json!("blind-n20");
    scenario["field_knowledge"] = json!("sensed");
    let uavs = start_uavs("paper-n20");
    let body = |uavs: &[Value]| json!({"swarm_id": "blind", "scenario": scenario, "planner": "lloyd", "uavs": uavs});
    // Without sensed values there is nothing to learn the field from.
    let r = post(&app, "/v1/plan", &body(&uavs)).await;
    conforms("POST", "/v1/plan", &r);
    let e = assert_error(
        &r,
        StatusCode::UNPROCESSABLE_ENTITY,
        "sensed_required",
        "sensed value",
    );
    assert_eq!(e["field"], "uavs[0].sensed");
    let sensed: Vec<Value> = uavs
        .iter()
        .enumerate()
        .map(|(i, u)| {
            let mut u = u.clone();
            u["sensed"] = json!(0.5 + 0.1 * i as f64);
            u
        })
        .collect();
    let first = post(&app, "/v1/plan", &body(&sensed)).await;
    assert_eq!(first.status, StatusCode::OK, "{}", first.text);
    conforms("POST", "/v1/plan", &first);
    let f = &first.json()["field"];
    assert_eq!(
        (
            f["knowledge"].as_str(),
            f["periods"].as_u64(),
            f["remembered"].as_bool()
        ),
        (Some("sensed"), Some(1), Some(false))
    );
    let second = post(&app, "/v1/plan", &body(&sensed)).await;
    conforms("POST", "/v1/plan", &second);
    let f = &second.json()["field"];
    assert_eq!(
        (
            f["periods"].as_u64(),
            f["observations"].as_u64(),
            f["remembered"].as_bool()
        ),
        (Some(2), Some(40), Some(true))
    );

    let r = get(&app, "/v1/swarms/blind/field").await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    conforms("GET", "/v1/swarms/{id}/field", &r);
    let v = r.json();
    let (nx, ny) = (v["nx"].as_u64().unwrap(), v["ny"].as_u64().unwrap());
    assert_eq!((nx, ny), (50, 50));
    assert_eq!(v["mean"].as_array().unwrap().len() as u64, nx * ny);
    assert_eq!(v["observations"], 40);
    // Where the swarm sensed, the belief is positive and surer than far away.
    let cell = |x: f64, y: f64| ((y / 20.0) as usize) * 50 + (x / 20.0) as usize;
    let (hub, corner) = (cell(500.0, 500.0), cell(10.0, 990.0));
    assert!(v["mean"][hub].as_f64().unwrap() > 0.1, "{}", v["mean"][hub]);
    assert!(v["std"][hub].as_f64().unwrap() < 0.5 * v["std"][corner].as_f64().unwrap());
    // The hub was explored, the far corner not; the share is the share of unexplored cells.
    let unexplored = v["unexplored"].as_array().unwrap();
    assert_eq!(unexplored.len() as u64, nx * ny);
    assert_eq!(
        (unexplored[hub].as_bool(), unexplored[corner].as_bool()),
        (Some(false), Some(true))
    );
    let share = unexplored
        .iter()
        .filter(|u| u.as_bool() == Some(true))
        .count() as f64
        / (nx * ny) as f64;
    assert!((share - v["unexplored_share"].as_f64().unwrap()).abs() < 1e-12);

    // A swarm whose scenario knows its field keeps no belief; an unknown swarm is unknown.
    let mut known = plan_body("hover", uavs.clone());
    known["swarm_id"] = json!("sighted");
    assert_eq!(post(&app, "/v1/plan", &known).await.status, StatusCode::OK);
    let r = get(&app, "/v1/swarms/sighted/field").await;
    conforms("GET", "/v1/swarms/{id}/field", &r);
    assert_error(&r, StatusCode::NOT_FOUND, "no_belief", "known");
    let r = get(&app, "/v1/swarms/nobody/field").await;
    assert_error(&r, StatusCode::NOT_FOUND, "unknown_swarm", "nobody");
}
