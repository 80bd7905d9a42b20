//! `skycover train-general`: the general swarm policy ([`crate::planner::general`]) learned by
//! imitation of the convex planner on random scenarios.
//!
//! Round 0 is behaviour cloning: the expert flies random scenarios and every (UAV, period) it
//! meets becomes a demonstration. Each later round is a DAgger round (Ross, Gordon and Bagnell
//! 2011): the current policy flies new random scenarios through the shield, the expert says
//! what it would have commanded at every state the policy reached, and the network is refitted
//! on all demonstrations so far. After every round the policy and the expert fly the same
//! validation scenarios (their own seeds, never used for training or the report), and a row
//! of `rounds.csv` says how close the policy came. The run directory holds the checkpoint (the
//! network, Adam and every demonstration, written atomically after each round), `rounds.csv`,
//! `learning.svg` and `summary.json`; `--resume` continues after the last finished round.
//!
//! With `--finetune-episodes`, DDPG from demonstrations ([`crate::learn::finetune`]) follows the
//! DAgger rounds: the replay is seeded with the expert's transitions, the critic warms up on it,
//! then the policy flies random scenarios (their own seeds) with Gaussian exploration noise
//! through the projection and the shield, and the actor descends the critic's value plus a
//! decaying imitation term on the stored demonstrations. Every block of episodes is validated
//! and checkpointed (a row of `rounds.csv`, stage `finetune`); the policy written is the best on
//! validation coverage of the DAgger result and every fine-tuned block, so fine-tuning never
//! ships a policy worse on validation than imitation alone.

use crate::cli::train::{check_outputs, check_resume_options, process_cpu_seconds};
use crate::io::files::{read_regular, write_atomic};
use crate::learn::checkpoint::{
    decode_finetune_state, decode_imitation_state, encode_actor, encode_finetune_state,
    encode_imitation_state, format_of, FinetuneState, ImitationState, FINETUNE_STATE_FORMAT,
};
use crate::learn::ddpg::standard_normal;
use crate::learn::env::general::{
    demonstrate, fly_transitions, Demonstrations, RewardWeights, FEATURES, FEATURES_V1, OUTPUTS,
};
use crate::learn::finetune::{FineTuner, FinetuneConfig, SwarmReplay, SwarmTransition};
use crate::learn::imitation::{fit_epoch_weighted, mse};
use crate::learn::nn::{Adam, Mlp, OutputActivation, Workspace};
use crate::model::belief::{EpisodeBelief, FieldKnowledge};
use crate::model::field::Vec2;
use crate::model::generate::{generate, GenerateOptions};
use crate::model::scenario::{Scenario, StartFile};
use crate::model::swarm::Command;
use crate::model::SwarmState;
use crate::model::World;
use crate::planner::general::{
    flown_commands, random_world, GeneralPolicy, DEADBAND_KEY, ENCODING, ENCODING_KEY, ENCODING_V1,
};
use crate::planner::{Convex, Planner};
use anyhow::{bail, Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Generator seeds of the training scenarios start here (round r, episode e: + 1000 r + e).
pub const TRAIN_SEEDS: u64 = 1_000_000;
/// Generator seeds of the validation scenarios (the learning curve).
pub const VALIDATION_SEEDS: u64 = 5_000_000;
/// Generator seeds of the fine-tuning scenarios (episode e: + e); the expert's episodes that
/// seed the replay start at + 500 000.
pub const FINETUNE_SEEDS: u64 = 3_000_000;
/// Agent rows the fine-tuning replay keeps (demonstrations included).
pub const REPLAY_ROWS: usize = 200_000;
/// Hidden widths of the fine-tuning critic.
pub const CRITIC_HIDDEN: [usize; 2] = [64, 64];
/// Weight of the disconnection penalty in the fine-tuning reward.
pub const DISCONNECT_WEIGHT: f64 = 1.0;
/// Largest checkpoint read back (bytes).
const MAX_CHECKPOINT_BYTES: u64 = 4 << 30;
/// Header of `rounds.csv`.
pub const ROUNDS_HEADER: &str = "round,stage,coverage_ratio,coverage_interest,expert_coverage_interest,min_connected_fraction,energy_ratio,demonstrations,train_mse,finetune_episodes,reward,seconds";

/// The command line of `skycover train-general`.
#[derive(Debug, Clone, clap::Args)]
pub struct TrainGeneralArgs {
    /// Rounds in all: round 0 clones the expert, each later one is a DAgger round (a resumed
    /// run continues up to this count).
    #[arg(long, default_value_t = 5)]
    pub rounds: u32,
    /// Random scenarios flown per round.
    #[arg(long, default_value_t = 16)]
    pub episodes: u32,
    /// Periods per episode.
    #[arg(long, default_value_t = 150)]
    pub periods: u32,
    /// Smallest swarm of the random scenarios.
    #[arg(long, default_value_t = 10)]
    pub n_min: usize,
    /// Largest swarm of the random scenarios.
    #[arg(long, default_value_t = 200)]
    pub n_max: usize,
    /// The expert the policy imitates: `convex` (the default planner) or `convex-disc` (convex
    /// led by the smoothed disc-coverage term, docs/planners.md).
    #[arg(long, value_enum, default_value_t = Expert::Convex)]
    pub expert: Expert,
    /// Share of the random scenarios with 1 to 8 no-fly zones.
    #[arg(long, default_value_t = 0.0)]
    pub zone_share: f64,
    /// Share of the random scenarios on the fixed 1 km square (the rest at the paper's density,
    /// side 1000 sqrt(N / 20) m).
    #[arg(long, default_value_t = 0.0)]
    pub km_share: f64,
    /// Share of the episodes started on the scenario's own ring at the hub (the rest with every
    /// UAV but the sink moved by up to 20 m).
    #[arg(long, default_value_t = 0.0)]
    pub ring_share: f64,
    /// Weight in the imitation loss of a demonstration whose expert command is shorter than
    /// --small-target (1: plain mean squared error), so the policy learns to stop where the
    /// expert has converged.
    #[arg(long, default_value_t = 1.0)]
    pub small_weight: f32,
    /// What counts as a small expert command for --small-weight (units of v_max).
    #[arg(long, default_value_t = 0.05)]
    pub small_target: f32,
    /// Outputs shorter than this hover when the policy flies (units of v_max; written into the
    /// policy file, so serving applies it too; 0: none).
    #[arg(long, default_value_t = 0.0)]
    pub deadband: f64,
    /// The features the network reads: `v2` (with the nearest no-fly zone) or `v1` (the 25
    /// features of the policies trained before zone features, to reproduce them).
    #[arg(long, value_enum, default_value_t = EncodingVersion::V2)]
    pub encoding: EncodingVersion,
    /// Passes over all demonstrations after each round.
    #[arg(long, default_value_t = 6)]
    pub epochs: u32,
    /// Hidden widths, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "64,64")]
    pub hidden: Vec<usize>,
    /// Adam's learning rate.
    #[arg(long, default_value_t = 1e-3)]
    pub lr: f32,
    /// Minibatch size (demonstrations).
    #[arg(long, default_value_t = 256)]
    pub batch_size: usize,
    /// Validation scenarios flown after each round (N spread over the training range).
    #[arg(long, default_value_t = 4)]
    pub validation: u32,
    /// Seed of the network and of the round's draws of N.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The policy file to write. Default: runs/train-general/general.safetensors (outside the
    /// bundled policies/, so training never replaces what the next build compiles in).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Directory for the checkpoint, rounds.csv, learning.svg and summary.json. Default: the
    /// policy path with the extension `.train`.
    #[arg(long)]
    pub run_dir: Option<PathBuf>,
    /// Continue from the run directory's checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Overwrite an existing policy file and the run directory's logs (a fresh run).
    #[arg(long)]
    pub force: bool,
    /// What the policy is told of the field: `known` (the true field, the bundled
    /// `general.safetensors`) or `sensed` (nothing: it flies on the swarm's belief, updated from
    /// what the swarm senses, as a blind `ddpg` plans; the bundled `general-blind.safetensors`).
    #[arg(long, default_value = "known", value_parser = crate::cli::commands::parse_field_knowledge)]
    pub field_knowledge: FieldKnowledge,
    /// With `--field-knowledge sensed`, what the expert labels with: `belief` (convex on the same
    /// belief as the policy) or `truth` (convex on the true field, as LPAC trains).
    #[arg(long, value_enum, default_value_t = ExpertSees::Belief)]
    pub expert_sees: ExpertSees,
    /// DDPG fine-tuning episodes after the DAgger rounds (0: none; a resumed run continues up
    /// to this count).
    #[arg(long, default_value_t = 0)]
    pub finetune_episodes: u32,
    /// Fine-tuning episodes between validations (a row of rounds.csv and a checkpoint each).
    #[arg(long, default_value_t = 8)]
    pub finetune_block: u32,
    /// Standard deviation of the Gaussian exploration noise on the actor's output (units of
    /// v_max).
    #[arg(long, default_value_t = 0.1)]
    pub finetune_noise: f32,
    /// Weight of the imitation term at the first fine-tuning episode.
    #[arg(long, default_value_t = 1.0)]
    pub finetune_lambda: f32,
    /// Factor on the imitation weight per episode (geometric decay).
    #[arg(long, default_value_t = 0.95)]
    pub finetune_decay: f32,
    /// The actor's learning rate during fine-tuning.
    #[arg(long, default_value_t = 1e-4)]
    pub finetune_actor_lr: f32,
    /// The critic's learning rate.
    #[arg(long, default_value_t = 1e-3)]
    pub finetune_critic_lr: f32,
    /// Discount of the fine-tuning return.
    #[arg(long, default_value_t = 0.9)]
    pub finetune_gamma: f32,
    /// Weight of the energy term of the reward (per UAV, in units of tau e0 v_max).
    #[arg(long, default_value_t = 0.05)]
    pub finetune_energy: f64,
    /// Gradient updates after each fine-tuning episode.
    #[arg(long, default_value_t = 100)]
    pub finetune_updates: u32,
    /// Critic-only updates on the expert's transitions before the actor moves.
    #[arg(long, default_value_t = 500)]
    pub finetune_warmup: u32,
    /// Expert episodes whose transitions seed the replay (kept for good).
    #[arg(long, default_value_t = 4)]
    pub finetune_demo_episodes: u32,
    /// Whole-swarm transitions per minibatch.
    #[arg(long, default_value_t = 8)]
    pub finetune_batch: usize,
}

/// The per-UAV encoding a run trains ([`crate::learn::env::general`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum EncodingVersion {
    /// The 25 features of `general-v1` (no zone features).
    V1,
    /// The 28 features of `general-v2`.
    V2,
}

impl EncodingVersion {
    /// Inputs of the network.
    pub fn features(self) -> usize {
        match self {
            EncodingVersion::V1 => FEATURES_V1,
            EncodingVersion::V2 => FEATURES,
        }
    }

    /// The policy file's encoding metadata.
    pub fn name(self) -> &'static str {
        match self {
            EncodingVersion::V1 => ENCODING_V1,
            EncodingVersion::V2 => ENCODING,
        }
    }
}

/// The planner a run imitates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Expert {
    /// The default convex planner.
    Convex,
    /// `convex-disc`: convex led by the disc-coverage term.
    ConvexDisc,
}

impl Expert {
    /// The planner.
    pub fn planner(self) -> Convex {
        match self {
            Expert::Convex => Convex::default(),
            Expert::ConvexDisc => Convex::disc_led(),
        }
    }

    /// Its planner name.
    pub fn name(self) -> &'static str {
        match self {
            Expert::Convex => "convex",
            Expert::ConvexDisc => "convex-disc",
        }
    }
}

/// What the expert of a blind training run plans on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExpertSees {
    /// The swarm's belief, as the policy: the labels use only what the policy could know.
    Belief,
    /// The true field: the labels say where the interest really is.
    Truth,
}

/// What a finished run reports (also `summary.json`).
#[derive(Debug, Clone, serde::Serialize)]
pub struct TrainGeneralReport {
    /// The policy file.
    pub policy: PathBuf,
    /// Rounds done (0 = behaviour cloning only).
    pub rounds: u32,
    /// Demonstrations gathered.
    pub demonstrations: usize,
    /// Every round's row of `rounds.csv`.
    pub curve: Vec<String>,
    /// Fine-tuning episodes done (0: imitation only).
    pub finetune_episodes: u32,
    /// The row of `rounds.csv` whose policy was written (the best on validation coverage of
    /// the DAgger result and the fine-tuned blocks), e.g. `"4 (dagger)"`.
    pub selected: String,
    /// Wall time of this invocation (s).
    pub wall_s: f64,
    /// CPU time of the process (s), where the system says.
    pub cpu_s: Option<f64>,
}

/// How one policy flew the validation scenarios.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Flight {
    /// Mean over scenarios and periods of coverage_interest.
    pub coverage: f64,
    /// The smallest connected_fraction of any period.
    pub min_connected: f64,
    /// Mean energy a period (J).
    pub energy: f64,
}

/// Fly `commands` on `world` from its start for its episode length and score every period on
/// the truth. `commands` is given the world to plan on: `world`, or when its scenario does not
/// know its field the swarm's belief of it.
pub fn fly(world: &World, mut commands: impl FnMut(&World, &SwarmState) -> Vec<Command>) -> Flight {
    let s = &world.scenario;
    let mut state = SwarmState::at_start(world, s.start.clone());
    let mut belief = EpisodeBelief::new(world, &state);
    let mut f = Flight {
        min_connected: 1.0,
        ..Flight::default()
    };
    for _ in 0..s.episode_length {
        let believed = belief.as_ref().map(|b| b.planning_world(world));
        let c = commands(believed.as_ref().unwrap_or(world), &state);
        let moved = world.step(&state.positions, &c, state.sink);
        if let Some(b) = belief.as_mut() {
            b.observe(world, &state.positions, &moved.positions, &moved.sensed);
        }
        let m = world
            .assess(&moved, state.sink, true)
            .metrics
            .expect("asked for metrics");
        f.coverage += m.coverage_interest;
        f.energy += m.energy_j;
        f.min_connected = f.min_connected.min(m.connected_fraction);
        state.positions = moved.positions;
        state.sensed = moved.sensed;
    }
    let periods = s.episode_length.max(1) as f64;
    f.coverage /= periods;
    f.energy /= periods;
    f
}

/// The swarm size of round `round`'s episode `episode`: log-uniform in `[n_min, n_max]`, so
/// small swarms are drawn as often as large ones are flown long.
fn draw_n(seed: u64, round: u32, episode: u32, n_min: usize, n_max: usize) -> usize {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ ((round as u64) << 32 | episode as u64));
    let (lo, hi) = ((n_min as f64).ln(), (n_max as f64 + 1.0).ln());
    (rng.random_range(lo..hi).exp().floor() as usize).clamp(n_min, n_max)
}

/// Start positions: the scenario's ring, every UAV but the sink moved by up to 20 m (start
/// jitter, so the policy sees more than one start).
fn jittered(world: &World, seed: u64) -> Vec<Vec2> {
    let s = &world.scenario;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    s.start
        .iter()
        .enumerate()
        .map(|(i, p)| {
            if i == s.sink {
                return *p;
            }
            let r = 20.0 * rng.random::<f64>().sqrt();
            let a = std::f64::consts::TAU * rng.random::<f64>();
            s.area.clamp(*p + Vec2::new(r * a.cos(), r * a.sin()))
        })
        .collect()
}

/// The demonstrations of one round: each episode on its own random scenario, flown by the
/// expert (round 0) or by `learner` through the shield, labelled by the expert; the episodes
/// are shared between two threads and joined in episode order, so the data do not depend on
/// the threads.
fn gather(a: &TrainGeneralArgs, round: u32, learner: Option<&GeneralPolicy>) -> Demonstrations {
    let episodes: Vec<u32> = (0..a.episodes).collect();
    let per_thread = episodes.len().div_ceil(2).max(1);
    let parts: Vec<Vec<Demonstrations>> = std::thread::scope(|scope| {
        let handles: Vec<_> = episodes
            .chunks(per_thread)
            .map(|chunk| {
                scope.spawn(move || {
                    let expert = a.expert.planner();
                    chunk
                        .iter()
                        .map(|&e| {
                            let n = draw_n(a.seed, round, e, a.n_min, a.n_max);
                            let seed = TRAIN_SEEDS + 1000 * round as u64 + e as u64;
                            let (world, ring) = training_world(a, n, seed);
                            let mut d = Demonstrations::default();
                            let label = |seen: &World, st: &SwarmState| {
                                let on = match a.expert_sees {
                                    ExpertSees::Belief => seen,
                                    ExpertSees::Truth => &world,
                                };
                                match expert.plan(on, st) {
                                    Ok(p) => p.commands,
                                    Err(_) => vec![Command::HOVER; st.positions.len()],
                                }
                            };
                            let start = if ring {
                                world.scenario.start.clone()
                            } else {
                                jittered(&world, seed)
                            };
                            // Round 0 flies the expert's own commands; later rounds the policy's,
                            // through its projection and the shield.
                            let fly = |seen: &World, st: &SwarmState, expert_says: &[Command]| {
                                match learner {
                                    None => expert_says.to_vec(),
                                    Some(p) => p
                                        .plan(seen, st)
                                        .map_or_else(|_| expert_says.to_vec(), |p| p.commands),
                                }
                            };
                            demonstrate(&world, start, a.periods, fly, label, &mut d);
                            d
                        })
                        .collect()
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("a demonstration thread panicked"))
            .collect()
    });
    let mut all = Demonstrations::default();
    let fx = a.encoding.features();
    for d in parts.into_iter().flatten() {
        if fx == FEATURES {
            all.features.extend(d.features);
        } else {
            for row in d.features.chunks_exact(FEATURES) {
                all.features.extend_from_slice(&row[..fx]);
            }
        }
        all.targets.extend(d.targets);
    }
    all
}

/// What kind of random scenario an episode flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScenarioKind {
    /// On the fixed 1 km square (else at the paper's density).
    pub km: bool,
    /// No-fly zones (0 for none).
    pub zones: usize,
}

/// A random scenario for `n` UAVs of `kind`, generator seed `seed`, `periods` long, starting on
/// the 10 m ring at the hub: [`random_world`] when it is at the paper's density without zones.
pub fn random_world_of(n: usize, seed: u64, periods: u32, kind: ScenarioKind) -> World {
    let base = if kind.km {
        GenerateOptions {
            uavs: n,
            seed,
            ..GenerateOptions::default()
        }
    } else {
        GenerateOptions::at_paper_density(n, seed)
    };
    let opts = GenerateOptions {
        name: format!("random-n{n}-s{seed}"),
        no_fly_zones: kind.zones,
        ..base
    };
    let mut file = generate(&opts);
    file.episode_length = Some(periods.max(1));
    file.start = Some(StartFile::Ring { radius: 10.0 });
    World::new(Scenario::resolve(file, "random").expect("generated scenarios are valid"))
}

/// The kind of scenario and start of the episode of generator seed `seed`: drawn with the
/// run's shares of the 1 km square, of zones (then 1 to 8) and of ring starts.
fn draw_kind(a: &TrainGeneralArgs, seed: u64) -> (ScenarioKind, bool) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6b69_6e64);
    let km = rng.random::<f64>() < a.km_share;
    let zones = if rng.random::<f64>() < a.zone_share {
        rng.random_range(1..=8)
    } else {
        0
    };
    let ring = rng.random::<f64>() < a.ring_share;
    (ScenarioKind { km, zones }, ring)
}

/// A random scenario of the training range with the run's field knowledge, and whether the
/// episode starts on its ring (else jittered).
fn training_world(a: &TrainGeneralArgs, n: usize, seed: u64) -> (World, bool) {
    let (kind, ring) = draw_kind(a, seed);
    let mut world = random_world_of(n, seed, a.periods, kind);
    world.scenario.field_knowledge = a.field_knowledge;
    (world, ring)
}

/// The validation scenarios: N spread evenly over the training range; when the run trains on
/// them, every other one on the 1 km square and every third with 4 zones (validation flies
/// the ring start, as the expert's own figures are).
fn validation_worlds(a: &TrainGeneralArgs) -> Vec<World> {
    (0..a.validation)
        .map(|k| {
            let n = if a.validation > 1 {
                a.n_min + (a.n_max - a.n_min) * k as usize / (a.validation as usize - 1)
            } else {
                (a.n_min + a.n_max) / 2
            };
            let kind = ScenarioKind {
                km: a.km_share > 0.0 && k % 2 == 1,
                zones: if a.zone_share > 0.0 && k % 3 == 2 {
                    4
                } else {
                    0
                },
            };
            let mut world = random_world_of(n, VALIDATION_SEEDS + k as u64, a.periods, kind);
            world.scenario.field_knowledge = a.field_knowledge;
            world
        })
        .collect()
}

fn mean_flight(fs: &[Flight]) -> Flight {
    let n = fs.len().max(1) as f64;
    Flight {
        coverage: fs.iter().map(|f| f.coverage).sum::<f64>() / n,
        min_connected: fs.iter().map(|f| f.min_connected).fold(1.0, f64::min),
        energy: fs.iter().map(|f| f.energy).sum::<f64>() / n,
    }
}

/// What identifies a run (a resumed run must match it).
fn identity(a: &TrainGeneralArgs) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    let hidden: Vec<String> = a.hidden.iter().map(|h| h.to_string()).collect();
    for (k, v) in [
        ("train.episodes", a.episodes.to_string()),
        ("train.periods", a.periods.to_string()),
        ("train.n_range", format!("{}..{}", a.n_min, a.n_max)),
        ("train.epochs", a.epochs.to_string()),
        ("train.hidden", hidden.join(",")),
        ("train.lr", a.lr.to_string()),
        ("train.batch_size", a.batch_size.to_string()),
        ("train.validation", a.validation.to_string()),
        ("train.seed", a.seed.to_string()),
    ] {
        m.insert(k.to_string(), v);
    }
    // The later options say so only when set (a run without them has the identity it had).
    let set = [
        (
            a.expert != Expert::Convex,
            "train.expert",
            a.expert.name().to_string(),
        ),
        (
            a.zone_share > 0.0,
            "train.zone_share",
            a.zone_share.to_string(),
        ),
        (a.km_share > 0.0, "train.km_share", a.km_share.to_string()),
        (
            a.ring_share > 0.0,
            "train.ring_share",
            a.ring_share.to_string(),
        ),
        (
            a.small_weight != 1.0,
            "train.small_weight",
            a.small_weight.to_string(),
        ),
        (
            a.small_weight != 1.0,
            "train.small_target",
            a.small_target.to_string(),
        ),
        (a.deadband > 0.0, DEADBAND_KEY, a.deadband.to_string()),
    ];
    for (_, k, v) in set.into_iter().filter(|s| s.0) {
        m.insert(k.to_string(), v);
    }
    // Only a blind run says so (a known-field run's identity is what it always was).
    if a.field_knowledge != FieldKnowledge::Known {
        m.insert(
            "train.field_knowledge".into(),
            a.field_knowledge.name().into(),
        );
        let sees = match a.expert_sees {
            ExpertSees::Belief => "belief",
            ExpertSees::Truth => "truth",
        };
        m.insert("train.expert_sees".into(), sees.into());
    }
    m
}

/// What identifies a run's fine-tuning stage (a resumed run must match it too).
fn finetune_identity(a: &TrainGeneralArgs) -> BTreeMap<String, String> {
    let hidden: Vec<String> = CRITIC_HIDDEN.iter().map(|h| h.to_string()).collect();
    [
        ("finetune.block", a.finetune_block.to_string()),
        ("finetune.noise", a.finetune_noise.to_string()),
        ("finetune.lambda", a.finetune_lambda.to_string()),
        ("finetune.decay", a.finetune_decay.to_string()),
        ("finetune.actor_lr", a.finetune_actor_lr.to_string()),
        ("finetune.critic_lr", a.finetune_critic_lr.to_string()),
        ("finetune.gamma", a.finetune_gamma.to_string()),
        ("finetune.energy", a.finetune_energy.to_string()),
        ("finetune.updates", a.finetune_updates.to_string()),
        ("finetune.warmup", a.finetune_warmup.to_string()),
        (
            "finetune.demo_episodes",
            a.finetune_demo_episodes.to_string(),
        ),
        ("finetune.batch", a.finetune_batch.to_string()),
        ("finetune.critic_hidden", hidden.join(",")),
        ("finetune.replay_rows", REPLAY_ROWS.to_string()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

fn check_finetune_options(a: &TrainGeneralArgs) -> Result<()> {
    let unit = |v: f32| v.is_finite() && (0.0..=1.0).contains(&v);
    if a.finetune_block == 0 {
        bail!("--finetune-block must be at least 1");
    }
    if a.field_knowledge == FieldKnowledge::Prior {
        bail!("--field-knowledge must be known or sensed (a random scenario has no prior to give)");
    }
    if a.finetune_episodes > 0 && a.encoding != EncodingVersion::V2 {
        bail!("--finetune-episodes needs --encoding v2");
    }
    if a.finetune_episodes > 0 && a.field_knowledge != FieldKnowledge::Known {
        bail!("--finetune-episodes needs --field-knowledge known: fine-tuning does not fly a belief yet");
    }
    if !(a.finetune_noise.is_finite() && (0.0..=2.0).contains(&a.finetune_noise)) {
        bail!("--finetune-noise must be a number in [0, 2] (units of v_max)");
    }
    let lambda_ok = a.finetune_lambda.is_finite() && a.finetune_lambda >= 0.0;
    if !lambda_ok || !unit(a.finetune_decay) {
        bail!("--finetune-lambda must be >= 0 and --finetune-decay in [0, 1]");
    }
    for (name, lr) in [
        ("--finetune-actor-lr", a.finetune_actor_lr),
        ("--finetune-critic-lr", a.finetune_critic_lr),
    ] {
        if !(lr.is_finite() && lr > 0.0 && lr <= 1.0) {
            bail!("{name} must be in (0, 1], got {lr}");
        }
    }
    if !(unit(a.finetune_gamma) && a.finetune_gamma < 1.0) {
        bail!("--finetune-gamma must be in [0, 1)");
    }
    if !(a.finetune_energy.is_finite() && a.finetune_energy >= 0.0) {
        bail!("--finetune-energy must be a finite number >= 0");
    }
    if a.finetune_episodes > 0 && (a.finetune_demo_episodes == 0 || a.finetune_batch == 0) {
        bail!("--finetune-demo-episodes and --finetune-batch must be positive");
    }
    Ok(())
}

/// The expert's transitions that seed the replay: convex flies `k` random scenarios of the
/// fine-tuning range (two threads, joined in episode order).
fn expert_transitions(a: &TrainGeneralArgs, weights: &RewardWeights) -> Vec<SwarmTransition> {
    let episodes: Vec<u32> = (0..a.finetune_demo_episodes).collect();
    let per_thread = episodes.len().div_ceil(2).max(1);
    std::thread::scope(|scope| {
        let handles: Vec<_> = episodes
            .chunks(per_thread)
            .map(|chunk| {
                scope.spawn(move || {
                    let expert = a.expert.planner();
                    let mut out = Vec::new();
                    for &k in chunk {
                        let n = draw_n(a.seed, 0x4000_0000 | k, 0, a.n_min, a.n_max);
                        let seed = FINETUNE_SEEDS + 500_000 + k as u64;
                        let world = random_world(n, seed, a.periods);
                        let fly = |st: &SwarmState, _: &[f32]| match expert.plan(&world, st) {
                            Ok(p) => p.commands,
                            Err(_) => vec![Command::HOVER; st.positions.len()],
                        };
                        let start = jittered(&world, seed);
                        fly_transitions(&world, start, a.periods, fly, weights, &mut out);
                    }
                    out
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("an expert thread panicked"))
            .collect()
    })
}

/// How the policy and the expert flew the validation scenarios, as a row of `rounds.csv`.
#[allow(clippy::too_many_arguments)]
fn csv_row(
    round: usize,
    stage: &str,
    flight: &Flight,
    expert: &Flight,
    demonstrations: usize,
    loss: f64,
    finetune_episodes: u32,
    reward: Option<f64>,
    seconds: f64,
) -> String {
    format!(
        "{round},{stage},{:.4},{:.4},{:.4},{:.4},{:.3},{demonstrations},{loss:.5},{finetune_episodes},{},{seconds:.1}",
        flight.coverage / expert.coverage.max(1e-12),
        flight.coverage,
        expert.coverage,
        flight.min_connected,
        flight.energy / expert.energy.max(1e-12),
        reward.map_or(String::new(), |r| format!("{r:.4}")),
    )
}

/// A row's field `k`.
fn field(row: &str, k: usize) -> Option<&str> {
    row.split(',').nth(k)
}

fn learning_svg(rows: &[String], expert: &str) -> String {
    let col = |k: usize| -> Vec<(f64, f64)> {
        rows.iter()
            .filter_map(|r| Some((field(r, 0)?.parse().ok()?, field(r, k)?.parse().ok()?)))
            .collect()
    };
    crate::io::plot::line_chart_svg(
        "general policy: validation coverage_interest by row (0 = behaviour cloning, then DAgger rounds, then fine-tuning blocks)",
        "round",
        "coverage_interest",
        &[
            ("policy".to_string(), col(3)),
            (format!("expert ({expert})"), col(4)),
        ],
    )
}

/// The fine-tuning stage's state besides the imitation state.
struct Tuning {
    tuner: FineTuner,
    replay: SwarmReplay,
    best: Mlp,
    flight_rng: ChaCha8Rng,
    /// Episodes done.
    episodes: u32,
    /// The row of `rounds.csv` whose policy `best` is.
    best_row: usize,
}

/// Run `skycover train-general` from its command line.
pub fn run(a: TrainGeneralArgs, progress: bool) -> Result<TrainGeneralReport> {
    if a.n_min < 2 || a.n_max < a.n_min || a.n_max > 1000 {
        bail!("--n-min and --n-max must satisfy 2 <= n-min <= n-max <= 1000");
    }
    if a.rounds == 0 || a.episodes == 0 || a.periods == 0 || a.hidden.is_empty() {
        bail!("--rounds, --episodes, --periods and --hidden must be positive");
    }
    if a.hidden.contains(&0) || !(a.lr.is_finite() && a.lr > 0.0) || a.batch_size == 0 {
        bail!("--hidden widths, --lr and --batch-size must be positive");
    }
    for (name, v) in [
        ("--zone-share", a.zone_share),
        ("--km-share", a.km_share),
        ("--ring-share", a.ring_share),
    ] {
        if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
            bail!("{name} must be a share in [0, 1], got {v}");
        }
    }
    if !(a.small_weight.is_finite() && a.small_weight > 0.0) {
        bail!(
            "--small-weight must be a finite number > 0, got {}",
            a.small_weight
        );
    }
    if !(a.small_target.is_finite() && (0.0..=1.0).contains(&a.small_target)) {
        bail!(
            "--small-target must be in [0, 1] (units of v_max), got {}",
            a.small_target
        );
    }
    if !(a.deadband.is_finite() && (0.0..1.0).contains(&a.deadband)) {
        bail!(
            "--deadband must be in [0, 1) (units of v_max), got {}",
            a.deadband
        );
    }
    check_finetune_options(&a)?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs/train-general/general.safetensors"));
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let run_dir = a
        .run_dir
        .clone()
        .unwrap_or_else(|| crate::cli::train::default_run_dir(&out));
    check_outputs(&out, &run_dir, a.resume, a.force)?;
    std::fs::create_dir_all(&run_dir)
        .with_context(|| format!("cannot create {}", run_dir.display()))?;
    let ckpt = run_dir.join("checkpoint.safetensors");
    let id = identity(&a);
    let ft_id = finetune_identity(&a);
    let t0 = Instant::now();

    let (mut state, mut rows, mut tuning) = if a.resume && ckpt.exists() {
        let bytes = read_regular(&ckpt, MAX_CHECKPOINT_BYTES, "checkpoint")?;
        let not_ours = || format!("{} is not a general-policy checkpoint", ckpt.display());
        let (st, meta, tuning) = if format_of(&bytes).as_deref() == Some(FINETUNE_STATE_FORMAT) {
            let (fs, meta) = decode_finetune_state(&bytes).with_context(not_ours)?;
            let get = |k: &str| -> Result<u64> {
                meta.get(k)
                    .and_then(|v| v.parse().ok())
                    .with_context(|| format!("{} lacks {k}", ckpt.display()))
            };
            let t = Tuning {
                episodes: get("finetune.episodes_done")? as u32,
                best_row: get("finetune.best_row")? as usize,
                tuner: fs.tuner,
                replay: fs.replay,
                best: fs.best,
                flight_rng: fs.flight_rng,
            };
            (fs.imitation, meta, Some(t))
        } else {
            let (st, meta) = decode_imitation_state(&bytes).with_context(not_ours)?;
            (st, meta, None)
        };
        if st.net.in_dim() != a.encoding.features() {
            bail!(
                "{} holds a network of {} inputs; --encoding {:?} trains {} (train into a new --run-dir, or give the run's own --encoding)",
                ckpt.display(),
                st.net.in_dim(),
                a.encoding,
                a.encoding.features()
            );
        }
        let mut expected: Vec<(&str, String)> =
            id.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
        if tuning.is_some() {
            expected.extend(ft_id.iter().map(|(k, v)| (k.as_str(), v.clone())));
        }
        check_resume_options(&ckpt, &meta, &expected)?;
        let rows: Vec<String> = meta
            .get("train.csv")
            .map(|c| c.lines().map(String::from).collect())
            .unwrap_or_default();
        (st, rows, tuning)
    } else {
        if a.resume {
            eprintln!("no checkpoint in {}: starting afresh", run_dir.display());
        }
        let mut rng = ChaCha8Rng::seed_from_u64(a.seed);
        let mut sizes = vec![a.encoding.features()];
        sizes.extend(&a.hidden);
        sizes.push(OUTPUTS);
        let net = Mlp::new(&sizes, OutputActivation::Tanh, 1.0, &mut rng);
        let adam = Adam::new(net.num_params(), a.lr);
        (
            ImitationState {
                net,
                adam,
                inputs: Vec::new(),
                targets: Vec::new(),
            },
            Vec::new(),
            None,
        )
    };
    let first = rows
        .iter()
        .filter(|r| field(r, 1) != Some("finetune"))
        .count() as u32;
    if tuning.is_some() && a.rounds > first {
        bail!(
            "{} has fine-tuning after {first} rounds; --rounds cannot grow now (train into a new --run-dir)",
            ckpt.display()
        );
    }
    if first > 0 && first < a.rounds {
        eprintln!(
            "train-general: resuming at round {} of {} from {}",
            first,
            a.rounds,
            ckpt.display()
        );
    }
    let validation = validation_worlds(&a);
    let expert_flight = mean_flight(
        &validation
            .iter()
            .map(|w| {
                let c = a.expert.planner();
                fly(w, |seen, st| c.plan(seen, st).map(|p| p.commands).unwrap())
            })
            .collect::<Vec<_>>(),
    );
    let validate = |p: &GeneralPolicy| -> Flight {
        mean_flight(
            &validation
                .iter()
                .map(|w| fly(w, |seen, st| p.plan(seen, st).map(|p| p.commands).unwrap()))
                .collect::<Vec<_>>(),
        )
    };
    let blocks = a.finetune_episodes.div_ceil(a.finetune_block);
    let done_before = first as u64
        + tuning
            .as_ref()
            .map_or(0, |t| t.episodes.div_ceil(a.finetune_block)) as u64;
    let bar = crate::io::progress::progress_bar(
        progress,
        (a.rounds + blocks) as u64,
        done_before,
        "general",
    );
    let policy_of = |net: &Mlp,
                     round: u32,
                     finetuned: Option<u32>|
     -> Result<(GeneralPolicy, BTreeMap<String, String>)> {
        let mut meta = id.clone();
        meta.insert(ENCODING_KEY.into(), a.encoding.name().into());
        meta.insert("train.rounds".into(), (round + 1).to_string());
        let mut stages = format!("behaviour cloning + {round} DAgger rounds");
        if let Some(e) = finetuned {
            stages.push_str(&format!(" + DDPG fine-tuning ({e} episodes)"));
            meta.extend(ft_id.clone());
            meta.insert("train.finetune_episodes".into(), e.to_string());
        }
        meta.insert("train.stages".into(), stages);
        let p = GeneralPolicy::from_actor("ddpg:general", net.clone(), meta.clone())
            .map_err(anyhow::Error::msg)?;
        Ok((p, meta))
    };
    for round in first..a.rounds {
        let tr = Instant::now();
        let learner = if round == 0 {
            None
        } else {
            Some(policy_of(&state.net, round - 1, None)?.0)
        };
        bar.set_message(format!(
            "round {round}: {} flies",
            if round == 0 { "expert" } else { "policy" }
        ));
        let d = gather(&a, round, learner.as_ref());
        state.inputs.extend(d.features);
        state.targets.extend(d.targets);
        let mut rng = ChaCha8Rng::seed_from_u64(a.seed.wrapping_add(round as u64 * 7919));
        let (small2, small_w) = (a.small_target * a.small_target, a.small_weight);
        let weight = |t: &[f32]| {
            if t[0] * t[0] + t[1] * t[1] < small2 {
                small_w
            } else {
                1.0
            }
        };
        for _ in 0..a.epochs {
            fit_epoch_weighted(
                &mut state.net,
                &mut state.adam,
                &state.inputs,
                &state.targets,
                weight,
                a.batch_size,
                &mut rng,
            );
        }
        let loss = mse(&state.net, &state.inputs, &state.targets);
        let (policy, meta) = policy_of(&state.net, round, None)?;
        let flight = validate(&policy);
        let stage = if round == 0 { "bc" } else { "dagger" };
        let row = csv_row(
            round as usize,
            stage,
            &flight,
            &expert_flight,
            state.targets.len() / OUTPUTS,
            loss,
            0,
            None,
            tr.elapsed().as_secs_f64(),
        );
        rows.push(row.clone());
        let mut ck = id.clone();
        ck.insert("train.csv".into(), rows.join("\n"));
        let bytes = encode_imitation_state(&state, &ck)?;
        write_round(&run_dir, &out, &bytes, &rows, &state.net, &meta)?;
        bar.inc(1);
        if !progress {
            eprintln!("train-general: {ROUNDS_HEADER}\ntrain-general: {row}");
        }
    }
    let imitation_rounds = first.max(a.rounds);
    let weights = RewardWeights {
        energy: a.finetune_energy,
        disconnect: DISCONNECT_WEIGHT,
    };
    let cfg = FinetuneConfig {
        gamma: a.finetune_gamma,
        tau: 0.01,
        batch: a.finetune_batch,
        demo_batch: 256,
    };
    if a.finetune_episodes > 0 && tuning.is_none() {
        bar.set_message("fine-tuning: the expert seeds the replay");
        let mut t = Tuning {
            tuner: FineTuner::new(
                state.net.clone(),
                &CRITIC_HIDDEN,
                a.finetune_actor_lr,
                a.finetune_critic_lr,
                a.seed ^ 0x00f1_4e70,
            ),
            replay: SwarmReplay::new(FEATURES, REPLAY_ROWS),
            best: state.net.clone(),
            flight_rng: ChaCha8Rng::seed_from_u64(a.seed ^ 0x0f11_6470),
            episodes: 0,
            best_row: rows.len().saturating_sub(1),
        };
        for tr in expert_transitions(&a, &weights) {
            t.replay.push_demo(tr);
        }
        for _ in 0..a.finetune_warmup {
            t.tuner.update(&t.replay, &[], &[], 0.0, &cfg, false);
        }
        tuning = Some(t);
    }
    if let Some(t) = tuning.as_mut() {
        let mut tb = Instant::now();
        let mut reward_sum = 0.0;
        let mut flown = 0u32;
        while t.episodes < a.finetune_episodes {
            let e = t.episodes;
            bar.set_message(format!("fine-tuning episode {e}"));
            let lambda = a.finetune_lambda * a.finetune_decay.powi(e as i32);
            let n = draw_n(a.seed, 0x8000_0000 | e, 0, a.n_min, a.n_max);
            let seed = FINETUNE_SEEDS + e as u64;
            let world = random_world(n, seed, a.periods);
            let mut transitions = Vec::new();
            {
                let (actor, rng, noise) = (&t.tuner.actor, &mut t.flight_rng, a.finetune_noise);
                let mut ws = Workspace::new();
                let fly = |st: &SwarmState, x: &[f32]| {
                    let mut y = actor.forward(x, st.positions.len(), &mut ws).to_vec();
                    for v in &mut y {
                        *v += noise * standard_normal(rng) as f32;
                    }
                    flown_commands(&world, st, &y)
                };
                let ep = fly_transitions(
                    &world,
                    jittered(&world, seed),
                    a.periods,
                    fly,
                    &weights,
                    &mut transitions,
                );
                reward_sum += ep.reward;
                flown += 1;
            }
            for tr in transitions {
                t.replay.push(tr);
            }
            for _ in 0..a.finetune_updates {
                t.tuner
                    .update(&t.replay, &state.inputs, &state.targets, lambda, &cfg, true);
            }
            t.episodes += 1;
            if t.episodes % a.finetune_block != 0 && t.episodes < a.finetune_episodes {
                continue;
            }
            let round = imitation_rounds.saturating_sub(1);
            let (policy, meta) = policy_of(&t.tuner.actor, round, Some(t.episodes))?;
            let flight = validate(&policy);
            let row = csv_row(
                rows.len(),
                "finetune",
                &flight,
                &expert_flight,
                state.targets.len() / OUTPUTS,
                mse(&t.tuner.actor, &state.inputs, &state.targets),
                t.episodes,
                Some(reward_sum / flown.max(1) as f64),
                tb.elapsed().as_secs_f64(),
            );
            let best_cov = rows
                .get(t.best_row)
                .and_then(|r| field(r, 3)?.parse::<f64>().ok())
                .unwrap_or(f64::NEG_INFINITY);
            rows.push(row.clone());
            let best_meta = if flight.coverage > best_cov {
                t.best = t.tuner.actor.clone();
                t.best_row = rows.len() - 1;
                meta
            } else {
                let best_eps = field(&rows[t.best_row], 9)
                    .and_then(|v| v.parse::<u32>().ok())
                    .filter(|&e| e > 0);
                policy_of(&t.best, round, best_eps)?.1
            };
            let mut ck = id.clone();
            ck.extend(ft_id.clone());
            ck.insert("train.csv".into(), rows.join("\n"));
            ck.insert("finetune.episodes_done".into(), t.episodes.to_string());
            ck.insert("finetune.best_row".into(), t.best_row.to_string());
            let fs = FinetuneState {
                imitation: state,
                tuner: t.tuner.clone(),
                replay: std::mem::replace(&mut t.replay, SwarmReplay::new(FEATURES, 0)),
                best: t.best.clone(),
                flight_rng: t.flight_rng.clone(),
            };
            let bytes = encode_finetune_state(&fs, &ck)?;
            state = fs.imitation;
            t.replay = fs.replay;
            write_round(&run_dir, &out, &bytes, &rows, &t.best, &best_meta)?;
            bar.inc(1);
            if !progress {
                eprintln!("train-general: {ROUNDS_HEADER}\ntrain-general: {row}");
            }
            tb = Instant::now();
            reward_sum = 0.0;
            flown = 0;
        }
    }
    bar.finish_and_clear();
    let selected = tuning
        .as_ref()
        .map_or(rows.len().saturating_sub(1), |t| t.best_row);
    let report = TrainGeneralReport {
        policy: out,
        rounds: imitation_rounds,
        demonstrations: state.targets.len() / OUTPUTS,
        finetune_episodes: tuning.as_ref().map_or(0, |t| t.episodes),
        selected: rows.get(selected).map_or(String::new(), |r| {
            format!("{selected} ({})", field(r, 1).unwrap_or("?"))
        }),
        curve: rows,
        wall_s: t0.elapsed().as_secs_f64(),
        cpu_s: process_cpu_seconds(),
    };
    write_atomic(
        &run_dir.join("summary.json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    Ok(report)
}

/// After a round or a fine-tuning block: the checkpoint's bytes, then `rounds.csv` and
/// `learning.svg`, then the policy file (`policy` with `policy_meta`), each atomically.
fn write_round(
    run_dir: &Path,
    out: &Path,
    checkpoint: &[u8],
    rows: &[String],
    policy: &Mlp,
    policy_meta: &BTreeMap<String, String>,
) -> Result<()> {
    write_atomic(&run_dir.join("checkpoint.safetensors"), checkpoint)?;
    let mut csv = format!("{ROUNDS_HEADER}\n");
    for r in rows {
        csv.push_str(r);
        csv.push('\n');
    }
    write_atomic(&run_dir.join("rounds.csv"), csv.as_bytes())?;
    let expert = policy_meta
        .get("train.expert")
        .map_or("convex", String::as_str);
    write_atomic(
        &run_dir.join("learning.svg"),
        learning_svg(rows, expert).as_bytes(),
    )?;
    write_atomic(out, &encode_actor(policy, policy_meta)?)?;
    Ok(())
}
