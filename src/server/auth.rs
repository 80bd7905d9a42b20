//! Access control: bearer tokens with scopes, read from a tokens file, and per-token limits.
//!
//! The tokens file holds one token a line: `NAME TOKEN SCOPES [rate=R] [in_flight=K]`, fields
//! separated by blanks, `#` starting a comment, blank lines ignored. `SCOPES` is a
//! comma-separated list of [`Scope`]s. `rate` is the token's requests per second (a bucket of
//! one second's worth, at least 1, so short bursts pass); `in_flight` its requests handled at
//! once. The file is refused at start when anyone but its owner and group may read it or its
//! group may write it, or when a line is malformed (the error names the line, never the token).
//!
//! Only SHA-256 digests of the tokens are kept, and a presented token is compared with every
//! digest in constant time. The token's *name* labels the request metrics; the token itself is
//! never logged nor echoed.
//!
//! [`ROUTE_ACCESS`] says which scope each route needs; [`authorize`] is the middleware that
//! enforces it (401 for a missing or unknown token, 403 for a token without the scope, 429 past
//! the token's limits).

use super::error::{ApiError, RETRY_AFTER_S};
use super::state::AppState;
use axum::extract::{MatchedPath, Request, State};
use axum::http::{header, HeaderValue, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use sha2::{Digest, Sha256};
use std::fmt;
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use subtle::ConstantTimeEq;
use tokio::sync::Semaphore;

/// What a token may do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scope {
    /// The planning routes: `POST /v1/plan`, `/v2/evaluate`, `/v1/evaluate`, `/v1/land`,
    /// `/v1/navigate`.
    Plan,
    /// The dashboard's `GET /v1/...` routes and `GET /metrics`.
    Read,
    /// Everything.
    Admin,
}

impl Scope {
    /// The scope's name in the tokens file and in error messages.
    pub fn name(self) -> &'static str {
        match self {
            Scope::Plan => "plan",
            Scope::Read => "read",
            Scope::Admin => "admin",
        }
    }

    fn parse(s: &str) -> Option<Scope> {
        [Scope::Plan, Scope::Read, Scope::Admin]
            .into_iter()
            .find(|c| c.name() == s)
    }
}

/// Who may call a route.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// Anyone: probes, the dashboard page (it asks for a token itself), the API document.
    Open,
    /// A token with this scope (or `admin`).
    Needs(Scope),
}

/// Every route of [`super::ROUTES`] with who may call it (a test checks both lists agree, and
/// that `api/openapi.yaml` declares the same security per operation).
pub const ROUTE_ACCESS: &[(&str, &str, Access)] = &[
    ("POST", "/v1/plan", Access::Needs(Scope::Plan)),
    ("POST", "/v2/evaluate", Access::Needs(Scope::Plan)),
    ("POST", "/v1/evaluate", Access::Needs(Scope::Plan)),
    ("GET", "/v1/scenarios", Access::Needs(Scope::Read)),
    ("GET", "/v1/scenarios/{name}", Access::Needs(Scope::Read)),
    ("GET", "/v1/planners", Access::Needs(Scope::Read)),
    ("GET", "/v1/swarms", Access::Needs(Scope::Read)),
    ("GET", "/v1/swarms/{id}/metrics", Access::Needs(Scope::Read)),
    ("GET", "/v1/swarms/{id}/state", Access::Needs(Scope::Read)),
    ("GET", "/v1/swarms/{id}/field", Access::Needs(Scope::Read)),
    (
        "GET",
        "/v1/scenarios/{name}/field",
        Access::Needs(Scope::Read),
    ),
    (
        "GET",
        "/v1/scenarios/{name}/start",
        Access::Needs(Scope::Read),
    ),
    ("POST", "/v1/land", Access::Needs(Scope::Plan)),
    ("POST", "/v1/navigate", Access::Needs(Scope::Plan)),
    ("GET", "/", Access::Open),
    ("GET", "/metrics", Access::Needs(Scope::Read)),
    ("GET", "/healthz", Access::Open),
    ("GET", "/readyz", Access::Open),
    ("GET", "/openapi.yaml", Access::Open),
    // The API documentation page and the document it renders, like /openapi.yaml.
    ("GET", "/openapi.json", Access::Open),
    ("GET", "/docs", Access::Open),
    ("GET", "/docs/redoc.standalone.js", Access::Open),
];

/// Who may call `method path` (a matched route template). A method the route does not serve
/// is open here: the router answers it 405 without running anything.
pub fn route_access(method: &str, path: &str) -> Access {
    let method = if method == "HEAD" { "GET" } else { method };
    ROUTE_ACCESS
        .iter()
        .find(|(m, p, _)| *m == method && *p == path)
        .map(|(_, _, a)| *a)
        .unwrap_or(Access::Open)
}

/// Limits given to tokens whose line sets none.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TokenDefaults {
    /// Requests per second; `None`: no rate limit.
    pub rate: Option<f64>,
    /// Requests handled at once.
    pub in_flight: usize,
}

/// A token, as the service keeps it: its name, the digest of its secret, its scopes and limits.
pub struct TokenEntry {
    /// The token's name (metrics label; error messages may say it).
    pub name: Arc<str>,
    digest: [u8; 32],
    scopes: Vec<Scope>,
    /// Requests per second, if limited.
    pub rate: Option<f64>,
    /// Requests handled at once.
    pub in_flight: usize,
    bucket: Mutex<Bucket>,
    slots: Arc<Semaphore>,
}

impl fmt::Debug for TokenEntry {
    // Never the digest: a log line should not help anyone guess.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("TokenEntry")
            .field("name", &self.name)
            .field("scopes", &self.scopes)
            .field("rate", &self.rate)
            .field("in_flight", &self.in_flight)
            .finish_non_exhaustive()
    }
}

impl TokenEntry {
    /// Whether the token may call a route that needs `scope`.
    pub fn allows(&self, scope: Scope) -> bool {
        self.scopes.contains(&Scope::Admin) || self.scopes.contains(&scope)
    }
}

/// A token bucket: `capacity` requests, refilled at `rate` a second.
#[derive(Debug)]
struct Bucket {
    level: f64,
    last: Instant,
}

impl Bucket {
    /// Take one request's worth, or say how long until one is there.
    fn take(&mut self, rate: f64, now: Instant) -> Result<(), Duration> {
        let capacity = rate.max(1.0);
        let dt = now.saturating_duration_since(self.last).as_secs_f64();
        self.level = (self.level + dt * rate).min(capacity);
        self.last = now;
        if self.level >= 1.0 {
            self.level -= 1.0;
            Ok(())
        } else {
            Err(Duration::from_secs_f64((1.0 - self.level) / rate))
        }
    }
}

/// The tokens the service accepts.
#[derive(Debug)]
pub struct TokenTable {
    entries: Vec<TokenEntry>,
}

/// A malformed tokens file: the line (1-based) and what is wrong with it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("line {line}: {message}")]
pub struct TokensError {
    /// 1-based line number.
    pub line: usize,
    /// What was wrong and what was expected (never the token).
    pub message: String,
}

/// Fewest characters of a token: 16 random characters are far beyond guessing through a
/// rate-limited HTTP port; the documented recipe makes 64.
pub const MIN_TOKEN_CHARS: usize = 16;
/// Longest token name (it is a metrics label).
pub const MAX_NAME_CHARS: usize = 64;

fn sha256(s: &[u8]) -> [u8; 32] {
    Sha256::digest(s).into()
}

/// RFC 6750's b64token: what may follow `Bearer ` in a header.
fn is_b64token(s: &str) -> bool {
    let body = s.trim_end_matches('=');
    !body.is_empty()
        && body
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"-._~+/".contains(&b))
}

impl TokenTable {
    /// Parse a tokens file's text.
    pub fn parse(text: &str, defaults: TokenDefaults) -> Result<TokenTable, TokensError> {
        let mut entries: Vec<TokenEntry> = Vec::new();
        let mut lines_of: Vec<usize> = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            let err = |message: String| TokensError { line, message };
            let content = raw.split('#').next().unwrap_or("").trim();
            if content.is_empty() {
                continue;
            }
            let fields: Vec<&str> = content.split_whitespace().collect();
            if fields.len() < 3 {
                return Err(err(format!(
                    "expected NAME TOKEN SCOPES [rate=R] [in_flight=K], got {} field(s)",
                    fields.len()
                )));
            }
            let (name, token, scopes) = (fields[0], fields[1], fields[2]);
            if name.chars().count() > MAX_NAME_CHARS
                || !name
                    .bytes()
                    .all(|b| b.is_ascii_alphanumeric() || b"_.-".contains(&b))
            {
                return Err(err(format!(
                    "the name must be 1-{MAX_NAME_CHARS} characters of A-Z a-z 0-9 _ . - (it labels the metrics)"
                )));
            }
            if !is_b64token(token) {
                return Err(err(format!(
                    "the token of {name:?} has characters a bearer token cannot carry (use A-Z a-z 0-9 - . _ ~ + /)"
                )));
            }
            let len = token.chars().count();
            if len < MIN_TOKEN_CHARS {
                return Err(err(format!(
                    "the token of {name:?} has {len} characters; at least {MIN_TOKEN_CHARS} are required (e.g. `openssl rand -hex 32`)"
                )));
            }
            let mut parsed = Vec::new();
            for s in scopes.split(',') {
                match Scope::parse(s) {
                    Some(sc) if !parsed.contains(&sc) => parsed.push(sc),
                    Some(_) => {}
                    None => {
                        return Err(err(format!(
                            "unknown scope {s:?} for {name:?}; scopes are plan, read, admin (comma-separated)"
                        )))
                    }
                }
            }
            let mut rate = defaults.rate;
            let mut in_flight = defaults.in_flight;
            for opt in &fields[3..] {
                match opt.split_once('=') {
                    Some(("rate", v)) => match v.parse::<f64>() {
                        Ok(r) if r.is_finite() && r > 0.0 => rate = Some(r),
                        _ => {
                            return Err(err(format!(
                                "rate={v:?}: expected requests per second, a finite number > 0"
                            )))
                        }
                    },
                    Some(("in_flight", v)) => match v.parse::<usize>() {
                        Ok(k) if k > 0 => in_flight = k,
                        _ => {
                            return Err(err(format!(
                                "in_flight={v:?}: expected a whole number of requests > 0"
                            )))
                        }
                    },
                    _ => {
                        return Err(err(format!(
                            "unknown option {opt:?}; options are rate=R and in_flight=K"
                        )))
                    }
                }
            }
            let digest = sha256(token.as_bytes());
            if let Some(j) = entries.iter().position(|e| &*e.name == name) {
                return Err(err(format!(
                    "the name {name:?} is already used on line {}",
                    lines_of[j]
                )));
            }
            if let Some(j) = entries.iter().position(|e| e.digest == digest) {
                return Err(err(format!(
                    "the token of {name:?} is the same as that of line {}; give each client its own",
                    lines_of[j]
                )));
            }
            entries.push(TokenEntry {
                name: Arc::from(name),
                digest,
                scopes: parsed,
                rate,
                in_flight: in_flight.max(1),
                bucket: Mutex::new(Bucket {
                    level: rate.map_or(0.0, |r| r.max(1.0)),
                    last: Instant::now(),
                }),
                slots: Arc::new(Semaphore::new(in_flight.max(1))),
            });
            lines_of.push(line);
        }
        if entries.is_empty() {
            return Err(TokensError {
                line: text.lines().count().max(1),
                message: "no token in the file (expected lines NAME TOKEN SCOPES)".into(),
            });
        }
        Ok(TokenTable { entries })
    }

    /// Read and parse a tokens file, refusing it when others may read it or its group may
    /// write it.
    pub fn load(path: &Path, defaults: TokenDefaults) -> anyhow::Result<TokenTable> {
        use anyhow::Context;
        let meta = std::fs::metadata(path)
            .with_context(|| format!("cannot read the tokens file {}", path.display()))?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = meta.permissions().mode() & 0o777;
            if mode & 0o027 != 0 {
                anyhow::bail!(
                    "the tokens file {} has mode {mode:03o}: others may read it or its group may write it; \
                     run `chmod 600 {}` (or 640 for a group that needs it)",
                    path.display(),
                    path.display()
                );
            }
        }
        #[cfg(not(unix))]
        let _ = meta;
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read the tokens file {}", path.display()))?;
        TokenTable::parse(&text, defaults)
            .with_context(|| format!("tokens file {}", path.display()))
    }

    /// The entry whose token is `presented`. Every digest is compared, in constant time, so
    /// the answer's timing says nothing about which token or how much of it matched.
    pub fn find(&self, presented: &str) -> Option<&TokenEntry> {
        let digest = sha256(presented.as_bytes());
        let mut found = None;
        for e in &self.entries {
            if bool::from(e.digest.ct_eq(&digest)) {
                found = Some(e);
            }
        }
        found
    }

    /// The tokens' names, in file order.
    pub fn names(&self) -> Vec<&str> {
        self.entries.iter().map(|e| &*e.name).collect()
    }
}

/// The name of the token a request was let in with, kept in the response's extensions for the
/// request metrics.
#[derive(Debug, Clone)]
pub struct TokenName(pub Arc<str>);

const REALM: &str = "skycover";

fn unauthorized(message: &str, invalid: bool) -> Response {
    let mut resp = ApiError::new(StatusCode::UNAUTHORIZED, "unauthorized", message).into_response();
    let challenge = if invalid {
        format!("Bearer realm=\"{REALM}\", error=\"invalid_token\"")
    } else {
        format!("Bearer realm=\"{REALM}\"")
    };
    if let Ok(v) = HeaderValue::from_str(&challenge) {
        resp.headers_mut().insert(header::WWW_AUTHENTICATE, v);
    }
    resp
}

fn too_many(code: &'static str, message: String, retry_s: u64) -> Response {
    let mut resp = ApiError::new(StatusCode::TOO_MANY_REQUESTS, code, message).into_response();
    resp.headers_mut()
        .insert(header::RETRY_AFTER, HeaderValue::from(retry_s.max(1)));
    resp
}

/// The token of an `Authorization: Bearer <token>` header: `Err` with the 401 to send.
fn bearer(req: &Request) -> Result<&str, Response> {
    let Some(value) = req.headers().get(header::AUTHORIZATION) else {
        return Err(unauthorized(
            "this route needs a token: send Authorization: Bearer <token>",
            false,
        ));
    };
    let value = value.to_str().unwrap_or("");
    let (scheme, token) = value.split_once(' ').unwrap_or((value, ""));
    if !scheme.eq_ignore_ascii_case("bearer") {
        return Err(unauthorized(
            "the Authorization header must use the Bearer scheme: Authorization: Bearer <token>",
            false,
        ));
    }
    Ok(token.trim())
}

/// Middleware: let a request through when its route is open, when the service runs without
/// tokens, or when it carries a token with the route's scope and within the token's limits.
pub async fn authorize(State(st): State<Arc<AppState>>, req: Request, next: Next) -> Response {
    let Some(table) = st.tokens() else {
        return next.run(req).await;
    };
    let Some(path) = req.extensions().get::<MatchedPath>().map(|p| p.as_str()) else {
        // No route matched: the fallback answers 404 and runs nothing.
        return next.run(req).await;
    };
    let Access::Needs(scope) = route_access(req.method().as_str(), path) else {
        return next.run(req).await;
    };
    let presented = match bearer(&req) {
        Ok(t) => t,
        Err(resp) => return resp,
    };
    let Some(entry) = table.find(presented) else {
        return unauthorized("the bearer token is not known to this service", true);
    };
    if !entry.allows(scope) {
        let mut resp = ApiError::new(
            StatusCode::FORBIDDEN,
            "forbidden",
            format!(
                "token {:?} lacks the `{}` scope that {} {path} needs",
                &*entry.name,
                scope.name(),
                req.method()
            ),
        )
        .into_response();
        let challenge = format!(
            "Bearer realm=\"{REALM}\", error=\"insufficient_scope\", scope=\"{}\"",
            scope.name()
        );
        if let Ok(v) = HeaderValue::from_str(&challenge) {
            resp.headers_mut().insert(header::WWW_AUTHENTICATE, v);
        }
        return with_name(resp, entry);
    }
    if let Some(rate) = entry.rate {
        let taken = entry
            .bucket
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .take(rate, Instant::now());
        if let Err(wait) = taken {
            let resp = too_many(
                "rate_limited",
                format!(
                    "token {:?} is over its rate of {rate} requests per second; retry after {:.1} s",
                    &*entry.name,
                    wait.as_secs_f64()
                ),
                wait.as_secs_f64().ceil() as u64,
            );
            return with_name(resp, entry);
        }
    }
    let Ok(_slot) = Arc::clone(&entry.slots).try_acquire_owned() else {
        let resp = too_many(
            "token_in_flight",
            format!(
                "token {:?} already has its {} requests in flight; retry after {RETRY_AFTER_S} s",
                &*entry.name, entry.in_flight
            ),
            RETRY_AFTER_S,
        );
        return with_name(resp, entry);
    };
    let resp = next.run(req).await;
    with_name(resp, entry)
}

fn with_name(mut resp: Response, entry: &TokenEntry) -> Response {
    resp.extensions_mut()
        .insert(TokenName(Arc::clone(&entry.name)));
    resp
}

#[cfg(test)]
mod tests {
    use super::*;

    const DEFAULTS: TokenDefaults = TokenDefaults {
        rate: None,
        in_flight: 4,
    };

    #[test]
    fn bucket_passes_its_capacity_then_refills_at_its_rate() {
        let t0 = Instant::now();
        let mut b = Bucket {
            level: 3.0,
            last: t0,
        };
        for _ in 0..3 {
            assert!(b.take(3.0, t0).is_ok());
        }
        // Empty: the next request is 1/3 s away.
        let wait = b.take(3.0, t0).unwrap_err();
        assert!((wait.as_secs_f64() - 1.0 / 3.0).abs() < 1e-9, "{wait:?}");
        assert!(b.take(3.0, t0 + Duration::from_millis(340)).is_ok());
        assert!(b.take(3.0, t0 + Duration::from_millis(340)).is_err());
    }

    #[test]
    fn comments_options_and_scopes_parse() {
        let t = TokenTable::parse(
            "# clients\n\nops  0123456789abcdef0123 admin   # all\n\
             dash abcdefghijklmnopqrst read,plan rate=2.5 in_flight=3\n",
            DEFAULTS,
        )
        .unwrap();
        assert_eq!(t.names(), ["ops", "dash"]);
        let dash = t.find("abcdefghijklmnopqrst").unwrap();
        assert_eq!(&*dash.name, "dash");
        assert!(dash.allows(Scope::Read) && dash.allows(Scope::Plan));
        assert!(!dash.allows(Scope::Admin));
        assert_eq!((dash.rate, dash.in_flight), (Some(2.5), 3));
        let ops = t.find("0123456789abcdef0123").unwrap();
        assert!(ops.allows(Scope::Plan) && ops.allows(Scope::Read));
        assert_eq!((ops.rate, ops.in_flight), (None, 4));
        assert!(t.find("0123456789abcdef012").is_none());
        assert!(t.find("").is_none());
    }

    #[test]
    fn bad_lines_are_named_and_the_token_never_appears() {
        let secret = "s3cretS3cretS3cret";
        let cases = [
            (format!("a {secret}\n"), 1, "got 2 field(s)"),
            (
                format!("a {secret} plan\nb {secret} read\n"),
                2,
                "same as that of line 1",
            ),
            (
                format!("a {secret} plan\n\na abcdefghijklmnopqrst read\n"),
                3,
                "already used on line 1",
            ),
            (
                format!("# x\na {secret} wirte\n"),
                2,
                "unknown scope \"wirte\"",
            ),
            (
                "a short plan\n".to_string(),
                1,
                "has 5 characters; at least 16",
            ),
            (
                format!("a {secret}\" plan\n"),
                1,
                "characters a bearer token cannot carry",
            ),
            (format!("a/b {secret} plan\n"), 1, "the name must be"),
            (format!("a {secret} plan rate=0\n"), 1, "rate=\"0\""),
            (
                format!("a {secret} plan in_flight=x\n"),
                1,
                "in_flight=\"x\"",
            ),
            (
                format!("a {secret} plan burst=3\n"),
                1,
                "unknown option \"burst=3\"",
            ),
            ("# only comments\n".to_string(), 1, "no token"),
        ];
        for (text, line, needle) in cases {
            let e = TokenTable::parse(&text, DEFAULTS).unwrap_err();
            assert_eq!(e.line, line, "{text:?}: {e}");
            assert!(e.message.contains(needle), "{text:?}: {e}");
            assert!(!e.to_string().contains("s3cret"), "{e}");
        }
    }

    #[test]
    fn every_route_has_its_access_decided() {
        let routes: Vec<(&str, &str)> = ROUTE_ACCESS.iter().map(|(m, p, _)| (*m, *p)).collect();
        assert_eq!(routes, super::super::ROUTES);
        assert_eq!(route_access("HEAD", "/metrics"), Access::Needs(Scope::Read));
        assert_eq!(route_access("GET", "/healthz"), Access::Open);
    }
}
