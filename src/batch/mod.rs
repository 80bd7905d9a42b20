//! `skycover run` and `skycover merge`: closed-loop batch runs of scenarios x planners x episodes,
//! their reports (CSV, JSON, markdown summary, SVG plots and maps), and sharding.
//!
//! This is a shell module (it reads policy files and writes the output directory). The parts
//! that decide results are pure and live in the same file, above the I/O:
//! [`jittered_start`], [`run_episode`], [`episode_stats`], [`summary_markdown`] and the CSV
//! renderers.
//!
//! # Episodes and seeds
//! The model is deterministic, so an episode is made different from the next one by its start:
//! episode k of a batch with seed S uses seed `s_k = S + k`, and every UAV except the sink is
//! moved from the scenario's start position by a random offset drawn uniformly from the disc of
//! radius [`JITTER_M`] (5 m) with ChaCha8 seeded by `s_k`. An offset is redrawn (up to 64 times,
//! then the UAV keeps its unjittered start) when it would leave the area or end inside a no-fly
//! zone. The sink stays at the hub. Every planner sees the same start for the same k, so
//! planners are compared on equal terms. An episode then runs `episode_length` control periods:
//! plan, [`sanitize`], [`World::step`], [`World::assess`] with metrics.
//!
//! # Sharding
//! The runs are listed in a fixed order: scenarios as given, planners as resolved (in the
//! `--planners` order, `ddpg` expanding to one planner per fitting policy file, sorted by file
//! name), episodes 0..K. Run j belongs to shard `j mod N`. Every output directory (sharded or
//! not) holds `manifest.json` (the options, the resolved scenarios and planners, the shard) and
//! `results.json` (every run's per-period values). [`merge`] checks that the shards were made with
//! the same options, that together they hold each shard exactly once, and writes the same
//! reports an unsharded run writes. Reports hold no timing, so they are byte-identical; planning
//! times are in `steps.csv` and `timing.csv` only.

pub mod geo;
pub mod navigate;
pub mod noise;
pub mod plot;

pub use noise::{run_robustness, NoiseLevel, RunRobustness, StepRobustness};

use crate::io::files::{load_scenario, write_atomic};
use crate::io::plural;
use crate::model::belief::{EpisodeBelief, FieldBelief, FieldKnowledge};
use crate::model::field::Vec2;
use crate::model::metrics::CoverageMetrics;
use crate::model::reward::RewardTerms;
use crate::model::scenario::{Scenario, ScenarioFile};
use crate::model::SwarmState;
use crate::model::World;
use crate::planner::ddpg::LoadedPolicy;
use crate::planner::{sanitize, PlanError, Planner};
use anyhow::{bail, Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::Arc;
use std::time::Instant;

/// Largest offset (m) of a jittered start position from the scenario's start.
pub const JITTER_M: f64 = 5.0;

/// Planner names `--planners` accepts, in the default order. `ddpg` expands to every bundled
/// policy that fits the scenario; `ddpg:<stem>` selects one policy file.
pub const PLANNER_NAMES: &[&str] = &["ddpg", "convex", "lloyd", "lawnmower", "hover"];

/// Version of `manifest.json` and `results.json`.
pub const FORMAT_VERSION: u32 = 1;

/// The planners built into this binary, by name (everything but `ddpg`, which needs a policy
/// file). `None` for a name this build does not have.
pub fn builtin_planner(name: &str) -> Option<Arc<dyn Planner>> {
    crate::planner::by_name(name).map(Arc::from)
}

/// One shard of a batch: `index` in `0..count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard's index, 0-based.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// The whole batch in one shard.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Whether run `j` (in batch order) belongs to this shard.
    pub fn owns(&self, j: usize) -> bool {
        j % self.count == self.index
    }
}

impl FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Shard, String> {
        let bad = || format!("expected a shard as I/N with 0 <= I < N (e.g. 0/4), got {s:?}");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// Options of `skycover run`.
#[derive(Debug, Clone)]
pub struct BatchOptions {
    /// Scenarios: bundled names or paths.
    pub scenarios: Vec<String>,
    /// Requested planner names (see [`PLANNER_NAMES`]).
    pub planners: Vec<String>,
    /// Episodes per (scenario, planner).
    pub episodes: u32,
    /// Batch seed S; episode k uses S + k.
    pub seed: u64,
    /// Output directory.
    pub out: PathBuf,
    /// Directory of DDPG policy files (`*.safetensors`).
    pub policies: PathBuf,
    /// Which shard of the runs to do.
    pub shard: Shard,
    /// Draw a progress bar (otherwise a line per finished run on stderr).
    pub progress: bool,
    /// Noise levels to run every (scenario, planner) at ([`noise`]); `[NoiseLevel::NONE]` for
    /// plain closed-loop runs.
    pub noise: Vec<NoiseLevel>,
    /// Write every episode's trajectories as GeoJSON and QGroundControl plans (`geo/`); every
    /// scenario must then carry a geodetic origin. Default: none.
    pub export_geo: Option<GeoExport>,
    /// What the planners are told of the field ([`FieldKnowledge`]): every scenario is run in
    /// each mode listed, as `<name>-<mode>` when there are several. Empty: each scenario's own.
    pub field_knowledge: Vec<FieldKnowledge>,
    /// Largest offset (m) of a jittered start ([`jittered_start_within`]); 0 starts every
    /// episode on the scenario's own start. Default [`JITTER_M`].
    pub jitter_m: f64,
}

/// Options of the geodetic exports ([`geo`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeoExport {
    /// Time between two waypoints of a QGroundControl plan (s): a waypoint every
    /// `max(1, round(waypoint_period_s / tau))` control periods, and one at the end. Default 10.
    pub waypoint_period_s: f64,
}

impl Default for GeoExport {
    fn default() -> Self {
        GeoExport {
            waypoint_period_s: 10.0,
        }
    }
}

// ------------------------------------------------------------------------------------------
// Pure part: episodes and their statistics.
// ------------------------------------------------------------------------------------------

/// The values recorded for one period (or averaged over an episode): the weighted reward, every
/// reward term and every coverage metric. (`energy_j` and `collisions` are both a term and a
/// metric, with the same value; they appear once.)
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Values {
    /// Weighted reward of the scenario's mode.
    pub reward: f64,
    /// I.
    pub interest: f64,
    /// S (m).
    pub spread: f64,
    /// C.
    pub connected: f64,
    /// E (J).
    pub energy_j: f64,
    /// K.
    pub collisions: f64,
    /// Q_c: interest share covered by connected UAVs.
    pub coverage_connected: f64,
    /// Share of interest mass sensed.
    pub coverage_interest: f64,
    /// Share of cells sensed.
    pub coverage_area: f64,
    /// C / N.
    pub connected_fraction: f64,
    /// H(P).
    pub lloyd_cost: f64,
}

/// Column names of [`Values::as_array`], in order.
pub const VALUE_NAMES: [&str; 11] = [
    "reward",
    "interest",
    "spread",
    "connected",
    "energy_j",
    "collisions",
    "coverage_connected",
    "coverage_interest",
    "coverage_area",
    "connected_fraction",
    "lloyd_cost",
];

impl Values {
    /// From one period's assessment.
    pub fn new(reward: f64, t: &RewardTerms, m: &CoverageMetrics) -> Values {
        Values {
            reward,
            interest: t.interest,
            spread: t.spread,
            connected: t.connected,
            energy_j: t.energy_j,
            collisions: t.collisions,
            coverage_connected: t.coverage_connected,
            coverage_interest: m.coverage_interest,
            coverage_area: m.coverage_area,
            connected_fraction: m.connected_fraction,
            lloyd_cost: m.lloyd_cost,
        }
    }

    /// The values in [`VALUE_NAMES`] order.
    pub fn as_array(&self) -> [f64; 11] {
        [
            self.reward,
            self.interest,
            self.spread,
            self.connected,
            self.energy_j,
            self.collisions,
            self.coverage_connected,
            self.coverage_interest,
            self.coverage_area,
            self.connected_fraction,
            self.lloyd_cost,
        ]
    }

    fn from_array(a: [f64; 11]) -> Values {
        Values {
            reward: a[0],
            interest: a[1],
            spread: a[2],
            connected: a[3],
            energy_j: a[4],
            collisions: a[5],
            coverage_connected: a[6],
            coverage_interest: a[7],
            coverage_area: a[8],
            connected_fraction: a[9],
            lloyd_cost: a[10],
        }
    }

    /// One value by its [`VALUE_NAMES`] name.
    pub fn get(&self, name: &str) -> Option<f64> {
        VALUE_NAMES
            .iter()
            .position(|n| *n == name)
            .map(|i| self.as_array()[i])
    }
}

/// How well a blind run's belief knew the field after a period ([`crate::model::belief`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepBelief {
    /// RMS error of the belief's mean against the true field on the metrics grid, over the
    /// true field's largest value.
    pub nrmse: f64,
    /// Share of the area not yet explored (standard deviation above half the prior's).
    pub unexplored_share: f64,
}

impl StepBelief {
    /// How well `belief` knows `world`'s true field (`prior_density`: the prior field on the
    /// metrics grid, in `prior` mode).
    pub fn of(belief: &FieldBelief, world: &World, prior_density: Option<&[f64]>) -> StepBelief {
        let maps = belief.maps(&world.scenario.area, world.scenario.cell);
        StepBelief {
            nrmse: maps.nrmse(world, prior_density),
            unexplored_share: maps.unexplored_share(),
        }
    }
}

/// One control period of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// Period, 1-based (the values are those after its move).
    pub period: u32,
    /// Reward, terms and metrics after the move.
    pub values: Values,
    /// Whether the planner fell back to a safe command this period.
    pub fallback: bool,
    /// Wall time of the planner's `plan` call (ms). Timing: never in the reports.
    pub plan_ms: f64,
    /// In a noise-robustness batch: cut-off UAVs, lost streaks, missing reports.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robustness: Option<StepRobustness>,
    /// In a run whose scenario does not know its field: how well the belief knew it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub belief: Option<StepBelief>,
}

/// One (scenario, planner, episode) run: what `results.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    /// Index j of the run in batch order.
    pub run: usize,
    /// Scenario name.
    pub scenario: String,
    /// Planner name, followed in a noise-robustness batch by its noise level
    /// ([`run_label`]).
    pub planner: String,
    /// Episode k.
    pub episode: u32,
    /// Seed S + k.
    pub seed: u64,
    /// The noise level of a noise-robustness run.
    #[serde(default, skip_serializing_if = "NoiseLevel::is_none")]
    pub noise: NoiseLevel,
    /// Every period.
    pub steps: Vec<StepRecord>,
    /// Positions `[x, y]` of every UAV at the start and after each period (episode 0 only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trajectory: Option<Trajectory>,
}

/// A run's per-episode figures: `episodes.csv` and `episodes.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeStats {
    /// Scenario name.
    pub scenario: String,
    /// Planner name.
    pub planner: String,
    /// Episode k.
    pub episode: u32,
    /// Seed S + k.
    pub seed: u64,
    /// Periods run.
    pub periods: u32,
    /// Sum of the rewards of all periods.
    pub episode_reward: f64,
    /// Periods in which the planner fell back to a safe command.
    pub fallbacks: u32,
    /// Mean over the periods.
    pub mean: Values,
    /// After the last period.
    #[serde(rename = "final")]
    pub final_: Values,
    /// The noise level of a noise-robustness run.
    #[serde(default, skip_serializing_if = "NoiseLevel::is_none")]
    pub noise: NoiseLevel,
    /// The robustness figures of a noise-robustness run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robustness: Option<RunRobustness>,
}

/// The name a run is reported under: the planner's, and in a noise-robustness batch its noise
/// level too (`convex [pos 5 m; sensed 10%; loss 0%]`).
pub fn run_label(planner: &str, noise: &NoiseLevel, noisy_batch: bool) -> String {
    if noisy_batch {
        format!("{planner} [{}]", noise.label())
    } else {
        planner.to_string()
    }
}

/// The start positions of episode seed `seed` (see the module docs): the scenario's start, every
/// UAV but the sink moved by up to [`JITTER_M`], inside the area and outside every no-fly zone.
pub fn jittered_start(s: &Scenario, seed: u64) -> Vec<Vec2> {
    jittered_start_within(s, seed, JITTER_M)
}

/// [`jittered_start`] with offsets of up to `radius` m (0: the scenario's start, the sink at the
/// hub).
pub fn jittered_start_within(s: &Scenario, seed: u64, radius: f64) -> Vec<Vec2> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = s.start.clone();
    for (i, p) in out.iter_mut().enumerate() {
        if i == s.sink {
            *p = s.hub;
            continue;
        }
        for _ in 0..64 {
            let r = radius * rng.random::<f64>().sqrt();
            let a = std::f64::consts::TAU * rng.random::<f64>();
            let q = *p + Vec2::new(r * a.cos(), r * a.sin());
            if s.area.contains(q) && !s.no_fly_zones.iter().any(|z| z.contains(q)) {
                *p = q;
                break;
            }
        }
    }
    out
}

/// Positions `[x, y]` of every UAV, at the start and after each period.
pub type Trajectory = Vec<Vec<[f64; 2]>>;

/// Run one closed-loop episode of `world` with `planner` from [`jittered_start`]`(seed)`.
/// `keep_trajectory` records every position (for the maps).
pub fn run_episode(
    world: &World,
    planner: &dyn Planner,
    seed: u64,
    keep_trajectory: bool,
) -> Result<(Vec<StepRecord>, Option<Trajectory>), PlanError> {
    let start = jittered_start(&world.scenario, seed);
    run_episode_from(world, planner, start, keep_trajectory)
}

/// [`run_episode`] from the positions `start`.
pub fn run_episode_from(
    world: &World,
    planner: &dyn Planner,
    start: Vec<Vec2>,
    keep_trajectory: bool,
) -> Result<(Vec<StepRecord>, Option<Trajectory>), PlanError> {
    let s = &world.scenario;
    let mut state = SwarmState::at_start(world, start);
    let snap = |ps: &[Vec2]| ps.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>();
    let mut trajectory = keep_trajectory.then(|| vec![snap(&state.positions)]);
    let mut steps = Vec::with_capacity(s.episode_length as usize);
    // A field the planners are not told: they fly on the swarm's belief (`model::belief`),
    // which starts with what the swarm senses hovering at its start; scoring stays on the truth.
    let mut field = BlindField::new(world, &state);
    let start_world = world;
    for period in 1..=s.episode_length {
        // A drifting field: the truth of this period (what clairvoyant planners read).
        let drifted = start_world.drifted(f64::from(period - 1) * s.tau);
        let world = drifted.as_ref().unwrap_or(start_world);
        // A blind planner's world is the scenario as given (in `prior` mode its field is the
        // prior); only the scoring and a clairvoyant planner see the field as it has drifted.
        let believed = field.as_ref().map(|f| f.planning_world(start_world));
        let t = Instant::now();
        let plan = planner.plan(believed.as_ref().unwrap_or(world), &state)?;
        let plan_ms = t.elapsed().as_secs_f64() * 1e3;
        if plan.commands.len() != state.ids.len() {
            return Err(PlanError {
                code: "planner_output",
                message: format!(
                    "planner {:?} returned {} commands for {} UAVs",
                    planner.name(),
                    plan.commands.len(),
                    state.ids.len()
                ),
            });
        }
        let commands: Vec<_> = plan
            .commands
            .iter()
            .map(|c| sanitize(*c, s.v_max))
            .collect();
        // Flown as the service would answer them: out of the no-fly zones.
        let (commands, _) = crate::api::safe_to_fly(world, planner, &state, commands, &[]);
        let moved = world.step(&state.positions, &commands, state.sink);
        let a = world.assess(&moved, state.sink, true);
        let m = a.metrics.expect("assess was asked for metrics");
        let belief = field.as_mut().map(|f| {
            f.observe(
                start_world,
                world,
                &state.positions,
                &moved.positions,
                &moved.sensed,
            )
        });
        steps.push(StepRecord {
            period,
            values: Values::new(a.reward, &a.terms, &m),
            fallback: plan.fallback.is_some(),
            plan_ms,
            robustness: None,
            belief,
        });
        state.positions = moved.positions;
        state.sensed = moved.sensed;
        if let Some(tr) = trajectory.as_mut() {
            tr.push(snap(&state.positions));
        }
    }
    Ok((steps, trajectory))
}

/// The belief of a closed-loop episode whose scenario does not know its field, and how good
/// it is of the truth.
struct BlindField {
    episode: EpisodeBelief,
    /// The prior field on the metrics grid (`prior` mode), for the belief's error.
    prior_density: Option<Vec<f64>>,
}

impl BlindField {
    /// `None` when the scenario knows its field ([`EpisodeBelief::new`]).
    fn new(world: &World, start: &SwarmState) -> Option<BlindField> {
        let episode = EpisodeBelief::new(world, start)?;
        Some(BlindField {
            prior_density: (episode.knowledge == FieldKnowledge::Prior)
                .then(|| world.grid.density().to_vec()),
            episode,
        })
    }

    fn planning_world(&self, world: &World) -> World {
        self.episode.planning_world(world)
    }

    /// Takes in one period's sensed values (with `given`'s field as the prior in `prior` mode)
    /// and says how good the belief now is of `truth` (the field as it has drifted).
    fn observe(
        &mut self,
        given: &World,
        truth: &World,
        from: &[Vec2],
        to: &[Vec2],
        sensed: &[f64],
    ) -> StepBelief {
        self.episode.observe(given, from, to, sensed);
        StepBelief::of(&self.episode.belief, truth, self.prior_density.as_deref())
    }
}

/// Run one noise-robustness episode ([`noise::run_noisy_episode`]) from
/// [`jittered_start`]`(seed)`.
pub fn run_noisy(
    world: &World,
    planner: &dyn Planner,
    seed: u64,
    level: NoiseLevel,
    keep_trajectory: bool,
) -> Result<(Vec<StepRecord>, Option<Trajectory>), PlanError> {
    let start = jittered_start(&world.scenario, seed);
    run_noisy_from(world, planner, start, seed, level, keep_trajectory)
}

/// [`run_noisy`] from the positions `start` (`seed` draws the noise).
pub fn run_noisy_from(
    world: &World,
    planner: &dyn Planner,
    start: Vec<Vec2>,
    seed: u64,
    level: NoiseLevel,
    keep_trajectory: bool,
) -> Result<(Vec<StepRecord>, Option<Trajectory>), PlanError> {
    let snap = |ps: &[Vec2]| ps.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>();
    let mut trajectory = keep_trajectory.then(|| vec![snap(&start)]);
    let steps = noise::run_noisy_episode(world, planner, start, seed, level, |ps| {
        if let Some(tr) = trajectory.as_mut() {
            tr.push(snap(ps));
        }
    })?;
    Ok((steps, trajectory))
}

/// Mean of the values of a run's periods, in period order.
pub fn mean_values<'a>(values: impl IntoIterator<Item = &'a Values>) -> Values {
    let mut sum = [0.0; VALUE_NAMES.len()];
    let mut n = 0usize;
    for v in values {
        for (s, x) in sum.iter_mut().zip(v.as_array()) {
            *s += x;
        }
        n += 1;
    }
    if n > 0 {
        for s in &mut sum {
            *s /= n as f64;
        }
    }
    Values::from_array(sum)
}

/// The per-episode figures of a run.
pub fn episode_stats(r: &RunResult) -> EpisodeStats {
    EpisodeStats {
        scenario: r.scenario.clone(),
        planner: r.planner.clone(),
        episode: r.episode,
        seed: r.seed,
        periods: r.steps.len() as u32,
        episode_reward: r.steps.iter().map(|s| s.values.reward).sum(),
        fallbacks: r.steps.iter().filter(|s| s.fallback).count() as u32,
        mean: mean_values(r.steps.iter().map(|s| &s.values)),
        final_: r.steps.last().map(|s| s.values).unwrap_or_default(),
        noise: r.noise,
        robustness: noise::run_robustness(&r.steps),
    }
}

/// Mean and sample standard deviation (n - 1; 0 for fewer than two values).
pub fn mean_std(xs: &[f64]) -> (f64, f64) {
    if xs.is_empty() {
        return (0.0, 0.0);
    }
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    if xs.len() < 2 {
        return (mean, 0.0);
    }
    let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

/// Header of `episodes.csv`.
pub fn episodes_csv_header() -> String {
    let mut h = String::from("scenario,planner,episode,seed,periods,episode_reward,fallbacks");
    for p in ["mean", "final"] {
        for n in VALUE_NAMES {
            let _ = write!(h, ",{p}_{n}");
        }
    }
    h
}

/// `episodes.csv`: one row per run, in batch order. Numbers are written with Rust's shortest
/// round-trip formatting, so the file holds the exact values.
pub fn episodes_csv(stats: &[EpisodeStats]) -> String {
    let noisy = stats.iter().any(|e| e.robustness.is_some());
    let mut out = episodes_csv_header();
    if noisy {
        out.push_str(ROBUSTNESS_COLUMNS);
    }
    out.push('\n');
    for e in stats {
        let _ = write!(
            out,
            "{},{},{},{},{},{},{}",
            csv_field(&e.scenario),
            csv_field(&e.planner),
            e.episode,
            e.seed,
            e.periods,
            e.episode_reward,
            e.fallbacks
        );
        for v in e.mean.as_array().iter().chain(e.final_.as_array().iter()) {
            let _ = write!(out, ",{v}");
        }
        if noisy {
            let r = e.robustness.unwrap_or_default();
            let _ = write!(
                out,
                ",{},{},{},{},{},{},{},{}",
                e.noise.position_m,
                e.noise.sensed_rel,
                e.noise.telemetry_loss,
                r.periods_cut_off,
                r.longest_lost,
                r.min_connected_fraction,
                r.present_connected_fraction,
                r.refused
            );
        }
        out.push('\n');
    }
    out
}

/// The columns `episodes.csv` gains in a noise-robustness batch.
pub const ROBUSTNESS_COLUMNS: &str = ",position_noise_m,sensed_noise,telemetry_loss,periods_cut_off,longest_lost,min_connected_fraction,present_connected_fraction,refused";

/// Header of `steps.csv`.
pub fn steps_csv_header() -> String {
    let mut h = String::from("scenario,planner,episode,seed,period");
    for n in VALUE_NAMES {
        let _ = write!(h, ",{n}");
    }
    h.push_str(",fallback,plan_ms");
    h
}

/// `steps.csv`: one row per period of every run, in batch order.
pub fn steps_csv(runs: &[RunResult]) -> String {
    let mut out = steps_csv_header();
    out.push('\n');
    for r in runs {
        let (sc, pl) = (csv_field(&r.scenario), csv_field(&r.planner));
        for s in &r.steps {
            let _ = write!(out, "{sc},{pl},{},{},{}", r.episode, r.seed, s.period);
            for v in s.values.as_array() {
                let _ = write!(out, ",{v}");
            }
            let _ = writeln!(out, ",{},{:.4}", s.fallback as u8, s.plan_ms);
        }
    }
    out
}

/// `timing.csv`: planning time per run (mean and max over its periods, ms).
pub fn timing_csv(runs: &[RunResult]) -> String {
    let mut out = String::from("scenario,planner,episode,mean_plan_ms,max_plan_ms\n");
    for r in runs {
        let ms: Vec<f64> = r.steps.iter().map(|s| s.plan_ms).collect();
        let (mean, _) = mean_std(&ms);
        let max = ms.iter().cloned().fold(0.0, f64::max);
        let _ = writeln!(
            out,
            "{},{},{},{mean:.4},{max:.4}",
            csv_field(&r.scenario),
            csv_field(&r.planner),
            r.episode
        );
    }
    out
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The columns of `summary.md`, with how each is printed.
const SUMMARY_COLUMNS: [(&str, &str); 7] = [
    ("coverage_interest", "f4"),
    ("coverage_area", "f4"),
    ("connected_fraction", "f4"),
    ("lloyd_cost", "e4"),
    ("energy_j", "f2"),
    ("reward", "f3"),
    ("collisions", "f3"),
];

fn fmt_num(x: f64, how: &str) -> String {
    match how {
        "e4" => format!("{x:.4e}"),
        "f2" => format!("{x:.2}"),
        "f3" => format!("{x:.3}"),
        _ => format!("{x:.4}"),
    }
}

/// `summary.md`: per scenario, a table of planner x metric, the mean over episodes of each
/// episode's mean over its periods, ± the sample standard deviation over episodes. No timing.
pub fn summary_markdown(manifest: &Manifest, stats: &[EpisodeStats]) -> String {
    let o = &manifest.options;
    let mut md = String::from("# Batch summary\n\n");
    let _ = writeln!(
        md,
        "Seed {} ({} per scenario and planner; episode k uses seed {} + k: every UAV but the \
         sink starts up to {} m from the scenario's start, the sink at the hub).",
        o.seed,
        plural(o.episodes as usize, "episode"),
        o.seed,
        o.jitter_m
    );
    md.push_str(if o.episodes > 1 {
        "Each cell: the mean over episodes of the episode's mean over its periods, \
         ± the sample standard deviation over episodes. Per-period values: `steps.csv`; \
         per-episode means and final values: `episodes.csv`.\n"
    } else {
        "Each cell: the episode's mean over its periods (one episode: no standard deviation). \
         Per-period values: `steps.csv`; per-episode means and final values: `episodes.csv`.\n"
    });
    for sc in &manifest.scenarios {
        let n = sc.file.uav_count.unwrap_or(0);
        let len = sc.file.episode_length.unwrap_or(0);
        let _ = writeln!(md, "\n## {} (N = {n}, {len} periods)\n", sc.name);
        for note in &sc.notes {
            let _ = writeln!(md, "- {note}");
        }
        if !sc.notes.is_empty() {
            md.push('\n');
        }
        if sc.planners.is_empty() {
            md.push_str("No planner ran on this scenario.\n");
            continue;
        }
        md.push_str("| planner |");
        for (c, _) in SUMMARY_COLUMNS {
            let _ = write!(md, " {c} |");
        }
        md.push_str("\n|---|");
        for _ in SUMMARY_COLUMNS {
            md.push_str("---:|");
        }
        md.push('\n');
        for label in manifest.run_labels(sc) {
            let eps: Vec<&EpisodeStats> = stats
                .iter()
                .filter(|e| e.scenario == sc.name && e.planner == label)
                .collect();
            let _ = write!(md, "| {label} |");
            for (c, how) in SUMMARY_COLUMNS {
                let xs: Vec<f64> = eps.iter().filter_map(|e| e.mean.get(c)).collect();
                let (m, s) = mean_std(&xs);
                // One episode has no spread to report; "± 0" would claim one.
                if xs.len() > 1 {
                    let _ = write!(md, " {} ± {} |", fmt_num(m, how), fmt_num(s, how));
                } else {
                    let _ = write!(md, " {} |", fmt_num(m, how));
                }
            }
            md.push('\n');
        }
        if manifest.noisy() {
            md.push('\n');
            md.push_str(&noise_table(manifest, sc, stats));
        }
    }
    md
}

/// The noise-robustness table of one scenario: per planner and noise level, the true coverage,
/// connectivity, cut-off periods, longest loss and energy, each against the planner's
/// noise-free run when the batch has one.
pub fn noise_table(manifest: &Manifest, sc: &ScenarioEntry, stats: &[EpisodeStats]) -> String {
    let mut md = String::from(
        "| planner | position noise (m) | sensed noise | telemetry loss | coverage_interest | vs noise-free | connected_fraction | min | of reporting UAVs | periods with a UAV cut off | longest loss (periods) | energy_j | vs noise-free | refused calls |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    let mean_of = |eps: &[&EpisodeStats], f: &dyn Fn(&EpisodeStats) -> f64| -> f64 {
        mean_std(&eps.iter().map(|e| f(e)).collect::<Vec<_>>()).0
    };
    for p in &sc.planners {
        let runs_at = |level: &NoiseLevel| -> Vec<&EpisodeStats> {
            stats
                .iter()
                .filter(|e| e.scenario == sc.name && e.planner == run_label(&p.name, level, true))
                .collect()
        };
        let clean = runs_at(&NoiseLevel::NONE);
        let clean_cov = mean_of(&clean, &|e| e.mean.coverage_interest);
        let clean_energy = mean_of(&clean, &|e| e.mean.energy_j);
        for level in &manifest.options.noise {
            let eps = runs_at(level);
            if eps.is_empty() {
                continue;
            }
            let rob = |f: &dyn Fn(&RunRobustness) -> f64| {
                mean_of(&eps, &|e| f(&e.robustness.unwrap_or_default()))
            };
            let cov = mean_of(&eps, &|e| e.mean.coverage_interest);
            let energy = mean_of(&eps, &|e| e.mean.energy_j);
            let ratio = |x: f64, base: f64| {
                if clean.is_empty() || base == 0.0 {
                    "-".to_string()
                } else {
                    format!("{:.3}", x / base)
                }
            };
            let worst = |f: &dyn Fn(&RunRobustness) -> f64| {
                eps.iter()
                    .map(|e| f(&e.robustness.unwrap_or_default()))
                    .fold(f64::NEG_INFINITY, f64::max)
            };
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {:.4} | {} | {:.4} | {:.4} | {:.4} | {:.1} | {:.0} | {:.2} | {} | {:.1} |",
                p.name,
                level.position_m,
                level.sensed_rel,
                level.telemetry_loss,
                cov,
                ratio(cov, clean_cov),
                mean_of(&eps, &|e| e.mean.connected_fraction),
                -worst(&|r| -r.min_connected_fraction),
                rob(&|r| r.present_connected_fraction),
                rob(&|r| r.periods_cut_off as f64),
                worst(&|r| r.longest_lost as f64),
                energy,
                ratio(energy, clean_energy),
                rob(&|r| r.refused as f64),
            );
        }
    }
    md.push_str(
        "\nMeans over episodes; `min` is the lowest connected_fraction of any period, `longest loss` the \
         longest run of periods any UAV stayed cut off in any episode; `of reporting UAVs` is the \
         share of the UAVs whose report arrived that are connected. Scored on the true positions.\n",
    );
    md
}

// ------------------------------------------------------------------------------------------
// Manifest: what a batch (or one shard of it) was run with.
// ------------------------------------------------------------------------------------------

/// The options that decide a batch's results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifestOptions {
    /// Scenarios as given on the command line (informational; the resolved scenarios are
    /// compared).
    pub scenario_args: Vec<String>,
    /// Planner names as requested.
    pub planners: Vec<String>,
    /// Episodes per scenario and planner.
    pub episodes: u32,
    /// Batch seed.
    pub seed: u64,
    /// Start jitter radius (m).
    pub jitter_m: f64,
    /// Noise levels of a noise-robustness batch (absent for a plain batch).
    #[serde(default = "plain_levels", skip_serializing_if = "is_plain")]
    pub noise: Vec<NoiseLevel>,
}

fn plain_levels() -> Vec<NoiseLevel> {
    vec![NoiseLevel::NONE]
}

fn is_plain(levels: &[NoiseLevel]) -> bool {
    levels.iter().all(NoiseLevel::is_none)
}

/// A planner as resolved for one scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannerEntry {
    /// Name (`hover`, `ddpg:paper-n20`, ...).
    pub name: String,
    /// For a policy: FNV-1a 64 of the policy file, so shards made from different files differ.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fingerprint: Option<String>,
}

/// A scenario of the batch, resolved, with its planners.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioEntry {
    /// Name.
    pub name: String,
    /// Every parameter (the resolved form, [`Scenario::to_file`]).
    pub file: ScenarioFile,
    /// The planners that ran on it, in batch order.
    pub planners: Vec<PlannerEntry>,
    /// Why requested planners did not run on it.
    pub notes: Vec<String>,
}

/// `manifest.json` of an output directory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`FORMAT_VERSION`].
    pub format: u32,
    /// skycover's version.
    pub skycover_version: String,
    /// Options.
    pub options: ManifestOptions,
    /// Scenarios and planners.
    pub scenarios: Vec<ScenarioEntry>,
    /// Runs in the whole batch (all shards).
    pub total_runs: usize,
    /// The shard this directory holds (`0/1` for an unsharded run or a merge).
    pub shard: Shard,
}

impl Manifest {
    /// The batch's runs in order: (scenario index, planner index, noise level index, episode).
    pub fn run_list(&self) -> Vec<(usize, usize, usize, u32)> {
        let mut v = Vec::new();
        for (si, s) in self.scenarios.iter().enumerate() {
            for pi in 0..s.planners.len() {
                for li in 0..self.options.noise.len() {
                    for k in 0..self.options.episodes {
                        v.push((si, pi, li, k));
                    }
                }
            }
        }
        v
    }

    /// Whether this is a noise-robustness batch (some level has noise).
    pub fn noisy(&self) -> bool {
        !is_plain(&self.options.noise)
    }

    /// The names the runs of a scenario are reported under, in batch order ([`run_label`]).
    pub fn run_labels(&self, sc: &ScenarioEntry) -> Vec<String> {
        let noisy = self.noisy();
        sc.planners
            .iter()
            .flat_map(|p| {
                self.options
                    .noise
                    .iter()
                    .map(move |l| run_label(&p.name, l, noisy))
            })
            .collect()
    }
}

fn fnv1a(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf29ce484222325;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    format!("{h:016x}")
}

/// Split a `--planners` list and check every name: duplicates dropped, unknown names an error
/// that lists the known ones.
pub fn parse_planner_list(list: &[String]) -> Result<Vec<String>> {
    let mut out: Vec<String> = Vec::new();
    for item in list.iter().flat_map(|s| s.split(',')) {
        let name = item.trim();
        if name.is_empty() {
            continue;
        }
        let known = PLANNER_NAMES.contains(&name)
            || builtin_planner(name).is_some()
            || name.strip_prefix("ddpg:").is_some_and(|s| !s.is_empty());
        if !known {
            bail!(
                "unknown planner {name:?}: known planners are {} (and ddpg:<policy file stem>)",
                PLANNER_NAMES.join(", ")
            );
        }
        if !out.iter().any(|o| o == name) {
            out.push(name.to_string());
        }
    }
    if out.is_empty() {
        bail!("no planner given: choose from {}", PLANNER_NAMES.join(", "));
    }
    Ok(out)
}

/// The policy files of `dir`; an unreadable directory has none (the batch notes the skip).
fn policy_files(dir: &Path) -> Vec<PathBuf> {
    crate::io::files::policy_paths(dir).unwrap_or_default()
}

type Resolved = (Vec<(PlannerEntry, Arc<dyn Planner>)>, Vec<String>);

/// The planners of one scenario, in request order, and notes on those that cannot run on it.
fn resolve_planners(
    requested: &[String],
    scenario: &Scenario,
    policies: &Path,
) -> Result<Resolved> {
    let mut planners: Vec<(PlannerEntry, Arc<dyn Planner>)> = Vec::new();
    let mut notes = Vec::new();
    let n = scenario.n();
    for name in requested {
        if name == "ddpg" || name.starts_with("ddpg:") {
            let wanted = name.strip_prefix("ddpg:");
            let blind_suffix = crate::planner::ddpg::BLIND_SUFFIX;
            // `ddpg:X` also takes X's network for beliefs, the file `X-blind`.
            let keep = |stem: &str| {
                wanted.is_none_or(|w| w == stem || stem.strip_suffix(blind_suffix) == Some(w))
            };
            let mut found = 0;
            // As `serve` loads them: the policies compiled into the binary, each replaced by a
            // file of the same stem in `policies`, then that folder's other files.
            let mut sources: Vec<(String, String, std::borrow::Cow<'static, [u8]>)> =
                crate::planner::ddpg::bundled_files()
                    .map(|(stem, bytes)| {
                        (
                            stem.to_string(),
                            "the bundled policy".to_string(),
                            std::borrow::Cow::Borrowed(bytes),
                        )
                    })
                    .collect();
            for path in policy_files(policies) {
                let stem = path
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default();
                if !keep(&stem) {
                    continue;
                }
                let bytes = crate::io::files::read_regular(
                    &path,
                    crate::io::files::MAX_POLICY_BYTES,
                    "policy",
                )?;
                sources.retain(|(s, _, _)| *s != stem);
                sources.push((stem, path.display().to_string(), bytes.into()));
            }
            let mut loaded = Vec::new();
            let mut fingerprints = std::collections::HashMap::new();
            for (stem, origin, bytes) in &sources {
                if !keep(stem) {
                    continue;
                }
                let pname = format!("ddpg:{stem}");
                match LoadedPolicy::from_bytes(&pname, bytes) {
                    Ok(p) => {
                        fingerprints.insert(pname, fnv1a(bytes));
                        loaded.push(p);
                    }
                    Err(e) => notes.push(format!("{pname}: skipped: {origin}: {e}")),
                }
            }
            // As `serve` pairs them: `X-blind` plans on beliefs as part of `X`.
            for policy in crate::planner::ddpg::attach_blind(loaded) {
                let pname = policy.name().to_string();
                let mut fingerprint = fingerprints[&pname].clone();
                if let LoadedPolicy::General(g) = &policy {
                    if g.blind_metadata().is_some() {
                        let blind = &fingerprints[&format!("{pname}{blind_suffix}")];
                        fingerprint = format!("{fingerprint}+{blind}");
                    }
                }
                if let LoadedPolicy::Fixed(fixed) = &policy {
                    if fixed.n() != n {
                        if wanted.is_some() {
                            notes.push(format!(
                                "{pname}: skipped: trained for N = {}, the scenario has N = {n}",
                                fixed.n()
                            ));
                        }
                        continue;
                    }
                }
                found += 1;
                planners.push((
                    PlannerEntry {
                        name: pname,
                        fingerprint: Some(fingerprint),
                    },
                    policy.planner(),
                ));
            }
            if found == 0 {
                notes.push(format!(
                    "{name}: skipped: neither the bundled policies nor a policy file in {} fit N = {n}",
                    policies.display()
                ));
            }
        } else if let Some(p) = builtin_planner(name) {
            planners.push((
                PlannerEntry {
                    name: name.clone(),
                    fingerprint: None,
                },
                p,
            ));
        } else {
            notes.push(format!("{name}: skipped: not built into this binary"));
        }
    }
    Ok((planners, notes))
}

// ------------------------------------------------------------------------------------------
// Shell part: run, merge, write the reports.
// ------------------------------------------------------------------------------------------

/// What a run or merge wrote.
#[derive(Debug, Clone)]
pub struct BatchOutcome {
    /// The output directory.
    pub out: PathBuf,
    /// Runs done (this shard) or merged.
    pub runs: usize,
    /// Whether the reports (summary, CSVs, plots) were written (unsharded run or merge).
    pub reports: bool,
    /// Warnings printed on stderr (planners skipped, ...).
    pub warnings: Vec<String>,
}

/// `skycover run`: the runs of `opts.shard`, `manifest.json` and `results.json` in `opts.out`,
/// and, for an unsharded batch, the reports.
pub fn run(opts: &BatchOptions) -> Result<BatchOutcome> {
    if opts.scenarios.is_empty() {
        bail!("no scenario given");
    }
    if opts.episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let requested = parse_planner_list(&opts.planners)?;
    if let Some(g) = &opts.export_geo {
        if !(g.waypoint_period_s.is_finite() && g.waypoint_period_s > 0.0) {
            bail!(
                "--waypoint-period must be a finite number of seconds > 0, got {}",
                g.waypoint_period_s
            );
        }
    }
    let mut worlds = Vec::new();
    let mut entries = Vec::new();
    let mut planner_objs = Vec::new();
    let mut warnings = Vec::new();
    let mut loaded = Vec::new();
    for spec in &opts.scenarios {
        let s = load_scenario(Some(spec))?;
        match opts.field_knowledge.as_slice() {
            [] => loaded.push((spec, s)),
            [mode] => loaded.push((
                spec,
                Scenario {
                    field_knowledge: *mode,
                    ..s
                },
            )),
            modes => {
                for mode in modes {
                    let name = format!("{}-{}", s.name, mode.name());
                    loaded.push((
                        spec,
                        Scenario {
                            field_knowledge: *mode,
                            name,
                            ..s.clone()
                        },
                    ));
                }
            }
        }
    }
    for (spec, s) in loaded {
        if opts.export_geo.is_some() && s.geodetic.is_none() {
            bail!(
                "--export-geo: scenario {:?} ({spec}) has no geodetic origin; add \"geodetic\": {{\"lat\": ..., \"lon\": ...}} to it (degrees, WGS84; optional \"alt\" and \"flight_altitude\" in m)",
                s.name
            );
        }
        if entries.iter().any(|e: &ScenarioEntry| e.name == s.name) {
            bail!("scenario {:?} is listed twice", s.name);
        }
        let (planners, notes) = resolve_planners(&requested, &s, &opts.policies)?;
        for note in &notes {
            warnings.push(format!("{}: {note}", s.name));
        }
        entries.push(ScenarioEntry {
            name: s.name.clone(),
            file: s.to_file(),
            planners: planners.iter().map(|(e, _)| e.clone()).collect(),
            notes,
        });
        planner_objs.push(planners.into_iter().map(|(_, p)| p).collect::<Vec<_>>());
        worlds.push(World::new(s));
    }
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    let mut manifest = Manifest {
        format: FORMAT_VERSION,
        skycover_version: env!("CARGO_PKG_VERSION").to_string(),
        options: ManifestOptions {
            scenario_args: opts.scenarios.clone(),
            planners: requested,
            episodes: opts.episodes,
            seed: opts.seed,
            jitter_m: opts.jitter_m,
            noise: if opts.noise.is_empty() {
                plain_levels()
            } else {
                opts.noise.clone()
            },
        },
        scenarios: entries,
        total_runs: 0,
        shard: opts.shard,
    };
    let list = manifest.run_list();
    manifest.total_runs = list.len();
    if list.is_empty() {
        bail!("nothing to run: no requested planner can run on any of the scenarios");
    }
    let mine: Vec<usize> = (0..list.len()).filter(|j| opts.shard.owns(*j)).collect();

    let bar = if opts.progress {
        let b = indicatif::ProgressBar::new(mine.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{prefix} [{bar:30}] run {pos}/{len} | {msg} | {elapsed_precise} elapsed, {eta_precise} left",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        // The shard only when there are several ("batch 0/1" read as a count of runs).
        b.set_prefix(if opts.shard.count > 1 {
            format!("batch, shard {}", opts.shard)
        } else {
            "batch".to_string()
        });
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let mut results = Vec::with_capacity(mine.len());
    for (done, &j) in mine.iter().enumerate() {
        let (si, pi, li, k) = list[j];
        let world = &worlds[si];
        let planner = &planner_objs[si][pi];
        let level = manifest.options.noise[li];
        let name = run_label(
            &manifest.scenarios[si].planners[pi].name,
            &level,
            manifest.noisy(),
        );
        let seed = opts.seed.wrapping_add(k as u64);
        bar.set_message(format!("{} / {name} / episode {k}", world.scenario.name));
        let keep = k == 0 || opts.export_geo.is_some();
        let start = jittered_start_within(&world.scenario, seed, opts.jitter_m);
        let ran = if manifest.noisy() {
            run_noisy_from(world, planner.as_ref(), start, seed, level, keep)
        } else {
            run_episode_from(world, planner.as_ref(), start, keep)
        };
        let (steps, mut trajectory) = ran
            .map_err(|e| anyhow::anyhow!("{} / {name} / episode {k}: {e}", world.scenario.name))?;
        if let (Some(g), Some(tr)) = (&opts.export_geo, &trajectory) {
            let s = &world.scenario;
            let every = ((g.waypoint_period_s / s.tau).round() as usize).max(1);
            let dir = opts
                .out
                .join("geo")
                .join(file_safe(&s.name))
                .join(file_safe(&name));
            let label = geo::EpisodeLabel {
                planner: name.clone(),
                episode: k,
                seed,
            };
            let origin = s.geodetic.expect("checked before the runs");
            geo::write_episode(&dir, s, &origin, &s.default_ids(), tr, &label, every)?;
            if k != 0 {
                trajectory = None;
            }
        }
        let r = RunResult {
            run: j,
            scenario: world.scenario.name.clone(),
            planner: name,
            episode: k,
            seed,
            noise: level,
            steps,
            trajectory,
        };
        let st = episode_stats(&r);
        if opts.progress {
            bar.inc(1);
        } else {
            eprintln!(
                "run {}/{} (batch run {j}): {} / {} / episode {k}: reward {:.2}, coverage {:.4}, connected {:.3}",
                done + 1,
                mine.len(),
                r.scenario,
                r.planner,
                st.episode_reward,
                st.mean.coverage_interest,
                st.mean.connected_fraction
            );
        }
        results.push(r);
    }
    bar.finish_and_clear();

    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("cannot create {}", opts.out.display()))?;
    write_raw(&opts.out, &manifest, &results)?;
    let reports = opts.shard.count == 1;
    if reports {
        write_reports(&opts.out, &manifest, &results)?;
    }
    Ok(BatchOutcome {
        out: opts.out.clone(),
        runs: results.len(),
        reports,
        warnings,
    })
}

fn write_raw(dir: &Path, manifest: &Manifest, results: &[RunResult]) -> Result<()> {
    write_atomic(
        &dir.join("manifest.json"),
        serde_json::to_string_pretty(manifest)?.as_bytes(),
    )?;
    write_atomic(
        &dir.join("results.json"),
        serde_json::to_string(results)?.as_bytes(),
    )?;
    Ok(())
}

/// A name usable in a file name (`ddpg:paper-n20` -> `ddpg-paper-n20`).
pub fn file_safe(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._-".contains(c) {
                c
            } else {
                '-'
            }
        })
        .collect()
}

/// Write every report of a complete batch: `summary.md`, `episodes.csv`, `episodes.json`,
/// `steps.csv`, `timing.csv` and `plots/`.
pub fn write_reports(dir: &Path, manifest: &Manifest, results: &[RunResult]) -> Result<()> {
    let stats: Vec<EpisodeStats> = results.iter().map(episode_stats).collect();
    write_atomic(
        &dir.join("summary.md"),
        summary_markdown(manifest, &stats).as_bytes(),
    )?;
    write_atomic(&dir.join("episodes.csv"), episodes_csv(&stats).as_bytes())?;
    write_atomic(
        &dir.join("episodes.json"),
        serde_json::to_string_pretty(&stats)?.as_bytes(),
    )?;
    write_atomic(&dir.join("steps.csv"), steps_csv(results).as_bytes())?;
    write_atomic(&dir.join("timing.csv"), timing_csv(results).as_bytes())?;
    let plots = dir.join("plots");
    for sc in &manifest.scenarios {
        let scenario = Scenario::resolve(sc.file.clone(), &sc.name)
            .with_context(|| format!("manifest scenario {} does not resolve", sc.name))?;
        let runs: Vec<&RunResult> = results.iter().filter(|r| r.scenario == sc.name).collect();
        let names = manifest.run_labels(sc);
        for metric in plot::TIME_METRICS {
            let svg = plot::metric_over_time_svg(&sc.name, metric, &names, &runs);
            write_atomic(
                &plots.join(format!("{}-{metric}.svg", file_safe(&sc.name))),
                svg.as_bytes(),
            )?;
        }
        let world = World::new(scenario);
        for name in &names {
            let Some(r) = runs
                .iter()
                .find(|r| &r.planner == name && r.episode == 0 && r.trajectory.is_some())
            else {
                continue;
            };
            let svg = plot::map_svg(&world, name, r);
            write_atomic(
                &plots.join(format!(
                    "{}-map-{}.svg",
                    file_safe(&sc.name),
                    file_safe(name)
                )),
                svg.as_bytes(),
            )?;
        }
    }
    Ok(())
}

/// `skycover merge`: combine shard directories into the reports of the unsharded batch.
/// Errors when the shards were made with different options or scenarios, when a shard is given
/// twice, or when one is missing.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<BatchOutcome> {
    if dirs.is_empty() {
        bail!("no shard directory given");
    }
    // Compared once resolved: `./s1/`, an absolute spelling, `../x/s1` or a link to a shard
    // is that shard.
    if let Some(d) = dirs.iter().find(|d| crate::io::files::same_path(d, out)) {
        bail!(
            "--out {} is one of the shard directories ({}, once both are resolved): merge into a new directory",
            out.display(),
            d.display()
        );
    }
    let mut shards: Vec<(PathBuf, Manifest, Vec<RunResult>)> = Vec::new();
    for d in dirs {
        let mpath = d.join("manifest.json");
        let text = std::fs::read_to_string(&mpath).with_context(|| {
            format!(
                "{} is not a batch output directory (cannot read {})",
                d.display(),
                mpath.display()
            )
        })?;
        let m: Manifest = serde_json::from_str(&text)
            .with_context(|| format!("{} is not a batch manifest", mpath.display()))?;
        if m.format != FORMAT_VERSION {
            bail!(
                "{} has format {}, this build reads {FORMAT_VERSION}",
                mpath.display(),
                m.format
            );
        }
        let rpath = d.join("results.json");
        let rtext = std::fs::read_to_string(&rpath)
            .with_context(|| format!("cannot read {}", rpath.display()))?;
        let r: Vec<RunResult> = serde_json::from_str(&rtext)
            .with_context(|| format!("{} is not a batch results file", rpath.display()))?;
        shards.push((d.clone(), m, r));
    }
    let (d0, m0) = (&shards[0].0, &shards[0].1);
    for (d, m, _) in &shards[1..] {
        let differs = |what: &str| -> anyhow::Error {
            anyhow::anyhow!(
                "mismatched options: {} and {} were run with different {what}; merge only shards of one batch",
                d0.display(),
                d.display()
            )
        };
        if m.skycover_version != m0.skycover_version {
            return Err(differs("skycover versions"));
        }
        if m.options.planners != m0.options.planners {
            return Err(differs("--planners"));
        }
        if m.options.episodes != m0.options.episodes {
            return Err(differs("--episodes"));
        }
        if m.options.seed != m0.options.seed {
            return Err(differs("--seed"));
        }
        if m.options.jitter_m != m0.options.jitter_m {
            return Err(differs("start jitter"));
        }
        if m.options.noise != m0.options.noise {
            return Err(differs("noise levels"));
        }
        if m.scenarios != m0.scenarios {
            return Err(differs("scenarios or planner resolutions (policy files)"));
        }
        if m.shard.count != m0.shard.count {
            return Err(anyhow::anyhow!(
                "mismatched options: {} is shard {} and {} is shard {}: shard counts differ",
                d0.display(),
                m0.shard,
                d.display(),
                m.shard
            ));
        }
    }
    let count = m0.shard.count;
    let mut seen: Vec<Option<&PathBuf>> = vec![None; count];
    for (d, m, _) in &shards {
        if let Some(prev) = seen[m.shard.index] {
            bail!(
                "overlapping shards: {} and {} both hold shard {}",
                prev.display(),
                d.display(),
                m.shard
            );
        }
        seen[m.shard.index] = Some(d);
    }
    let missing: Vec<String> = (0..count)
        .filter(|i| seen[*i].is_none())
        .map(|i| format!("{i}/{count}"))
        .collect();
    if !missing.is_empty() {
        bail!(
            "missing shards: {} (got {} of {count} shard directories)",
            missing.join(", "),
            shards.len()
        );
    }
    let list = m0.run_list();
    let mut all: Vec<Option<RunResult>> = vec![None; list.len()];
    for (d, m, results) in &shards {
        for r in results {
            if r.run >= list.len() || !m.shard.owns(r.run) || all[r.run].is_some() {
                bail!(
                    "{}: run {} does not belong to shard {} (or appears twice)",
                    d.display(),
                    r.run,
                    m.shard
                );
            }
            let (si, pi, li, k) = list[r.run];
            let label = run_label(
                &m.scenarios[si].planners[pi].name,
                &m.options.noise[li],
                m.noisy(),
            );
            if r.scenario != m.scenarios[si].name
                || r.planner != label
                || r.noise != m.options.noise[li]
                || r.episode != k
            {
                bail!("{}: run {} is not the manifest's run", d.display(), r.run);
            }
            all[r.run] = Some(r.clone());
        }
    }
    if let Some(j) = all.iter().position(Option::is_none) {
        bail!(
            "incomplete shard: run {j} (shard {}/{count}) is missing from its directory",
            j % count
        );
    }
    let results: Vec<RunResult> = all.into_iter().flatten().collect();
    let mut manifest = m0.clone();
    manifest.shard = Shard::ALL;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    write_raw(out, &manifest, &results)?;
    write_reports(out, &manifest, &results)?;
    Ok(BatchOutcome {
        out: out.to_path_buf(),
        runs: results.len(),
        reports: true,
        warnings: Vec::new(),
    })
}
