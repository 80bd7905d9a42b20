//! The learning core: deep reinforcement learning that knows nothing of UAVs.
//!
//! - [`nn`]: f32 MLP (ReLU hidden, tanh/identity output) with batched forward/backward on
//!   `matrixmultiply`, Adam, soft target updates.
//! - [`ddpg`]: DDPG (Lillicrap et al. 2016, Algorithm 1): actor, critic, targets, replay buffer,
//!   exploration noise, the [`ddpg::Env`] trait an environment implements, per-episode training.
//! - [`checkpoint`]: policy-only and full training-state encodings as safetensors bytes (no I/O).
//! - [`pendulum`]: Gymnasium's Pendulum-v1, as a check that the DDPG implementation learns.

pub mod checkpoint;
pub mod ddpg;
pub mod nn;
pub mod pendulum;
pub mod swarm_env;
