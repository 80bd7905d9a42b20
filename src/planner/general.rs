//! The general swarm policy as a planner: one small network shared by every UAV
//! ([`crate::learn::env::general`] says what it reads and answers), so one policy file plans for
//! any swarm size and any area. It is trained by imitation of the convex planner (behaviour
//! cloning, then DAgger rounds on the states it flies into; `skycover train-general`), and flies
//! through the connectivity shield ([`crate::model::shield`]), as in training.

use super::convex::link_bounds;
use super::{sanitize, Plan, PlanError, Planner};
use crate::learn::checkpoint::decode_policy;
use crate::learn::env::general::{decode_with_deadband, encode, FEATURES, FEATURES_V1, OUTPUTS};
use crate::learn::nn::{Mlp, Workspace};
use crate::model::belief::FieldKnowledge;
use crate::model::connectivity::{spanning_tree, TreeKind};
use crate::model::field::Vec2;
use crate::model::generate::{generate, GenerateOptions};
use crate::model::scenario::{Scenario, StartFile};
use crate::model::swarm::Command;
use crate::model::SwarmState;
use crate::model::World;
use std::collections::BTreeMap;

/// Policy-file metadata key of the per-UAV encoding, and its value for this version.
pub const ENCODING_KEY: &str = "encoding";
/// See [`ENCODING_KEY`].
pub const ENCODING: &str = "general-v2: per UAV 28 local scale-free features (learn::env::general, with the nearest no-fly zone), one network shared by every UAV; action per UAV velocity / v_max";
/// The encoding of policies trained before the zone features: they read the first
/// [`FEATURES_V1`] features and are still loaded.
pub const ENCODING_V1: &str = "general-v1: per UAV 25 local scale-free features (learn::env::general), one network shared by every UAV; action per UAV velocity / v_max";
/// Policy-file metadata key of the deadband (units of v_max): an output shorter than it hovers
/// ([`decode_with_deadband`]). Absent: none.
pub const DEADBAND_KEY: &str = "serve.deadband";

/// The bundled general policy (file stem, safetensors bytes), reproduced by
/// `scripts/train-general-policy.sh`.
pub const BUNDLED_GENERAL: (&str, &[u8]) = (
    "general",
    include_bytes!("../../policies/general.safetensors"),
);

/// The bundled general policy trained to fly on the swarm's belief of a field it is not told
/// (`skycover train-general --field-knowledge sensed`; `scripts/train-general-policy.sh`):
/// `ddpg:general` plans with it when the scenario does not know its field.
pub const BUNDLED_GENERAL_BLIND: (&str, &[u8]) = (
    "general-blind",
    include_bytes!("../../policies/general-blind.safetensors"),
);

/// A loaded general policy.
#[derive(Debug, Clone)]
pub struct GeneralPolicy {
    name: String,
    actor: Mlp,
    metadata: BTreeMap<String, String>,
    /// Outputs shorter than this hover (units of v_max; [`DEADBAND_KEY`]).
    deadband: f64,
    /// The actor (and its metadata) that plans on a belief instead, when there is one
    /// ([`GeneralPolicy::with_blind`]).
    blind: Option<(Mlp, BTreeMap<String, String>)>,
}

/// The features a network of `in_dim` inputs reads: all of `x` (`[n, FEATURES]`), or for a
/// `general-v1` network the first [`FEATURES_V1`] columns of each row.
fn columns_for(x: &[f32], n: usize, in_dim: usize) -> std::borrow::Cow<'_, [f32]> {
    if in_dim == FEATURES {
        return std::borrow::Cow::Borrowed(x);
    }
    let mut out = Vec::with_capacity(n * in_dim);
    for row in x.chunks_exact(FEATURES) {
        out.extend_from_slice(&row[..in_dim]);
    }
    std::borrow::Cow::Owned(out)
}

/// The deadband a policy's metadata asks for (0 when absent).
fn deadband_of(metadata: &BTreeMap<String, String>) -> Result<f64, String> {
    match metadata.get(DEADBAND_KEY) {
        None => Ok(0.0),
        Some(v) => match v.parse::<f64>() {
            Ok(d) if d.is_finite() && (0.0..1.0).contains(&d) => Ok(d),
            _ => Err(format!(
                "policy metadata {DEADBAND_KEY} is {v:?}: expected a number in [0, 1)"
            )),
        },
    }
}

impl GeneralPolicy {
    /// Load a policy from the bytes of a policy file; `name` is how clients select it.
    pub fn from_bytes(name: &str, bytes: &[u8]) -> Result<Self, String> {
        let (actor, metadata) =
            decode_policy(bytes).map_err(|e| format!("not a skycover policy file: {e}"))?;
        Self::from_actor(name, actor, metadata)
    }

    /// A policy of a trained actor and its metadata (checked like a file's).
    pub fn from_actor(
        name: &str,
        actor: Mlp,
        metadata: BTreeMap<String, String>,
    ) -> Result<Self, String> {
        let features = match metadata.get(ENCODING_KEY) {
            Some(e) if e == ENCODING => FEATURES,
            Some(e) if e == ENCODING_V1 => FEATURES_V1,
            Some(e) => {
                return Err(format!(
                    "policy uses encoding {e:?}; the general policy reads {ENCODING:?} (or the older {ENCODING_V1:?})"
                ))
            }
            None => return Err(format!("policy metadata lacks {ENCODING_KEY}")),
        };
        if actor.in_dim() != features || actor.out_dim() != OUTPUTS {
            return Err(format!(
                "general policy has an actor of {} inputs and {} outputs (its encoding expects {features} and {OUTPUTS})",
                actor.in_dim(),
                actor.out_dim()
            ));
        }
        let deadband = deadband_of(&metadata)?;
        Ok(GeneralPolicy {
            name: name.to_string(),
            actor,
            metadata,
            deadband,
            blind: None,
        })
    }

    /// This policy, planning with `blind`'s network instead whenever the world's scenario does
    /// not know its field (the planner is then given the swarm's belief): one name, one policy
    /// to the user, trained for each case.
    pub fn with_blind(mut self, blind: GeneralPolicy) -> Self {
        self.blind = Some((blind.actor, blind.metadata));
        self
    }

    /// This policy with `other`'s network for beliefs, when it has none of its own (a file that
    /// replaces the bundled general policy keeps the bundled network for beliefs).
    pub fn keeping_blind_of(mut self, other: &GeneralPolicy) -> Self {
        if self.blind.is_none() {
            self.blind = other.blind.clone();
        }
        self
    }

    /// The metadata of the network that plans on a belief, when it is not this policy's own.
    pub fn blind_metadata(&self) -> Option<&BTreeMap<String, String>> {
        self.blind.as_ref().map(|(_, m)| m)
    }

    /// The network that plans in `world`, and its deadband.
    fn actor_for(&self, world: &World) -> (&Mlp, f64) {
        match &self.blind {
            Some((actor, meta)) if world.scenario.field_knowledge != FieldKnowledge::Known => {
                (actor, deadband_of(meta).unwrap_or(0.0))
            }
            _ => (&self.actor, self.deadband),
        }
    }

    /// The network's outputs (`[N, OUTPUTS]`) in `world` at `state`, and the deadband to decode
    /// them with.
    fn outputs(&self, world: &World, state: &SwarmState) -> (Vec<f32>, f64) {
        let n = state.positions.len();
        let x = encode(world, state);
        let (actor, deadband) = self.actor_for(world);
        let mut ws = Workspace::new();
        let y = actor
            .forward(&columns_for(&x, n, actor.in_dim()), n, &mut ws)
            .to_vec();
        (y, deadband)
    }

    /// Whether a policy file holds a general policy (rather than a fixed-N one).
    pub fn is_general(metadata: &BTreeMap<String, String>) -> bool {
        matches!(metadata.get(ENCODING_KEY).map(String::as_str), Some(e) if e == ENCODING || e == ENCODING_V1)
    }

    /// The policy file's metadata (how it was trained).
    pub fn metadata(&self) -> &BTreeMap<String, String> {
        &self.metadata
    }

    /// The network's own commands, before the shield: each UAV's row through the shared
    /// actor; the sink hovers unless it may move.
    pub fn raw_commands(&self, world: &World, state: &SwarmState) -> Vec<Command> {
        let n = state.positions.len();
        if n == 0 {
            return Vec::new();
        }
        let (y, deadband) = self.outputs(world, state);
        raw_commands_with(world, state, &y, deadband)
    }
}

/// The commands of the network's outputs `y` (`[N, OUTPUTS]`): decoded, sanitised, the sink
/// hovering unless it may move.
pub fn raw_commands_of(world: &World, state: &SwarmState, y: &[f32]) -> Vec<Command> {
    raw_commands_with(world, state, y, 0.0)
}

/// [`raw_commands_of`] with a deadband ([`decode_with_deadband`]).
pub fn raw_commands_with(
    world: &World,
    state: &SwarmState,
    y: &[f32],
    deadband: f64,
) -> Vec<Command> {
    let v_max = world.scenario.v_max;
    let mut commands: Vec<Command> = decode_with_deadband(y, v_max, deadband)
        .into_iter()
        .map(|c| sanitize(c, v_max))
        .collect();
    if !world.scenario.sink_moves && state.sink < commands.len() {
        commands[state.sink] = Command::HOVER;
    }
    commands
}

/// What the served policy flies for the network's outputs `y`: [`raw_commands_of`], projected
/// onto the link bounds ([`project_onto_tree`]), then through the shield. Training flies the
/// same (with exploration noise on `y`).
pub fn flown_commands(world: &World, state: &SwarmState, y: &[f32]) -> Vec<Command> {
    flown_commands_with(world, state, y, 0.0)
}

/// [`flown_commands`] with a deadband ([`decode_with_deadband`]).
pub fn flown_commands_with(
    world: &World,
    state: &SwarmState,
    y: &[f32],
    deadband: f64,
) -> Vec<Command> {
    let commands = raw_commands_with(world, state, y, deadband);
    let commands = project_onto_tree(world, &state.positions, &commands, state.sink);
    crate::model::shield::shield(world, &state.positions, &commands, state.sink).0
}

impl Planner for GeneralPolicy {
    fn name(&self) -> &str {
        &self.name
    }

    fn description(&self) -> String {
        format!(
            "general swarm policy: one network shared by every UAV, any N and any area, trained by imitation of {} on random fields (N {}), its moves projected onto convex's link bounds, then the connectivity shield",
            self.metadata
                .get("train.expert")
                .map(String::as_str)
                .unwrap_or("convex"),
            self.metadata
                .get("train.n_range")
                .map(String::as_str)
                .unwrap_or("?"),
        ) + if self.blind.is_some() {
            "; on a field it is not told, a second network trained on the swarm's belief"
        } else {
            ""
        }
    }

    fn work(&self, s: &Scenario, n: usize) -> Option<f64> {
        // The Voronoi pass, the pairwise features and the spanning tree, the network per UAV,
        // and the shield's checks (at worst 1 + 6 + 8 steps and Dijkstras).
        let (nx, ny) = crate::model::metrics::grid_dims(&s.area, s.cell);
        let step = n as f64 * (s.samples_per_period() * s.field.bases().len()) as f64;
        let checks = (1 + crate::model::shield::PER_UAV_ROUNDS + 8) as f64;
        Some(
            (2 * nx * ny + ny * n + 3 * n * n) as f64
                + (n * self.actor.macs_per_sample()) as f64 * super::MAC_UNITS
                + checks * (step + (n * n) as f64),
        )
    }

    fn recovers(&self) -> bool {
        true
    }

    fn work_is_bounded(&self) -> bool {
        // A forward pass of fixed size, and at worst the shield's 1 + 6 + 8 checks.
        true
    }

    fn policy(&self, _scenario: &Scenario, _n: usize) -> Option<String> {
        Some(self.name.clone())
    }

    fn plan(&self, world: &World, state: &SwarmState) -> Result<Plan, PlanError> {
        let n = state.positions.len();
        let commands = if n == 0 {
            Vec::new()
        } else {
            let (y, deadband) = self.outputs(world, state);
            flown_commands_with(world, state, &y, deadband)
        };
        Ok(Plan {
            commands,
            fallback: None,
        })
    }
}

/// Sweeps of [`project_onto_tree`] at most.
pub const PROJECTION_SWEEPS: usize = 200;

/// Share of the link margin (r_c - r_plan) that [`project_onto_tree`] keeps inside every link
/// bound. Links held exactly at r_plan look longer than it on half of all noisy reports, and
/// each such UAV is then steered back by the recovery (see [`crate::model::recovery`]) and
/// pushed out again by the policy: with 1 m of report noise that multiplied the energy by
/// 2.4-3.1 and cost 5-7% of the coverage on paper-n15/n20. Holding them 0.4 of the margin
/// inside (4 m of the default 10) removed most of it and moved coverage on exact reports by
/// at most 1%; 0.6 lost a UAV at 5 m of noise (docs/noise-robustness.md says how this was
/// chosen and measured).
pub const PROJECTION_SLACK: f64 = 0.4;

/// Move commanded displacements into the connectivity constraints the convex planner keeps:
/// every edge of the sink's minimum spanning tree at most its bound after the period
/// ([`super::convex::link_bounds`]: the planning radius, or for a longer edge its length less a
/// quarter of a period's flight) less [`PROJECTION_SLACK`] of the link margin (never below half
/// the bound), every move at most `tau v_max` and inside the area. It is a
/// projection by sweeps over the tree's edges, sink outward (position-based dynamics): an edge
/// too long is shortened by moving both ends toward each other (only the child when the parent
/// is the fixed sink), then every move is clipped to the speed limit and the area, until no
/// edge is more than a micrometre too long or [`PROJECTION_SWEEPS`] are done. UAVs cut off
/// from the sink keep their commands. It keeps most of a policy's intent where the shield,
/// which only slows UAVs, would stop them; the shield still checks the result.
pub fn project_onto_tree(
    world: &World,
    positions: &[Vec2],
    commands: &[Command],
    sink: usize,
) -> Vec<Command> {
    let s = &world.scenario;
    let n = positions.len();
    if n < 2 || sink >= n {
        return commands.to_vec();
    }
    let reach = s.tau * s.v_max * (1.0 - 1e-9);
    let tree = spanning_tree(positions, s.r_c, sink, TreeKind::MinSpanning);
    // Edges (child, parent) in breadth-first order from the sink.
    let mut children = vec![Vec::new(); n];
    for (c, p) in tree.parent.iter().enumerate() {
        if let Some(p) = p {
            children[*p].push(c);
        }
    }
    let mut edges = Vec::with_capacity(n);
    let mut queue = std::collections::VecDeque::from([sink]);
    while let Some(p) = queue.pop_front() {
        for &c in &children[p] {
            edges.push((c, p));
            queue.push_back(c);
        }
    }
    if edges.is_empty() {
        return commands.to_vec();
    }
    let slack = PROJECTION_SLACK * (s.r_c - s.r_plan()).max(0.0);
    let bounds: Vec<f64> = link_bounds(positions, &edges, s.r_c, s.r_plan(), 0.25 * reach)
        .into_iter()
        .map(|b| (b - slack).max(0.5 * b) * (1.0 - 1e-5))
        .collect();
    let fixed = |i: usize| i == sink && !s.sink_moves;
    let mut u: Vec<Vec2> = commands
        .iter()
        .enumerate()
        .map(|(i, c)| {
            if fixed(i) {
                Vec2::zeros()
            } else {
                c.direction() * (c.speed * s.tau)
            }
        })
        .collect();
    for _ in 0..PROJECTION_SWEEPS {
        let mut worst = 0.0f64;
        for (&(c, p), &b) in edges.iter().zip(&bounds) {
            let d = (positions[c] + u[c]) - (positions[p] + u[p]);
            let len = d.norm();
            if len > b {
                let fix = d * ((len - b) / len);
                if fixed(p) {
                    u[c] -= fix;
                } else {
                    u[c] -= fix * 0.5;
                    u[p] += fix * 0.5;
                }
                worst = worst.max(len - b);
            }
        }
        for (i, ui) in u.iter_mut().enumerate() {
            let len = ui.norm();
            if len > reach {
                *ui *= reach / len;
            }
            *ui = s.area.clamp(positions[i] + *ui) - positions[i];
        }
        if worst < 1e-6 {
            break;
        }
    }
    (0..n)
        .map(|i| {
            if fixed(i) || (i != sink && tree.parent[i].is_none()) {
                commands[i]
            } else {
                sanitize(Command::toward(u[i], s.tau, s.v_max), s.v_max)
            }
        })
        .collect()
}

/// A random scenario at the paper's density for `n` UAVs ([`GenerateOptions::at_paper_density`],
/// generator seed `seed`), `periods` long, the swarm starting on the paper's 10 m ring with every
/// UAV but the sink moved by up to `jitter_m`: what the general policy trains and is judged on.
pub fn random_world(n: usize, seed: u64, periods: u32) -> World {
    let opts = GenerateOptions {
        name: format!("random-n{n}-s{seed}"),
        ..GenerateOptions::at_paper_density(n, seed)
    };
    let mut file = generate(&opts);
    file.episode_length = Some(periods.max(1));
    file.start = Some(StartFile::Ring { radius: 10.0 });
    let scenario = Scenario::resolve(file, "random").expect("generated scenarios are valid");
    World::new(scenario)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::connectivity::reach;

    #[test]
    fn the_bundled_policy_plans_any_size_and_keeps_the_swarm_connected() {
        let (stem, bytes) = BUNDLED_GENERAL;
        let p = GeneralPolicy::from_bytes(stem, bytes).expect("the bundled policy loads");
        for n in [1, 2, 7, 33, 120] {
            let w = random_world(n, 5, 20);
            let s = &w.scenario;
            let mut state = SwarmState::at_start(&w, s.start.clone());
            for _ in 0..20 {
                let plan = p.plan(&w, &state).unwrap();
                assert_eq!(plan.commands.len(), n);
                for c in &plan.commands {
                    assert!(c.speed.is_finite() && (0.0..=s.v_max).contains(&c.speed));
                }
                let moved = w.step(&state.positions, &plan.commands, state.sink);
                state.positions = moved.positions;
                state.sensed = moved.sensed;
            }
            let r = reach(&state.positions, s.r_c, s.sink);
            assert!(r.iter().all(|r| r.connected), "N = {n}: the swarm broke");
        }
    }

    #[test]
    fn a_v1_policy_reads_the_first_25_features_and_a_mismatched_file_is_refused() {
        use crate::learn::checkpoint::decode_policy;
        use crate::learn::env::general::decode;
        use crate::learn::nn::OutputActivation;
        use crate::model::scenario::NoFlyZone;
        use rand::SeedableRng;
        // The bundled network for beliefs predates the zone features.
        let (stem, bytes) = BUNDLED_GENERAL_BLIND;
        let (actor, meta) = decode_policy(bytes).unwrap();
        assert_eq!(meta[ENCODING_KEY], ENCODING_V1);
        assert_eq!(actor.in_dim(), FEATURES_V1);
        let p = GeneralPolicy::from_bytes(stem, bytes).expect("a v1 file loads");
        let mut w = random_world(12, 9_700_001, 5);
        let h = w.scenario.hub;
        w.scenario.no_fly_zones = vec![NoFlyZone {
            x: h.x + 60.0,
            y: h.y,
            radius: 30.0,
        }];
        let st = SwarmState::at_start(&w, w.scenario.start.clone());
        // By hand: each row's first 25 features through the actor, decoded.
        let x = encode(&w, &st);
        let rows: Vec<f32> = x
            .chunks_exact(FEATURES)
            .flat_map(|r| r[..FEATURES_V1].to_vec())
            .collect();
        let mut ws = Workspace::new();
        let y = actor.forward(&rows, 12, &mut ws).to_vec();
        let mut want: Vec<Command> = decode(&y, w.scenario.v_max)
            .into_iter()
            .map(|c| sanitize(c, w.scenario.v_max))
            .collect();
        want[st.sink] = Command::HOVER;
        assert_eq!(p.raw_commands(&w, &st), want);
        // A v2 file must have 28 inputs; a v1 file 25.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let net = Mlp::new(
            &[FEATURES_V1, 8, OUTPUTS],
            OutputActivation::Tanh,
            1.0,
            &mut rng,
        );
        let v2 = BTreeMap::from([(ENCODING_KEY.to_string(), ENCODING.to_string())]);
        let e = GeneralPolicy::from_actor("x", net, v2.clone()).unwrap_err();
        assert!(e.contains("25 inputs") && e.contains("expects 28"), "{e}");
        // A deadband out of range is refused by name.
        let net = Mlp::new(
            &[FEATURES, 8, OUTPUTS],
            OutputActivation::Tanh,
            1.0,
            &mut rng,
        );
        let mut bad = v2;
        bad.insert(DEADBAND_KEY.into(), "1.5".into());
        let e = GeneralPolicy::from_actor("x", net, bad).unwrap_err();
        assert!(e.contains(DEADBAND_KEY), "{e}");
    }

    #[test]
    fn a_fixed_size_policy_file_is_refused_with_a_reason() {
        let (_, bytes) = crate::planner::ddpg::BUNDLED_POLICIES[0];
        let e = GeneralPolicy::from_bytes("x", bytes).unwrap_err();
        assert!(e.contains("encoding"), "{e}");
    }
}
