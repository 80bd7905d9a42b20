//! DDPG from demonstrations for a policy shared by every agent of a swarm of any size (Vecerik et
//! al. 2017, Nair et al. 2018): the fine-tuning stage after imitation.
//!
//! One actor `pi(o_i)` is applied to every agent `i` of a swarm (`obs_dim` numbers in,
//! `act_dim` out). The critic is centralised but still independent of the swarm size and of the
//! agents' order: agent `i`'s value is
//!
//! `Q_i = Q(o_i, a_i, mean_j o_j, mean_j a_j)`   (input `2 (obs_dim + act_dim)`),
//!
//! one network for every agent, the swarm entering only through the means. The reward is one
//! number a period, shared by every agent.
//!
//! Per update ([`FineTuner::update`]), on a minibatch of whole-swarm transitions sampled
//! uniformly from the [`SwarmReplay`]:
//! 1. critic: regress `Q_i(o, a)` on `y_i = r + gamma Q'_i(o', pi'(o'))` (target networks,
//!    the next means from the target actor's actions), mean squared error over every agent row;
//! 2. actor (after the critic's warm-up): descend
//!    `L = -mean_i Q_i(o_i, pi(o_i), mean o, mean a) + lambda * imitation MSE`, where the mean
//!    action of the others is the stored one (held fixed: the gradient reaches the actor only
//!    through `a_i`, dropping the `1/N` path through the mean), and the imitation term is on a
//!    minibatch of the stored demonstrations (`lambda` decays per episode, chosen by the caller);
//! 3. soft updates of both targets by `tau`.
//!
//! The replay keeps the expert's transitions ([`SwarmReplay::push_demo`]) for good and evicts
//! the oldest flown transitions once the stored agent rows pass the capacity. Terminal states do
//! not occur (episodes end by a time limit), so every transition bootstraps.
//!
//! Determinism: the minibatch draws come from one `ChaCha8Rng` that the caller stores with the
//! rest of the state; same state, same data -> bit-identical updates.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;

use super::nn::{Adam, Mlp, OutputActivation, Workspace};

/// One period of a whole swarm: every agent's observation and executed action, the shared
/// reward, and every agent's next observation (row-major, one row per agent).
#[derive(Debug, Clone, PartialEq)]
pub struct SwarmTransition {
    /// `[n, obs_dim]`.
    pub obs: Vec<f32>,
    /// `[n, act_dim]`: the action executed (what was flown, not what the actor asked for).
    pub act: Vec<f32>,
    /// The period's reward, shared by every agent.
    pub reward: f32,
    /// `[n, obs_dim]`.
    pub next_obs: Vec<f32>,
}

/// Replay of whole-swarm transitions of any swarm size, bounded in agent rows. Demonstrations
/// are kept for good; flown transitions are evicted oldest first.
#[derive(Debug, Clone, PartialEq)]
pub struct SwarmReplay {
    /// Width of an observation row.
    pub obs_dim: usize,
    /// Most agent rows kept (demonstrations included); the newest flown transition is always
    /// kept.
    pub capacity_rows: usize,
    /// The expert's transitions, never evicted.
    pub demos: Vec<SwarmTransition>,
    /// Flown transitions, oldest first.
    pub flown: VecDeque<SwarmTransition>,
}

impl SwarmReplay {
    /// An empty replay.
    pub fn new(obs_dim: usize, capacity_rows: usize) -> Self {
        SwarmReplay {
            obs_dim,
            capacity_rows,
            demos: Vec::new(),
            flown: VecDeque::new(),
        }
    }

    fn rows_of(&self, t: &SwarmTransition) -> usize {
        t.obs.len() / self.obs_dim
    }

    /// Agent rows stored.
    pub fn rows(&self) -> usize {
        self.demos
            .iter()
            .chain(&self.flown)
            .map(|t| self.rows_of(t))
            .sum()
    }

    /// Transitions stored.
    pub fn len(&self) -> usize {
        self.demos.len() + self.flown.len()
    }

    /// Whether nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Transition `k` (demonstrations first).
    pub fn get(&self, k: usize) -> &SwarmTransition {
        if k < self.demos.len() {
            &self.demos[k]
        } else {
            &self.flown[k - self.demos.len()]
        }
    }

    /// Store an expert transition (kept for good).
    pub fn push_demo(&mut self, t: SwarmTransition) {
        self.demos.push(t);
    }

    /// Store a flown transition, evicting the oldest flown ones beyond the capacity.
    pub fn push(&mut self, t: SwarmTransition) {
        self.flown.push_back(t);
        let mut rows = self.rows();
        while rows > self.capacity_rows && self.flown.len() > 1 {
            let old = self.flown.pop_front().expect("more than one");
            rows -= self.rows_of(&old);
        }
    }
}

/// Hyper-parameters of the updates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FinetuneConfig {
    /// Discount.
    pub gamma: f32,
    /// Soft target update rate.
    pub tau: f32,
    /// Whole-swarm transitions per minibatch.
    pub batch: usize,
    /// Demonstration rows per imitation minibatch.
    pub demo_batch: usize,
}

/// What one update measured.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct UpdateStats {
    /// Critic's mean squared TD error before its step.
    pub critic_loss: f64,
    /// Mean Q_i of the actor's own actions (0 when the actor did not move).
    pub q: f64,
    /// Imitation MSE of the minibatch (0 when lambda is 0).
    pub imitation: f64,
}

/// The learner's whole state: actor, critic, their targets and optimisers, the minibatch RNG.
#[derive(Debug, Clone, PartialEq)]
pub struct FineTuner {
    /// The shared actor being fine-tuned.
    pub actor: Mlp,
    /// Its target.
    pub actor_target: Mlp,
    /// The centralised critic.
    pub critic: Mlp,
    /// Its target.
    pub critic_target: Mlp,
    /// The actor's optimiser.
    pub actor_adam: Adam,
    /// The critic's optimiser.
    pub critic_adam: Adam,
    /// Minibatch draws.
    pub rng: ChaCha8Rng,
    /// Updates done.
    pub updates: u64,
}

/// The critic's input width for an actor of `obs_dim` inputs and `act_dim` outputs.
pub fn critic_inputs(obs_dim: usize, act_dim: usize) -> usize {
    2 * (obs_dim + act_dim)
}

/// Append the critic rows `[o_i, a_i, mean o, mean a_ctx]` of one swarm: `obs` `[n, od]`,
/// `act` `[n, ad]`, `ctx` the actions whose mean is the context (`act` itself, or the stored
/// actions when `act` is the actor's).
fn critic_rows(out: &mut Vec<f32>, obs: &[f32], act: &[f32], ctx: &[f32], od: usize, ad: usize) {
    let n = obs.len() / od;
    let mean = |v: &[f32], w: usize| -> Vec<f32> {
        let mut m = vec![0.0f32; w];
        for row in v.chunks_exact(w) {
            for (s, x) in m.iter_mut().zip(row) {
                *s += x;
            }
        }
        m.iter_mut().for_each(|s| *s /= n.max(1) as f32);
        m
    };
    let (mo, ma) = (mean(obs, od), mean(ctx, ad));
    for i in 0..n {
        out.extend_from_slice(&obs[i * od..(i + 1) * od]);
        out.extend_from_slice(&act[i * ad..(i + 1) * ad]);
        out.extend_from_slice(&mo);
        out.extend_from_slice(&ma);
    }
}

impl FineTuner {
    /// Start from a trained `actor`: its target a copy, a fresh critic of `critic_hidden`
    /// widths (small last layer, so the first values are near 0) and its target, Adam for both.
    pub fn new(
        actor: Mlp,
        critic_hidden: &[usize],
        actor_lr: f32,
        critic_lr: f32,
        seed: u64,
    ) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut sizes = vec![critic_inputs(actor.in_dim(), actor.out_dim())];
        sizes.extend(critic_hidden);
        sizes.push(1);
        let critic = Mlp::new(&sizes, OutputActivation::Identity, 0.1, &mut rng);
        FineTuner {
            actor_target: actor.clone(),
            actor_adam: Adam::new(actor.num_params(), actor_lr),
            critic_adam: Adam::new(critic.num_params(), critic_lr),
            critic_target: critic.clone(),
            actor,
            critic,
            rng,
            updates: 0,
        }
    }

    /// The gradient of `-mean_i Q_i(o_i, pi(o_i), mean o, mean ctx)` with respect to the actor's
    /// parameters over the swarms `(obs, ctx)` (`ctx` the stored actions, held fixed), and the
    /// mean Q. `grads` is overwritten.
    pub fn actor_q_gradient(&self, swarms: &[(&[f32], &[f32])], grads: &mut [f32]) -> f64 {
        let (od, ad) = (self.actor.in_dim(), self.actor.out_dim());
        let cd = critic_inputs(od, ad);
        let x: Vec<f32> = swarms.iter().flat_map(|s| s.0.iter().copied()).collect();
        let rows = x.len() / od;
        let mut wa = Workspace::new();
        let pa = self.actor.forward(&x, rows, &mut wa).to_vec();
        let mut cin = Vec::with_capacity(rows * cd);
        let mut off = 0;
        for (obs, ctx) in swarms {
            let n = obs.len() / od;
            critic_rows(&mut cin, obs, &pa[off * ad..(off + n) * ad], ctx, od, ad);
            off += n;
        }
        let mut wc = Workspace::new();
        let q = self.critic.forward(&cin, rows, &mut wc);
        let q_mean = q.iter().map(|&v| v as f64).sum::<f64>() / rows.max(1) as f64;
        let dq = vec![-1.0 / rows.max(1) as f32; rows];
        let mut dx = vec![0.0f32; rows * cd];
        self.critic.backward(&mut wc, &dq, None, Some(&mut dx));
        let da: Vec<f32> = dx
            .chunks_exact(cd)
            .flat_map(|r| r[od..od + ad].iter().copied())
            .collect();
        self.actor.backward(&mut wa, &da, Some(grads), None);
        q_mean
    }

    /// One update on `replay` (see the module docs). `demo_x` / `demo_t` are the imitation
    /// data (`[rows, obs_dim]`, `[rows, act_dim]`); the actor moves only when `move_actor`.
    pub fn update(
        &mut self,
        replay: &SwarmReplay,
        demo_x: &[f32],
        demo_t: &[f32],
        lambda: f32,
        cfg: &FinetuneConfig,
        move_actor: bool,
    ) -> UpdateStats {
        let (od, ad) = (self.actor.in_dim(), self.actor.out_dim());
        let cd = critic_inputs(od, ad);
        let mut stats = UpdateStats::default();
        if replay.is_empty() {
            return stats;
        }
        let picks: Vec<&SwarmTransition> = (0..cfg.batch.max(1))
            .map(|_| replay.get(self.rng.random_range(0..replay.len())))
            .collect();
        // Targets y_i = r + gamma Q'(o'_i, pi'(o'_i), mean o', mean pi'(o')).
        let next_x: Vec<f32> = picks
            .iter()
            .flat_map(|t| t.next_obs.iter().copied())
            .collect();
        let rows = next_x.len() / od;
        let mut wa = Workspace::new();
        let next_a = self.actor_target.forward(&next_x, rows, &mut wa).to_vec();
        let (mut tin, mut cin) = (Vec::with_capacity(rows * cd), Vec::with_capacity(rows * cd));
        let mut rewards = Vec::with_capacity(rows);
        let mut off = 0;
        for t in &picks {
            let n = t.obs.len() / od;
            let na = &next_a[off * ad..(off + n) * ad];
            critic_rows(&mut tin, &t.next_obs, na, na, od, ad);
            critic_rows(&mut cin, &t.obs, &t.act, &t.act, od, ad);
            rewards.extend(std::iter::repeat_n(t.reward, n));
            off += n;
        }
        let mut wc = Workspace::new();
        let y: Vec<f32> = self
            .critic_target
            .forward(&tin, rows, &mut wc)
            .iter()
            .zip(&rewards)
            .map(|(q, r)| r + cfg.gamma * q)
            .collect();
        let q = self.critic.forward(&cin, rows, &mut wc);
        let scale = 2.0 / rows as f32;
        let mut loss = 0.0f64;
        let d: Vec<f32> = q
            .iter()
            .zip(&y)
            .map(|(q, y)| {
                let e = q - y;
                loss += (e as f64) * (e as f64);
                scale * e
            })
            .collect();
        stats.critic_loss = loss / rows as f64;
        let mut gc = vec![0.0f32; self.critic.num_params()];
        self.critic.backward(&mut wc, &d, Some(&mut gc), None);
        self.critic_adam.step(self.critic.params_mut(), &gc);
        if move_actor {
            let swarms: Vec<(&[f32], &[f32])> = picks
                .iter()
                .map(|t| (t.obs.as_slice(), t.act.as_slice()))
                .collect();
            let mut ga = vec![0.0f32; self.actor.num_params()];
            stats.q = self.actor_q_gradient(&swarms, &mut ga);
            let demos = demo_t.len() / ad;
            if lambda > 0.0 && demos > 0 {
                let b = cfg.demo_batch.max(1);
                let (mut x, mut t) = (Vec::with_capacity(b * od), Vec::with_capacity(b * ad));
                for _ in 0..b {
                    let r = self.rng.random_range(0..demos);
                    x.extend_from_slice(&demo_x[r * od..(r + 1) * od]);
                    t.extend_from_slice(&demo_t[r * ad..(r + 1) * ad]);
                }
                let yb = self.actor.forward(&x, b, &mut wa);
                let s = lambda * 2.0 / (b * ad) as f32;
                let mut mse = 0.0f64;
                let d: Vec<f32> = yb
                    .iter()
                    .zip(&t)
                    .map(|(y, t)| {
                        mse += ((y - t) as f64).powi(2);
                        s * (y - t)
                    })
                    .collect();
                stats.imitation = mse / (b * ad) as f64;
                let mut gb = vec![0.0f32; self.actor.num_params()];
                self.actor.backward(&mut wa, &d, Some(&mut gb), None);
                ga.iter_mut().zip(&gb).for_each(|(a, b)| *a += b);
            }
            self.actor_adam.step(self.actor.params_mut(), &ga);
        }
        self.critic_target.soft_update_from(&self.critic, cfg.tau);
        self.actor_target.soft_update_from(&self.actor, cfg.tau);
        self.updates += 1;
        stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::nn::reference::forward_f64;

    fn swarm(rng: &mut ChaCha8Rng, n: usize, od: usize, ad: usize) -> (Vec<f32>, Vec<f32>) {
        let o = (0..n * od).map(|_| rng.random_range(-1.0..1.0)).collect();
        let a = (0..n * ad).map(|_| rng.random_range(-1.0..1.0)).collect();
        (o, a)
    }

    /// -mean_i Q_i(o_i, pi(o_i), mean o, mean ctx) from the definition, in f64.
    fn actor_loss_f64(t: &FineTuner, actor_params: &[f64], swarms: &[(Vec<f32>, Vec<f32>)]) -> f64 {
        let (od, ad) = (t.actor.in_dim(), t.actor.out_dim());
        let cp: Vec<f64> = t.critic.params().iter().map(|&v| v as f64).collect();
        let (mut sum, mut rows) = (0.0, 0);
        for (obs, ctx) in swarms {
            let n = obs.len() / od;
            let mut mo = vec![0.0f64; od];
            let mut ma = vec![0.0f64; ad];
            for i in 0..n {
                for k in 0..od {
                    mo[k] += obs[i * od + k] as f64 / n as f64;
                }
                for k in 0..ad {
                    ma[k] += ctx[i * ad + k] as f64 / n as f64;
                }
            }
            for i in 0..n {
                let o: Vec<f64> = obs[i * od..(i + 1) * od]
                    .iter()
                    .map(|&v| v as f64)
                    .collect();
                let a = forward_f64(&t.actor, actor_params, &o);
                let input: Vec<f64> = o.iter().chain(&a).chain(&mo).chain(&ma).copied().collect();
                sum += forward_f64(&t.critic, &cp, &input)[0];
                rows += 1;
            }
        }
        -sum / rows as f64
    }

    #[test]
    fn learn_finetune_actor_gradient_matches_finite_differences() {
        // Two swarms of different sizes through the critic: the chain rule through the critic's
        // input gradient (d Q / d a_i) into the actor, against central differences of the f64
        // definition.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (od, ad) = (4, 2);
        let actor = Mlp::new(&[od, 6, ad], OutputActivation::Tanh, 1.0, &mut rng);
        let mut t = FineTuner::new(actor, &[8, 5], 1e-3, 1e-3, 9);
        // A critic of ordinary size (its small default last layer would make every term tiny).
        t.critic = Mlp::new(t.critic.sizes(), OutputActivation::Identity, 1.0, &mut rng);
        let swarms = vec![swarm(&mut rng, 3, od, ad), swarm(&mut rng, 5, od, ad)];
        let refs: Vec<(&[f32], &[f32])> = swarms
            .iter()
            .map(|(o, a)| (o.as_slice(), a.as_slice()))
            .collect();
        let mut g = vec![f32::NAN; t.actor.num_params()];
        t.actor_q_gradient(&refs, &mut g);
        let p: Vec<f64> = t.actor.params().iter().map(|&v| v as f64).collect();
        let h = 1e-6;
        let mut worst = 0.0f64;
        let mut sizeable = 0;
        for i in 0..p.len() {
            let (mut pp, mut pm) = (p.clone(), p.clone());
            pp[i] += h;
            pm[i] -= h;
            let num =
                (actor_loss_f64(&t, &pp, &swarms) - actor_loss_f64(&t, &pm, &swarms)) / (2.0 * h);
            if num.abs() > 1e-3 {
                sizeable += 1;
            }
            worst = worst.max((g[i] as f64 - num).abs() / num.abs().max(1e-3));
        }
        assert!(sizeable > p.len() / 4, "the check is not vacuous");
        assert!(worst < 1e-3, "actor gradient rel err {worst}");
    }

    #[test]
    fn learn_finetune_replay_keeps_demonstrations_and_evicts_the_oldest_flown() {
        let t = |n: usize, r: f32| SwarmTransition {
            obs: vec![0.0; n * 2],
            act: vec![0.0; n],
            reward: r,
            next_obs: vec![0.0; n * 2],
        };
        let mut rb = SwarmReplay::new(2, 10);
        rb.push_demo(t(4, -1.0));
        rb.push(t(3, 1.0));
        rb.push(t(3, 2.0));
        assert_eq!(rb.rows(), 10);
        // 13 rows > 10: the oldest flown (3 rows) goes, the demonstration stays.
        rb.push(t(3, 3.0));
        assert_eq!(rb.rows(), 10);
        let rewards: Vec<f32> = (0..rb.len()).map(|k| rb.get(k).reward).collect();
        assert_eq!(rewards, [-1.0, 2.0, 3.0]);
        // A transition larger than the room left evicts every older flown one, never itself.
        rb.push(t(9, 4.0));
        let rewards: Vec<f32> = (0..rb.len()).map(|k| rb.get(k).reward).collect();
        assert_eq!(rewards, [-1.0, 4.0]);
    }

    #[test]
    fn learn_finetune_critic_learns_a_constant_reward_s_value() {
        // Every transition pays 1 and bootstraps: the fixed point is Q = 1 / (1 - gamma) = 2
        // for every agent, whatever the swarm size (gamma 0.5).
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let (od, ad) = (3, 2);
        let actor = Mlp::new(&[od, 8, ad], OutputActivation::Tanh, 1.0, &mut rng);
        let mut tuner = FineTuner::new(actor, &[32, 32], 1e-3, 3e-3, 4);
        let mut rb = SwarmReplay::new(od, 10_000);
        // Each swarm returns to its own state having flown the actor's own actions (the actor
        // does not move here), so every bootstrap is at a stored (state, action).
        for n in [2, 5, 9, 4] {
            let (o, _) = swarm(&mut rng, n, od, ad);
            let mut ws = Workspace::new();
            let a = tuner.actor.forward(&o, n, &mut ws).to_vec();
            rb.push(SwarmTransition {
                obs: o.clone(),
                act: a,
                reward: 1.0,
                next_obs: o,
            });
        }
        let cfg = FinetuneConfig {
            gamma: 0.5,
            tau: 0.05,
            batch: 4,
            demo_batch: 1,
        };
        for _ in 0..3000 {
            tuner.update(&rb, &[], &[], 0.0, &cfg, false);
        }
        let t = rb.get(1);
        let mut cin = Vec::new();
        critic_rows(&mut cin, &t.obs, &t.act, &t.act, od, ad);
        let mut ws = Workspace::new();
        let q = tuner.critic.forward(&cin, 5, &mut ws);
        for v in q {
            assert!((v - 2.0).abs() < 0.1, "Q {v}, want 2");
        }
    }
}
