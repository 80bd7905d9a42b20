//! `POST /v1/navigate` latency per navigator, in process through the service's router (parsing,
//! validation, ray casting from the obstacles the client sends, the navigator, the JSON answer;
//! no socket), for requests carrying a generated city's obstacles and for requests carrying ray
//! readings. Navigators are interleaved round by round so machine load hits them alike. Prints
//! the median and 90th percentile (ms); asserts nothing.
//!
//! `cargo bench --bench navigate` (ROUNDS=n overrides the number of rounds, default 400).

use axum::body::Body;
use axum::http::Request;
use http_body_util::BodyExt;
use serde_json::json;
use skycover::batch::navigate::held_out;
use skycover::model::city::CityConfig;
use skycover::server::{app, load_catalog, AppState, ServerConfig};
use std::collections::BTreeMap;
use std::time::Instant;
use tower::ServiceExt;

fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() {
    let rounds: usize = std::env::var("ROUNDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(400);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let router = app(AppState::with_catalog(
        ServerConfig::default(),
        load_catalog(None, None).unwrap(),
    ));
    let navigators = ["dqn", "ddpg", "rdpg", "potential", "astar"];
    let mut times: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let mut obstacles_sent = 0;
    for r in 0..rounds {
        let t = held_out(&CityConfig::default(), &[], 3_000_000, (r % 50) as u64);
        obstacles_sent = obstacles_sent.max(t.city.obstacles.len());
        let map = json!({"position": {"x": t.start.x, "y": t.start.y}, "heading": t.heading,
            "goal": {"x": t.goal.x, "y": t.goal.y}, "obstacles": t.city.obstacles,
            "area": {"width": t.city.width, "height": t.city.height}});
        for nav in navigators {
            for (kind, with_rays) in [("obstacles", false), ("rays", true)] {
                if with_rays && nav == "astar" {
                    continue; // A* needs the map
                }
                let mut body = map.clone();
                body["navigator"] = json!(nav);
                // A fresh transit each round (A* plans from scratch: its worst case).
                body["uav_id"] = json!(format!("bench-{nav}-{kind}"));
                body["reset"] = json!(true);
                if with_rays {
                    let o = body.as_object_mut().unwrap();
                    o.remove("obstacles");
                    o.remove("area");
                    body["rays"] = json!(vec![30.0; 13]);
                }
                let text = body.to_string();
                let req = Request::post("/v1/navigate")
                    .header("content-type", "application/json")
                    .body(Body::from(text))
                    .unwrap();
                let t0 = Instant::now();
                let resp = rt.block_on(async {
                    let resp = router.clone().oneshot(req).await.unwrap();
                    let status = resp.status();
                    let bytes = resp.into_body().collect().await.unwrap().to_bytes();
                    (status, bytes)
                });
                let dt = t0.elapsed().as_secs_f64() * 1e3;
                assert!(
                    resp.0.is_success(),
                    "{nav}: {}",
                    String::from_utf8_lossy(&resp.1)
                );
                times.entry(format!("{nav} ({kind})")).or_default().push(dt);
            }
        }
    }
    println!(
        "POST /v1/navigate in process, {rounds} requests each, cities of up to {obstacles_sent} obstacles"
    );
    println!(
        "{:<24} {:>10} {:>10}",
        "navigator (input)", "median_ms", "p90_ms"
    );
    for (k, mut v) in times {
        let med = quantile(&mut v, 0.5);
        let p90 = quantile(&mut v, 0.9);
        println!("{k:<24} {med:>10.3} {p90:>10.3}");
    }
}
