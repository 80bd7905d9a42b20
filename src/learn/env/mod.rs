//! Environments for the learners in [`crate::learn`], one module each.
//!
//! - [`swarm`]: the swarm model of a scenario as a DDPG environment (state encoding, action
//!   decoding, optional connectivity shield), what `skycover train` learns on.
//! - [`general`]: what the general swarm policy reads about each UAV (local, scale-free
//!   features) and answers, and the demonstrations it imitates.
//! - [`landing`]: landing on a moving platform (the landing paper's state, action and shaping
//!   reward), what `skycover train-land` learns on.
//! - [`nav`]: one UAV in transit through a random city (rays, goal bearing), what
//!   `skycover train-nav` learns on with DQN, DDPG or RDPG.
//! - [`pendulum`]: Gymnasium's Pendulum-v1, a check that the DDPG implementation learns; not used
//!   by any service path.

pub mod general;
pub mod landing;
pub mod nav;
pub mod pendulum;
pub mod swarm;
