//! The swarm store behind `/v1/swarms/...`, the dashboard, the per-swarm gauges and the
//! missing-UAV memory of `POST /v1/plan`: one interface ([`SwarmBackend`]) with two back ends.
//!
//! - [`MemoryBackend`]: the process's own [`SwarmStore`] (the default; limits as documented
//!   there). Replicas each see their own swarms; a restart forgets them.
//! - [`RedisBackend`]: the same records in Redis, so every replica sees every swarm and the
//!   history outlives restarts. Per swarm a hash (scenario, calls, last view, memory) and a list
//!   of at most `swarm_history` records, both with a TTL; an index (sorted set by last use) and
//!   a byte estimate per swarm bound the swarms to `max_swarms` and `byte_budget`, the least
//!   recently used deleted first. A plan call's write is one atomic script (one round trip),
//!   bounded by a short timeout and never failing the call; failed writes are counted and mark
//!   the store degraded. docs/swarm-store.md has the layout and the failure rules.

use super::handlers::{SwarmList, SwarmSummary};
use super::swarms::{SwarmRecord, SwarmStore, SwarmView, TrackView, MAX_LINKS, MAX_ZONES};
use crate::api::{SwarmMemory, UavCommand, UavState};
use crate::model::belief::FieldBelief;
use crate::model::field::Vec2;
use crate::model::scenario::NoFlyZone;
use crate::model::swarm::Command;
use redis::aio::{ConnectionManager, ConnectionManagerConfig};
use serde::{Deserialize, Serialize};
use std::future::Future;
use std::pin::Pin;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// Where the swarm store lives (`serve --swarm-store`, `SKYCOVER_SWARM_STORE`).
#[derive(Debug, Clone, PartialEq, Default)]
pub enum SwarmStoreSpec {
    /// In the process (the default).
    #[default]
    Memory,
    /// In Redis at this URL (`redis://HOST:PORT/DB`), checked by [`SwarmStoreSpec::parse`].
    Redis(String),
}

impl SwarmStoreSpec {
    /// `memory` or a `redis://` (or `redis+unix://`) URL; anything else, TLS URLs included (the
    /// client is built without TLS), is an error saying what is accepted.
    pub fn parse(s: &str) -> Result<SwarmStoreSpec, String> {
        let s = s.trim();
        if s.is_empty() || s == "memory" {
            return Ok(SwarmStoreSpec::Memory);
        }
        match redis::Client::open(s) {
            Ok(_) => Ok(SwarmStoreSpec::Redis(s.to_string())),
            Err(e) => Err(format!(
                "the swarm store must be `memory` or a Redis URL like redis://HOST:PORT/DB; {s:?} is not one ({e})"
            )),
        }
    }
}

/// Why the store could not answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct StoreError(pub String);

/// What a store call answers.
pub type StoreResult<T> = Result<T, StoreError>;
/// A boxed store call (the trait is used as `dyn SwarmBackend`).
pub type StoreFuture<'a, T> = Pin<Box<dyn Future<Output = T> + Send + 'a>>;

/// One plan call to record.
#[derive(Debug, Clone)]
pub struct RecordedCall {
    /// The client's swarm id.
    pub swarm_id: String,
    /// The scenario planned in.
    pub scenario: String,
    /// What a dashboard plots of it.
    pub record: SwarmRecord,
    /// The positions reported.
    pub positions: Vec<UavState>,
    /// The commands returned.
    pub commands: Vec<UavCommand>,
    /// Map data of the call.
    pub view: SwarmView,
    /// The swarm as planned, for the next call's missing UAVs.
    pub memory: SwarmMemory,
}

/// One swarm as the dashboard routes read it.
#[derive(Debug, Clone, PartialEq)]
pub struct SwarmSnapshot {
    /// The scenario of the last call.
    pub scenario: String,
    /// Calls recorded since the swarm was first seen (or last evicted or expired).
    pub calls: u64,
    /// The most recent calls, oldest first (only the last one when asked without history).
    pub history: Vec<SwarmRecord>,
    /// The positions reported in the last call.
    pub last_positions: Vec<UavState>,
    /// The commands returned by the last call.
    pub last_commands: Vec<UavCommand>,
    /// Map data of the last call.
    pub view: SwarmView,
}

/// One of the most recently used swarms, for the per-swarm gauges.
#[derive(Debug, Clone, PartialEq)]
pub struct RecentSwarm {
    /// The client's swarm id.
    pub swarm_id: String,
    /// The last call.
    pub last: Option<SwarmRecord>,
    /// UAVs missing from the last call.
    pub missing: usize,
}

/// What `/metrics` exports of the store.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StoreGauges {
    /// Whether the store answered.
    pub up: bool,
    /// Swarms held (unknown when the store is unreachable).
    pub tracked: Option<usize>,
    /// Swarms evicted so far (by every replica, for Redis).
    pub evicted: Option<u64>,
    /// Estimated bytes held and the budget.
    pub bytes: Option<(usize, usize)>,
    /// Whether the store answers reads but its last write failed (Redis only).
    pub degraded: bool,
    /// The most recently used swarms, most recent first.
    pub recent: Vec<RecentSwarm>,
}

/// The store's state, as `/readyz` reports it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StoreHealth {
    /// `memory` or `redis`.
    pub backend: String,
    /// `up` or `unavailable`.
    pub state: String,
    /// Why it is unavailable.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// The swarm store's interface.
pub trait SwarmBackend: Send + Sync + std::fmt::Debug {
    /// What the next plan call of `swarm_id` needs from the last (None: a new swarm).
    fn memory<'a>(&'a self, swarm_id: &'a str)
        -> StoreFuture<'a, StoreResult<Option<SwarmMemory>>>;
    /// Record a plan call. Never fails the call: a back end that cannot write counts the
    /// failure (`skycover_swarm_store_write_failures_total`) and returns.
    fn record(&self, call: RecordedCall) -> StoreFuture<'_, ()>;
    /// One swarm (with its whole history when `history`), None when unknown.
    fn swarm<'a>(
        &'a self,
        swarm_id: &'a str,
        history: bool,
    ) -> StoreFuture<'a, StoreResult<Option<SwarmSnapshot>>>;
    /// Every swarm held, most recently used first.
    fn list(&self) -> StoreFuture<'_, StoreResult<SwarmList>>;
    /// What `/metrics` exports, with the `k` most recently used swarms.
    fn gauges(&self, k: usize) -> StoreFuture<'_, StoreGauges>;
    /// Check the store now.
    fn health(&self) -> StoreFuture<'_, StoreHealth>;
}

/// The back end `spec` names, with the limits of `config`.
pub fn open(spec: &SwarmStoreSpec, limits: StoreLimits) -> Arc<dyn SwarmBackend> {
    match spec {
        SwarmStoreSpec::Memory => Arc::new(MemoryBackend::new(limits)),
        SwarmStoreSpec::Redis(url) => Arc::new(RedisBackend::new(url, limits)),
    }
}

/// The bounds a store keeps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StoreLimits {
    /// Swarms kept (least recently used evicted).
    pub max_swarms: usize,
    /// Calls kept per swarm.
    pub history_len: usize,
    /// Bytes a back end may hold (estimated; least recently used swarms evicted beyond it).
    pub byte_budget: usize,
    /// How long Redis keeps a swarm after its last call.
    pub ttl: Duration,
    /// Longest a Redis read or write may take.
    pub timeout: Duration,
}

/// The in-process store.
#[derive(Debug)]
pub struct MemoryBackend(Mutex<SwarmStore>);

impl MemoryBackend {
    /// An empty store with these limits.
    pub fn new(limits: StoreLimits) -> Self {
        MemoryBackend(Mutex::new(SwarmStore::with_byte_budget(
            limits.max_swarms,
            limits.history_len,
            limits.byte_budget,
        )))
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, SwarmStore> {
        self.0.lock().unwrap_or_else(|p| p.into_inner())
    }
}

impl SwarmBackend for MemoryBackend {
    fn memory<'a>(
        &'a self,
        swarm_id: &'a str,
    ) -> StoreFuture<'a, StoreResult<Option<SwarmMemory>>> {
        let m = self.lock().get(swarm_id).map(|e| e.memory.clone());
        Box::pin(std::future::ready(Ok(m)))
    }

    fn record(&self, c: RecordedCall) -> StoreFuture<'_, ()> {
        let mut store = self.lock();
        store.record_with_view(
            &c.swarm_id,
            &c.scenario,
            c.record,
            c.positions,
            c.commands,
            c.view,
        );
        store.set_memory(&c.swarm_id, c.memory);
        Box::pin(std::future::ready(()))
    }

    fn swarm<'a>(
        &'a self,
        swarm_id: &'a str,
        history: bool,
    ) -> StoreFuture<'a, StoreResult<Option<SwarmSnapshot>>> {
        let store = self.lock();
        let snap = store.get(swarm_id).map(|e| SwarmSnapshot {
            scenario: e.scenario.clone(),
            calls: e.calls,
            history: if history {
                e.history.iter().cloned().collect()
            } else {
                e.history.back().cloned().into_iter().collect()
            },
            last_positions: e.last_positions.clone(),
            last_commands: e.last_commands.clone(),
            view: e.view.clone(),
        });
        Box::pin(std::future::ready(Ok(snap)))
    }

    fn list(&self) -> StoreFuture<'_, StoreResult<SwarmList>> {
        let store = self.lock();
        let list = SwarmList {
            swarms: store
                .recent(usize::MAX)
                .into_iter()
                .filter_map(|(id, e)| {
                    Some(SwarmSummary {
                        swarm_id: id.to_string(),
                        scenario: e.scenario.clone(),
                        calls: e.calls,
                        last: e.history.back()?.clone(),
                    })
                })
                .collect(),
            max_swarms: store.max_swarms(),
            history_len: store.history_len(),
            evicted: store.evicted(),
        };
        Box::pin(std::future::ready(Ok(list)))
    }

    fn gauges(&self, k: usize) -> StoreFuture<'_, StoreGauges> {
        let store = self.lock();
        let g = StoreGauges {
            up: true,
            tracked: Some(store.len()),
            evicted: Some(store.evicted()),
            bytes: Some((store.bytes(), store.byte_budget())),
            degraded: false,
            recent: store
                .recent(k)
                .into_iter()
                .map(|(id, e)| RecentSwarm {
                    swarm_id: id.to_string(),
                    last: e.history.back().cloned(),
                    missing: e.memory.missing_calls.iter().filter(|c| **c > 0).count(),
                })
                .collect(),
        };
        Box::pin(std::future::ready(g))
    }

    fn health(&self) -> StoreFuture<'_, StoreHealth> {
        Box::pin(std::future::ready(StoreHealth {
            backend: "memory".into(),
            state: "up".into(),
            error: None,
        }))
    }
}

/// [`SwarmMemory`] as stored in Redis (positions as `[x, y]`).
#[derive(Debug, Serialize, Deserialize)]
struct StoredMemory {
    scenario: String,
    ids: Vec<String>,
    positions: Vec<[f64; 2]>,
    commands: Vec<Command>,
    missing_calls: Vec<u32>,
    sink: String,
    innovation_ms: f64,
    /// The field belief of a swarm whose scenario does not know its field (absent otherwise,
    /// and in memories written before beliefs existed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    belief: Option<FieldBelief>,
    /// The position tracks' variances and rejected flags (absent when untracked, and in
    /// memories written before tracks existed).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    variances: Vec<f64>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    rejected: Vec<bool>,
}

impl From<&SwarmMemory> for StoredMemory {
    fn from(m: &SwarmMemory) -> Self {
        StoredMemory {
            scenario: m.scenario.clone(),
            ids: m.ids.clone(),
            positions: m.positions.iter().map(|p| [p.x, p.y]).collect(),
            commands: m.commands.clone(),
            missing_calls: m.missing_calls.clone(),
            sink: m.sink.clone(),
            innovation_ms: m.innovation_ms,
            belief: m.belief.clone(),
            variances: m.variances.clone(),
            rejected: m.rejected.clone(),
        }
    }
}

impl From<StoredMemory> for SwarmMemory {
    fn from(m: StoredMemory) -> Self {
        SwarmMemory {
            scenario: m.scenario,
            ids: m.ids,
            positions: m.positions.iter().map(|p| Vec2::new(p[0], p[1])).collect(),
            commands: m.commands,
            missing_calls: m.missing_calls,
            sink: m.sink,
            innovation_ms: m.innovation_ms,
            belief: m.belief,
            variances: m.variances,
            rejected: m.rejected,
        }
    }
}

/// The last call's positions, commands and map data as stored in Redis.
#[derive(Debug, Serialize, Deserialize)]
struct StoredState {
    positions: Vec<UavState>,
    commands: Vec<UavCommand>,
    r_s: f64,
    r_c: f64,
    width: f64,
    height: f64,
    sink: usize,
    connected: Vec<bool>,
    links: Vec<(u32, u32)>,
    links_truncated: bool,
    no_fly_zones: Vec<NoFlyZone>,
    /// Absent in states written before the tracks were kept.
    #[serde(default)]
    tracks: Vec<TrackView>,
}

/// A plan call's write, atomic and in one round trip. Forgets index entries idle past the TTL
/// (their keys expired on their own) and their bytes; pushes the record and trims the history;
/// sets the hash; counts the call; refreshes both TTLs; marks the swarm used; sets its byte
/// estimate (the hash's bytes from the caller plus the history's: records held times this
/// record's length, as every record of a swarm has about the same length) and moves the total
/// by the difference; then, while the index holds more than the cap of swarms or the total is
/// over the byte budget, evicts the least recently used swarm other than this one. Answers
/// `{swarms held, bytes held, swarms evicted now}`. (It names the popped swarms' keys itself:
/// a single Redis, not Redis Cluster.)
///
/// KEYS: hash, history, index, evicted count, sizes (hash id -> bytes), bytes total.
/// ARGV: record, scenario, state, memory, missing, history length, TTL (ms), now (µs),
/// idle cutoff (µs), id, swarm cap, byte budget, key prefix, the hash's bytes.
const WRITE_SCRIPT: &str = r"
local hk, sk, idx, evk, sizes, total_key = KEYS[2], KEYS[1], KEYS[3], KEYS[4], KEYS[5], KEYS[6]
local rec, id, prefix = ARGV[1], ARGV[10], ARGV[13]
local hl, ttl = tonumber(ARGV[6]), tonumber(ARGV[7])
local cap, budget = tonumber(ARGV[11]), tonumber(ARGV[12])
local total = tonumber(redis.call('GET', total_key) or '0')
local idle = redis.call('ZRANGEBYSCORE', idx, '-inf', '(' .. ARGV[9])
for i = 1, #idle do
  total = total - tonumber(redis.call('HGET', sizes, idle[i]) or '0')
  redis.call('HDEL', sizes, idle[i])
end
if #idle > 0 then
  redis.call('ZREMRANGEBYSCORE', idx, '-inf', '(' .. ARGV[9])
end
redis.call('RPUSH', hk, rec)
redis.call('LTRIM', hk, -hl, -1)
redis.call('PEXPIRE', hk, ttl)
redis.call('HSET', sk, 'scenario', ARGV[2], 'state', ARGV[3], 'memory', ARGV[4], 'missing', ARGV[5])
local calls = redis.call('HINCRBY', sk, 'calls', 1)
redis.call('PEXPIRE', sk, ttl)
redis.call('ZADD', idx, ARGV[8], id)
local bytes = tonumber(ARGV[14]) + math.min(calls, hl) * (#rec + 16)
total = total + bytes - tonumber(redis.call('HGET', sizes, id) or '0')
redis.call('HSET', sizes, id, bytes)
local held = redis.call('ZCARD', idx)
local evicted = 0
while held > 1 and (held > cap or total > budget) do
  local oldest = redis.call('ZRANGE', idx, 0, 1)
  local victim = oldest[1]
  if victim == id then
    victim = oldest[2]
  end
  redis.call('ZREM', idx, victim)
  redis.call('DEL', prefix .. 'swarm:' .. victim, prefix .. 'history:' .. victim)
  total = total - tonumber(redis.call('HGET', sizes, victim) or '0')
  redis.call('HDEL', sizes, victim)
  held = held - 1
  evicted = evicted + 1
end
if evicted > 0 then
  redis.call('INCRBY', evk, evicted)
end
redis.call('SET', total_key, total)
return {held, total, evicted}
";

/// Forget swarms whose keys are gone (Redis evicted or expired them) although the index still
/// lists them: drop them from the index and their bytes from the total, unless a write brought
/// the swarm back meanwhile. KEYS: index, sizes, bytes total. ARGV: key prefix, the ids.
const FORGET_SCRIPT: &str = r"
local gone = 0
for i = 2, #ARGV do
  local id = ARGV[i]
  if redis.call('EXISTS', ARGV[1] .. 'swarm:' .. id) == 0 then
    redis.call('ZREM', KEYS[1], id)
    redis.call('DECRBY', KEYS[3], tonumber(redis.call('HGET', KEYS[2], id) or '0'))
    redis.call('HDEL', KEYS[2], id)
    gone = gone + 1
  end
end
return gone
";

/// What Redis spends on a key beyond its name and value (object header, dict entry, expiry),
/// added to the byte estimate so it follows `MEMORY USAGE` (checked in tests/it/swarm_store.rs).
const KEY_OVERHEAD_BYTES: usize = 96;

/// Prefix of every key the Redis back end writes.
pub const KEY_PREFIX: &str = "skycover:";

/// Key of a swarm's hash (scenario, calls, state, memory, missing).
pub fn swarm_key(id: &str) -> String {
    format!("{KEY_PREFIX}swarm:{id}")
}

/// Key of a swarm's history list (JSON records, oldest first).
pub fn history_key(id: &str) -> String {
    format!("{KEY_PREFIX}history:{id}")
}

/// Key of the index: swarm ids scored by last use (Unix µs, the writing replica's clock).
pub const INDEX_KEY: &str = "skycover:swarms";
/// Key of the count of evicted swarms.
pub const EVICTED_KEY: &str = "skycover:evicted";
/// Key of the byte estimate of each swarm (a hash, id -> bytes).
pub const SIZES_KEY: &str = "skycover:sizes";
/// Key of the byte estimate of every swarm together.
pub const BYTES_KEY: &str = "skycover:bytes";

/// The Redis store (cheap to clone: writes run as tasks of their own).
#[derive(Debug, Clone)]
pub struct RedisBackend(Arc<RedisStore>);

impl std::ops::Deref for RedisBackend {
    type Target = RedisStore;
    fn deref(&self) -> &RedisStore {
        &self.0
    }
}

/// The Redis connection, eviction script and limits behind [`RedisBackend`].
pub struct RedisStore {
    client: Result<redis::Client, String>,
    /// Host, port and database, for messages (never the password).
    target: String,
    conn: OnceLock<Result<ConnectionManager, String>>,
    write: redis::Script,
    forget: redis::Script,
    limits: StoreLimits,
    /// Whether the last operation succeeded; while not, plan calls skip the memory read and do
    /// not wait for their write (the write still goes, and its success sets this again).
    up: AtomicBool,
    /// Whether the last write failed (Redis refused it, for example out of memory, while reads
    /// still answer): exported as `skycover_swarm_store_degraded`.
    write_failed: AtomicBool,
}

impl std::fmt::Debug for RedisStore {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RedisStore")
            .field("target", &self.target)
            .field("limits", &self.limits)
            .field("up", &self.up.load(Ordering::Relaxed))
            .finish()
    }
}

fn redis_error(target: &str, e: impl std::fmt::Display) -> StoreError {
    StoreError(format!(
        "the swarm store (Redis at {target}) is unavailable: {e}"
    ))
}

fn corrupt(what: &str, id: &str, e: serde_json::Error) -> StoreError {
    StoreError(format!(
        "the swarm store holds an unreadable {what} for swarm_id {id:?} ({e}); it is replaced by the swarm's next plan call"
    ))
}

/// The index's clock: Unix time in µs (replicas' clocks agree to well within a plan period).
fn now_us() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_micros() as u64)
        .unwrap_or(0)
}

impl RedisBackend {
    /// A store at `url` (validated by [`SwarmStoreSpec::parse`]; an invalid one makes every
    /// call fail with the reason). Connects on first use, so the service starts with Redis
    /// down and recovers when it comes up.
    pub fn new(url: &str, limits: StoreLimits) -> Self {
        let client = redis::Client::open(url).map_err(|e| e.to_string());
        let target = match &client {
            Ok(c) => {
                let info = c.get_connection_info();
                format!("{}/{}", info.addr(), info.redis_settings().db())
            }
            Err(_) => "an invalid URL".to_string(),
        };
        RedisBackend(Arc::new(RedisStore {
            client,
            target,
            conn: OnceLock::new(),
            write: redis::Script::new(WRITE_SCRIPT),
            forget: redis::Script::new(FORGET_SCRIPT),
            limits,
            up: AtomicBool::new(true),
            write_failed: AtomicBool::new(false),
        }))
    }
}

/// The pause before a call that lost its connection is tried again (the reconnection's first
/// delay is 10 ms).
const RECONNECT_PAUSE: Duration = Duration::from_millis(20);

/// Whether `e` says the connection went away (so a second try on a new one may answer), not that
/// Redis refused the command.
fn connection_lost(e: &redis::RedisError) -> bool {
    e.is_connection_dropped() || e.is_io_error() || e.is_connection_refusal()
}

impl RedisStore {
    /// The connection (made on first use; it reconnects by itself after a failure).
    fn connection(&self) -> StoreResult<ConnectionManager> {
        let made = self.conn.get_or_init(|| {
            let client = self.client.clone()?;
            let t = self.limits.timeout;
            // Fail fast and retry on the next call rather than queueing calls behind
            // reconnection attempts.
            let config = ConnectionManagerConfig::new()
                .set_connection_timeout(Some(t))
                .set_response_timeout(Some(t))
                .set_number_of_retries(1)
                .set_min_delay(Duration::from_millis(10))
                .set_max_delay(Duration::from_millis(100));
            ConnectionManager::new_lazy_with_config(client, config).map_err(|e| e.to_string())
        });
        made.clone().map_err(|e| redis_error(&self.target, e))
    }

    /// Run `f` on the connection within the timeout; the outcome sets [`Self::up`]. A call that
    /// finds the connection dropped (Redis restarted, an idle connection closed) is tried once
    /// more within the same timeout: the connection manager reconnects on the failure, so the
    /// second try usually answers, and a replica that sat idle through a restart does not
    /// answer its first read with 503.
    async fn run<T, F, Fut>(&self, f: F) -> StoreResult<T>
    where
        F: Fn(ConnectionManager) -> Fut,
        Fut: Future<Output = redis::RedisResult<T>>,
    {
        let deadline = tokio::time::Instant::now() + self.limits.timeout;
        let out = match self.connection() {
            Ok(conn) => {
                let mut retried = false;
                loop {
                    match tokio::time::timeout_at(deadline, f(conn.clone())).await {
                        Ok(Ok(v)) => break Ok(v),
                        Ok(Err(e)) if !retried && connection_lost(&e) => {
                            retried = true;
                            tokio::time::sleep(RECONNECT_PAUSE).await;
                        }
                        Ok(Err(e)) => break Err(redis_error(&self.target, e)),
                        Err(_) => {
                            break Err(redis_error(
                                &self.target,
                                format!("no answer within {} ms", self.limits.timeout.as_millis()),
                            ))
                        }
                    }
                }
            }
            Err(e) => Err(e),
        };
        self.up.store(out.is_ok(), Ordering::Relaxed);
        out
    }

    fn ttl_ms(&self) -> u64 {
        (self.limits.ttl.as_millis() as u64).max(1)
    }

    /// The score below which an index entry is idle past the TTL (µs).
    fn idle_cutoff(&self) -> u64 {
        now_us().saturating_sub(self.limits.ttl.as_micros() as u64)
    }

    /// The write of one call: one transaction, its arguments encoded here.
    async fn write(&self, c: &RecordedCall) -> StoreResult<()> {
        let encode = |v: serde_json::Result<String>| {
            v.map_err(|e| StoreError(format!("cannot encode the swarm's record: {e}")))
        };
        let record = encode(serde_json::to_string(&c.record))?;
        let v = &c.view;
        let state = encode(serde_json::to_string(&StoredState {
            positions: c.positions.clone(),
            commands: c.commands.clone(),
            r_s: v.r_s,
            r_c: v.r_c,
            width: v.width,
            height: v.height,
            sink: v.sink,
            connected: v.connected.clone(),
            links: v.links.iter().take(MAX_LINKS).copied().collect(),
            links_truncated: v.links_truncated || v.links.len() > MAX_LINKS,
            no_fly_zones: v.no_fly_zones.iter().take(MAX_ZONES).copied().collect(),
            tracks: v.tracks.clone(),
        }))?;
        let memory = encode(serde_json::to_string(&StoredMemory::from(&c.memory)))?;
        let missing = c.memory.missing_calls.iter().filter(|m| **m > 0).count();
        let limits = self.limits;
        let (sk, hk) = (swarm_key(&c.swarm_id), history_key(&c.swarm_id));
        let hash_bytes = 2 * KEY_OVERHEAD_BYTES
            + sk.len()
            + hk.len()
            + c.scenario.len()
            + state.len()
            + memory.len()
            // The hash's five field names and its calls and missing counts.
            + 64;
        let mut invocation = self.write.prepare_invoke();
        invocation
            .key(&sk)
            .key(&hk)
            .key(INDEX_KEY)
            .key(EVICTED_KEY)
            .key(SIZES_KEY)
            .key(BYTES_KEY)
            .arg(&record)
            .arg(&c.scenario)
            .arg(&state)
            .arg(&memory)
            .arg(missing)
            .arg(limits.history_len.max(1))
            .arg(self.ttl_ms())
            .arg(now_us())
            .arg(self.idle_cutoff())
            .arg(&c.swarm_id)
            .arg(limits.max_swarms.max(1))
            .arg(limits.byte_budget)
            .arg(KEY_PREFIX)
            .arg(hash_bytes);
        let invocation = &invocation;
        self.run(
            |mut conn| async move { invocation.invoke_async::<(u64, i64, u64)>(&mut conn).await },
        )
        .await?;
        Ok(())
    }

    /// Drop from the index the swarms listed there whose keys are gone.
    async fn forget_vanished(&self, ids: &[String]) {
        if ids.is_empty() {
            return;
        }
        let mut invocation = self.forget.prepare_invoke();
        invocation
            .key(INDEX_KEY)
            .key(SIZES_KEY)
            .key(BYTES_KEY)
            .arg(KEY_PREFIX);
        for id in ids {
            invocation.arg(id);
        }
        let invocation = &invocation;
        let _ = self
            .run(|mut conn| async move { invocation.invoke_async::<u64>(&mut conn).await })
            .await;
    }

    /// Ids in the index used within the TTL, most recent first (at most `k`).
    fn index_range(k: usize, cutoff: u64) -> redis::Cmd {
        let mut cmd = redis::cmd("ZRANGE");
        cmd.arg(INDEX_KEY)
            .arg("+inf")
            .arg(format!("({cutoff}"))
            .arg("BYSCORE")
            .arg("REV")
            .arg("LIMIT")
            .arg(0)
            .arg(k.min(i64::MAX as usize));
        cmd
    }

    /// Per id: its hash's `scenario`, `calls`, `missing` and its last record (one round trip).
    async fn summaries(&self, ids: Vec<String>) -> StoreResult<Vec<StoredSummary>> {
        if ids.is_empty() {
            return Ok(Vec::new());
        }
        type Row = ((Option<String>, Option<u64>, Option<usize>), Option<String>);
        let rows: Vec<Row> = self
            .run(|mut conn| {
                let mut p = redis::pipe();
                for id in &ids {
                    p.cmd("HMGET")
                        .arg(swarm_key(id))
                        .arg("scenario")
                        .arg("calls")
                        .arg("missing")
                        .cmd("LINDEX")
                        .arg(history_key(id))
                        .arg(-1);
                }
                async move {
                    let flat: Vec<redis::Value> = p.query_async(&mut conn).await?;
                    flat.chunks(2)
                        .map(|pair| {
                            Ok((
                                redis::from_redis_value(pair[0].clone())?,
                                redis::from_redis_value(pair[1].clone())?,
                            ))
                        })
                        .collect::<redis::RedisResult<Vec<Row>>>()
                }
            })
            .await?;
        let mut out = Vec::with_capacity(ids.len());
        let mut vanished = Vec::new();
        for (id, ((scenario, calls, missing), last)) in ids.into_iter().zip(rows) {
            // Expired, evicted by another replica, or dropped by Redis under its own memory
            // limit since the index was read: left out, and forgotten by the index below.
            let (Some(scenario), Some(calls)) = (scenario, calls) else {
                vanished.push(id);
                continue;
            };
            let last = match last {
                Some(t) => Some(serde_json::from_str(&t).map_err(|e| corrupt("record", &id, e))?),
                None => None,
            };
            out.push(StoredSummary {
                swarm_id: id,
                scenario,
                calls,
                missing: missing.unwrap_or(0),
                last,
            });
        }
        self.forget_vanished(&vanished).await;
        Ok(out)
    }
}

struct StoredSummary {
    swarm_id: String,
    scenario: String,
    calls: u64,
    missing: usize,
    last: Option<SwarmRecord>,
}

impl SwarmBackend for RedisBackend {
    fn memory<'a>(
        &'a self,
        swarm_id: &'a str,
    ) -> StoreFuture<'a, StoreResult<Option<SwarmMemory>>> {
        Box::pin(async move {
            if !self.up.load(Ordering::Relaxed) {
                return Err(redis_error(&self.target, "its last operation failed"));
            }
            let text: Option<String> = self
                .run(|mut conn| async move {
                    redis::cmd("HGET")
                        .arg(swarm_key(swarm_id))
                        .arg("memory")
                        .query_async(&mut conn)
                        .await
                })
                .await?;
            match text {
                Some(t) => serde_json::from_str::<StoredMemory>(&t)
                    .map(|m| Some(m.into()))
                    .map_err(|e| corrupt("memory", swarm_id, e)),
                None => Ok(None),
            }
        })
    }

    fn record(&self, call: RecordedCall) -> StoreFuture<'_, ()> {
        // The write runs as a task of its own, so a client that hangs up does not cancel it.
        let inner = self.0.clone();
        let write = tokio::spawn(async move {
            let outcome = inner.write(&call).await;
            let failed_before = inner.write_failed.swap(outcome.is_err(), Ordering::Relaxed);
            match outcome {
                Err(e) => {
                    super::telemetry::record_store_write_failure();
                    // Logged when writes start failing, not once per call while they do.
                    if !failed_before {
                        tracing::warn!(error = %e.0, "the swarm store stopped taking plan calls' records");
                    }
                }
                Ok(()) if failed_before => {
                    tracing::info!("the swarm store takes plan calls' records again");
                }
                Ok(()) => {}
            }
        });
        Box::pin(async move {
            // While Redis is known down the call does not wait for its write (bounded by the
            // timeout either way); the write's success marks the store up again.
            if self.0.up.load(Ordering::Relaxed) {
                let _ = write.await;
            }
        })
    }

    fn swarm<'a>(
        &'a self,
        swarm_id: &'a str,
        history: bool,
    ) -> StoreFuture<'a, StoreResult<Option<SwarmSnapshot>>> {
        Box::pin(async move {
            let from = if history { 0 } else { -1 };
            type Reply = ((Option<String>, Option<u64>, Option<String>), Vec<String>);
            let ((scenario, calls, state), records): Reply = self
                .run(|mut conn| async move {
                    redis::pipe()
                        .cmd("HMGET")
                        .arg(swarm_key(swarm_id))
                        .arg("scenario")
                        .arg("calls")
                        .arg("state")
                        .cmd("LRANGE")
                        .arg(history_key(swarm_id))
                        .arg(from)
                        .arg(-1)
                        .query_async(&mut conn)
                        .await
                })
                .await?;
            let (Some(scenario), Some(calls), Some(state)) = (scenario, calls, state) else {
                return Ok(None);
            };
            let s: StoredState =
                serde_json::from_str(&state).map_err(|e| corrupt("state", swarm_id, e))?;
            let history = records
                .iter()
                .map(|r| serde_json::from_str(r).map_err(|e| corrupt("record", swarm_id, e)))
                .collect::<StoreResult<Vec<SwarmRecord>>>()?;
            Ok(Some(SwarmSnapshot {
                scenario,
                calls,
                history,
                last_positions: s.positions,
                last_commands: s.commands,
                view: SwarmView {
                    r_s: s.r_s,
                    r_c: s.r_c,
                    width: s.width,
                    height: s.height,
                    sink: s.sink,
                    connected: s.connected,
                    links: s.links,
                    links_truncated: s.links_truncated,
                    no_fly_zones: s.no_fly_zones,
                    tracks: s.tracks,
                },
            }))
        })
    }

    fn list(&self) -> StoreFuture<'_, StoreResult<SwarmList>> {
        Box::pin(async move {
            let cutoff = self.idle_cutoff();
            let (ids, evicted): (Vec<String>, Option<u64>) = self
                .run(|mut conn| async move {
                    redis::pipe()
                        .add_command(RedisStore::index_range(usize::MAX, cutoff))
                        .cmd("GET")
                        .arg(EVICTED_KEY)
                        .query_async(&mut conn)
                        .await
                })
                .await?;
            let swarms = self
                .summaries(ids)
                .await?
                .into_iter()
                .filter_map(|s| {
                    Some(SwarmSummary {
                        swarm_id: s.swarm_id,
                        scenario: s.scenario,
                        calls: s.calls,
                        last: s.last?,
                    })
                })
                .collect();
            Ok(SwarmList {
                swarms,
                max_swarms: self.limits.max_swarms.max(1),
                history_len: self.limits.history_len.max(1),
                evicted: evicted.unwrap_or(0),
            })
        })
    }

    fn gauges(&self, k: usize) -> StoreFuture<'_, StoreGauges> {
        Box::pin(async move {
            let cutoff = self.idle_cutoff();
            let head: StoreResult<(usize, Option<u64>, Option<i64>, Vec<String>)> = self
                .run(|mut conn| async move {
                    redis::pipe()
                        .cmd("ZCOUNT")
                        .arg(INDEX_KEY)
                        .arg(format!("({cutoff}"))
                        .arg("+inf")
                        .cmd("GET")
                        .arg(EVICTED_KEY)
                        .cmd("GET")
                        .arg(BYTES_KEY)
                        .add_command(RedisStore::index_range(k, cutoff))
                        .query_async(&mut conn)
                        .await
                })
                .await;
            let Ok((tracked, evicted, bytes, ids)) = head else {
                return StoreGauges::default();
            };
            let Ok(recent) = self.summaries(ids).await else {
                return StoreGauges::default();
            };
            StoreGauges {
                up: true,
                tracked: Some(tracked),
                evicted: Some(evicted.unwrap_or(0)),
                bytes: Some((bytes.unwrap_or(0).max(0) as usize, self.limits.byte_budget)),
                degraded: self.write_failed.load(Ordering::Relaxed),
                recent: recent
                    .into_iter()
                    .map(|s| RecentSwarm {
                        swarm_id: s.swarm_id,
                        last: s.last,
                        missing: s.missing,
                    })
                    .collect(),
            }
        })
    }

    fn health(&self) -> StoreFuture<'_, StoreHealth> {
        Box::pin(async move {
            let ping: StoreResult<String> = self
                .run(|mut conn| async move { redis::cmd("PING").query_async(&mut conn).await })
                .await;
            StoreHealth {
                backend: "redis".into(),
                state: if ping.is_ok() { "up" } else { "unavailable" }.into(),
                error: ping.err().map(|e| e.0),
            }
        })
    }
}
