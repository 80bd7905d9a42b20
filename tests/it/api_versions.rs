//! API versions: `POST /v2/evaluate` answers the `metrics` object of `POST /v1/plan`, with the
//! numbers of the deprecated `POST /v1/evaluate` (checked against figures worked out by hand);
//! `/v1/evaluate` keeps its shape and carries the deprecation headers on every answer;
//! `/v2/evaluate` is behind the same access control, limits and admission as the other
//! planning routes; the CLI prints either shape.

use crate::common;

use axum::http::{header, StatusCode};
use axum::Router;
use common::{conforms, get, openapi, output_with_stdin, post, send, send_with, start_uavs, Resp};
use serde_json::{json, Value};
use skycover::server::auth::TokenTable;
use skycover::server::deprecation::DEPRECATED;
use skycover::server::{app, AppState, ServerConfig, ROUTES};
use std::collections::BTreeSet;
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::time::Duration;

const PLAN_TOKEN: &str = "plan-v2-0123456789abcdef0123456789";
const READ_TOKEN: &str = "read-v2-0123456789abcdef0123456789";
const LIMITED_TOKEN: &str = "limited-v2-0123456789abcdef012345";

fn state(cfg: ServerConfig) -> Arc<AppState> {
    common::with_slow_planner(cfg, Duration::from_millis(800))
}

fn router() -> Router {
    app(state(ServerConfig::default()))
}

fn router_with_tokens(cfg: ServerConfig) -> Router {
    let st = state(cfg.clone());
    let text = format!(
        "planner {PLAN_TOKEN} plan\n\
         dash {READ_TOKEN} read\n\
         limited {LIMITED_TOKEN} plan rate=0.5\n"
    );
    st.set_tokens(TokenTable::parse(&text, cfg.token_defaults()).unwrap());
    app(st)
}

async fn post_as(app: &Router, uri: &str, token: Option<&str>, body: &Value) -> Resp {
    let auth = token.map(|t| format!("Bearer {t}"));
    let headers: Vec<_> = auth
        .as_deref()
        .map(|a| (header::AUTHORIZATION, a))
        .into_iter()
        .collect();
    send_with(
        app,
        "POST",
        uri,
        Some("application/json"),
        &headers,
        body.to_string(),
    )
    .await
}

/// `body` with the scenario named (`paper-n20`) unless it names one: `/v2/evaluate` requires it,
/// `/v1/evaluate` and the CLI read its absence as `paper-n20`.
fn named(body: &Value) -> Value {
    let mut b = body.clone();
    if b.get("scenario").is_none() {
        b["scenario"] = json!("paper-n20");
    }
    b
}

/// The sink u0 hovering at the hub (500, 500) and u1 flying 20 m east from (80, 100) to
/// (100, 100), 565.7 m from the sink: far beyond r_c = 160 m, and their sensing discs
/// (r_s = 80 m) apart and inside the 1000 m x 1000 m area.
fn two_uavs(moving: bool) -> Value {
    let mut body = json!({"uavs": [
        {"id": "u0", "x": 500.0, "y": 500.0},
        {"id": "u1", "x": 80.0, "y": 100.0}
    ]});
    if moving {
        body["commands"] = json!([
            {"id": "u0", "speed": 0.0, "heading": 0.0},
            {"id": "u1", "speed": 20.0, "heading": 0.0}
        ]);
    }
    body
}

/// The key paths of a JSON object, nested objects included (`coverage.lloyd_cost`).
fn key_paths(v: &Value, prefix: &str, out: &mut BTreeSet<String>) {
    if let Some(m) = v.as_object() {
        for (k, v) in m {
            let p = format!("{prefix}{k}");
            key_paths(v, &format!("{p}."), out);
            out.insert(p);
        }
    }
}

fn keys(v: &Value) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    key_paths(v, "", &mut out);
    out
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("{v} is not a number"))
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

/// 2026-12-14T00:00:00Z in Unix seconds, counted by hand: 56 years from 1970 with 14 leap days
/// (1972, ..., 2024), then 334 days for January to November of 2026 and 13 more in December.
const DEPRECATED_SINCE: i64 = (56 * 365 + 14 + 334 + 13) * 86_400;

// ---------------------------------------------------------------------------------------------
// The v2 shape, and the numbers.

#[tokio::test]
async fn v2_metrics_are_the_plan_metrics_with_the_v1_numbers() {
    let app = router();
    let body = two_uavs(true);
    let v1 = post(&app, "/v1/evaluate", &body).await;
    let v2 = post(&app, "/v2/evaluate", &named(&body)).await;
    assert_eq!(v1.status, StatusCode::OK, "{}", v1.text);
    assert_eq!(v2.status, StatusCode::OK, "{}", v2.text);
    conforms("POST", "/v1/evaluate", &v1);
    conforms("POST", "/v2/evaluate", &v2);
    let (v1, v2) = (v1.json(), v2.json());

    // Top level: the UAVs, the plan-shaped metrics and the warnings (always a list, as in plan).
    let top: BTreeSet<&str> = v2.as_object().unwrap().keys().map(String::as_str).collect();
    assert_eq!(top, BTreeSet::from(["uavs", "metrics", "warnings"]));
    assert_eq!(v2["warnings"], json!([]));

    // The same numbers as v1, moved: v1's top-level scenario, terms, reward_mode and reward,
    // and v1's `metrics` as `coverage`.
    assert_eq!(v2["uavs"], v1["uavs"]);
    assert_eq!(
        v2["metrics"],
        json!({
            "scenario": v1["scenario"],
            "terms": v1["terms"],
            "reward_mode": v1["reward_mode"],
            "reward": v1["reward"],
            "coverage": v1["metrics"],
        })
    );

    // Figures worked out by hand (docs/model.md, paper-n20: r_s = 80 m, r_c = 160 m,
    // e0 = 8 J/m, tau = 1 s, 10 m cells over 1000 m x 1000 m).
    let m = &v2["metrics"];
    assert_eq!(m["scenario"], "paper-n20");
    assert_eq!(m["reward_mode"], "paper");
    // u1 after the move: (80 + 20 * 1 s, 100); cut off from the sink (565.7 m > r_c).
    let u1 = &v2["uavs"][1];
    assert!(close(num(&u1["x"]), 100.0, 1e-9) && close(num(&u1["y"]), 100.0, 1e-9));
    assert_eq!(u1["connected"], false);
    assert_eq!(u1["hops"], Value::Null);
    // E = tau e0 v = 1 * 8 * 20 = 160 J (the sink hovers); C = 1 (the sink alone); K = 0.
    assert_eq!(num(&m["terms"]["energy_j"]), 160.0);
    assert_eq!(num(&m["coverage"]["energy_j"]), 160.0);
    assert_eq!(num(&m["terms"]["connected"]), 1.0);
    assert_eq!(num(&m["coverage"]["connected_fraction"]), 0.5);
    assert_eq!(num(&m["coverage"]["collisions"]), 0.0);
    // Both UAVs sit on cell corners, so each disc covers the cell centres (5 a, 5 b) with a, b
    // odd and a^2 + b^2 <= 256: per quadrant 8 + 8 + 8 + 7 + 7 + 6 + 5 + 3 = 52 (for
    // a = 1, 3, ..., 15), 208 a disc; the discs are 565.7 m apart, so 416 of 10 000 cells.
    assert!(close(num(&m["coverage"]["coverage_area"]), 0.0416, 1e-12));
    // S = 2 (d - sqrt(3) r_s) for the one pair farther apart than sqrt(3) r_s (d = 400 sqrt 2).
    let spread = 2.0 * (400.0 * 2f64.sqrt() - 80.0 * 3f64.sqrt());
    assert!(close(num(&m["terms"]["spread"]), spread, 1e-9));
    // The paper reward: I + 0.001 S + C - 0.001 E - 10 K.
    let rest = 0.001 * spread + 1.0 - 0.001 * 160.0;
    let reward = num(&m["reward"]);
    assert!(close(reward - num(&m["terms"]["interest"]), rest, 1e-9));
}

#[tokio::test]
async fn v2_metrics_have_exactly_the_keys_and_values_of_the_plan_metrics() {
    // Hovering, the plan's predicted positions are the reported ones: /v1/plan with the hover
    // planner and /v2/evaluate without commands score the same positions.
    let app = router();
    for (scenario, uavs) in [
        ("paper-n20", two_uavs(false)["uavs"].clone()),
        ("paper-n15", json!(start_uavs("paper-n15"))),
        ("urban-nofly-n20", json!(start_uavs("urban-nofly-n20"))),
    ] {
        let plan = post(
            &app,
            "/v1/plan",
            &json!({"scenario": scenario, "planner": "hover", "uavs": uavs}),
        )
        .await;
        assert_eq!(plan.status, StatusCode::OK, "{}", plan.text);
        let v2 = post(
            &app,
            "/v2/evaluate",
            &json!({"scenario": scenario, "uavs": uavs}),
        )
        .await;
        assert_eq!(v2.status, StatusCode::OK, "{}", v2.text);
        let (plan, v2) = (plan.json()["metrics"].clone(), v2.json()["metrics"].clone());
        assert_eq!(keys(&v2), keys(&plan), "{scenario}");
        assert_eq!(v2, plan, "{scenario}");
    }
    // And the hand count of the two hovering UAVs: 2 discs of 208 cells.
    let v2 = post(&app, "/v2/evaluate", &named(&two_uavs(false)))
        .await
        .json();
    assert!(close(
        num(&v2["metrics"]["coverage"]["coverage_area"]),
        0.0416,
        1e-12
    ));
}

#[tokio::test]
async fn v2_refuses_what_v1_refuses_with_the_same_error() {
    let app = router();
    let mut fast = two_uavs(true);
    fast["commands"][1]["speed"] = json!(21.0);
    for body in [
        fast,
        json!({"scenario": "mars", "uavs": two_uavs(false)["uavs"]}),
        json!({"uavs": []}),
        json!({"uavs": two_uavs(false)["uavs"], "extra": 1}),
    ] {
        let v1 = post(&app, "/v1/evaluate", &body).await;
        let v2 = post(&app, "/v2/evaluate", &named(&body)).await;
        assert_eq!(v1.status, StatusCode::UNPROCESSABLE_ENTITY, "{}", v1.text);
        assert_eq!(v2.status, v1.status);
        assert_eq!(v2.json(), v1.json());
        conforms("POST", "/v2/evaluate", &v2);
    }
}

// ---------------------------------------------------------------------------------------------
// Deprecation of /v1/evaluate.

fn assert_deprecated(r: &Resp, what: &str) {
    assert_eq!(
        r.headers.get("deprecation").map(|v| v.to_str().unwrap()),
        Some(format!("@{DEPRECATED_SINCE}").as_str()),
        "{what}: Deprecation"
    );
    let link = r.headers[header::LINK].to_str().unwrap();
    for want in [
        "</v2/evaluate>; rel=\"successor-version\"",
        "</docs#operation/evaluate>; rel=\"deprecation\"",
    ] {
        assert!(link.contains(want), "{what}: {link}");
    }
}

#[tokio::test]
async fn v1_evaluate_answers_as_before_with_the_deprecation_headers() {
    let app = router();
    let ok = post(&app, "/v1/evaluate", &two_uavs(true)).await;
    assert_eq!(ok.status, StatusCode::OK);
    assert_deprecated(&ok, "200");
    // The v1 shape, unchanged: no `warnings` key when there are none.
    let v = ok.json();
    let top: BTreeSet<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    let want = [
        "scenario",
        "uavs",
        "terms",
        "reward_mode",
        "reward",
        "metrics",
    ];
    assert_eq!(top, BTreeSet::from(want));
    assert!(v["metrics"]["coverage_area"].is_number());

    // Errors too, whichever layer answers them.
    let bad = post(&app, "/v1/evaluate", &json!({"uavs": []})).await;
    assert_eq!(bad.status, StatusCode::UNPROCESSABLE_ENTITY);
    assert_deprecated(&bad, "422");
    let raw = send(&app, "POST", "/v1/evaluate", Some("text/plain"), "{}").await;
    assert_eq!(raw.status, StatusCode::UNSUPPORTED_MEDIA_TYPE);
    assert_deprecated(&raw, "415");
    let wrong = send(&app, "GET", "/v1/evaluate", None, "").await;
    assert_eq!(wrong.status, StatusCode::METHOD_NOT_ALLOWED);
    assert_deprecated(&wrong, "405");
    let guarded = router_with_tokens(ServerConfig::default());
    let anon = post_as(&guarded, "/v1/evaluate", None, &two_uavs(true)).await;
    assert_eq!(anon.status, StatusCode::UNAUTHORIZED);
    assert_deprecated(&anon, "401");

    // No other route says it is deprecated.
    for r in [
        post(&app, "/v2/evaluate", &named(&two_uavs(true))).await,
        post(
            &app,
            "/v1/plan",
            &json!({"scenario": "paper-n20", "planner": "hover", "uavs": two_uavs(false)["uavs"]}),
        )
        .await,
        get(&app, "/v1/planners").await,
    ] {
        assert_eq!(r.status, StatusCode::OK);
        assert!(r.headers.get("deprecation").is_none());
        assert!(r.headers.get(header::LINK).is_none());
    }
}

#[test]
fn the_document_marks_deprecated_exactly_the_deprecated_routes() {
    let doc = openapi();
    let mut marked = BTreeSet::new();
    for (path, item) in doc["paths"].as_object().unwrap() {
        for (method, op) in item.as_object().unwrap() {
            if op["deprecated"] == true {
                marked.insert((method.to_ascii_uppercase(), path.clone()));
                let text = op["description"].as_str().unwrap_or_default();
                assert!(text.contains("/v2/evaluate"), "{path}: {text}");
                assert!(text.contains("Deprecation"), "{path}: {text}");
            }
        }
    }
    assert_eq!(
        marked,
        BTreeSet::from([("POST".to_string(), "/v1/evaluate".to_string())])
    );
    assert_eq!(DEPRECATED.len(), marked.len());
    for d in DEPRECATED {
        let op = &doc["paths"][d.path]["post"];
        assert_eq!(op["operationId"], d.operation_id, "{}", d.path);
        // The successor is served and not deprecated itself.
        assert!(ROUTES.contains(&("POST", d.successor)));
        assert!(doc["paths"][d.successor]["post"]["deprecated"].is_null());
        assert_eq!(d.since, DEPRECATED_SINCE);
    }
    // The document's info says how versions work.
    let info = doc["info"]["description"].as_str().unwrap();
    assert!(info.contains("API versions") && info.contains("successor-version"));
}

// ---------------------------------------------------------------------------------------------
// Access control, limits and admission on /v2/evaluate.

#[tokio::test]
async fn v2_needs_the_plan_scope_and_counts_against_the_token_rate() {
    let app = router_with_tokens(ServerConfig::default());
    let body = two_uavs(true);
    let none = post_as(&app, "/v2/evaluate", None, &named(&body)).await;
    assert_eq!(none.status, StatusCode::UNAUTHORIZED);
    assert_eq!(none.json()["error"]["code"], "unauthorized");
    let read = post_as(&app, "/v2/evaluate", Some(READ_TOKEN), &named(&body)).await;
    assert_eq!(read.status, StatusCode::FORBIDDEN);
    assert!(read.json()["error"]["message"]
        .as_str()
        .unwrap()
        .contains("`plan`"));
    let plan = post_as(&app, "/v2/evaluate", Some(PLAN_TOKEN), &named(&body)).await;
    assert_eq!(plan.status, StatusCode::OK, "{}", plan.text);

    // rate=0.5: a bucket of one request; the second at once is refused.
    let first = post_as(&app, "/v2/evaluate", Some(LIMITED_TOKEN), &named(&body)).await;
    assert_eq!(first.status, StatusCode::OK);
    let second = post_as(&app, "/v2/evaluate", Some(LIMITED_TOKEN), &named(&body)).await;
    assert_eq!(second.status, StatusCode::TOO_MANY_REQUESTS);
    assert_eq!(second.json()["error"]["code"], "rate_limited");
    assert!(second.headers.contains_key(header::RETRY_AFTER));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn v2_is_shed_past_the_in_flight_limit_and_refused_past_the_work_budget() {
    let app = app(state(ServerConfig {
        max_in_flight: 1,
        ..Default::default()
    }));
    let slow = {
        let app = app.clone();
        let body =
            json!({"scenario": "paper-n20", "planner": "slow", "uavs": start_uavs("paper-n20")});
        tokio::spawn(async move { post(&app, "/v1/plan", &body).await })
    };
    tokio::time::sleep(Duration::from_millis(200)).await;
    let shed = post(&app, "/v2/evaluate", &named(&two_uavs(true))).await;
    assert_eq!(
        shed.status,
        StatusCode::SERVICE_UNAVAILABLE,
        "{}",
        shed.text
    );
    assert_eq!(shed.json()["error"]["code"], "overloaded");
    assert_eq!(shed.headers[header::RETRY_AFTER], "1");
    conforms("POST", "/v2/evaluate", &shed);
    assert_eq!(slow.await.unwrap().status, StatusCode::OK);
    assert_eq!(
        post(&app, "/v2/evaluate", &named(&two_uavs(true)))
            .await
            .status,
        StatusCode::OK
    );

    // A budget below what scoring one period of paper-n20 costs.
    let tight = app_with_budget(1.0);
    let r = post(&tight, "/v2/evaluate", &named(&two_uavs(true))).await;
    assert_eq!(r.status, StatusCode::UNPROCESSABLE_ENTITY, "{}", r.text);
    assert_eq!(r.json()["error"]["code"], "scenario_too_large");
}

fn app_with_budget(work: f64) -> Router {
    app(state(ServerConfig {
        max_request_work: work,
        ..Default::default()
    }))
}

#[tokio::test]
async fn v2_calls_are_counted_under_their_own_route() {
    let app = router();
    assert_eq!(
        post(&app, "/v2/evaluate", &named(&two_uavs(true)))
            .await
            .status,
        StatusCode::OK
    );
    let text = get(&app, "/metrics").await.text;
    assert!(
        text.lines()
            .any(|l| l.starts_with("skycover_http_requests_total{")
                && l.contains("path=\"/v2/evaluate\"")
                && l.contains("status=\"200\"")),
        "{text}"
    );
}

// ---------------------------------------------------------------------------------------------
// The CLI.

fn cli_evaluate(args: &[&str], body: &Value) -> Value {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_skycover"));
    cmd.args(["evaluate", "--input", "-"]).args(args);
    let out = output_with_stdin(cmd, body.to_string().as_bytes());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[tokio::test]
async fn the_cli_prints_v1_by_default_and_v2_when_asked() {
    let app = router();
    let body = two_uavs(true);
    let v1 = post(&app, "/v1/evaluate", &body).await.json();
    let v2 = post(&app, "/v2/evaluate", &named(&body)).await.json();
    assert_eq!(cli_evaluate(&[], &body), v1);
    assert_eq!(cli_evaluate(&["--api", "v1"], &body), v1);
    assert_eq!(cli_evaluate(&["--api", "v2"], &body), v2);
    let out = Command::new(env!("CARGO_BIN_EXE_skycover"))
        .args(["evaluate", "--input", "-", "--api", "v3"])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("v3") && err.contains("v2"), "{err}");
}

/// `/v2/evaluate` takes the scenario by name or inline, as `/v1/plan` does (the same scenario
/// inline scores exactly as by name), and refuses a body that names none, saying what it
/// accepts; the deprecated `/v1/evaluate` still reads no scenario as `paper-n20`.
#[tokio::test]
async fn v2_takes_the_scenario_by_name_or_inline_and_requires_it() {
    let app = router();
    let inline = serde_json::to_value(
        skycover::model::scenario::Scenario::bundled("paper-n15")
            .unwrap()
            .to_file(),
    )
    .unwrap();
    let uavs = json!(start_uavs("paper-n15"));
    let by_name = post(
        &app,
        "/v2/evaluate",
        &json!({"scenario": "paper-n15", "uavs": uavs}),
    )
    .await;
    assert_eq!(by_name.status, StatusCode::OK, "{}", by_name.text);
    for _ in 0..2 {
        let r = post(
            &app,
            "/v2/evaluate",
            &json!({"scenario": inline, "uavs": uavs}),
        )
        .await;
        assert_eq!(r.status, StatusCode::OK, "{}", r.text);
        conforms("POST", "/v2/evaluate", &r);
        assert_eq!(r.json(), by_name.json());
    }

    let missing = post(&app, "/v2/evaluate", &two_uavs(false)).await;
    assert_eq!(missing.status, StatusCode::UNPROCESSABLE_ENTITY);
    conforms("POST", "/v2/evaluate", &missing);
    let e = &missing.json()["error"];
    assert_eq!(e["field"], "scenario");
    let msg = e["message"].as_str().unwrap();
    assert!(msg.contains("paper-n20") && msg.contains("inline"), "{msg}");

    let v1 = post(&app, "/v1/evaluate", &two_uavs(false)).await;
    assert_eq!(v1.status, StatusCode::OK, "{}", v1.text);
    assert_eq!(v1.json()["scenario"], "paper-n20");
}
