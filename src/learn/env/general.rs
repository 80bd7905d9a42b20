//! The general swarm policy's view of the swarm: what one small network, shared by every UAV,
//! reads about its UAV, and what it answers.
//!
//! The policy is applied to each UAV separately (one row of a batch per UAV), so one policy file
//! serves any swarm size and any area: every input is local to the UAV and scale-free (lengths
//! in units of the distance flown in a period, r_s or r_c; interest relative to the field's
//! peak), and the swarm enters only through the UAV's radio neighbours and its place in the
//! spanning tree toward the sink. Permuting the UAVs permutes the rows and nothing else.
//!
//! Per UAV i, [`FEATURES`] numbers (`step = tau v_max`, `r_plan = r_c - link_margin`):
//!
//! | # | feature |
//! |---|---|
//! | 0-1 | offset to the interest-weighted centroid of its Voronoi cell, / step, length clipped to 4 |
//! | 2 | its cell's interest mass / the mean cell mass, clipped to 4 |
//! | 3 | delta(p_i) / delta_max |
//! | 4-5 | grad delta(p_i) r_s / delta_max, each clipped to +-4 |
//! | 6 | radio neighbours (d <= r_c) / 8, clipped to 3 |
//! | 7-8 | mean offset to the radio neighbours / r_c |
//! | 9-10 | link stress: sum over neighbours of w_ij times the unit vector to j, `w_ij = clamp((d_ij - (r_plan - step)) / step, 0, 1)` (links about to leave the margin pull) |
//! | 11 | the largest w_ij |
//! | 12-13 | offset to its parent in the sink's minimum spanning tree / r_c (0 for the sink and for UAVs cut off) |
//! | 14 | the parent link's stress, `clamp((d - (r_plan - step)) / step, 0, 2)` |
//! | 15 | depth in the tree / 10, clipped to 3 (3 when cut off) |
//! | 16 | 1 for the sink |
//! | 17 | 1 when in the sink's component |
//! | 18 | children in the tree / 4, clipped to 3 |
//! | 19-20 | offset to the nearest other UAV / r_s, length clipped to 3 |
//! | 21-24 | message passing, one round: the mean over radio neighbours of their features 0-1 and 9-10 |
//! | 25 | nearness of the nearest no-fly zone: `clamp(1 - gap / (4 step), 0, 1)`, gap the distance from the UAV to the zone's edge (1 on or inside it, 0 four periods' flight away or with no zones) |
//! | 26-27 | unit vector toward that zone's centre, times feature 25 |
//!
//! Policies of encoding `general-v1` read features 0-24 only ([`FEATURES_V1`]); the zone
//! features were added after them, so a v1 network is given the first 25 columns.
//!
//! On a belief (a world whose scenario does not know its field, [`crate::model::belief`]), a UAV
//! whose cell holds less than [`IDLE_MASS_ON_BELIEF`] of the average is idle, and features 0-2
//! describe instead the cell convex pulls it toward ([`idle_targets`]): the nearest cell holding
//! more than the average, at the average mass. A swarm packed at its start on a belief is mostly
//! idle, and without this its UAVs see no cell to fly to. Known fields are encoded as before.
//!
//! The answer is a velocity in units of v_max, two numbers in (-1, 1) (a tanh head), its length
//! clipped to 1 ([`decode`]); the expert's command becomes the training target by [`target`].

use crate::learn::finetune::SwarmTransition;
use crate::model::belief::{EpisodeBelief, FieldKnowledge};
use crate::model::connectivity::{spanning_tree, TreeKind};
use crate::model::field::Vec2;
use crate::model::metrics::{idle_targets, CoverageMetrics, IDLE_MASS_ON_BELIEF};
use crate::model::swarm::Command;
use crate::model::SwarmState;
use crate::model::World;

/// Inputs per UAV.
pub const FEATURES: usize = 28;
/// Inputs per UAV of a `general-v1` policy (no zone features): the first columns of [`encode`].
pub const FEATURES_V1: usize = 25;
/// How far a no-fly zone is felt (feature 25), in periods' flight from its edge.
pub const ZONE_RANGE_STEPS: f64 = 4.0;
/// Outputs per UAV: the velocity (x, y) / v_max.
pub const OUTPUTS: usize = 2;

/// The features of every UAV of `state` in `world`, `[N, FEATURES]` row-major.
pub fn encode(world: &World, state: &SwarmState) -> Vec<f32> {
    let s = &world.scenario;
    let p = &state.positions;
    let n = p.len();
    let step = (s.tau * s.v_max).max(1e-9);
    let r_plan = s.r_plan();
    let delta_max = world.grid.max_density().max(1e-12);
    let cells = world.grid.cell_centroids_and_masses(p);
    let mean_mass = (cells.iter().map(|c| c.1).sum::<f64>() / n.max(1) as f64).max(1e-12);
    // On a belief, an idle UAV's cell is the one convex pulls it toward (module docs).
    let mut idle = vec![None; n];
    if s.field_knowledge != FieldKnowledge::Known {
        for (i, target) in idle_targets(p, &cells, IDLE_MASS_ON_BELIEF * mean_mass, mean_mass) {
            idle[i] = Some(target);
        }
    }
    let tree = spanning_tree(p, s.r_c, state.sink, TreeKind::MinSpanning);
    let mut children = vec![0usize; n];
    for q in tree.parent.iter().flatten() {
        children[*q] += 1;
    }
    let depth: Vec<Option<usize>> = (0..n)
        .map(|i| {
            if i == state.sink {
                return Some(0);
            }
            let mut k = i;
            let mut d = 0;
            while let Some(q) = tree.parent[k] {
                d += 1;
                k = q;
                if d > n {
                    return None;
                }
            }
            (k == state.sink && d > 0).then_some(d)
        })
        .collect();
    let stress = |d: f64| ((d - (r_plan - step)) / step).clamp(0.0, 1.0);
    let mut out = vec![0.0f32; n * FEATURES];
    let mut neighbours: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut nearest = vec![(f64::INFINITY, Vec2::zeros()); n];
    let r_c2 = s.r_c * s.r_c;
    for i in 0..n {
        for j in i + 1..n {
            let d = p[j] - p[i];
            let d2 = d.norm_squared();
            if d2 < nearest[i].0 {
                nearest[i] = (d2, d);
            }
            if d2 < nearest[j].0 {
                nearest[j] = (d2, -d);
            }
            if d2 <= r_c2 {
                neighbours[i].push(j);
                neighbours[j].push(i);
            }
        }
    }
    for i in 0..n {
        let row = &mut out[i * FEATURES..(i + 1) * FEATURES];
        let (centroid, mass) = match idle[i] {
            Some(target) => (Some(target), mean_mass),
            None => cells[i],
        };
        let c = clip_len(centroid.map_or(Vec2::zeros(), |c| (c - p[i]) / step), 4.0);
        row[0] = c.x as f32;
        row[1] = c.y as f32;
        row[2] = (mass / mean_mass).min(4.0) as f32;
        row[3] = (s.field.value(p[i]) / delta_max) as f32;
        let g = s.field.gradient(p[i]) * (s.r_s / delta_max);
        row[4] = g.x.clamp(-4.0, 4.0) as f32;
        row[5] = g.y.clamp(-4.0, 4.0) as f32;
        let nb = &neighbours[i];
        row[6] = (nb.len() as f64 / 8.0).min(3.0) as f32;
        if !nb.is_empty() {
            let mean = nb.iter().map(|&j| p[j] - p[i]).sum::<Vec2>() / nb.len() as f64;
            row[7] = (mean.x / s.r_c) as f32;
            row[8] = (mean.y / s.r_c) as f32;
        }
        let (mut pull, mut worst) = (Vec2::zeros(), 0.0f64);
        for &j in nb {
            let d = p[j] - p[i];
            let len = d.norm();
            if len > 1e-9 {
                let w = stress(len);
                pull += d * (w / len);
                worst = worst.max(w);
            }
        }
        row[9] = pull.x as f32;
        row[10] = pull.y as f32;
        row[11] = worst as f32;
        if let Some(q) = tree.parent[i] {
            let d = p[q] - p[i];
            row[12] = (d.x / s.r_c) as f32;
            row[13] = (d.y / s.r_c) as f32;
            row[14] = ((d.norm() - (r_plan - step)) / step).clamp(0.0, 2.0) as f32;
        }
        row[15] = depth[i].map_or(3.0, |d| (d as f64 / 10.0).min(3.0)) as f32;
        row[16] = (i == state.sink) as u8 as f32;
        row[17] = depth[i].is_some() as u8 as f32;
        row[18] = (children[i] as f64 / 4.0).min(3.0) as f32;
        if nearest[i].0.is_finite() {
            let o = clip_len(nearest[i].1 / s.r_s, 3.0);
            row[19] = o.x as f32;
            row[20] = o.y as f32;
        }
        if let Some((near, dir)) = zone_nearness(s, p[i], step) {
            row[25] = near as f32;
            row[26] = (dir.x * near) as f32;
            row[27] = (dir.y * near) as f32;
        }
    }
    // One round of message passing: the neighbours' centroid offsets and link stress.
    for i in 0..n {
        let nb = &neighbours[i];
        if nb.is_empty() {
            continue;
        }
        let mut sum = [0.0f32; 4];
        for &j in nb {
            let r = &out[j * FEATURES..];
            for (k, f) in [0, 1, 9, 10].into_iter().enumerate() {
                sum[k] += r[f];
            }
        }
        for (k, v) in sum.into_iter().enumerate() {
            out[i * FEATURES + 21 + k] = v / nb.len() as f32;
        }
    }
    out
}

/// Features 25-27 of a UAV at `p`: the nearness of the no-fly zone whose edge is closest and the
/// unit vector toward its centre; `None` when no zone is within [`ZONE_RANGE_STEPS`] periods.
fn zone_nearness(s: &crate::model::scenario::Scenario, p: Vec2, step: f64) -> Option<(f64, Vec2)> {
    let range = ZONE_RANGE_STEPS * step;
    let (gap, z) = s
        .no_fly_zones
        .iter()
        .map(|z| ((p - Vec2::new(z.x, z.y)).norm() - z.radius, z))
        .min_by(|a, b| a.0.total_cmp(&b.0))?;
    let near = (1.0 - gap / range).clamp(0.0, 1.0);
    if near <= 0.0 {
        return None;
    }
    let d = Vec2::new(z.x, z.y) - p;
    let len = d.norm();
    Some((near, if len > 1e-9 { d / len } else { Vec2::zeros() }))
}

fn clip_len(v: Vec2, max: f64) -> Vec2 {
    let len = v.norm();
    if len > max {
        v * (max / len)
    } else {
        v
    }
}

/// The commands of the network's outputs (`[N, OUTPUTS]`): a velocity in units of v_max, its
/// length clipped to 1. Non-finite outputs hover.
pub fn decode(out: &[f32], v_max: f64) -> Vec<Command> {
    decode_with_deadband(out, v_max, 0.0)
}

/// [`decode`], and an output shorter than `deadband` (units of v_max) hovers: where the expert
/// has converged it commands nothing, and a network's small residual answer there costs energy
/// without moving the swarm anywhere in particular.
pub fn decode_with_deadband(out: &[f32], v_max: f64, deadband: f64) -> Vec<Command> {
    let floor = deadband.max(1e-6);
    out.chunks_exact(OUTPUTS)
        .map(|a| {
            let v = Vec2::new(a[0] as f64, a[1] as f64);
            let len = v.norm();
            if !len.is_finite() || len < floor {
                return Command::HOVER;
            }
            Command::toward(v * v_max, 1.0, v_max)
        })
        .collect()
}

/// The training target of a command: its velocity / v_max, the inverse of [`decode`].
pub fn target(c: &Command, v_max: f64) -> [f32; OUTPUTS] {
    let v = c.direction() * (c.speed / v_max).clamp(0.0, 1.0);
    [v.x as f32, v.y as f32]
}

/// Imitation data: per UAV and period, its features and the expert's target.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Demonstrations {
    /// `[len, FEATURES]` row-major.
    pub features: Vec<f32>,
    /// `[len, OUTPUTS]` row-major.
    pub targets: Vec<f32>,
}

impl Demonstrations {
    /// Number of (UAV, period) samples.
    pub fn len(&self) -> usize {
        self.targets.len() / OUTPUTS
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.targets.is_empty()
    }

    /// Append `state`'s features with the expert's commands as targets.
    pub fn record(&mut self, world: &World, state: &SwarmState, expert: &[Command]) {
        self.features.extend(encode(world, state));
        let v_max = world.scenario.v_max;
        for c in expert {
            self.targets.extend(target(c, v_max));
        }
    }
}

/// Fly one episode of `periods` periods from `start` with the commands of `fly`, recording at
/// every period the state's features and the commands of `expert` at that state. With `fly` the
/// expert itself this is behaviour cloning's data; with `fly` the learner it is a DAgger round's
/// (Ross et al. 2011): the expert labels the states the learner visits. Both are given the
/// world the learner plans on: `world` itself, or when its scenario does not know its field the
/// swarm's belief of it ([`EpisodeBelief`], updated from what the swarm senses every period);
/// an expert that should see the truth captures `world` (LPAC's way: the learner sees only its
/// belief). Returns the number of periods flown (fewer when cancelled).
pub fn demonstrate(
    world: &World,
    start: Vec<Vec2>,
    periods: u32,
    mut fly: impl FnMut(&World, &SwarmState, &[Command]) -> Vec<Command>,
    mut expert: impl FnMut(&World, &SwarmState) -> Vec<Command>,
    out: &mut Demonstrations,
) -> u32 {
    let mut state = SwarmState::at_start(world, start);
    let mut belief = EpisodeBelief::new(world, &state);
    for period in 0..periods {
        if crate::model::cancel::requested() {
            return period;
        }
        let believed = belief.as_ref().map(|b| b.planning_world(world));
        let seen = believed.as_ref().unwrap_or(world);
        let labels = expert(seen, &state);
        out.record(seen, &state, &labels);
        let commands = fly(seen, &state, &labels);
        let moved = world.step(&state.positions, &commands, state.sink);
        if let Some(b) = belief.as_mut() {
            b.observe(world, &state.positions, &moved.positions, &moved.sensed);
        }
        state.positions = moved.positions;
        state.sensed = moved.sensed;
    }
    periods
}

/// Weights of the fine-tuning reward ([`period_reward`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RewardWeights {
    /// On the energy per UAV in units of `tau e0 v_max` (a UAV at full speed costs 1).
    pub energy: f64,
    /// On the share of UAVs cut off from the sink.
    pub disconnect: f64,
}

/// The reward of one period, shared by every UAV and scale-free across N: the true
/// coverage_interest after the move, less `energy` times the mean energy per UAV over
/// `tau e0 v_max`, less `disconnect` times `1 - connected_fraction`.
pub fn period_reward(world: &World, m: &CoverageMetrics, n: usize, w: &RewardWeights) -> f64 {
    let s = &world.scenario;
    let unit = (s.tau * s.e0 * s.v_max).max(1e-12) * n.max(1) as f64;
    m.coverage_interest - w.energy * m.energy_j / unit - w.disconnect * (1.0 - m.connected_fraction)
}

/// Means over the periods of one flown episode.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FlownEpisode {
    /// Mean reward a period.
    pub reward: f64,
    /// Mean coverage_interest.
    pub coverage: f64,
}

/// Fly one episode of `periods` periods from `start`, `fly` choosing every UAV's command from
/// the state and its features (`[N, FEATURES]`), and append each period as a whole-swarm
/// transition: the features, the commands flown as actions ([`target`] of each), the reward of
/// [`period_reward`] after the move, and the next features.
pub fn fly_transitions(
    world: &World,
    start: Vec<Vec2>,
    periods: u32,
    mut fly: impl FnMut(&SwarmState, &[f32]) -> Vec<Command>,
    weights: &RewardWeights,
    out: &mut Vec<SwarmTransition>,
) -> FlownEpisode {
    let v_max = world.scenario.v_max;
    let mut state = SwarmState::at_start(world, start);
    let n = state.positions.len();
    let mut x = encode(world, &state);
    let mut ep = FlownEpisode::default();
    let mut flown = 0u32;
    for _ in 0..periods {
        if crate::model::cancel::requested() {
            break;
        }
        let commands = fly(&state, &x);
        let moved = world.step(&state.positions, &commands, state.sink);
        let m = world
            .assess(&moved, state.sink, true)
            .metrics
            .expect("asked for metrics");
        let reward = period_reward(world, &m, n, weights);
        state.positions = moved.positions;
        state.sensed = moved.sensed;
        let next = encode(world, &state);
        out.push(SwarmTransition {
            obs: std::mem::replace(&mut x, next.clone()),
            act: commands.iter().flat_map(|c| target(c, v_max)).collect(),
            reward: reward as f32,
            next_obs: next,
        });
        ep.reward += reward;
        ep.coverage += m.coverage_interest;
        flown += 1;
    }
    ep.reward /= flown.max(1) as f64;
    ep.coverage /= flown.max(1) as f64;
    ep
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::scenario::Scenario;
    use std::f64::consts::PI;

    #[test]
    fn decode_inverts_target() {
        let v_max = 20.0;
        for (speed, heading) in [(0.0, 0.0), (5.0, 1.0), (20.0, 4.0), (12.5, 6.0)] {
            let c = Command { speed, heading };
            let t = target(&c, v_max);
            let back = decode(&t, v_max)[0];
            assert!((back.speed - speed).abs() < 1e-4, "{back:?} vs {c:?}");
            if speed > 0.0 {
                let dh = (back.heading - heading + PI).rem_euclid(2.0 * PI) - PI;
                assert!(dh.abs() < 1e-5, "{back:?} vs {c:?}");
            }
        }
        // Longer than 1: clipped to full speed.
        assert_eq!(decode(&[3.0, 4.0], v_max)[0].speed, v_max);
    }

    #[test]
    fn features_are_permutation_equivariant_and_hand_checked() {
        let world = World::new(Scenario::embedded_default());
        let s = &world.scenario;
        // Sink at the hub, UAV 1 150 m east (a link 150 m long: r_plan 150, so stress
        // (150 - 130) / 20 = 1), UAV 2 100 m north of the sink.
        let h = s.hub;
        let positions = vec![h, h + Vec2::new(150.0, 0.0), h + Vec2::new(0.0, 100.0)];
        let state = |positions: Vec<Vec2>, sink| SwarmState {
            ids: (0..positions.len()).map(|i| format!("u{i}")).collect(),
            sensed: positions.iter().map(|p| world.sensed_at(*p)).collect(),
            positions,
            sink,
        };
        assert_eq!(
            s.r_c - s.link_margin,
            150.0,
            "the hand values assume r_plan 150"
        );
        let f = encode(&world, &state(positions.clone(), 0));
        let row = |i: usize| &f[i * FEATURES..(i + 1) * FEATURES];
        // UAV 1: one neighbour (the sink, 150 m west), stress 1 pulling west, parent the sink.
        assert_eq!(row(1)[6], 1.0 / 8.0);
        assert!((row(1)[9] + 1.0).abs() < 1e-6 && row(1)[10].abs() < 1e-6);
        assert_eq!(row(1)[11], 1.0);
        assert!((row(1)[12] + 150.0 / 160.0).abs() < 1e-6);
        assert_eq!((row(1)[15], row(1)[16], row(1)[17]), (0.1, 0.0, 1.0));
        // The sink: two children, no parent; UAV 2 (100 m, inside r_plan - step) no stress.
        assert_eq!((row(0)[16], row(0)[18], row(0)[12]), (1.0, 0.5, 0.0));
        assert_eq!(row(2)[11], 0.0);
        // Nearest other UAV of UAV 2: the sink, 100 m south = 1.25 r_s.
        assert!((row(2)[20] + 1.25).abs() < 1e-6);
        // Swap UAVs 1 and 2: the rows swap, nothing else changes.
        let g = encode(
            &world,
            &state(vec![positions[0], positions[2], positions[1]], 0),
        );
        assert_eq!(&g[FEATURES..2 * FEATURES], row(2));
        assert_eq!(&g[2 * FEATURES..], row(1));
        assert_eq!(&g[..FEATURES], row(0));
    }

    #[test]
    fn the_nearest_zone_is_felt_by_hand_values_and_none_is_zero() {
        use crate::model::scenario::NoFlyZone;
        let mut world = World::new(Scenario::embedded_default());
        let h = world.scenario.hub;
        let step = world.scenario.tau * world.scenario.v_max;
        assert_eq!(step, 20.0, "the hand values assume a 20 m step");
        // UAV 0 at the hub, 60 m from the edge of a zone of radius 40 centred 100 m east:
        // nearness 1 - 60 / 80 = 0.25, toward +x. UAV 1 inside the zone: 1, toward its centre
        // (10 m north of it: -y). UAV 2 500 m west: beyond four periods of every zone.
        let positions = vec![h, h + Vec2::new(100.0, 10.0), h + Vec2::new(-500.0, 0.0)];
        let state = |world: &World| SwarmState {
            ids: (0..3).map(|i| format!("u{i}")).collect(),
            sensed: positions.iter().map(|p| world.sensed_at(*p)).collect(),
            positions: positions.clone(),
            sink: 0,
        };
        let without = encode(&world, &state(&world));
        world.scenario.no_fly_zones = vec![
            NoFlyZone {
                x: h.x + 100.0,
                y: h.y,
                radius: 40.0,
            },
            NoFlyZone {
                x: h.x + 300.0,
                y: h.y,
                radius: 10.0,
            },
        ];
        let with = encode(&world, &state(&world));
        let z = |f: &[f32], i: usize| f[i * FEATURES + 25..(i + 1) * FEATURES].to_vec();
        for i in 0..3 {
            assert_eq!(z(&without, i), [0.0, 0.0, 0.0], "no zones: UAV {i}");
        }
        let close = |a: Vec<f32>, b: [f32; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6);
        assert!(close(z(&with, 0), [0.25, 0.25, 0.0]), "{:?}", z(&with, 0));
        assert!(close(z(&with, 1), [1.0, 0.0, -1.0]), "{:?}", z(&with, 1));
        assert_eq!(z(&with, 2), [0.0, 0.0, 0.0]);
        // The first 25 features (what a v1 policy reads) do not see zones.
        for i in 0..3 {
            assert_eq!(
                &with[i * FEATURES..i * FEATURES + FEATURES_V1],
                &without[i * FEATURES..i * FEATURES + FEATURES_V1]
            );
        }
    }

    #[test]
    fn a_deadband_hovers_short_outputs_only() {
        let c = decode_with_deadband(&[0.03, 0.04, 0.3, 0.4], 20.0, 0.1);
        assert_eq!(c[0], Command::HOVER);
        assert!((c[1].speed - 10.0).abs() < 1e-5, "{:?}", c[1]);
        assert!((decode(&[0.03, 0.04], 20.0)[0].speed - 1.0).abs() < 1e-6);
    }

    #[test]
    fn on_a_belief_an_idle_uav_sees_the_cell_convex_pulls_it_toward() {
        use crate::model::belief::FieldKnowledge;
        use crate::model::metrics::CoverageGrid;
        // A 400 m square whose only interest is a patch at its east edge; UAV 1 east of the
        // sink owns it all, UAV 2 west of the sink owns empty ground.
        let text = r#"{
            "area": {"width": 400, "height": 400},
            "start": {"positions": [{"x": 200, "y": 200}, {"x": 260, "y": 200}, {"x": 150, "y": 200}]},
            "field": [{"x": 380, "y": 200, "sigma": 30, "beta": 1}]
        }"#;
        let mut s = Scenario::from_json(text, "east").expect("valid");
        let (gx, _) = crate::model::metrics::grid_dims(&s.area, s.cell);
        let patch = |world: &World| -> Vec<f64> {
            (0..world.grid.density().len())
                .map(|i| {
                    let c = world.grid.centre(i % gx, i / gx);
                    (c.x > 340.0 && (c.y - 200.0).abs() < 40.0) as u8 as f64
                })
                .collect()
        };
        let mut rows = Vec::new();
        for knowledge in [FieldKnowledge::Known, FieldKnowledge::Sensed] {
            s.field_knowledge = knowledge;
            let mut world = World::new(s.clone());
            world.grid = CoverageGrid::from_density(&s.area, s.cell, patch(&world));
            let state = SwarmState::at_start(&world, s.start.clone());
            rows.push(encode(&world, &state));
        }
        let (known, belief) = (&rows[0], &rows[1]);
        let step = s.tau * s.v_max;
        let f = |x: &[f32], i: usize, k: usize| x[i * FEATURES + k];
        // Known field: UAV 2's cell is empty (no centroid, no mass).
        assert_eq!(
            (f(known, 2, 0), f(known, 2, 1), f(known, 2, 2)),
            (0.0, 0.0, 0.0)
        );
        // On a belief: it sees UAV 1's cell (the patch's centroid near x = 360..400, so more
        // than 4 steps east: clipped to 4) at the average mass.
        assert!(step * 4.0 < 340.0 - 150.0, "the offset is clipped");
        assert!((f(belief, 2, 0) - 4.0).abs() < 1e-3, "{}", f(belief, 2, 0));
        assert!(f(belief, 2, 1).abs() < 0.1);
        assert_eq!(f(belief, 2, 2), 1.0);
        // UAV 1 is not idle: its own features are the same in both (its message-passing ones,
        // 21-24, read its idle neighbours').
        assert_eq!(
            &known[FEATURES..FEATURES + 21],
            &belief[FEATURES..FEATURES + 21]
        );
    }

    #[test]
    fn a_hovering_swarm_s_transitions_pay_its_coverage_and_nothing_for_energy() {
        // Hovering: no energy, the start ring stays connected, so the reward is the start's
        // coverage_interest, computed here by the grid directly; the actions are zero and the
        // next features are the features (nothing moved).
        let world = World::new(Scenario::embedded_default());
        let s = &world.scenario;
        let cov = world.grid.coverage(&s.start, s.r_s).coverage_interest;
        let w = RewardWeights {
            energy: 0.5,
            disconnect: 2.0,
        };
        let mut out = Vec::new();
        let hover = |st: &SwarmState, _: &[f32]| vec![Command::HOVER; st.positions.len()];
        let ep = fly_transitions(&world, s.start.clone(), 3, hover, &w, &mut out);
        assert_eq!(out.len(), 3);
        for t in &out {
            assert!(
                (t.reward as f64 - cov).abs() < 1e-6,
                "{} vs {cov}",
                t.reward
            );
            assert!(t.act.iter().all(|&a| a == 0.0));
            assert_eq!(t.obs, t.next_obs);
            assert_eq!(t.obs.len(), s.start.len() * FEATURES);
        }
        assert!((ep.coverage - cov).abs() < 1e-12);
        // Every UAV at full speed for a period costs `energy` (1 per UAV in units of
        // tau e0 v_max), a swarm half cut off costs half of `disconnect`.
        let n = 4;
        let m = CoverageMetrics {
            coverage_interest: 0.5,
            coverage_area: 0.0,
            connected_fraction: 0.5,
            lloyd_cost: 0.0,
            energy_j: n as f64 * s.tau * s.e0 * s.v_max,
            collisions: 0.0,
        };
        assert!((period_reward(&world, &m, n, &w) - (0.5 - 0.5 - 1.0)).abs() < 1e-12);
    }
}
