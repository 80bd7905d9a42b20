//! skycover: a coverage planner for UAV swarms monitoring a Gaussian-RBF interest field.
//!
//! The core modules do no I/O; the CLI (`src/main.rs`) and later the HTTP service are thin
//! shells around them. The model and its units are those of `MODEL.md` (kept in the docs of each
//! module).
//!
//! - [`field`]: the interest field delta(p) and its gradient (Eq. 1-2).
//! - [`scenario`]: the scenario file format, defaults, validation and the bundled scenarios.
//! - [`swarm`]: one control period of motion, path sampling (Eq. 7) and energy (Eq. 5-6).
//! - [`connectivity`]: the radio graph and Dijkstra to the sink (Eq. 9).
//! - [`reward`]: the reward terms, kept separately, and the weighted reward.
//! - [`metrics`]: coverage metrics on a precomputed grid.
//! - [`generate`]: seeded random scenarios in the style of the paper scenarios.
//! - [`model`]: a scenario prepared for stepping ([`model::World`]).
//! - [`planner`]: the [`planner::Planner`] interface and the planners behind it.
//! - [`api`]: request/response bodies shared by the CLI and the service, and their validation.
//! - [`learn`]: DDPG (networks, replay, noise, checkpoints) and the swarm as its environment.
//!
//! Shells (they do I/O): [`server`] (`skycover serve`, the HTTP service), [`files`], [`training`]
//! (`skycover train`), [`batch`] (`skycover run` and `skycover merge`: batch runs, reports,
//! sharding) and [`healthcheck`] (the container probe).

pub mod api;
pub mod connectivity;
pub mod field;
pub mod generate;
pub mod learn;
pub mod metrics;
pub mod model;
pub mod planner;
pub mod reward;
pub mod scenario;
pub mod swarm;

// Shell-side helpers (file I/O), used by the CLI and the service only.
pub mod batch;
pub mod files;
pub mod healthcheck;
pub mod server;
pub mod training;
