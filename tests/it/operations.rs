//! Operating the service: the OpenAPI document's examples against the real router, the API
//! documentation page, request logs, the build-info metric, listen addresses, the demo's
//! start check, and the `plan` and `completions` subcommands.

use crate::common;

use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::Router;
use common::{conforms, conforms_body, deref, get, openapi, post, Resp};
use serde_json::{json, Value};
use skycover::server::demo::{self, DemoOptions};
use skycover::server::logging::{self, LogFormat};
use skycover::server::{app, listen_addr, load_catalog, AppState, ServerConfig};
use std::net::SocketAddr;
use std::process::Command;
use std::sync::{Arc, Mutex};
use std::time::Duration;

fn bundled_state() -> Arc<AppState> {
    AppState::with_catalog(ServerConfig::default(), load_catalog(None, None).unwrap())
}

fn bundled_app() -> Router {
    app(bundled_state())
}

// ---------------------------------------------------------------------------------------------
// The document's examples.

/// Where `ex` and `real` differ in shape (keys, types, empty or not) or in a string or boolean.
/// Numbers are compared by type only: they are the model's output, checked by the model's tests.
fn differences(at: &str, ex: &Value, real: &Value, out: &mut Vec<String>) {
    match (ex, real) {
        (Value::Object(a), Value::Object(b)) => {
            let (ka, kb): (Vec<_>, Vec<_>) = (a.keys().collect(), b.keys().collect());
            if ka != kb {
                out.push(format!("{at}: keys {ka:?} in the example, {kb:?} served"));
            }
            for (k, v) in a {
                if let Some(w) = b.get(k) {
                    differences(&format!("{at}.{k}"), v, w, out);
                }
            }
        }
        (Value::Array(a), Value::Array(b)) => {
            if a.is_empty() != b.is_empty() {
                out.push(format!(
                    "{at}: {} items in the example, {} served",
                    a.len(),
                    b.len()
                ));
            }
            for (i, (v, w)) in a.iter().zip(b).enumerate() {
                differences(&format!("{at}[{i}]"), v, w, out);
            }
        }
        (Value::Number(_), Value::Number(_)) | (Value::Null, Value::Null) => {}
        (Value::String(_), Value::String(_)) | (Value::Bool(_), Value::Bool(_)) => {
            if ex != real {
                out.push(format!("{at}: {ex} in the example, {real} served"));
            }
        }
        _ => out.push(format!("{at}: {ex} in the example, {real} served")),
    }
}

fn assert_like(what: &str, ex: &Value, real: &Value) {
    let mut diffs = Vec::new();
    differences("$", ex, real, &mut diffs);
    assert!(diffs.is_empty(), "{what}:\n{}", diffs.join("\n"));
}

/// The named JSON examples of a request body or a response (after `$ref`s).
fn json_examples<'a>(doc: &'a Value, holder: &'a Value) -> Vec<(&'a str, &'a Value)> {
    deref(doc, holder)["content"]["application/json"]["examples"]
        .as_object()
        .map(|m| {
            m.iter()
                .map(|(n, e)| (n.as_str(), &e["value"]))
                .collect::<Vec<_>>()
        })
        .unwrap_or_default()
}

/// The status whose response carries the example `name`.
fn status_of(doc: &Value, op: &Value, name: &str) -> Option<StatusCode> {
    op["responses"].as_object()?.iter().find_map(|(s, r)| {
        json_examples(doc, r)
            .iter()
            .any(|(n, _)| *n == name)
            .then(|| StatusCode::from_bytes(s.as_bytes()).unwrap())
    })
}

fn validate(schema: &Value, value: &Value, what: &str) {
    let errors = common::schema_errors(schema, value);
    assert!(
        errors.is_empty(),
        "{what} does not match its schema: {errors:?}"
    );
}

fn as_resp(status: StatusCode, body: &Value) -> Resp {
    let mut headers = HeaderMap::new();
    headers.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("application/json"),
    );
    Resp {
        status,
        headers,
        text: body.to_string(),
    }
}

/// The URI of a GET example: its path and query parameters' examples of that name.
fn example_uri(path: &str, op: &Value, name: &str) -> String {
    let mut uri = path.to_string();
    let mut query = Vec::new();
    for p in op["parameters"].as_array().into_iter().flatten() {
        let value = &p["examples"][name]["value"];
        let text = match value {
            Value::String(s) => s.clone(),
            Value::Null => {
                assert!(
                    p["in"] != "path",
                    "GET {path}: path parameter {} has no example {name:?}",
                    p["name"]
                );
                continue;
            }
            v => v.to_string(),
        };
        let pname = p["name"].as_str().unwrap();
        match p["in"].as_str() {
            Some("path") => uri = uri.replace(&format!("{{{pname}}}"), &text),
            Some("query") => query.push(format!("{pname}={text}")),
            other => panic!("GET {path}: parameter in {other:?}"),
        }
    }
    if !query.is_empty() {
        uri = format!("{uri}?{}", query.join("&"));
    }
    uri
}

#[tokio::test]
async fn every_example_in_the_document_is_what_the_service_answers() {
    let doc = openapi();
    let app = bundled_app();
    let mut ops: Vec<(String, String, &Value)> = Vec::new();
    for (path, item) in doc["paths"].as_object().unwrap() {
        for (method, op) in item.as_object().unwrap() {
            ops.push((method.to_ascii_uppercase(), path.clone(), op));
        }
    }
    // Requests first: the GET examples of a swarm read what the plan example recorded.
    ops.sort_by_key(|(m, _, _)| m != "POST");
    let mut checked = 0;
    for (method, path, op) in ops {
        // Every JSON request body and every JSON 2xx response has an example matching its
        // schema; the document itself (/openapi.json) is checked against the file below.
        let body = &op["requestBody"]["content"]["application/json"];
        if body.is_object() {
            let ex = json_examples(doc, &op["requestBody"]);
            assert!(
                !ex.is_empty(),
                "{method} {path}: the request body has no example"
            );
            for (name, value) in &ex {
                validate(
                    &body["schema"],
                    value,
                    &format!("{method} {path} request {name}"),
                );
            }
        }
        for (status, r) in op["responses"].as_object().unwrap() {
            let r = deref(doc, r);
            let is_json = r["content"]["application/json"].is_object();
            let ex = json_examples(doc, r);
            if status.starts_with('2') && is_json && path != "/openapi.json" {
                assert!(!ex.is_empty(), "{method} {path} {status} has no example");
            }
            for (_, value) in ex {
                let code = StatusCode::from_bytes(status.as_bytes()).unwrap();
                conforms_body(&method, &path, &as_resp(code, value));
            }
        }

        // Each example request gets the status of the response example of its name, and an
        // answer of the example's shape.
        if method == "POST" {
            for (name, request) in json_examples(doc, &op["requestBody"]) {
                let want = status_of(doc, op, name).unwrap_or_else(|| {
                    panic!("{method} {path}: no response example named {name:?}")
                });
                let r = post(&app, &path, request).await;
                assert_eq!(r.status, want, "{method} {path} {name}: {}", r.text);
                conforms(&method, &path, &r);
                let (_, expected) = json_examples(doc, &op["responses"][want.as_str()])
                    .into_iter()
                    .find(|(n, _)| *n == name)
                    .unwrap();
                assert_like(&format!("{method} {path} {name}"), expected, &r.json());
                checked += 1;
            }
        } else if method == "GET" {
            let mut names: Vec<&str> = op["parameters"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(|p| p["examples"].as_object())
                .flat_map(|m| m.keys().map(String::as_str))
                .collect();
            names.sort();
            names.dedup();
            if names.is_empty() {
                // No parameters: the one answer is every 2xx example.
                let ok = &op["responses"]["200"];
                let examples = json_examples(doc, ok);
                if examples.is_empty() {
                    continue;
                }
                let r = get(&app, &path).await;
                assert_eq!(r.status, StatusCode::OK, "GET {path}: {}", r.text);
                for (name, expected) in examples {
                    assert_like(&format!("GET {path} {name}"), expected, &r.json());
                    checked += 1;
                }
            }
            for name in names {
                let uri = example_uri(&path, op, name);
                let want = status_of(doc, op, name)
                    .unwrap_or_else(|| panic!("GET {path}: no response example named {name:?}"));
                let r = get(&app, &uri).await;
                assert_eq!(r.status, want, "GET {uri} ({name}): {}", r.text);
                conforms(&method, &path, &r);
                let (_, expected) = json_examples(doc, &op["responses"][want.as_str()])
                    .into_iter()
                    .find(|(n, _)| *n == name)
                    .unwrap();
                assert_like(&format!("GET {uri} ({name})"), expected, &r.json());
                checked += 1;
            }
        }
    }
    // POST: 2 plan, 2 evaluate v2, 1 evaluate v1, 2 land, 1 navigate. GET: 2 scenario (one a
    // 404), scenarios, planners, swarms, a swarm's metrics and state, a field, a swarm's field
    // (a 404: the example's swarm knows its field), a scenario's start, healthz, readyz.
    assert_eq!(checked, 20, "examples checked against the service");
}

#[test]
fn a_wrong_example_is_caught() {
    // The comparison the test above relies on sees a renamed key, a changed code and an
    // emptied list, and passes the same body with other numbers.
    let served = json!({"error": {"code": "unknown_planner", "field": "planner"}, "n": [1, 2]});
    let mut diffs = Vec::new();
    differences(
        "$",
        &json!({"error": {"code": "unknown_planner", "field": "planner"}, "n": [3.5]}),
        &served,
        &mut diffs,
    );
    assert!(diffs.is_empty(), "{diffs:?}");
    for wrong in [
        json!({"error": {"code": "unknown_planner", "path": "planner"}, "n": [1]}),
        json!({"error": {"code": "swarm_size", "field": "planner"}, "n": [1]}),
        json!({"error": {"code": "unknown_planner", "field": "planner"}, "n": []}),
        json!({"error": {"code": "unknown_planner", "field": "planner"}, "n": ["1"]}),
    ] {
        let mut diffs = Vec::new();
        differences("$", &wrong, &served, &mut diffs);
        assert_eq!(diffs.len(), 1, "{wrong}: {diffs:?}");
    }
}

// ---------------------------------------------------------------------------------------------
// The API documentation page.

#[tokio::test]
async fn docs_page_and_its_script_come_from_the_service() {
    let app = bundled_app();
    let page = get(&app, "/docs").await;
    assert_eq!(page.status, StatusCode::OK);
    assert!(page.content_type().starts_with("text/html"));
    assert!(
        !page.text.contains("http://") && !page.text.contains("https://"),
        "the page must not load anything from another host:\n{}",
        page.text
    );
    // Every script it loads is served, byte for byte the vendored file.
    let vendored = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/web/vendor/redoc/redoc.standalone.js"
    ))
    .unwrap();
    let scripts: Vec<&str> = page
        .text
        .split("<script src=\"")
        .skip(1)
        .map(|s| &s[..s.find('"').unwrap()])
        .collect();
    assert_eq!(scripts, ["/docs/redoc.standalone.js"]);
    let js = get(&app, scripts[0]).await;
    assert_eq!(js.status, StatusCode::OK);
    assert!(js.content_type().starts_with("text/javascript"));
    assert!(
        js.text == vendored,
        "the served script is not the vendored bundle"
    );
    // The spec it renders is /openapi.json, which is the YAML document.
    assert!(page.text.contains("Redoc.init(\"/openapi.json\""));
    let served = get(&app, "/openapi.json").await;
    assert_eq!(served.status, StatusCode::OK);
    assert!(served.content_type().starts_with("application/json"));
    assert_eq!(&served.json(), openapi());
    // In the YAML's order (the page lists what it reads first first): plans, not probes.
    assert!(
        served.text.contains(r#""paths":{"/v1/plan":{"post":"#),
        "{}",
        &served.text[..200]
    );
    // The licence travels with the bundle.
    let licence = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/web/vendor/redoc/LICENSE"
    ))
    .unwrap();
    assert!(licence.contains("MIT License"));
}

// ---------------------------------------------------------------------------------------------
// Request logs and the build-info metric.

#[derive(Clone, Default)]
struct Captured(Arc<Mutex<Vec<u8>>>);

impl std::io::Write for Captured {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl<'a> tracing_subscriber::fmt::MakeWriter<'a> for Captured {
    type Writer = Captured;
    fn make_writer(&'a self) -> Self::Writer {
        self.clone()
    }
}

#[tokio::test(flavor = "current_thread")]
async fn one_json_log_line_per_request_with_route_status_planner_and_n() {
    let out = Captured::default();
    let sub = logging::subscriber(
        logging::filter(Some("info")).unwrap(),
        LogFormat::Json,
        out.clone(),
    );
    let _guard = tracing::subscriber::set_default(sub);
    let app = bundled_app();
    let uavs = common::start_uavs("paper-n20");
    let ok = post(
        &app,
        "/v1/plan",
        &json!({"scenario": "paper-n20", "planner": "hover", "uavs": uavs}),
    )
    .await;
    assert_eq!(ok.status, StatusCode::OK);
    let refused = post(
        &app,
        "/v1/plan",
        &json!({"scenario": "paper-n20", "planner": "ddpg:paper-n15", "uavs": uavs[..3]}),
    )
    .await;
    assert_eq!(refused.status, StatusCode::UNPROCESSABLE_ENTITY);
    let health = get(&app, "/healthz").await;
    assert_eq!(health.status, StatusCode::OK);
    let missing = get(&app, "/no/such/page").await;
    assert_eq!(missing.status, StatusCode::NOT_FOUND);

    let text = String::from_utf8(out.0.lock().unwrap().clone()).unwrap();
    let lines: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .filter(|l: &Value| l["target"] == logging::REQUEST_TARGET)
        .collect();
    assert_eq!(lines.len(), 4, "one line per request:\n{text}");
    let pick = |l: &Value| {
        json!({"method": l["method"], "route": l["route"], "status": l["status"],
               "planner": l["planner"], "n": l["n"], "level": l["level"]})
    };
    assert_eq!(
        pick(&lines[0]),
        json!({"method": "POST", "route": "/v1/plan", "status": 200, "planner": "hover", "n": 20, "level": "INFO"})
    );
    assert_eq!(
        pick(&lines[1]),
        json!({"method": "POST", "route": "/v1/plan", "status": 422, "planner": "ddpg:paper-n15", "n": 3, "level": "INFO"})
    );
    assert_eq!(
        pick(&lines[2]),
        json!({"method": "GET", "route": "/healthz", "status": 200, "planner": null, "n": null, "level": "INFO"})
    );
    assert_eq!(lines[3]["route"], "unmatched");
    assert_eq!(lines[3]["status"], 404);
    for l in &lines {
        let ms = l["duration_ms"].as_f64().expect("duration_ms is a number");
        assert!(ms.is_finite() && ms >= 0.0, "{l}");
    }
}

#[tokio::test(flavor = "current_thread")]
async fn log_level_filters_the_request_lines() {
    let out = Captured::default();
    // Directives as RUST_LOG takes them: everything at info except the request lines.
    let sub = logging::subscriber(
        logging::filter(Some("info,skycover::request=off")).unwrap(),
        LogFormat::Text,
        out.clone(),
    );
    let _guard = tracing::subscriber::set_default(sub);
    let app = bundled_app();
    assert_eq!(get(&app, "/healthz").await.status, StatusCode::OK);
    tracing::info!("still written");
    let text = String::from_utf8(out.0.lock().unwrap().clone()).unwrap();
    assert!(!text.contains("/healthz"), "{text}");
    assert!(text.contains("still written"), "{text}");
    // A wrong level is an error naming the option, not a silent default.
    let e = logging::filter(Some("loud[")).unwrap_err();
    assert!(format!("{e:#}").contains("--log-level"), "{e:#}");
}

#[tokio::test]
async fn metrics_carry_the_build_info() {
    let app = bundled_app();
    let text = get(&app, "/metrics").await.text;
    let line = text
        .lines()
        .find(|l| l.starts_with("skycover_build_info{"))
        .unwrap_or_else(|| panic!("no skycover_build_info in:\n{text}"));
    assert!(
        line.contains(&format!("version=\"{}\"", env!("CARGO_PKG_VERSION"))),
        "{line}"
    );
    assert!(line.ends_with(" 1"), "{line}");
    let start = text
        .lines()
        .find_map(|l| l.strip_prefix("skycover_start_time_seconds "))
        .expect("skycover_start_time_seconds");
    let start: f64 = start.parse().unwrap();
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs_f64();
    assert!(start > 1.6e9 && start <= now, "{start}");
}

// ---------------------------------------------------------------------------------------------
// Listen addresses.

#[test]
fn listen_addresses_take_host_names_bare_ips_and_a_port() {
    let a = |s: &str, p: Option<u16>| listen_addr(s, p).unwrap();
    let sa = |s: &str| s.parse::<SocketAddr>().unwrap();
    assert_eq!(a("127.0.0.1:8080", None), sa("127.0.0.1:8080"));
    assert_eq!(a("localhost:9000", None), sa("127.0.0.1:9000"));
    assert_eq!(a("localhost", None), sa("127.0.0.1:8080"));
    assert_eq!(a("0.0.0.0", None), sa("0.0.0.0:8080"));
    assert_eq!(a("[::1]:9000", None), sa("[::1]:9000"));
    assert_eq!(a("::1", None), sa("[::1]:8080"));
    // --port (or PORT) replaces the port, whatever --addr says.
    assert_eq!(a("0.0.0.0:8080", Some(3000)), sa("0.0.0.0:3000"));
    assert_eq!(a("localhost", Some(3000)), sa("127.0.0.1:3000"));
    for (bad, says) in [
        ("localhost:99999", "not a number from 0 to 65535"),
        ("localhost:http", "not a number"),
        (":8080", "no host"),
    ] {
        let e = format!("{:#}", listen_addr(bad, None).unwrap_err());
        assert!(e.contains(says) && e.contains("--addr"), "{bad}: {e}");
    }
}

// ---------------------------------------------------------------------------------------------
// The demo's start check.

#[tokio::test]
async fn a_demo_its_planner_cannot_fly_is_refused_before_it_starts() {
    let st = bundled_state();
    let d = |planner: &str, scenario: &str| DemoOptions {
        planner: planner.into(),
        scenario: scenario.into(),
        period: Duration::from_millis(500),
    };
    // A fixed-N policy is refused for another N at once; `ddpg`, the general policy, flies any
    // N, which a trial plan confirms.
    let e = format!(
        "{:#}",
        demo::check(&st, &d("ddpg:paper-n20", "large-n200")).unwrap_err()
    );
    assert!(e.contains("N = 20") && e.contains("N = 200"), "{e}");
    demo::check(&st, &d("ddpg", "large-n200")).expect("the names are loaded");
    demo::trial(&st, &d("ddpg", "large-n200")).await.unwrap();
    demo::trial(&st, &d("ddpg", "paper-n20")).await.unwrap();
    demo::trial(&st, &d("convex", "large-n200")).await.unwrap();
    // The trial records nothing: the demo's swarm appears only once it flies.
    assert_eq!(
        get(&app(st), "/v1/swarms").await.json()["swarms"],
        json!([])
    );
}

// ---------------------------------------------------------------------------------------------
// `skycover plan` and `skycover completions`.

fn skycover() -> Command {
    Command::new(env!("CARGO_BIN_EXE_skycover"))
}

#[tokio::test]
async fn plan_subcommand_answers_what_the_service_answers() {
    let body = json!({"scenario": "paper-n20", "planner": "convex",
                      "uavs": common::start_uavs("paper-n20")});
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("plan.json");
    std::fs::write(&file, body.to_string()).unwrap();
    let out = skycover()
        .args(["plan", "--input"])
        .arg(&file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut cli: Value = serde_json::from_slice(&out.stdout).unwrap();
    let mut served = post(&bundled_app(), "/v1/plan", &body).await.json();
    for v in [&mut cli, &mut served] {
        let o = v.as_object_mut().unwrap();
        o.remove("elapsed_ms");
        assert!(
            o.remove("timing").is_some(),
            "both say where their time went"
        );
    }
    assert_eq!(cli, served);

    // An error names the field and exits 2, like the other subcommands.
    std::fs::write(
        &file,
        json!({"scenario": "paper-n20", "planner": "hover", "uavs": [{"id": "a", "x": 1e9, "y": 0}]})
            .to_string(),
    )
    .unwrap();
    let out = skycover()
        .args(["plan", "--input"])
        .arg(&file)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("uavs[0].x") && err.contains("invalid_value"),
        "{err}"
    );
}

#[test]
fn completions_are_valid_bash_naming_every_subcommand() {
    let out = skycover().args(["completions", "bash"]).output().unwrap();
    assert!(out.status.success());
    let script = String::from_utf8(out.stdout).unwrap();
    for sub in ["serve", "plan", "run", "train", "completions"] {
        assert!(script.contains(sub), "{sub} missing");
    }
    // bash itself parses it (`-n`: read, do not run).
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("skycover.bash");
    std::fs::write(&path, &script).unwrap();
    let check = Command::new("bash").arg("-n").arg(&path).output().unwrap();
    assert!(
        check.status.success(),
        "{}",
        String::from_utf8_lossy(&check.stderr)
    );
}

// ---------------------------------------------------------------------------------------------
// Scenario files and policies a user adds, and the batch's wording.

#[test]
fn new_scenarios_take_their_file_names_and_clashes_name_both_files() {
    let dir = tempfile::tempdir().unwrap();
    for (file, seed) in [("windy-n12.json", "1"), ("calm-n12.json", "2")] {
        let out = skycover()
            .args(["new-scenario", "--uavs", "12", "--seed", seed])
            .output()
            .unwrap();
        assert!(out.status.success());
        let v: Value = serde_json::from_slice(&out.stdout).unwrap();
        assert!(v.get("name").is_none(), "no --name, no name field: {v}");
        std::fs::write(dir.path().join(file), &out.stdout).unwrap();
    }
    let cat = load_catalog(Some(dir.path()), None).unwrap();
    assert!(cat.scenarios.contains_key("windy-n12") && cat.scenarios.contains_key("calm-n12"));

    // Two files naming the same scenario: the error names both files.
    let named = |name: &str| {
        let out = skycover()
            .args(["new-scenario", "--uavs", "5", "--name", name])
            .output()
            .unwrap();
        out.stdout
    };
    std::fs::write(dir.path().join("a.json"), named("twin")).unwrap();
    std::fs::write(dir.path().join("b.json"), named("twin")).unwrap();
    let e = format!("{:#}", load_catalog(Some(dir.path()), None).err().unwrap());
    assert!(
        e.contains("b.json") && e.contains("a.json") && e.contains("\"twin\""),
        "{e}"
    );
    std::fs::write(dir.path().join("b.json"), named("paper-n20")).unwrap();
    let e = format!("{:#}", load_catalog(Some(dir.path()), None).err().unwrap());
    assert!(e.contains("b.json") && e.contains("bundled"), "{e}");
}

#[test]
fn a_policy_file_replacing_a_bundled_one_is_said_at_load() {
    let dir = tempfile::tempdir().unwrap();
    let bundled = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/policies/paper-n20.safetensors"
    );
    std::fs::copy(bundled, dir.path().join("paper-n20.safetensors")).unwrap();
    let out = Captured::default();
    let sub = logging::subscriber(
        logging::filter(Some("info")).unwrap(),
        LogFormat::Text,
        out.clone(),
    );
    tracing::subscriber::with_default(sub, || {
        load_catalog(None, Some(dir.path())).unwrap();
    });
    let text = String::from_utf8(out.0.lock().unwrap().clone()).unwrap();
    assert!(
        text.contains("policy ddpg:paper-n20 from") && text.contains("replaces the bundled one"),
        "{text}"
    );
}

#[test]
fn one_episode_reports_no_spread_and_counts_read_right() {
    let dir = tempfile::tempdir().unwrap();
    let out = skycover()
        .args([
            "run",
            "paper-n15",
            "--planners",
            "hover",
            "--episodes",
            "1",
            "--out",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("1 run; reports in"), "{err}");
    let md = std::fs::read_to_string(dir.path().join("summary.md")).unwrap();
    assert!(md.contains("(1 episode per scenario and planner;"), "{md}");
    let row = md.lines().find(|l| l.starts_with("| hover |")).unwrap();
    assert!(!row.contains('±'), "{row}");
    // Hovering spends no energy (docs/model.md Eq. 5-6): the energy cell reads 0.
    assert!(row.contains("| 0.00 |"), "{row}");
}

#[test]
fn run_flies_the_bundled_policies_outside_the_repository_as_serve_does() {
    // A folder with no policies/ in it: `ddpg` still finds the compiled-in paper-n15 policy.
    let dir = tempfile::tempdir().unwrap();
    let out = skycover()
        .current_dir(dir.path())
        .args(["run", "paper-n15", "--planners", "ddpg", "--episodes", "1"])
        .args(["--out", "out"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let md = std::fs::read_to_string(dir.path().join("out/summary.md")).unwrap();
    assert!(md.contains("| ddpg:paper-n15 |"), "{md}");
    // An explicit folder that is not there is an error, not a silent skip.
    let out = skycover()
        .current_dir(dir.path())
        .args([
            "run",
            "paper-n15",
            "--planners",
            "ddpg",
            "--policies",
            "nope",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--policies nope: not a directory"));
}

#[test]
fn a_printing_command_ends_quietly_when_its_reader_goes() {
    use std::io::{BufRead, BufReader};
    use std::os::unix::process::ExitStatusExt;
    // `skycover new-scenario --uavs 1000 | head -1`: the reader takes one line and closes.
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_skycover"))
        .args(["new-scenario", "--uavs", "1000", "--seed", "3"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert_eq!(first.trim(), "{");
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    // Done before the pipe closed, or ended by SIGPIPE, as `cat` is.
    assert!(
        out.status.success() || out.status.signal() == Some(libc::SIGPIPE),
        "{:?}: {err}",
        out.status
    );
}
