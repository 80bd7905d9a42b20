//! `skycover train`: the shell around [`crate::learn::ddpg`] and [`crate::learn::env::swarm`]
//! that does the I/O: progress bar, per-episode CSV, reward plot, atomic checkpoints, resume,
//! and the policy file.
//!
//! Everything a resumed run needs lives in one checkpoint file: the full training state (see
//! [`crate::learn::checkpoint`]) with, in its metadata, the scenario, the options and the CSV
//! rows so far. The CSV and the plot are rewritten from those rows at every checkpoint, so after
//! a kill they always agree with the checkpoint that `--resume` continues from.

use crate::cli::files::write_atomic;
use crate::learn::checkpoint::{decode_state, encode_policy, encode_state};
use crate::learn::ddpg::{Ddpg, DdpgConfig, Env};
use crate::learn::env::swarm::{EpisodeSummary, SwarmEnv};
use crate::model::scenario::Scenario;
use crate::model::World;
use crate::planner::ddpg::{ENCODING, ENCODING_KEY, SHIELD_KEY};
use anyhow::{bail, Context, Result};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// Options of one training run.
#[derive(Debug, Clone)]
pub struct TrainOptions {
    /// Episodes to train in all (a resumed run continues up to this count).
    pub episodes: u64,
    /// Seed of all randomness (networks, noise, replay sampling).
    pub seed: u64,
    /// Where the policy file goes.
    pub out: PathBuf,
    /// Where the checkpoint, CSV, plot and summary go.
    pub run_dir: PathBuf,
    /// Checkpoint every this many episodes.
    pub checkpoint_every: u64,
    /// Multiplier of the reward the learner sees (logged rewards are unscaled).
    pub reward_scale: f64,
    /// Continue from the run directory's checkpoint.
    pub resume: bool,
    /// Draw a progress bar.
    pub progress: bool,
    /// Train (and later fly) through the connectivity shield.
    pub shield: bool,
    /// DDPG hyper-parameters (the seed is overwritten by `seed`).
    pub ddpg: DdpgConfig,
}

/// The CSV header of the per-episode log.
pub const CSV_HEADER: &str = "episode,reward,interest,spread,connected,energy_j,collisions,coverage_connected,coverage_interest,coverage_area,connected_fraction,lloyd_cost,final_coverage_interest,final_connected_fraction,critic_loss,actor_loss,steps_per_s";

fn csv_row(episode: u64, s: &EpisodeSummary, critic: f64, actor: f64, sps: f64) -> String {
    let t = s.terms.unwrap_or(crate::model::reward::RewardTerms {
        interest: 0.0,
        spread: 0.0,
        connected: 0.0,
        energy_j: 0.0,
        collisions: 0.0,
        coverage_connected: 0.0,
    });
    let m = s.mean_metrics.expect("an episode has at least one period");
    let f = s.final_metrics.expect("an episode has at least one period");
    let fin = |x: f64| {
        if x.is_finite() {
            format!("{x:.6}")
        } else {
            String::new()
        }
    };
    format!(
        "{episode},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6e},{:.6},{:.6},{},{},{:.1}",
        s.reward,
        t.interest,
        t.spread,
        t.connected,
        t.energy_j,
        t.collisions,
        t.coverage_connected,
        m.coverage_interest,
        m.coverage_area,
        m.connected_fraction,
        m.lloyd_cost,
        f.coverage_interest,
        f.connected_fraction,
        fin(critic),
        fin(actor),
        sps
    )
}

/// Rewards (column 2) of CSV rows.
pub fn rewards_of(rows: &[String]) -> Vec<f64> {
    rows.iter()
        .filter_map(|r| r.split(',').nth(1)?.parse().ok())
        .collect()
}

/// The result of a finished run.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TrainReport {
    /// Scenario name.
    pub scenario: String,
    /// N.
    pub n: usize,
    /// Episodes trained.
    pub episodes: u64,
    /// Seed.
    pub seed: u64,
    /// Reward mode the policy was trained with.
    pub reward_mode: String,
    /// Wall time of this invocation (s); a resumed run counts only its own part.
    pub wall_time_s: f64,
    /// Mean episode reward of the first 10 episodes.
    pub initial_reward: f64,
    /// Mean episode reward of the last 50 episodes (or fewer).
    pub final_reward: f64,
    /// (final - initial) / |initial|.
    pub gain: f64,
    /// First episode from which the 10-episode moving average stays within 5% of the final mean.
    pub converged_at: Option<u64>,
    /// The trained policy, deterministic, one episode from the start.
    pub policy: EpisodeEval,
    /// Hovering for one episode from the start.
    pub hover: EpisodeEval,
}

/// One deterministic episode.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EpisodeEval {
    /// Episode reward (weighted, unscaled).
    pub reward: f64,
    /// Mean coverage_interest over the periods.
    pub coverage_interest: f64,
    /// Mean connected_fraction over the periods.
    pub connected_fraction: f64,
    /// coverage_interest after the last period.
    pub final_coverage_interest: f64,
    /// connected_fraction after the last period.
    pub final_connected_fraction: f64,
    /// Mean Lloyd cost over the periods.
    pub lloyd_cost: f64,
    /// Energy over the episode (J).
    pub energy_j: f64,
}

fn eval_episode(
    world: &Arc<World>,
    shield: bool,
    act: &mut dyn FnMut(&[f32]) -> Vec<f32>,
) -> EpisodeEval {
    let mut env = SwarmEnv::with_shield(Arc::clone(world), 1.0, shield);
    let mut obs = env.reset(&mut ChaCha8Rng::seed_from_u64(0));
    loop {
        let st = env.step(&act(&obs));
        obs = st.obs;
        if st.truncated || st.terminated {
            break;
        }
    }
    let s = env.summary();
    let m = s.mean_metrics.expect("one period at least");
    let f = s.final_metrics.expect("one period at least");
    EpisodeEval {
        reward: s.reward,
        coverage_interest: m.coverage_interest,
        connected_fraction: m.connected_fraction,
        final_coverage_interest: f.coverage_interest,
        final_connected_fraction: f.connected_fraction,
        lloyd_cost: m.lloyd_cost,
        energy_j: s.terms.map(|t| t.energy_j).unwrap_or(0.0),
    }
}

/// The deterministic policy and hovering, one episode each.
pub fn evaluate_policy(
    world: &Arc<World>,
    agent: &Ddpg,
    shield: bool,
) -> (EpisodeEval, EpisodeEval) {
    let n = world.scenario.n();
    let policy = eval_episode(world, shield, &mut |obs| agent.act(obs));
    let hover = eval_episode(world, false, &mut |_| vec![0.0; 2 * n]);
    (policy, hover)
}

/// First episode (1-based) from which the 10-episode moving average stays within 5% of the
/// mean of the last 50 episodes.
pub fn convergence_episode(rewards: &[f64]) -> Option<u64> {
    if rewards.len() < 20 {
        return None;
    }
    let tail = &rewards[rewards.len().saturating_sub(50)..];
    let target = tail.iter().sum::<f64>() / tail.len() as f64;
    let band = 0.05 * target.abs().max(1e-9);
    let ma: Vec<f64> = (9..rewards.len())
        .map(|i| rewards[i - 9..=i].iter().sum::<f64>() / 10.0)
        .collect();
    let mut first = None;
    for (k, m) in ma.iter().enumerate().rev() {
        if (m - target).abs() > band {
            break;
        }
        first = Some(k as u64 + 10);
    }
    first
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// The policy file's metadata.
pub fn policy_metadata(
    world: &World,
    env: &SwarmEnv,
    episodes: u64,
    seed: u64,
) -> BTreeMap<String, String> {
    let s = &world.scenario;
    let mut m = BTreeMap::new();
    m.insert(ENCODING_KEY.into(), ENCODING.into());
    m.insert("scenario".into(), s.name.clone());
    m.insert("n".into(), s.n().to_string());
    m.insert("obs_dim".into(), (3 * s.n()).to_string());
    m.insert("act_dim".into(), (2 * s.n()).to_string());
    m.insert("reward_mode".into(), s.reward_mode.name().into());
    m.insert("episodes".into(), episodes.to_string());
    m.insert("seed".into(), seed.to_string());
    m.insert("v_max".into(), s.v_max.to_string());
    env.normalisation().to_metadata(&mut m);
    m
}

/// Train (or resume training) a policy on `scenario`: a progress bar when `opts.progress`,
/// otherwise a line on stderr at every checkpoint.
pub fn train(scenario: Scenario, opts: &TrainOptions) -> Result<TrainReport> {
    let world = Arc::new(World::new(scenario));
    let s = &world.scenario;
    let scenario_json = serde_json::to_string(&s.to_file())?;
    let mut env = SwarmEnv::with_shield(Arc::clone(&world), opts.reward_scale, opts.shield);
    let ckpt_path = opts.run_dir.join("checkpoint.safetensors");
    let csv_path = opts.run_dir.join("episodes.csv");
    let plot_path = opts.run_dir.join("reward.svg");
    std::fs::create_dir_all(&opts.run_dir)
        .with_context(|| format!("cannot create {}", opts.run_dir.display()))?;

    let (mut agent, mut rows) = if opts.resume && ckpt_path.exists() {
        let bytes = std::fs::read(&ckpt_path)
            .with_context(|| format!("cannot read {}", ckpt_path.display()))?;
        let (agent, meta) = decode_state(&bytes)
            .with_context(|| format!("{} is not a training checkpoint", ckpt_path.display()))?;
        if meta.get("train.scenario").map(String::as_str) != Some(scenario_json.as_str()) {
            bail!("{} was made for another scenario (or one since edited); train into a new --run-dir", ckpt_path.display());
        }
        let same = |k: &str, v: String| meta.get(k) == Some(&v);
        if !same("train.seed", opts.seed.to_string())
            || !same("train.reward_scale", opts.reward_scale.to_string())
            || !same("train.shield", opts.shield.to_string())
        {
            bail!(
                "{} was made with seed {}, reward scale {} and shield {}; resume with the same options",
                ckpt_path.display(),
                meta.get("train.seed").map(String::as_str).unwrap_or("?"),
                meta.get("train.reward_scale").map(String::as_str).unwrap_or("?"),
                meta.get("train.shield").map(String::as_str).unwrap_or("?")
            );
        }
        let rows = checkpoint_rows(&ckpt_path, &meta, agent.episodes())?;
        (agent, rows)
    } else {
        if opts.resume {
            eprintln!(
                "no checkpoint in {}: starting afresh",
                opts.run_dir.display()
            );
        } else if ckpt_path.exists() {
            bail!(
                "{} already holds a checkpoint: pass --resume to continue it, or choose another --run-dir",
                opts.run_dir.display()
            );
        }
        let cfg = DdpgConfig {
            seed: opts.seed,
            ..opts.ddpg.clone()
        };
        (Ddpg::new(cfg, env.obs_dim(), env.act_dim())?, Vec::new())
    };

    let start_episode = agent.episodes();
    let bar = progress_bar(
        opts.progress,
        opts.episodes,
        start_episode,
        format!("train {}", s.name),
    );

    let write_outputs = |agent: &Ddpg, rows: &[String], env: &SwarmEnv| -> Result<()> {
        let mut meta = BTreeMap::new();
        meta.insert("train.scenario".into(), scenario_json.clone());
        meta.insert("train.seed".into(), opts.seed.to_string());
        meta.insert("train.reward_scale".into(), opts.reward_scale.to_string());
        meta.insert("train.shield".into(), opts.shield.to_string());
        meta.insert("train.csv".into(), rows.join("\n"));
        write_atomic(&ckpt_path, &encode_state(agent, &meta)?)?;
        write_episode_log(&csv_path, &plot_path, CSV_HEADER, rows, &s.name)?;
        let mut meta = policy_metadata(&world, env, agent.episodes(), opts.seed);
        meta.insert(
            SHIELD_KEY.into(),
            if opts.shield { "connectivity" } else { "none" }.into(),
        );
        write_atomic(&opts.out, &encode_policy(agent, &meta)?)?;
        Ok(())
    };

    let t0 = Instant::now();
    while agent.episodes() < opts.episodes {
        let t = Instant::now();
        let stats = agent.train_episode(&mut env);
        let sps = stats.steps as f64 / t.elapsed().as_secs_f64().max(1e-9);
        let summary = env.summary();
        rows.push(csv_row(
            stats.episode,
            &summary,
            stats.mean_critic_loss,
            stats.mean_actor_loss,
            sps,
        ));
        let m = summary.final_metrics.expect("an episode has a period");
        bar.set_message(format!(
            "reward {:.1}, connected {:.2}, coverage {:.3}, {:.0} steps/s",
            summary.reward, m.connected_fraction, m.coverage_interest, sps
        ));
        bar.set_position(agent.episodes());
        if agent.episodes() % opts.checkpoint_every.max(1) == 0 || agent.episodes() == opts.episodes
        {
            write_outputs(&agent, &rows, &env)?;
            if !opts.progress {
                // No terminal to draw a bar on (logs, CI): one line per checkpoint instead.
                let done = agent.episodes() - start_episode;
                let rate = done as f64 / t0.elapsed().as_secs_f64().max(1e-9);
                let left = (opts.episodes - agent.episodes()) as f64 / rate.max(1e-9);
                eprintln!(
                    "train {}: episode {}/{}: reward {:.1}, connected {:.2}, coverage {:.3}, {:.0} steps/s, about {:.0} s left",
                    s.name,
                    agent.episodes(),
                    opts.episodes,
                    summary.reward,
                    m.connected_fraction,
                    m.coverage_interest,
                    sps,
                    left
                );
            }
        }
    }
    if agent.episodes() == start_episode {
        // Nothing to train (already at the requested count): still leave consistent outputs.
        write_outputs(&agent, &rows, &env)?;
    }
    bar.finish();

    let rewards = rewards_of(&rows);
    let initial = mean(&rewards[..rewards.len().min(10)]);
    let final_ = mean(&rewards[rewards.len().saturating_sub(50)..]);
    let (policy, hover) = evaluate_policy(&world, &agent, opts.shield);
    let report = TrainReport {
        scenario: s.name.clone(),
        n: s.n(),
        episodes: agent.episodes(),
        seed: opts.seed,
        reward_mode: s.reward_mode.name().into(),
        wall_time_s: t0.elapsed().as_secs_f64(),
        initial_reward: initial,
        final_reward: final_,
        gain: if initial != 0.0 {
            (final_ - initial) / initial.abs()
        } else {
            0.0
        },
        converged_at: convergence_episode(&rewards),
        policy,
        hover,
    };
    write_atomic(
        &opts.run_dir.join("summary.json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    Ok(report)
}

/// An SVG line plot of episode rewards and their 10-episode moving average.
pub fn reward_plot_svg(title: &str, rewards: &[f64]) -> String {
    let raw: Vec<(f64, f64)> = rewards
        .iter()
        .enumerate()
        .map(|(i, r)| (i as f64 + 1.0, *r))
        .collect();
    let ma: Vec<(f64, f64)> = (0..rewards.len())
        .map(|i| {
            let w = &rewards[i.saturating_sub(9)..=i];
            (i as f64 + 1.0, w.iter().sum::<f64>() / w.len() as f64)
        })
        .collect();
    crate::batch::plot::line_chart_svg(
        &format!("{title}: episode reward"),
        "episode",
        "reward",
        &[
            ("episode".to_string(), raw),
            ("10-episode mean".to_string(), ma),
        ],
    )
}

/// Default run directory of a policy file: `<out without extension>.train`.
pub fn default_run_dir(out: &Path) -> PathBuf {
    out.with_extension("train")
}

/// The episode progress bar of a training run (hidden when `show` is false), at `position` of
/// `episodes`.
pub fn progress_bar(
    show: bool,
    episodes: u64,
    position: u64,
    prefix: String,
) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let b = indicatif::ProgressBar::new(episodes);
    b.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix} [{bar:30}] ep {pos}/{len} | {msg} | {elapsed_precise} elapsed, {eta_precise} left",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    b.set_prefix(prefix);
    b.set_position(position);
    b
}

/// Rewrite a run's per-episode CSV (`header`, then `rows`) and its reward plot (the reward is
/// each row's second column), both atomically.
pub fn write_episode_log(
    csv_path: &Path,
    plot_path: &Path,
    header: &str,
    rows: &[String],
    title: &str,
) -> Result<()> {
    let mut csv = String::from(header);
    csv.push('\n');
    for r in rows {
        csv.push_str(r);
        csv.push('\n');
    }
    write_atomic(csv_path, csv.as_bytes())?;
    write_atomic(
        plot_path,
        reward_plot_svg(title, &rewards_of(rows)).as_bytes(),
    )
}

/// Refuse to resume a checkpoint made with other options: every `(key, value)` must match the
/// checkpoint's metadata.
pub fn check_resume_options(
    path: &Path,
    meta: &BTreeMap<String, String>,
    expected: &[(&str, String)],
) -> Result<()> {
    let wrong: Vec<String> = expected
        .iter()
        .filter(|(k, v)| meta.get(*k) != Some(v))
        .map(|(k, v)| {
            format!(
                "{} {} (this run: {v})",
                k.trim_start_matches("train."),
                meta.get(*k).map(String::as_str).unwrap_or("?")
            )
        })
        .collect();
    if !wrong.is_empty() {
        bail!(
            "{} was made with {}; resume with the same options, or train into a new --run-dir",
            path.display(),
            wrong.join(", ")
        );
    }
    Ok(())
}

/// The CSV rows stored in a checkpoint's metadata (`train.csv`), checked against its episode
/// count.
pub fn checkpoint_rows(
    path: &Path,
    meta: &BTreeMap<String, String>,
    episodes: u64,
) -> Result<Vec<String>> {
    let rows: Vec<String> = meta
        .get("train.csv")
        .map(|c| c.lines().map(String::from).collect())
        .unwrap_or_default();
    if rows.len() as u64 != episodes {
        bail!(
            "{} is inconsistent: {} CSV rows for {} episodes",
            path.display(),
            rows.len(),
            episodes
        );
    }
    Ok(rows)
}
