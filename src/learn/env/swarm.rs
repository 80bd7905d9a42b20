//! The swarm as a DDPG environment (docs/model.md "DDPG"): reset to the scenario's start, one control
//! period per step with the scenario's reward, episodes of `episode_length` periods.
//!
//! **State encoding** (3N numbers, UAV by UAV in index order): `x_i / W * 2 - 1`,
//! `y_i / H * 2 - 1` (positions mapped onto [-1, 1]) and `phi_i / (M * delta_max) * 2 - 1`, where
//! `delta_max` is the field's largest value on the metrics grid, so a UAV sensing the peak for a
//! whole period reads 1 and one sensing nothing reads -1. W, H, M and delta_max are the
//! [`Normalisation`], stored in every policy file so the service encodes states the same way.
//!
//! **Action decoding** (2N numbers in [-1, 1], two per UAV): the pair `(a_x, a_y)` is a velocity
//! in the unit square: speed `v_max * min(||a||, 1)`, heading `atan2(a_y, a_x)` mapped to
//! [0, 2 pi). A Cartesian pair has no seam where 2 pi wraps to 0 (an actor emitting the heading
//! itself would have to jump across its whole output range to turn through east), and the
//! heading only matters where the speed is non-zero. The sink's action is ignored when the
//! scenario keeps it at the hub.

use crate::learn::ddpg::{Env, Step};
use crate::model::field::Vec2;
use crate::model::metrics::CoverageMetrics;
use crate::model::reward::RewardTerms;
use crate::model::swarm::{normalize_heading, Command};
use crate::model::World;
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
use std::sync::Arc;

/// The constants that map a swarm state to the network's inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Normalisation {
    /// Area width W (m).
    pub width: f64,
    /// Area height H (m).
    pub height: f64,
    /// M * delta_max: the largest phi a period can give.
    pub phi_scale: f64,
}

impl Normalisation {
    /// The normalisation of a scenario.
    pub fn of(world: &World) -> Self {
        let peak = world.grid.max_density();
        let peak = if peak > 0.0 {
            peak
        } else {
            world.scenario.field.beta_sum()
        };
        Normalisation {
            width: world.scenario.area.width,
            height: world.scenario.area.height,
            phi_scale: world.scenario.samples_per_period() as f64 * peak,
        }
    }

    /// As policy-file metadata.
    pub fn to_metadata(&self, meta: &mut BTreeMap<String, String>) {
        meta.insert("norm.width".into(), self.width.to_string());
        meta.insert("norm.height".into(), self.height.to_string());
        meta.insert("norm.phi_scale".into(), self.phi_scale.to_string());
    }

    /// From policy-file metadata.
    pub fn from_metadata(meta: &BTreeMap<String, String>) -> Result<Self, String> {
        let get = |k: &str| -> Result<f64, String> {
            let v = meta
                .get(k)
                .ok_or_else(|| format!("policy metadata lacks {k}"))?;
            let x: f64 = v
                .parse()
                .map_err(|_| format!("policy metadata {k} = {v:?} is not a number"))?;
            if x.is_finite() && x > 0.0 {
                Ok(x)
            } else {
                Err(format!("policy metadata {k} = {v} must be finite and > 0"))
            }
        };
        Ok(Normalisation {
            width: get("norm.width")?,
            height: get("norm.height")?,
            phi_scale: get("norm.phi_scale")?,
        })
    }

    /// The 3N-number state of a swarm.
    pub fn encode(&self, positions: &[Vec2], sensed: &[f64]) -> Vec<f32> {
        let mut obs = Vec::with_capacity(3 * positions.len());
        for (p, phi) in positions.iter().zip(sensed) {
            obs.push((p.x / self.width * 2.0 - 1.0) as f32);
            obs.push((p.y / self.height * 2.0 - 1.0) as f32);
            obs.push(((phi / self.phi_scale).min(1.5) * 2.0 - 1.0) as f32);
        }
        obs
    }
}

/// The commands of a 2N-number action (see the module doc). Non-finite entries hover.
pub fn decode_action(action: &[f32], v_max: f64) -> Vec<Command> {
    action
        .chunks_exact(2)
        .map(|a| {
            let (ax, ay) = (a[0] as f64, a[1] as f64);
            let norm = (ax * ax + ay * ay).sqrt();
            if !norm.is_finite() || norm < 1e-9 {
                return Command::HOVER;
            }
            Command {
                speed: v_max * norm.min(1.0),
                heading: normalize_heading(ay.atan2(ax)),
            }
        })
        .collect()
}

/// Sums and means over one episode, for training logs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EpisodeSummary {
    /// Sum of the weighted (unscaled) reward.
    pub reward: f64,
    /// Sums of the unweighted terms over the episode.
    pub terms: Option<RewardTerms>,
    /// Means of the coverage metrics over the episode's periods.
    pub mean_metrics: Option<CoverageMetrics>,
    /// Coverage metrics after the last period.
    pub final_metrics: Option<CoverageMetrics>,
    /// Periods run.
    pub periods: u32,
}

/// The swarm environment of one scenario.
#[derive(Debug, Clone)]
pub struct SwarmEnv {
    world: Arc<World>,
    norm: Normalisation,
    /// Multiplies the reward the learner sees (the logged reward is unscaled).
    reward_scale: f64,
    /// Fly the actions through the connectivity shield ([`crate::model::shield`]).
    shield: bool,
    positions: Vec<Vec2>,
    sensed: Vec<f64>,
    t: u32,
    summary: EpisodeSummary,
}

impl SwarmEnv {
    /// An environment on `world`; the learner sees rewards multiplied by `reward_scale` (the
    /// paper reward's per-period size is tens to hundreds, too large for a critic's targets).
    pub fn new(world: Arc<World>, reward_scale: f64) -> Self {
        Self::with_shield(world, reward_scale, false)
    }

    /// As [`SwarmEnv::new`], with the connectivity shield applied to every action when `shield`
    /// (it becomes part of the environment's dynamics, so the policy learns inside the safe set).
    pub fn with_shield(world: Arc<World>, reward_scale: f64, shield: bool) -> Self {
        let norm = Normalisation::of(&world);
        let mut env = SwarmEnv {
            world,
            norm,
            reward_scale,
            shield,
            positions: Vec::new(),
            sensed: Vec::new(),
            t: 0,
            summary: EpisodeSummary::default(),
        };
        env.restart();
        env
    }

    /// The normalisation this environment encodes states with.
    pub fn normalisation(&self) -> Normalisation {
        self.norm
    }

    /// The world it runs in.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// Current positions.
    pub fn positions(&self) -> &[Vec2] {
        &self.positions
    }

    /// The summary of the episode so far (the last one, right after it ended).
    pub fn summary(&self) -> EpisodeSummary {
        self.summary
    }

    fn restart(&mut self) -> Vec<f32> {
        let s = &self.world.scenario;
        self.positions = s.start.clone();
        self.sensed = self
            .positions
            .iter()
            .map(|p| self.world.sensed_at(*p))
            .collect();
        self.t = 0;
        self.summary = EpisodeSummary::default();
        self.norm.encode(&self.positions, &self.sensed)
    }
}

fn add_terms(a: Option<RewardTerms>, b: &RewardTerms) -> RewardTerms {
    match a {
        None => *b,
        Some(a) => RewardTerms {
            interest: a.interest + b.interest,
            spread: a.spread + b.spread,
            connected: a.connected + b.connected,
            energy_j: a.energy_j + b.energy_j,
            collisions: a.collisions + b.collisions,
            coverage_connected: a.coverage_connected + b.coverage_connected,
        },
    }
}

fn add_metrics(a: Option<CoverageMetrics>, b: &CoverageMetrics) -> CoverageMetrics {
    match a {
        None => *b,
        Some(a) => CoverageMetrics {
            coverage_interest: a.coverage_interest + b.coverage_interest,
            coverage_area: a.coverage_area + b.coverage_area,
            connected_fraction: a.connected_fraction + b.connected_fraction,
            lloyd_cost: a.lloyd_cost + b.lloyd_cost,
            energy_j: a.energy_j + b.energy_j,
            collisions: a.collisions + b.collisions,
        },
    }
}

impl Env for SwarmEnv {
    fn obs_dim(&self) -> usize {
        3 * self.world.scenario.n()
    }

    fn act_dim(&self) -> usize {
        2 * self.world.scenario.n()
    }

    /// The scenario's start is fixed: `rng` is not used.
    fn reset(&mut self, _rng: &mut ChaCha8Rng) -> Vec<f32> {
        self.restart()
    }

    fn step(&mut self, action: &[f32]) -> Step {
        let world = Arc::clone(&self.world);
        let s = &world.scenario;
        let mut commands = decode_action(action, s.v_max);
        if self.shield {
            commands = crate::model::shield::shield(&world, &self.positions, &commands, s.sink).0;
        }
        let moved = world.step(&self.positions, &commands, s.sink);
        let a = world.assess(&moved, s.sink, true);
        self.positions = moved.positions;
        self.sensed = moved.sensed;
        self.t += 1;
        let m = a.metrics.expect("asked for metrics");
        let sm = &mut self.summary;
        sm.reward += a.reward;
        sm.terms = Some(add_terms(sm.terms, &a.terms));
        sm.mean_metrics = Some(add_metrics(sm.mean_metrics, &m));
        sm.final_metrics = Some(m);
        sm.periods = self.t;
        let done = self.t >= s.episode_length;
        if done {
            let k = self.t as f64;
            if let Some(mm) = sm.mean_metrics.as_mut() {
                mm.coverage_interest /= k;
                mm.coverage_area /= k;
                mm.connected_fraction /= k;
                mm.lloyd_cost /= k;
                mm.energy_j /= k;
                mm.collisions /= k;
            }
        }
        Step {
            obs: self.norm.encode(&self.positions, &self.sensed),
            reward: (a.reward * self.reward_scale) as f32,
            terminated: false,
            truncated: done,
        }
    }
}
