//! The HTTP service (`skycover serve`): a thin shell over the library. It does I/O (sockets,
//! files, signals); the core modules do not.
//!
//! - [`app`] builds the axum [`Router`] with every route and layer, so tests drive it with
//!   `tower::ServiceExt::oneshot` without a socket.
//! - [`run`] serves a router on a listener until a shutdown future resolves, then finishes the
//!   requests in flight (bounded by [`ServerConfig::shutdown_grace`]).
//! - [`serve`] is the CLI's entry: bind, print the address, load, run until SIGTERM or Ctrl-C.
//!
//! Layers, outermost first: request metrics; JSON error rewriting; body limit; request timeout
//! (503 `timeout`); panic catching (JSON 500); and on the `/v1` routes only, load shedding (503
//! `overloaded` with `Retry-After` once [`ServerConfig::max_in_flight`] API requests are in
//! flight, instead of queueing), so health probes and metric scrapes still answer under load. Connections get a header-read timeout for slow clients. Planners run on blocking
//! threads, at most [`ServerConfig::planning_threads`] at once.

#![warn(missing_docs)]
pub mod admission;
pub mod demo;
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
    ("POST", "/v1/evaluate"),
    ("GET", "/v1/scenarios"),
    ("GET", "/v1/scenarios/{name}"),
    ("GET", "/v1/planners"),
    ("GET", "/v1/swarms"),
    ("GET", "/v1/swarms/{id}/metrics"),
    ("GET", "/v1/swarms/{id}/state"),
    ("GET", "/v1/scenarios/{name}/field"),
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
        .route("/v1/evaluate", post(handlers::evaluate_route))
        .route("/v1/scenarios", get(handlers::scenarios))
        .route("/v1/scenarios/{name}", get(handlers::scenario))
        .route("/v1/planners", get(handlers::planners))
        .route("/v1/swarms", get(handlers::swarms))
        .route("/v1/swarms/{id}/metrics", get(handlers::swarm_metrics))
        .route("/v1/swarms/{id}/state", get(handlers::swarm_state))
        .route("/v1/scenarios/{name}/field", get(handlers::scenario_field))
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
    Router::new()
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
        .with_state(state)
        .layer(CatchPanicLayer::custom(error::panic_response))
        .layer(TimeoutLayer::with_status_code(
            StatusCode::SERVICE_UNAVAILABLE,
            cfg.request_timeout,
        ))
        .layer(DefaultBodyLimit::max(cfg.body_limit))
        .layer(middleware::from_fn(error::json_errors))
        .layer(middleware::from_fn(telemetry::track))
}

/// Serve `state` on `listener` until `shutdown` resolves; then stop accepting, let requests in
/// flight finish (at most `shutdown_grace`), and return.
pub async fn run(
    listener: TcpListener,
    state: Arc<AppState>,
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
                let svc = TowerToHyperService::new(router.clone());
                let io = TokioIo::new(protocol::JsonProtocolErrors::new(stream));
                let conn = http.serve_connection(io, svc);
                let conn = graceful.watch(conn);
                tokio::spawn(async move {
                    let _ = conn.await;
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
    let served = rt.block_on(async move {
        let listener = TcpListener::bind(opts.addr)
            .await
            .with_context(|| format!("cannot listen on {}", opts.addr))?;
        let local = listener.local_addr()?;
        println!("skycover listening on http://{local} (loading scenarios and policies)");
        let state = AppState::new(opts.config.clone());
        let server = tokio::spawn(run(listener, state.clone(), shutdown_signal()));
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
            "skycover ready on http://{local}: {} scenarios ({}), planners ({})",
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
        println!("dashboard: http://{local}/");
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
                    "demo: swarm_id {:?} flies {} with planner {} every {} ms (dashboard: http://{local}/#swarm={})",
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
