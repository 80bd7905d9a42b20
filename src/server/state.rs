//! What the service holds: its configuration, the loaded scenarios and planners (the
//! [`Catalog`]), the swarm histories, and the bound on planning threads.

use super::auth::TokenTable;
use super::registry::PlannerRegistry;
use super::store::{StoreLimits, SwarmBackend, SwarmStoreSpec};
use crate::model::cancel::CancelFlag;
use crate::model::scenario::{Scenario, BUNDLED, DEFAULT_SCENARIO};
use crate::model::World;
use crate::planner::ddpg::{attach_blind, bundled, selector, LoadedPolicy};
use anyhow::{bail, Context, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock, RwLock};
use std::time::Duration;
use tokio::sync::Semaphore;

/// Limits and sizes of the service. `Default` gives the documented defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct ServerConfig {
    /// Largest request body (bytes). Default 2 MiB; larger bodies get 413.
    pub body_limit: usize,
    /// Longest a request may take end to end. Default 10 s; then 503 `timeout`.
    pub request_timeout: Duration,
    /// Longest a client may take to send a request's headers. Default 10 s; then the
    /// connection is closed.
    pub header_read_timeout: Duration,
    /// Requests handled at once; beyond it requests are shed with 503 `overloaded` and
    /// `Retry-After` rather than queued. Default 64.
    pub max_in_flight: usize,
    /// Planner and evaluation jobs run at once on blocking threads (the rest wait, bounded by
    /// `max_in_flight`). Default: the number of cores, at least 2.
    pub planning_threads: usize,
    /// Plan calls kept per swarm. Default 512.
    pub swarm_history: usize,
    /// Swarms kept (least recently used evicted). Default 1024.
    pub max_swarms: usize,
    /// Most recent swarms that get per-swarm gauges in `/metrics`. Default 32.
    pub gauge_swarms: usize,
    /// How long graceful shutdown waits for requests in flight; then every job still running
    /// is cancelled and the process exits. Default 30 s.
    pub shutdown_grace: Duration,
    /// Longest a client may take to send a request's body, once its headers are in. Default
    /// 5 s; then 408 `body_timeout` and the connection is closed. The body is read whole before
    /// the request takes an in-flight slot.
    pub body_read_timeout: Duration,
    /// Jobs of the cheap lane (hover and Lloyd within `api::cost::CHEAP_WORK`, evaluations,
    /// small field grids) run at once, on threads of their own. Default: as
    /// `planning_threads`.
    pub cheap_threads: usize,
    /// Costly requests (convex, DDPG, inline scenarios, unknown planners) queued or running at
    /// once; beyond it they are shed with 503 `overloaded`, so they never fill the in-flight
    /// limit. Default 16.
    pub costly_in_flight: usize,
    /// Largest estimated work of one request, in the work units of `api::cost` (about one
    /// evaluation of one basis function). Default 1e8 (`api::cost::DEFAULT_WORK_BUDGET`);
    /// beyond it 422 `scenario_too_large` naming the budget.
    pub max_request_work: f64,
    /// Bytes the swarm store may hold (estimated: ids, positions, commands, links, history);
    /// beyond it the least recently used swarms are evicted. Default 64 MiB.
    pub swarm_store_bytes: usize,
    /// Bytes of prepared inline scenarios kept (their metrics grids), so a sink posting the
    /// same inline scenario every period pays its preparation once. Default 32 MiB; 0 keeps
    /// none.
    pub inline_cache_bytes: usize,
    /// Where swarm histories live: in the process (default) or in Redis, shared by replicas
    /// (docs/swarm-store.md).
    pub swarm_store: SwarmStoreSpec,
    /// How long Redis keeps a swarm after its last plan call. Default 24 h.
    pub swarm_store_ttl: Duration,
    /// Longest a Redis read or write of the swarm store may take; a plan call then goes on
    /// without it. Default 200 ms.
    pub swarm_store_timeout: Duration,
    /// Origins whose pages may call the service from a browser (CORS). Default none: CORS off.
    pub cors_origins: Vec<String>,
    /// Requests per second of a token whose line sets no `rate`. Default `None`: no rate limit.
    pub token_rate: Option<f64>,
    /// Requests in flight of a token whose line sets no `in_flight`. Default `None`: half of
    /// `max_in_flight`, so one client's burst leaves room for the others.
    pub token_in_flight: Option<usize>,
}

impl ServerConfig {
    /// The limits of a token whose line sets none.
    pub fn token_defaults(&self) -> super::auth::TokenDefaults {
        super::auth::TokenDefaults {
            rate: self.token_rate,
            in_flight: self
                .token_in_flight
                .unwrap_or(self.max_in_flight.div_ceil(2))
                .max(1),
        }
    }
}

impl Default for ServerConfig {
    fn default() -> Self {
        ServerConfig {
            body_limit: 2 * 1024 * 1024,
            request_timeout: Duration::from_secs(10),
            header_read_timeout: Duration::from_secs(10),
            max_in_flight: 64,
            planning_threads: std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(2)
                .max(2),
            swarm_history: 512,
            max_swarms: 1024,
            gauge_swarms: 32,
            shutdown_grace: Duration::from_secs(30),
            body_read_timeout: Duration::from_secs(5),
            cheap_threads: std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(2)
                .max(2),
            costly_in_flight: 16,
            max_request_work: crate::api::cost::DEFAULT_WORK_BUDGET,
            swarm_store_bytes: 64 << 20,
            inline_cache_bytes: 32 << 20,
            swarm_store: SwarmStoreSpec::Memory,
            swarm_store_ttl: Duration::from_secs(24 * 3600),
            swarm_store_timeout: Duration::from_millis(200),
            cors_origins: Vec::new(),
            token_rate: None,
            token_in_flight: None,
        }
    }
}

/// The scenarios (prepared once) and planners a service offers.
#[derive(Debug)]
pub struct Catalog {
    /// Prepared scenarios by name.
    pub scenarios: BTreeMap<String, Arc<World>>,
    /// The scenario used when a request names none (`paper-n20` when present).
    pub default_scenario: String,
    /// The planners.
    pub planners: PlannerRegistry,
}

impl Catalog {
    /// A catalog of these scenarios (names must be distinct) and planners.
    pub fn new(scenarios: Vec<Scenario>, planners: PlannerRegistry) -> Result<Catalog> {
        let mut map = BTreeMap::new();
        for s in scenarios {
            let name = s.name.clone();
            if map.insert(name.clone(), Arc::new(World::new(s))).is_some() {
                bail!("two scenarios are named {name:?}");
            }
        }
        let default_scenario = if map.contains_key(DEFAULT_SCENARIO) {
            DEFAULT_SCENARIO.to_string()
        } else {
            map.keys().next().cloned().context("no scenario loaded")?
        };
        Ok(Catalog {
            scenarios: map,
            default_scenario,
            planners,
        })
    }

    /// The scenario names, in order.
    pub fn scenario_names(&self) -> Vec<&str> {
        self.scenarios.keys().map(String::as_str).collect()
    }
}

/// Every `*.json` in `dir`, in name order, each validated (errors name the file and field),
/// with its path.
pub fn load_scenario_dir(dir: &Path) -> Result<Vec<(PathBuf, Scenario)>> {
    let entries = std::fs::read_dir(dir)
        .with_context(|| format!("cannot read scenario directory {}", dir.display()))?;
    let mut paths: Vec<_> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json") && p.is_file())
        .collect();
    paths.sort();
    paths
        .iter()
        .map(|p| {
            let text = crate::io::files::read_text(
                p,
                crate::io::files::MAX_SCENARIO_BYTES,
                "scenario file",
            )?;
            Ok((
                p.clone(),
                Scenario::from_json(&text, &p.display().to_string())?,
            ))
        })
        .collect()
}

/// The policies in `dir` (every `*.safetensors`, in name order; fixed-N DDPG policies and
/// general ones) as planners named `ddpg:<file stem>`. A file that is not a policy is an error
/// naming it.
pub fn load_policies(dir: &Path) -> Result<Vec<LoadedPolicy>> {
    let paths = crate::io::files::policy_paths(dir)?;
    paths
        .iter()
        .map(|p| {
            let bytes = crate::io::files::read_regular(
                p,
                crate::io::files::MAX_POLICY_BYTES,
                "policy file",
            )?;
            let stem = p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            LoadedPolicy::from_bytes(&format!("ddpg:{stem}"), &bytes)
                .map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))
        })
        .collect()
}

/// The bundled scenarios, those in `scenarios_dir`, the built-in planners and the policies in
/// `policies_dir`.
pub fn load_catalog(scenarios_dir: Option<&Path>, policies_dir: Option<&Path>) -> Result<Catalog> {
    let mut scenarios: Vec<Scenario> = BUNDLED
        .iter()
        .map(|(n, _)| Scenario::bundled(n).expect("bundled"))
        .collect();
    if let Some(dir) = scenarios_dir {
        let mut from_dir: Vec<(PathBuf, String)> = Vec::new();
        for (path, s) in load_scenario_dir(dir)? {
            if let Some((first, _)) = from_dir.iter().find(|(_, n)| *n == s.name) {
                bail!(
                    "{}: scenario name {:?} is also the name of {}; give one of them another `name` (or remove the field: the file name is used)",
                    path.display(),
                    s.name,
                    first.display()
                );
            }
            if scenarios.iter().any(|b| b.name == s.name) {
                bail!(
                    "{}: scenario name {:?} is the name of a bundled scenario; give it another `name`",
                    path.display(),
                    s.name
                );
            }
            from_dir.push((path, s.name.clone()));
            scenarios.push(s);
        }
    }
    let mut planners = PlannerRegistry::builtin();
    // The bundled policies, replaced by a file of the same name in `policies_dir`.
    let mut policies = bundled();
    if let Some(dir) = policies_dir {
        for p in load_policies(dir)? {
            if policies.iter().any(|b| b.name() == p.name()) {
                tracing::info!(
                    "policy {} from {} replaces the bundled one of that name",
                    p.name(),
                    dir.display()
                );
            }
            // A general policy for known fields keeps the bundled network for beliefs.
            let p = match p {
                LoadedPolicy::General(g) => match policies
                    .iter()
                    .find(|b| b.name() == crate::planner::Planner::name(&g))
                {
                    Some(LoadedPolicy::General(old)) => {
                        LoadedPolicy::General(g.keeping_blind_of(old))
                    }
                    _ => LoadedPolicy::General(g),
                },
                p => p,
            };
            policies.retain(|b| b.name() != p.name());
            policies.push(p);
        }
        policies = attach_blind(policies);
    }
    for p in &policies {
        planners.add(p.planner())?;
    }
    if !policies.is_empty() {
        planners.add(Arc::new(selector(&policies)))?;
    }
    Catalog::new(scenarios, planners)
}

/// Prepared inline scenarios kept at most (besides their byte budget).
const INLINE_CACHE_ENTRIES: usize = 256;

/// The service's shared state.
#[derive(Debug)]
pub struct AppState {
    /// Limits and sizes.
    pub config: ServerConfig,
    catalog: OnceLock<Arc<Catalog>>,
    /// The swarms' histories (the back end `config.swarm_store` names).
    pub swarms: Arc<dyn SwarmBackend>,
    /// Permits sized `planning_threads` (the costly lane's threads are `costly_pool`'s).
    pub planning: Arc<Semaphore>,
    /// Permits for the cheap lane's jobs (`cheap_threads`).
    pub cheap_planning: Arc<Semaphore>,
    /// Places for costly requests queued or running (`costly_in_flight`).
    pub costly_waiting: Arc<Semaphore>,
    /// Set when the drain grace after a shutdown signal is over: every job still running stops.
    pub shutdown: CancelFlag,
    /// The costly lane's threads (`planning_threads` of them).
    pub costly_pool: super::admission::CostlyPool,
    /// The navigators of `POST /v1/navigate` and what they keep per UAV.
    pub navigation: super::navigate::NavService,
    /// Inline scenarios already prepared (`inline_cache_bytes`).
    pub prepared: crate::api::prepared::PreparedWorlds,
    /// The accepted tokens; `None`: the service runs without access control (loopback, or
    /// `--insecure-no-auth`). Replaced whole when the tokens file is reloaded.
    tokens: RwLock<Option<Arc<TokenTable>>>,
}

impl AppState {
    /// A state still loading: `/readyz` answers 503 and the API `not_ready` until
    /// [`AppState::set_catalog`].
    pub fn new(config: ServerConfig) -> Arc<AppState> {
        Arc::new(AppState {
            swarms: super::store::open(
                &config.swarm_store,
                StoreLimits {
                    max_swarms: config.max_swarms,
                    history_len: config.swarm_history,
                    byte_budget: config.swarm_store_bytes,
                    ttl: config.swarm_store_ttl,
                    timeout: config.swarm_store_timeout,
                },
            ),
            planning: Arc::new(Semaphore::new(config.planning_threads.max(1))),
            cheap_planning: Arc::new(Semaphore::new(config.cheap_threads.max(1))),
            costly_waiting: Arc::new(Semaphore::new(config.costly_in_flight.max(1))),
            shutdown: CancelFlag::new(),
            costly_pool: super::admission::CostlyPool::new(config.planning_threads),
            catalog: OnceLock::new(),
            navigation: super::navigate::NavService::new(config.max_swarms),
            prepared: crate::api::prepared::PreparedWorlds::new(
                INLINE_CACHE_ENTRIES,
                config.inline_cache_bytes,
            ),
            tokens: RwLock::new(None),
            config,
        })
    }

    /// A ready state.
    pub fn with_catalog(config: ServerConfig, catalog: Catalog) -> Arc<AppState> {
        let s = Self::new(config);
        s.set_catalog(catalog);
        s
    }

    /// Finish loading (only the first call has an effect).
    pub fn set_catalog(&self, catalog: Catalog) {
        let _ = self.catalog.set(Arc::new(catalog));
    }

    /// The catalog, once loaded.
    pub fn catalog(&self) -> Option<&Arc<Catalog>> {
        self.catalog.get()
    }

    /// Require tokens from now on (or accept this new set of them).
    pub fn set_tokens(&self, tokens: TokenTable) {
        *self.tokens.write().unwrap_or_else(|p| p.into_inner()) = Some(Arc::new(tokens));
    }

    /// The accepted tokens, when access control is on.
    pub fn tokens(&self) -> Option<Arc<TokenTable>> {
        self.tokens
            .read()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
    }

    /// Whether scenarios and policies are loaded.
    pub fn is_ready(&self) -> bool {
        self.catalog.get().is_some()
    }
}
