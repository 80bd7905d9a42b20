//! Noise-robustness runs of `skycover run` (`--position-noise`, `--sensed-noise`,
//! `--telemetry-loss`): the planner sees what a real sink reports, the episode is scored on the
//! true swarm.
//!
//! Each period of a noisy run:
//! 1. every UAV but the sink loses its report with probability `telemetry_loss`;
//! 2. a report's position is the true one plus independent Gaussian errors of standard
//!    deviation `position_m` on each axis (kept within the service's tolerance band outside the
//!    area, as a sink clamps a fix before sending it), its sensed value the true one times
//!    `1 + sensed_rel z` (z standard normal; at least 0);
//! 3. the reports go through the service's own path, [`plan_swarm_tracked`] with the swarm's
//!    memory (tolerant validation, missing UAVs planned around, recovery);
//! 4. a UAV with no command this period (its report was lost, or the call failed) holds
//!    position, as its expired command says; the others fly their commands from their *true*
//!    positions, and the period is judged on the true positions.
//!
//! Besides the usual values, each period records how many UAVs are cut off from the sink in
//! truth, the longest run of consecutive periods any UAV has been cut off so far, the share of
//! the reporting UAVs that are connected, and whether the call was refused.
//! The noise draws come from ChaCha8 seeded by the episode seed and the noise level, so a run is
//! reproducible and every planner sees the same noise.

use super::{StepRecord, Values};
use crate::api::{plan_swarm_tracked, SwarmMemory, UavState};
use crate::model::field::Vec2;
use crate::model::state::position_tolerance_m;
use crate::model::swarm::Command;
use crate::model::World;
use crate::planner::{sanitize, PlanError, Planner};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// What the planner's view of the swarm is corrupted with.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct NoiseLevel {
    /// Standard deviation of the reported position's error on each axis (m). Default 0.
    pub position_m: f64,
    /// Standard deviation of the reported sensed value's relative error. Default 0.
    pub sensed_rel: f64,
    /// Probability that a UAV's report is lost in a period (never the sink's). Default 0.
    pub telemetry_loss: f64,
}

impl NoiseLevel {
    /// No noise: the planner sees the truth (and the run is the plain closed loop).
    pub const NONE: NoiseLevel = NoiseLevel {
        position_m: 0.0,
        sensed_rel: 0.0,
        telemetry_loss: 0.0,
    };

    /// Whether there is no noise at all.
    pub fn is_none(&self) -> bool {
        *self == NoiseLevel::NONE
    }

    /// A short label: `pos 5 m; sensed 10%; loss 0%` (no commas, so CSV cells stay plain).
    pub fn label(&self) -> String {
        format!(
            "pos {} m; sensed {}%; loss {}%",
            self.position_m,
            self.sensed_rel * 100.0,
            self.telemetry_loss * 100.0
        )
    }

    /// Every combination of the given values, positions outermost, with the noise-free level
    /// first when it is not among them; an error names a value out of range.
    pub fn grid(
        position_m: &[f64],
        sensed_rel: &[f64],
        telemetry_loss: &[f64],
    ) -> Result<Vec<NoiseLevel>, String> {
        let or_zero = |v: &[f64]| if v.is_empty() { vec![0.0] } else { v.to_vec() };
        for &p in position_m {
            if !(p.is_finite() && (0.0..=1000.0).contains(&p)) {
                return Err(format!(
                    "--position-noise must be finite metres in [0, 1000], got {p}"
                ));
            }
        }
        for &s in sensed_rel {
            if !(s.is_finite() && (0.0..=10.0).contains(&s)) {
                return Err(format!(
                    "--sensed-noise must be a finite relative error in [0, 10], got {s}"
                ));
            }
        }
        for &l in telemetry_loss {
            if !(l.is_finite() && (0.0..1.0).contains(&l)) {
                return Err(format!(
                    "--telemetry-loss must be a probability in [0, 1), got {l}"
                ));
            }
        }
        let mut out = Vec::new();
        for &p in &or_zero(position_m) {
            for &s in &or_zero(sensed_rel) {
                for &l in &or_zero(telemetry_loss) {
                    let level = NoiseLevel {
                        position_m: p,
                        sensed_rel: s,
                        telemetry_loss: l,
                    };
                    if !out.contains(&level) {
                        out.push(level);
                    }
                }
            }
        }
        // The noise-free run every figure is compared with.
        if !out.contains(&NoiseLevel::NONE) {
            out.insert(0, NoiseLevel::NONE);
        }
        Ok(out)
    }

    fn seed(&self, episode_seed: u64) -> u64 {
        let mut h = episode_seed ^ 0x9e37_79b9_7f4a_7c15;
        for v in [self.position_m, self.sensed_rel, self.telemetry_loss] {
            h = (h ^ v.to_bits()).wrapping_mul(0x0100_0000_01b3);
        }
        h
    }
}

/// One standard normal draw (Box-Muller).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The robustness figures of one period (in [`StepRecord::robustness`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct StepRobustness {
    /// UAVs cut off from the sink in truth after the move.
    pub cut_off: u32,
    /// The longest run of consecutive periods, up to this one, that a UAV has been cut off.
    pub longest_lost: u32,
    /// Of the UAVs that reported this period, the share connected in truth after the move.
    pub present_connected_fraction: f64,
    /// UAVs whose report was lost this period.
    pub missing: u32,
    /// Whether the plan call was refused (everyone held position).
    pub refused: bool,
    /// Root-mean-square error per axis of the reported positions against the truth (m).
    #[serde(default)]
    pub report_error_m: f64,
    /// Root-mean-square error per axis of the positions planned with (after the position
    /// filter) against the truth (m); equal to `report_error_m` for a refused call.
    #[serde(default)]
    pub estimate_error_m: f64,
}

/// Root-mean-square per-axis distance between paired positions (0 for none).
fn rms_error(a: impl Iterator<Item = (Vec2, Vec2)>) -> f64 {
    let (sum, n) = a.fold((0.0, 0usize), |(s, n), (p, q)| {
        (s + (p - q).norm_squared(), n + 1)
    });
    (sum / (2 * n.max(1)) as f64).sqrt()
}

/// One noisy closed-loop episode from `start` (module docs).
pub fn run_noisy_episode(
    world: &World,
    planner: &dyn Planner,
    start: Vec<Vec2>,
    seed: u64,
    noise: NoiseLevel,
    mut on_period: impl FnMut(&[Vec2]),
) -> Result<Vec<StepRecord>, PlanError> {
    let s = &world.scenario;
    let n = start.len();
    let ids = s.default_ids();
    let sink_id = ids[s.sink].clone();
    // Each UAV's index by id (N may be a thousand: no scan per report).
    let index_of: std::collections::HashMap<&str, usize> = ids
        .iter()
        .enumerate()
        .map(|(i, id)| (id.as_str(), i))
        .collect();
    let tol = position_tolerance_m(world);
    let mut rng = ChaCha8Rng::seed_from_u64(noise.seed(seed));
    let mut truth = start;
    let mut sensed: Vec<f64> = truth.iter().map(|p| world.sensed_at(*p)).collect();
    let mut memory: Option<SwarmMemory> = None;
    // The prior on the metrics grid, for the belief's error in `prior` mode.
    let prior_density = (s.field_knowledge == crate::model::belief::FieldKnowledge::Prior)
        .then(|| world.grid.density().to_vec());
    let mut lost_for = vec![0u32; n];
    let mut longest = 0u32;
    let mut steps = Vec::with_capacity(s.episode_length as usize);
    let start_world = world;
    for period in 1..=s.episode_length {
        // A drifting field: the truth of this period (what clairvoyant planners read).
        let drifted = start_world.drifted(f64::from(period - 1) * s.tau);
        let world = drifted.as_ref().unwrap_or(start_world);
        let mut reports = Vec::with_capacity(n);
        let mut present = vec![false; n];
        for i in 0..n {
            // Draw every number whether or not the report is kept, so the noise a UAV sees does
            // not depend on the others' losses.
            let dropped = rng.random::<f64>() < noise.telemetry_loss && i != s.sink;
            let (ex, ey, es) = (normal(&mut rng), normal(&mut rng), normal(&mut rng));
            if dropped {
                continue;
            }
            present[i] = true;
            let p = truth[i];
            reports.push(UavState {
                id: ids[i].clone(),
                x: (p.x + noise.position_m * ex).clamp(-tol, s.area.width + tol),
                y: (p.y + noise.position_m * ey).clamp(-tol, s.area.height + tol),
                sensed: Some((sensed[i] * (1.0 + noise.sensed_rel * es)).max(0.0)),
                accuracy_m: None,
                holds: false,
            });
        }
        let t = Instant::now();
        // A blind (or prior) swarm plans on the scenario as given; only a clairvoyant planner
        // reads the field as it has drifted.
        let given = if s.field_knowledge == crate::model::belief::FieldKnowledge::Known {
            world
        } else {
            start_world
        };
        let planned = plan_swarm_tracked(given, planner, &reports, Some(&sink_id), memory.as_ref());
        let plan_ms = t.elapsed().as_secs_f64() * 1e3;
        let mut commands = vec![Command::HOVER; n];
        let report_error_m = rms_error(
            reports
                .iter()
                .map(|r| (Vec2::new(r.x, r.y), truth[index_of[r.id.as_str()]])),
        );
        let estimate_error_m = match &planned {
            Ok(p) => rms_error(
                p.state
                    .ids
                    .iter()
                    .zip(&p.state.positions)
                    .map(|(id, q)| (*q, truth[index_of[id.as_str()]])),
            ),
            Err(_) => report_error_m,
        };
        let (fallback, refused) = match planned {
            Ok(p) => {
                for c in &p.response.commands {
                    let i = index_of[c.id.as_str()];
                    commands[i] = sanitize(
                        Command {
                            speed: c.speed,
                            heading: c.heading,
                        },
                        s.v_max,
                    );
                }
                let fallback = p.response.fallback.is_some();
                memory = Some(p.memory);
                (fallback, false)
            }
            // A refused call leaves every command expired: everyone holds.
            Err(_) => (true, true),
        };
        let moved = world.step(&truth, &commands, s.sink);
        let a = world.assess(&moved, s.sink, true);
        let m = a.metrics.expect("assess was asked for metrics");
        let mut cut_off = 0;
        for (i, r) in a.reach.iter().enumerate() {
            if r.connected {
                lost_for[i] = 0;
            } else {
                cut_off += 1;
                lost_for[i] += 1;
                longest = longest.max(lost_for[i]);
            }
        }
        let reporting = present.iter().filter(|p| **p).count();
        let reporting_connected = (0..n)
            .filter(|&i| present[i] && a.reach[i].connected)
            .count();
        steps.push(StepRecord {
            period,
            values: Values::new(a.reward, &a.terms, &m),
            fallback,
            plan_ms,
            robustness: Some(StepRobustness {
                cut_off,
                longest_lost: longest,
                present_connected_fraction: reporting_connected as f64 / reporting.max(1) as f64,
                missing: (n - reporting) as u32,
                refused,
                report_error_m,
                estimate_error_m,
            }),
            belief: memory
                .as_ref()
                .and_then(|m| m.belief.as_ref())
                .map(|b| super::StepBelief::of(b, world, prior_density.as_deref())),
        });
        truth = moved.positions;
        sensed = moved.sensed;
        on_period(&truth);
    }
    Ok(steps)
}

/// The robustness figures of one run (means over its periods, or extremes).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct RunRobustness {
    /// Periods with at least one UAV cut off from the sink in truth.
    pub periods_cut_off: u32,
    /// The longest run of consecutive periods a UAV stayed cut off.
    pub longest_lost: u32,
    /// Lowest connected_fraction of a period.
    pub min_connected_fraction: f64,
    /// Mean over periods of the share of reporting UAVs connected in truth.
    pub present_connected_fraction: f64,
    /// Periods whose plan call was refused.
    pub refused: u32,
    /// Root-mean-square error per axis of the reports over the run (m).
    #[serde(default)]
    pub report_error_m: f64,
    /// Root-mean-square error per axis of the positions planned with over the run (m).
    #[serde(default)]
    pub estimate_error_m: f64,
}

/// The robustness figures of a run's periods; `None` for a noise-free run.
pub fn run_robustness(steps: &[StepRecord]) -> Option<RunRobustness> {
    let rs: Vec<&StepRobustness> = steps.iter().filter_map(|s| s.robustness.as_ref()).collect();
    if rs.is_empty() {
        return None;
    }
    Some(RunRobustness {
        periods_cut_off: rs.iter().filter(|r| r.cut_off > 0).count() as u32,
        longest_lost: rs.iter().map(|r| r.longest_lost).max().unwrap_or(0),
        min_connected_fraction: steps
            .iter()
            .map(|s| s.values.connected_fraction)
            .fold(f64::INFINITY, f64::min),
        present_connected_fraction: rs.iter().map(|r| r.present_connected_fraction).sum::<f64>()
            / rs.len() as f64,
        refused: rs.iter().filter(|r| r.refused).count() as u32,
        report_error_m: mean_square_root(rs.iter().map(|r| r.report_error_m)),
        estimate_error_m: mean_square_root(rs.iter().map(|r| r.estimate_error_m)),
    })
}

/// The root of the mean of the squares (the run's RMSE from its periods' RMSEs).
fn mean_square_root(v: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    (sum / n.max(1) as f64).sqrt()
}
