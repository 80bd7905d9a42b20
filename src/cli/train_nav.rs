//! `skycover train-nav`: train a navigator (DQN, DDPG or RDPG) on random cities, with the same
//! progress bar, per-episode CSV, reward plot, atomic checkpoints and `--resume` as
//! `skycover train` (the shared pieces live in [`crate::cli::train`]).
//!
//! Each episode draws a new city from the agent's environment RNG, so training cities are a
//! function of the seed; the held-out evaluation (`skycover nav-eval`) draws its cities from a
//! separate seed range.

use crate::cli::train::{
    check_resume_options, checkpoint_rows, process_cpu_seconds, write_episode_log, RecentEpisodes,
};
use crate::io::files::{read_regular, write_atomic, MAX_CHECKPOINT_BYTES};
use crate::io::progress::progress_bar;
use crate::learn::checkpoint::{
    decode_dqn_state, decode_rdpg_state, decode_state, encode_dqn_policy, encode_dqn_state,
    encode_policy, encode_rdpg_policy, encode_rdpg_state, encode_state,
};
use crate::learn::ddpg::{Ddpg, DdpgConfig, Env, EpisodeStats, NoiseConfig};
use crate::learn::dqn::{Dqn, DqnConfig};
use crate::learn::env::nav::NavEnv;
use crate::learn::rdpg::{Rdpg, RdpgConfig};
use crate::model::city::{CityConfig, Obstacle};
use crate::model::navigation::{NavConfig, NavReward, Outcome, ShieldConfig};
use crate::planner::navigate::learned::{NAV_ALGO_KEY, NAV_CONFIG_KEY};
use anyhow::{bail, Context, Result};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

/// The learner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Algo {
    /// DQN over yaw right / straight / left.
    Dqn,
    /// DDPG with a continuous yaw command.
    Ddpg,
    /// Fast recurrent DPG (LSTM actor and critic).
    Rdpg,
}

impl Algo {
    /// `dqn`, `ddpg` or `rdpg`.
    pub fn name(self) -> &'static str {
        match self {
            Algo::Dqn => "dqn",
            Algo::Ddpg => "ddpg",
            Algo::Rdpg => "rdpg",
        }
    }
}

/// Options of one navigator training run.
#[derive(Debug, Clone)]
pub struct TrainNavOptions {
    /// The learner.
    pub algo: Algo,
    /// Episodes in all (a resumed run continues up to this count).
    pub episodes: u64,
    /// Seed of all randomness (networks, exploration, cities).
    pub seed: u64,
    /// Where the navigator file goes.
    pub out: PathBuf,
    /// Where the checkpoint, CSV, plot and summary go.
    pub run_dir: PathBuf,
    /// Checkpoint every this many episodes.
    pub checkpoint_every: u64,
    /// Multiplier of the reward the learner sees (logs stay unscaled).
    pub reward_scale: f64,
    /// Continue from the run directory's checkpoint.
    pub resume: bool,
    /// Draw a progress bar.
    pub progress: bool,
    /// How cities are drawn.
    pub city: CityConfig,
    /// Flight and sensors.
    pub nav: NavConfig,
    /// The reward.
    pub reward: NavReward,
    /// Obstacles in every city (a scenario's no-fly zones).
    pub fixed: Vec<Obstacle>,
    /// Hidden layer widths of the networks (DQN's Q net, DDPG's actor and critic, RDPG's heads);
    /// the LSTM width of RDPG is the first entry.
    pub hidden: Vec<usize>,
    /// Learning rate (DQN), or the critic's (DDPG, RDPG; the actor's is a tenth of it).
    pub lr: f32,
    /// Steps of random actions before learning.
    pub warmup_steps: u64,
    /// Mini-batch size.
    pub batch_size: usize,
    /// History length of RDPG (steps).
    pub window: usize,
    /// Fly the learner's commands through the ray shield, as they are served.
    pub shield: bool,
}

/// One of the three agents.
#[allow(clippy::large_enum_variant)]
enum Agent {
    Dqn(Dqn),
    Ddpg(Ddpg),
    Rdpg(Rdpg),
}

impl Agent {
    fn new(o: &TrainNavOptions, obs_dim: usize) -> Result<Agent> {
        let h = o.hidden.clone();
        Ok(match o.algo {
            Algo::Dqn => Agent::Dqn(
                Dqn::new(
                    DqnConfig {
                        hidden: h,
                        lr: o.lr,
                        warmup_steps: o.warmup_steps,
                        batch_size: o.batch_size,
                        seed: o.seed,
                        ..DqnConfig::default()
                    },
                    obs_dim,
                )
                .map_err(anyhow::Error::msg)?,
            ),
            Algo::Ddpg => Agent::Ddpg(Ddpg::new(
                DdpgConfig {
                    actor_hidden: h.clone(),
                    critic_hidden: h,
                    critic_lr: o.lr,
                    actor_lr: o.lr / 10.0,
                    buffer_capacity: 200_000,
                    warmup_steps: o.warmup_steps,
                    batch_size: o.batch_size,
                    noise: NoiseConfig::ou_default(),
                    final_layer_scale: 0.1,
                    seed: o.seed,
                    ..DdpgConfig::default()
                },
                obs_dim,
                1,
            )?),
            Algo::Rdpg => Agent::Rdpg(
                Rdpg::new(
                    RdpgConfig {
                        lstm_hidden: h[0],
                        actor_head: h[1..].to_vec(),
                        critic_head: h[1..].to_vec(),
                        critic_lr: o.lr,
                        actor_lr: o.lr / 10.0,
                        warmup_steps: o.warmup_steps,
                        batch_size: o.batch_size,
                        window: o.window,
                        seed: o.seed,
                        ..RdpgConfig::default()
                    },
                    obs_dim,
                    1,
                )
                .map_err(anyhow::Error::msg)?,
            ),
        })
    }

    fn episodes(&self) -> u64 {
        match self {
            Agent::Dqn(a) => a.episodes(),
            Agent::Ddpg(a) => a.episodes(),
            Agent::Rdpg(a) => a.episodes(),
        }
    }

    fn train_episode(&mut self, env: &mut NavEnv) -> EpisodeStats {
        let cap = Some(env.nav_cfg.max_steps);
        match self {
            Agent::Dqn(a) => a.train_episode(env, cap),
            Agent::Ddpg(a) => a.train_episode(env),
            Agent::Rdpg(a) => a.train_episode(env, cap),
        }
    }

    fn encode_state(&self, meta: &BTreeMap<String, String>) -> Result<Vec<u8>> {
        Ok(match self {
            Agent::Dqn(a) => encode_dqn_state(a, meta)?,
            Agent::Ddpg(a) => encode_state(a, meta)?,
            Agent::Rdpg(a) => encode_rdpg_state(a, meta)?,
        })
    }

    fn encode_policy(&self, meta: &BTreeMap<String, String>) -> Result<Vec<u8>> {
        Ok(match self {
            Agent::Dqn(a) => encode_dqn_policy(a, meta)?,
            Agent::Ddpg(a) => encode_policy(a, meta)?,
            Agent::Rdpg(a) => encode_rdpg_policy(a, meta)?,
        })
    }

    fn decode_state(algo: Algo, bytes: &[u8]) -> Result<(Agent, BTreeMap<String, String>)> {
        Ok(match algo {
            Algo::Dqn => {
                let (a, m) = decode_dqn_state(bytes)?;
                (Agent::Dqn(a), m)
            }
            Algo::Ddpg => {
                let (a, m) = decode_state(bytes)?;
                (Agent::Ddpg(a), m)
            }
            Algo::Rdpg => {
                let (a, m) = decode_rdpg_state(bytes)?;
                (Agent::Rdpg(a), m)
            }
        })
    }
}

/// The CSV header of the per-episode log.
pub const CSV_HEADER: &str =
    "episode,reward,outcome,steps,path_length_m,straight_m,critic_loss,actor_loss,steps_per_s";

/// The result of a finished run.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TrainNavReport {
    /// The learner.
    pub algo: String,
    /// Episodes trained.
    pub episodes: u64,
    /// Seed.
    pub seed: u64,
    /// Reward paid.
    pub reward: String,
    /// Wall time of this invocation (s); a resumed run counts only its own part.
    pub wall_time_s: f64,
    /// CPU time of this process over the invocation (s), where the platform reports it.
    pub cpu_time_s: Option<f64>,
    /// Share of the last 100 training episodes (exploring) that reached the goal.
    pub final_success: f64,
    /// Share of the last 100 training episodes that collided.
    pub final_collision: f64,
}

fn outcome_name(o: Outcome) -> &'static str {
    match o {
        Outcome::Flying => "flying",
        Outcome::Reached => "reached",
        Outcome::Collided => "collided",
        Outcome::TimedOut => "timed_out",
    }
}

/// Train (or resume training) a navigator.
pub fn train_nav(o: &TrainNavOptions) -> Result<TrainNavReport> {
    o.city
        .validate()
        .map_err(|e| anyhow::anyhow!("city: {e}"))?;
    o.nav
        .validate()
        .map_err(|e| anyhow::anyhow!("navigation: {e}"))?;
    if o.hidden.is_empty() || o.hidden.contains(&0) {
        bail!("--hidden needs at least one positive width");
    }
    if o.algo == Algo::Rdpg && o.hidden.len() < 2 {
        bail!("--hidden for rdpg: the LSTM width, then at least one head width (e.g. 64,64)");
    }
    if !(o.lr.is_finite() && o.lr > 0.0) {
        bail!("--lr must be a finite number > 0");
    }
    if !(o.reward_scale.is_finite() && o.reward_scale > 0.0) {
        bail!("--reward-scale must be a finite number > 0");
    }
    let mut env = NavEnv::new(
        o.city.clone(),
        o.nav.clone(),
        o.reward.clone(),
        o.fixed.clone(),
    );
    env.reward_scale = o.reward_scale;
    if o.shield {
        env.shield = Some(ShieldConfig::default());
    }
    // A city config that leaves no room for a start and a goal fails here, not mid-run.
    if o.city
        .generate(
            &o.fixed,
            &mut <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(o.seed),
        )
        .is_none()
    {
        bail!("the city settings leave no room for a start and a goal: fewer or smaller buildings");
    }
    std::fs::create_dir_all(&o.run_dir)
        .with_context(|| format!("cannot create {}", o.run_dir.display()))?;
    let ckpt = o.run_dir.join("checkpoint.safetensors");
    let csv_path = o.run_dir.join("episodes.csv");
    let plot_path = o.run_dir.join("reward.svg");
    let mut expected: Vec<(&str, String)> = vec![
        ("train.algo", o.algo.name().to_string()),
        ("train.seed", o.seed.to_string()),
        ("train.reward_scale", o.reward_scale.to_string()),
        ("train.reward", json(&o.reward)),
        ("train.city", json(&o.city)),
        ("train.nav", json(&o.nav)),
        ("train.fixed", json(&o.fixed)),
        ("train.hidden", json(&o.hidden)),
        ("train.lr", o.lr.to_string()),
        ("train.batch_size", o.batch_size.to_string()),
        ("train.window", o.window.to_string()),
    ];
    if o.shield {
        expected.push(("train.shield", json(&ShieldConfig::default())));
    }
    let (mut agent, mut rows) = if o.resume && ckpt.exists() {
        let bytes = read_regular(&ckpt, MAX_CHECKPOINT_BYTES, "checkpoint")?;
        let (agent, meta) = Agent::decode_state(o.algo, &bytes).with_context(|| {
            format!(
                "{} is not a {} training checkpoint",
                ckpt.display(),
                o.algo.name()
            )
        })?;
        check_resume_options(&ckpt, &meta, &expected)?;
        let rows = checkpoint_rows(&ckpt, &meta, agent.episodes())?;
        (agent, rows)
    } else {
        if o.resume {
            eprintln!("no checkpoint in {}: starting afresh", o.run_dir.display());
        } else if ckpt.exists() {
            bail!(
                "{} already holds a checkpoint: pass --resume to continue it, or choose another --run-dir",
                o.run_dir.display()
            );
        }
        (Agent::new(o, env.obs_dim())?, Vec::new())
    };
    let title = format!("train-nav {}", o.algo.name());
    let write_outputs = |agent: &Agent, rows: &[String]| -> Result<()> {
        let mut meta: BTreeMap<String, String> = expected
            .iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect();
        meta.insert("train.csv".into(), rows.join("\n"));
        write_atomic(&ckpt, &agent.encode_state(&meta)?)?;
        write_episode_log(&csv_path, &plot_path, CSV_HEADER, rows, &title)?;
        let mut pm = BTreeMap::new();
        pm.insert(NAV_CONFIG_KEY.to_string(), json(&o.nav));
        pm.insert(NAV_ALGO_KEY.to_string(), o.algo.name().to_string());
        pm.insert("nav.reward".into(), json(&o.reward));
        pm.insert("nav.city".into(), json(&o.city));
        pm.insert("episodes".into(), agent.episodes().to_string());
        pm.insert("seed".into(), o.seed.to_string());
        write_atomic(&o.out, &agent.encode_policy(&pm)?)?;
        Ok(())
    };
    let start = agent.episodes();
    let bar = progress_bar(o.progress, o.episodes, start, &title);
    if start > 0 {
        eprintln!(
            "{title}: resuming at episode {} of {} from {}",
            start + 1,
            o.episodes,
            ckpt.display()
        );
    }
    let mut recent_times = RecentEpisodes::default();
    let t0 = Instant::now();
    let cpu0 = process_cpu_seconds();
    let mut recent: std::collections::VecDeque<Outcome> = Default::default();
    while agent.episodes() < o.episodes {
        let t = Instant::now();
        let st = agent.train_episode(&mut env);
        let took = t.elapsed().as_secs_f64();
        let sps = st.steps as f64 / took.max(1e-9);
        recent_times.push(took);
        let ep = env.episode();
        let fin = |x: f64| {
            if x.is_finite() {
                format!("{x:.6}")
            } else {
                String::new()
            }
        };
        rows.push(format!(
            "{},{:.4},{},{},{:.2},{:.2},{},{},{:.0}",
            st.episode,
            ep.reward,
            outcome_name(ep.outcome),
            ep.steps,
            ep.path_length,
            ep.straight_distance,
            fin(st.mean_critic_loss),
            fin(st.mean_actor_loss),
            sps
        ));
        recent.push_back(ep.outcome);
        if recent.len() > 100 {
            recent.pop_front();
        }
        let share = |w: Outcome| {
            recent.iter().filter(|&&x| x == w).count() as f64 / recent.len().max(1) as f64
        };
        bar.set_message(format!(
            "last 100: success {:.0}%, collision {:.0}%, {:.0} steps/s",
            100.0 * share(Outcome::Reached),
            100.0 * share(Outcome::Collided),
            sps
        ));
        bar.set_position(agent.episodes());
        if agent.episodes() % o.checkpoint_every.max(1) == 0 || agent.episodes() == o.episodes {
            write_outputs(&agent, &rows)?;
            if !o.progress {
                eprintln!(
                    "{title}: episode {}/{}: last 100 success {:.0}%, collision {:.0}%, {:.0} steps/s, about {:.0} s of training left",
                    agent.episodes(),
                    o.episodes,
                    100.0 * share(Outcome::Reached),
                    100.0 * share(Outcome::Collided),
                    sps,
                    recent_times.time_left(o.episodes - agent.episodes())
                );
            }
        }
    }
    if agent.episodes() == start {
        write_outputs(&agent, &rows)?;
    }
    bar.finish();
    let tail: Vec<&String> = rows.iter().rev().take(100).collect();
    let count = |w: &str| {
        tail.iter()
            .filter(|r| r.split(',').nth(2) == Some(w))
            .count() as f64
            / tail.len().max(1) as f64
    };
    let report = TrainNavReport {
        algo: o.algo.name().into(),
        episodes: agent.episodes(),
        seed: o.seed,
        reward: o.reward.name().into(),
        wall_time_s: t0.elapsed().as_secs_f64(),
        cpu_time_s: cpu0.and_then(|c0| Some(process_cpu_seconds()? - c0)),
        final_success: count("reached"),
        final_collision: count("collided"),
    };
    write_atomic(
        &o.run_dir.join("summary.json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    Ok(report)
}

/// Settings as the JSON stored in the metadata.
fn json<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_string(v).expect("settings serialise")
}

/// The command line of `skycover train-nav`.
#[derive(Debug, Clone, clap::Args)]
pub struct TrainNavArgs {
    /// The learner.
    #[arg(long, value_enum)]
    pub algo: Algo,
    /// Episodes in all (a resumed run continues up to this count).
    #[arg(long, default_value_t = 3000)]
    pub episodes: u64,
    /// Seed of all randomness (training cities included).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The navigator file to write. Default: runs/train-nav/<algo>.safetensors (outside the
    /// bundled policies/, so a training run never replaces what the next build compiles in).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Directory for the checkpoint, episodes.csv, reward.svg and summary.json. Default: the
    /// navigator path with the extension `.train`.
    #[arg(long)]
    pub run_dir: Option<PathBuf>,
    /// Continue from the run directory's checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Overwrite an existing navigator file and the run directory's logs (a fresh run).
    #[arg(long)]
    pub force: bool,
    /// Checkpoint every this many episodes.
    #[arg(long, default_value_t = 100)]
    pub checkpoint_every: u64,
    /// The reward: `fast_rdpg` (target, obstacle, free-space and transition terms) or `airsim`
    /// (+10 / -10, progress, yaw penalty).
    #[arg(long, default_value = "fast_rdpg")]
    pub reward: String,
    /// Multiplier of the reward the learner sees (logs stay unscaled).
    #[arg(long, default_value_t = 0.1)]
    pub reward_scale: f64,
    /// Number of range rays.
    #[arg(long, default_value_t = 13)]
    pub rays: usize,
    /// Reach of the rays (m).
    #[arg(long, default_value_t = 40.0)]
    pub ray_range: f64,
    /// Span of the ray fan (degrees).
    #[arg(long, default_value_t = 240.0)]
    pub ray_fan_deg: f64,
    /// Add this scenario's no-fly zones (bundled name or path) to every city, in an area the
    /// scenario's size.
    #[arg(long)]
    pub scenario: Option<String>,
    /// Hidden widths, comma-separated (rdpg: the LSTM width first, then the heads').
    #[arg(long, value_delimiter = ',', default_value = "128,128")]
    pub hidden: Vec<usize>,
    /// Learning rate (DQN), or the critic's (DDPG, RDPG; the actor learns at a tenth of it).
    #[arg(long, default_value_t = 1e-3)]
    pub lr: f32,
    /// Environment steps of random actions before learning starts.
    #[arg(long, default_value_t = 2000)]
    pub warmup_steps: u64,
    /// Mini-batch size (rdpg: sub-sequences per batch).
    #[arg(long, default_value_t = 64)]
    pub batch_size: usize,
    /// History length of rdpg (steps).
    #[arg(long, default_value_t = 8)]
    pub window: usize,
    /// Obstacles at the flight level of every training city, `N` or `LO-HI` (drawn uniformly
    /// per episode). Default: the default cities (36 buildings drawn, about 22 obstacles).
    #[arg(long, value_parser = parse_count_range)]
    pub obstacles: Option<[usize; 2]>,
    /// Fly the learner's commands through the ray shield, as `POST /v1/navigate` and
    /// `nav-eval` serve them.
    #[arg(long)]
    pub shield: bool,
    /// Fly arcs at this turn rate (degrees/s) instead of turn-then-fly; the navigator's
    /// settings record it.
    #[arg(long)]
    pub turn_rate_deg: Option<f64>,
    /// Weight of the clearance penalty of the fast_rdpg reward (0: off).
    #[arg(long, default_value_t = 0.0)]
    pub clearance_penalty: f64,
    /// Distance to a building (m) below which the clearance penalty starts.
    #[arg(long, default_value_t = 4.0)]
    pub clearance_distance: f64,
}

/// `N` or `LO-HI` as an inclusive range.
fn parse_count_range(s: &str) -> Result<[usize; 2], String> {
    let num = |t: &str| {
        t.trim()
            .parse::<usize>()
            .map_err(|_| format!("{s:?}: expected N or LO-HI (whole numbers)"))
    };
    let r = match s.split_once('-') {
        Some((lo, hi)) => [num(lo)?, num(hi)?],
        None => [num(s)?; 2],
    };
    if r[0] > r[1] {
        return Err(format!("{s:?}: LO must not exceed HI"));
    }
    Ok(r)
}

/// Run `skycover train-nav` from its command line.
pub fn run(a: TrainNavArgs, progress: bool) -> Result<TrainNavReport> {
    let mut reward = NavReward::by_name(&a.reward).ok_or_else(|| {
        anyhow::anyhow!(
            "unknown reward {:?}: expected fast_rdpg or airsim",
            a.reward
        )
    })?;
    if !(a.clearance_penalty.is_finite() && a.clearance_penalty >= 0.0) {
        bail!("--clearance-penalty must be a finite number >= 0");
    }
    if !(a.clearance_distance.is_finite() && a.clearance_distance > 0.0) {
        bail!("--clearance-distance must be a finite number > 0");
    }
    match &mut reward {
        NavReward::FastRdpg(w) => {
            w.clearance = a.clearance_penalty;
            w.clearance_distance = a.clearance_distance;
        }
        NavReward::Airsim(_) if a.clearance_penalty > 0.0 => {
            bail!("--clearance-penalty goes with --reward fast_rdpg")
        }
        NavReward::Airsim(_) => {}
    }
    if a.turn_rate_deg.is_some_and(|d| !(d.is_finite() && d > 0.0)) {
        bail!("--turn-rate-deg must be a number > 0");
    }
    if !(a.ray_fan_deg.is_finite() && a.ray_fan_deg >= 0.0 && a.ray_fan_deg <= 360.0) {
        bail!("--ray-fan-deg must be in [0, 360]");
    }
    let nav = NavConfig {
        rays: a.rays,
        ray_range: a.ray_range,
        ray_fan: a.ray_fan_deg.to_radians(),
        turn_rate: a.turn_rate_deg.map(f64::to_radians),
        ..NavConfig::default()
    };
    let mut city = CityConfig {
        obstacles: a.obstacles,
        ..CityConfig::default()
    };
    let mut fixed = vec![];
    if let Some(spec) = &a.scenario {
        let s = crate::io::files::load_scenario(Some(spec))?;
        let scale = (s.area.width * s.area.height) / (city.width * city.height);
        let scaled = |n: usize| ((n as f64) * scale).round() as usize;
        city.buildings = scaled(city.buildings);
        city.obstacles = city.obstacles.map(|[lo, hi]| [scaled(lo), scaled(hi)]);
        city.width = s.area.width;
        city.height = s.area.height;
        fixed = crate::model::city::City::from_scenario(&s).obstacles;
    }
    let out = a
        .out
        .unwrap_or_else(|| PathBuf::from(format!("runs/train-nav/{}.safetensors", a.algo.name())));
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let run_dir = a
        .run_dir
        .unwrap_or_else(|| crate::cli::train::default_run_dir(&out));
    crate::cli::train::check_outputs(&out, &run_dir, a.resume, a.force)?;
    train_nav(&TrainNavOptions {
        algo: a.algo,
        episodes: a.episodes,
        seed: a.seed,
        out,
        run_dir,
        checkpoint_every: a.checkpoint_every,
        reward_scale: a.reward_scale,
        resume: a.resume,
        progress,
        city,
        nav,
        reward,
        fixed,
        hidden: a.hidden,
        lr: a.lr,
        warmup_steps: a.warmup_steps,
        batch_size: a.batch_size,
        window: a.window,
        shield: a.shield,
    })
}
