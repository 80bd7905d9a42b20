//! Recovery of UAVs that the reported positions show cut off from the sink, or connected only
//! over a link longer than the planning radius. The connectivity shield ([`super::shield`])
//! applies it before it protects the others, so every planner flying through the shield gets it;
//! the convex planner uses the same targets for its disconnected UAVs.
//!
//! Classification, on the reported positions (Dijkstra at two ranges):
//! - **lost**: no radio path to the sink over links of at most r_c;
//! - **loose**: a path over links of at most r_c, none over links of at most
//!   `r_plan = r_c - link_margin` (only when `link_margin > 0`).
//!
//! Each lost or loose UAV flies straight toward the nearest UAV that is *tightly* connected
//! (a path within r_plan; the sink always is), to end the period [`LOST_AIM_MARGINS`] or
//! [`LOOSE_AIM_MARGINS`] link margins inside r_plan of it, at most at v_max. A lost UAV's motion
//! cannot cut anyone off (no connected UAV's path runs through it), so the shield never slows it;
//! a loose UAV is itself protected by the shield (it stays connected at r_c) and is slowed if
//! its move would cut off someone who relays through it.

use crate::model::connectivity::reach;
use crate::model::field::Vec2;
use crate::model::swarm::Command;
use crate::model::World;
use serde::{Deserialize, Serialize};

/// A lost UAV aims to end this many link margins inside r_plan of its target (so it rejoins with
/// slack for the target's own move): 1, i.e. at `r_c - 2 link_margin`.
pub const LOST_AIM_MARGINS: f64 = 1.0;

/// A loose UAV aims this many link margins inside r_plan: 0.05 (0.5 m at the default margin), so
/// a link that noise shows a little long is pulled in by little more than its excess (a larger
/// aim made the shielded policy oscillate: pulled in, pushed back out, every period).
pub const LOOSE_AIM_MARGINS: f64 = 0.05;

/// Slack (share of r_c) kept inside r_c when the scenario has no link margin: 0.02 (3.2 m at
/// r_c = 160 m).
pub const NO_MARGIN_SLACK: f64 = 0.02;

/// Why a UAV is being recovered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RecoveryKind {
    /// Not connected to the sink over links of at most r_c.
    Disconnected,
    /// Connected over links of at most r_c, but not over links of at most r_plan.
    BeyondMargin,
}

/// One UAV being recovered this period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recovery {
    /// Index of the UAV.
    pub uav: usize,
    /// Why.
    pub kind: RecoveryKind,
    /// Index of the tightly connected UAV it flies toward (the sink when nothing nearer).
    pub toward: usize,
    /// Its distance to that UAV (m).
    pub distance_m: f64,
}

/// The lost and loose UAVs of `positions` (module docs), in index order, each with its target.
pub fn classify(world: &World, positions: &[Vec2], sink: usize) -> Vec<Recovery> {
    let s = &world.scenario;
    if sink >= positions.len() {
        return Vec::new();
    }
    let within_rc: Vec<bool> = reach(positions, s.r_c, sink)
        .iter()
        .map(|r| r.connected)
        .collect();
    let tight: Vec<bool> = if s.link_margin > 0.0 {
        reach(positions, s.r_plan(), sink)
            .iter()
            .map(|r| r.connected)
            .collect()
    } else {
        within_rc.clone()
    };
    (0..positions.len())
        .filter(|&i| !tight[i])
        .map(|i| {
            let kind = if within_rc[i] {
                RecoveryKind::BeyondMargin
            } else {
                RecoveryKind::Disconnected
            };
            let (toward, distance_m) = (0..positions.len())
                .filter(|&j| tight[j])
                .map(|j| (j, (positions[j] - positions[i]).norm()))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap_or((sink, (positions[sink] - positions[i]).norm()));
            Recovery {
                uav: i,
                kind,
                toward,
                distance_m,
            }
        })
        .collect()
}

/// The distance (m) from its target a recovering UAV aims to end the period at.
pub fn aim_distance(world: &World, kind: RecoveryKind) -> f64 {
    let s = &world.scenario;
    let inside = if s.link_margin > 0.0 {
        s.link_margin
            * match kind {
                RecoveryKind::Disconnected => LOST_AIM_MARGINS,
                RecoveryKind::BeyondMargin => LOOSE_AIM_MARGINS,
            }
    } else {
        NO_MARGIN_SLACK * s.r_c
    };
    (s.r_plan() - inside).max(0.0)
}

/// The command that flies a recovering UAV toward its target, to end the period at
/// [`aim_distance`] from it (at most v_max; hover when already there).
pub fn recovery_command(world: &World, positions: &[Vec2], r: &Recovery) -> Command {
    let s = &world.scenario;
    let d = positions[r.toward] - positions[r.uav];
    let dist = d.norm();
    let gap = dist - aim_distance(world, r.kind);
    if !(dist > 1e-9 && gap > 0.0) {
        return Command::HOVER;
    }
    Command::toward(d * (gap / dist), s.tau, s.v_max)
}

/// Replace the commands of the lost and loose UAVs with their recovery commands (a fixed sink is
/// never moved). Returns the recoveries applied.
pub fn apply(
    world: &World,
    positions: &[Vec2],
    commands: &mut [Command],
    sink: usize,
) -> Vec<Recovery> {
    let found = classify(world, positions, sink);
    for r in &found {
        if r.uav == sink && !world.scenario.sink_moves {
            continue;
        }
        commands[r.uav] = recovery_command(world, positions, r);
    }
    found
}
