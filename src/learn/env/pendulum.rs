//! Gymnasium's `Pendulum-v1`, written from its published specification, as an end-to-end check
//! that [`crate::learn::ddpg`] learns. Not used by any service path.
//!
//! Spec: max_speed 8 rad/s, max_torque 2 N m, dt 0.05 s, g 10, m 1, l 1. Per step, with the
//! torque `u` clipped to [-2, 2]:
//! `reward = -(angle_normalize(th)^2 + 0.1 thdot^2 + 0.001 u^2)` (from the state BEFORE the
//! update); `thdot' = clip(thdot + (3g/(2l) sin th + 3/(m l^2) u) dt, -8, 8)`;
//! `th' = th + thdot' dt`. Observation `[cos th, sin th, thdot]`. Reset: `th ~ U[-pi, pi]`,
//! `thdot ~ U[-1, 1]`. Episodes are truncated (never terminated) after 200 steps.
//! The agent's action `a in [-1, 1]` is scaled to the torque `u = 2 a`.
//! Physics is computed in f64, observations handed out as f32.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::learn::ddpg::{DdpgConfig, Env, NoiseConfig, Step};

/// Maximum angular speed (rad/s).
pub const MAX_SPEED: f64 = 8.0;
/// Maximum torque (N m).
pub const MAX_TORQUE: f64 = 2.0;
/// Time step (s).
pub const DT: f64 = 0.05;
/// Gravity (m/s^2).
pub const G: f64 = 10.0;
/// Mass (kg).
pub const M: f64 = 1.0;
/// Length (m).
pub const L: f64 = 1.0;
/// Gymnasium's TimeLimit for Pendulum-v1 (steps).
pub const MAX_EPISODE_STEPS: usize = 200;

/// Angle wrapped to [-pi, pi), like Gymnasium's `((x + pi) % (2 pi)) - pi`.
pub fn angle_normalize(x: f64) -> f64 {
    (x + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

/// The Pendulum-v1 environment.
#[derive(Debug, Clone, Default)]
pub struct Pendulum {
    /// Angle (rad), 0 = upright.
    pub th: f64,
    /// Angular velocity (rad/s).
    pub thdot: f64,
    /// Steps since the last reset.
    pub steps: usize,
}

impl Pendulum {
    /// A pendulum at rest upright; call [`Env::reset`] before use.
    pub fn new() -> Self {
        Self::default()
    }

    /// Current observation `[cos th, sin th, thdot]`.
    pub fn obs(&self) -> Vec<f32> {
        vec![
            self.th.cos() as f32,
            self.th.sin() as f32,
            self.thdot as f32,
        ]
    }

    /// One step with a torque in N m (clipped to [-2, 2]); returns the reward.
    pub fn step_torque(&mut self, u: f64) -> f64 {
        let u = u.clamp(-MAX_TORQUE, MAX_TORQUE);
        let (th, thdot) = (self.th, self.thdot);
        let an = angle_normalize(th);
        let cost = an * an + 0.1 * thdot * thdot + 0.001 * u * u;
        let newthdot = (thdot + (3.0 * G / (2.0 * L) * th.sin() + 3.0 / (M * L * L) * u) * DT)
            .clamp(-MAX_SPEED, MAX_SPEED);
        self.th = th + newthdot * DT;
        self.thdot = newthdot;
        self.steps += 1;
        -cost
    }
}

impl Env for Pendulum {
    fn obs_dim(&self) -> usize {
        3
    }

    fn act_dim(&self) -> usize {
        1
    }

    fn reset(&mut self, rng: &mut ChaCha8Rng) -> Vec<f32> {
        self.th = rng.random_range(-std::f64::consts::PI..=std::f64::consts::PI);
        self.thdot = rng.random_range(-1.0..=1.0);
        self.steps = 0;
        self.obs()
    }

    fn step(&mut self, action: &[f32]) -> Step {
        let reward = self.step_torque(MAX_TORQUE * action[0] as f64);
        Step {
            obs: self.obs(),
            reward: reward as f32,
            terminated: false,
            truncated: self.steps >= MAX_EPISODE_STEPS,
        }
    }
}

/// rl-baselines3-zoo's tuned DDPG hyper-parameters for Pendulum (`hyperparams/ddpg.yml`):
/// net_arch [400, 300], gamma 0.98, buffer 200000, learning_starts 10000, normal noise 0.1,
/// learning rate 1e-3 (actor and critic). Stable-Baselines3 defaults for the rest: batch 256,
/// tau 0.005. One difference: rl-zoo trains once per episode (train_freq 1 episode, gradient
/// steps -1 = as many as environment steps); this crate takes the same number of gradient steps
/// interleaved, one per environment step.
pub fn zoo_config(seed: u64) -> DdpgConfig {
    DdpgConfig {
        actor_hidden: vec![400, 300],
        critic_hidden: vec![400, 300],
        actor_lr: 1e-3,
        critic_lr: 1e-3,
        gamma: 0.98,
        tau: 0.005,
        batch_size: 256,
        buffer_capacity: 200_000,
        warmup_steps: 10_000,
        updates_per_step: 1,
        noise: NoiseConfig::Gaussian { std: 0.1 },
        final_layer_scale: 1.0,
        max_episode_steps: None,
        actor_preact_penalty: 0.0,
        seed,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::ddpg::Ddpg;
    use rand::SeedableRng;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn learn_pendulum_one_step_by_hand() {
        // th = 1, thdot = 0.5, action 0.75 -> u = 1.5 N m.
        // reward = -(1 + 0.1*0.25 + 0.001*2.25) = -1.02725
        // thdot' = 0.5 + (15 sin 1 + 4.5) * 0.05 = 1.3561032386059226
        // th'    = 1 + thdot' * 0.05          = 1.0678051619302962
        let mut p = Pendulum {
            th: 1.0,
            thdot: 0.5,
            steps: 0,
        };
        let s = p.step(&[0.75]);
        assert!((s.reward as f64 + 1.02725).abs() < 1e-6);
        assert!(close(p.thdot, 1.3561032386059226));
        assert!(close(p.th, 1.0678051619302962));
        // cos/sin of 1.0678051619302962 and thdot', rounded to f32.
        let want = [0.482_048_4_f32, 0.876_144_6, 1.356_103_2];
        for (o, w) in s.obs.iter().zip(want) {
            assert!((o - w).abs() < 1e-6, "{o} vs {w}");
        }
        assert!(!s.terminated && !s.truncated);
    }

    #[test]
    fn learn_pendulum_clipping_and_wrapping() {
        // Torque 5 is clipped to 2; the angle 4 rad is wrapped to 4 - 2 pi for the cost.
        // cost = (4 - 2pi)^2 + 0.1 * 7.9^2 + 0.001 * 4 = 11.457935146920741
        let mut p = Pendulum {
            th: 4.0,
            thdot: 7.9,
            steps: 0,
        };
        let r = p.step_torque(5.0);
        assert!(close(r, -11.457935146920741));
        // thdot' = 7.9 + (15 sin 4 + 6) * 0.05 = 7.632398128519054 (no speed clip)
        assert!((p.thdot - 7.632398128519054).abs() < 1e-12);
        // Speed clip: th = 1, thdot = 7.9, u = 2: 7.9 + (15 sin 1 + 6) * 0.05 = 8.83 -> 8.
        let mut p = Pendulum {
            th: 1.0,
            thdot: 7.9,
            steps: 0,
        };
        p.step_torque(2.0);
        assert_eq!(p.thdot, 8.0);
        assert!(close(p.th, 1.4));
        assert!(close(
            angle_normalize(-std::f64::consts::PI - 0.5),
            std::f64::consts::PI - 0.5
        ));
    }

    #[test]
    fn learn_pendulum_time_limit_truncates() {
        let mut p = Pendulum::new();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let o = p.reset(&mut rng);
        assert!(p.th.abs() <= std::f64::consts::PI && p.thdot.abs() <= 1.0);
        assert!(((o[0] * o[0] + o[1] * o[1]) - 1.0).abs() < 1e-6);
        for i in 1..=MAX_EPISODE_STEPS {
            let s = p.step(&[0.0]);
            assert!(!s.terminated);
            assert_eq!(s.truncated, i == MAX_EPISODE_STEPS);
        }
    }

    /// Full rl-zoo run: 20k steps, then 10 deterministic evaluation episodes (the same run as
    /// `cargo run --release --example pendulum_ddpg -- --steps 20000 --seed 0`, which is
    /// deterministic). Measured on the 2-core dev machine (mean +- std of the 10 returns):
    /// seed 0: -147.8 +- 70.3, seed 1: -160.8 +- 57.1, seed 2: -115.7 +- 93.7 (each reproduced
    /// bit for bit by a second run); 3-5 min of training each on the shared, loaded machine. rl-zoo reports about -150 for DDPG. -400 leaves room for other
    /// seeds while still failing for a policy that does not swing up (random: about -1200).
    #[test]
    #[ignore = "trains for 3-5 minutes; run with --release -- --ignored pendulum"]
    fn pendulum_ddpg_learns() {
        let mut ag = Ddpg::new(zoo_config(0), 3, 1).unwrap();
        let mut env = Pendulum::new();
        while ag.total_steps() < 20_000 {
            ag.train_episode(&mut env);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(1_000_000);
        let rets = ag.evaluate(&mut env, 10, &mut rng);
        let mean = rets.iter().sum::<f64>() / rets.len() as f64;
        eprintln!("pendulum seed 0: mean evaluation return {mean:.1}");
        assert!(mean > -400.0, "mean evaluation return {mean}");
    }
}
