//! Shells behind `skycover`'s subcommands that are not a service or a batch run, and the file
//! helpers every shell shares (the CLI in `main.rs`, [`crate::server`] and [`crate::batch`]).
//!
//! - [`train`]: `skycover train`, the shell around [`crate::learn`]: progress, CSV, plots,
//!   atomic checkpoints, `--resume`.
//! - [`land`]: `skycover train-land` and `skycover land-eval`, landing on a moving platform.
//! - [`train_nav`]: `skycover train-nav`, navigators (DQN, DDPG, RDPG) on random cities, on
//!   the same progress, CSV, plot and checkpoint code.
//! - [`train_general`]: `skycover train-general`, the general swarm policy by imitation of
//!   convex (behaviour cloning, DAgger rounds).
//! - [`healthcheck`]: `skycover healthcheck`, the container probe.
//! - [`plan`]: `skycover plan`, one `POST /v1/plan` through the service's code, no socket.
//! - [`files`]: loading scenarios and policies from disk, atomic writes.

pub mod files;
pub mod healthcheck;
pub mod land;
pub mod plan;
pub mod train;
pub mod train_general;
pub mod train_nav;
