//! skycover: a coverage planner for UAV swarms monitoring a Gaussian-RBF interest field.
//!
//! The crate is layered; each layer imports only the layers below it (`ARCHITECTURE.md`, checked
//! by `tests/it/layers.rs`):
//!
//! 1. [`model`]: the core model (field, motion and sampling, connectivity, reward, metrics,
//!    scenarios, the prepared [`model::World`], the validated [`model::SwarmState`], the
//!    connectivity shield). No I/O; imports nothing else of the crate.
//! 2. [`learn`]: learning algorithms and networks that know nothing of UAVs (MLP, Adam, replay,
//!    DDPG, checkpoints), and under [`learn::env`] the environments they train on.
//! 3. [`planner`]: the [`planner::Planner`] interface and the planners behind it (hover, Lloyd,
//!    convex, trained DDPG policies).
//! 4. [`api`]: the request and response bodies shared by the CLI and the service.
//!
//! Shells (they do I/O), on one shared floor: [`io`] (bounded file reading and atomic writing,
//! charts, progress bars) is what every shell may use; [`server`] (`skycover serve`, the HTTP
//! service), [`batch`] (`skycover run` and `skycover merge`: batch runs, reports, sharding)
//! and [`bridge`] (`skycover mavlink`: real autopilots over MAVLink) import it and the library,
//! never each other; [`cli`] (`skycover train`, the container
//! healthcheck, `skycover plan`) and the binary (`src/main.rs`) are the top, which parses the
//! command line and calls into all of them.

pub mod api;
pub mod learn;
pub mod model;
pub mod planner;

pub mod io;

pub mod batch;
pub mod bridge;
pub mod cli;
pub mod server;
