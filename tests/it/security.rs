//! Access control and transport security: bearer tokens and scopes on every route, the tokens
//! file refused when exposed or malformed, the loopback-only default, per-token limits, CORS,
//! and HTTPS round trips with certificates made here.

use crate::common;

use axum::body::Body;
use axum::http::{header, Request, StatusCode};
use axum::Router;
use common::{start_uavs, Resp, Slow};
use serde_json::{json, Value};
use skycover::server::auth::TokenTable;
use skycover::server::{app, check_cors_origins, check_exposure, load_catalog, AppState};
use skycover::server::{run_tls, tls, ServerConfig, ROUTES};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Command as Proc, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio_rustls::rustls;
use tower::ServiceExt;

const BIN: &str = env!("CARGO_BIN_EXE_skycover");

const PLAN_TOKEN: &str = "plan-0123456789abcdef0123456789";
const READ_TOKEN: &str = "read-0123456789abcdef0123456789";
const ADMIN_TOKEN: &str = "admin-0123456789abcdef012345678";
const BOTH_TOKEN: &str = "both-0123456789abcdef0123456789";

fn tokens_text() -> String {
    format!(
        "# name token scopes\n\
         planner {PLAN_TOKEN} plan\n\
         dash    {READ_TOKEN} read   # the dashboard\n\
         ops     {ADMIN_TOKEN} admin\n\
         both    {BOTH_TOKEN} plan,read\n"
    )
}

fn state_with_tokens(cfg: ServerConfig, tokens: &str) -> Arc<AppState> {
    let mut c = load_catalog(None, None).unwrap();
    c.planners
        .add(Arc::new(Slow(Duration::from_millis(800))))
        .unwrap();
    let st = AppState::with_catalog(cfg.clone(), c);
    st.set_tokens(TokenTable::parse(tokens, cfg.token_defaults()).unwrap());
    st
}

async fn call(
    app: &Router,
    method: &str,
    uri: &str,
    auth: Option<&str>,
    body: Option<&Value>,
) -> Resp {
    let headers: Vec<_> = auth
        .map(|a| (header::AUTHORIZATION, a))
        .into_iter()
        .collect();
    let ct = body.map(|_| "application/json");
    let body = body.map_or(String::new(), |v| v.to_string());
    common::send_with(app, method, uri, ct, &headers, body).await
}

fn bearer(t: &str) -> String {
    format!("Bearer {t}")
}

fn hover_body() -> Value {
    json!({"scenario": "paper-n20", "planner": "hover", "uavs": start_uavs("paper-n20")})
}

/// What each route needs, written out here from the scope list (not read from the
/// code's table): `None` open, else the scope.
fn expected_scope(method: &str, path: &str) -> Option<&'static str> {
    match (method, path) {
        ("GET", "/healthz")
        | ("GET", "/readyz")
        | ("GET", "/")
        | ("GET", "/openapi.yaml")
        | ("GET", "/openapi.json")
        | ("GET", "/docs")
        | ("GET", "/docs/redoc.standalone.js") => None,
        ("POST", _) => Some("plan"),
        ("GET", "/metrics") => Some("read"),
        ("GET", p) if p.starts_with("/v1/") => Some("read"),
        other => panic!("no expectation for {other:?}"),
    }
}

fn assert_secret_free(r: &Resp) {
    for t in [PLAN_TOKEN, READ_TOKEN, ADMIN_TOKEN, BOTH_TOKEN] {
        assert!(!r.text.contains(t), "a token is echoed: {}", r.text);
        for v in r.headers.values() {
            assert!(!v.to_str().unwrap_or("").contains(t), "a token in a header");
        }
    }
}

#[tokio::test]
async fn every_route_answers_401_without_a_token_403_without_its_scope_and_serves_with_it() {
    let app = app(state_with_tokens(ServerConfig::default(), &tokens_text()));
    for (method, path) in ROUTES {
        let uri = path
            .replace("{name}", "paper-n20")
            .replace("{id}", "nobody");
        let body = (*method == "POST").then(|| {
            if *path == "/v1/plan" {
                hover_body()
            } else {
                json!({})
            }
        });
        let body = body.as_ref();
        let what = format!("{method} {path}");
        let none = call(&app, method, &uri, None, body).await;
        assert_secret_free(&none);
        let Some(scope) = expected_scope(method, path) else {
            assert!(
                none.status.is_success(),
                "{what} must stay open: {}",
                none.status
            );
            continue;
        };
        assert_eq!(none.status, StatusCode::UNAUTHORIZED, "{what}");
        assert_eq!(none.json()["error"]["code"], "unauthorized", "{what}");
        assert_eq!(
            none.headers[header::WWW_AUTHENTICATE],
            "Bearer realm=\"skycover\"",
            "{what}"
        );

        let unknown = call(
            &app,
            method,
            &uri,
            Some("Bearer not-a-token-of-this-service"),
            body,
        )
        .await;
        assert_eq!(unknown.status, StatusCode::UNAUTHORIZED, "{what}");
        assert!(unknown.headers[header::WWW_AUTHENTICATE]
            .to_str()
            .unwrap()
            .contains("error=\"invalid_token\""));
        assert!(!unknown.text.contains("not-a-token"), "{}", unknown.text);

        let basic = call(&app, method, &uri, Some("Basic b3BzOnB3"), body).await;
        assert_eq!(basic.status, StatusCode::UNAUTHORIZED, "{what}");

        let (right, wrong) = if scope == "plan" {
            (PLAN_TOKEN, READ_TOKEN)
        } else {
            (READ_TOKEN, PLAN_TOKEN)
        };
        let denied = call(&app, method, &uri, Some(&bearer(wrong)), body).await;
        assert_secret_free(&denied);
        assert_eq!(denied.status, StatusCode::FORBIDDEN, "{what}");
        let err = denied.json();
        assert_eq!(err["error"]["code"], "forbidden");
        let msg = err["error"]["message"].as_str().unwrap();
        assert!(msg.contains(&format!("`{scope}`")), "{msg}");
        assert!(
            denied.headers[header::WWW_AUTHENTICATE]
                .to_str()
                .unwrap()
                .contains(&format!("scope=\"{scope}\"")),
            "{what}"
        );

        for token in [right, ADMIN_TOKEN, BOTH_TOKEN] {
            let ok = call(&app, method, &uri, Some(&bearer(token)), body).await;
            assert_secret_free(&ok);
            assert!(
                !matches!(ok.status, StatusCode::UNAUTHORIZED | StatusCode::FORBIDDEN),
                "{what} with a {scope} token: {} {}",
                ok.status,
                ok.text
            );
            // The request reached its handler: a served answer or the handler's own error.
            if *path == "/v1/plan" || (*method == "GET" && !path.contains("{id}")) {
                assert_eq!(ok.status, StatusCode::OK, "{what}: {}", ok.text);
            } else {
                assert!(
                    matches!(
                        ok.status,
                        StatusCode::UNPROCESSABLE_ENTITY | StatusCode::NOT_FOUND
                    ),
                    "{what}: {} {}",
                    ok.status,
                    ok.text
                );
                assert_ne!(ok.json()["error"]["code"], "not_found", "{what}");
            }
        }
        // The scheme name is case-insensitive (RFC 7235).
        let lower = call(&app, method, &uri, Some(&format!("bearer {right}")), body).await;
        assert!(!matches!(
            lower.status,
            StatusCode::UNAUTHORIZED | StatusCode::FORBIDDEN
        ));
    }
    // An unknown path is 404 whoever asks: the route list is public anyway.
    let r = call(&app, "GET", "/v1/nothing", None, None).await;
    assert_eq!(r.status, StatusCode::NOT_FOUND);
}

#[tokio::test]
async fn without_tokens_the_routes_are_open() {
    let app = app(AppState::with_catalog(
        ServerConfig::default(),
        load_catalog(None, None).unwrap(),
    ));
    let r = call(&app, "GET", "/v1/planners", None, None).await;
    assert_eq!(r.status, StatusCode::OK);
    let r = call(&app, "POST", "/v1/plan", None, Some(&hover_body())).await;
    assert_eq!(r.status, StatusCode::OK);
}

#[tokio::test]
async fn request_metrics_carry_the_token_name_never_the_token() {
    let app = app(state_with_tokens(ServerConfig::default(), &tokens_text()));
    let r = call(
        &app,
        "POST",
        "/v1/plan",
        Some(&bearer(BOTH_TOKEN)),
        Some(&hover_body()),
    )
    .await;
    assert_eq!(r.status, StatusCode::OK);
    let m = call(&app, "GET", "/metrics", Some(&bearer(READ_TOKEN)), None).await;
    assert_eq!(m.status, StatusCode::OK);
    let line = m
        .text
        .lines()
        .find(|l| {
            l.starts_with("skycover_http_requests_total{")
                && l.contains("path=\"/v1/plan\"")
                && l.contains("token=\"both\"")
        })
        .unwrap_or_else(|| panic!("no plan series labelled token=\"both\":\n{}", m.text));
    assert!(line.contains("status=\"200\""), "{line}");
    assert_secret_free(&m);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_token_cannot_take_more_than_its_in_flight_share() {
    let text = format!("greedy {PLAN_TOKEN} plan in_flight=1\nother {BOTH_TOKEN} plan\n");
    let app = app(state_with_tokens(ServerConfig::default(), &text));
    let slow = json!({"scenario": "paper-n20", "planner": "slow", "uavs": start_uavs("paper-n20")});
    let first = {
        let (app, slow) = (app.clone(), slow.clone());
        tokio::spawn(async move {
            call(
                &app,
                "POST",
                "/v1/plan",
                Some(&bearer(PLAN_TOKEN)),
                Some(&slow),
            )
            .await
        })
    };
    // Let the first request take its slot (it sleeps 800 ms inside the planner).
    tokio::time::sleep(Duration::from_millis(250)).await;
    let second = call(
        &app,
        "POST",
        "/v1/plan",
        Some(&bearer(PLAN_TOKEN)),
        Some(&hover_body()),
    )
    .await;
    assert_eq!(
        second.status,
        StatusCode::TOO_MANY_REQUESTS,
        "{}",
        second.text
    );
    assert_eq!(second.json()["error"]["code"], "token_in_flight");
    assert!(second.headers.contains_key(header::RETRY_AFTER));
    // Another client is not held back by it.
    let other = call(
        &app,
        "POST",
        "/v1/plan",
        Some(&bearer(BOTH_TOKEN)),
        Some(&hover_body()),
    )
    .await;
    assert_eq!(other.status, StatusCode::OK, "{}", other.text);
    assert_eq!(first.await.unwrap().status, StatusCode::OK);
    // The slot is back.
    let again = call(
        &app,
        "POST",
        "/v1/plan",
        Some(&bearer(PLAN_TOKEN)),
        Some(&hover_body()),
    )
    .await;
    assert_eq!(again.status, StatusCode::OK, "{}", again.text);
}

#[tokio::test]
async fn a_token_over_its_rate_gets_429_with_retry_after() {
    // 0.5 requests a second: a bucket of one request, refilled in 2 s.
    let text = format!("slowpoke {READ_TOKEN} read rate=0.5\nother {BOTH_TOKEN} read\n");
    let app = app(state_with_tokens(ServerConfig::default(), &text));
    let r = call(&app, "GET", "/v1/planners", Some(&bearer(READ_TOKEN)), None).await;
    assert_eq!(r.status, StatusCode::OK);
    let r = call(&app, "GET", "/v1/planners", Some(&bearer(READ_TOKEN)), None).await;
    assert_eq!(r.status, StatusCode::TOO_MANY_REQUESTS, "{}", r.text);
    assert_eq!(r.json()["error"]["code"], "rate_limited");
    let retry: u64 = r.headers[header::RETRY_AFTER]
        .to_str()
        .unwrap()
        .parse()
        .unwrap();
    assert!((1..=2).contains(&retry), "Retry-After {retry}");
    let r = call(&app, "GET", "/v1/planners", Some(&bearer(BOTH_TOKEN)), None).await;
    assert_eq!(r.status, StatusCode::OK);
}

#[tokio::test]
async fn cors_is_off_by_default_and_answers_preflights_for_listed_origins() {
    let origin = "https://ops.example.org";
    let preflight = |app: Router, from: &'static str| async move {
        let req = Request::builder()
            .method("OPTIONS")
            .uri("/v1/plan")
            .header(header::ORIGIN, from)
            .header(header::ACCESS_CONTROL_REQUEST_METHOD, "POST")
            .header(
                header::ACCESS_CONTROL_REQUEST_HEADERS,
                "authorization,content-type",
            )
            .body(Body::empty())
            .unwrap();
        app.oneshot(req).await.unwrap()
    };
    let off = app(state_with_tokens(ServerConfig::default(), &tokens_text()));
    let r = preflight(off.clone(), origin).await;
    assert!(!r
        .headers()
        .contains_key(header::ACCESS_CONTROL_ALLOW_ORIGIN));

    let on = app(state_with_tokens(
        ServerConfig {
            cors_origins: vec![origin.to_string()],
            ..Default::default()
        },
        &tokens_text(),
    ));
    // The preflight carries no token and is answered anyway.
    let r = preflight(on.clone(), origin).await;
    assert!(r.status().is_success(), "{}", r.status());
    assert_eq!(r.headers()[header::ACCESS_CONTROL_ALLOW_ORIGIN], origin);
    let allowed = r.headers()[header::ACCESS_CONTROL_ALLOW_HEADERS]
        .to_str()
        .unwrap()
        .to_ascii_lowercase();
    assert!(allowed.contains("authorization"), "{allowed}");
    let r = preflight(on.clone(), "https://elsewhere.example.org").await;
    assert!(!r
        .headers()
        .contains_key(header::ACCESS_CONTROL_ALLOW_ORIGIN));
    // The real request still needs its token.
    let req = Request::builder()
        .method("GET")
        .uri("/v1/planners")
        .header(header::ORIGIN, origin)
        .body(Body::empty())
        .unwrap();
    let r = on.clone().oneshot(req).await.unwrap();
    assert_eq!(r.status(), StatusCode::UNAUTHORIZED);
    assert_eq!(r.headers()[header::ACCESS_CONTROL_ALLOW_ORIGIN], origin);

    assert!(check_cors_origins(&[origin.into(), "http://127.0.0.1:3000".into()]).is_ok());
    for bad in [
        "*",
        "https://ops.example.org/",
        "ops.example.org",
        "https://",
    ] {
        let e = check_cors_origins(&[bad.to_string()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("scheme://host[:port]"), "{bad}: {e}");
    }
}

#[test]
fn loopback_is_the_only_address_served_without_tokens_unless_insecure_is_asked() {
    let a = |s: &str| s.parse::<SocketAddr>().unwrap();
    assert!(check_exposure(a("127.0.0.1:8080"), false, false)
        .unwrap()
        .is_none());
    assert!(check_exposure(a("127.0.0.2:8080"), false, false)
        .unwrap()
        .is_none());
    assert!(check_exposure(a("[::1]:8080"), false, false)
        .unwrap()
        .is_none());
    assert!(check_exposure(a("0.0.0.0:8080"), true, false)
        .unwrap()
        .is_none());
    let e = check_exposure(a("0.0.0.0:8080"), false, false)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("--tokens") && e.contains("--insecure-no-auth"),
        "{e}"
    );
    let e = check_exposure(a("[::]:8080"), false, false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("refusing"), "{e}");
    let w = check_exposure(a("0.0.0.0:8080"), false, true)
        .unwrap()
        .unwrap();
    assert!(w.contains("WITHOUT access control"), "{w}");
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("skycover-security-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write_mode(p: &Path, text: &str, mode: u32) {
    use std::os::unix::fs::PermissionsExt;
    std::fs::write(p, text).unwrap();
    std::fs::set_permissions(p, std::fs::Permissions::from_mode(mode)).unwrap();
}

/// Run `skycover serve ARGS` expecting it to refuse at start: (exit code, stderr).
fn refused(args: &[&str], env: &[(&str, &Path)]) -> (i32, String) {
    let mut cmd = Proc::new(BIN);
    cmd.arg("serve")
        .args(args)
        .env_remove("SKYCOVER_TOKENS_FILE");
    for (k, v) in env {
        cmd.env(k, v);
    }
    let mut child = cmd
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut err = String::new();
            child
                .stderr
                .take()
                .unwrap()
                .read_to_string(&mut err)
                .unwrap();
            return (status.code().unwrap_or(-1), err);
        }
        if start.elapsed() > Duration::from_secs(20) {
            let _ = child.kill();
            panic!("serve {args:?} did not refuse to start");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn the_binary_refuses_an_exposed_or_malformed_tokens_file_and_a_public_address_without_one() {
    let d = tmp("refusals");
    let exposed = d.join("exposed");
    write_mode(&exposed, &tokens_text(), 0o644);
    let (code, err) = refused(
        &[
            "--addr",
            "127.0.0.1:0",
            "--tokens",
            exposed.to_str().unwrap(),
        ],
        &[],
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("mode 644") && err.contains("chmod 600"),
        "{err}"
    );

    let group_writable = d.join("group-writable");
    write_mode(&group_writable, &tokens_text(), 0o620);
    let (code, err) = refused(
        &["--addr", "127.0.0.1:0"],
        &[("SKYCOVER_TOKENS_FILE", &group_writable)],
    );
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("mode 620"), "{err}");

    let bad = d.join("bad-line");
    write_mode(
        &bad,
        &format!("# ok\nops {ADMIN_TOKEN} admin\nviewer {READ_TOKEN} raed\n"),
        0o600,
    );
    let (code, err) = refused(
        &["--addr", "127.0.0.1:0", "--tokens", bad.to_str().unwrap()],
        &[],
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("line 3") && err.contains("unknown scope \"raed\""),
        "{err}"
    );
    assert!(
        !err.contains(READ_TOKEN) && !err.contains(ADMIN_TOKEN),
        "{err}"
    );

    let (code, err) = refused(&["--addr", "0.0.0.0:0"], &[]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("refusing to listen on 0.0.0.0:0 without access control"),
        "{err}"
    );

    let good = d.join("good");
    write_mode(&good, &tokens_text(), 0o600);
    let (code, err) = refused(
        &[
            "--addr",
            "127.0.0.1:0",
            "--tokens",
            good.to_str().unwrap(),
            "--insecure-no-auth",
        ],
        &[],
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--insecure-no-auth") && err.contains("--tokens"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

// ---------------------------------------------------------------------------------------------
// TLS.

struct TestCert {
    pem: String,
    key_pem: String,
    der: rustls::pki_types::CertificateDer<'static>,
}

fn make_cert() -> TestCert {
    let ck = rcgen::generate_simple_self_signed(vec!["localhost".to_string()]).unwrap();
    TestCert {
        pem: ck.cert.pem(),
        key_pem: ck.signing_key.serialize_pem(),
        der: ck.cert.der().clone(),
    }
}

#[allow(deprecated)] // ring's provider, as the service uses
fn connector(trust: &TestCert) -> tokio_rustls::TlsConnector {
    let mut roots = rustls::RootCertStore::empty();
    roots.add(trust.der.clone()).unwrap();
    let cfg = rustls::ClientConfig::builder_with_provider(Arc::new(
        rustls::crypto::ring::default_provider(),
    ))
    .with_safe_default_protocol_versions()
    .unwrap()
    .with_root_certificates(roots)
    .with_no_client_auth();
    tokio_rustls::TlsConnector::from(Arc::new(cfg))
}

/// One HTTPS exchange: `request` written whole, the response read until the server closes.
async fn https(addr: SocketAddr, trust: &TestCert, request: &str) -> std::io::Result<String> {
    let tcp = tokio::net::TcpStream::connect(addr).await?;
    let name = rustls::pki_types::ServerName::try_from("localhost").unwrap();
    let mut s = connector(trust).connect(name, tcp).await?;
    s.write_all(request.as_bytes()).await?;
    let mut buf = Vec::new();
    tokio::time::timeout(Duration::from_secs(10), s.read_to_end(&mut buf))
        .await
        .map_err(|_| std::io::Error::other("no answer within 10 s"))??;
    Ok(String::from_utf8_lossy(&buf).into_owned())
}

fn get_request(path: &str, token: Option<&str>) -> String {
    let auth = token.map_or(String::new(), |t| format!("Authorization: Bearer {t}\r\n"));
    format!("GET {path} HTTP/1.1\r\nHost: localhost\r\n{auth}Connection: close\r\n\r\n")
}

fn post_request(path: &str, token: &str, body: &str) -> String {
    format!(
        "POST {path} HTTP/1.1\r\nHost: localhost\r\nAuthorization: Bearer {token}\r\n\
         Content-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    )
}

fn status_of(resp: &str) -> u16 {
    resp.split(' ')
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0)
}

fn body_of(resp: &str) -> Value {
    let body = resp.split_once("\r\n\r\n").map(|x| x.1).unwrap_or("");
    serde_json::from_str(body).unwrap_or_else(|e| panic!("not JSON ({e}): {resp}"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn https_round_trip_reloads_a_renewed_certificate_and_bounds_a_stalled_handshake() {
    let d = tmp("tls");
    let (cert_path, key_path) = (d.join("cert.pem"), d.join("key.pem"));
    let first = make_cert();
    std::fs::write(&cert_path, &first.pem).unwrap();
    std::fs::write(&key_path, &first.key_pem).unwrap();
    let cert = tls::ReloadingCert::load(&cert_path, &key_path).unwrap();
    let acceptor = tls::acceptor(cert.clone()).unwrap();
    let cfg = ServerConfig {
        header_read_timeout: Duration::from_millis(600),
        ..Default::default()
    };
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let server = tokio::spawn(run_tls(
        listener,
        state_with_tokens(cfg, &tokens_text()),
        acceptor,
        async {
            let _ = stopped.await;
        },
    ));

    let r = https(addr, &first, &get_request("/healthz", None))
        .await
        .unwrap();
    assert_eq!(status_of(&r), 200, "{r}");
    assert_eq!(body_of(&r)["status"], "ok");
    let r = https(addr, &first, &get_request("/v1/planners", None))
        .await
        .unwrap();
    assert_eq!(status_of(&r), 401, "{r}");
    let body = hover_body().to_string();
    let r = https(addr, &first, &post_request("/v1/plan", PLAN_TOKEN, &body))
        .await
        .unwrap();
    assert_eq!(status_of(&r), 200, "{r}");
    assert_eq!(body_of(&r)["commands"].as_array().unwrap().len(), 20);

    // Plain HTTP on the TLS port gets no HTTP answer.
    let plain = {
        let mut s = std::net::TcpStream::connect(addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        s.write_all(get_request("/healthz", None).as_bytes())
            .unwrap();
        let mut buf = Vec::new();
        let _ = s.read_to_end(&mut buf);
        String::from_utf8_lossy(&buf).into_owned()
    };
    assert!(!plain.starts_with("HTTP/1.1 200"), "{plain}");

    // A client that connects and never starts its handshake is dropped after the header-read
    // timeout (600 ms here), not held.
    let t0 = Instant::now();
    let mut idle = tokio::net::TcpStream::connect(addr).await.unwrap();
    let mut buf = [0u8; 16];
    let n = tokio::time::timeout(Duration::from_secs(5), idle.read(&mut buf))
        .await
        .expect("the stalled handshake was not cut off within 5 s")
        .unwrap_or(0);
    assert_eq!(n, 0);
    assert!(
        t0.elapsed() >= Duration::from_millis(500),
        "{:?}",
        t0.elapsed()
    );

    // A renewed certificate is served after a reload; a client trusting only the old one fails.
    let second = make_cert();
    std::fs::write(&cert_path, &second.pem).unwrap();
    std::fs::write(&key_path, &second.key_pem).unwrap();
    cert.reload().unwrap();
    let r = https(addr, &second, &get_request("/healthz", None))
        .await
        .unwrap();
    assert_eq!(status_of(&r), 200, "{r}");
    assert!(https(addr, &first, &get_request("/healthz", None))
        .await
        .is_err());
    // A broken renewal keeps the certificate in use.
    std::fs::write(&key_path, "not a key").unwrap();
    let e = cert.reload().unwrap_err().to_string();
    assert!(e.contains("key.pem") && e.contains("private key"), "{e}");
    let r = https(addr, &second, &get_request("/healthz", None))
        .await
        .unwrap();
    assert_eq!(status_of(&r), 200, "{r}");

    let _ = stop.send(());
    tokio::time::timeout(Duration::from_secs(10), server)
        .await
        .expect("the TLS server did not shut down")
        .unwrap()
        .unwrap();
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn mismatched_or_missing_tls_files_are_refused_naming_the_file() {
    let d = tmp("tls-bad");
    let (a, b) = (make_cert(), make_cert());
    let (cert, key) = (d.join("cert.pem"), d.join("other-key.pem"));
    std::fs::write(&cert, &a.pem).unwrap();
    std::fs::write(&key, &b.key_pem).unwrap();
    let e = tls::load_certified_key(&cert, &key)
        .unwrap_err()
        .to_string();
    assert!(e.contains("does not match"), "{e}");
    let e = tls::load_certified_key(&d.join("nope.pem"), &key)
        .unwrap_err()
        .to_string();
    assert!(e.contains("nope.pem"), "{e}");
    std::fs::write(&cert, "hello").unwrap();
    let e = tls::load_certified_key(&cert, &key)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no CERTIFICATE"), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn the_binary_serves_https_with_tokens_and_reloads_the_tokens_file_on_sighup() {
    let d = tmp("binary-tls");
    let c = make_cert();
    let (cert, key, tokens) = (d.join("cert.pem"), d.join("key.pem"), d.join("tokens"));
    std::fs::write(&cert, &c.pem).unwrap();
    std::fs::write(&key, &c.key_pem).unwrap();
    write_mode(&tokens, &tokens_text(), 0o600);
    let mut child = Proc::new(BIN)
        .args(["serve", "--addr", "127.0.0.1:0", "--tls-cert"])
        .arg(&cert)
        .arg("--tls-key")
        .arg(&key)
        .arg("--tokens")
        .arg(&tokens)
        .env_remove("SKYCOVER_TOKENS_FILE")
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let pid = child.id();
    struct Kill(std::process::Child);
    impl Drop for Kill {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut guard = Kill(child);
    let mut addr = None;
    let mut printed = String::new();
    while addr.is_none() {
        let mut line = String::new();
        if out.read_line(&mut line).unwrap() == 0 {
            panic!("serve exited: {printed}");
        }
        printed.push_str(&line);
        assert!(
            !line.contains(PLAN_TOKEN) && !line.contains(ADMIN_TOKEN),
            "{line}"
        );
        if let Some(rest) = line.strip_prefix("skycover listening on https://") {
            addr = rest
                .split_whitespace()
                .next()
                .map(|a| a.parse::<SocketAddr>().unwrap());
        }
    }
    let addr = addr.unwrap();
    // Keep reading stdout so the server never blocks on a full pipe.
    std::thread::spawn(move || for _ in out.lines() {});
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        for _ in 0..200 {
            if let Ok(r) = https(addr, &c, &get_request("/readyz", None)).await {
                if status_of(&r) == 200 {
                    break;
                }
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        let r = https(addr, &c, &get_request("/v1/swarms", Some(READ_TOKEN)))
            .await
            .unwrap();
        assert_eq!(status_of(&r), 200, "{r}");
        assert!(body_of(&r)["swarms"].is_array());
        let r = https(addr, &c, &get_request("/v1/swarms", Some(PLAN_TOKEN)))
            .await
            .unwrap();
        assert_eq!(status_of(&r), 403, "{r}");

        // Rotate: a new read token replaces the old one, and SIGHUP takes it up.
        let rotated = "dash read-rotated-0123456789abcdef read\n";
        write_mode(&tokens, rotated, 0o600);
        let st = Proc::new("kill")
            .args(["-HUP", &pid.to_string()])
            .status()
            .unwrap();
        assert!(st.success());
        let mut took = false;
        for _ in 0..100 {
            let r = https(addr, &c, &get_request("/v1/swarms", Some(READ_TOKEN)))
                .await
                .unwrap();
            if status_of(&r) == 401 {
                took = true;
                break;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        assert!(took, "the old token still works after SIGHUP");
        let r = https(
            addr,
            &c,
            &get_request("/v1/swarms", Some("read-rotated-0123456789abcdef")),
        )
        .await
        .unwrap();
        assert_eq!(status_of(&r), 200, "{r}");
    });
    let _ = guard.0.kill();
    let _ = std::fs::remove_dir_all(&d);
    let _ = &mut guard;
}

#[test]
fn openapi_declares_the_bearer_scheme_and_each_operations_scope() {
    use skycover::server::auth::{Access, ROUTE_ACCESS};
    let doc = common::openapi();
    let scheme = &doc["components"]["securitySchemes"]["bearer"];
    assert_eq!(scheme["type"], "http");
    assert_eq!(scheme["scheme"], "bearer");
    for (method, path, access) in ROUTE_ACCESS {
        let op = &doc["paths"][*path][method.to_ascii_lowercase()];
        let what = format!("{method} {path}");
        match access {
            Access::Open => assert_eq!(op["security"], json!([]), "{what}"),
            Access::Needs(scope) => {
                assert_eq!(
                    op["security"],
                    json!([{"bearer": [scope.name()]}]),
                    "{what}"
                );
                for status in ["401", "403", "429"] {
                    assert!(
                        op["responses"][status].is_object(),
                        "{what} documents no {status}"
                    );
                }
            }
        }
    }
}
