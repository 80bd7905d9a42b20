//! Fast recurrent deterministic policy gradient: DDPG with an LSTM actor `mu(h_t)` and an LSTM
//! critic `Q(h_t, a_t)` over the history `h_t = [o_0, a_0, .., a_(t-1), o_t]`, for environments
//! the agent sees only part of (Heess et al. 2015's RDPG; the "fast" variant of the navigation
//! source trains on independently sampled sub-sequences instead of whole episodes, so that
//! consecutive samples in a mini-batch are not correlated).
//!
//! The history is the last [`RdpgConfig::window`] steps: each step's LSTM input is
//! `concat(o_t, a_(t-1))` (`a_(-1) = 0`), the state starts at zero at the window's first step
//! (or at the episode's start, if later). The agent acts the same way ([`RecurrentPolicy`]), so
//! training and acting see the same function of the history.
//!
//! Per update: sample `batch_size` steps `t` uniformly from the replay ring; the critic regresses
//! `Q(h_t, a_t)` on `y = r_t + gamma (1 - terminated) Q'(h_(t+1), mu'(h_(t+1)))`, the actor
//! follows `dQ(h_t, a)/da * dmu(h_t)/dtheta` through the updated critic, and all four targets
//! soft-update with `tau`. Only the window's last step carries a loss; the gradient flows back
//! through the whole window.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

use super::ddpg::{sizes, standard_normal, Env, EpisodeStats, ENV_STREAM};
use super::lstm::{Lstm, LstmWorkspace};
use super::nn::{Adam, Mlp, OutputActivation, Workspace};

/// Every RDPG hyper-parameter, with its default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RdpgConfig {
    /// LSTM width of actor and critic. Default 64.
    pub lstm_hidden: usize,
    /// Hidden widths of the actor's head after the LSTM (ReLU). Default `[64]`.
    pub actor_head: Vec<usize>,
    /// Hidden widths of the critic's head over `concat(h, a)` (ReLU). Default `[64]`.
    pub critic_head: Vec<usize>,
    /// History length in steps. Default 8.
    pub window: usize,
    /// Adam learning rate of the actor. Default 1e-4.
    pub actor_lr: f32,
    /// Adam learning rate of the critic. Default 1e-3.
    pub critic_lr: f32,
    /// Discount factor. Default 0.99.
    pub gamma: f32,
    /// Soft target update rate. Default 0.005.
    pub tau: f32,
    /// Sub-sequences per mini-batch. Default 32.
    pub batch_size: usize,
    /// Replay capacity in steps. Default 100_000.
    pub buffer_capacity: usize,
    /// Steps of uniform random actions before learning. Default 1000.
    pub warmup_steps: u64,
    /// Gradient steps per environment step once learning. Default 1.
    pub updates_per_step: usize,
    /// OU exploration noise: mean reversion (default 0.15), diffusion (default 0.2).
    pub ou_theta: f32,
    /// OU diffusion; default 0.2.
    pub ou_sigma: f32,
    /// Scale of the heads' output-layer Xavier init. Default 0.1.
    pub final_layer_scale: f32,
    /// Seed of all randomness. Default 0.
    pub seed: u64,
}

impl Default for RdpgConfig {
    fn default() -> Self {
        RdpgConfig {
            lstm_hidden: 64,
            actor_head: vec![64],
            critic_head: vec![64],
            window: 8,
            actor_lr: 1e-4,
            critic_lr: 1e-3,
            gamma: 0.99,
            tau: 0.005,
            batch_size: 32,
            buffer_capacity: 100_000,
            warmup_steps: 1000,
            updates_per_step: 1,
            ou_theta: 0.15,
            ou_sigma: 0.2,
            final_layer_scale: 0.1,
            seed: 0,
        }
    }
}

impl RdpgConfig {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), String> {
        if self.lstm_hidden == 0 || self.actor_head.contains(&0) || self.critic_head.contains(&0) {
            return Err("layer widths must be positive".into());
        }
        if self.window == 0 || self.window > 256 {
            return Err("window must be in 1..=256".into());
        }
        let lr = |v: f32| v.is_finite() && v > 0.0;
        if !(lr(self.actor_lr) && lr(self.critic_lr)) {
            return Err("learning rates must be finite and > 0".into());
        }
        // Written so that NaN fails both tests.
        let tau_ok = self.tau > 0.0 && self.tau <= 1.0;
        if !(0.0..=1.0).contains(&self.gamma) || !tau_ok {
            return Err("gamma must be in [0, 1], tau in (0, 1]".into());
        }
        if self.batch_size == 0 || self.buffer_capacity < self.batch_size {
            return Err("batch_size must be > 0 and <= buffer_capacity".into());
        }
        if !(self.ou_theta.is_finite() && self.ou_sigma.is_finite() && self.ou_sigma >= 0.0) {
            return Err("OU noise needs finite theta and sigma >= 0".into());
        }
        if !(self.final_layer_scale.is_finite() && self.final_layer_scale > 0.0) {
            return Err("final_layer_scale must be finite and > 0".into());
        }
        Ok(())
    }
}

/// A ring of steps that remembers which episode each belongs to, so that the steps before a
/// sampled one can be gathered into its history.
#[derive(Debug, Clone, PartialEq)]
pub struct SequenceReplay {
    pub(crate) capacity: usize,
    pub(crate) obs_dim: usize,
    pub(crate) act_dim: usize,
    pub(crate) obs: Vec<f32>,
    pub(crate) prev_act: Vec<f32>,
    pub(crate) act: Vec<f32>,
    pub(crate) rew: Vec<f32>,
    pub(crate) next_obs: Vec<f32>,
    pub(crate) term: Vec<f32>,
    /// Episode number of each slot.
    pub(crate) episode: Vec<u64>,
    /// Index of each slot's step within its episode.
    pub(crate) index: Vec<u32>,
    pub(crate) head: usize,
}

impl SequenceReplay {
    /// An empty ring for `capacity` steps.
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize) -> Self {
        SequenceReplay {
            capacity,
            obs_dim,
            act_dim,
            obs: vec![],
            prev_act: vec![],
            act: vec![],
            rew: vec![],
            next_obs: vec![],
            term: vec![],
            episode: vec![],
            index: vec![],
            head: 0,
        }
    }

    /// Steps stored.
    pub fn len(&self) -> usize {
        self.rew.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.rew.is_empty()
    }

    /// Store one step of episode `episode` (its `index`-th step).
    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        obs: &[f32],
        prev_act: &[f32],
        act: &[f32],
        rew: f32,
        next_obs: &[f32],
        terminated: bool,
        episode: u64,
        index: u32,
    ) {
        let t = if terminated { 1.0 } else { 0.0 };
        if self.len() < self.capacity {
            self.obs.extend_from_slice(obs);
            self.prev_act.extend_from_slice(prev_act);
            self.act.extend_from_slice(act);
            self.next_obs.extend_from_slice(next_obs);
            self.rew.push(rew);
            self.term.push(t);
            self.episode.push(episode);
            self.index.push(index);
        } else {
            let i = self.head;
            let (o, a) = (self.obs_dim, self.act_dim);
            self.obs[i * o..(i + 1) * o].copy_from_slice(obs);
            self.prev_act[i * a..(i + 1) * a].copy_from_slice(prev_act);
            self.act[i * a..(i + 1) * a].copy_from_slice(act);
            self.next_obs[i * o..(i + 1) * o].copy_from_slice(next_obs);
            self.rew[i] = rew;
            self.term[i] = t;
            self.episode[i] = episode;
            self.index[i] = index;
        }
        self.head = (self.head + 1) % self.capacity;
    }

    /// The slot `back` steps before slot `j` in the same episode, if still stored.
    fn before(&self, j: usize, back: usize) -> Option<usize> {
        if back == 0 {
            return Some(j);
        }
        if (self.index[j] as usize) < back || back >= self.len() {
            return None;
        }
        let n = self.len();
        let k = (j + n - back) % n;
        (self.episode[k] == self.episode[j]
            && self.index[k] as usize + back == self.index[j] as usize)
            .then_some(k)
    }
}

/// An actor or critic: an LSTM over the history, then an MLP head.
#[derive(Debug, Clone, PartialEq)]
pub struct RecurrentNet {
    /// The LSTM over `concat(o_t, a_(t-1))`.
    pub lstm: Lstm,
    /// The head: actor `h -> a` (tanh), critic `concat(h, a) -> Q`.
    pub head: Mlp,
}

/// A trained recurrent actor, as deployed: `mu` of the last `window` steps' inputs.
#[derive(Debug, Clone, PartialEq)]
pub struct RecurrentPolicy {
    /// The actor.
    pub net: RecurrentNet,
    /// History length in steps.
    pub window: usize,
    /// Observation width.
    pub obs_dim: usize,
    /// Action width.
    pub act_dim: usize,
}

impl RecurrentPolicy {
    /// The action for a history of LSTM inputs (`concat(o, previous action)`, oldest first;
    /// only the last `window` are read).
    pub fn act(&self, history: &[Vec<f32>]) -> Vec<f32> {
        self.net
            .act(&history[history.len().saturating_sub(self.window)..])
    }
}

impl RecurrentNet {
    /// The actor's output after running the LSTM from zero over `history` (LSTM inputs, oldest
    /// first).
    pub fn act(&self, history: &[Vec<f32>]) -> Vec<f32> {
        let mut x = Vec::with_capacity(history.len() * self.lstm.in_dim());
        for s in history {
            x.extend_from_slice(s);
        }
        let mut lw = LstmWorkspace::new();
        self.lstm.forward(&x, history.len(), 1, &[], &mut lw);
        self.head
            .forward(lw.last_hidden(), 1, &mut Workspace::new())
            .to_vec()
    }
}

#[derive(Debug, Clone, Default)]
struct Scratch {
    lw_a: LstmWorkspace,
    lw_c: LstmWorkspace,
    lw_t: LstmWorkspace,
    ws_a: Workspace,
    ws_c: Workspace,
    ws_t: Workspace,
    x: Vec<f32>,
    x2: Vec<f32>,
    reset: Vec<bool>,
    reset2: Vec<bool>,
    a: Vec<f32>,
    r: Vec<f32>,
    term: Vec<f32>,
    ha: Vec<f32>,
    y: Vec<f32>,
    dq: Vec<f32>,
    d_in: Vec<f32>,
    dh: Vec<f32>,
    da: Vec<f32>,
    g_lstm: Vec<f32>,
    g_head: Vec<f32>,
}

/// The agent: both nets, their targets, four optimisers, replay, RNGs, noise and counters.
#[derive(Debug, Clone)]
pub struct Rdpg {
    pub(crate) cfg: RdpgConfig,
    pub(crate) obs_dim: usize,
    pub(crate) act_dim: usize,
    pub(crate) actor: RecurrentNet,
    pub(crate) critic: RecurrentNet,
    pub(crate) actor_target: RecurrentNet,
    pub(crate) critic_target: RecurrentNet,
    /// Adam of actor LSTM, actor head, critic LSTM, critic head.
    pub(crate) opts: [Adam; 4],
    pub(crate) buffer: SequenceReplay,
    pub(crate) rng: ChaCha8Rng,
    pub(crate) env_rng: ChaCha8Rng,
    pub(crate) total_steps: u64,
    pub(crate) episodes: u64,
    scratch: Scratch,
}

impl Rdpg {
    /// A fresh agent.
    pub fn new(cfg: RdpgConfig, obs_dim: usize, act_dim: usize) -> Result<Self, String> {
        cfg.validate()?;
        if obs_dim == 0 || act_dim == 0 {
            return Err("obs_dim and act_dim must be > 0".into());
        }
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let mut env_rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        env_rng.set_stream(ENV_STREAM);
        let (h, i) = (cfg.lstm_hidden, obs_dim + act_dim);
        let actor = RecurrentNet {
            lstm: Lstm::new(i, h, &mut rng),
            head: Mlp::new(
                &sizes(h, &cfg.actor_head, act_dim),
                OutputActivation::Tanh,
                cfg.final_layer_scale,
                &mut rng,
            ),
        };
        let critic = RecurrentNet {
            lstm: Lstm::new(i, h, &mut rng),
            head: Mlp::new(
                &sizes(h + act_dim, &cfg.critic_head, 1),
                OutputActivation::Identity,
                cfg.final_layer_scale,
                &mut rng,
            ),
        };
        Ok(Self::from_parts(
            cfg,
            obs_dim,
            act_dim,
            [actor.clone(), critic.clone(), actor, critic],
            rng,
            env_rng,
        ))
    }

    /// Assemble an agent from `[actor, critic, actor_target, critic_target]` with fresh
    /// optimisers, an empty buffer and zero counters.
    pub(crate) fn from_parts(
        cfg: RdpgConfig,
        obs_dim: usize,
        act_dim: usize,
        nets: [RecurrentNet; 4],
        rng: ChaCha8Rng,
        env_rng: ChaCha8Rng,
    ) -> Self {
        let [actor, critic, actor_target, critic_target] = nets;
        let opts = [
            Adam::new(actor.lstm.num_params(), cfg.actor_lr),
            Adam::new(actor.head.num_params(), cfg.actor_lr),
            Adam::new(critic.lstm.num_params(), cfg.critic_lr),
            Adam::new(critic.head.num_params(), cfg.critic_lr),
        ];
        Rdpg {
            buffer: SequenceReplay::new(cfg.buffer_capacity, obs_dim, act_dim),
            obs_dim,
            act_dim,
            actor,
            critic,
            actor_target,
            critic_target,
            opts,
            rng,
            env_rng,
            total_steps: 0,
            episodes: 0,
            scratch: Scratch::default(),
            cfg,
        }
    }

    /// The configuration in force.
    pub fn config(&self) -> &RdpgConfig {
        &self.cfg
    }

    /// Episodes completed.
    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    /// Environment steps taken.
    pub fn total_steps(&self) -> u64 {
        self.total_steps
    }

    /// The deterministic actor as deployed.
    pub fn policy(&self) -> RecurrentPolicy {
        RecurrentPolicy {
            net: self.actor.clone(),
            window: self.cfg.window,
            obs_dim: self.obs_dim,
            act_dim: self.act_dim,
        }
    }

    /// Gather the windows ending at slot `j` (into `x` at batch position `bi`) and at its
    /// successor (`x2`).
    fn gather(&mut self, j: usize, bi: usize, b: usize) {
        let (od, ad, l) = (self.obs_dim, self.act_dim, self.cfg.window);
        let i = od + ad;
        let rb = &self.buffer;
        let sc = &mut self.scratch;
        // Position k of the window ending at j holds step j - (l - 1 - k).
        let mut first_valid = l;
        for k in 0..l {
            let row = (k * b + bi) * i;
            match rb.before(j, l - 1 - k) {
                Some(s) => {
                    if first_valid == l {
                        first_valid = k;
                    }
                    sc.x[row..row + od].copy_from_slice(&rb.obs[s * od..(s + 1) * od]);
                    sc.x[row + od..row + i].copy_from_slice(&rb.prev_act[s * ad..(s + 1) * ad]);
                }
                None => sc.x[row..row + i].fill(0.0),
            }
            sc.reset[k * b + bi] = false;
        }
        for k in 0..=first_valid.min(l - 1) {
            sc.reset[k * b + bi] = true;
        }
        // The next window: positions 1.. of this one, then (o_(t+1), a_t).
        for k in 0..l - 1 {
            let (src, dst) = (((k + 1) * b + bi) * i, (k * b + bi) * i);
            sc.x2[dst..dst + i].copy_from_slice(&sc.x[src..src + i]);
            sc.reset2[k * b + bi] = sc.reset[(k + 1) * b + bi];
        }
        let row = ((l - 1) * b + bi) * i;
        sc.x2[row..row + od].copy_from_slice(&rb.next_obs[j * od..(j + 1) * od]);
        sc.x2[row + od..row + i].copy_from_slice(&rb.act[j * ad..(j + 1) * ad]);
        // Step t + 1 is in t's episode; a window's first step starts from zero anyway.
        sc.reset2[(l - 1) * b + bi] = l == 1;
    }

    /// One gradient step; returns (critic loss, actor loss).
    pub fn update(&mut self) -> (f64, f64) {
        let b = self.cfg.batch_size;
        let (od, ad, l, hd) = (
            self.obs_dim,
            self.act_dim,
            self.cfg.window,
            self.cfg.lstm_hidden,
        );
        let n = self.buffer.len();
        assert!(n >= b, "replay holds {n} < batch {b} steps");
        let i = od + ad;
        {
            let sc = &mut self.scratch;
            sc.x.resize(l * b * i, 0.0);
            sc.x2.resize(l * b * i, 0.0);
            sc.reset.resize(l * b, false);
            sc.reset2.resize(l * b, false);
            sc.a.resize(b * ad, 0.0);
            sc.r.resize(b, 0.0);
            sc.term.resize(b, 0.0);
        }
        for bi in 0..b {
            let j = self.rng.random_range(0..n);
            self.gather(j, bi, b);
            let rb = &self.buffer;
            let sc = &mut self.scratch;
            sc.a[bi * ad..(bi + 1) * ad].copy_from_slice(&rb.act[j * ad..(j + 1) * ad]);
            sc.r[bi] = rb.rew[j];
            sc.term[bi] = rb.term[j];
        }
        let Self {
            cfg,
            actor,
            critic,
            actor_target,
            critic_target,
            opts,
            scratch: sc,
            ..
        } = self;
        let hc = hd + ad;
        // Targets.
        actor_target
            .lstm
            .forward(&sc.x2, l, b, &sc.reset2, &mut sc.lw_t);
        let a2 = actor_target
            .head
            .forward(sc.lw_t.last_hidden(), b, &mut sc.ws_t)
            .to_vec();
        critic_target
            .lstm
            .forward(&sc.x2, l, b, &sc.reset2, &mut sc.lw_t);
        sc.ha.resize(b * hc, 0.0);
        for bi in 0..b {
            sc.ha[bi * hc..bi * hc + hd]
                .copy_from_slice(&sc.lw_t.last_hidden()[bi * hd..(bi + 1) * hd]);
            sc.ha[bi * hc + hd..(bi + 1) * hc].copy_from_slice(&a2[bi * ad..(bi + 1) * ad]);
        }
        sc.y.resize(b, 0.0);
        {
            let q2 = critic_target.head.forward(&sc.ha, b, &mut sc.ws_t);
            for (bi, q2) in q2.iter().enumerate().take(b) {
                sc.y[bi] = sc.r[bi] + cfg.gamma * (1.0 - sc.term[bi]) * q2;
            }
        }
        // Critic.
        critic.lstm.forward(&sc.x, l, b, &sc.reset, &mut sc.lw_c);
        for bi in 0..b {
            sc.ha[bi * hc..bi * hc + hd]
                .copy_from_slice(&sc.lw_c.last_hidden()[bi * hd..(bi + 1) * hd]);
            sc.ha[bi * hc + hd..(bi + 1) * hc].copy_from_slice(&sc.a[bi * ad..(bi + 1) * ad]);
        }
        sc.dq.resize(b, 0.0);
        let mut critic_loss = 0.0;
        {
            let q = critic.head.forward(&sc.ha, b, &mut sc.ws_c);
            for (bi, q) in q.iter().enumerate().take(b) {
                let e = q - sc.y[bi];
                critic_loss += (e * e) as f64;
                sc.dq[bi] = 2.0 * e / b as f32;
            }
        }
        critic_loss /= b as f64;
        sc.g_head.resize(critic.head.num_params(), 0.0);
        sc.d_in.resize(b * hc, 0.0);
        critic.head.backward(
            &mut sc.ws_c,
            &sc.dq,
            Some(&mut sc.g_head),
            Some(&mut sc.d_in),
        );
        sc.dh.clear();
        sc.dh.resize(l * b * hd, 0.0);
        for bi in 0..b {
            let o = ((l - 1) * b + bi) * hd;
            sc.dh[o..o + hd].copy_from_slice(&sc.d_in[bi * hc..bi * hc + hd]);
        }
        sc.g_lstm.resize(critic.lstm.num_params(), 0.0);
        critic
            .lstm
            .backward(&mut sc.lw_c, &sc.dh, Some(&mut sc.g_lstm), None);
        opts[2].step(critic.lstm.params_mut(), &sc.g_lstm);
        opts[3].step(critic.head.params_mut(), &sc.g_head);

        // Actor, through the updated critic.
        actor.lstm.forward(&sc.x, l, b, &sc.reset, &mut sc.lw_a);
        let a_pi = actor
            .head
            .forward(sc.lw_a.last_hidden(), b, &mut sc.ws_a)
            .to_vec();
        critic.lstm.forward(&sc.x, l, b, &sc.reset, &mut sc.lw_c);
        for bi in 0..b {
            sc.ha[bi * hc..bi * hc + hd]
                .copy_from_slice(&sc.lw_c.last_hidden()[bi * hd..(bi + 1) * hd]);
            sc.ha[bi * hc + hd..(bi + 1) * hc].copy_from_slice(&a_pi[bi * ad..(bi + 1) * ad]);
        }
        let mut actor_loss = 0.0;
        {
            let q = critic.head.forward(&sc.ha, b, &mut sc.ws_c);
            for &v in q {
                actor_loss -= v as f64;
            }
        }
        actor_loss /= b as f64;
        sc.dq.fill(-1.0 / b as f32);
        critic
            .head
            .backward(&mut sc.ws_c, &sc.dq, None, Some(&mut sc.d_in));
        sc.da.resize(b * ad, 0.0);
        for bi in 0..b {
            sc.da[bi * ad..(bi + 1) * ad].copy_from_slice(&sc.d_in[bi * hc + hd..(bi + 1) * hc]);
        }
        sc.g_head.resize(actor.head.num_params(), 0.0);
        sc.d_in.resize(b * hd, 0.0);
        actor.head.backward(
            &mut sc.ws_a,
            &sc.da,
            Some(&mut sc.g_head),
            Some(&mut sc.d_in),
        );
        sc.dh.fill(0.0);
        for bi in 0..b {
            let o = ((l - 1) * b + bi) * hd;
            sc.dh[o..o + hd].copy_from_slice(&sc.d_in[bi * hd..(bi + 1) * hd]);
        }
        sc.g_lstm.resize(actor.lstm.num_params(), 0.0);
        actor
            .lstm
            .backward(&mut sc.lw_a, &sc.dh, Some(&mut sc.g_lstm), None);
        opts[0].step(actor.lstm.params_mut(), &sc.g_lstm);
        opts[1].step(actor.head.params_mut(), &sc.g_head);

        for (t, s) in [(actor_target, &*actor), (critic_target, &*critic)] {
            t.lstm.soft_update_from(&s.lstm, cfg.tau);
            t.head.soft_update_from(&s.head, cfg.tau);
        }
        (critic_loss, actor_loss)
    }

    /// One training episode: OU exploration around the actor (uniform during warm-up), every
    /// step stored, `updates_per_step` updates per step once learning; `max_steps` caps it as a
    /// truncation.
    pub fn train_episode<E: Env + ?Sized>(
        &mut self,
        env: &mut E,
        max_steps: Option<usize>,
    ) -> EpisodeStats {
        assert_eq!(env.obs_dim(), self.obs_dim, "env obs_dim differs");
        assert_eq!(env.act_dim(), self.act_dim, "env act_dim differs");
        let ad = self.act_dim;
        let mut obs = env.reset(&mut self.env_rng);
        let mut prev = vec![0.0f32; ad];
        let mut ou = vec![0.0f32; ad];
        let mut history: VecDeque<Vec<f32>> = VecDeque::new();
        let (mut ret, mut steps, mut updates) = (0.0f64, 0usize, 0usize);
        let (mut closs, mut aloss) = (0.0f64, 0.0f64);
        let ep = self.episodes;
        let terminated = loop {
            let mut input = obs.clone();
            input.extend_from_slice(&prev);
            history.push_back(input);
            if history.len() > self.cfg.window {
                history.pop_front();
            }
            let a: Vec<f32> = if self.total_steps < self.cfg.warmup_steps {
                (0..ad)
                    .map(|_| self.rng.random_range(-1.0f32..=1.0))
                    .collect()
            } else {
                let mut a = self.actor.act(history.make_contiguous());
                for (v, x) in a.iter_mut().zip(ou.iter_mut()) {
                    let n = standard_normal(&mut self.rng) as f32;
                    *x += self.cfg.ou_theta * (0.0 - *x) + self.cfg.ou_sigma * n;
                    *v = (*v + *x).clamp(-1.0, 1.0);
                }
                a
            };
            let st = env.step(&a);
            self.buffer.push(
                &obs,
                &prev,
                &a,
                st.reward,
                &st.obs,
                st.terminated,
                ep,
                steps as u32,
            );
            self.total_steps += 1;
            steps += 1;
            ret += st.reward as f64;
            if self.total_steps >= self.cfg.warmup_steps && self.buffer.len() >= self.cfg.batch_size
            {
                for _ in 0..self.cfg.updates_per_step {
                    let (c, a) = self.update();
                    closs += c;
                    aloss += a;
                    updates += 1;
                }
            }
            obs = st.obs;
            prev = a;
            if st.terminated || st.truncated || max_steps.is_some_and(|m| steps >= m) {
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::ddpg::Step;

    /// A memory task no feedforward policy solves: the first observation shows a cue (+1 or
    /// -1), later observations are blank; at step 3 the reward is 1 - (a - cue)^2, and the
    /// episode ends.
    struct Cue {
        cue: f32,
        t: usize,
    }
    impl Env for Cue {
        fn obs_dim(&self) -> usize {
            2
        }
        fn act_dim(&self) -> usize {
            1
        }
        fn reset(&mut self, rng: &mut ChaCha8Rng) -> Vec<f32> {
            self.cue = if rng.random::<bool>() { 1.0 } else { -1.0 };
            self.t = 0;
            vec![self.cue, 0.0]
        }
        fn step(&mut self, a: &[f32]) -> Step {
            self.t += 1;
            let done = self.t == 3;
            Step {
                obs: vec![0.0, self.t as f32 / 3.0],
                reward: if done {
                    1.0 - (a[0] - self.cue).powi(2)
                } else {
                    0.0
                },
                terminated: done,
                truncated: false,
            }
        }
    }

    #[test]
    fn learn_rdpg_windows_respect_episode_starts() {
        let mut rb = SequenceReplay::new(10, 1, 1);
        for (ep, len) in [(0u64, 3u32), (1, 4)] {
            for k in 0..len {
                let v = (ep * 10 + k as u64) as f32;
                rb.push(&[v], &[0.0], &[0.0], 0.0, &[v + 1.0], false, ep, k);
            }
        }
        // Slot 5 is episode 1, step 2: one back is slot 4, three back is before its start.
        assert_eq!(rb.before(5, 1), Some(4));
        assert_eq!(rb.before(5, 2), Some(3));
        assert_eq!(rb.before(5, 3), None);
        // After the ring wraps over slots 0-2, episode 1's steps are still found, episode 0's not.
        for k in 0..3 {
            rb.push(&[99.0], &[0.0], &[0.0], 0.0, &[0.0], false, 2, k);
        }
        assert_eq!(rb.before(6, 3), Some(3));
        assert_eq!(rb.before(2, 1), Some(1));
        assert_eq!(rb.before(0, 1), None);
    }

    #[test]
    fn learn_rdpg_remembers_a_cue() {
        let cfg = RdpgConfig {
            lstm_hidden: 16,
            actor_head: vec![16],
            critic_head: vec![32],
            window: 4,
            actor_lr: 3e-3,
            critic_lr: 3e-3,
            tau: 0.02,
            batch_size: 32,
            buffer_capacity: 5000,
            warmup_steps: 300,
            ou_sigma: 0.3,
            final_layer_scale: 1.0,
            ..RdpgConfig::default()
        };
        let mut ag = Rdpg::new(cfg, 2, 1).unwrap();
        let mut env = Cue { cue: 0.0, t: 0 };
        for _ in 0..700 {
            ag.train_episode(&mut env, None);
        }
        // Deterministic roll-outs: the action at the last step must match the cue seen only
        // at the first.
        let p = ag.policy();
        for cue in [1.0f32, -1.0] {
            let mut hist: Vec<Vec<f32>> = Vec::new();
            let mut obs = vec![cue, 0.0];
            let mut prev = vec![0.0f32];
            let mut last = 0.0;
            for t in 1..=3 {
                let mut x = obs.clone();
                x.extend_from_slice(&prev);
                hist.push(x);
                last = p.act(&hist)[0];
                prev = vec![last];
                obs = vec![0.0, t as f32 / 3.0];
            }
            assert!((last - cue).abs() < 0.4, "cue {cue}: action {last}");
        }
    }
}
