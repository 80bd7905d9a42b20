//! `skycover train`: the shell around [`crate::learn::ddpg`] and [`crate::learn::env::swarm`]
//! that does the I/O: progress bar, per-episode CSV, reward plot, atomic checkpoints, resume,
//! and the policy file.
//!
//! Everything a resumed run needs lives in one checkpoint file: the full training state (see
//! [`crate::learn::checkpoint`]) with, in its metadata, the scenario, the options and the CSV
//! rows so far. The CSV and the plot are rewritten from those rows at every checkpoint, so after
//! a kill they always agree with the checkpoint that `--resume` continues from.

use crate::io::files::{read_regular, write_atomic, MAX_CHECKPOINT_BYTES};
use crate::io::progress::progress_bar;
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
    let files = RunFiles::create(&opts.run_dir)?;
    let mut identity = run_identity(&scenario_json, opts.seed, opts.reward_scale);
    identity.insert("train.shield".to_string(), opts.shield.to_string());
    let cfg = DdpgConfig {
        seed: opts.seed,
        ..opts.ddpg.clone()
    };
    let (mut agent, mut rows) = files.open(
        opts.resume,
        &identity,
        &cfg,
        env.obs_dim(),
        env.act_dim(),
        |meta, made_with| changed_options(opts, &s.reward_mode, meta, made_with),
    )?;

    let start_episode = agent.episodes();
    let bar = progress_bar(
        opts.progress,
        opts.episodes,
        start_episode,
        &format!("train {}", s.name),
    );
    files.say_resuming(&s.name, start_episode, opts.episodes);

    let write_outputs = |agent: &Ddpg, rows: &[String], env: &SwarmEnv| -> Result<()> {
        let mut meta = policy_metadata(&world, env, agent.episodes(), opts.seed);
        meta.insert(
            SHIELD_KEY.into(),
            if opts.shield { "connectivity" } else { "none" }.into(),
        );
        files.write(
            agent, &identity, rows, CSV_HEADER, &s.name, &opts.out, &meta,
        )
    };

    let t0 = Instant::now();
    let mut recent = RecentEpisodes::default();
    while agent.episodes() < opts.episodes {
        let t = Instant::now();
        let stats = agent.train_episode(&mut env);
        let took = t.elapsed().as_secs_f64();
        let sps = stats.steps as f64 / took.max(1e-9);
        recent.push(took);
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
                let left = recent.time_left(opts.episodes - agent.episodes());
                eprintln!(
                    "train {}: episode {}/{}: reward {:.1}, connected {:.2}, coverage {:.3}, {:.0} steps/s, about {:.0} s of training left",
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
    if agent.episodes() > start_episode {
        eprintln!(
            "train {}: {} done; evaluating the policy and hovering (one episode each)",
            s.name,
            crate::io::plural(agent.episodes() as usize, "episode")
        );
    }
    if agent.episodes() == start_episode {
        // Nothing to train (already at the requested count): still leave consistent outputs.
        write_outputs(&agent, &rows, &env)?;
    }
    bar.finish();

    let rewards = rewards_of(&rows);
    let (initial, final_, gain) = reward_gain(&rewards);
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
        gain,
        converged_at: convergence_episode(&rewards),
        policy,
        hover,
    };
    write_atomic(
        &files.summary,
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    Ok(report)
}

/// What identifies a training run in its checkpoint (a trainer adds its own `train.*` options):
/// the resolved scenario as JSON, the seed and the reward scale.
pub fn run_identity(scenario_json: &str, seed: u64, reward_scale: f64) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert("train.scenario".to_string(), scenario_json.to_string());
    m.insert("train.seed".to_string(), seed.to_string());
    m.insert("train.reward_scale".to_string(), reward_scale.to_string());
    m
}

/// Mean reward of the first 10 episodes, of the last 50, and the relative gain between them.
pub fn reward_gain(rewards: &[f64]) -> (f64, f64, f64) {
    let initial = mean(&rewards[..rewards.len().min(10)]);
    let final_ = mean(&rewards[rewards.len().saturating_sub(50)..]);
    let gain = if initial != 0.0 {
        (final_ - initial) / initial.abs()
    } else {
        0.0
    };
    (initial, final_, gain)
}

/// The files of one training run in its directory, shared by every `train` shell: the whole
/// training state in `checkpoint.safetensors` (with, in its metadata, what identifies the run and
/// the CSV rows so far), `episodes.csv` and `reward.svg` rewritten from those rows at every
/// checkpoint (so after a kill they agree with the checkpoint `--resume` continues from), and
/// `summary.json` at the end. Every file is written atomically.
#[derive(Debug, Clone)]
pub struct RunFiles {
    /// The run directory.
    pub dir: PathBuf,
    /// `checkpoint.safetensors`.
    pub checkpoint: PathBuf,
    /// `episodes.csv`.
    pub csv: PathBuf,
    /// `reward.svg`.
    pub plot: PathBuf,
    /// `summary.json`.
    pub summary: PathBuf,
}

impl RunFiles {
    /// The files of `dir`, creating the directory.
    pub fn create(dir: &Path) -> Result<Self> {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        Ok(RunFiles {
            dir: dir.to_path_buf(),
            checkpoint: dir.join("checkpoint.safetensors"),
            csv: dir.join("episodes.csv"),
            plot: dir.join("reward.svg"),
            summary: dir.join("summary.json"),
        })
    }

    /// The agent and CSV rows to continue from: the checkpoint's when `resume` and there is one,
    /// else a new agent of `cfg` for `obs_dim` and `act_dim` (refused when a checkpoint exists
    /// and `resume` is not set, so no run is overwritten). A checkpoint is read only from a
    /// regular file under [`MAX_CHECKPOINT_BYTES`], its content hash checked; resuming is refused
    /// when `changed(metadata, the learner's configuration)` names options that differ (each as
    /// its command-line flag), and then unless every `identity` entry matches the checkpoint's
    /// (the scenario under `train.scenario`, options under other `train.*` keys).
    pub fn open(
        &self,
        resume: bool,
        identity: &BTreeMap<String, String>,
        cfg: &DdpgConfig,
        obs_dim: usize,
        act_dim: usize,
        changed: impl Fn(&BTreeMap<String, String>, &DdpgConfig) -> Vec<String>,
    ) -> Result<(Ddpg, Vec<String>)> {
        let ckpt = &self.checkpoint;
        if !(resume && ckpt.exists()) {
            if resume {
                eprintln!("no checkpoint in {}: starting afresh", self.dir.display());
            } else if ckpt.exists() {
                bail!(
                    "{} already holds a checkpoint: pass --resume to continue it, or choose another --run-dir",
                    self.dir.display()
                );
            }
            return Ok((Ddpg::new(cfg.clone(), obs_dim, act_dim)?, Vec::new()));
        }
        let bytes = read_regular(ckpt, MAX_CHECKPOINT_BYTES, "checkpoint")?;
        let (agent, meta) = decode_state(&bytes)
            .with_context(|| format!("{} is not a usable training checkpoint", ckpt.display()))?;
        if !crate::learn::checkpoint::has_content_hash(&bytes) {
            eprintln!(
                "warning: {} has no content hash (written by an older skycover): loaded unchecked",
                ckpt.display()
            );
        }
        let differ = changed(&meta, agent.config());
        if !differ.is_empty() {
            bail!(
                "cannot resume {}: {}; resume without these options (they are read from the checkpoint), or train into a new --run-dir",
                ckpt.display(),
                differ.join("; ")
            );
        }
        if let Some(sc) = identity.get("train.scenario") {
            if meta.get("train.scenario") != Some(sc) {
                bail!("{} was made for another scenario (or one since edited); train into a new --run-dir", ckpt.display());
            }
        }
        let expected: Vec<(&str, String)> = identity
            .iter()
            .filter(|(k, _)| k.as_str() != "train.scenario")
            .map(|(k, v)| (k.as_str(), v.clone()))
            .collect();
        check_resume_options(ckpt, &meta, &expected)?;
        let rows = checkpoint_rows(ckpt, &meta, agent.episodes())?;
        Ok((agent, rows))
    }

    /// Say where a resumed run continues ("resuming at episode N of M"); nothing for a new run.
    pub fn say_resuming(&self, name: &str, start_episode: u64, episodes: u64) {
        if start_episode > 0 {
            eprintln!(
                "{name}: resuming at episode {} of {episodes} from {}",
                start_episode + 1,
                self.checkpoint.display()
            );
        }
    }

    /// Write the checkpoint (the agent, `identity` and the rows), the CSV (`header` then the
    /// rows), the reward plot (titled `title`) and the policy file `policy` with `policy_meta`,
    /// each atomically, in that order.
    #[allow(clippy::too_many_arguments)]
    pub fn write(
        &self,
        agent: &Ddpg,
        identity: &BTreeMap<String, String>,
        rows: &[String],
        header: &str,
        title: &str,
        policy: &Path,
        policy_meta: &BTreeMap<String, String>,
    ) -> Result<()> {
        let mut meta = identity.clone();
        meta.insert("train.csv".into(), rows.join("\n"));
        write_atomic(&self.checkpoint, &encode_state(agent, &meta)?)?;
        write_episode_log(&self.csv, &self.plot, header, rows, title)?;
        write_atomic(policy, &encode_policy(agent, policy_meta)?)?;
        Ok(())
    }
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
    crate::io::plot::line_chart_svg(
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

/// Episodes the time-left estimate averages over (the latest ones: early episodes of random
/// warm-up actions are faster than learning ones).
pub const RECENT_EPISODES: usize = 10;

/// The durations of the latest [`RECENT_EPISODES`] episodes, for the time-left estimate.
#[derive(Debug, Clone, Default)]
pub struct RecentEpisodes(std::collections::VecDeque<f64>);

impl RecentEpisodes {
    /// Note one episode's duration (s).
    pub fn push(&mut self, seconds: f64) {
        if self.0.len() == RECENT_EPISODES {
            self.0.pop_front();
        }
        self.0.push_back(seconds);
    }

    /// Seconds of training left: `remaining` episodes at the mean duration of the recent ones.
    pub fn time_left(&self, remaining: u64) -> f64 {
        if self.0.is_empty() {
            return 0.0;
        }
        remaining as f64 * self.0.iter().sum::<f64>() / self.0.len() as f64
    }
}

/// The learner options a resumed run would change, each named as its command-line option with
/// the checkpoint's value and the given one (empty when they all agree).
pub fn changed_options(
    opts: &TrainOptions,
    reward_mode: &crate::model::reward::RewardMode,
    meta: &BTreeMap<String, String>,
    made_with: &DdpgConfig,
) -> Vec<String> {
    let mut out = Vec::new();
    let mut check = |flag: &str, was: String, now: String| {
        if was != now {
            out.push(format!(
                "{flag} is {now} but the checkpoint was made with {was}"
            ));
        }
    };
    let stored = |k: &str| meta.get(k).cloned().unwrap_or_else(|| "?".into());
    check("--seed", stored("train.seed"), opts.seed.to_string());
    check(
        "--reward-scale",
        stored("train.reward_scale"),
        opts.reward_scale.to_string(),
    );
    check(
        "--no-shield",
        (stored("train.shield") == "false").to_string(),
        (!opts.shield).to_string(),
    );
    if let Some(mode) = checkpoint_reward_mode(meta) {
        check("--reward-mode", mode, reward_mode.name().to_string());
    }
    let (c, d) = (made_with, &opts.ddpg);
    check(
        "--init-scale",
        c.final_layer_scale.to_string(),
        d.final_layer_scale.to_string(),
    );
    check(
        "--warmup-steps",
        c.warmup_steps.to_string(),
        d.warmup_steps.to_string(),
    );
    check("--actor-lr", c.actor_lr.to_string(), d.actor_lr.to_string());
    check(
        "--critic-lr",
        c.critic_lr.to_string(),
        d.critic_lr.to_string(),
    );
    check(
        "--actor-preact-penalty",
        c.actor_preact_penalty.to_string(),
        d.actor_preact_penalty.to_string(),
    );
    let ou = |n: &crate::learn::ddpg::NoiseConfig| {
        matches!(n, crate::learn::ddpg::NoiseConfig::OrnsteinUhlenbeck { .. }).to_string()
    };
    check("--ou-noise", ou(&c.noise), ou(&d.noise));
    // Anything else of the learner (network sizes, batch, buffer, gamma ...), set by a library
    // caller rather than a flag.
    let rest = |x: &DdpgConfig| DdpgConfig {
        final_layer_scale: 0.0,
        warmup_steps: 0,
        actor_lr: 0.0,
        critic_lr: 0.0,
        actor_preact_penalty: 0.0,
        noise: crate::learn::ddpg::NoiseConfig::None,
        seed: 0,
        ..x.clone()
    };
    if rest(c) != rest(d) {
        out.push("the learner's configuration (network sizes, batch, buffer, discount) differs from the checkpoint's".into());
    }
    out
}

/// The reward mode a checkpoint's scenario was trained with.
pub fn checkpoint_reward_mode(meta: &BTreeMap<String, String>) -> Option<String> {
    let v: serde_json::Value = serde_json::from_str(meta.get("train.scenario")?).ok()?;
    Some(v["reward"]["mode"].as_str()?.to_string())
}

/// The options of the run a checkpoint holds, as a resumed run starts from: learner options
/// and the reward mode.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckpointOptions {
    /// `--seed`.
    pub seed: u64,
    /// `--reward-scale`.
    pub reward_scale: f64,
    /// Whether the run flies through the shield (`--no-shield` absent).
    pub shield: bool,
    /// `--reward-mode`.
    pub reward_mode: Option<String>,
    /// The learner's configuration (init scale, warm-up, learning rates, penalty, noise).
    pub ddpg: DdpgConfig,
}

/// Read the options a checkpoint was made with (the file's content hash is checked).
pub fn checkpoint_options(path: &Path) -> Result<CheckpointOptions> {
    let bytes = read_regular(path, MAX_CHECKPOINT_BYTES, "checkpoint")?;
    let (agent, meta) = decode_state(&bytes)
        .with_context(|| format!("{} is not a usable training checkpoint", path.display()))?;
    let parse = |k: &str| -> Result<&String> {
        meta.get(k)
            .with_context(|| format!("{} lacks {k}", path.display()))
    };
    Ok(CheckpointOptions {
        seed: parse("train.seed")?.parse()?,
        reward_scale: parse("train.reward_scale")?.parse()?,
        shield: parse("train.shield")? != "false",
        reward_mode: checkpoint_reward_mode(&meta),
        ddpg: agent.config().clone(),
    })
}

/// The files a training run writes in its run directory ([`RunFiles`]).
const RUN_FILES: [&str; 4] = [
    "checkpoint.safetensors",
    "episodes.csv",
    "reward.svg",
    "summary.json",
];

/// Whether two paths name the same file: the same after `.` and `..` are resolved against the
/// working directory and every symbolic link in their existing ancestors is followed (neither
/// file need exist).
fn same_path(a: &Path, b: &Path) -> bool {
    fn resolved(p: &Path) -> Option<PathBuf> {
        let abs = std::path::absolute(p).ok()?;
        let mut out = PathBuf::new();
        for c in abs.components() {
            match c {
                std::path::Component::ParentDir => {
                    out.pop();
                }
                std::path::Component::CurDir => {}
                other => out.push(other),
            }
        }
        // Follow links in the longest prefix that exists.
        let mut tail = Vec::new();
        let mut head = out.clone();
        while !head.exists() {
            tail.push(head.file_name()?.to_owned());
            if !head.pop() {
                return Some(out);
            }
        }
        let mut real = std::fs::canonicalize(&head).ok()?;
        real.extend(tail.iter().rev());
        Some(real)
    }
    match (resolved(a), resolved(b)) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    }
}

/// Refuse to overwrite what a user has: an existing policy at `out`, or training logs in
/// `run_dir`, unless `force` (or `resume` with a checkpoint to continue). With `force`, a
/// fresh run's old checkpoint is removed so the new run can start.
pub fn check_outputs(out: &Path, run_dir: &Path, resume: bool, force: bool) -> Result<()> {
    // The policy written over the run's own checkpoint (or a log) would wreck the run: refused
    // even with --force, however the path is spelled.
    if let Some(f) = RUN_FILES.iter().find(|f| same_path(out, &run_dir.join(f))) {
        bail!(
            "--out {} is the run's own {f} in {}: the policy would overwrite it (and --resume would then fail); pass another --out, or another --run-dir",
            out.display(),
            run_dir.display()
        );
    }
    let ckpt = run_dir.join("checkpoint.safetensors");
    if resume && ckpt.exists() {
        return Ok(());
    }
    let logs: Vec<PathBuf> = RUN_FILES
        .iter()
        .map(|f| run_dir.join(f))
        .filter(|p| p.exists())
        .collect();
    if force {
        if ckpt.exists() {
            std::fs::remove_file(&ckpt)
                .with_context(|| format!("cannot remove {}", ckpt.display()))?;
        }
        return Ok(());
    }
    if out.exists() || std::fs::symlink_metadata(out).is_ok() {
        bail!(
            "{} already exists: pass --force to overwrite it, --out to write elsewhere, or --resume to continue the run that wrote it",
            out.display()
        );
    }
    if let Some(p) = logs.first() {
        bail!(
            "{} already holds training logs ({}): pass --force to overwrite them, --run-dir to write elsewhere, or --resume to continue",
            run_dir.display(),
            p.display()

        );
    }
    Ok(())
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

/// CPU time (user + system) of this process so far (s), from /proc (Linux); `None` elsewhere.
/// Training summaries report it beside the wall time, which a shared machine inflates.
pub fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name (which is in parentheses and may hold spaces).
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    Some((utime + stime) / 100.0)
}
