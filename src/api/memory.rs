//! What the service remembers of a swarm between plan calls (under its `swarm_id`), so a UAV
//! whose report is missing from a call is still planned around.
//!
//! A UAV in the swarm's previous call that is absent now is **missing**. Its commands expire
//! after `valid_for_s` (one control period), after which its autopilot holds position, so it is
//! assumed to be where its last command took it (its last planned position moved by that
//! command for one period, clamped to the area) and to hover there. The planner plans for the
//! whole swarm with the missing UAVs at those positions; their commands are then forced to
//! hover (no command is sent to a UAV that did not report) and, for planners that keep the swarm
//! connected, the connectivity shield's repair ([`crate::model::shield::protect`]) keeps every
//! present UAV's links, including those through a missing relay. So a lost report neither
//! strands the UAVs that relay through it nor changes a fixed-N policy's swarm size. A UAV
//! missing for more than [`MAX_MISSING_CALLS`] calls in a row is forgotten (its position is no
//! longer worth trusting) and no longer listed.

use crate::model::belief::FieldBelief;
use crate::model::field::Vec2;
use crate::model::swarm::Command;
use crate::model::track::{self, TrackUpdate};
use crate::model::World;
use serde::{Deserialize, Serialize};

/// Calls in a row a UAV may be missing and still be planned around: 10.
pub const MAX_MISSING_CALLS: u32 = 10;

/// The swarm as last planned: every UAV (reported or missing), in planning order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SwarmMemory {
    /// The scenario it was planned in (memory of another scenario is not used).
    pub scenario: String,
    /// Ids in planning order.
    pub ids: Vec<String>,
    /// Positions planned with (m): reported (after clamping) or assumed.
    pub positions: Vec<Vec2>,
    /// The commands applied (hover for a missing UAV).
    pub commands: Vec<Command>,
    /// Calls in a row each UAV has been missing (0: reported in the last call).
    pub missing_calls: Vec<u32>,
    /// Id of the sink.
    pub sink: String,
    /// Running mean of the squared innovation per axis (m^2): how far reports land from where
    /// the last commands predict, an exponential average over calls ([`INNOVATION_WEIGHT`]).
    /// 0 until a call could compare.
    pub innovation_ms: f64,
    /// What the swarm has learned of the field, when its scenario does not know it
    /// ([`crate::model::belief`]).
    pub belief: Option<FieldBelief>,
    /// Each UAV's position track variance (m^2 per axis, [`crate::model::track`]), in planning
    /// order; empty when the swarm is not tracked (another filter, or a memory from before).
    pub variances: Vec<f64>,
    /// Whether each UAV's last report was rejected as a jump no UAV can fly (planning order;
    /// empty with `variances`).
    pub rejected: Vec<bool>,
}

/// One UAV's track as the answer reports it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackedUav {
    /// The UAV's id.
    pub id: String,
    /// Estimated east (m): the position planned with.
    pub x: f64,
    /// Estimated north (m).
    pub y: f64,
    /// The estimate's standard deviation per axis (m).
    pub sd_m: f64,
    /// What became of the report.
    pub report: TrackUpdate,
}

/// What the position track did with a call's reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackReport {
    /// The measurement standard deviation per axis the reports were weighed with when they
    /// gave no `accuracy_m` (m): estimated from the innovations.
    pub measurement_sd_m: f64,
    /// Each reported UAV, in request order.
    pub uavs: Vec<TrackedUav>,
}

/// The positions a swarm's reports are planned at under its track, and what became of them.
#[derive(Debug, Clone, PartialEq)]
pub struct Tracked {
    /// Estimated positions, in request order.
    pub positions: Vec<Vec2>,
    /// Their variances (m^2 per axis), in request order.
    pub variances: Vec<f64>,
    /// The swarm's innovation estimate after these reports (the fused ones).
    pub innovation_ms: f64,
    /// The answer's summary.
    pub report: TrackReport,
}

/// Weight of the newest call in [`SwarmMemory::innovation_ms`]: 0.1 (about the last 10 calls).
pub const INNOVATION_WEIGHT: f64 = 0.1;

/// Smoothing's gate, in root-mean-square innovations of a report (both axes): a report farther
/// than this many from its prediction (and than one period of flight) is taken as it is. 4.
pub const GATE_RMS: f64 = 4.0;

/// A UAV planned around without a report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MissingUav {
    /// The UAV's id.
    pub id: String,
    /// Calls in a row without its report (1 for the first).
    pub calls: u32,
    /// East (m) it is assumed to hold.
    pub x: f64,
    /// North (m) it is assumed to hold.
    pub y: f64,
}

/// A missing UAV as the planner sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct Ghost {
    /// The UAV's id.
    pub id: String,
    /// Where it is assumed to be (m).
    pub position: Vec2,
    /// Calls in a row without its report.
    pub calls: u32,
    /// Its index in the memory's planning order.
    pub order: usize,
}

impl SwarmMemory {
    /// Where UAV `id`'s last command takes it: its last planned position moved by that command
    /// for one period, clamped to the area; `None` when it is not remembered (or the memory is
    /// of another scenario).
    pub fn predicted(&self, world: &World, id: &str) -> Option<Vec2> {
        if self.scenario != world.scenario.name {
            return None;
        }
        let k = self.ids.iter().position(|i| i == id)?;
        Some(self.after_command(world, k))
    }

    /// UAV k's last planned position moved by its last command for one period, clamped.
    fn after_command(&self, world: &World, k: usize) -> Vec2 {
        let s = &world.scenario;
        let c = self.commands[k];
        s.area
            .clamp(self.positions[k] + c.direction() * (c.speed * s.tau))
    }

    /// The innovation estimate after this call's reports: the running mean of the squared
    /// per-axis distance between each report and its prediction.
    pub fn observe(&self, world: &World, ids: &[String], reported: &[Vec2]) -> f64 {
        let d2: Vec<f64> = ids
            .iter()
            .zip(reported)
            .filter_map(|(id, z)| {
                self.predicted(world, id)
                    .map(|p| (z - p).norm_squared() / 2.0)
            })
            .collect();
        if d2.is_empty() {
            return self.innovation_ms;
        }
        let now = d2.iter().sum::<f64>() / d2.len() as f64;
        if self.innovation_ms == 0.0 {
            now
        } else {
            (1.0 - INNOVATION_WEIGHT) * self.innovation_ms + INNOVATION_WEIGHT * now
        }
    }

    /// The link error's standard deviation (m) implied by an innovation estimate `ms` under
    /// smoothing s: with independent errors of deviation sigma per axis and exact motion, an
    /// innovation has variance `2 sigma^2 / (1 + s)` per axis and a planned link's length an
    /// error of variance `2 sigma^2 (1 - s) / (1 + s)`, so the latter is `(1 - s) ms`.
    pub fn link_error_sd(ms: f64, smoothing: f64) -> f64 {
        ((1.0 - smoothing) * ms).max(0.0).sqrt()
    }

    /// The positions to plan with: with `report_smoothing` s > 0, each reported position
    /// blended with its prediction, `s * predicted + (1 - s) * reported`, when the two are at
    /// most one period of flight (tau v_max), or [`GATE_RMS`] root-mean-square innovations
    /// (`ms`, m^2 per axis), apart; otherwise the report (a UAV that did not move as commanded
    /// is taken where it says it is).
    pub fn smooth(&self, world: &World, ids: &[String], reported: &[Vec2], ms: f64) -> Vec<Vec2> {
        let s = &world.scenario;
        let k = s.report_smoothing;
        let gate = (s.tau * s.v_max).max(GATE_RMS * (2.0 * ms).sqrt());
        ids.iter()
            .zip(reported)
            .map(|(id, &z)| match self.predicted(world, id) {
                Some(p) if k > 0.0 && (z - p).norm() <= gate => p * k + z * (1.0 - k),
                _ => z,
            })
            .collect()
    }

    /// The reports `ids`/`reported` (request order; `accuracy_m` per report) run through each
    /// UAV's position track ([`crate::model::track`]). A UAV not remembered (or remembered
    /// without a track) starts one at its report.
    ///
    /// The report error assumed for reports without `accuracy_m` comes from the swarm's running
    /// mean of squared innovations ([`SwarmMemory::innovation_ms`]) over **fused** reports only:
    /// a report the gate turned away is a UAV that did not fly as commanded, not noise, and
    /// counting it would widen the gate until no report is ever turned away. Before any
    /// innovation is known the track assumes [`track::PRIOR_REPORT_SD`].
    pub fn track(
        &self,
        world: &World,
        ids: &[String],
        reported: &[Vec2],
        accuracy_m: &[Option<f64>],
    ) -> Tracked {
        let s = &world.scenario;
        let q2 = s.track_process_sd * s.track_process_sd;
        let same = self.scenario == s.name
            && self.variances.len() == self.ids.len()
            && self.rejected.len() == self.ids.len();
        let at: std::collections::HashMap<&str, usize> = if same {
            self.ids
                .iter()
                .enumerate()
                .map(|(k, id)| (id.as_str(), k))
                .collect()
        } else {
            Default::default()
        };
        let known = same && self.innovation_ms > 0.0;
        // The measurement variance: all of the innovations' variance. An innovation's variance
        // is the report's plus the prediction's error, and the latter is not known (the tracks'
        // own variance overstates it when the UAVs fly closer to their commands than the
        // process noise allows, which left a 1 m report error read as 0.5 m and zones too
        // close); taking it all as report error errs toward wider margins and a smoother track.
        let r_est = if known {
            track::measurement_variance(self.innovation_ms)
        } else {
            track::PRIOR_REPORT_SD * track::PRIOR_REPORT_SD
        };
        let reach = s.tau * s.v_max;
        let mut fused_ms = Vec::new();
        let mut out = Tracked {
            positions: Vec::with_capacity(ids.len()),
            variances: Vec::with_capacity(ids.len()),
            innovation_ms: self.innovation_ms,
            report: TrackReport {
                measurement_sd_m: r_est.sqrt(),
                uavs: Vec::with_capacity(ids.len()),
            },
        };
        for (i, (id, &z)) in ids.iter().zip(reported).enumerate() {
            let r = accuracy_m[i].map_or(r_est, |a| a * a);
            let step = match at.get(id.as_str()) {
                Some(&k) => {
                    let last = self.positions[k];
                    let predicted = self.after_command(world, k);
                    let p = self.variances[k] + q2;
                    let mut t = track::update(predicted, p, z, r, last, reach, self.rejected[k]);
                    if t.update == TrackUpdate::Fused {
                        fused_ms.push((z - predicted).norm_squared() / 2.0);
                    }
                    t.position = s.area.clamp(t.position);
                    t
                }
                None => track::TrackStep {
                    position: z,
                    variance: r.max(track::MIN_MEASUREMENT_SD.powi(2)),
                    update: TrackUpdate::Started,
                },
            };
            out.positions.push(step.position);
            out.variances.push(step.variance);
            out.report.uavs.push(TrackedUav {
                id: id.clone(),
                x: step.position.x,
                y: step.position.y,
                sd_m: step.variance.sqrt(),
                report: step.update,
            });
        }
        if !fused_ms.is_empty() {
            let now = fused_ms.iter().sum::<f64>() / fused_ms.len() as f64;
            // The first innovations replace the prior outright (exact reports then plan
            // exactly from the second comparison on).
            out.innovation_ms = if known {
                (1.0 - INNOVATION_WEIGHT) * self.innovation_ms + INNOVATION_WEIGHT * now
            } else {
                now.max(f64::MIN_POSITIVE)
            };
        }
        out
    }

    /// Forget UAV `id` at once, as if it had been missing for longer than
    /// [`MAX_MISSING_CALLS`]: the next plan neither predicts it nor counts on it as a relay. For
    /// a caller that knows the UAV is gone (a vehicle whose telemetry link is lost, whose radio
    /// may be too), rather than one report lost. The sink is never forgotten.
    pub fn forget(&mut self, id: &str) {
        let Some(k) = self.ids.iter().position(|i| i == id) else {
            return;
        };
        if self.sink == id {
            return;
        }
        self.ids.remove(k);
        self.positions.remove(k);
        self.commands.remove(k);
        self.missing_calls.remove(k);
        if k < self.variances.len() {
            self.variances.remove(k);
        }
        if k < self.rejected.len() {
            self.rejected.remove(k);
        }
    }

    /// The variance (m^2 per axis) a missing UAV's track has after the memory's: grown by one
    /// period's process noise; `None` when the memory keeps no tracks.
    pub fn ghost_variance(&self, world: &World, order: usize) -> Option<f64> {
        let sd = world.scenario.track_process_sd;
        self.variances.get(order).map(|v| v + sd * sd)
    }

    /// The UAVs of this memory that `present` lacks and that are still worth planning around,
    /// in planning order. Empty when the memory is of another scenario.
    pub fn ghosts(&self, world: &World, present: &[String]) -> Vec<Ghost> {
        if self.scenario != world.scenario.name {
            return Vec::new();
        }
        (0..self.ids.len())
            .filter(|&k| !present.iter().any(|id| *id == self.ids[k]))
            .filter(|&k| self.missing_calls[k] < MAX_MISSING_CALLS)
            .map(|k| Ghost {
                id: self.ids[k].clone(),
                position: self.after_command(world, k),
                calls: self.missing_calls[k] + 1,
                order: k,
            })
            .collect()
    }
}
