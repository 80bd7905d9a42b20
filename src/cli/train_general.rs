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

use crate::cli::files::{read_regular, write_atomic};
use crate::cli::train::{check_outputs, check_resume_options, process_cpu_seconds};
use crate::learn::checkpoint::{
    decode_imitation_state, encode_actor, encode_imitation_state, ImitationState,
};
use crate::learn::env::general::{demonstrate, Demonstrations, FEATURES, OUTPUTS};
use crate::learn::imitation::{fit_epoch, mse};
use crate::learn::nn::{Adam, Mlp, OutputActivation};
use crate::model::field::Vec2;
use crate::model::swarm::Command;
use crate::model::SwarmState;
use crate::model::World;
use crate::planner::general::{random_world, GeneralPolicy, ENCODING, ENCODING_KEY};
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
/// Largest checkpoint read back (bytes).
const MAX_CHECKPOINT_BYTES: u64 = 4 << 30;
/// Header of `rounds.csv`.
pub const ROUNDS_HEADER: &str = "round,coverage_ratio,coverage_interest,expert_coverage_interest,min_connected_fraction,energy_ratio,demonstrations,train_mse,seconds";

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

/// Fly `commands` on `world` from its start for its episode length and score every period.
pub fn fly(world: &World, mut commands: impl FnMut(&SwarmState) -> Vec<Command>) -> Flight {
    let s = &world.scenario;
    let mut state = SwarmState {
        ids: s.default_ids(),
        sensed: s.start.iter().map(|p| world.sensed_at(*p)).collect(),
        positions: s.start.clone(),
        sink: s.sink,
    };
    let mut f = Flight {
        min_connected: 1.0,
        ..Flight::default()
    };
    for _ in 0..s.episode_length {
        let c = commands(&state);
        let moved = world.step(&state.positions, &c, state.sink);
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
                    let expert = Convex::default();
                    chunk
                        .iter()
                        .map(|&e| {
                            let n = draw_n(a.seed, round, e, a.n_min, a.n_max);
                            let seed = TRAIN_SEEDS + 1000 * round as u64 + e as u64;
                            let world = random_world(n, seed, a.periods);
                            let mut d = Demonstrations::default();
                            let label = |st: &SwarmState| match expert.plan(&world, st) {
                                Ok(p) => p.commands,
                                Err(_) => vec![Command::HOVER; st.positions.len()],
                            };
                            let start = jittered(&world, seed);
                            // Round 0 flies the expert's own commands; later rounds the policy's,
                            // through its projection and the shield.
                            let fly = |st: &SwarmState, expert_says: &[Command]| match learner {
                                None => expert_says.to_vec(),
                                Some(p) => p
                                    .plan(&world, st)
                                    .map_or_else(|_| expert_says.to_vec(), |p| p.commands),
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
    for d in parts.into_iter().flatten() {
        all.features.extend(d.features);
        all.targets.extend(d.targets);
    }
    all
}

/// The validation scenarios: N spread evenly over the training range.
fn validation_worlds(a: &TrainGeneralArgs) -> Vec<World> {
    (0..a.validation)
        .map(|k| {
            let n = if a.validation > 1 {
                a.n_min + (a.n_max - a.n_min) * k as usize / (a.validation as usize - 1)
            } else {
                (a.n_min + a.n_max) / 2
            };
            random_world(n, VALIDATION_SEEDS + k as u64, a.periods)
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
    m
}

fn learning_svg(rows: &[String]) -> String {
    let col = |k: usize| -> Vec<(f64, f64)> {
        rows.iter()
            .filter_map(|r| {
                let f: Vec<&str> = r.split(',').collect();
                Some((f.first()?.parse().ok()?, f.get(k)?.parse().ok()?))
            })
            .collect()
    };
    crate::batch::plot::line_chart_svg(
        "general policy: validation coverage_interest by round (0 = behaviour cloning)",
        "round",
        "coverage_interest",
        &[
            ("policy".to_string(), col(2)),
            ("expert (convex)".to_string(), col(3)),
        ],
    )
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
    let t0 = Instant::now();

    let (mut state, mut rows) = if a.resume && ckpt.exists() {
        let bytes = read_regular(&ckpt, MAX_CHECKPOINT_BYTES, "checkpoint")?;
        let (st, meta) = decode_imitation_state(&bytes)
            .with_context(|| format!("{} is not a general-policy checkpoint", ckpt.display()))?;
        let expected: Vec<(&str, String)> =
            id.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
        check_resume_options(&ckpt, &meta, &expected)?;
        let rows: Vec<String> = meta
            .get("train.csv")
            .map(|c| c.lines().map(String::from).collect())
            .unwrap_or_default();
        (st, rows)
    } else {
        if a.resume {
            eprintln!("no checkpoint in {}: starting afresh", run_dir.display());
        }
        let mut rng = ChaCha8Rng::seed_from_u64(a.seed);
        let mut sizes = vec![FEATURES];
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
        )
    };
    let first = rows.len() as u32;
    if first > 0 {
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
                let c = Convex::default();
                fly(w, |st| c.plan(w, st).map(|p| p.commands).unwrap())
            })
            .collect::<Vec<_>>(),
    );
    let bar = crate::cli::train::progress_bar(progress, a.rounds as u64, first as u64, "general");
    let policy_of = |net: &Mlp, round: u32| -> Result<(GeneralPolicy, BTreeMap<String, String>)> {
        let mut meta = id.clone();
        meta.insert(ENCODING_KEY.into(), ENCODING.into());
        meta.insert("train.rounds".into(), (round + 1).to_string());
        meta.insert(
            "train.stages".into(),
            format!("behaviour cloning + {round} DAgger rounds"),
        );
        let p = GeneralPolicy::from_actor("ddpg:general", net.clone(), meta.clone())
            .map_err(anyhow::Error::msg)?;
        Ok((p, meta))
    };
    for round in first..a.rounds {
        let tr = Instant::now();
        let learner = if round == 0 {
            None
        } else {
            Some(policy_of(&state.net, round - 1)?.0)
        };
        bar.set_message(format!(
            "round {round}: {} flies",
            if round == 0 { "expert" } else { "policy" }
        ));
        let d = gather(&a, round, learner.as_ref());
        state.inputs.extend(d.features);
        state.targets.extend(d.targets);
        let mut rng = ChaCha8Rng::seed_from_u64(a.seed.wrapping_add(round as u64 * 7919));
        for _ in 0..a.epochs {
            fit_epoch(
                &mut state.net,
                &mut state.adam,
                &state.inputs,
                &state.targets,
                a.batch_size,
                &mut rng,
            );
        }
        let loss = mse(&state.net, &state.inputs, &state.targets);
        let (policy, meta) = policy_of(&state.net, round)?;
        let flight = mean_flight(
            &validation
                .iter()
                .map(|w| fly(w, |st| policy.plan(w, st).map(|p| p.commands).unwrap()))
                .collect::<Vec<_>>(),
        );
        let row = format!(
            "{round},{:.4},{:.4},{:.4},{:.4},{:.3},{},{:.5},{:.1}",
            flight.coverage / expert_flight.coverage.max(1e-12),
            flight.coverage,
            expert_flight.coverage,
            flight.min_connected,
            flight.energy / expert_flight.energy.max(1e-12),
            state.targets.len() / OUTPUTS,
            loss,
            tr.elapsed().as_secs_f64()
        );
        rows.push(row.clone());
        write_round(&run_dir, &out, &state, &id, &rows, &meta)?;
        bar.inc(1);
        if !progress {
            eprintln!("train-general: {ROUNDS_HEADER}\ntrain-general: {row}");
        }
    }
    bar.finish_and_clear();
    let report = TrainGeneralReport {
        policy: out,
        rounds: rows.len() as u32,
        demonstrations: state.targets.len() / OUTPUTS,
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

/// After a round: the checkpoint, then `rounds.csv` and `learning.svg`, then the policy file,
/// each atomically.
fn write_round(
    run_dir: &Path,
    out: &Path,
    state: &ImitationState,
    id: &BTreeMap<String, String>,
    rows: &[String],
    policy_meta: &BTreeMap<String, String>,
) -> Result<()> {
    let mut meta = id.clone();
    meta.insert("train.csv".into(), rows.join("\n"));
    write_atomic(
        &run_dir.join("checkpoint.safetensors"),
        &encode_imitation_state(state, &meta)?,
    )?;
    let mut csv = format!("{ROUNDS_HEADER}\n");
    for r in rows {
        csv.push_str(r);
        csv.push('\n');
    }
    write_atomic(&run_dir.join("rounds.csv"), csv.as_bytes())?;
    write_atomic(&run_dir.join("learning.svg"), learning_svg(rows).as_bytes())?;
    write_atomic(out, &encode_actor(&state.net, policy_meta)?)?;
    Ok(())
}
