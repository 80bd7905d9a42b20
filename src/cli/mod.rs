//! Shells behind `skycover`'s subcommands that are not a service or a batch run. This is the
//! top floor with `main.rs`: it may call into [`crate::server`] and [`crate::batch`], which never
//! call into it (what they share with it is in [`crate::io`]).
//!
//! - [`args`]: every subcommand's arguments (clap), parsed by `main.rs`.
//! - [`commands`]: what each subcommand does with them.
//! - [`train`]: `skycover train`, the shell around [`crate::learn`]: progress, CSV, plots,
//!   atomic checkpoints, `--resume`.
//! - [`land`]: `skycover train-land` and `skycover land-eval`, landing on a moving platform.
//! - [`train_nav`]: `skycover train-nav`, navigators (DQN, DDPG, RDPG) on random cities, on
//!   the same progress, CSV, plot and checkpoint code.
//! - [`train_general`]: `skycover train-general`, the general swarm policy by imitation of
//!   convex (behaviour cloning, DAgger rounds).
//! - [`healthcheck`]: `skycover healthcheck`, the container probe.
//! - [`plan`]: `skycover plan`, one `POST /v1/plan` through the service's code, no socket.
//! - [`mavlink`]: `skycover mavlink`, its arguments checked and turned into a
//!   [`crate::bridge::BridgeConfig`].

pub mod args;
pub mod commands;
pub mod healthcheck;
pub mod land;
pub mod mavlink;
pub mod plan;
pub mod train;
pub mod train_general;
pub mod train_nav;
