//! The HTTP service (`skycover serve`): a thin shell over the library. It does I/O (sockets,
//! files, signals); the core modules do not.
//!
//! - [`app`] builds the axum [`Router`] with every route and layer, so tests drive it with
//!   `tower::ServiceExt::oneshot` without a socket.
//! - [`run`] serves a router on a listener until a shutdown future resolves, then finishes the
//!   requests in flight (bounded by [`ServerConfig::shutdown_grace`]).
//! - [`serve`] is the CLI's entry: bind, print the address, load, run until SIGTERM or Ctrl-C.
//!
//! Layers, outermost first: request metrics; the deprecation headers of deprecated routes
//! ([`deprecation`]); CORS (only with [`ServerConfig::cors_origins`]); JSON error rewriting;
//! body limit; request timeout (503 `timeout`); panic catching (JSON 500); access control
//! ([`auth::authorize`]: bearer tokens, scopes, per-token limits, when the service has tokens);
//! body reading ([`admission::read_body`]); and on the API routes (`/v1`, `/v2`) only, load
//! shedding (503 `overloaded` with `Retry-After` once [`ServerConfig::max_in_flight`] API
//! requests are in flight, instead of queueing), so health probes and metric scrapes still
//! answer under load. Connections get a header-read timeout for slow clients. Planners run on
//! blocking threads, at most [`ServerConfig::planning_threads`] at once.

#![warn(missing_docs)]
pub mod admission;
pub mod auth;
pub mod belief;
pub mod demo;
pub mod deprecation;
pub mod error;
pub mod handlers;
pub mod land;
pub mod logging;
pub mod navigate;
pub mod protocol;
pub mod registry;
pub mod state;
pub mod store;
pub mod swarms;
pub mod telemetry;
pub mod tls;

pub use registry::{PlannerEntry, PlannerRegistry};
pub use state::{load_catalog, load_policies, AppState, Catalog, ServerConfig};

use axum::error_handling::HandleErrorLayer;
use axum::extract::DefaultBodyLimit;
use axum::http::StatusCode;
use axum::response::IntoResponse;
use axum::routing::{get, post};
use axum::{middleware, BoxError, Router};
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use std::future::Future;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use tokio::net::TcpListener;
use tower::ServiceBuilder;
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::timeout::TimeoutLayer;

/// Every route: (method, path template). The router serves exactly these, and
/// `api/openapi.yaml` documents exactly these (a test checks both).
pub const ROUTES: &[(&str, &str)] = &[
    ("POST", "/v1/plan"),
    ("POST", "/v2/evaluate"),
    ("POST", "/v1/evaluate"),
    ("GET", "/v1/scenarios"),
    ("GET", "/v1/scenarios/{name}"),
    ("GET", "/v1/planners"),
    ("GET", "/v1/swarms"),
    ("GET", "/v1/swarms/{id}/metrics"),
    ("GET", "/v1/swarms/{id}/state"),
    ("GET", "/v1/swarms/{id}/field"),
    ("GET", "/v1/scenarios/{name}/field"),
    ("GET", "/v1/scenarios/{name}/start"),
    ("POST", "/v1/land"),
    ("POST", "/v1/navigate"),
    ("GET", "/"),
    ("GET", "/metrics"),
    ("GET", "/healthz"),
    ("GET", "/readyz"),
    ("GET", "/openapi.yaml"),
    ("GET", "/openapi.json"),
    ("GET", "/docs"),
    ("GET", "/docs/redoc.standalone.js"),
];

async fn overloaded(_e: BoxError) -> axum::response::Response {
    error::ApiError::overloaded().into_response()
}

/// The service's router over `state`.
pub fn app(state: Arc<AppState>) -> Router {
    telemetry::prometheus();
    let cfg = state.config.clone();
    // The API routes shed load; the operational ones (health, readiness, metrics, the
    // document) stay answerable under overload so probes and scrapes still work.
    let api = Router::new()
        .route("/v1/plan", post(handlers::plan))
        .route("/v2/evaluate", post(handlers::evaluate_v2))
        .route("/v1/evaluate", post(handlers::evaluate_v1))
        .route("/v1/scenarios", get(handlers::scenarios))
        .route("/v1/scenarios/{name}", get(handlers::scenario))
        .route("/v1/planners", get(handlers::planners))
        .route("/v1/swarms", get(handlers::swarms))
        .route("/v1/swarms/{id}/metrics", get(handlers::swarm_metrics))
        .route("/v1/swarms/{id}/state", get(handlers::swarm_state))
        .route("/v1/swarms/{id}/field", get(belief::swarm_field))
        .route("/v1/scenarios/{name}/field", get(handlers::scenario_field))
        .route("/v1/scenarios/{name}/start", get(handlers::scenario_start))
        .route("/v1/land", post(land::land_route))
        .route("/v1/navigate", post(navigate::navigate_route))
        .layer(
            ServiceBuilder::new()
                .layer(HandleErrorLayer::new(overloaded))
                .load_shed()
                .layer(tower::limit::GlobalConcurrencyLimitLayer::new(
                    cfg.max_in_flight.max(1),
                )),
        );
    let router = Router::new()
        .route("/", get(handlers::dashboard))
        .route("/metrics", get(handlers::metrics))
        .route("/healthz", get(handlers::healthz))
        .route("/readyz", get(handlers::readyz))
        .route("/openapi.yaml", get(handlers::openapi))
        .route("/openapi.json", get(handlers::openapi_json))
        .route("/docs", get(handlers::docs))
        .route("/docs/redoc.standalone.js", get(handlers::redoc_js))
        .merge(api)
        .fallback(handlers::not_found)
        .layer(middleware::from_fn_with_state(
            state.clone(),
            admission::read_body,
        ))
        // Outside the body reading: a client without a token never gets its body read.
        .layer(middleware::from_fn_with_state(
            state.clone(),
            auth::authorize,
        ))
        .with_state(state)
        .layer(CatchPanicLayer::custom(error::panic_response))
        .layer(TimeoutLayer::with_status_code(
            StatusCode::SERVICE_UNAVAILABLE,
            cfg.request_timeout,
        ))
        .layer(DefaultBodyLimit::max(cfg.body_limit))
        .layer(middleware::from_fn(error::json_errors));
    match cors(&cfg.cors_origins) {
        Some(c) => router.layer(c),
        None => router,
    }
    // Outside everything that answers, so a deprecated route's 401, 429 or 503 is marked too.
    .layer(middleware::from_fn(deprecation::mark))
    .layer(middleware::from_fn(telemetry::track))
}

/// The CORS layer for these origins (checked at start: [`check_cors_origins`]); none: off.
fn cors(origins: &[String]) -> Option<tower_http::cors::CorsLayer> {
    use axum::http::{header, HeaderValue, Method};
    if origins.is_empty() {
        return None;
    }
    let allowed: Vec<HeaderValue> = origins
        .iter()
        .filter_map(|o| HeaderValue::from_str(o).ok())
        .collect();
    Some(
        tower_http::cors::CorsLayer::new()
            .allow_origin(allowed)
            .allow_methods([Method::GET, Method::POST])
            .allow_headers([header::AUTHORIZATION, header::CONTENT_TYPE])
            .expose_headers([
                header::RETRY_AFTER,
                header::WWW_AUTHENTICATE,
                header::LINK,
                header::HeaderName::from_static("deprecation"),
            ])
            .max_age(std::time::Duration::from_secs(600)),
    )
}

/// Refuse a `--cors-origin` that is not `scheme://host[:port]`: a browser sends exactly that
/// in `Origin`, so anything else (a path, a trailing slash, `*`) would never match.
pub fn check_cors_origins(origins: &[String]) -> anyhow::Result<()> {
    for o in origins {
        let rest = o
            .strip_prefix("https://")
            .or_else(|| o.strip_prefix("http://"));
        let ok = rest.is_some_and(|h| {
            !h.is_empty()
                && !h.contains('/')
                && h.bytes().all(|b| b.is_ascii_graphic())
                && axum::http::HeaderValue::from_str(o).is_ok()
        });
        if !ok {
            anyhow::bail!(
                "--cors-origin {o:?}: expected an origin as a browser sends it, scheme://host[:port] \
                 (e.g. https://ops.example.org), without a path or trailing slash"
            );
        }
    }
    Ok(())
}

/// Serve `state` on `listener` until `shutdown` resolves; then stop accepting, let requests in
/// flight finish (at most `shutdown_grace`), and return.
pub async fn run(
    listener: TcpListener,
    state: Arc<AppState>,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    serve_connections(listener, state, None, shutdown).await
}

/// [`run`] over TLS: each connection's handshake must finish within the header-read timeout
/// (a client stalling its handshake holds a socket, never more, and not for long).
pub async fn run_tls(
    listener: TcpListener,
    state: Arc<AppState>,
    tls: tokio_rustls::TlsAcceptor,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    serve_connections(listener, state, Some(tls), shutdown).await
}

async fn serve_connections(
    listener: TcpListener,
    state: Arc<AppState>,
    tls: Option<tokio_rustls::TlsAcceptor>,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    let cfg = state.config.clone();
    let shutdown_flag = state.shutdown.clone();
    let router = app(state);
    let graceful = hyper_util::server::graceful::GracefulShutdown::new();
    let mut http = hyper::server::conn::http1::Builder::new();
    http.timer(TokioTimer::new())
        .header_read_timeout(cfg.header_read_timeout)
        .keep_alive(true)
        // A client that shuts its sending side after the request still gets the response.
        .half_close(true);
    let http = Arc::new(http);
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            accepted = listener.accept() => {
                let (stream, _peer) = match accepted {
                    Ok(s) => s,
                    Err(_) => {
                        // Out of file descriptors and the like: back off rather than spin.
                        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
                        continue;
                    }
                };
                let _ = stream.set_nodelay(true);
                // Each request's future knows its socket, so a job can notice its client leave.
                let fd = std::os::fd::AsRawFd::as_raw_fd(&stream);
                let svc = TowerToHyperService::new(
                    tower::ServiceExt::<axum::http::Request<hyper::body::Incoming>>::map_future(
                        router.clone(),
                        move |f| admission::with_client_socket(fd, f),
                    ),
                );
                let watcher = graceful.watcher();
                let http = Arc::clone(&http);
                let tls = tls.clone();
                let handshake_timeout = cfg.header_read_timeout;
                tokio::spawn(async move {
                    match tls {
                        None => {
                            let io = TokioIo::new(protocol::JsonProtocolErrors::new(stream));
                            let _ = watcher.watch(http.serve_connection(io, svc)).await;
                        }
                        Some(acceptor) => {
                            let Ok(Ok(stream)) =
                                tokio::time::timeout(handshake_timeout, acceptor.accept(stream)).await
                            else {
                                return;
                            };
                            let io = TokioIo::new(protocol::JsonProtocolErrors::new(stream));
                            let _ = watcher.watch(http.serve_connection(io, svc)).await;
                        }
                    }
                });
            }
            _ = &mut shutdown => break,
        }
    }
    drop(listener);
    let _ = tokio::time::timeout(cfg.shutdown_grace, graceful.shutdown()).await;
    // The grace is over: whatever still computes stops at its next poll.
    shutdown_flag.cancel();
    Ok(())
}

/// Resolves on SIGTERM or Ctrl-C (SIGINT).
pub async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {},
        _ = term => {},
    }
}

/// The port `serve` listens on when neither `--addr` nor `--port` names one.
pub const DEFAULT_PORT: u16 = 8080;

/// Where `serve` listens: `addr` is `HOST:PORT`, `HOST`, an IP address or `[IPv6]:PORT`
/// (a host name is resolved, its first address used); `port`, when given, replaces the port.
/// Errors say what was wrong with the address.
pub fn listen_addr(addr: &str, port: Option<u16>) -> anyhow::Result<SocketAddr> {
    use std::net::{IpAddr, ToSocketAddrs};
    let addr = addr.trim();
    let with_port = |a: SocketAddr| SocketAddr::new(a.ip(), port.unwrap_or(a.port()));
    if let Ok(a) = addr.parse::<SocketAddr>() {
        return Ok(with_port(a));
    }
    let bare = addr.trim_start_matches('[').trim_end_matches(']');
    if let Ok(ip) = bare.parse::<IpAddr>() {
        return Ok(SocketAddr::new(ip, port.unwrap_or(DEFAULT_PORT)));
    }
    let (host, given) = match addr.rsplit_once(':') {
        Some((h, p)) if !h.contains(':') => {
            let p = p.parse::<u16>().map_err(|_| {
                anyhow::anyhow!("--addr {addr:?}: the port {p:?} is not a number from 0 to 65535")
            })?;
            (h, Some(p))
        }
        _ => (addr, None),
    };
    if host.is_empty() {
        anyhow::bail!("--addr {addr:?}: no host (for every interface use 0.0.0.0:PORT)");
    }
    let p = port.or(given).unwrap_or(DEFAULT_PORT);
    let found: Vec<SocketAddr> = (host, p)
        .to_socket_addrs()
        .map_err(|e| anyhow::anyhow!("--addr {addr:?}: cannot resolve host {host:?}: {e}"))?
        .collect();
    // IPv4 first: `localhost` then listens where `curl localhost:PORT` tries first everywhere.
    found
        .iter()
        .find(|a| a.is_ipv4())
        .or(found.first())
        .copied()
        .ok_or_else(|| anyhow::anyhow!("--addr {addr:?}: host {host:?} has no address"))
}

/// Options of `skycover serve`.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// Address to listen on.
    pub addr: SocketAddr,
    /// Extra scenarios: every `*.json` in this directory.
    pub scenarios: Option<PathBuf>,
    /// DDPG policies directory.
    pub policies: Option<PathBuf>,
    /// Limits.
    pub config: ServerConfig,
    /// Fly a demo swarm in the background (`--demo`).
    pub demo: Option<demo::DemoOptions>,
    /// The tokens file (`--tokens`); without it the service runs without access control.
    pub tokens: Option<PathBuf>,
    /// Listen on a non-loopback address without tokens (`--insecure-no-auth`).
    pub insecure_no_auth: bool,
    /// Certificate chain and private key files (PEM) to serve HTTPS with.
    pub tls: Option<(PathBuf, PathBuf)>,
}

/// Whether serving `addr` with these options is allowed: without tokens only a loopback
/// address, unless `insecure_no_auth`; then `Ok(Some(warning))`.
pub fn check_exposure(
    addr: SocketAddr,
    has_tokens: bool,
    insecure_no_auth: bool,
) -> anyhow::Result<Option<String>> {
    if has_tokens || addr.ip().is_loopback() {
        return Ok(None);
    }
    if !insecure_no_auth {
        anyhow::bail!(
            "refusing to listen on {addr} without access control: anyone who reaches it could \
             request flight commands and read every swarm's positions. Give --tokens FILE (or \
             SKYCOVER_TOKENS_FILE), listen on a loopback address (127.0.0.1), or pass \
             --insecure-no-auth if another layer controls access"
        );
    }
    Ok(Some(format!(
        "warning: listening on {addr} WITHOUT access control (--insecure-no-auth): anyone who \
         reaches this port can request flight commands and read every swarm's state"
    )))
}

/// Files whose change triggers a reload, and their last seen (modification time, length).
struct Watched(Vec<(PathBuf, Option<(std::time::SystemTime, u64)>)>);

impl Watched {
    fn stamp(p: &std::path::Path) -> Option<(std::time::SystemTime, u64)> {
        let m = std::fs::metadata(p).ok()?;
        Some((m.modified().ok()?, m.len()))
    }

    fn new(paths: Vec<PathBuf>) -> Self {
        Watched(
            paths
                .into_iter()
                .map(|p| {
                    let s = Self::stamp(&p);
                    (p, s)
                })
                .collect(),
        )
    }

    /// Whether any file changed since the last call.
    fn changed(&mut self) -> bool {
        let mut any = false;
        for (p, seen) in &mut self.0 {
            let now = Self::stamp(p);
            if now != *seen {
                *seen = now;
                any = true;
            }
        }
        any
    }
}

/// Reload the tokens file and the certificate on SIGHUP, and when one of their files changes
/// (checked every few seconds: a renewed Kubernetes Secret or certificate is taken up without a
/// signal). A file that fails to load is reported and the set in use stays.
async fn reload_loop(
    state: Arc<AppState>,
    tokens: Option<PathBuf>,
    cert: Option<Arc<tls::ReloadingCert>>,
    #[cfg(unix)] mut hup: Option<tokio::signal::unix::Signal>,
) {
    let mut files: Vec<PathBuf> = tokens.iter().cloned().collect();
    if let Some(c) = &cert {
        files.push(c.cert.clone());
        files.push(c.key.clone());
    }
    if files.is_empty() {
        return;
    }
    let mut watched = Watched::new(files);
    let mut tick = tokio::time::interval(std::time::Duration::from_secs(5));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        #[cfg(unix)]
        let signalled = async {
            match hup.as_mut() {
                Some(h) => {
                    h.recv().await;
                }
                None => std::future::pending::<()>().await,
            }
        };
        #[cfg(not(unix))]
        let signalled = std::future::pending::<()>();
        let by_signal = tokio::select! {
            _ = signalled => true,
            _ = tick.tick() => false,
        };
        if !(watched.changed() || by_signal) {
            continue;
        }
        if let Some(path) = &tokens {
            match auth::TokenTable::load(path, state.config.token_defaults()) {
                Ok(t) => {
                    eprintln!("skycover: tokens reloaded ({})", t.names().join(", "));
                    state.set_tokens(t);
                }
                Err(e) => eprintln!("skycover: tokens not reloaded, the previous ones stay: {e:#}"),
            }
        }
        if let Some(c) = &cert {
            match c.reload() {
                Ok(()) => eprintln!("skycover: TLS certificate reloaded"),
                Err(e) => {
                    eprintln!(
                        "skycover: TLS certificate not reloaded, the previous one stays: {e:#}"
                    )
                }
            }
        }
    }
}

/// `skycover serve`: build a runtime with a bounded blocking pool, bind, print the address,
/// load the catalog (`/readyz` is 503 until then), serve until SIGTERM or Ctrl-C.
pub fn serve(opts: ServeOptions) -> anyhow::Result<()> {
    use anyhow::Context;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .max_blocking_threads(opts.config.planning_threads.max(1) + 4)
        .build()
        .context("cannot start the async runtime")?;
    check_cors_origins(&opts.config.cors_origins)?;
    if let Some(w) = check_exposure(opts.addr, opts.tokens.is_some(), opts.insecure_no_auth)? {
        eprintln!("{w}");
    }
    let state = AppState::new(opts.config.clone());
    if let Some(path) = &opts.tokens {
        let table = auth::TokenTable::load(path, opts.config.token_defaults())?;
        state.set_tokens(table);
    }
    let cert = match &opts.tls {
        Some((cert, key)) => Some(tls::ReloadingCert::load(cert, key)?),
        None => None,
    };
    let acceptor = cert.clone().map(tls::acceptor).transpose()?;
    let scheme = if acceptor.is_some() { "https" } else { "http" };
    let served = rt.block_on(async move {
        let listener = TcpListener::bind(opts.addr)
            .await
            .with_context(|| format!("cannot listen on {}", opts.addr))?;
        let local = listener.local_addr()?;
        let server = match acceptor {
            Some(a) => tokio::spawn(run_tls(listener, state.clone(), a, shutdown_signal())),
            None => tokio::spawn(run(listener, state.clone(), shutdown_signal())),
        };
        // SIGHUP's handler is in place before the address is announced, so a reload signal
        // sent once the service answers never meets the default action (exit).
        #[cfg(unix)]
        let hup = (opts.tokens.is_some() || cert.is_some())
            .then(|| tokio::signal::unix::signal(tokio::signal::unix::SignalKind::hangup()).ok())
            .flatten();
        let reloader = tokio::spawn(reload_loop(
            state.clone(),
            opts.tokens.clone(),
            cert,
            #[cfg(unix)]
            hup,
        ));
        println!("skycover listening on {scheme}://{local} (loading scenarios and policies)");
        match state.tokens() {
            Some(t) => println!("access control: {} token(s): {}", t.names().len(), t.names().join(", ")),
            None => println!("access control: off (no --tokens)"),
        }
        let (sdir, pdir) = (opts.scenarios.clone(), opts.policies.clone());
        let catalog =
            tokio::task::spawn_blocking(move || load_catalog(sdir.as_deref(), pdir.as_deref()))
                .await
                .context("loading panicked")?;
        let catalog = match catalog {
            Ok(c) => c,
            Err(e) => {
                server.abort();
                return Err(e);
            }
        };
        println!(
            "skycover ready on {scheme}://{local}: {} scenarios ({}), planners ({})",
            catalog.scenarios.len(),
            catalog.scenario_names().join(", "),
            catalog.planners.names().join(", ")
        );
        state.set_catalog(catalog);
        let store = state.swarms.health().await;
        match &store.error {
            None => println!("swarm store: {} ({})", store.backend, store.state),
            // Planning answers without it; the store is retried on every call.
            Some(e) => println!("swarm store: {} ({}): {e}", store.backend, store.state),
        }
        println!("dashboard: {scheme}://{local}/");
        let demo_task = match opts.demo.clone() {
            Some(d) => {
                let checked = match demo::check(&state, &d) {
                    Ok(()) => demo::trial(&state, &d).await,
                    Err(e) => Err(e),
                };
                if let Err(e) = checked {
                    server.abort();
                    return Err(e);
                }
                println!(
                    "demo: swarm_id {:?} flies {} with planner {} every {} ms (dashboard: {scheme}://{local}/#swarm={})",
                    demo::DEMO_SWARM,
                    d.scenario,
                    d.planner,
                    d.period.as_millis(),
                    demo::DEMO_SWARM
                );
                Some(tokio::spawn(demo::run(state.clone(), d)))
            }
            None => None,
        };
        let served = server.await;
        reloader.abort();
        if let Some(t) = demo_task {
            t.abort();
            let _ = t.await;
        }
        served.context("the server task failed")??;
        println!("skycover: shut down");
        Ok(())
    });
    // Jobs were cancelled when the grace ended; do not wait on a blocking thread for long.
    rt.shutdown_timeout(std::time::Duration::from_secs(2));
    served
}
