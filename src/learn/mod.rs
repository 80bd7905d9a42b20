//! The learning core: deep reinforcement learning that knows nothing of UAVs.
//!
//! - [`nn`]: f32 MLP (ReLU hidden, tanh/identity output) with batched forward/backward on
//!   `matrixmultiply`, Adam, soft target updates.
//! - [`ddpg`]: DDPG (Lillicrap et al. 2016, Algorithm 1): actor, critic, targets, replay buffer,
//!   exploration noise, the [`ddpg::Env`] trait an environment implements, per-episode training.
//! - [`dqn`]: DQN over a finite action set (replay, target network, epsilon-greedy, Double-DQN).
//! - [`lstm`]: a one-layer LSTM, forward and backward through time on `matrixmultiply`.
//! - [`rdpg`]: fast recurrent DPG: LSTM actor and critic trained on sampled sub-sequences.
//! - [`finetune`]: DDPG from demonstrations for one actor shared by a swarm of any size
//!   (centralised mean-field critic, demonstrations kept in the replay, decaying imitation term).
//! - [`imitation`]: supervised fitting of a network to an expert's answers (behaviour cloning,
//!   DAgger).
//! - [`checkpoint`]: policy-only and full training-state encodings as safetensors bytes (no I/O).
//! - [`env`]: the environments the learners train on (the swarm, Pendulum-v1). They are the only
//!   part of `learn` that knows the model; the algorithms above see only [`ddpg::Env`].

pub mod checkpoint;
pub mod ddpg;
pub mod dqn;
pub mod env;
pub mod finetune;
pub mod imitation;
pub mod lstm;
pub mod nn;
pub mod rdpg;
