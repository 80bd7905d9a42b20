//! A connectivity shield: scales down the commands that would cut UAVs off from the sink, so a
//! UAV connected before a period is connected after it. The `ddpg` planner flies its policy
//! through it (a learned policy has no hard guarantee of its own), and training can apply it as
//! part of the environment so the policy learns inside the safe set.
//!
//! Connectivity is kept through each UAV's *bottleneck*, the longest link on its best radio path
//! to the sink. A UAV connected within the planning radius `r_plan = r_c - link_margin` before
//! the period must stay so after it; one connected only beyond it (bottleneck between r_plan and
//! r_c) may not get any looser, so it cannot drift out to the edge of r_c, where the smallest
//! position error breaks its link, while it is being brought back in. With `link_margin = 0`
//! the rule is the plain one: connected within r_c stays so.
//!
//! The check is exact for the model (it steps the swarm and recomputes the bottlenecks); the
//! repair is a heuristic that always terminates safely:
//! 1. if every UAV connected before stays connected, the commands pass unchanged;
//! 2. otherwise, for up to [`PER_UAV_ROUNDS`] rounds, halve the speed of every UAV that lost its
//!    path and of its radio neighbours before the move (a relay flying away cuts others off);
//! 3. otherwise scale every speed by 1/2, 1/4, ... and finally hover, which changes nothing and
//!    so loses no UAV.
//!
//! [`shield`] first applies [`super::recovery`] and [`super::zones`] (no path into a no-fly zone;
//! a UAV inside one flies out): a UAV the reported positions show cut off from
//! the sink, or connected only over a link longer than r_plan, is steered back toward the
//! nearest tightly connected UAV; then the repair above protects everyone else, never slowing a
//! lost UAV (its move cannot cut anyone off) and slowing one flying back inside the margin only
//! when its own move would cut it off or slowing all the others was not enough. [`protect`] is
//! the repair alone.

use crate::model::connectivity::radio_graph;
use crate::model::field::Vec2;
use crate::model::recovery;
use crate::model::swarm::Command;
use crate::model::zones;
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

/// Each UAV's bottleneck to the sink: the shortest possible longest link over all its radio
/// paths (links of at most r_c), infinite when it has none. A UAV is connected within a range
/// exactly when its bottleneck is at most that range.
fn bottlenecks(world: &World, positions: &[Vec2], sink: usize) -> Vec<f64> {
    // Prim's algorithm from the sink keeps, for every UAV, the best bottleneck seen so far.
    let n = positions.len();
    let r_c = world.scenario.r_c;
    let mut best = vec![f64::INFINITY; n];
    let mut done = vec![false; n];
    if sink >= n {
        return best;
    }
    best[sink] = 0.0;
    loop {
        let next = (0..n)
            .filter(|&k| !done[k] && best[k] <= r_c)
            .min_by(|&a, &b| best[a].total_cmp(&best[b]));
        let Some(k) = next else { break };
        done[k] = true;
        for m in 0..n {
            if !done[m] {
                let d = (positions[m] - positions[k]).norm();
                if d <= r_c {
                    best[m] = best[m].min(d.max(best[k]));
                }
            }
        }
    }
    best
}

/// UAVs whose bottleneck to the sink would grow beyond what the move may allow: r_plan for one
/// connected within the margin, its bottleneck now for one connected only beyond it (it may
/// not drift any farther out while it is brought back in), r_c in any case. Nothing is asked of
/// a UAV with no path now.
fn lost(
    world: &World,
    positions: &[Vec2],
    before: &[f64],
    commands: &[Command],
    sink: usize,
) -> Vec<usize> {
    let r_plan = world.scenario.r_plan();
    let moved = world.step(positions, commands, sink);
    let after = bottlenecks(world, &moved.positions, sink);
    (0..positions.len())
        .filter(|&i| before[i].is_finite() && after[i] > before[i].max(r_plan))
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
    // Out of the no-fly zones before the repair, which only ever slows a UAV along its path and
    // so keeps every path outside.
    let (wanted, zones) = zones::keep_out(world, positions, &wanted, sink);
    let mut rank = vec![Rank::Free; positions.len()];
    for r in &recovering {
        rank[r.uav] = match r.kind {
            recovery::RecoveryKind::Disconnected => Rank::Held,
            recovery::RecoveryKind::BeyondMargin => Rank::Spared,
        };
    }
    for z in &zones.inside {
        rank[z.uav] = rank[z.uav].max(Rank::Spared);
    }
    let (out, mut report) = protect_ranked(world, positions, &wanted, sink, &rank);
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
    protect_ranked(
        world,
        positions,
        commands,
        sink,
        &vec![Rank::Free; positions.len()],
    )
}

/// How readily the repair slows a UAV.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Rank {
    /// Any UAV the repair needs.
    Free,
    /// A UAV flying back inside the margin: slowed only when its own move would cut it off, or
    /// when slowing every free UAV was not enough (else a policy pushing its neighbours outward
    /// would keep it at the edge of r_c, where the smallest error breaks its link).
    Spared,
    /// A lost UAV: never slowed (its move cannot cut a connected UAV off).
    Held,
}

/// [`protect`], slowing UAVs by their [`Rank`].
fn protect_ranked(
    world: &World,
    positions: &[Vec2],
    commands: &[Command],
    sink: usize,
    rank: &[Rank],
) -> (Vec<Command>, ShieldReport) {
    let r_c = world.scenario.r_c;
    let before = bottlenecks(world, positions, sink);
    let mut out = commands.to_vec();
    let mut report = ShieldReport::default();
    let mut lost_now = lost(world, positions, &before, &out, sink);
    if lost_now.is_empty() {
        return (out, report);
    }
    let count_slowed = |trial: &[Command]| {
        trial
            .iter()
            .zip(commands)
            .filter(|(t, c)| t.speed < c.speed)
            .count()
    };
    let graph = radio_graph(positions, r_c);
    for _ in 0..PER_UAV_ROUNDS {
        if crate::model::cancel::requested() {
            // The job is being cancelled: hovering is safe and the answer is discarded anyway.
            return (vec![Command::HOVER; out.len()], report);
        }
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
        targets.sort_unstable();
        targets.dedup();
        for i in targets {
            if rank[i] == Rank::Free || (rank[i] == Rank::Spared && lost_now.contains(&i)) {
                out[i].speed *= 0.5;
            }
        }
        lost_now = lost(world, positions, &before, &out, sink);
        if lost_now.is_empty() {
            report.slowed = count_slowed(&out);
            return (out, report);
        }
    }
    report.global = true;
    // Scale the free UAVs, then the spared ones too; at worst both hover.
    'scaling: for upto in [Rank::Free, Rank::Spared] {
        let mut scale = 0.5;
        for _ in 0..8 {
            if crate::model::cancel::requested() {
                break 'scaling;
            }
            let trial: Vec<Command> = out
                .iter()
                .zip(rank)
                .map(|(c, &r)| Command {
                    speed: if r <= upto { c.speed * scale } else { c.speed },
                    ..*c
                })
                .collect();
            if lost(world, positions, &before, &trial, sink).is_empty() {
                report.slowed = count_slowed(&trial);
                return (trial, report);
            }
            scale *= 0.5;
        }
    }
    // Hovering moves nobody connected, so nobody is lost.
    let last: Vec<Command> = out
        .iter()
        .zip(rank)
        // Speed zero with the heading kept: a repair only ever lowers speeds.
        .map(|(c, &r)| {
            if r == Rank::Held {
                *c
            } else {
                Command { speed: 0.0, ..*c }
            }
        })
        .collect();
    report.slowed = count_slowed(&last);
    (last, report)
}
