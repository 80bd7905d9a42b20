//! Deep Deterministic Policy Gradient (Lillicrap et al., "Continuous control with deep
//! reinforcement learning", ICLR 2016, Algorithm 1), independent of any particular environment.
//!
//! What it is for: training a deterministic policy `mu(s) in [-1, 1]^act_dim` for any
//! environment implementing [`Env`] (the UAV swarm later; Pendulum-v1 as a check now).
//!
//! Per environment step ([`Ddpg::train_episode`]):
//! 1. pick `a = clip(mu(s) + noise, -1, 1)` (uniform random actions during the warm-up),
//! 2. step the environment and store `(s, a, r, s', terminated)` in the replay ring,
//! 3. after warm-up, `updates_per_step` times: sample a uniform mini-batch, regress the critic
//!    on `y = r + gamma * (1 - terminated) * Q'(s', mu'(s'))` (MSE), take one actor step along
//!    `dQ/da * da/dtheta` (loss `-mean Q(s, mu(s))`, using the just-updated critic), and
//!    soft-update both targets with `tau`.
//!
//! Terminal handling: only `terminated` cuts the bootstrap. A `truncated` step (time limit)
//! still bootstraps from `s'`, as it should: the state is not terminal, the episode just ended.
//!
//! Determinism: all randomness (initial weights, warm-up actions, exploration noise, mini-batch
//! sampling) comes from one `ChaCha8Rng` seeded from [`DdpgConfig::seed`]; environment resets get
//! a second ChaCha8 stream of the same seed. Same seed and same environment -> bit-identical
//! training. Both RNG states are part of the checkpoint (see [`crate::learn::checkpoint`]).
//!
//! Not implemented from the paper: the critic's L2 weight decay (1e-2) and batch norm; modern
//! re-implementations (Stable-Baselines3, rl-zoo) drop both.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::nn::{Adam, Mlp, OutputActivation, Workspace};

/// Result of one environment step.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// Observation after the step, length [`Env::obs_dim`].
    pub obs: Vec<f32>,
    /// Reward for the transition.
    pub reward: f32,
    /// The new state is terminal (no bootstrapping from it).
    pub terminated: bool,
    /// The episode was cut short (time limit etc.); the new state is not terminal and is still
    /// bootstrapped from.
    pub truncated: bool,
}

/// An episodic environment with a continuous action box `[-1, 1]^act_dim`.
///
/// The environment maps the normalised action to its own units (Pendulum multiplies by 2 N m).
/// For bit-exact resume from a checkpoint, an episode's course must be a function of the
/// `rng` passed to [`Env::reset`] and the actions only (the trainer checkpoints between
/// episodes and does not store environment state).
pub trait Env {
    /// Length of an observation vector.
    fn obs_dim(&self) -> usize;
    /// Length of an action vector.
    fn act_dim(&self) -> usize;
    /// Start a new episode, drawing any randomness from `rng`; returns the first observation.
    fn reset(&mut self, rng: &mut ChaCha8Rng) -> Vec<f32>;
    /// Apply `action` (each entry in [-1, 1]) and advance one step.
    fn step(&mut self, action: &[f32]) -> Step;
}

/// Exploration noise added to the actor's output during training.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum NoiseConfig {
    /// No noise (pure exploitation; for tests).
    None,
    /// Independent `N(0, std^2)` per action entry and step. Default `std = 0.1`.
    Gaussian {
        /// Standard deviation, in normalised action units.
        std: f32,
    },
    /// Ornstein-Uhlenbeck process per action entry, reset to 0 at each episode start:
    /// `x += theta * (0 - x) * dt + sigma * sqrt(dt) * N(0, 1)`. Paper: theta 0.15, sigma 0.2,
    /// dt 1.
    OrnsteinUhlenbeck {
        /// Mean-reversion rate; paper 0.15.
        theta: f32,
        /// Diffusion; paper 0.2.
        sigma: f32,
        /// Time step of the discretisation; 1.0 (one environment step).
        dt: f32,
    },
}

impl NoiseConfig {
    /// The paper's OU noise: theta 0.15, sigma 0.2, dt 1.
    pub fn ou_default() -> Self {
        NoiseConfig::OrnsteinUhlenbeck {
            theta: 0.15,
            sigma: 0.2,
            dt: 1.0,
        }
    }
}

/// Every DDPG hyper-parameter, with its default. `DdpgConfig::default()` is the project's
/// setting for the swarm (docs/model.md: two hidden layers of 512, gamma 0.99, batch 64, Gaussian 0.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DdpgConfig {
    /// Hidden layer widths of the actor (ReLU). Default `[512, 512]` (docs/model.md; paper 400-300).
    pub actor_hidden: Vec<usize>,
    /// Hidden layer widths of the critic (ReLU); its input is `concat(state, action)`.
    /// Default `[512, 512]`.
    pub critic_hidden: Vec<usize>,
    /// Adam learning rate of the actor. Default 1e-4 (paper).
    pub actor_lr: f32,
    /// Adam learning rate of the critic. Default 1e-3 (paper).
    pub critic_lr: f32,
    /// Discount factor. Default 0.99 (paper).
    pub gamma: f32,
    /// Soft target update rate, `target = tau * online + (1 - tau) * target` after every
    /// gradient step. Default 0.005 (paper: 0.001; 0.005 as in TD3 / SB3).
    pub tau: f32,
    /// Mini-batch size. Default 64 (paper).
    pub batch_size: usize,
    /// Replay buffer capacity in transitions (a ring: the oldest is overwritten). Memory grows
    /// as it fills. Default 1_000_000 (paper).
    pub buffer_capacity: usize,
    /// Environment steps with uniformly random actions before the actor acts and learning
    /// starts. Default 1000.
    pub warmup_steps: u64,
    /// Gradient steps per environment step once learning has started. Default 1 (paper).
    pub updates_per_step: usize,
    /// Exploration noise. Default Gaussian, std 0.1 (docs/model.md).
    pub noise: NoiseConfig,
    /// Scale of the output layers' Xavier-uniform init (1.0 = plain Xavier; the paper's
    /// U(-3e-3, 3e-3) corresponds to about 0.03 for a 512 -> 40 layer). Default 1.0.
    pub final_layer_scale: f32,
    /// Episode step cap enforced by the trainer as a truncation (bootstrapped), on top of the
    /// environment's own limits; `None` = no cap. Default `None`.
    pub max_episode_steps: Option<usize>,
    /// Weight of a penalty on the actor's pre-tanh outputs, `lambda * mean_batch(sum z^2)`,
    /// added to the actor's loss: it keeps the tanh out of saturation, where it passes no
    /// gradient back. Default 0 (off: plain DDPG).
    pub actor_preact_penalty: f32,
    /// Seed of all randomness. Default 0.
    pub seed: u64,
}

impl Default for DdpgConfig {
    fn default() -> Self {
        Self {
            actor_hidden: vec![512, 512],
            critic_hidden: vec![512, 512],
            actor_lr: 1e-4,
            critic_lr: 1e-3,
            gamma: 0.99,
            tau: 0.005,
            batch_size: 64,
            buffer_capacity: 1_000_000,
            warmup_steps: 1000,
            updates_per_step: 1,
            noise: NoiseConfig::Gaussian { std: 0.1 },
            final_layer_scale: 1.0,
            max_episode_steps: None,
            actor_preact_penalty: 0.0,
            seed: 0,
        }
    }
}

/// A configuration or dimension that DDPG cannot run with.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DdpgError {
    /// A field is out of its valid range.
    #[error("invalid DDPG config: {0}")]
    InvalidConfig(String),
}

impl DdpgConfig {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), DdpgError> {
        let bad = |m: &str| Err(DdpgError::InvalidConfig(m.to_string()));
        if self.actor_hidden.contains(&0) || self.critic_hidden.contains(&0) {
            return bad("hidden layer widths must be positive");
        }
        if !(self.actor_lr.is_finite() && self.actor_lr > 0.0) {
            return bad("actor_lr must be finite and > 0");
        }
        if !(self.critic_lr.is_finite() && self.critic_lr > 0.0) {
            return bad("critic_lr must be finite and > 0");
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad("gamma must be in [0, 1]");
        }
        if !(self.tau > 0.0 && self.tau <= 1.0) {
            return bad("tau must be in (0, 1]");
        }
        if self.batch_size == 0 {
            return bad("batch_size must be > 0");
        }
        if self.buffer_capacity < self.batch_size {
            return bad("buffer_capacity must be >= batch_size");
        }
        if !(self.final_layer_scale.is_finite() && self.final_layer_scale > 0.0) {
            return bad("final_layer_scale must be finite and > 0");
        }
        if self.max_episode_steps == Some(0) {
            return bad("max_episode_steps must be > 0");
        }
        match self.noise {
            NoiseConfig::None => {}
            NoiseConfig::Gaussian { std } => {
                if !(std.is_finite() && std >= 0.0) {
                    return bad("noise std must be finite and >= 0");
                }
            }
            NoiseConfig::OrnsteinUhlenbeck { theta, sigma, dt } => {
                if !(theta.is_finite() && sigma.is_finite() && sigma >= 0.0 && dt > 0.0) {
                    return bad("OU noise needs finite theta, sigma >= 0, dt > 0");
                }
            }
        }
        Ok(())
    }
}

/// Fixed-capacity ring of transitions, stored as flat row-major arrays.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayBuffer {
    pub(crate) capacity: usize,
    pub(crate) obs_dim: usize,
    pub(crate) act_dim: usize,
    pub(crate) obs: Vec<f32>,
    pub(crate) act: Vec<f32>,
    pub(crate) rew: Vec<f32>,
    pub(crate) next_obs: Vec<f32>,
    /// 1.0 where the transition ended in a terminal state, else 0.0.
    pub(crate) term: Vec<f32>,
    /// Slot the next push writes (equals `len` until the ring is full).
    pub(crate) head: usize,
}

impl ReplayBuffer {
    /// An empty ring for `capacity` transitions (memory is allocated as it fills).
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize) -> Self {
        Self {
            capacity,
            obs_dim,
            act_dim,
            obs: Vec::new(),
            act: Vec::new(),
            rew: Vec::new(),
            next_obs: Vec::new(),
            term: Vec::new(),
            head: 0,
        }
    }

    /// Number of stored transitions.
    pub fn len(&self) -> usize {
        self.rew.len()
    }

    /// True when nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.rew.is_empty()
    }

    /// Capacity in transitions.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Store one transition, overwriting the oldest when full.
    pub fn push(&mut self, obs: &[f32], act: &[f32], rew: f32, next_obs: &[f32], terminated: bool) {
        assert_eq!(obs.len(), self.obs_dim);
        assert_eq!(next_obs.len(), self.obs_dim);
        assert_eq!(act.len(), self.act_dim);
        let t = if terminated { 1.0 } else { 0.0 };
        if self.len() < self.capacity {
            self.obs.extend_from_slice(obs);
            self.act.extend_from_slice(act);
            self.next_obs.extend_from_slice(next_obs);
            self.rew.push(rew);
            self.term.push(t);
        } else {
            let i = self.head;
            let (o, a) = (self.obs_dim, self.act_dim);
            self.obs[i * o..(i + 1) * o].copy_from_slice(obs);
            self.act[i * a..(i + 1) * a].copy_from_slice(act);
            self.next_obs[i * o..(i + 1) * o].copy_from_slice(next_obs);
            self.rew[i] = rew;
            self.term[i] = t;
        }
        self.head = (self.head + 1) % self.capacity;
    }
}

/// Statistics of one training episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeStats {
    /// 1-based index of this episode over the agent's lifetime.
    pub episode: u64,
    /// Undiscounted sum of rewards.
    pub ret: f64,
    /// Environment steps in the episode.
    pub steps: usize,
    /// Gradient steps taken during the episode.
    pub updates: usize,
    /// Mean critic MSE over those gradient steps (NaN when there were none).
    pub mean_critic_loss: f64,
    /// Mean actor loss `-mean Q(s, mu(s))` over those gradient steps (NaN when none).
    pub mean_actor_loss: f64,
    /// The episode ended in a terminal state (otherwise it was truncated).
    pub terminated: bool,
    /// Environment steps over the agent's lifetime, after this episode.
    pub total_steps: u64,
}

/// Losses of one gradient step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateStats {
    /// Critic mean squared TD error before its step.
    pub critic_loss: f64,
    /// Actor loss `-mean Q(s, mu(s))` before its step.
    pub actor_loss: f64,
}

/// Reusable buffers of the update (not part of the training state).
#[derive(Debug, Clone, Default)]
struct Scratch {
    ws_actor: Workspace,
    ws_critic: Workspace,
    ws_target: Workspace,
    s: Vec<f32>,
    a: Vec<f32>,
    r: Vec<f32>,
    s2: Vec<f32>,
    term: Vec<f32>,
    sa: Vec<f32>,
    y: Vec<f32>,
    dq: Vec<f32>,
    dsa: Vec<f32>,
    da: Vec<f32>,
    g_actor: Vec<f32>,
    g_critic: Vec<f32>,
}

/// A DDPG agent: networks, targets, optimisers, replay buffer, RNGs, noise and counters.
#[derive(Debug, Clone)]
pub struct Ddpg {
    pub(crate) cfg: DdpgConfig,
    pub(crate) obs_dim: usize,
    pub(crate) act_dim: usize,
    pub(crate) actor: Mlp,
    pub(crate) critic: Mlp,
    pub(crate) actor_target: Mlp,
    pub(crate) critic_target: Mlp,
    pub(crate) actor_opt: Adam,
    pub(crate) critic_opt: Adam,
    pub(crate) buffer: ReplayBuffer,
    pub(crate) rng: ChaCha8Rng,
    pub(crate) env_rng: ChaCha8Rng,
    pub(crate) ou: Vec<f32>,
    pub(crate) total_steps: u64,
    pub(crate) episodes: u64,
    scratch: Scratch,
}

/// One standard normal draw (Box-Muller, cosine branch; two uniforms per draw, no cached state).
pub fn standard_normal<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Stream of the environment-reset RNG (the agent's own RNG uses stream 0).
pub(crate) const ENV_STREAM: u64 = 1;

/// Layer widths `[input, hidden.., output]`.
pub(crate) fn sizes(input: usize, hidden: &[usize], output: usize) -> Vec<usize> {
    let mut s = Vec::with_capacity(hidden.len() + 2);
    s.push(input);
    s.extend_from_slice(hidden);
    s.push(output);
    s
}

impl Ddpg {
    /// A fresh agent for `obs_dim`-dimensional observations and `act_dim`-dimensional actions.
    /// Targets start as exact copies of the online networks.
    pub fn new(cfg: DdpgConfig, obs_dim: usize, act_dim: usize) -> Result<Self, DdpgError> {
        cfg.validate()?;
        if obs_dim == 0 || act_dim == 0 {
            return Err(DdpgError::InvalidConfig(
                "obs_dim and act_dim must be > 0".into(),
            ));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let mut env_rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        env_rng.set_stream(ENV_STREAM);
        let actor = Mlp::new(
            &sizes(obs_dim, &cfg.actor_hidden, act_dim),
            OutputActivation::Tanh,
            cfg.final_layer_scale,
            &mut rng,
        );
        let critic = Mlp::new(
            &sizes(obs_dim + act_dim, &cfg.critic_hidden, 1),
            OutputActivation::Identity,
            cfg.final_layer_scale,
            &mut rng,
        );
        Ok(Self::from_parts(
            cfg,
            obs_dim,
            act_dim,
            actor.clone(),
            critic.clone(),
            actor,
            critic,
            rng,
            env_rng,
        ))
    }

    /// Assemble an agent with fresh optimisers, empty buffer and zero counters.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn from_parts(
        cfg: DdpgConfig,
        obs_dim: usize,
        act_dim: usize,
        actor: Mlp,
        critic: Mlp,
        actor_target: Mlp,
        critic_target: Mlp,
        rng: ChaCha8Rng,
        env_rng: ChaCha8Rng,
    ) -> Self {
        let actor_opt = Adam::new(actor.num_params(), cfg.actor_lr);
        let critic_opt = Adam::new(critic.num_params(), cfg.critic_lr);
        let buffer = ReplayBuffer::new(cfg.buffer_capacity, obs_dim, act_dim);
        Self {
            obs_dim,
            act_dim,
            actor,
            critic,
            actor_target,
            critic_target,
            actor_opt,
            critic_opt,
            buffer,
            rng,
            env_rng,
            ou: vec![0.0; act_dim],
            total_steps: 0,
            episodes: 0,
            scratch: Scratch::default(),
            cfg,
        }
    }

    /// The configuration in force.
    pub fn config(&self) -> &DdpgConfig {
        &self.cfg
    }

    /// Observation width.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Action width.
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }

    /// The online actor `mu(s)`.
    pub fn actor(&self) -> &Mlp {
        &self.actor
    }

    /// The online critic `Q(s, a)`.
    pub fn critic(&self) -> &Mlp {
        &self.critic
    }

    /// The target actor `mu'`.
    pub fn actor_target(&self) -> &Mlp {
        &self.actor_target
    }

    /// The target critic `Q'`.
    pub fn critic_target(&self) -> &Mlp {
        &self.critic_target
    }

    /// The replay buffer.
    pub fn buffer(&self) -> &ReplayBuffer {
        &self.buffer
    }

    /// Environment steps taken over the agent's lifetime.
    pub fn total_steps(&self) -> u64 {
        self.total_steps
    }

    /// Episodes completed over the agent's lifetime.
    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    /// Deterministic policy action `mu(obs)`, each entry in [-1, 1].
    pub fn act(&self, obs: &[f32]) -> Vec<f32> {
        assert_eq!(obs.len(), self.obs_dim);
        let mut ws = Workspace::new();
        self.actor.forward(obs, 1, &mut ws).to_vec()
    }

    /// Training action: uniform in [-1, 1] during warm-up, else `clip(mu(obs) + noise, -1, 1)`.
    /// Advances the exploration noise state.
    pub fn explore(&mut self, obs: &[f32]) -> Vec<f32> {
        if self.total_steps < self.cfg.warmup_steps {
            return (0..self.act_dim)
                .map(|_| self.rng.random_range(-1.0f32..=1.0))
                .collect();
        }
        let mut a = {
            let ws = &mut self.scratch.ws_actor;
            self.actor.forward(obs, 1, ws).to_vec()
        };
        match self.cfg.noise {
            NoiseConfig::None => {}
            NoiseConfig::Gaussian { std } => {
                for v in &mut a {
                    *v += std * standard_normal(&mut self.rng) as f32;
                }
            }
            NoiseConfig::OrnsteinUhlenbeck { theta, sigma, dt } => {
                for (v, x) in a.iter_mut().zip(self.ou.iter_mut()) {
                    let n = standard_normal(&mut self.rng) as f32;
                    *x += theta * (0.0 - *x) * dt + sigma * dt.sqrt() * n;
                    *v += *x;
                }
            }
        }
        for v in &mut a {
            *v = v.clamp(-1.0, 1.0);
        }
        a
    }

    /// Store a transition in the replay buffer.
    pub fn observe(&mut self, obs: &[f32], act: &[f32], reward: f32, next: &[f32], term: bool) {
        self.buffer.push(obs, act, reward, next, term);
    }

    /// True once warm-up is over and the buffer holds at least one mini-batch.
    pub fn learning(&self) -> bool {
        self.total_steps >= self.cfg.warmup_steps && self.buffer.len() >= self.cfg.batch_size
    }

    /// One gradient step on critic and actor plus the soft target updates (Algorithm 1's inner
    /// loop). Panics if the buffer holds fewer transitions than a mini-batch.
    pub fn update(&mut self) -> UpdateStats {
        let b = self.cfg.batch_size;
        let (od, ad) = (self.obs_dim, self.act_dim);
        let sd = od + ad;
        let n = self.buffer.len();
        assert!(n >= b, "replay buffer holds {n} < batch {b} transitions");
        let Self {
            cfg,
            actor,
            critic,
            actor_target,
            critic_target,
            actor_opt,
            critic_opt,
            buffer,
            rng,
            scratch: sc,
            ..
        } = self;

        // Uniform mini-batch (with replacement).
        sc.s.resize(b * od, 0.0);
        sc.s2.resize(b * od, 0.0);
        sc.a.resize(b * ad, 0.0);
        sc.r.resize(b, 0.0);
        sc.term.resize(b, 0.0);
        for i in 0..b {
            let j = rng.random_range(0..n);
            sc.s[i * od..(i + 1) * od].copy_from_slice(&buffer.obs[j * od..(j + 1) * od]);
            sc.s2[i * od..(i + 1) * od].copy_from_slice(&buffer.next_obs[j * od..(j + 1) * od]);
            sc.a[i * ad..(i + 1) * ad].copy_from_slice(&buffer.act[j * ad..(j + 1) * ad]);
            sc.r[i] = buffer.rew[j];
            sc.term[i] = buffer.term[j];
        }

        // Targets y = r + gamma (1 - term) Q'(s', mu'(s')).
        sc.sa.resize(b * sd, 0.0);
        {
            let a2 = actor_target.forward(&sc.s2, b, &mut sc.ws_target);
            for i in 0..b {
                let row = &mut sc.sa[i * sd..(i + 1) * sd];
                row[..od].copy_from_slice(&sc.s2[i * od..(i + 1) * od]);
                row[od..].copy_from_slice(&a2[i * ad..(i + 1) * ad]);
            }
        }
        sc.y.resize(b, 0.0);
        {
            let q2 = critic_target.forward(&sc.sa, b, &mut sc.ws_target);
            for (((y, &r), &t), &q) in sc.y.iter_mut().zip(&sc.r).zip(&sc.term).zip(q2) {
                *y = r + cfg.gamma * (1.0 - t) * q;
            }
        }

        // Critic: minimise mean (Q(s, a) - y)^2.
        for i in 0..b {
            let row = &mut sc.sa[i * sd..(i + 1) * sd];
            row[..od].copy_from_slice(&sc.s[i * od..(i + 1) * od]);
            row[od..].copy_from_slice(&sc.a[i * ad..(i + 1) * ad]);
        }
        sc.dq.resize(b, 0.0);
        let mut critic_loss = 0.0f64;
        {
            let q = critic.forward(&sc.sa, b, &mut sc.ws_critic);
            for ((d, &qv), &y) in sc.dq.iter_mut().zip(q).zip(&sc.y) {
                let e = qv - y;
                critic_loss += (e as f64) * (e as f64);
                *d = 2.0 * e / b as f32;
            }
        }
        critic_loss /= b as f64;
        sc.g_critic.resize(critic.num_params(), 0.0);
        critic.backward(&mut sc.ws_critic, &sc.dq, Some(&mut sc.g_critic), None);
        critic_opt.step(critic.params_mut(), &sc.g_critic);

        // Actor: minimise -mean Q(s, mu(s)) through the updated critic.
        {
            let a_pi = actor.forward(&sc.s, b, &mut sc.ws_actor);
            for i in 0..b {
                sc.sa[i * sd + od..(i + 1) * sd].copy_from_slice(&a_pi[i * ad..(i + 1) * ad]);
            }
        }
        let mut actor_loss = 0.0f64;
        {
            let q = critic.forward(&sc.sa, b, &mut sc.ws_critic);
            for &v in q {
                actor_loss -= v as f64;
            }
        }
        actor_loss /= b as f64;
        sc.dq.fill(-1.0 / b as f32);
        sc.dsa.resize(b * sd, 0.0);
        critic.backward(&mut sc.ws_critic, &sc.dq, None, Some(&mut sc.dsa));
        sc.da.resize(b * ad, 0.0);
        for i in 0..b {
            sc.da[i * ad..(i + 1) * ad].copy_from_slice(&sc.dsa[i * sd + od..(i + 1) * sd]);
        }
        if cfg.actor_preact_penalty > 0.0 {
            // d/da of lambda z^2 / b with z = atanh(a); the tanh's backward multiplies by
            // (1 - a^2), leaving 2 lambda z / b at the pre-activation.
            let k = 2.0 * cfg.actor_preact_penalty / b as f32;
            for (d, &a) in sc.da.iter_mut().zip(sc.ws_actor.output()) {
                let a = a.clamp(-1.0 + 1e-6, 1.0 - 1e-6);
                *d += k * a.atanh() / (1.0 - a * a);
            }
        }
        sc.g_actor.resize(actor.num_params(), 0.0);
        actor.backward(&mut sc.ws_actor, &sc.da, Some(&mut sc.g_actor), None);
        actor_opt.step(actor.params_mut(), &sc.g_actor);

        actor_target.soft_update_from(actor, cfg.tau);
        critic_target.soft_update_from(critic, cfg.tau);
        UpdateStats {
            critic_loss,
            actor_loss,
        }
    }

    /// Run one training episode on `env`: reset (from the agent's environment RNG), act with
    /// exploration, store every transition and learn after every step once [`Ddpg::learning`].
    pub fn train_episode<E: Env + ?Sized>(&mut self, env: &mut E) -> EpisodeStats {
        assert_eq!(
            env.obs_dim(),
            self.obs_dim,
            "env obs_dim differs from the agent's"
        );
        assert_eq!(
            env.act_dim(),
            self.act_dim,
            "env act_dim differs from the agent's"
        );
        let mut obs = env.reset(&mut self.env_rng);
        self.ou.fill(0.0);
        let (mut ret, mut steps, mut updates) = (0.0f64, 0usize, 0usize);
        let (mut closs, mut aloss) = (0.0f64, 0.0f64);
        let terminated = loop {
            let a = self.explore(&obs);
            let st = env.step(&a);
            self.buffer
                .push(&obs, &a, st.reward, &st.obs, st.terminated);
            self.total_steps += 1;
            steps += 1;
            ret += st.reward as f64;
            if self.learning() {
                for _ in 0..self.cfg.updates_per_step {
                    let u = self.update();
                    closs += u.critic_loss;
                    aloss += u.actor_loss;
                    updates += 1;
                }
            }
            obs = st.obs;
            let capped = self.cfg.max_episode_steps.is_some_and(|m| steps >= m);
            if st.terminated || st.truncated || capped {
                break st.terminated;
            }
        };
        self.episodes += 1;
        let mean = |s: f64| {
            if updates > 0 {
                s / updates as f64
            } else {
                f64::NAN
            }
        };
        EpisodeStats {
            episode: self.episodes,
            ret,
            steps,
            updates,
            mean_critic_loss: mean(closs),
            mean_actor_loss: mean(aloss),
            terminated,
            total_steps: self.total_steps,
        }
    }

    /// Returns of `episodes` episodes of the deterministic policy (no noise, no learning), with
    /// resets drawn from `rng` (not the agent's RNGs, so evaluation does not change training).
    pub fn evaluate<E: Env + ?Sized>(
        &self,
        env: &mut E,
        episodes: usize,
        rng: &mut ChaCha8Rng,
    ) -> Vec<f64> {
        let mut ws = Workspace::new();
        (0..episodes)
            .map(|_| {
                let mut obs = env.reset(rng);
                let (mut ret, mut steps) = (0.0f64, 0usize);
                loop {
                    let a = self.actor.forward(&obs, 1, &mut ws).to_vec();
                    let st = env.step(&a);
                    ret += st.reward as f64;
                    steps += 1;
                    obs = st.obs;
                    let capped = self.cfg.max_episode_steps.is_some_and(|m| steps >= m);
                    if st.terminated || st.truncated || capped {
                        break ret;
                    }
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One-step bandit: obs [1], reward = 1 - (a - 0.5)^2, always terminated.
    struct Bandit;
    impl Env for Bandit {
        fn obs_dim(&self) -> usize {
            1
        }
        fn act_dim(&self) -> usize {
            1
        }
        fn reset(&mut self, _rng: &mut ChaCha8Rng) -> Vec<f32> {
            vec![1.0]
        }
        fn step(&mut self, a: &[f32]) -> Step {
            Step {
                obs: vec![1.0],
                reward: 1.0 - (a[0] - 0.5) * (a[0] - 0.5),
                terminated: true,
                truncated: false,
            }
        }
    }

    fn small_cfg() -> DdpgConfig {
        DdpgConfig {
            actor_hidden: vec![16],
            critic_hidden: vec![32],
            actor_lr: 1e-2,
            critic_lr: 1e-2,
            batch_size: 16,
            buffer_capacity: 1000,
            warmup_steps: 64,
            ..DdpgConfig::default()
        }
    }

    #[test]
    fn learn_ddpg_config_defaults_and_validation() {
        let c = DdpgConfig::default();
        assert_eq!(c.actor_hidden, vec![512, 512]);
        assert_eq!((c.gamma, c.tau, c.batch_size), (0.99, 0.005, 64));
        assert_eq!(c.noise, NoiseConfig::Gaussian { std: 0.1 });
        assert!(c.validate().is_ok());
        let bad = DdpgConfig {
            gamma: 1.5,
            ..c.clone()
        };
        assert!(bad.validate().is_err());
        let bad = DdpgConfig {
            buffer_capacity: 10,
            ..c
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn learn_replay_ring_overwrites_oldest() {
        let mut rb = ReplayBuffer::new(3, 1, 1);
        for i in 0..5 {
            let x = i as f32;
            rb.push(&[x], &[x], x, &[x + 1.0], i == 4);
        }
        assert_eq!(rb.len(), 3);
        // Slots: 0 <- 3, 1 <- 4, 2 <- 2.
        assert_eq!(rb.rew, vec![3.0, 4.0, 2.0]);
        assert_eq!(rb.term, vec![0.0, 1.0, 0.0]);
        assert_eq!(rb.head, 2);
    }

    #[test]
    fn learn_standard_normal_moments() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| standard_normal(&mut rng)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n as f64;
        // Standard error of the mean is 1/sqrt(n) ~ 0.0022; of the variance ~ sqrt(2/n) ~ 0.003.
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.015, "{var}");
    }

    /// Terminal transitions must not bootstrap; truncated ones must. With gamma = 1, a critic
    /// trained on a single transition with r = 0 from a state whose Q' is large converges to
    /// 0 if terminated, and follows Q' if not.
    #[test]
    fn learn_terminal_vs_truncated_targets() {
        for term in [true, false] {
            let cfg = DdpgConfig {
                gamma: 1.0,
                tau: 1e-9, // targets stay at their initial values
                noise: NoiseConfig::None,
                ..small_cfg()
            };
            let mut ag = Ddpg::new(cfg, 1, 1).unwrap();
            // Make the target critic output a constant 5 (zero weights in the last layer).
            let last = *ag.critic_target.layer_ranges().last().unwrap();
            let p = ag.critic_target.params_mut();
            p[last.weight..last.bias].fill(0.0);
            p[last.bias] = 5.0;
            for _ in 0..16 {
                ag.observe(&[1.0], &[0.0], 0.0, &[2.0], term);
            }
            for _ in 0..300 {
                ag.update();
            }
            let q = ag.critic.forward(&[1.0, 0.0], 1, &mut Workspace::new())[0];
            let want = if term { 0.0 } else { 5.0 };
            assert!((q - want).abs() < 0.1, "term={term}: Q={q}, want {want}");
        }
    }

    #[test]
    fn learn_ddpg_solves_bandit() {
        let mut ag = Ddpg::new(small_cfg(), 1, 1).unwrap();
        let mut env = Bandit;
        for _ in 0..600 {
            ag.train_episode(&mut env);
        }
        let a = ag.act(&[1.0])[0];
        assert!((a - 0.5).abs() < 0.1, "policy action {a}, optimum 0.5");
    }

    #[test]
    fn learn_ddpg_same_seed_same_training() {
        let run = |seed| {
            let mut ag = Ddpg::new(
                DdpgConfig {
                    seed,
                    ..small_cfg()
                },
                1,
                1,
            )
            .unwrap();
            let mut env = Bandit;
            let rets: Vec<f64> = (0..100).map(|_| ag.train_episode(&mut env).ret).collect();
            (rets, ag.actor.params().to_vec())
        };
        assert_eq!(run(1), run(1));
        assert_ne!(run(1).1, run(2).1);
    }
}
