//! The core model: everything about a swarm over an interest field that does no I/O and knows
//! nothing of planners, learning, requests or the shells. It imports nothing above itself.
//!
//! - [`belief`]: what a swarm believes of a field it was not told, fitted to what it sensed;
//!   the world planners fly on when the field is unknown.
//! - [`cancel`]: cooperative cancellation: a flag the shell sets, which long loops poll.
//! - [`field`]: the interest field delta(p) and its gradient (Eq. 1-2).
//! - [`scenario`]: the scenario file format, defaults, validation and the bundled scenarios.
//! - [`swarm`]: one control period of motion, path sampling (Eq. 7) and energy (Eq. 5-6).
//! - [`connectivity`]: the radio graph and Dijkstra to the sink (Eq. 9).
//! - [`reward`]: the reward terms, kept separately, and the weighted reward.
//! - [`metrics`]: coverage metrics on a precomputed grid.
//! - [`world`]: a scenario prepared for stepping ([`World`]).
//! - [`state`]: the validated swarm state planners read ([`SwarmState`]), from per-UAV reports.
//! - [`shield`]: the connectivity shield that keeps learned (or any) commands from cutting a
//!   connected UAV off; planners and training both fly through it.
//! - [`zones`]: no flight into a no-fly zone, whatever was commanded; a UAV inside flies out.
//! - [`recovery`]: steering UAVs cut off (or only loosely connected) back toward the swarm.
//! - [`generate`]: seeded random scenarios in the style of the paper scenarios.
//! - [`geodesy`]: the scenario's optional geodetic origin, and local positions in WGS84.
//! - [`landing`]: landing on a moving platform: the UAV behind its velocity loop, the platform's
//!   trajectories, touchdown, measurement noise, and the landing scenario format.
//! - [`city`]: a city at the flight level (circular and rectangular buildings, no-fly zones), ray
//!   casting, collision tests, seeded random cities.
//! - [`navigation`]: one UAV in transit through a city: motion, rays, observation, rewards.

pub mod belief;
pub mod cancel;
pub mod city;
pub mod connectivity;
pub mod field;
pub mod generate;
pub mod geodesy;
pub mod landing;
pub mod metrics;
pub mod navigation;
pub mod recovery;
pub mod reward;
pub mod scenario;
pub mod shield;
pub mod state;
pub mod swarm;
pub mod track;
pub mod world;
pub mod zones;

pub use state::SwarmState;
pub use world::{Assessment, World};
