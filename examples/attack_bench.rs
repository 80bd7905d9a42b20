//! Load generator for `scripts/attack-bench.sh` and `scripts/rss-bench.sh` against a running
//! `skycover serve` on this machine (loopback only). Prints its figures; asserts nothing.
//!
//! `attack_bench attacks --addr A --seconds S --rate R`: a stream of hover plans at N = 20
//! (paper-n20) at R requests/s, open loop (latency counted from each request's scheduled
//! time), first alone and then under each attack in turn:
//! - 64 sockets trickling request bodies (one byte per socket every 10 s, about 6 bytes/s in
//!   all), reopened when the server cuts them off;
//! - 2 clients sending maximal-cost requests back to back (inline survey plans at just under the work
//!   budget, and the 1e11-evaluation request of the original finding);
//! - convex plans at N = 200 (large-n200) offered at 3x the capacity measured first.
//!
//! `attack_bench rss --addr A --requests K --pid P [--fixed-n N]`: K valid hover plans with
//! random swarm ids and N log-uniform in 1..=1000 (or N = `--fixed-n` with 64-character UAV
//! ids), paper-n20, 8 at a time; prints the server's peak RSS (VmHWM of /proc/P/status) every
//! 100 000 requests and at the end.

use http_body_util::{BodyExt, Full};
use hyper::body::Bytes;
use hyper_util::client::legacy::Client;
use hyper_util::rt::TokioExecutor;
use rand::{Rng, SeedableRng};
use serde_json::{json, Value};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::io::AsyncWriteExt;

type HttpClient = Client<hyper_util::client::legacy::connect::HttpConnector, Full<Bytes>>;

fn client() -> HttpClient {
    Client::builder(TokioExecutor::new())
        .pool_max_idle_per_host(256)
        .build_http()
}

async fn post(c: &HttpClient, addr: SocketAddr, body: Bytes) -> Result<u16, String> {
    let req = hyper::Request::post(format!("http://{addr}/v1/plan"))
        .header("content-type", "application/json")
        .body(Full::new(body))
        .map_err(|e| e.to_string())?;
    let resp = c.request(req).await.map_err(|e| e.to_string())?;
    let status = resp.status().as_u16();
    resp.into_body()
        .collect()
        .await
        .map_err(|e| e.to_string())?;
    Ok(status)
}

fn scenario_uavs(name: &str) -> Vec<Value> {
    let s = skycover::model::scenario::Scenario::bundled(name).unwrap();
    s.start
        .iter()
        .enumerate()
        .map(|(i, p)| json!({"id": format!("u{i}"), "x": p.x, "y": p.y}))
        .collect()
}

/// Latencies (ms) and failures of a stream.
#[derive(Default)]
struct Stats {
    ms: Vec<f64>,
    errors: u64,
    statuses: std::collections::BTreeMap<String, u64>,
}

impl Stats {
    fn line(&mut self, label: &str) -> String {
        self.ms.sort_by(f64::total_cmp);
        let q = |p: f64| {
            if self.ms.is_empty() {
                f64::NAN
            } else {
                self.ms[((self.ms.len() as f64 * p).ceil() as usize).clamp(1, self.ms.len()) - 1]
            }
        };
        format!(
            "{label:<44} hover N=20: {:>6} requests  p50 {:>7.2} ms  p99 {:>7.2} ms  max {:>7.2} ms  errors {}  statuses {:?}",
            self.ms.len(),
            q(0.50),
            q(0.99),
            q(1.0),
            self.errors,
            self.statuses
        )
    }
}

/// Hover plans at `rate`/s for `secs`, open loop; a non-200 or a failure is an error.
async fn hover_stream(addr: SocketAddr, rate: f64, secs: f64) -> Stats {
    let body = Bytes::from(
        json!({"scenario": "paper-n20", "planner": "hover", "uavs": scenario_uavs("paper-n20")})
            .to_string(),
    );
    let c = client();
    let stats = Arc::new(Mutex::new(Stats::default()));
    let start = Instant::now();
    let n = (rate * secs) as u64;
    let mut tasks = Vec::with_capacity(n as usize);
    for k in 0..n {
        let due = start + Duration::from_secs_f64(k as f64 / rate);
        tokio::time::sleep_until(due.into()).await;
        let (c, body, stats) = (c.clone(), body.clone(), Arc::clone(&stats));
        tasks.push(tokio::spawn(async move {
            let r = post(&c, addr, body).await;
            let ms = due.elapsed().as_secs_f64() * 1e3;
            let mut s = stats.lock().unwrap();
            s.ms.push(ms);
            let key = match &r {
                Ok(code) => code.to_string(),
                Err(_) => "failed".to_string(),
            };
            *s.statuses.entry(key).or_default() += 1;
            if r != Ok(200) {
                s.errors += 1;
            }
        }));
    }
    for t in tasks {
        let _ = t.await;
    }
    let s = std::mem::take(&mut *stats.lock().unwrap());
    s
}

/// 64 sockets trickling bodies until `stop`.
async fn slow_bodies(addr: SocketAddr, stop: Arc<AtomicBool>) {
    let mut tasks = Vec::new();
    for k in 0..64u64 {
        let stop = Arc::clone(&stop);
        tasks.push(tokio::spawn(async move {
            // Staggered, so about 6.4 bytes/s arrive in all.
            tokio::time::sleep(Duration::from_millis(k * 150)).await;
            while !stop.load(Ordering::Relaxed) {
                let Ok(mut s) = tokio::net::TcpStream::connect(addr).await else {
                    tokio::time::sleep(Duration::from_millis(100)).await;
                    continue;
                };
                let head = "POST /v1/plan HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 100000\r\n\r\n";
                if s.write_all(head.as_bytes()).await.is_err() {
                    continue;
                }
                while !stop.load(Ordering::Relaxed) {
                    if s.write_all(b" ").await.is_err() {
                        break; // cut off by the server: reopen
                    }
                    for _ in 0..100 {
                        if stop.load(Ordering::Relaxed) {
                            break;
                        }
                        tokio::time::sleep(Duration::from_millis(100)).await;
                    }
                }
            }
        }));
    }
    for t in tasks {
        let _ = t.await;
    }
}

/// Inline requests of N = 1000 UAVs flying the survey pattern (moving, so each samples `f` points
/// along its path), 100 Gaussians and `f` samples a period.
fn costly_body(f: u32, bases: usize) -> Bytes {
    let field: Vec<Value> = (0..bases)
        .map(|k| json!({"x": (k % 100) as f64 * 10.0, "y": (k / 100) as f64 * 10.0, "sigma": 50.0, "beta": 1.0}))
        .collect();
    let uavs: Vec<Value> = (0..1000)
        .map(|i| json!({"id": format!("u{i}"), "x": 500.0 + (i % 40) as f64, "y": 500.0 + (i / 40) as f64, "sensed": 0.0}))
        .collect();
    Bytes::from(
        json!({"planner": "lawnmower", "uavs": uavs, "scenario": {
        "uav_count": 1000, "f": f, "field": field, "metrics": {"cell": 1000}}})
        .to_string(),
    )
}

/// 2 clients sending maximal-cost requests back to back until `stop`; returns their statuses.
async fn costly_clients(addr: SocketAddr, stop: Arc<AtomicBool>) -> Stats {
    // N M B = 1000 x 900 x 100 = 9e7 work units: just under the default budget of 1e8.
    let near_budget = costly_body(900, 100);
    // The original finding: 1e11 evaluations, refused with 422 by the budget.
    let original = costly_body(10_000, 10_000);
    let stats = Arc::new(Mutex::new(Stats::default()));
    let mut tasks = Vec::new();
    for k in 0..2 {
        let (stop, stats) = (Arc::clone(&stop), Arc::clone(&stats));
        let body = if k == 0 {
            near_budget.clone()
        } else {
            original.clone()
        };
        let alt = near_budget.clone();
        tasks.push(tokio::spawn(async move {
            let c = client();
            let mut i = 0u64;
            while !stop.load(Ordering::Relaxed) {
                let b = if i.is_multiple_of(2) {
                    body.clone()
                } else {
                    alt.clone()
                };
                i += 1;
                let t = Instant::now();
                let r = post(&c, addr, b).await;
                let mut s = stats.lock().unwrap();
                s.ms.push(t.elapsed().as_secs_f64() * 1e3);
                *s.statuses
                    .entry(r.map(|c| c.to_string()).unwrap_or_else(|e| e))
                    .or_default() += 1;
            }
        }));
    }
    for t in tasks {
        let _ = t.await;
    }
    let s = std::mem::take(&mut *stats.lock().unwrap());
    s
}

fn convex_body() -> Bytes {
    Bytes::from(
        json!({"scenario": "large-n200", "planner": "convex", "uavs": scenario_uavs("large-n200")})
            .to_string(),
    )
}

/// Convex plans at N = 200 answered per second by 4 closed-loop clients over `secs`.
async fn convex_capacity(addr: SocketAddr, secs: f64) -> f64 {
    let done = Arc::new(AtomicU64::new(0));
    let start = Instant::now();
    let mut tasks = Vec::new();
    for _ in 0..4 {
        let done = Arc::clone(&done);
        tasks.push(tokio::spawn(async move {
            let c = client();
            while start.elapsed().as_secs_f64() < secs {
                if post(&c, addr, convex_body()).await == Ok(200) {
                    done.fetch_add(1, Ordering::Relaxed);
                }
            }
        }));
    }
    for t in tasks {
        let _ = t.await;
    }
    done.load(Ordering::Relaxed) as f64 / start.elapsed().as_secs_f64()
}

/// Convex plans offered at `rate`/s, open loop, until `stop`.
async fn convex_flood(addr: SocketAddr, rate: f64, stop: Arc<AtomicBool>) -> Stats {
    let c = client();
    let body = convex_body();
    let stats = Arc::new(Mutex::new(Stats::default()));
    let start = Instant::now();
    let mut tasks = Vec::new();
    let mut k = 0u64;
    while !stop.load(Ordering::Relaxed) {
        let due = start + Duration::from_secs_f64(k as f64 / rate);
        k += 1;
        tokio::time::sleep_until(due.into()).await;
        let (c, body, stats) = (c.clone(), body.clone(), Arc::clone(&stats));
        tasks.push(tokio::spawn(async move {
            let r = post(&c, addr, body).await;
            let mut s = stats.lock().unwrap();
            s.ms.push(due.elapsed().as_secs_f64() * 1e3);
            *s.statuses
                .entry(r.map(|c| c.to_string()).unwrap_or_else(|e| e))
                .or_default() += 1;
        }));
    }
    for t in tasks {
        let _ = t.await;
    }
    let s = std::mem::take(&mut *stats.lock().unwrap());
    s
}

async fn attacks(addr: SocketAddr, secs: f64, rate: f64) {
    println!("{}", hover_stream(addr, rate, secs).await.line("no attack"));

    let stop = Arc::new(AtomicBool::new(false));
    let slow = tokio::spawn(slow_bodies(addr, Arc::clone(&stop)));
    tokio::time::sleep(Duration::from_secs(3)).await; // every socket open
    println!(
        "{}",
        hover_stream(addr, rate, secs)
            .await
            .line("64 slow-body sockets")
    );
    stop.store(true, Ordering::Relaxed);
    let _ = slow.await;

    let stop = Arc::new(AtomicBool::new(false));
    let costly = tokio::spawn(costly_clients(addr, Arc::clone(&stop)));
    tokio::time::sleep(Duration::from_secs(1)).await;
    let mut s = hover_stream(addr, rate, secs).await;
    stop.store(true, Ordering::Relaxed);
    let mut cs = costly.await.unwrap();
    println!("{}", s.line("2 maximal-cost clients"));
    cs.ms.sort_by(f64::total_cmp);
    println!(
        "    the costly clients: {} requests, statuses {:?}, median {:.0} ms",
        cs.ms.len(),
        cs.statuses,
        cs.ms.get(cs.ms.len() / 2).copied().unwrap_or(f64::NAN)
    );

    let cap = convex_capacity(addr, 4.0).await;
    let stop = Arc::new(AtomicBool::new(false));
    let flood = tokio::spawn(convex_flood(addr, 3.0 * cap, Arc::clone(&stop)));
    tokio::time::sleep(Duration::from_secs(1)).await;
    let mut s = hover_stream(addr, rate, secs).await;
    stop.store(true, Ordering::Relaxed);
    let fs = flood.await.unwrap();
    println!(
        "{}",
        s.line(&format!("convex N=200 at 3x capacity ({:.0}/s)", 3.0 * cap))
    );
    println!(
        "    the convex flood: capacity {cap:.1} plans/s measured alone, {} offered, statuses {:?}",
        fs.ms.len(),
        fs.statuses
    );
}

fn peak_rss_kib(pid: u32) -> Option<u64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = text.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

async fn rss(addr: SocketAddr, requests: u64, pid: u32, fixed_n: Option<usize>) {
    let s = skycover::model::scenario::Scenario::bundled("paper-n20").unwrap();
    let (w, h) = (s.area.width, s.area.height);
    // Bodies with a placeholder swarm id, for 400 swarm sizes log-uniform in 1..=1000.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let templates: Vec<(String, String, usize)> = (0..400)
        .map(|_| {
            let n = fixed_n.unwrap_or_else(|| {
                (1000f64.powf(rng.random::<f64>()).round() as usize).clamp(1, 1000)
            });
            // With a fixed N, 64-character UAV ids (the largest the service accepts).
            let uavs: Vec<Value> = (0..n)
                .map(|i| {
                    let id = if fixed_n.is_some() { format!("{i:064}") } else { format!("uav-{i:05}") };
                    json!({"id": id, "x": rng.random::<f64>() * w, "y": rng.random::<f64>() * h})
                })
                .collect();
            let text = json!({"swarm_id": "@@", "scenario": "paper-n20", "planner": "hover", "uavs": uavs})
                .to_string();
            let (a, b) = text.split_once("@@").unwrap();
            (a.to_string(), b.to_string(), n)
        })
        .collect();
    let templates = Arc::new(templates);
    let next = Arc::new(AtomicU64::new(0));
    let (ok, bad) = (Arc::new(AtomicU64::new(0)), Arc::new(AtomicU64::new(0)));
    let start = Instant::now();
    let mut tasks = Vec::new();
    for w in 0..8u64 {
        let (templates, next, ok, bad) = (
            Arc::clone(&templates),
            Arc::clone(&next),
            Arc::clone(&ok),
            Arc::clone(&bad),
        );
        tasks.push(tokio::spawn(async move {
            let c = client();
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(100 + w);
            loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                if k >= requests {
                    break;
                }
                let (a, b, _) = &templates[rng.random_range(0..templates.len())];
                // A random 32-character swarm id: every request a new swarm.
                let id: String = (0..32)
                    .map(|_| char::from(b'a' + rng.random_range(0..26u8)))
                    .collect();
                let body = Bytes::from(format!("{a}{id}{b}"));
                match post(&c, addr, body).await {
                    Ok(200) => ok.fetch_add(1, Ordering::Relaxed),
                    _ => bad.fetch_add(1, Ordering::Relaxed),
                };
                if (k + 1) % 100_000 == 0 {
                    println!(
                        "{:>8} requests  {:>6.0} s  peak RSS {} KiB  ({} not 200)",
                        k + 1,
                        start.elapsed().as_secs_f64(),
                        peak_rss_kib(pid).unwrap_or(0),
                        bad.load(Ordering::Relaxed)
                    );
                }
            }
        }));
    }
    for t in tasks {
        let _ = t.await;
    }
    let peak = peak_rss_kib(pid).unwrap_or(0);
    let mean_n = templates.iter().map(|t| t.2 as f64).sum::<f64>() / templates.len() as f64;
    println!(
        "done: {} requests ({} answered 200, {} not) in {:.0} s, mean N {:.0}; peak RSS {} KiB = {:.1} MiB (limit 256 MiB)",
        requests,
        ok.load(Ordering::Relaxed),
        bad.load(Ordering::Relaxed),
        start.elapsed().as_secs_f64(),
        mean_n,
        peak,
        peak as f64 / 1024.0
    );
}

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    let args: Vec<String> = std::env::args().collect();
    let addr: SocketAddr = arg(&args, "--addr")
        .expect("--addr HOST:PORT")
        .parse()
        .expect("--addr HOST:PORT");
    assert!(addr.ip().is_loopback(), "only a server on this machine");
    match args.get(1).map(String::as_str) {
        Some("attacks") => {
            let secs = arg(&args, "--seconds").map_or(10.0, |s| s.parse().unwrap());
            let rate = arg(&args, "--rate").map_or(200.0, |s| s.parse().unwrap());
            attacks(addr, secs, rate).await
        }
        Some("rss") => {
            let n = arg(&args, "--requests").map_or(1_000_000, |s| s.parse().unwrap());
            let pid = arg(&args, "--pid").expect("--pid").parse().unwrap();
            let fixed_n = arg(&args, "--fixed-n").map(|s| s.parse().unwrap());
            rss(addr, n, pid, fixed_n).await
        }
        _ => eprintln!("usage: attack_bench attacks|rss --addr 127.0.0.1:PORT [...]"),
    }
}
