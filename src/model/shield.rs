//! A connectivity shield: scales down the commands that would cut UAVs off from the sink, so a
//! UAV connected before a period is connected after it. The `ddpg` planner flies its policy
//! through it (a learned policy has no hard guarantee of its own), and training can apply it as
//! part of the environment so the policy learns inside the safe set.
//!
//! Connectivity is kept at two ranges: the planning radius `r_plan = r_c - link_margin` and the
//! radio range `r_c` itself. A UAV connected to the sink over links of at most r_plan before the
//! period must stay so after it, and so must a UAV connected over links of at most r_c; so links
//! inside the margin stay inside it, and a UAV only loosely connected (some link between r_plan
//! and r_c) is not cut off either. With `link_margin = 0` the two are one.
//!
//! The check is exact for the model (it steps the swarm and runs Dijkstra at both ranges); the
//! repair is a heuristic that always terminates safely:
//! 1. if every UAV connected before stays connected, the commands pass unchanged;
//! 2. otherwise, for up to [`PER_UAV_ROUNDS`] rounds, halve the speed of every UAV that lost its
//!    path and of its radio neighbours before the move (a relay flying away cuts others off);
//! 3. otherwise scale every speed by 1/2, 1/4, ... and finally hover, which changes nothing and
//!    so loses no UAV.
//!
//! [`shield`] first applies [`super::recovery`]: a UAV the reported positions show cut off from
//! the sink, or connected only over a link longer than r_plan, is steered back toward the
//! nearest tightly connected UAV; then the repair above protects everyone else, never slowing a
//! lost UAV (its move cannot cut anyone off). [`protect`] is the repair alone.

use crate::model::connectivity::{radio_graph, reach};
use crate::model::field::Vec2;
use crate::model::recovery;
use crate::model::swarm::Command;
use crate::model::World;
use petgraph::visit::EdgeRef;

/// Rounds of per-UAV halving before the shield scales the whole swarm.
pub const PER_UAV_ROUNDS: usize = 6;

/// What the shield did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ShieldReport {
    /// UAVs whose speed was reduced.
    pub slowed: usize,
    /// Whether the swarm-wide scaling (step 3) was needed.
    pub global: bool,
    /// UAVs given a recovery command ([`super::recovery`]): lost or beyond the margin.
    pub recovering: usize,
}

/// Which UAVs reach the sink over links of at most r_plan, and of at most r_c.
#[derive(Debug, Clone, PartialEq)]
struct Connected {
    within_plan: Vec<bool>,
    within_rc: Vec<bool>,
}

fn connected(world: &World, positions: &[Vec2], sink: usize) -> Connected {
    let s = &world.scenario;
    let at = |r: f64| -> Vec<bool> {
        reach(positions, r, sink)
            .iter()
            .map(|r| r.connected)
            .collect()
    };
    let within_rc = at(s.r_c);
    let within_plan = if s.link_margin > 0.0 {
        at(s.r_plan())
    } else {
        within_rc.clone()
    };
    Connected {
        within_plan,
        within_rc,
    }
}

/// UAVs connected before the move (at either range) that would lose that connection after it.
fn lost(
    world: &World,
    positions: &[Vec2],
    before: &Connected,
    commands: &[Command],
    sink: usize,
) -> Vec<usize> {
    let moved = world.step(positions, commands, sink);
    let after = connected(world, &moved.positions, sink);
    (0..positions.len())
        .filter(|&i| {
            (before.within_plan[i] && !after.within_plan[i])
                || (before.within_rc[i] && !after.within_rc[i])
        })
        .collect()
}

/// Recovery commands for the UAVs that are lost or beyond the margin, then commands that keep
/// every connected UAV connected (at r_plan and at r_c, module docs), as close to the result as
/// the repair finds.
pub fn shield(
    world: &World,
    positions: &[Vec2],
    commands: &[Command],
    sink: usize,
) -> (Vec<Command>, ShieldReport) {
    let mut wanted = commands.to_vec();
    let recovering = recovery::apply(world, positions, &mut wanted, sink);
    let mut held = vec![false; positions.len()];
    for r in &recovering {
        held[r.uav] = r.kind == recovery::RecoveryKind::Disconnected;
    }
    let (out, mut report) = protect_holding(world, positions, &wanted, sink, &held);
    report.recovering = recovering.len();
    (out, report)
}

/// The repair alone (no recovery): commands that keep every connected UAV connected, as close
/// to `commands` as the repair finds. Headings are never changed and speeds never raised.
pub fn protect(
    world: &World,
    positions: &[Vec2],
    commands: &[Command],
    sink: usize,
) -> (Vec<Command>, ShieldReport) {
    protect_holding(
        world,
        positions,
        commands,
        sink,
        &vec![false; positions.len()],
    )
}

/// [`protect`], never slowing the UAVs marked `held` (UAVs not connected before the move: their
/// motion cannot cut a connected UAV off, so the repair does not need them).
fn protect_holding(
    world: &World,
    positions: &[Vec2],
    commands: &[Command],
    sink: usize,
    held: &[bool],
) -> (Vec<Command>, ShieldReport) {
    let r_c = world.scenario.r_c;
    let before = connected(world, positions, sink);
    let mut out = commands.to_vec();
    let mut report = ShieldReport::default();
    let mut lost_now = lost(world, positions, &before, &out, sink);
    if lost_now.is_empty() {
        return (out, report);
    }
    let graph = radio_graph(positions, r_c);
    let mut slowed = vec![false; out.len()];
    for _ in 0..PER_UAV_ROUNDS {
        let mut targets = lost_now.clone();
        for &i in &lost_now {
            targets.extend(graph.edges(petgraph::graph::NodeIndex::new(i)).map(|e| {
                if e.source().index() == i {
                    e.target().index()
                } else {
                    e.source().index()
                }
            }));
        }
        for i in targets.into_iter().filter(|&i| !held[i]) {
            out[i].speed *= 0.5;
            slowed[i] = true;
        }
        lost_now = lost(world, positions, &before, &out, sink);
        if lost_now.is_empty() {
            report.slowed = slowed.iter().filter(|s| **s).count();
            return (out, report);
        }
    }
    report.global = true;
    let mut scale = 0.5;
    for _ in 0..8 {
        let trial: Vec<Command> = out
            .iter()
            .zip(held)
            .map(|(c, &h)| Command {
                speed: if h { c.speed } else { c.speed * scale },
                ..*c
            })
            .collect();
        if lost(world, positions, &before, &trial, sink).is_empty() {
            report.slowed = trial
                .iter()
                .zip(commands)
                .filter(|(t, c)| t.speed < c.speed)
                .count();
            return (trial, report);
        }
        scale *= 0.5;
    }
    // Hovering moves nobody connected, so nobody is lost.
    let last: Vec<Command> = out
        .iter()
        .zip(held)
        .map(|(c, &h)| if h { *c } else { Command::HOVER })
        .collect();
    report.slowed = last
        .iter()
        .zip(commands)
        .filter(|(t, c)| t.speed < c.speed)
        .count();
    (last, report)
}
