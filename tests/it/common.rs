//! Helpers shared by the integration tests that drive the service's router without a socket.

use axum::body::Body;
use axum::http::{header, HeaderMap, Request, StatusCode};
use axum::Router;
use serde_json::{json, Value};
use skycover::model::scenario::Scenario;
use std::sync::OnceLock;
use tower::ServiceExt;

/// A response, read whole.
pub struct Resp {
    pub status: StatusCode,
    pub headers: HeaderMap,
    pub text: String,
}

impl Resp {
    /// The body as JSON (panics with the body when it is not).
    pub fn json(&self) -> Value {
        serde_json::from_str(&self.text).unwrap_or_else(|e| panic!("not JSON ({e}): {}", self.text))
    }

    /// The Content-Type header, or "".
    pub fn content_type(&self) -> String {
        self.headers
            .get(header::CONTENT_TYPE)
            .map(|v| v.to_str().unwrap().to_string())
            .unwrap_or_default()
    }
}

/// One request through the router (`oneshot`), with an optional Content-Type.
pub async fn send(
    app: &Router,
    method: &str,
    uri: &str,
    ct: Option<&str>,
    body: impl Into<Body>,
) -> Resp {
    send_with(app, method, uri, ct, &[], body).await
}

/// [`send`] with extra headers.
pub async fn send_with(
    app: &Router,
    method: &str,
    uri: &str,
    ct: Option<&str>,
    headers: &[(header::HeaderName, &str)],
    body: impl Into<Body>,
) -> Resp {
    let mut b = Request::builder().method(method).uri(uri);
    if let Some(ct) = ct {
        b = b.header(header::CONTENT_TYPE, ct);
    }
    for (k, v) in headers {
        b = b.header(k, *v);
    }
    let resp = app
        .clone()
        .oneshot(b.body(body.into()).unwrap())
        .await
        .unwrap();
    let status = resp.status();
    let headers = resp.headers().clone();
    let bytes = axum::body::to_bytes(resp.into_body(), 64 << 20)
        .await
        .unwrap();
    Resp {
        status,
        headers,
        text: String::from_utf8(bytes.to_vec()).unwrap(),
    }
}

/// `GET uri`.
pub async fn get(app: &Router, uri: &str) -> Resp {
    send(app, "GET", uri, None, Body::empty()).await
}

/// `POST uri` with a JSON body.
pub async fn post(app: &Router, uri: &str, body: &Value) -> Resp {
    send(app, "POST", uri, Some("application/json"), body.to_string()).await
}

/// `POST uri` with raw text declared as JSON.
pub async fn post_raw(app: &Router, uri: &str, body: &str) -> Resp {
    send(app, "POST", uri, Some("application/json"), body.to_string()).await
}

/// A bundled scenario's start swarm as request UAVs `u0`, `u1`, ...
pub fn start_uavs(name: &str) -> Vec<Value> {
    let s = Scenario::bundled(name).unwrap();
    s.start
        .iter()
        .enumerate()
        .map(|(i, p)| json!({"id": format!("u{i}"), "x": p.x, "y": p.y}))
        .collect()
}

/// api/openapi.yaml, parsed once.
pub fn openapi() -> &'static Value {
    static DOC: OnceLock<Value> = OnceLock::new();
    DOC.get_or_init(|| {
        let text =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/api/openapi.yaml"))
                .unwrap();
        serde_norway::from_str(&text).expect("api/openapi.yaml parses")
    })
}

pub fn deref<'a>(doc: &'a Value, v: &'a Value) -> &'a Value {
    match v.get("$ref").and_then(Value::as_str) {
        Some(r) => doc
            .pointer(r.trim_start_matches('#'))
            .unwrap_or_else(|| panic!("dangling {r}")),
        None => v,
    }
}

/// Check a real response against the document: the operation exists, documents this status,
/// the answer carries the headers documented as required, and (for JSON) the body validates
/// against the response schema.
pub fn conforms(method: &str, path: &str, r: &Resp) {
    let resp = documented(method, path, r);
    for (name, h) in resp["headers"].as_object().into_iter().flatten() {
        let h = deref(openapi(), h);
        if h["required"] == true {
            let value = r.headers.get(name.as_str()).unwrap_or_else(|| {
                panic!(
                    "{method} {path} {}: no header {name}, documented as required",
                    r.status
                )
            });
            let errors = schema_errors(&h["schema"], &Value::from(value.to_str().unwrap()));
            assert!(
                errors.is_empty(),
                "{method} {path}: header {name}: {errors:?}"
            );
        }
    }
    conforms_body(method, path, r);
}

/// The documented response of `method path` for the status of `r`.
fn documented(method: &str, path: &str, r: &Resp) -> &'static Value {
    let doc = openapi();
    let op = &doc["paths"][path][method.to_ascii_lowercase()];
    assert!(op.is_object(), "{method} {path} is not documented");
    let status = r.status.as_u16().to_string();
    let resp = op["responses"].get(&status).unwrap_or_else(|| {
        panic!(
            "{method} {path}: status {status} is not documented ({})",
            r.text
        )
    });
    deref(doc, resp)
}

/// [`conforms`] without the headers: for a body alone, such as an example of the document.
pub fn conforms_body(method: &str, path: &str, r: &Resp) {
    let resp = documented(method, path, r);
    let status = r.status.as_u16();
    let content = resp["content"].as_object().expect("documented content");
    let ct = r.content_type();
    let (media, media_obj) = content
        .iter()
        .find(|(m, _)| ct.starts_with(m.as_str()))
        .unwrap_or_else(|| panic!("{method} {path} {status}: content type {ct:?} not documented"));
    if media != "application/json" {
        return;
    }
    let errors = schema_errors(&media_obj["schema"], &r.json());
    assert!(
        errors.is_empty(),
        "{method} {path} {status}: {errors:?}\nbody: {}",
        r.text
    );
}

/// Where `value` breaks `schema`, a schema of api/openapi.yaml (its `$ref`s resolved against the
/// document's components).
pub fn schema_errors(schema: &Value, value: &Value) -> Vec<String> {
    let mut schema = schema.clone();
    schema
        .as_object_mut()
        .unwrap()
        .insert("components".into(), openapi()["components"].clone());
    let validator = jsonschema::options()
        .with_draft(jsonschema::Draft::Draft202012)
        .build(&schema)
        .unwrap_or_else(|e| panic!("schema {schema}: {e}"));
    validator
        .iter_errors(value)
        .map(|e| format!("{} at {}", e, e.instance_path))
        .collect()
}

/// Run `cmd` with `input` on its standard input; its output.
pub fn output_with_stdin(mut cmd: std::process::Command, input: &[u8]) -> std::process::Output {
    use std::io::Write;
    use std::process::Stdio;
    let mut child = cmd
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(input).unwrap();
    child.wait_with_output().unwrap()
}

/// The service's state over the bundled catalog plus [`Slow`] (`slow`) sleeping `d` a plan.
pub fn with_slow_planner(
    cfg: skycover::server::ServerConfig,
    d: std::time::Duration,
) -> std::sync::Arc<skycover::server::AppState> {
    let mut c = skycover::server::load_catalog(None, None).unwrap();
    c.planners.add(std::sync::Arc::new(Slow(d))).unwrap();
    skycover::server::AppState::with_catalog(cfg, c)
}

/// Sleeps, then hovers: a costly planner (it cannot say what it costs), for timeouts, in-flight
/// limits and admission.
pub struct Slow(pub std::time::Duration);

impl skycover::planner::Planner for Slow {
    fn name(&self) -> &str {
        "slow"
    }
    fn plan(
        &self,
        _w: &skycover::model::World,
        s: &skycover::model::SwarmState,
    ) -> Result<skycover::planner::Plan, skycover::planner::PlanError> {
        std::thread::sleep(self.0);
        Ok(skycover::planner::Plan {
            commands: vec![skycover::model::swarm::Command::HOVER; s.ids.len()],
            fallback: None,
        })
    }
}

/// Run the `skycover` binary in `dir` with `args`, to completion.
pub fn cli(dir: &std::path::Path, args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_skycover"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap()
}

/// The variable that makes every outside tool a test uses required (`.ci/run` sets it).
pub const REQUIRE_TOOLS_VAR: &str = "SKYCOVER_REQUIRE_TOOLS";

/// Whether a test may go on with an outside tool (`present` says whether it was found). A missing
/// tool fails the test, saying how to install it, when `SKYCOVER_REQUIRE_TOOLS=1`; otherwise one
/// line on the terminal says which check was skipped and how to install the tool, and the caller
/// returns (so the README's test command passes on a machine with Rust alone, and says what it
/// did not check). The line is written to the terminal's stderr handle itself, which the test
/// harness does not capture, so it shows under a passing test.
pub fn outside_tool(present: bool, tool: &str, install: &str, check: &str) -> bool {
    use std::io::Write;
    if present {
        return true;
    }
    if std::env::var(REQUIRE_TOOLS_VAR).as_deref() == Ok("1") {
        panic!("{tool} is missing ({REQUIRE_TOOLS_VAR}=1 makes it required): {install}");
    }
    let _ = writeln!(
        std::io::stderr(),
        "skipped {check}: {tool} is missing ({install})"
    );
    false
}

/// Whether `program` runs (`program ARGS` starts and exits 0).
pub fn runs(program: &str, args: &[&str]) -> bool {
    std::process::Command::new(program)
        .args(args)
        .output()
        .is_ok_and(|o| o.status.success())
}
