//! `POST /v1/land` latency: the bundled landing policy and the PD tracker, relative and absolute
//! request forms, measured three ways in one run, interleaved round by round:
//! - `controller`: the velocity reference alone (encode, actor forward, decode);
//! - `router`: the whole request through the service's router and every layer (JSON parsing,
//!   validation, metrics, error rewriting), without a socket;
//! - `http`: over a real loopback TCP connection with keep-alive, one request at a time.
//!
//! Prints medians and 99th percentiles in microseconds; asserts nothing.
//! `cargo bench --bench land` (REQUESTS=n per case, default 20000).

use axum::body::Body;
use axum::http::{header, Request};
use http_body_util::{BodyExt, Full};
use hyper_util::client::legacy::Client;
use serde_json::json;
use skycover::model::field::Vec2;
use skycover::model::landing::Measurement;
use skycover::planner::land::{LandingController, LandingPolicy, PdTracker};
use skycover::server::{app, AppState, ServerConfig};
use std::time::Instant;
use tower::ServiceExt;

fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    let n: usize = std::env::var("REQUESTS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20_000);
    let bodies = [
        (
            "ddpg relative",
            json!({"relative": {"x": 1.2, "y": -0.7, "z": 2.5, "vx": 0.3, "vy": -0.1},
                   "platform_velocity": {"vx": 1.0, "vy": 0.0}}),
        ),
        (
            "ddpg absolute",
            json!({"uav": {"x": 3.2, "y": 4.3, "z": 2.8, "vx": 1.3, "vy": -0.1},
                   "platform": {"x": 2.0, "y": 5.0, "z": 0.3, "vx": 1.0, "vy": 0.0}}),
        ),
        (
            "pd relative",
            json!({"controller": "pd", "relative": {"x": 1.2, "y": -0.7, "z": 2.5, "vx": 0.3, "vy": -0.1},
                   "platform_velocity": {"vx": 1.0, "vy": 0.0}}),
        ),
    ];
    let bodies: Vec<(&str, String)> = bodies.iter().map(|(k, v)| (*k, v.to_string())).collect();

    // In-process router.
    let router = app(AppState::new(ServerConfig::default()));
    // A real server on loopback.
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let server = tokio::spawn(skycover::server::run(
        listener,
        AppState::new(ServerConfig::default()),
        async move {
            let _ = stop_rx.await;
        },
    ));
    let client: Client<_, Full<axum::body::Bytes>> =
        Client::builder(hyper_util::rt::TokioExecutor::new()).build_http();

    let policy = LandingPolicy::bundled();
    let pd = PdTracker::default();
    let m = Measurement {
        position: Vec2::new(1.2, -0.7),
        height: 2.5,
        velocity: Vec2::new(0.3, -0.1),
        contact: 0.0,
        platform_velocity: Vec2::new(1.0, 0.0),
    };
    let ctls: [(&str, &dyn LandingController); 2] = [("ddpg", &policy), ("pd", &pd)];

    let mut times: Vec<(String, Vec<f64>)> = Vec::new();
    let mut slot = |name: String| -> usize {
        if let Some(i) = times.iter().position(|(k, _)| *k == name) {
            i
        } else {
            times.push((name, Vec::new()));
            times.len() - 1
        }
    };
    let mut order = Vec::new();
    for (k, _) in &ctls {
        order.push(slot(format!("controller {k}")));
    }
    for (k, _) in &bodies {
        order.push(slot(format!("router {k}")));
    }
    for (k, _) in &bodies {
        order.push(slot(format!("http {k}")));
    }
    let mut sink = 0.0f64;
    for round in 0..n + 200 {
        let warm = round < 200;
        let mut i = 0;
        let record = |t: Instant, times: &mut Vec<(String, Vec<f64>)>, i: usize| {
            if !warm {
                times[order[i]].1.push(t.elapsed().as_secs_f64() * 1e6);
            }
        };
        for (_, c) in &ctls {
            let t = Instant::now();
            let v = c.velocity_reference(&m);
            sink += v.x;
            record(t, &mut times, i);
            i += 1;
        }
        for (_, b) in &bodies {
            let req = Request::post("/v1/land")
                .header(header::CONTENT_TYPE, "application/json")
                .body(Body::from(b.clone()))
                .unwrap();
            let t = Instant::now();
            let resp = router.clone().oneshot(req).await.unwrap();
            let bytes = resp.into_body().collect().await.unwrap().to_bytes();
            sink += bytes.len() as f64;
            record(t, &mut times, i);
            i += 1;
        }
        for (_, b) in &bodies {
            let req = Request::post(format!("http://{addr}/v1/land"))
                .header(header::CONTENT_TYPE, "application/json")
                .body(Full::new(b.clone().into()))
                .unwrap();
            let t = Instant::now();
            let resp = client.request(req).await.unwrap();
            assert!(resp.status().is_success());
            let bytes = resp.into_body().collect().await.unwrap().to_bytes();
            sink += bytes.len() as f64;
            record(t, &mut times, i);
            i += 1;
        }
    }
    println!(
        "{:<22} {:>8} {:>12} {:>9}",
        "case", "requests", "median_us", "p99_us"
    );
    for (k, v) in &mut times {
        let med = quantile(v, 0.5);
        let p99 = quantile(v, 0.99);
        println!("{k:<22} {:>8} {med:>12.1} {p99:>9.1}", v.len());
    }
    let _ = stop_tx.send(());
    let _ = server.await;
    eprintln!("(checksum {sink:.1})");
}
