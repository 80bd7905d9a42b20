//! Prometheus metrics: one process-wide recorder, a request middleware, and the per-swarm gauges
//! rendered from the swarm store at scrape time.
//!
//! Metric families (all names prefixed `skycover_`):
//! - `http_requests_total{method,path,status}` and `http_request_duration_seconds{...}`
//!   (histogram): `path` is the matched route template (`/v1/swarms/{id}/metrics`), or
//!   `unmatched`; `method` is one of the standard methods or `other`; with access control on,
//!   `token` is the name of the token the request was let in with. Bounded cardinality.
//! - `http_requests_in_flight`: requests being handled.
//! - `build_info{version,os,arch}` (always 1) and `start_time_seconds`.
//! - `planning_duration_seconds{planner}` (histogram): time inside `Planner::plan`.
//! - `plan_fallbacks_total{planner}`: plans that fell back to a safe command.
//! - `missing_uavs_total`, `recovering_uavs_total`, `input_warnings_total`: over all plan calls,
//!   UAVs planned around without a report, UAVs being steered back, and plan warnings (values
//!   clamped, a swarm of another size than its scenario's).
//! - `inline_scenarios_total{outcome}`: plan calls with an inline scenario, `new` (prepared
//!   then) or `prepared` (by an earlier call).
//! - `swarm_store_up`: whether the swarm store answered the scrape; `swarm_store_degraded`:
//!   whether it answers but refused its last write;
//!   `swarm_store_write_failures_total`: plan calls it failed to record (Redis unreachable or
//!   slower than its timeout).
//! - `swarms_tracked`, `swarms_evicted_total`: the swarm store (left out while it does not
//!   answer); `swarm_store_bytes` and `swarm_store_budget_bytes`: the store's
//!   estimated size and byte budget.
//! - `swarm_missing_uavs{swarm_id}`: UAVs missing from the last call (most recent swarms).
//! - `swarm_coverage_interest`, `swarm_connected_fraction`, `swarm_energy_joules`,
//!   `swarm_reward` `{swarm_id}`: the last call of each of the `gauge_swarms` most recently
//!   used swarms only (default 32), so client-invented ids cannot grow the label set.

use super::logging::REQUEST_TARGET;
use super::store::StoreGauges;
use axum::extract::{MatchedPath, Request};
use axum::http::Method;
use axum::middleware::Next;
use axum::response::Response;
use metrics_exporter_prometheus::{Matcher, PrometheusBuilder, PrometheusHandle};
use std::fmt::Write;
use std::sync::OnceLock;
use std::time::Instant;

/// Histogram buckets for every `*_seconds` metric (s).
pub const SECONDS_BUCKETS: &[f64] = &[
    0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0,
];

/// The process-wide Prometheus handle, installing the recorder on first use. When another
/// recorder is already installed, the handle still renders (an empty registry).
pub fn prometheus() -> &'static PrometheusHandle {
    static HANDLE: OnceLock<PrometheusHandle> = OnceLock::new();
    HANDLE.get_or_init(|| {
        let builder = PrometheusBuilder::new()
            .set_buckets_for_metric(Matcher::Suffix("_seconds".into()), SECONDS_BUCKETS)
            .expect("the bucket list is not empty");
        let recorder = builder.build_recorder();
        let handle = recorder.handle();
        if metrics::set_global_recorder(recorder).is_ok() {
            describe();
            build_info();
        }
        handle
    })
}

fn describe() {
    metrics::describe_counter!(
        "skycover_http_requests_total",
        "HTTP requests answered, by method, matched route and status."
    );
    metrics::describe_histogram!(
        "skycover_http_request_duration_seconds",
        metrics::Unit::Seconds,
        "HTTP request latency, by method, matched route and status."
    );
    metrics::describe_gauge!(
        "skycover_http_requests_in_flight",
        "HTTP requests being handled now."
    );
    metrics::describe_histogram!(
        "skycover_planning_duration_seconds",
        metrics::Unit::Seconds,
        "Time spent inside a planner, by planner."
    );
    metrics::describe_counter!(
        "skycover_missing_uavs_total",
        "UAVs of a swarm's previous call missing from a plan call and planned around, summed over calls."
    );
    metrics::describe_counter!(
        "skycover_recovering_uavs_total",
        "UAVs being steered back toward the swarm (cut off, or beyond the link margin), summed over plan calls."
    );
    metrics::describe_counter!(
        "skycover_input_warnings_total",
        "Plan call warnings: reported values accepted after clamping, and swarms of another size than their scenario's."
    );
    metrics::describe_counter!(
        "skycover_plan_fallbacks_total",
        "Plans where the planner fell back to a safe command, by planner."
    );
    metrics::describe_counter!(
        "skycover_swarm_store_write_failures_total",
        "Plan calls whose record the swarm store did not take (unreachable, or over its timeout)."
    );
    metrics::describe_counter!(
        "skycover_inline_scenarios_total",
        "Plan calls with an inline scenario: `new` ones validated and prepared, `prepared` ones found ready from an earlier call."
    );
    // Registered at zero so a scrape shows the series before the first failure.
    metrics::counter!("skycover_swarm_store_write_failures_total").increment(0);
}

/// Count one inline scenario looked up among those already prepared.
pub fn record_inline_scenario(prepared_before: bool) {
    let outcome = if prepared_before { "prepared" } else { "new" };
    metrics::counter!("skycover_inline_scenarios_total", "outcome" => outcome).increment(1);
}

/// Count one plan call the swarm store failed to record.
pub fn record_store_write_failure() {
    metrics::counter!("skycover_swarm_store_write_failures_total").increment(1);
}

/// `skycover_build_info{version, os, arch} 1`, the usual constant gauge that says which build
/// answers, and `skycover_start_time_seconds`, when the process's recorder was installed.
fn build_info() {
    metrics::describe_gauge!(
        "skycover_build_info",
        "Always 1; the labels say which build of skycover this is."
    );
    metrics::gauge!(
        "skycover_build_info",
        "version" => env!("CARGO_PKG_VERSION"),
        "os" => std::env::consts::OS,
        "arch" => std::env::consts::ARCH,
    )
    .set(1.0);
    metrics::describe_gauge!(
        "skycover_start_time_seconds",
        metrics::Unit::Seconds,
        "When the service started, in seconds since the Unix epoch."
    );
    let since_epoch = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64());
    metrics::gauge!("skycover_start_time_seconds").set(since_epoch.floor());
}

fn method_label(m: &Method) -> &'static str {
    match *m {
        Method::GET => "GET",
        Method::POST => "POST",
        Method::PUT => "PUT",
        Method::DELETE => "DELETE",
        Method::HEAD => "HEAD",
        Method::OPTIONS => "OPTIONS",
        Method::PATCH => "PATCH",
        Method::TRACE => "TRACE",
        Method::CONNECT => "CONNECT",
        _ => "other",
    }
}

struct InFlight;

impl InFlight {
    fn enter() -> Self {
        metrics::gauge!("skycover_http_requests_in_flight").increment(1.0);
        InFlight
    }
}

impl Drop for InFlight {
    fn drop(&mut self) {
        metrics::gauge!("skycover_http_requests_in_flight").decrement(1.0);
    }
}

/// What a handler knows of its request that the request's log line carries: the planner (or
/// controller, navigator) asked for and the number of UAVs. Handlers put it in the response's
/// extensions; [`track`] reads it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RequestFacts {
    /// The planner, navigator or landing controller named by the request.
    pub planner: Option<String>,
    /// The number of UAVs reported.
    pub n: Option<usize>,
}

impl RequestFacts {
    /// Attach these facts to `resp`.
    pub fn attach(self, mut resp: Response) -> Response {
        resp.extensions_mut().insert(self);
        resp
    }
}

/// Middleware: count and time every request by method, matched route and status, and write
/// its log line (route, status, planner, N, duration; target [`REQUEST_TARGET`]).
pub async fn track(req: Request, next: Next) -> Response {
    let _in_flight = InFlight::enter();
    let start = Instant::now();
    let method = method_label(req.method());
    let path = req
        .extensions()
        .get::<MatchedPath>()
        .map(|p| p.as_str().to_string())
        .unwrap_or_else(|| "unmatched".to_string());
    let resp = next.run(req).await;
    let seconds = start.elapsed().as_secs_f64();
    let status = resp.status().as_u16();
    let facts = resp.extensions().get::<RequestFacts>();
    let (planner, n) = (
        facts.and_then(|f| f.planner.as_deref()),
        facts.and_then(|f| f.n),
    );
    let duration_ms = (seconds * 1e6).round() / 1e3;
    // The name of the token the request was let in with (never the token itself).
    let token = resp
        .extensions()
        .get::<super::auth::TokenName>()
        .map(|t| t.0.to_string());
    let token_name = token.as_deref();
    if status >= 500 {
        tracing::warn!(target: REQUEST_TARGET, method, route = %path, status, planner, n, token = token_name, duration_ms, "request");
    } else {
        tracing::info!(target: REQUEST_TARGET, method, route = %path, status, planner, n, token = token_name, duration_ms, "request");
    }
    let mut labels = vec![
        ("method", method.to_string()),
        ("path", path),
        ("status", status.to_string()),
    ];
    // The name of the token the request was let in with (never the token); bounded by the
    // tokens file.
    if let Some(name) = resp.extensions().get::<super::auth::TokenName>() {
        labels.push(("token", name.0.to_string()));
    }
    metrics::counter!("skycover_http_requests_total", &labels).increment(1);
    metrics::histogram!("skycover_http_request_duration_seconds", &labels).record(seconds);
    resp
}

/// Record one plan's planning time and fallback.
pub fn record_plan(planner: &str, planning_s: f64, fell_back: bool) {
    let labels = [("planner", planner.to_string())];
    metrics::histogram!("skycover_planning_duration_seconds", &labels).record(planning_s);
    let fallbacks = metrics::counter!("skycover_plan_fallbacks_total", &labels);
    // Registered at zero so the series exists before the first fallback.
    fallbacks.increment(u64::from(fell_back));
}

/// Count one plan response's missing UAVs, recovering UAVs and input warnings (registered at
/// zero so the series exist from the first call).
pub fn record_reports(resp: &crate::api::PlanResponse) {
    metrics::counter!("skycover_missing_uavs_total").increment(resp.missing.len() as u64);
    metrics::counter!("skycover_recovering_uavs_total").increment(resp.recovering.len() as u64);
    metrics::counter!("skycover_input_warnings_total").increment(resp.warnings.len() as u64);
}

/// A Prometheus label value, escaped.
fn escape_label(v: &str) -> String {
    let mut s = String::with_capacity(v.len());
    for c in v.chars() {
        match c {
            '\\' => s.push_str("\\\\"),
            '"' => s.push_str("\\\""),
            '\n' => s.push_str("\\n"),
            c => s.push(c),
        }
    }
    s
}

/// The exposition text: the recorder's metrics followed by the swarm store's.
pub fn render(store: &StoreGauges) -> String {
    let handle = prometheus();
    handle.run_upkeep();
    let mut out = handle.render();
    if !out.is_empty() && !out.ends_with('\n') {
        out.push('\n');
    }
    let _ = writeln!(
        out,
        "# HELP skycover_swarm_store_up Whether the swarm store answered this scrape (1) or not (0)."
    );
    let _ = writeln!(out, "# TYPE skycover_swarm_store_up gauge");
    let _ = writeln!(out, "skycover_swarm_store_up {}", u8::from(store.up));
    let _ = writeln!(
        out,
        "# HELP skycover_swarm_store_degraded Whether the swarm store answers reads but refused its last write (1), so plan calls go unrecorded; the log says why."
    );
    let _ = writeln!(out, "# TYPE skycover_swarm_store_degraded gauge");
    let _ = writeln!(
        out,
        "skycover_swarm_store_degraded {}",
        u8::from(store.degraded)
    );
    // What the store could not tell is left out rather than exported as 0.
    if let Some(tracked) = store.tracked {
        let _ = writeln!(
            out,
            "# HELP skycover_swarms_tracked Swarms whose history the service holds."
        );
        let _ = writeln!(out, "# TYPE skycover_swarms_tracked gauge");
        let _ = writeln!(out, "skycover_swarms_tracked {tracked}");
    }
    if let Some(evicted) = store.evicted {
        let _ = writeln!(out, "# HELP skycover_swarms_evicted_total Swarms evicted from the history (least recently used first).");
        let _ = writeln!(out, "# TYPE skycover_swarms_evicted_total counter");
        let _ = writeln!(out, "skycover_swarms_evicted_total {evicted}");
    }
    if let Some((bytes, budget)) = store.bytes {
        let _ = writeln!(out, "# HELP skycover_swarm_store_bytes Estimated bytes the swarm store holds (ids, positions, commands, links, history).");
        let _ = writeln!(out, "# TYPE skycover_swarm_store_bytes gauge");
        let _ = writeln!(out, "skycover_swarm_store_bytes {bytes}");
        let _ = writeln!(out, "# HELP skycover_swarm_store_budget_bytes Bytes the swarm store may hold before it evicts the least recently used swarms.");
        let _ = writeln!(out, "# TYPE skycover_swarm_store_budget_bytes gauge");
        let _ = writeln!(
            out,
            "skycover_swarm_store_budget_bytes {}",
            if budget == usize::MAX {
                "+Inf".to_string()
            } else {
                budget.to_string()
            }
        );
    }
    let recent = &store.recent;
    type Get = fn(&super::swarms::SwarmRecord) -> f64;
    let families: [(&str, &str, Get); 4] = [
        (
            "skycover_swarm_coverage_interest",
            "Coverage of the interest mass after the last plan (most recent swarms only).",
            |r| r.coverage_interest,
        ),
        (
            "skycover_swarm_connected_fraction",
            "Share of UAVs connected to the sink after the last plan (most recent swarms only).",
            |r| r.connected_fraction,
        ),
        (
            "skycover_swarm_energy_joules",
            "Energy of the last planned period in joules (most recent swarms only).",
            |r| r.energy_j,
        ),
        (
            "skycover_swarm_reward",
            "Reward of the last plan (most recent swarms only).",
            |r| r.reward,
        ),
    ];
    let name = "skycover_swarm_missing_uavs";
    let _ = writeln!(
        out,
        "# HELP {name} UAVs missing from the last plan call and planned around (most recent swarms only)."
    );
    let _ = writeln!(out, "# TYPE {name} gauge");
    for r in recent {
        let _ = writeln!(
            out,
            "{name}{{swarm_id=\"{}\"}} {}",
            escape_label(&r.swarm_id),
            r.missing
        );
    }
    for (name, help, get) in families {
        let _ = writeln!(out, "# HELP {name} {help}");
        let _ = writeln!(out, "# TYPE {name} gauge");
        for r in recent {
            if let Some(last) = &r.last {
                let v = get(last);
                if v.is_finite() {
                    let _ = writeln!(
                        out,
                        "{name}{{swarm_id=\"{}\"}} {v}",
                        escape_label(&r.swarm_id)
                    );
                }
            }
        }
    }
    out
}
