//! Deep Q-Network (Mnih et al. 2015) over a finite set of actions, independent of any
//! particular environment.
//!
//! The environment is any [`Env`] with a continuous action box; [`DqnConfig::actions`] lists the
//! action vectors the network chooses between (for navigation: yaw right, straight, yaw left).
//! Per environment step ([`Dqn::train_episode`]): epsilon-greedy choice (epsilon decays linearly
//! from [`DqnConfig::epsilon_start`] to [`DqnConfig::epsilon_end`]), the transition into the
//! replay ring, then after warm-up `updates_per_step` mini-batch steps on the Huber loss of
//! `Q(s, a) - y` with `y = r + gamma (1 - terminated) Q'(s', argmax_a' Q'(s', a'))`, or with the
//! Double-DQN target `Q'(s', argmax_a' Q(s', a'))` (van Hasselt et al. 2016) when
//! [`DqnConfig::double`]. The target network is copied from the online one every
//! [`DqnConfig::target_update_every`] gradient steps.
//!
//! Determinism as in [`crate::learn::ddpg`]: one ChaCha8 stream for the agent, a second (stream
//! 1) for environment resets; both are checkpointed.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::ddpg::{sizes, Env, EpisodeStats, ReplayBuffer, ENV_STREAM};
use super::nn::{Adam, Mlp, OutputActivation, Workspace};

/// Every DQN hyper-parameter, with its default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DqnConfig {
    /// The action vectors, one per network output. Default `[[-1], [0], [1]]`.
    pub actions: Vec<Vec<f32>>,
    /// Hidden layer widths (ReLU). Default `[128, 128]`.
    pub hidden: Vec<usize>,
    /// Adam learning rate. Default 5e-4.
    pub lr: f32,
    /// Discount factor. Default 0.99 (the AirSim source: 0.9).
    pub gamma: f32,
    /// Mini-batch size. Default 64 (the AirSim source: 32).
    pub batch_size: usize,
    /// Replay capacity in transitions. Default 100_000.
    pub buffer_capacity: usize,
    /// Environment steps of uniformly random actions before learning starts. Default 1000.
    pub warmup_steps: u64,
    /// Exploration probability at the start. Default 1.0 (the AirSim source).
    pub epsilon_start: f32,
    /// Exploration probability after the decay. Default 0.05 (the AirSim source: 0.1).
    pub epsilon_end: f32,
    /// Environment steps over which epsilon decays linearly. Default 30_000.
    pub epsilon_decay_steps: u64,
    /// Gradient steps between hard copies of the online network into the target. Default 1000.
    pub target_update_every: u64,
    /// Double-DQN targets. Default true.
    pub double: bool,
    /// Gradient steps per environment step once learning. Default 1.
    pub updates_per_step: usize,
    /// Huber loss threshold (|error| beyond it is penalised linearly). Default 1.0.
    pub huber_delta: f32,
    /// Scale of the output layer's Xavier init. Default 1.0.
    pub final_layer_scale: f32,
    /// Seed of all randomness. Default 0.
    pub seed: u64,
}

impl Default for DqnConfig {
    fn default() -> Self {
        DqnConfig {
            actions: vec![vec![-1.0], vec![0.0], vec![1.0]],
            hidden: vec![128, 128],
            lr: 5e-4,
            gamma: 0.99,
            batch_size: 64,
            buffer_capacity: 100_000,
            warmup_steps: 1000,
            epsilon_start: 1.0,
            epsilon_end: 0.05,
            epsilon_decay_steps: 30_000,
            target_update_every: 1000,
            double: true,
            updates_per_step: 1,
            huber_delta: 1.0,
            final_layer_scale: 1.0,
            seed: 0,
        }
    }
}

impl DqnConfig {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), String> {
        if self.actions.len() < 2 {
            return Err("DQN needs at least two actions".into());
        }
        let w = self.actions[0].len();
        if w == 0
            || self
                .actions
                .iter()
                .any(|a| a.len() != w || a.iter().any(|v| !v.is_finite() || v.abs() > 1.0))
        {
            return Err("actions must be equally long vectors with entries in [-1, 1]".into());
        }
        if self.hidden.contains(&0) {
            return Err("hidden layer widths must be positive".into());
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return Err("lr must be finite and > 0".into());
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return Err("gamma must be in [0, 1]".into());
        }
        if self.batch_size == 0 || self.buffer_capacity < self.batch_size {
            return Err("batch_size must be > 0 and <= buffer_capacity".into());
        }
        if !((0.0..=1.0).contains(&self.epsilon_start) && (0.0..=1.0).contains(&self.epsilon_end)) {
            return Err("epsilon_start and epsilon_end must be in [0, 1]".into());
        }
        if self.target_update_every == 0 {
            return Err("target_update_every must be > 0".into());
        }
        if !(self.huber_delta.is_finite() && self.huber_delta > 0.0) {
            return Err("huber_delta must be finite and > 0".into());
        }
        if !(self.final_layer_scale.is_finite() && self.final_layer_scale > 0.0) {
            return Err("final_layer_scale must be finite and > 0".into());
        }
        Ok(())
    }
}

#[derive(Debug, Clone, Default)]
struct Scratch {
    ws: Workspace,
    ws_next: Workspace,
    s: Vec<f32>,
    s2: Vec<f32>,
    a: Vec<usize>,
    r: Vec<f32>,
    term: Vec<f32>,
    y: Vec<f32>,
    best: Vec<usize>,
    dq: Vec<f32>,
    g: Vec<f32>,
}

/// A DQN agent: online and target Q networks, Adam, replay, RNGs and counters.
#[derive(Debug, Clone)]
pub struct Dqn {
    pub(crate) cfg: DqnConfig,
    pub(crate) obs_dim: usize,
    pub(crate) q: Mlp,
    pub(crate) q_target: Mlp,
    pub(crate) opt: Adam,
    /// Transitions; the action slot holds the action's index as f32.
    pub(crate) buffer: ReplayBuffer,
    pub(crate) rng: ChaCha8Rng,
    pub(crate) env_rng: ChaCha8Rng,
    pub(crate) total_steps: u64,
    pub(crate) episodes: u64,
    pub(crate) updates: u64,
    scratch: Scratch,
}

/// Index of the largest entry (the first on ties).
pub fn argmax(v: &[f32]) -> usize {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[best] {
            best = i;
        }
    }
    best
}

impl Dqn {
    /// A fresh agent for `obs_dim`-wide observations.
    pub fn new(cfg: DqnConfig, obs_dim: usize) -> Result<Self, String> {
        cfg.validate()?;
        if obs_dim == 0 {
            return Err("obs_dim must be > 0".into());
        }
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let mut env_rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        env_rng.set_stream(ENV_STREAM);
        let q = Mlp::new(
            &sizes(obs_dim, &cfg.hidden, cfg.actions.len()),
            OutputActivation::Identity,
            cfg.final_layer_scale,
            &mut rng,
        );
        Ok(Self::from_parts(cfg, obs_dim, q.clone(), q, rng, env_rng))
    }

    pub(crate) fn from_parts(
        cfg: DqnConfig,
        obs_dim: usize,
        q: Mlp,
        q_target: Mlp,
        rng: ChaCha8Rng,
        env_rng: ChaCha8Rng,
    ) -> Self {
        Dqn {
            opt: Adam::new(q.num_params(), cfg.lr),
            buffer: ReplayBuffer::new(cfg.buffer_capacity, obs_dim, 1),
            obs_dim,
            q,
            q_target,
            rng,
            env_rng,
            total_steps: 0,
            episodes: 0,
            updates: 0,
            scratch: Scratch::default(),
            cfg,
        }
    }

    /// The configuration in force.
    pub fn config(&self) -> &DqnConfig {
        &self.cfg
    }

    /// The online Q network (`obs -> one value per action`).
    pub fn q_net(&self) -> &Mlp {
        &self.q
    }

    /// Episodes completed.
    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    /// Environment steps taken.
    pub fn total_steps(&self) -> u64 {
        self.total_steps
    }

    /// Exploration probability at the current step.
    pub fn epsilon(&self) -> f32 {
        let c = &self.cfg;
        let frac = (self.total_steps.saturating_sub(c.warmup_steps) as f64
            / c.epsilon_decay_steps.max(1) as f64)
            .min(1.0) as f32;
        c.epsilon_start + (c.epsilon_end - c.epsilon_start) * frac
    }

    /// Greedy action index for `obs`.
    pub fn act_index(&self, obs: &[f32]) -> usize {
        argmax(self.q.forward(obs, 1, &mut Workspace::new()))
    }

    fn explore(&mut self, obs: &[f32]) -> usize {
        let n = self.cfg.actions.len();
        if self.total_steps < self.cfg.warmup_steps || self.rng.random::<f32>() < self.epsilon() {
            return self.rng.random_range(0..n);
        }
        argmax(self.q.forward(obs, 1, &mut self.scratch.ws))
    }

    /// One gradient step on a uniform mini-batch; returns the mean Huber loss.
    pub fn update(&mut self) -> f64 {
        let b = self.cfg.batch_size;
        let od = self.obs_dim;
        let na = self.cfg.actions.len();
        let n = self.buffer.len();
        assert!(n >= b, "replay buffer holds {n} < batch {b} transitions");
        let Self {
            cfg,
            q,
            q_target,
            opt,
            buffer,
            rng,
            scratch: sc,
            ..
        } = self;
        sc.s.resize(b * od, 0.0);
        sc.s2.resize(b * od, 0.0);
        sc.a.resize(b, 0);
        sc.r.resize(b, 0.0);
        sc.term.resize(b, 0.0);
        for i in 0..b {
            let j = rng.random_range(0..n);
            sc.s[i * od..(i + 1) * od].copy_from_slice(&buffer.obs[j * od..(j + 1) * od]);
            sc.s2[i * od..(i + 1) * od].copy_from_slice(&buffer.next_obs[j * od..(j + 1) * od]);
            sc.a[i] = buffer.act[j] as usize;
            sc.r[i] = buffer.rew[j];
            sc.term[i] = buffer.term[j];
        }
        // Which action the target evaluates: argmax of the online net (double) or the target.
        sc.best.resize(b, 0);
        if cfg.double {
            let qn = q.forward(&sc.s2, b, &mut sc.ws_next);
            for (i, best) in sc.best.iter_mut().enumerate() {
                *best = argmax(&qn[i * na..(i + 1) * na]);
            }
        }
        sc.y.resize(b, 0.0);
        {
            let qt = q_target.forward(&sc.s2, b, &mut sc.ws_next);
            for i in 0..b {
                let row = &qt[i * na..(i + 1) * na];
                let a2 = if cfg.double { sc.best[i] } else { argmax(row) };
                sc.y[i] = sc.r[i] + cfg.gamma * (1.0 - sc.term[i]) * row[a2];
            }
        }
        sc.dq.clear();
        sc.dq.resize(b * na, 0.0);
        let mut loss = 0.0f64;
        {
            let qv = q.forward(&sc.s, b, &mut sc.ws);
            let d = cfg.huber_delta;
            for i in 0..b {
                let e = qv[i * na + sc.a[i]] - sc.y[i];
                let (l, g) = if e.abs() <= d {
                    (0.5 * e * e, e)
                } else {
                    (d * (e.abs() - 0.5 * d), d * e.signum())
                };
                loss += l as f64;
                sc.dq[i * na + sc.a[i]] = g / b as f32;
            }
        }
        sc.g.resize(q.num_params(), 0.0);
        q.backward(&mut sc.ws, &sc.dq, Some(&mut sc.g), None);
        opt.step(q.params_mut(), &sc.g);
        self.updates += 1;
        if self.updates.is_multiple_of(self.cfg.target_update_every) {
            self.q_target.params_mut().copy_from_slice(self.q.params());
        }
        loss / b as f64
    }

    /// One training episode (reset from the agent's environment RNG); `max_steps` caps it as a
    /// truncation on top of the environment's own limit.
    pub fn train_episode<E: Env + ?Sized>(
        &mut self,
        env: &mut E,
        max_steps: Option<usize>,
    ) -> EpisodeStats {
        assert_eq!(env.obs_dim(), self.obs_dim, "env obs_dim differs");
        assert_eq!(
            env.act_dim(),
            self.cfg.actions[0].len(),
            "env act_dim differs"
        );
        let mut obs = env.reset(&mut self.env_rng);
        let (mut ret, mut steps, mut updates, mut loss) = (0.0f64, 0usize, 0usize, 0.0f64);
        let terminated = loop {
            let k = self.explore(&obs);
            let st = env.step(&self.cfg.actions[k].clone());
            self.buffer
                .push(&obs, &[k as f32], st.reward, &st.obs, st.terminated);
            self.total_steps += 1;
            steps += 1;
            ret += st.reward as f64;
            if self.total_steps >= self.cfg.warmup_steps && self.buffer.len() >= self.cfg.batch_size
            {
                for _ in 0..self.cfg.updates_per_step {
                    loss += self.update();
                    updates += 1;
                }
            }
            obs = st.obs;
            if st.terminated || st.truncated || max_steps.is_some_and(|m| steps >= m) {
                break st.terminated;
            }
        };
        self.episodes += 1;
        EpisodeStats {
            episode: self.episodes,
            ret,
            steps,
            updates,
            mean_critic_loss: if updates > 0 {
                loss / updates as f64
            } else {
                f64::NAN
            },
            mean_actor_loss: f64::NAN,
            terminated,
            total_steps: self.total_steps,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::ddpg::Step;

    /// A corridor of 5 cells: start in the middle, reward +1 at the right end, -1 at the left,
    /// -0.01 a step. Action 0 moves left, 1 stays, 2 moves right.
    struct Corridor(i32);
    impl Env for Corridor {
        fn obs_dim(&self) -> usize {
            5
        }
        fn act_dim(&self) -> usize {
            1
        }
        fn reset(&mut self, _rng: &mut ChaCha8Rng) -> Vec<f32> {
            self.0 = 2;
            self.obs()
        }
        fn step(&mut self, a: &[f32]) -> Step {
            self.0 += a[0].round() as i32;
            let (reward, terminated) = match self.0 {
                4 => (1.0, true),
                0 => (-1.0, true),
                _ => (-0.01, false),
            };
            Step {
                obs: self.obs(),
                reward,
                terminated,
                truncated: false,
            }
        }
    }
    impl Corridor {
        fn obs(&self) -> Vec<f32> {
            let mut o = vec![0.0; 5];
            o[self.0.clamp(0, 4) as usize] = 1.0;
            o
        }
    }

    fn cfg(double: bool) -> DqnConfig {
        DqnConfig {
            hidden: vec![32],
            lr: 1e-2,
            batch_size: 32,
            buffer_capacity: 5000,
            warmup_steps: 200,
            epsilon_decay_steps: 1000,
            target_update_every: 50,
            double,
            gamma: 0.9,
            ..DqnConfig::default()
        }
    }

    #[test]
    fn learn_dqn_solves_corridor_both_targets() {
        for double in [false, true] {
            let mut ag = Dqn::new(cfg(double), 5).unwrap();
            let mut env = Corridor(2);
            for _ in 0..300 {
                ag.train_episode(&mut env, Some(50));
            }
            for cell in 1..4 {
                let mut o = vec![0.0; 5];
                o[cell] = 1.0;
                assert_eq!(ag.act_index(&o), 2, "double={double}: cell {cell}");
            }
            // Q values near the discounted returns: from cell 3, right gives +1 now.
            let q =
                ag.q.forward(&[0.0, 0.0, 0.0, 1.0, 0.0], 1, &mut Workspace::new())[2];
            assert!((q - 1.0).abs() < 0.15, "double={double}: Q(3, right) = {q}");
        }
    }

    #[test]
    fn learn_dqn_double_target_uses_online_argmax() {
        // One transition s -> s' with r = 0, gamma = 1, not terminal. Online net prefers action 0
        // at s', the target net values action 0 at 1 and action 1 at 5: double -> y = 1, plain
        // -> y = 5.
        for (double, want) in [(true, 1.0f32), (false, 5.0)] {
            let mut c = cfg(double);
            c.gamma = 1.0;
            c.actions = vec![vec![0.0], vec![1.0]];
            c.batch_size = 1;
            c.lr = 1e-3;
            let mut ag = Dqn::new(c, 1).unwrap();
            let last = *ag.q.layer_ranges().last().unwrap();
            for (net, b) in [(&mut ag.q, [3.0, 0.0]), (&mut ag.q_target, [1.0, 5.0])] {
                let p = net.params_mut();
                p[last.weight..last.bias].fill(0.0);
                p[last.bias..last.bias + 2].copy_from_slice(&b);
            }
            ag.buffer.push(&[1.0], &[0.0], 0.0, &[1.0], false);
            // Huber loss with Q = 3 (online, action 0): y = 1 and y = 5 give the same loss;
            // tell them apart by the sign of the bias step (Adam's first step is -lr sign(g)).
            let before = ag.q.params()[last.bias];
            ag.update();
            let after = ag.q.params()[last.bias];
            assert!(
                (after < before) == (want < 3.0),
                "double={double}: bias {before} -> {after}"
            );
        }
    }
}
