//! The Redis swarm store against a real `redis-server` (docs/swarm-store.md): two service
//! instances sharing one Redis, a restarted instance, the cap, the TTL and eviction, and Redis
//! stopped and started again under a running instance.
//!
//! Redis: the server `SKYCOVER_TEST_REDIS` names (`redis://HOST:PORT`, as `.ci/run` starts one),
//! each test in a database of its own, flushed first; otherwise each test starts a private
//! `redis-server` (Debian's `redis-server` package) on a free port. The stop-and-start test
//! always runs its own. Without `redis-server` (and no `SKYCOVER_TEST_REDIS`) these tests say
//! so on the terminal and pass, or fail with `SKYCOVER_REQUIRE_TOOLS=1` ([`common::outside_tool`]).

use crate::common;

use common::{get, post, start_uavs};
use serde_json::{json, Value};
use skycover::server::store::{
    history_key, swarm_key, SwarmStoreSpec, BYTES_KEY, EVICTED_KEY, INDEX_KEY, SIZES_KEY,
};
use skycover::server::{app, load_catalog, AppState, Catalog, ServerConfig};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// How to get `redis-server`, for the line a skipped test prints.
const REDIS_INSTALL: &str =
    "`apt-get update && apt-get install -y --no-install-recommends redis-server`, or name a running server in SKYCOVER_TEST_REDIS=redis://HOST:PORT";

/// Whether a private `redis-server` can be started here (see [`common::outside_tool`]).
fn redis_server_here(check: &str) -> bool {
    common::outside_tool(
        common::runs("redis-server", &["--version"]),
        "redis-server",
        REDIS_INSTALL,
        check,
    )
}

fn catalog() -> Catalog {
    load_catalog(None, None).expect("bundled catalog")
}

/// A `redis-server` this test owns, killed when dropped.
struct PrivateRedis {
    child: Option<Child>,
    port: u16,
}

impl PrivateRedis {
    fn start_on(port: u16) -> PrivateRedis {
        let child = Command::new("redis-server")
            .args(["--port", &port.to_string(), "--bind", "127.0.0.1"])
            .args(["--save", "", "--appendonly", "no"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start redis-server ({e}): {REDIS_INSTALL}"));
        let r = PrivateRedis {
            child: Some(child),
            port,
        };
        // Up when it answers PING (bounded: 10 s).
        for _ in 0..200 {
            let up = redis::Client::open(r.url(0))
                .and_then(|c| c.get_connection())
                .and_then(|mut c| redis::cmd("PING").query::<String>(&mut c));
            if up.is_ok() {
                return r;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        panic!("redis-server on port {port} did not answer PING within 10 s");
    }

    fn start() -> PrivateRedis {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        Self::start_on(port)
    }

    fn url(&self, db: u32) -> String {
        format!("redis://127.0.0.1:{}/{db}", self.port)
    }

    fn stop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

impl Drop for PrivateRedis {
    fn drop(&mut self) {
        self.stop();
    }
}

/// A Redis database for one test: on the shared server, or a private server.
struct TestRedis {
    url: String,
    _private: Option<PrivateRedis>,
}

/// Database `db` of the shared server (flushed), or a private server; None when skipped.
fn redis_db(db: u32) -> Option<TestRedis> {
    match std::env::var("SKYCOVER_TEST_REDIS") {
        Ok(base) if !base.is_empty() => {
            let url = format!("{}/{db}", base.trim_end_matches('/'));
            let mut c = redis::Client::open(url.as_str())
                .and_then(|c| c.get_connection())
                .unwrap_or_else(|e| panic!("SKYCOVER_TEST_REDIS={base} does not answer: {e}"));
            redis::cmd("FLUSHDB").query::<()>(&mut c).unwrap();
            Some(TestRedis {
                url,
                _private: None,
            })
        }
        _ if !redis_server_here("a Redis swarm-store test") => None,
        _ => {
            let p = PrivateRedis::start();
            Some(TestRedis {
                url: p.url(db),
                _private: Some(p),
            })
        }
    }
}

fn redis_config(url: &str) -> ServerConfig {
    ServerConfig {
        swarm_store: SwarmStoreSpec::parse(url).unwrap(),
        ..Default::default()
    }
}

fn instance(config: ServerConfig) -> axum::Router {
    app(AppState::with_catalog(config, catalog()))
}

fn plan_body(swarm: &str, planner: &str, uavs: &[Value]) -> Value {
    json!({"swarm_id": swarm, "scenario": "paper-n20", "planner": planner, "uavs": uavs})
}

async fn plan(app: &axum::Router, swarm: &str, planner: &str, uavs: &[Value]) -> Value {
    let r = post(app, "/v1/plan", &plan_body(swarm, planner, uavs)).await;
    assert_eq!(r.status, 200, "{}", r.text);
    r.json()
}

fn ids(list: &Value) -> Vec<String> {
    list["swarms"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["swarm_id"].as_str().unwrap().to_string())
        .collect()
}

async fn connection(url: &str) -> redis::aio::MultiplexedConnection {
    redis::Client::open(url)
        .unwrap()
        .get_multiplexed_async_connection()
        .await
        .unwrap()
}

async fn exists(url: &str, key: &str) -> bool {
    let n: u32 = redis::cmd("EXISTS")
        .arg(key)
        .query_async(&mut connection(url).await)
        .await
        .unwrap();
    n == 1
}

fn metric(text: &str, name: &str) -> Option<f64> {
    text.lines()
        .find(|l| l.split_whitespace().next() == Some(name))
        .map(|l| l.split_whitespace().nth(1).unwrap().parse().unwrap())
}

#[tokio::test]
async fn two_instances_sharing_redis_see_one_history_and_it_survives_a_restart() {
    let Some(redis) = redis_db(1) else { return };
    let a = instance(redis_config(&redis.url));
    let b = instance(redis_config(&redis.url));
    let uavs = start_uavs("paper-n20");
    // Five calls alternating between the instances, the planner telling them apart.
    let calls = [
        (&a, "hover"),
        (&b, "lloyd"),
        (&a, "hover"),
        (&b, "lloyd"),
        (&a, "hover"),
    ];
    for (app, planner) in calls {
        plan(app, "shared", planner, &uavs).await;
    }
    let ma = get(&a, "/v1/swarms/shared/metrics").await;
    let mb = get(&b, "/v1/swarms/shared/metrics").await;
    assert_eq!(ma.status, 200, "{}", ma.text);
    assert_eq!(ma.json(), mb.json(), "both instances read one history");
    let m = ma.json();
    assert_eq!(m["calls"], 5);
    let planners: Vec<&str> = m["history"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["planner"].as_str().unwrap())
        .collect();
    assert_eq!(planners, ["hover", "lloyd", "hover", "lloyd", "hover"]);
    assert_eq!(m["last_positions"], Value::Array(uavs.clone()));
    let sa = get(&a, "/v1/swarms/shared/state").await;
    assert_eq!(sa.status, 200, "{}", sa.text);
    assert_eq!(sa.json(), get(&b, "/v1/swarms/shared/state").await.json());
    assert_eq!(sa.json()["positions"].as_array().unwrap().len(), 20);
    // The position tracks travel with the stored state: one per UAV, read by the other replica.
    assert_eq!(sa.json()["tracks"].as_array().unwrap().len(), 20);
    assert_eq!(get(&b, "/v1/swarms").await.json()["swarms"][0]["calls"], 5);

    // The memory is shared too: UAVs reported to one instance and missing from the next call
    // on the other are planned around where hover left them (their reported positions).
    plan(&a, "mem", "hover", &uavs).await;
    let resp = plan(&b, "mem", "hover", &uavs[..18]).await;
    let missing = resp["missing"].as_array().unwrap();
    assert_eq!(missing.len(), 2, "{resp}");
    for (m, u) in missing.iter().zip(&uavs[18..]) {
        assert_eq!(m["id"], u["id"]);
        assert_eq!(m["calls"], 1);
        assert!((m["x"].as_f64().unwrap() - u["x"].as_f64().unwrap()).abs() < 1e-9);
        assert!((m["y"].as_f64().unwrap() - u["y"].as_f64().unwrap()).abs() < 1e-9);
    }

    // A restarted instance (a new process state on the same Redis) still serves the history.
    drop(a);
    let a2 = instance(redis_config(&redis.url));
    assert_eq!(get(&a2, "/v1/swarms/shared/metrics").await.json(), m);
    let ready = get(&a2, "/readyz").await;
    assert_eq!(ready.status, 200);
    common::conforms("GET", "/readyz", &ready);
    assert_eq!(
        ready.json()["swarm_store"],
        json!({"backend": "redis", "state": "up"})
    );
}

#[tokio::test]
async fn the_history_cap_and_the_swarm_bound_hold_in_redis() {
    let Some(redis) = redis_db(2) else { return };
    let config = ServerConfig {
        max_swarms: 3,
        swarm_history: 4,
        ..redis_config(&redis.url)
    };
    let app = instance(config);
    let uavs = start_uavs("paper-n20");
    for _ in 0..6 {
        plan(&app, "x", "hover", &uavs).await;
    }
    let m = get(&app, "/v1/swarms/x/metrics").await.json();
    assert_eq!(m["calls"], 6);
    assert_eq!(m["history"].as_array().unwrap().len(), 4);
    let len: usize = redis::cmd("LLEN")
        .arg(history_key("x"))
        .query_async(&mut connection(&redis.url).await)
        .await
        .unwrap();
    assert_eq!(len, 4, "the list itself is trimmed");

    // A fourth swarm evicts the least recently used (x); then a is used again, so d evicts b.
    for s in ["a", "b", "c"] {
        plan(&app, s, "hover", &uavs).await;
    }
    let list = get(&app, "/v1/swarms").await.json();
    assert_eq!(ids(&list), ["c", "b", "a"]);
    assert_eq!(list["evicted"], 1);
    assert_eq!(
        (list["max_swarms"].as_u64(), list["history_len"].as_u64()),
        (Some(3), Some(4))
    );
    assert_eq!(get(&app, "/v1/swarms/x/metrics").await.status, 404);
    assert!(!exists(&redis.url, &swarm_key("x")).await);
    assert!(!exists(&redis.url, &history_key("x")).await);
    plan(&app, "a", "hover", &uavs).await;
    plan(&app, "d", "hover", &uavs).await;
    let list = get(&app, "/v1/swarms").await.json();
    assert_eq!(ids(&list), ["d", "a", "c"]);
    assert_eq!(list["evicted"], 2);
    assert_eq!(get(&app, "/v1/swarms/b/state").await.status, 404);
    let metrics = get(&app, "/metrics").await.text;
    assert_eq!(metric(&metrics, "skycover_swarms_tracked"), Some(3.0));
    assert_eq!(metric(&metrics, "skycover_swarms_evicted_total"), Some(2.0));
    let index: usize = redis::cmd("ZCARD")
        .arg(INDEX_KEY)
        .query_async(&mut connection(&redis.url).await)
        .await
        .unwrap();
    assert_eq!(index, 3);
    let evicted: u64 = redis::cmd("GET")
        .arg(EVICTED_KEY)
        .query_async(&mut connection(&redis.url).await)
        .await
        .unwrap();
    assert_eq!(evicted, 2);
}

#[tokio::test]
async fn abandoned_swarms_expire_after_the_ttl() {
    let Some(redis) = redis_db(3) else { return };
    let config = ServerConfig {
        swarm_store_ttl: Duration::from_secs(1),
        ..redis_config(&redis.url)
    };
    let app = instance(config);
    plan(&app, "brief", "hover", &start_uavs("paper-n20")).await;
    let mut conn = connection(&redis.url).await;
    for key in [swarm_key("brief"), history_key("brief")] {
        let pttl: i64 = redis::cmd("PTTL")
            .arg(&key)
            .query_async(&mut conn)
            .await
            .unwrap();
        assert!(
            pttl > 0 && pttl <= 1000,
            "{key}: PTTL {pttl} ms, want (0, 1000]"
        );
    }
    assert_eq!(get(&app, "/v1/swarms/brief/metrics").await.status, 200);
    tokio::time::sleep(Duration::from_millis(1300)).await;
    let r = get(&app, "/v1/swarms/brief/metrics").await;
    assert_eq!(r.status, 404, "{}", r.text);
    assert_eq!(get(&app, "/v1/swarms/brief/state").await.status, 404);
    assert_eq!(
        ids(&get(&app, "/v1/swarms").await.json()),
        Vec::<String>::new()
    );
    let metrics = get(&app, "/metrics").await.text;
    assert_eq!(metric(&metrics, "skycover_swarms_tracked"), Some(0.0));
}

#[tokio::test]
async fn with_redis_stopped_plans_answer_and_the_store_says_so_until_it_is_back() {
    if !redis_server_here("the Redis stop-and-start test") {
        return;
    }
    let mut redis = PrivateRedis::start();
    let url = redis.url(0);
    let app = instance(redis_config(&url));
    let uavs = start_uavs("paper-n20");
    plan(&app, "s", "hover", &uavs).await;
    assert_eq!(get(&app, "/v1/swarms/s/metrics").await.json()["calls"], 1);
    let failures = |t: &str| metric(t, "skycover_swarm_store_write_failures_total").unwrap();
    let before = failures(&get(&app, "/metrics").await.text);

    redis.stop();
    for _ in 0..3 {
        plan(&app, "s", "hover", &uavs).await;
    }
    let ready = get(&app, "/readyz").await;
    assert_eq!(
        ready.status, 200,
        "planning still answers: the service stays ready"
    );
    common::conforms("GET", "/readyz", &ready);
    let store = &ready.json()["swarm_store"];
    assert_eq!(store["state"], "unavailable", "{store}");
    assert!(
        store["error"].as_str().unwrap().contains("Redis"),
        "{store}"
    );
    let metrics = get(&app, "/metrics").await.text;
    assert_eq!(metric(&metrics, "skycover_swarm_store_up"), Some(0.0));
    // Other tests of this binary share the counter; this one's three failed writes are in it.
    assert!(failures(&metrics) >= before + 3.0, "{metrics}");
    assert_eq!(metric(&metrics, "skycover_swarms_tracked"), None);
    for uri in ["/v1/swarms", "/v1/swarms/s/metrics", "/v1/swarms/s/state"] {
        let r = get(&app, uri).await;
        assert_eq!(r.status, 503, "{uri}: {}", r.text);
        assert_eq!(
            r.json()["error"]["code"],
            "swarm_store_unavailable",
            "{uri}"
        );
        common::conforms("GET", uri.replace("/s/", "/{id}/").as_str(), &r);
    }

    // Back (empty: it kept nothing): recording resumes within a few calls.
    let _redis = PrivateRedis::start_on(redis.port);
    let mut recorded = false;
    for _ in 0..50 {
        plan(&app, "s", "hover", &uavs).await;
        if get(&app, "/v1/swarms/s/metrics").await.status == 200 {
            recorded = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert!(recorded, "recording did not resume within 50 calls");
    assert_eq!(
        get(&app, "/readyz").await.json()["swarm_store"]["state"],
        "up"
    );
    let metrics = get(&app, "/metrics").await.text;
    assert_eq!(metric(&metrics, "skycover_swarm_store_up"), Some(1.0));
    assert_eq!(metric(&metrics, "skycover_swarms_tracked"), Some(1.0));
}

/// A replica idle while Redis restarts answers its first read (its dead connection is noticed
/// and the read tried again on a new one), not 503.
#[tokio::test]
async fn an_idle_replica_answers_its_first_read_after_redis_restarts() {
    if !redis_server_here("the Redis restart test") {
        return;
    }
    let mut redis = PrivateRedis::start();
    let url = redis.url(0);
    let (writer, idle) = (instance(redis_config(&url)), instance(redis_config(&url)));
    let uavs = start_uavs("paper-n20");
    plan(&writer, "s", "hover", &uavs).await;
    assert_eq!(get(&idle, "/v1/swarms/s/metrics").await.status, 200);

    redis.stop();
    let _redis = PrivateRedis::start_on(redis.port);
    // The writer's first call after the restart records again (Redis came back empty).
    plan(&writer, "s", "hover", &uavs).await;
    let r = get(&writer, "/v1/swarms/s/metrics").await;
    assert_eq!(r.status, 200, "writer: {}", r.text);
    let r = get(&idle, "/v1/swarms/s/metrics").await;
    assert_eq!(r.status, 200, "the idle replica's first read: {}", r.text);
    assert_eq!(r.json()["calls"], 1);
}

#[test]
fn a_store_that_is_neither_memory_nor_redis_is_refused_with_what_is_accepted() {
    assert_eq!(SwarmStoreSpec::parse("memory"), Ok(SwarmStoreSpec::Memory));
    let e = SwarmStoreSpec::parse("postgres://db").unwrap_err();
    assert!(e.contains("`memory` or a Redis URL"), "{e}");
    assert!(matches!(
        SwarmStoreSpec::parse("redis://127.0.0.1:6379/2"),
        Ok(SwarmStoreSpec::Redis(_))
    ));
}

/// A blind swarm's field belief goes through Redis with the rest of its memory: a second
/// instance continues the belief the first started, and serves it.
#[tokio::test]
async fn a_blind_swarms_belief_is_shared_through_redis() {
    let Some(redis) = redis_db(6) else { return };
    let a = instance(redis_config(&redis.url));
    let b = instance(redis_config(&redis.url));
    let mut scenario =
        serde_json::to_value(skycover::model::scenario::Scenario::embedded_default().to_file())
            .unwrap();
    scenario["name"] = json!("blind-n20");
    scenario["field_knowledge"] = json!("sensed");
    let uavs: Vec<Value> = start_uavs("paper-n20")
        .into_iter()
        .map(|mut u| {
            u["sensed"] = json!(0.8);
            u
        })
        .collect();
    let body = json!({"swarm_id": "blind", "scenario": scenario, "planner": "lloyd", "uavs": uavs});
    let first = post(&a, "/v1/plan", &body).await;
    assert_eq!(first.status, 200, "{}", first.text);
    assert_eq!(first.json()["field"]["remembered"], false);
    let second = post(&b, "/v1/plan", &body).await;
    assert_eq!(second.status, 200, "{}", second.text);
    let f = &second.json()["field"];
    assert_eq!(
        (f["remembered"].as_bool(), f["periods"].as_u64()),
        (Some(true), Some(2))
    );
    let served = get(&a, "/v1/swarms/blind/field").await;
    assert_eq!(served.status, 200, "{}", served.text);
    assert_eq!(served.json()["observations"], 40);
}

/// `MEMORY USAGE` of a swarm's hash and history in Redis (0 for keys that are gone).
async fn redis_bytes(url: &str, id: &str) -> u64 {
    let mut conn = connection(url).await;
    let mut sum = 0;
    for key in [swarm_key(id), history_key(id)] {
        let b: Option<u64> = redis::cmd("MEMORY")
            .arg("USAGE")
            .arg(&key)
            .arg("SAMPLES")
            .arg(0)
            .query_async(&mut conn)
            .await
            .unwrap();
        sum += b.unwrap_or(0);
    }
    sum
}

/// What the index, the per-swarm sizes and the total say, and which swarms' hashes exist.
async fn accounting(url: &str) -> (Vec<String>, u64, u64, Vec<String>) {
    let mut conn = connection(url).await;
    let index: Vec<String> = redis::cmd("ZRANGE")
        .arg(INDEX_KEY)
        .arg(0)
        .arg(-1)
        .query_async(&mut conn)
        .await
        .unwrap();
    let sizes: Vec<u64> = redis::cmd("HVALS")
        .arg(SIZES_KEY)
        .query_async(&mut conn)
        .await
        .unwrap();
    let total: Option<u64> = redis::cmd("GET")
        .arg(BYTES_KEY)
        .query_async(&mut conn)
        .await
        .unwrap();
    let mut hashes: Vec<String> = redis::cmd("KEYS")
        .arg(swarm_key("*"))
        .query_async(&mut conn)
        .await
        .unwrap();
    hashes.sort();
    (index, sizes.iter().sum(), total.unwrap_or(0), hashes)
}

/// The Redis store keeps its own byte budget: its estimate of a swarm is within a factor of
/// 1.5 of what Redis reports (`MEMORY USAGE`), the total stays within the budget as swarms are
/// added, the least recently used swarms go first, and the index, the sizes and the total
/// agree with the keys that exist.
#[tokio::test]
async fn the_byte_budget_holds_in_redis_and_the_estimate_follows_memory_usage() {
    let Some(redis) = redis_db(7) else { return };
    let uavs = start_uavs("paper-n20");
    let probe = instance(redis_config(&redis.url));
    for _ in 0..5 {
        plan(&probe, "probe", "hover", &uavs).await;
    }
    let (_, estimate, total, _) = accounting(&redis.url).await;
    assert_eq!(estimate, total);
    let measured = redis_bytes(&redis.url, "probe").await;
    let ratio = estimate as f64 / measured as f64;
    assert!(
        (1.0 / 1.5..=1.5).contains(&ratio),
        "estimate {estimate} B against MEMORY USAGE {measured} B"
    );

    // A budget of about four such swarms: ten swarms keep the four most recent.
    let budget = (4.5 * estimate as f64) as usize;
    let app = instance(ServerConfig {
        swarm_store_bytes: budget,
        ..redis_config(&redis.url)
    });
    let names: Vec<String> = (0..10).map(|i| format!("s{i}")).collect();
    for name in &names {
        for _ in 0..5 {
            plan(&app, name, "hover", &uavs).await;
        }
        let (index, sizes, total, hashes) = accounting(&redis.url).await;
        assert!(total as usize <= budget, "{total} B held, budget {budget}");
        assert_eq!(sizes, total, "the total is the sum of the swarms' sizes");
        let mut sorted = index.clone();
        sorted.sort();
        let keys: Vec<String> = sorted.iter().map(|id| swarm_key(id)).collect();
        assert_eq!(keys, hashes, "the index lists exactly the swarms held");
    }
    let list = get(&app, "/v1/swarms").await.json();
    assert_eq!(ids(&list), ["s9", "s8", "s7", "s6"]);
    assert_eq!(list["evicted"], 7, "the probe and s0..s5");
    let measured: u64 = {
        let mut sum = 0;
        for id in ["s6", "s7", "s8", "s9"] {
            sum += redis_bytes(&redis.url, id).await;
        }
        sum
    };
    assert!(
        measured as f64 <= 1.5 * budget as f64,
        "Redis holds {measured} B for a budget of {budget}"
    );
    let metrics = get(&app, "/metrics").await.text;
    let (_, _, total, _) = accounting(&redis.url).await;
    assert_eq!(
        metric(&metrics, "skycover_swarm_store_bytes"),
        Some(total as f64)
    );
    assert_eq!(
        metric(&metrics, "skycover_swarm_store_budget_bytes"),
        Some(budget as f64)
    );
}

/// Swarms whose keys Redis dropped by itself (under its own `maxmemory`, or a key deleted by
/// hand) leave the index, the list and the byte total at the next listing.
#[tokio::test]
async fn swarms_whose_keys_redis_dropped_leave_the_index() {
    let Some(redis) = redis_db(8) else { return };
    let app = instance(redis_config(&redis.url));
    let uavs = start_uavs("paper-n20");
    for s in ["a", "b", "c"] {
        plan(&app, s, "hover", &uavs).await;
    }
    let mut conn = connection(&redis.url).await;
    let b_bytes: u64 = redis::cmd("HGET")
        .arg(SIZES_KEY)
        .arg("b")
        .query_async(&mut conn)
        .await
        .unwrap();
    let (_, _, before, _) = accounting(&redis.url).await;
    let _: () = redis::cmd("DEL")
        .arg(swarm_key("b"))
        .arg(history_key("b"))
        .query_async(&mut conn)
        .await
        .unwrap();
    assert_eq!(ids(&get(&app, "/v1/swarms").await.json()), ["c", "a"]);
    let (mut index, sizes, total, _) = accounting(&redis.url).await;
    index.sort();
    assert_eq!(index, ["a", "c"]);
    assert_eq!((sizes, total), (before - b_bytes, before - b_bytes));
    let metrics = get(&app, "/metrics").await.text;
    assert_eq!(metric(&metrics, "skycover_swarms_tracked"), Some(2.0));
}

/// Redis that answers reads but refuses writes (full, with `noeviction`): plans still answer,
/// each refused write is counted, `/metrics` says the store is degraded, and recording resumes
/// once Redis takes writes again.
#[tokio::test]
async fn a_redis_that_refuses_writes_is_reported_degraded() {
    if !redis_server_here("the Redis refused-writes test") {
        return;
    }
    let redis = PrivateRedis::start();
    let url = redis.url(0);
    let app = instance(redis_config(&url));
    let uavs = start_uavs("paper-n20");
    plan(&app, "s", "hover", &uavs).await;
    let failures = |t: &str| metric(t, "skycover_swarm_store_write_failures_total").unwrap();
    let metrics = get(&app, "/metrics").await.text;
    assert_eq!(metric(&metrics, "skycover_swarm_store_degraded"), Some(0.0));
    let before = failures(&metrics);

    let mut conn = connection(&url).await;
    let set = |k: &'static str, v: &'static str| {
        let mut c = redis::cmd("CONFIG");
        c.arg("SET").arg(k).arg(v);
        c
    };
    let _: () = set("maxmemory-policy", "noeviction")
        .query_async(&mut conn)
        .await
        .unwrap();
    let _: () = set("maxmemory", "1").query_async(&mut conn).await.unwrap();
    for _ in 0..3 {
        plan(&app, "s", "hover", &uavs).await;
    }
    let metrics = get(&app, "/metrics").await.text;
    assert_eq!(metric(&metrics, "skycover_swarm_store_up"), Some(1.0));
    assert_eq!(metric(&metrics, "skycover_swarm_store_degraded"), Some(1.0));
    assert!(failures(&metrics) >= before + 3.0, "{metrics}");
    assert_eq!(get(&app, "/v1/swarms/s/metrics").await.json()["calls"], 1);

    let _: () = set("maxmemory", "0").query_async(&mut conn).await.unwrap();
    plan(&app, "s", "hover", &uavs).await;
    let metrics = get(&app, "/metrics").await.text;
    assert_eq!(metric(&metrics, "skycover_swarm_store_degraded"), Some(0.0));
    assert_eq!(get(&app, "/v1/swarms/s/metrics").await.json()["calls"], 2);
}
