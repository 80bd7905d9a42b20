//! Trains DDPG on Pendulum-v1 with rl-baselines3-zoo's hyper-parameters
//! ([`skycover::learn::env::pendulum::zoo_config`]) and evaluates the deterministic policy.
//!
//! `cargo run --release --example pendulum_ddpg -- --steps 20000 --seed 0`
//!
//! rl-zoo's DDPG reaches about -150 on Pendulum. Measured here (20k steps, mean +- std of 10
//! deterministic evaluation episodes): seed 0 -147.8 +- 70.3, seed 1 -160.8 +- 57.1,
//! seed 2 -115.7 +- 93.7. Runs are deterministic: the same seed prints the same figures.

use clap::Parser;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use skycover::learn::ddpg::Ddpg;
use skycover::learn::env::pendulum::{zoo_config, Pendulum};
use std::time::Instant;

#[derive(Parser)]
struct Args {
    /// Environment steps to train for (rounded up to whole 200-step episodes).
    #[arg(long, default_value_t = 20_000)]
    steps: u64,
    /// Seed of the agent (weights, noise, sampling, resets).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Deterministic evaluation episodes after training.
    #[arg(long, default_value_t = 10)]
    eval_episodes: usize,
}

fn main() {
    let args = Args::parse();
    let mut agent = Ddpg::new(zoo_config(args.seed), 3, 1).expect("valid config");
    let mut env = Pendulum::new();
    let t0 = Instant::now();
    while agent.total_steps() < args.steps {
        let s = agent.train_episode(&mut env);
        if s.episode.is_multiple_of(10) {
            println!(
                "episode {:4} steps {:6} return {:9.2} critic_loss {:.4} actor_loss {:.3} ({:.0} s)",
                s.episode,
                s.total_steps,
                s.ret,
                s.mean_critic_loss,
                s.mean_actor_loss,
                t0.elapsed().as_secs_f64()
            );
        }
    }
    // Evaluation resets come from their own RNG so they do not depend on training.
    let mut rng = ChaCha8Rng::seed_from_u64(1_000_000 + args.seed);
    let rets = agent.evaluate(&mut env, args.eval_episodes, &mut rng);
    let n = rets.len() as f64;
    let mean = rets.iter().sum::<f64>() / n;
    let std = (rets.iter().map(|r| (r - mean) * (r - mean)).sum::<f64>() / n).sqrt();
    println!(
        "seed {} steps {} train_time {:.1} s eval_episodes {} mean_return {:.1} std {:.1}",
        args.seed,
        agent.total_steps(),
        t0.elapsed().as_secs_f64(),
        rets.len(),
        mean,
        std
    );
}
