//! Helpers shared by the integration tests that drive the service's router without a socket.
#![allow(dead_code)] // each test binary uses its own subset

use axum::body::Body;
use axum::http::{header, HeaderMap, Request, StatusCode};
use axum::Router;
use serde_json::{json, Value};
use skycover::scenario::Scenario;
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
    let mut b = Request::builder().method(method).uri(uri);
    if let Some(ct) = ct {
        b = b.header(header::CONTENT_TYPE, ct);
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
