//! Regression tests for the service-hardening findings, each named after what it found: a
//! handful of valid clients shutting everyone out (slow bodies, costly requests, a saturated
//! solver), work that outlived its answer, unbounded memory, unsafe output paths, overflowing
//! geometry, unbounded error bodies, and the smaller inconsistencies.

use crate::common;

use axum::http::StatusCode;
use common::{post, post_raw, start_uavs};
use serde_json::{json, Value};
use skycover::api::{UavCommand, UavState};
use skycover::model::scenario::Scenario;
use skycover::server::swarms::{SwarmRecord, SwarmStore, SwarmView};
use skycover::server::{app, run, AppState, ServerConfig};
use std::io::{Read, Write};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Command as Proc, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_skycover");

fn state(cfg: ServerConfig) -> Arc<AppState> {
    common::with_slow_planner(cfg, Duration::from_millis(1500))
}

fn hover_body() -> Value {
    json!({"scenario": "paper-n20", "planner": "hover", "uavs": start_uavs("paper-n20")})
}

/// A real server on 127.0.0.1:0; the sender stops it.
async fn serve(cfg: ServerConfig) -> (SocketAddr, tokio::sync::oneshot::Sender<()>) {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    tokio::spawn(run(listener, state(cfg), async {
        let _ = rx.await;
    }));
    (addr, tx)
}

/// One raw HTTP/1.1 exchange: write `request`, read until the server closes or `timeout`.
fn raw(addr: SocketAddr, request: &[u8], half_close: bool, timeout: Duration) -> String {
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(timeout)).unwrap();
    s.write_all(request).unwrap();
    if half_close {
        s.shutdown(std::net::Shutdown::Write).unwrap();
    }
    let mut buf = Vec::new();
    let _ = s.read_to_end(&mut buf);
    String::from_utf8_lossy(&buf).into_owned()
}

fn post_request(path: &str, body: &str) -> Vec<u8> {
    format!(
        "POST {path} HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    )
    .into_bytes()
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

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("skycover-harden-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn mkfifo(p: &Path) {
    let st = Proc::new("mkfifo").arg(p).status().unwrap();
    assert!(st.success());
}

/// An inline request of about 1e11 field evaluations: N = 1000 UAVs flying the survey pattern
/// (moving, so each samples M points along its path; a hovering UAV samples one point), f =
/// 10 000 Hz (M = 10 000 samples a period), 10 000 Gaussians, one grid cell.
fn maximal_body() -> Value {
    let field: Vec<Value> = (0..10_000)
        .map(|k| json!({"x": (k % 100) as f64 * 10.0, "y": (k / 100) as f64 * 10.0, "sigma": 50.0, "beta": 1.0}))
        .collect();
    let uavs: Vec<Value> = (0..1000)
        .map(|i| json!({"id": format!("u{i}"), "x": 500.0 + (i % 40) as f64, "y": 500.0 + (i / 40) as f64, "sensed": 0.0}))
        .collect();
    json!({"planner": "lawnmower", "uavs": uavs, "scenario": {
        "uav_count": 1000, "f": 10000, "field": field, "metrics": {"cell": 1000}}})
}

// ---------------------------------------------------------------------------------------------
// 1. Slow request bodies.

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn slow_request_bodies_do_not_hold_in_flight_slots() {
    let (addr, stop) = serve(ServerConfig {
        max_in_flight: 4,
        body_read_timeout: Duration::from_millis(1500),
        ..Default::default()
    })
    .await;
    // Twice as many clients as slots send their headers and a first byte of the body, then stall.
    let mut slow = Vec::new();
    for _ in 0..8 {
        let mut s = std::net::TcpStream::connect(addr).unwrap();
        s.write_all(b"POST /v1/plan HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 1000\r\n\r\n{")
            .unwrap();
        slow.push(s);
    }
    tokio::time::sleep(Duration::from_millis(200)).await;
    let body = hover_body().to_string();
    let r = tokio::task::spawn_blocking(move || {
        raw(
            addr,
            &post_request("/v1/plan", &body),
            false,
            Duration::from_secs(5),
        )
    })
    .await
    .unwrap();
    assert_eq!(status_of(&r), 200, "a complete request is served: {r}");
    // The stalled bodies are cut off with a JSON 408.
    let mut s = slow.pop().unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let mut buf = Vec::new();
    let _ = s.read_to_end(&mut buf);
    let text = String::from_utf8_lossy(&buf).to_string();
    assert_eq!(status_of(&text), 408, "{text}");
    assert_eq!(body_of(&text)["error"]["code"], "body_timeout");
    let _ = stop.send(());
}

// ---------------------------------------------------------------------------------------------
// 2. Costly requests: the work budget, and cancellation of timed-out work.

#[tokio::test]
async fn the_inline_work_budget_counts_the_samples_per_period() {
    let app = app(state(ServerConfig::default()));
    let r = post(&app, "/v1/plan", &maximal_body()).await;
    assert_eq!(r.status, StatusCode::UNPROCESSABLE_ENTITY, "{}", r.text);
    let v = r.json();
    assert_eq!(v["error"]["code"], "scenario_too_large");
    let msg = v["error"]["message"].as_str().unwrap();
    assert!(msg.contains("budget of 1.000e8"), "names the budget: {msg}");
    assert!(
        msg.contains("M = 10000"),
        "names the samples per period: {msg}"
    );
    // The bundled scenarios are well within it, for every planner.
    for (scenario, planner) in [
        ("large-n200", "convex"),
        ("large-n200", "lloyd"),
        ("paper-n20", "ddpg"),
    ] {
        let body = json!({"scenario": scenario, "planner": planner, "uavs": start_uavs(scenario)});
        let r = post(&app, "/v1/plan", &body).await;
        assert_eq!(r.status, StatusCode::OK, "{scenario} {planner}: {}", r.text);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_timed_out_request_stops_computing_and_frees_its_thread() {
    // One costly thread; the budget raised so the 1e11-evaluation request is admitted.
    let app = app(state(ServerConfig {
        request_timeout: Duration::from_secs(2),
        planning_threads: 1,
        max_request_work: 1e13,
        ..Default::default()
    }));
    let r = post(&app, "/v1/plan", &maximal_body()).await;
    assert_eq!(r.status, StatusCode::SERVICE_UNAVAILABLE, "{}", r.text);
    assert_eq!(r.json()["error"]["code"], "timeout");
    // The next costly request needs that thread within its own 2 s: it gets it only if the
    // first job stopped when its deadline passed (uncancelled, it would run for minutes).
    let inline = json!({"scenario": {"uav_count": 2, "field": [{"x": 500, "y": 500, "sigma": 50, "beta": 1}]},
        "planner": "hover", "uavs": [{"id": "a", "x": 500, "y": 500}, {"id": "b", "x": 510, "y": 500}]});
    let r = post(&app, "/v1/plan", &inline).await;
    assert_eq!(r.status, StatusCode::OK, "the thread was freed: {}", r.text);
}

/// A client that sends a costly request and goes away after `after`, by closing (FIN) or, with
/// `reset`, by aborting its connection (RST: SO_LINGER 0, then close).
fn send_and_leave(addr: SocketAddr, request: &[u8], after: Duration, reset: bool) {
    use std::os::fd::AsRawFd;
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.write_all(request).unwrap();
    std::thread::sleep(after);
    if reset {
        let linger = libc::linger {
            l_onoff: 1,
            l_linger: 0,
        };
        // SAFETY: a valid socket and a correctly sized SO_LINGER value.
        let rc = unsafe {
            libc::setsockopt(
                s.as_raw_fd(),
                libc::SOL_SOCKET,
                libc::SO_LINGER,
                (&linger as *const libc::linger).cast(),
                std::mem::size_of::<libc::linger>() as libc::socklen_t,
            )
        };
        assert_eq!(rc, 0, "SO_LINGER");
    }
    drop(s);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_leaves_stops_its_job_and_frees_the_thread() {
    // One costly thread, a 20 s deadline, the budget raised so the 1e11-evaluation request is
    // admitted: uncancelled it would hold the thread until its deadline.
    let (addr, stop) = serve(ServerConfig {
        request_timeout: Duration::from_secs(20),
        planning_threads: 1,
        max_request_work: 1e13,
        ..Default::default()
    })
    .await;
    let heavy = post_request("/v1/plan", &maximal_body().to_string());
    let inline = json!({"scenario": {"uav_count": 2, "field": [{"x": 500, "y": 500, "sigma": 50, "beta": 1}]},
        "planner": "hover", "uavs": [{"id": "a", "x": 500, "y": 500}, {"id": "b", "x": 510, "y": 500}]})
    .to_string();
    for reset in [false, true] {
        let started = Instant::now();
        let h = heavy.clone();
        tokio::task::spawn_blocking(move || {
            send_and_leave(addr, &h, Duration::from_millis(500), reset)
        })
        .await
        .unwrap();
        // A new inline scenario needs the costly thread (one seen before would be prepared
        // already and run elsewhere, so each round's is its own): it gets it at once only if
        // the abandoned job stopped when its client left (else it waits for that job's 20 s
        // deadline).
        let mut body: Value = serde_json::from_str(&inline).unwrap();
        body["scenario"]["name"] = json!(format!("probe-{reset}"));
        let body = body.to_string();
        let r = tokio::task::spawn_blocking(move || {
            raw(
                addr,
                &post_request("/v1/plan", &body),
                false,
                Duration::from_secs(30),
            )
        })
        .await
        .unwrap();
        assert_eq!(status_of(&r), 200, "reset {reset}: {r}");
        // Not a timing target: 10 s is half the deadline the abandoned job would have run to.
        assert!(
            started.elapsed() < Duration::from_secs(10),
            "reset {reset}: the thread came free only after {:?}",
            started.elapsed()
        );
    }
    let _ = stop.send(());
}

#[test]
fn sigterm_exits_within_the_drain_grace() {
    let mut child = Proc::new(BIN)
        .args([
            "serve",
            "--addr",
            "127.0.0.1:0",
            "--max-request-work",
            "1e13",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut out = std::io::BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    let addr: SocketAddr = loop {
        line.clear();
        if std::io::BufRead::read_line(&mut out, &mut line).unwrap() == 0 {
            panic!("skycover serve exited before listening");
        }
        if let Some(rest) = line.strip_prefix("skycover listening on http://") {
            break rest.split_whitespace().next().unwrap().parse().unwrap();
        }
    };
    // Wait until ready, start the 1e11-evaluation request, then SIGTERM.
    for _ in 0..100 {
        let r = raw(
            addr,
            b"GET /readyz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n",
            false,
            Duration::from_secs(5),
        );
        if status_of(&r) == 200 {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let body = maximal_body().to_string();
    let inflight = std::thread::spawn(move || {
        raw(
            addr,
            &post_request("/v1/plan", &body),
            false,
            Duration::from_secs(60),
        )
    });
    std::thread::sleep(Duration::from_millis(800));
    let t = Instant::now();
    let st = Proc::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    // The request in flight ends at its 10 s deadline, its job stops, and the process exits;
    // before, it kept computing for minutes after the response.
    let exited = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break Some(s);
        }
        if t.elapsed() > Duration::from_secs(25) {
            break None;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    if exited.is_none() {
        let _ = child.kill();
        panic!("skycover serve was still running 25 s after SIGTERM");
    }
    let r = inflight.join().unwrap();
    assert_eq!(status_of(&r), 503, "{r}");
}

// ---------------------------------------------------------------------------------------------
// 3. Cheap and costly requests in separate lanes.

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cheap_planners_have_capacity_of_their_own() {
    let app = app(state(ServerConfig {
        planning_threads: 2,
        costly_in_flight: 3,
        ..Default::default()
    }));
    let slow_body =
        json!({"scenario": "paper-n20", "planner": "slow", "uavs": start_uavs("paper-n20")});
    let slow: Vec<_> = (0..6)
        .map(|_| {
            let (app, b) = (app.clone(), slow_body.clone());
            tokio::spawn(async move { post(&app, "/v1/plan", &b).await })
        })
        .collect();
    tokio::time::sleep(Duration::from_millis(100)).await;
    // While both costly threads sleep, hover requests are answered.
    for _ in 0..5 {
        let r = post(&app, "/v1/plan", &hover_body()).await;
        assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    }
    // The shed ones finished at once; the 3 admitted ones are all still asleep: hover did not
    // wait for any of them.
    let running = slow.iter().filter(|t| !t.is_finished()).count();
    assert_eq!(
        running, 3,
        "hover was answered while the costly lane was busy"
    );
    let mut statuses = Vec::new();
    for t in slow {
        statuses.push(t.await.unwrap().status.as_u16());
    }
    statuses.sort();
    // 3 places in the costly lane: the rest were shed at once, not queued.
    assert_eq!(statuses, vec![200, 200, 200, 503, 503, 503], "{statuses:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn as_many_sequential_clients_as_costly_places_are_never_shed() {
    // 4 clients, 4 places: each client sends its next request as soon as it has the answer, so
    // a place must be free again before the answer leaves (it once was given back after it).
    let app = app(state(ServerConfig {
        planning_threads: 2,
        costly_in_flight: 4,
        ..Default::default()
    }));
    let body =
        json!({"scenario": "paper-n20", "planner": "convex", "uavs": start_uavs("paper-n20")});
    let clients: Vec<_> = (0..4)
        .map(|_| {
            let (app, b) = (app.clone(), body.clone());
            tokio::spawn(async move {
                let mut statuses = Vec::new();
                for _ in 0..40 {
                    statuses.push(post(&app, "/v1/plan", &b).await.status.as_u16());
                }
                statuses
            })
        })
        .collect();
    for c in clients {
        let statuses = c.await.unwrap();
        assert!(statuses.iter().all(|s| *s == 200), "{statuses:?}");
    }
}

// ---------------------------------------------------------------------------------------------
// 4. The swarm store's byte budget.

fn big_swarm(k: usize, n: usize) -> (String, Vec<UavState>, Vec<UavCommand>) {
    let id = format!("{k:064}");
    let uavs = (0..n)
        .map(|i| UavState {
            id: format!("{i:064}"),
            x: i as f64,
            y: 0.0,
            sensed: None,
            accuracy_m: None,
            holds: false,
        })
        .collect();
    let cmds = (0..n)
        .map(|i| UavCommand {
            id: format!("{i:064}"),
            speed: 0.0,
            heading: 0.0,
        })
        .collect();
    (id, uavs, cmds)
}

#[test]
fn the_swarm_store_is_bounded_in_bytes() {
    let budget = 8 << 20;
    let mut store = SwarmStore::with_byte_budget(1024, 512, budget);
    let rec = SwarmRecord {
        time_ms: 0,
        planner: "hover".into(),
        coverage_interest: 0.0,
        connected_fraction: 1.0,
        energy_j: 0.0,
        reward: 0.0,
    };
    for k in 0..200 {
        let (id, uavs, cmds) = big_swarm(k, 1000);
        let view = SwarmView {
            connected: vec![true; 1000],
            ..Default::default()
        };
        store.record_with_view(&id, "paper-n20", rec.clone(), uavs, cmds, view);
        assert!(store.bytes() <= budget, "{} > {budget}", store.bytes());
    }
    // Counted by hand: each UAV's report holds a 64-byte id (+16 allocator bytes) and the
    // report itself; its command another id and the command; positions, commands and the
    // connectivity flags per UAV: at least 2 x 80 + size_of(UavState) + size_of(UavCommand) + 1.
    let per_uav = 2 * 80 + std::mem::size_of::<UavState>() + std::mem::size_of::<UavCommand>() + 1;
    let per_swarm = 1000 * per_uav;
    assert!(per_swarm > 200_000);
    let kept = store.len();
    assert!(
        kept <= budget / per_swarm,
        "{kept} swarms of {per_swarm} B each in {budget} B"
    );
    assert!(kept >= budget / per_swarm / 2, "the budget is used: {kept}");
    assert_eq!(store.evicted() as usize, 200 - kept);
    // The most recent swarm is kept.
    assert!(store.get(&format!("{:064}", 199)).is_some());
}

#[tokio::test]
async fn the_swarm_store_size_is_exported_as_a_gauge() {
    let app = app(state(ServerConfig {
        swarm_store_bytes: 1 << 20,
        ..Default::default()
    }));
    let mut body = hover_body();
    body["swarm_id"] = json!("g1");
    assert_eq!(post(&app, "/v1/plan", &body).await.status, StatusCode::OK);
    let text = common::get(&app, "/metrics").await.text;
    let gauge = |name: &str| -> f64 {
        text.lines()
            .find_map(|l| l.strip_prefix(&format!("{name} ")))
            .unwrap_or_else(|| panic!("{name} missing"))
            .parse()
            .unwrap()
    };
    assert_eq!(gauge("skycover_swarm_store_budget_bytes"), (1 << 20) as f64);
    let b = gauge("skycover_swarm_store_bytes");
    // 20 UAVs with ids of 2-3 characters, their commands, 1 history record, links and flags.
    assert!(b > 20.0 * 100.0 && b < 64.0 * 1024.0, "{b}");
}

// ---------------------------------------------------------------------------------------------
// 5. merge --out compares resolved paths.

#[test]
fn merge_out_is_compared_after_canonicalisation() {
    let d = tmp("merge");
    std::fs::write(
        d.join("tiny.json"),
        r#"{"name": "tiny", "uav_count": 3, "episode_length": 3, "field": [{"x": 500, "y": 500, "sigma": 50, "beta": 1}]}"#,
    )
    .unwrap();
    for i in 0..2 {
        let o = Proc::new(BIN)
            .current_dir(&d)
            .args(["run", "tiny.json", "--planners", "hover", "--episodes", "2"])
            .args([
                "--shard",
                &format!("{i}/2"),
                "--out",
                &format!("shard/s{i}"),
            ])
            .env_remove("SLURM_ARRAY_TASK_ID")
            .env_remove("SLURM_ARRAY_TASK_COUNT")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    std::os::unix::fs::symlink(d.join("shard/s1"), d.join("link")).unwrap();
    std::fs::create_dir_all(d.join("other")).unwrap();
    let before = std::fs::read(d.join("shard/s1/results.json")).unwrap();
    let abs = d.join("shard/s1");
    for out in [
        "./shard/s1/",
        abs.to_str().unwrap(),
        "other/../shard/s1",
        "link",
    ] {
        let o = Proc::new(BIN)
            .current_dir(&d)
            .args(["merge", "shard/s0", "shard/s1", "--out", out])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "--out {out} overwrote a shard");
        assert!(err.contains("one of the shard directories"), "{out}: {err}");
    }
    assert_eq!(
        std::fs::read(d.join("shard/s1/results.json")).unwrap(),
        before
    );
    let o = Proc::new(BIN)
        .current_dir(&d)
        .args(["merge", "shard/s0", "./shard/s1/", "--out", "merged"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

// ---------------------------------------------------------------------------------------------
// 6. train --out.

fn tiny_train(dir: &Path, extra: &[&str]) -> std::process::Output {
    std::fs::write(
        dir.join("tiny.json"),
        r#"{"name": "tiny", "uav_count": 3, "episode_length": 5, "field": [{"x": 500, "y": 500, "sigma": 50, "beta": 1}]}"#,
    )
    .unwrap();
    Proc::new(BIN)
        .current_dir(dir)
        .args([
            "train",
            "tiny.json",
            "--episodes",
            "2",
            "--warmup-steps",
            "3",
        ])
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn train_out_may_not_be_a_file_of_its_own_run() {
    let d = tmp("train-out-run-file");
    std::fs::create_dir_all(d.join("run")).unwrap();
    // However spelled, and even with --force: the policy would overwrite the checkpoint.
    for (out, file) in [
        ("run/checkpoint.safetensors", "checkpoint.safetensors"),
        (
            "./run/../run/checkpoint.safetensors",
            "checkpoint.safetensors",
        ),
        ("run/summary.json", "summary.json"),
    ] {
        let o = tiny_train(&d, &["--out", out, "--run-dir", "run", "--force"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            !o.status.success() && err.contains(&format!("the run's own {file}")),
            "{out}: {err}"
        );
        assert!(!d.join("run").join(file).exists(), "{out} was written");
    }
    // Through a symbolic link to the run directory too.
    std::os::unix::fs::symlink(d.join("run"), d.join("alias")).unwrap();
    let o = tiny_train(
        &d,
        &["--out", "alias/checkpoint.safetensors", "--run-dir", "run"],
    );
    assert!(
        !o.status.success(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // A policy beside the run is fine.
    let o = tiny_train(&d, &["--out", "run/policy.safetensors", "--run-dir", "run"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(d.join("run/policy.safetensors").is_file());
    assert!(d.join("run/checkpoint.safetensors").is_file());
}

#[test]
fn train_out_never_replaces_devices_fifos_symlinks_or_existing_policies() {
    let d = tmp("train-out");
    // The default output is outside the bundled policies/ folder.
    let o = tiny_train(&d, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(d.join("runs/train/tiny.safetensors").is_file());
    assert!(!d.join("policies").exists());
    // Run again: the policy is there, so nothing is written without --force.
    let before = std::fs::read(d.join("runs/train/tiny.safetensors")).unwrap();
    let o = tiny_train(&d, &["--seed", "9"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("--force"), "{err}");
    assert_eq!(
        std::fs::read(d.join("runs/train/tiny.safetensors")).unwrap(),
        before
    );
    let o = tiny_train(&d, &["--seed", "9", "--force"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_ne!(
        std::fs::read(d.join("runs/train/tiny.safetensors")).unwrap(),
        before
    );
    // A FIFO, a symlink and a character device are never written over, even with --force.
    mkfifo(&d.join("fifo.safetensors"));
    std::fs::write(d.join("target.txt"), "keep").unwrap();
    std::os::unix::fs::symlink(d.join("target.txt"), d.join("link.safetensors")).unwrap();
    for (out, kind) in [
        ("fifo.safetensors", "FIFO"),
        ("link.safetensors", "symbolic link"),
        ("/dev/null", "character device"),
    ] {
        let run_dir = d.join(format!("{}.train", out.replace('/', "_")));
        let o = tiny_train(
            &d,
            &[
                "--out",
                out,
                "--run-dir",
                run_dir.to_str().unwrap(),
                "--force",
            ],
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{out} was written");
        assert!(err.contains(kind), "{out}: {err}");
    }
    let ft = std::fs::symlink_metadata(d.join("fifo.safetensors"))
        .unwrap()
        .file_type();
    assert!(std::os::unix::fs::FileTypeExt::is_fifo(&ft));
    assert!(std::fs::symlink_metadata(d.join("link.safetensors"))
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(
        std::fs::read_to_string(d.join("target.txt")).unwrap(),
        "keep"
    );
}

// ---------------------------------------------------------------------------------------------
// 7. Geometry that overflows.

#[test]
fn a_huge_no_fly_zone_far_away_contains_the_area_like_a_smaller_one() {
    for scale in [1e100, 1e200, 1e300] {
        let text = format!(
            r#"{{"uav_count": 2, "field": [{{"x": 500, "y": 500, "sigma": 50, "beta": 1}}],
                "no_fly_zones": [{{"x": {scale:e}, "y": 0, "radius": {:e}}}]}}"#,
            scale * 1.5
        );
        let e = Scenario::from_json(&text, "far.json").unwrap_err();
        assert!(
            e.message.contains("inside no_fly_zones[0]"),
            "{scale:e}: {e}"
        );
        let z = skycover::model::scenario::NoFlyZone {
            x: scale,
            y: 0.0,
            radius: scale * 1.5,
        };
        assert!(
            z.contains(skycover::model::field::Vec2::new(500.0, 500.0)),
            "{scale:e}"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// 8. Error bodies.

#[tokio::test]
async fn error_bodies_quote_at_most_a_few_dozen_characters() {
    let app = app(state(ServerConfig::default()));
    let long = "k".repeat(1 << 20);
    let mut cases = Vec::new();
    let mut unknown = hover_body();
    unknown[&long] = json!(1);
    cases.push(unknown);
    let mut inline_key = hover_body();
    inline_key["scenario"] = json!({"uav_count": 20, "field": [{"x": 1, "y": 1, "sigma": 1, "beta": 1}], long.clone(): 1});
    cases.push(inline_key);
    let mut planner = hover_body();
    planner["planner"] = json!(long);
    cases.push(planner);
    let mut scenario = hover_body();
    scenario["scenario"] = json!(long);
    cases.push(scenario);
    let mut swarm = hover_body();
    swarm["swarm_id"] = json!(long);
    cases.push(swarm);
    let mut id = hover_body();
    id["uavs"][0]["id"] = json!(long);
    cases.push(id);
    let mut kind = hover_body();
    kind["uavs"][0]["x"] = json!(long);
    cases.push(kind);
    for (k, body) in cases.iter().enumerate() {
        let r = post(&app, "/v1/plan", body).await;
        assert!(r.status.is_client_error(), "case {k}: {}", r.status);
        assert!(
            r.text.len() < 4096,
            "case {k}: a {} byte error body",
            r.text.len()
        );
        assert!(
            r.text.contains("characters)"),
            "case {k} says how long: {}",
            r.text
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn protocol_errors_have_json_bodies() {
    let (addr, stop) = serve(ServerConfig::default()).await;
    let long_uri = format!("GET /{} HTTP/1.1\r\nHost: x\r\n\r\n", "a".repeat(70_000));
    let big_headers = format!(
        "GET /healthz HTTP/1.1\r\nHost: x\r\n{}\r\n",
        (0..2000)
            .map(|i| format!("x-h{i}: {}\r\n", "v".repeat(300)))
            .collect::<String>()
    );
    let framing =
        "POST /v1/plan HTTP/1.1\r\nHost: x\r\nContent-Length: 5\r\nContent-Length: 7\r\n\r\n{}"
            .to_string();
    for (req, status, code) in [
        (long_uri, 414, "uri_too_long"),
        (big_headers, 431, "headers_too_large"),
        (framing, 400, "bad_request"),
    ] {
        let r = tokio::task::spawn_blocking(move || {
            raw(addr, req.as_bytes(), false, Duration::from_secs(5))
        })
        .await
        .unwrap();
        assert_eq!(status_of(&r), status, "{r}");
        assert!(
            r.to_ascii_lowercase()
                .contains("content-type: application/json"),
            "{r}"
        );
        assert_eq!(body_of(&r)["error"]["code"], code);
    }
    let _ = stop.send(());
}

// ---------------------------------------------------------------------------------------------
// 9. Smaller inconsistencies.

#[tokio::test]
async fn duplicate_keys_inside_an_inline_scenario_are_refused() {
    let app = app(state(ServerConfig::default()));
    let body = r#"{"planner": "hover", "uavs": [{"id": "a", "x": 1, "y": 1}],
        "scenario": {"uav_count": 1, "r_c": 100, "r_c": 200, "field": [{"x": 1, "y": 1, "sigma": 1, "beta": 1}]}}"#;
    let r = post_raw(&app, "/v1/plan", body).await;
    assert_eq!(r.status, StatusCode::UNPROCESSABLE_ENTITY, "{}", r.text);
    assert!(r.text.contains("duplicate field `r_c`"), "{}", r.text);
    // Nested objects too.
    let body = r#"{"planner": "hover", "uavs": [{"id": "a", "x": 1, "y": 1}],
        "scenario": {"uav_count": 1, "area": {"width": 100, "width": 200, "height": 100}, "field": [{"x": 1, "y": 1, "sigma": 1, "beta": 1}]}}"#;
    let r = post_raw(&app, "/v1/plan", body).await;
    assert_eq!(r.status, StatusCode::UNPROCESSABLE_ENTITY, "{}", r.text);
    assert!(r.text.contains("duplicate field `width`"), "{}", r.text);
}

#[tokio::test]
async fn a_gzip_encoded_body_is_refused_not_ignored() {
    let app = app(state(ServerConfig::default()));
    let req = axum::http::Request::builder()
        .method("POST")
        .uri("/v1/plan")
        .header("content-type", "application/json")
        .header("content-encoding", "gzip")
        .body(axum::body::Body::from(hover_body().to_string()))
        .unwrap();
    let resp = tower::ServiceExt::oneshot(app, req).await.unwrap();
    assert_eq!(resp.status(), StatusCode::UNSUPPORTED_MEDIA_TYPE);
    let bytes = axum::body::to_bytes(resp.into_body(), 1 << 20)
        .await
        .unwrap();
    let v: Value = serde_json::from_slice(&bytes).unwrap();
    assert_eq!(v["error"]["code"], "unsupported_content_encoding");
}

#[test]
fn a_directory_device_or_fifo_given_as_a_scenario_is_named_and_never_read() {
    let d = tmp("scenario-kinds");
    std::fs::create_dir_all(d.join("scenarios")).unwrap();
    mkfifo(&d.join("pipe.json"));
    for (arg, kind) in [
        ("scenarios", "a directory"),
        ("/dev/zero", "a character device"),
        ("pipe.json", "a FIFO"),
    ] {
        let mut child = Proc::new(BIN)
            .current_dir(&d)
            .args(["scenario", arg])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let t = Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s;
            }
            if t.elapsed() > Duration::from_secs(20) {
                let _ = child.kill();
                panic!("`skycover scenario {arg}` hung");
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let mut err = String::new();
        child
            .stderr
            .take()
            .unwrap()
            .read_to_string(&mut err)
            .unwrap();
        assert!(!status.success(), "{arg}");
        assert!(err.contains(kind), "{arg}: {err}");
        assert!(!err.contains("no such file"), "{arg}: {err}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_half_closed_client_still_gets_its_response() {
    let (addr, stop) = serve(ServerConfig::default()).await;
    let body = hover_body().to_string();
    let r = tokio::task::spawn_blocking(move || {
        raw(
            addr,
            &post_request("/v1/plan", &body),
            true,
            Duration::from_secs(5),
        )
    })
    .await
    .unwrap();
    assert_eq!(status_of(&r), 200, "{r}");
    assert!(body_of(&r)["commands"].is_array());
    let _ = stop.send(());
}
