//! Routes kept for the clients that use them, but replaced by a newer version. Every answer on
//! such a route (errors included, whichever layer gives them) carries
//!
//! - `Deprecation: @<unix seconds>` (RFC 9745: a Structured Fields date, the moment the route
//!   was deprecated), and
//! - `Link: <successor>; rel="successor-version", </docs#operation/...>; rel="deprecation";
//!   type="text/html"` (RFC 8288 links: the route that replaces it, and where the change is
//!   described).
//!
//! A deprecated route behaves as before; nothing else about its answers changes.

use axum::extract::{MatchedPath, Request};
use axum::http::HeaderValue;
use axum::middleware::Next;
use axum::response::Response;

/// A deprecated route.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Deprecated {
    /// The route template (a path of [`super::ROUTES`]).
    pub path: &'static str,
    /// When it was deprecated, in seconds since the Unix epoch.
    pub since: i64,
    /// The route that replaces it.
    pub successor: &'static str,
    /// Its operation id in `api/openapi.yaml`, whose description says what changed.
    pub operation_id: &'static str,
}

/// Every deprecated route. `api/openapi.yaml` marks exactly these operations `deprecated` (a
/// test checks both).
pub const DEPRECATED: &[Deprecated] = &[Deprecated {
    // POST /v2/evaluate answers the `metrics` object of POST /v1/plan; 2026-12-14T00:00:00Z.
    path: "/v1/evaluate",
    since: 1_797_206_400,
    successor: "/v2/evaluate",
    operation_id: "evaluate",
}];

/// The deprecation of route template `path`, if it is deprecated.
pub fn of(path: &str) -> Option<&'static Deprecated> {
    DEPRECATED.iter().find(|d| d.path == path)
}

impl Deprecated {
    /// The `Deprecation` header's value: `@` and the Unix time (RFC 9745, section 2.1).
    pub fn header(&self) -> String {
        format!("@{}", self.since)
    }

    /// The `Link` header's value: the successor and the documentation of the change.
    pub fn link(&self) -> String {
        format!(
            "<{}>; rel=\"successor-version\", </docs#operation/{}>; rel=\"deprecation\"; type=\"text/html\"",
            self.successor, self.operation_id
        )
    }
}

/// Middleware: mark every answer on a deprecated route.
pub async fn mark(req: Request, next: Next) -> Response {
    let deprecated = req
        .extensions()
        .get::<MatchedPath>()
        .and_then(|p| of(p.as_str()));
    let mut resp = next.run(req).await;
    if let Some(d) = deprecated {
        let headers = resp.headers_mut();
        for (name, value) in [("deprecation", d.header()), ("link", d.link())] {
            if let Ok(v) = HeaderValue::from_str(&value) {
                headers.insert(name, v);
            }
        }
    }
    resp
}
