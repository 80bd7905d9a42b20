//! DDPG update benchmark for the paper's networks at N = 20 UAVs: state 60 (3N), action 40 (2N),
//! actor 60-512-512-40 (tanh), critic 100-512-512-1, batch 64.
//!
//! Prints the median wall time of one gradient step ([`Ddpg::update`]: sampling, target
//! forward passes, critic forward/backward + Adam, actor forward, critic forward/backward to the
//! input, actor backward + Adam, two soft updates), the GEMM FLOP rate that implies, and beside it
//! this machine's single-core f32 GEMM rate (matrixmultiply sgemm 512^3) measured in the same run.
//!
//! `cargo bench --bench ddpg`. Prints numbers only; asserts nothing about timings.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skycover::learn::ddpg::{Ddpg, DdpgConfig};
use skycover::learn::nn::{Adam, Mlp, Workspace};
use std::hint::black_box;
use std::time::Instant;

mod common;
use common::median;

/// FLOPs (2 per multiply-add) of the matrix products in one update, layer by layer as the code
/// runs them. Bias adds, activations, Adam and soft updates are element-wise and not counted
/// (their time is included in the measurement).
fn update_flops(actor: &Mlp, critic: &Mlp, b: usize) -> f64 {
    let macs = |n: &Mlp| n.macs_per_sample() as f64;
    let first = |n: &Mlp| {
        let l = n.layer_ranges()[0];
        (l.fan_in * l.fan_out) as f64
    };
    let (a, c) = (macs(actor), macs(critic));
    let per_sample = a + c // target actor + target critic forward
        + c               // critic forward
        + c               // critic weight gradients
        + (c - first(critic)) // critic input-side gradients, all layers but the first
        + a + c           // actor forward, critic forward on (s, mu(s))
        + c               // critic gradients w.r.t. its input, all layers (no weight grads)
        + a               // actor weight gradients
        + (a - first(actor)); // actor input-side gradients, all layers but the first
    2.0 * per_sample * b as f64
}

/// Square sgemm operands for the peak measurement.
struct Gemm {
    n: usize,
    a: Vec<f32>,
    b: Vec<f32>,
    c: Vec<f32>,
}

impl Gemm {
    fn new(n: usize) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let a = (0..n * n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let b = (0..n * n).map(|_| rng.random_range(-1.0..1.0)).collect();
        Self {
            n,
            a,
            b,
            c: vec![0.0; n * n],
        }
    }

    /// Seconds for one n^3 sgemm.
    fn time(&mut self) -> f64 {
        let n = self.n;
        let t = Instant::now();
        // SAFETY: all three buffers are n x n row-major and distinct.
        unsafe {
            matrixmultiply::sgemm(
                n,
                n,
                n,
                1.0,
                self.a.as_ptr(),
                n as isize,
                1,
                self.b.as_ptr(),
                n as isize,
                1,
                0.0,
                self.c.as_mut_ptr(),
                n as isize,
                1,
            );
        }
        let dt = t.elapsed().as_secs_f64();
        std::hint::black_box(&self.c);
        dt
    }

    fn flops(&self) -> f64 {
        2.0 * (self.n * self.n * self.n) as f64
    }
}

fn main() {
    let n_uav = 20;
    let (obs_dim, act_dim) = (3 * n_uav, 2 * n_uav);
    let cfg = DdpgConfig {
        buffer_capacity: 10_000,
        ..DdpgConfig::default()
    };
    let batch = cfg.batch_size;
    let mut agent = Ddpg::new(cfg, obs_dim, act_dim).expect("valid config");
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..10_000 {
        let s: Vec<f32> = (0..obs_dim).map(|_| rng.random_range(-1.0..1.0)).collect();
        let a: Vec<f32> = (0..act_dim).map(|_| rng.random_range(-1.0..1.0)).collect();
        let s2: Vec<f32> = (0..obs_dim).map(|_| rng.random_range(-1.0..1.0)).collect();
        agent.observe(&s, &a, rng.random_range(-1.0..1.0), &s2, false);
    }
    // Interleave the two measurements in rounds so that both see the same load from other
    // processes on a shared machine; report the median of each.
    let mut gemm = Gemm::new(512);
    for _ in 0..30 {
        agent.update();
    }
    gemm.time();
    let (mut times, mut gemm_times) = (Vec::new(), Vec::new());
    for _ in 0..20 {
        for _ in 0..15 {
            let t = Instant::now();
            std::hint::black_box(agent.update());
            times.push(t.elapsed().as_secs_f64());
        }
        gemm_times.push(gemm.time());
    }
    let t_update = median(times);
    let gemm_gflops = gemm.flops() / median(gemm_times) / 1e9;
    let flops = update_flops(agent.actor(), agent.critic(), batch);
    let achieved = flops / t_update / 1e9;
    println!(
        "ddpg update (N={n_uav}: state {obs_dim}, action {act_dim}, actor {:?}, critic {:?}, batch {batch})",
        agent.actor().sizes(),
        agent.critic().sizes()
    );
    println!(
        "  median update time      {:.3} ms per gradient step (300 steps)",
        t_update * 1e3
    );
    println!("  GEMM work per update    {:.1} MFLOP", flops / 1e6);
    println!("  achieved                {achieved:.1} GFLOP/s");
    println!("  sgemm 512^3 single core {gemm_gflops:.1} GFLOP/s (median of 20, interleaved)");
    println!("  ratio achieved / sgemm  {:.2}", achieved / gemm_gflops);

    // Where the time goes: the element-wise parameter passes, and one network alone.
    let (actor, critic) = (agent.actor().clone(), agent.critic().clone());
    let np = actor.num_params() + critic.num_params();
    let mut params = vec![0.01f32; np];
    let grads = vec![0.001f32; np];
    let mut adam = Adam::new(np, 1e-3);
    let t_adam = median(
        (0..50)
            .map(|_| {
                let t = Instant::now();
                adam.step(&mut params, &grads);
                t.elapsed().as_secs_f64()
            })
            .collect(),
    );
    let mut ct = critic.clone();
    let mut at = actor.clone();
    let t_soft = median(
        (0..50)
            .map(|_| {
                let t = Instant::now();
                ct.soft_update_from(&critic, 0.005);
                at.soft_update_from(&actor, 0.005);
                t.elapsed().as_secs_f64()
            })
            .collect(),
    );
    let x: Vec<f32> = (0..batch * critic.in_dim())
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let dy = vec![1.0f32 / batch as f32; batch];
    let mut ws = Workspace::new();
    let mut g = vec![0.0f32; critic.num_params()];
    let mut dx = vec![0.0f32; x.len()];
    let t_fb = median(
        (0..100)
            .map(|_| {
                let t = Instant::now();
                critic.forward(&x, batch, &mut ws);
                critic.backward(&mut ws, &dy, Some(&mut g), Some(&mut dx));
                t.elapsed().as_secs_f64()
            })
            .collect(),
    );
    let fb_flops = 6.0 * critic.macs_per_sample() as f64 * batch as f64;
    println!(
        "  breakdown: Adam over both nets {:.3} ms (x1 per update), soft update of both {:.3} ms",
        t_adam * 1e3,
        t_soft * 1e3
    );
    println!(
        "  critic forward+backward alone (batch {batch}): {:.3} ms, {:.1} GFLOP/s",
        t_fb * 1e3,
        fb_flops / t_fb / 1e9
    );

    // The serving path: one row through the actor, sgemm (`forward`) against the in-place dot
    // products of `forward_one`, interleaved.
    let row: Vec<f32> = (0..obs_dim).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mut ws1 = Workspace::new();
    let mut scratch = skycover::learn::nn::InferenceScratch::default();
    let (mut t_gemm, mut t_dot) = (Vec::new(), Vec::new());
    for _ in 0..30 {
        let t = Instant::now();
        for _ in 0..50 {
            black_box(actor.forward(black_box(&row), 1, &mut ws1));
        }
        t_gemm.push(t.elapsed().as_secs_f64() / 50.0);
        let t = Instant::now();
        for _ in 0..50 {
            black_box(actor.forward_one(black_box(&row), &mut scratch));
        }
        t_dot.push(t.elapsed().as_secs_f64() / 50.0);
    }
    let (g1, d1) = (median(t_gemm), median(t_dot));
    println!(
        "  actor forward, one row: sgemm {:.1} us, forward_one {:.1} us ({:.2}x), {:.1} GFLOP/s",
        g1 * 1e6,
        d1 * 1e6,
        g1 / d1,
        2.0 * actor.macs_per_sample() as f64 / d1 / 1e9
    );
}
