//! Every error the service sends is JSON `{"error": {"code", "message", "field"?}}`: request
//! errors from the library, body rejections ([`ApiJson`]), and axum's and tower's own responses
//! (404, 405, timeouts, overload, panics), which [`json_errors`] rewrites.

use crate::api::RequestError;
use axum::body::{Body, Bytes};
use axum::extract::{FromRequest, Request};
use axum::http::{header, HeaderValue, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::borrow::Cow;

/// Seconds a client is told to wait (`Retry-After`) after a 503.
pub const RETRY_AFTER_S: u64 = 1;

/// The error body's inner object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ErrorDetail {
    /// Machine-readable kind (`malformed_json`, `invalid_value`, `unknown_planner`, ...).
    pub code: String,
    /// What was wrong and what was expected.
    pub message: String,
    /// JSON path of the offending field, when there is one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
}

/// The error body: `{"error": {...}}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ErrorBody {
    /// The error.
    pub error: ErrorDetail,
}

/// An error response.
#[derive(Debug, Clone, PartialEq)]
pub struct ApiError {
    /// HTTP status.
    pub status: StatusCode,
    /// Machine-readable kind.
    pub code: Cow<'static, str>,
    /// What was wrong.
    pub message: String,
    /// JSON path of the offending field.
    pub field: Option<String>,
}

impl ApiError {
    /// An error without a field.
    pub fn new(
        status: StatusCode,
        code: impl Into<Cow<'static, str>>,
        message: impl Into<String>,
    ) -> Self {
        ApiError {
            status,
            code: code.into(),
            message: message.into(),
            field: None,
        }
    }

    /// A 500 for a bug on the server side (a panic, a lost task).
    pub fn internal(message: impl Into<String>) -> Self {
        Self::new(StatusCode::INTERNAL_SERVER_ERROR, "internal", message)
    }

    /// The 503 sent while the costly lane (solvers, networks, inline scenarios) is full.
    pub fn overloaded_lane() -> Self {
        Self::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "overloaded",
            format!(
                "the service is at its limit of costly requests (convex, DDPG, inline scenarios) in flight; retry after {RETRY_AFTER_S} s"
            ),
        )
    }

    /// What a job stopped because its client closed or reset the connection ends with: 499
    /// (nginx's "client closed request"), seen only in the request log and metrics, since no
    /// one is left to read it.
    pub fn client_closed() -> Self {
        Self::new(
            StatusCode::from_u16(499).expect("499 is a valid status code"),
            "client_closed",
            "the client closed the connection before the answer was ready; the work was stopped",
        )
    }

    /// The 503 of a job stopped because the service is shutting down.
    pub fn shutting_down() -> Self {
        Self::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "shutting_down",
            "the service is shutting down; retry on another instance",
        )
    }

    /// The 413 of a body over `limit` bytes.
    pub fn body_too_large(limit: usize) -> Self {
        Self::new(
            StatusCode::PAYLOAD_TOO_LARGE,
            "body_too_large",
            format!("the request body exceeds the service's body limit of {limit} bytes"),
        )
    }

    /// The 503 sent while the service is overloaded.
    pub fn overloaded() -> Self {
        Self::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "overloaded",
            format!(
                "the service is at its limit of requests in flight; retry after {RETRY_AFTER_S} s"
            ),
        )
    }
}

/// A request error from the library is the client's: 422 with its code and field.
impl From<RequestError> for ApiError {
    fn from(e: RequestError) -> Self {
        ApiError {
            status: StatusCode::UNPROCESSABLE_ENTITY,
            code: Cow::Borrowed(e.code),
            message: e.message,
            field: e.field,
        }
    }
}

/// Longest quotation of a client's value in an error message (characters).
pub const QUOTE_CHARS: usize = 40;
/// Longest error message sent (bytes); longer ones are cut (the bounded quotes keep them far
/// shorter; this is the backstop).
pub const MAX_MESSAGE_BYTES: usize = 2048;
/// Longest `field` path sent (bytes).
pub const MAX_FIELD_BYTES: usize = 256;

/// A client's value quoted for an error message: at most [`QUOTE_CHARS`] characters, then how
/// much was left out, so an error never echoes a large input back.
pub fn quote(s: &str) -> String {
    crate::model::state::quote(s, QUOTE_CHARS)
}

/// Shorten every quoted segment of a message (between backticks, as serde quotes a key, or
/// between double quotes, as `{:?}` quotes a string) to [`QUOTE_CHARS`] characters.
pub fn shorten_quotes(msg: &str) -> String {
    let chars: Vec<char> = msg.chars().collect();
    let mut out = String::with_capacity(msg.len().min(4 * MAX_MESSAGE_BYTES));
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        if c == '`' || c == '"' {
            // Find the closing quote (a double-quoted segment may hold \" escapes).
            let mut j = i + 1;
            while j < chars.len() && chars[j] != c {
                if c == '"' && chars[j] == '\\' {
                    j += 1;
                }
                j += 1;
            }
            if j < chars.len() {
                let inner = &chars[i + 1..j];
                out.push(c);
                if inner.len() > QUOTE_CHARS {
                    let mut end = QUOTE_CHARS;
                    // Never cut an escape in two.
                    if c == '"'
                        && inner[..end]
                            .iter()
                            .rev()
                            .take_while(|&&x| x == '\\')
                            .count()
                            % 2
                            == 1
                    {
                        end -= 1;
                    }
                    out.extend(&inner[..end]);
                    out.push(c);
                    out.push_str(&format!("... ({} characters)", inner.len()));
                } else {
                    out.extend(inner);
                    out.push(c);
                }
                i = j + 1;
                continue;
            }
        }
        out.push(c);
        i += 1;
    }
    out
}

/// Cut `s` to at most `max` bytes at a character boundary, marking the cut.
fn bounded(mut s: String, max: usize) -> String {
    if s.len() > max {
        let mut end = max.saturating_sub(3);
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        s.truncate(end);
        s.push_str("...");
    }
    s
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let body = ErrorBody {
            error: ErrorDetail {
                code: self.code.into_owned(),
                message: bounded(shorten_quotes(&self.message), MAX_MESSAGE_BYTES),
                field: self.field.map(|f| bounded(f, MAX_FIELD_BYTES)),
            },
        };
        let mut resp = (self.status, axum::Json(body)).into_response();
        if self.status == StatusCode::SERVICE_UNAVAILABLE {
            resp.headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from(RETRY_AFTER_S));
        }
        resp
    }
}

/// A JSON body extractor whose every rejection is an [`ApiError`]: 415 without
/// `Content-Type: application/json`, 413 past the body limit, 400 for malformed JSON (including
/// numbers out of range such as `1e400`, and trailing characters), 422 for a well-formed body of
/// the wrong shape (wrong types, missing or unknown fields), naming the field's JSON path.
#[derive(Debug, Clone)]
pub struct ApiJson<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for ApiJson<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, ApiError> {
        let ct = req
            .headers()
            .get(header::CONTENT_TYPE)
            .and_then(|v| v.to_str().ok())
            .map(|s| {
                s.split(';')
                    .next()
                    .unwrap_or("")
                    .trim()
                    .to_ascii_lowercase()
            });
        if ct.as_deref() != Some("application/json") {
            return Err(ApiError::new(
                StatusCode::UNSUPPORTED_MEDIA_TYPE,
                "unsupported_media_type",
                match ct {
                    None => "missing Content-Type: send the body as application/json".to_string(),
                    Some(c) => format!(
                        "Content-Type {} is not accepted: send the body as application/json",
                        quote(&c)
                    ),
                },
            ));
        }
        let bytes = Bytes::from_request(req, state).await.map_err(|r| {
            if r.status() == StatusCode::PAYLOAD_TOO_LARGE {
                ApiError::new(
                    StatusCode::PAYLOAD_TOO_LARGE,
                    "body_too_large",
                    "the request body exceeds the service's body limit",
                )
            } else {
                ApiError::new(StatusCode::BAD_REQUEST, "unreadable_body", r.body_text())
            }
        })?;
        parse_json(&bytes).map(ApiJson)
    }
}

/// Parse a JSON body into `T`, with the errors of [`ApiJson`].
pub fn parse_json<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, ApiError> {
    // Syntax first, so a broken document is always a 400 whatever its shape.
    serde_json::from_slice::<serde::de::IgnoredAny>(bytes).map_err(|e| json_error(e, None))?;
    let de = &mut serde_json::Deserializer::from_slice(bytes);
    let value: Result<T, _> = serde_path_to_error::deserialize(&mut *de);
    let value = value.map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        json_error(inner, (path != ".").then_some(path))
    })?;
    de.end().map_err(|e| json_error(e, None))?;
    Ok(value)
}

fn json_error(e: serde_json::Error, field: Option<String>) -> ApiError {
    use serde_json::error::Category;
    match e.classify() {
        Category::Data => ApiError {
            status: StatusCode::UNPROCESSABLE_ENTITY,
            code: Cow::Borrowed("invalid_body"),
            message: match &field {
                Some(f) => format!("field `{f}`: {e}"),
                None => format!("body: {e}"),
            },
            field,
        },
        Category::Syntax | Category::Eof | Category::Io => {
            let text = e.to_string();
            let code = if text.contains("number out of range") {
                "number_out_of_range"
            } else {
                "malformed_json"
            };
            ApiError {
                status: StatusCode::BAD_REQUEST,
                code: Cow::Borrowed(code),
                message: format!(
                    "malformed JSON: {text} (numbers must be finite and within the range of f64)"
                ),
                field,
            }
        }
    }
}

fn is_json(resp: &Response) -> bool {
    resp.headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("application/json"))
}

/// Middleware: rewrite every error response that is not already JSON (axum's 404 and 405,
/// tower-http's timeout, anything else) into the JSON error body, keeping its status and
/// headers (`Allow`, `Retry-After`).
pub async fn json_errors(req: Request, next: Next) -> Response {
    let method = req.method().clone();
    let path = req.uri().path().to_string();
    let matched = req
        .extensions()
        .get::<axum::extract::MatchedPath>()
        .map(|m| m.as_str().to_string());
    let resp = next.run(req).await;
    let status = resp.status();
    if status.as_u16() < 400 || is_json(&resp) {
        return resp;
    }
    let (mut parts, body) = resp.into_parts();
    let text = axum::body::to_bytes(body, 4096)
        .await
        .map(|b| String::from_utf8_lossy(&b).trim().to_string())
        .unwrap_or_default();
    let err = match status {
        StatusCode::NOT_FOUND => ApiError::new(
            status,
            "not_found",
            format!("no such resource: {method} {path}"),
        ),
        StatusCode::METHOD_NOT_ALLOWED => {
            let allow: Vec<&str> = super::ROUTES
                .iter()
                .filter(|(_, p)| Some(*p) == matched.as_deref())
                .map(|(m, _)| *m)
                .collect();
            let allow = allow.join(", ");
            ApiError::new(
                status,
                "method_not_allowed",
                format!("method {method} is not allowed on {path} (allowed: {allow})"),
            )
        }
        StatusCode::SERVICE_UNAVAILABLE | StatusCode::REQUEST_TIMEOUT => ApiError::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "timeout",
            format!(
                "{method} {path} did not finish within the service's request timeout; retry later"
            ),
        ),
        StatusCode::PAYLOAD_TOO_LARGE => ApiError::new(
            status,
            "body_too_large",
            "the request body exceeds the service's body limit",
        ),
        s if s.is_server_error() => ApiError::internal(if text.is_empty() {
            "internal error".to_string()
        } else {
            text
        }),
        s => ApiError::new(
            s,
            "bad_request",
            if text.is_empty() {
                s.canonical_reason().unwrap_or("bad request").to_string()
            } else {
                text
            },
        ),
    };
    let new = err.into_response();
    let (new_parts, new_body) = new.into_parts();
    parts.status = new_parts.status;
    parts.headers.remove(header::CONTENT_LENGTH);
    for (k, v) in new_parts.headers.iter() {
        parts.headers.insert(k.clone(), v.clone());
    }
    Response::from_parts(parts, new_body)
}

/// `CatchPanicLayer` handler: a JSON 500 that does not leak the panic's text.
pub fn panic_response(_payload: Box<dyn std::any::Any + Send + 'static>) -> Response<Body> {
    ApiError::internal("the server hit an internal error while handling this request")
        .into_response()
}
