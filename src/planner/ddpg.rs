//! The DDPG policy as a planner: a trained actor (policy file) maps the encoded swarm state to
//! one command per UAV. See [`crate::learn::env::swarm`] for the state encoding and the action
//! decoding, and [`crate::learn::checkpoint`] for the file format.

use super::general::GeneralPolicy;
use super::{sanitize, Plan, PlanError, Planner};
use crate::learn::checkpoint::decode_policy;
use crate::learn::env::swarm::{decode_action, Normalisation};
use crate::learn::nn::{InferenceScratch, Mlp};
use crate::model::SwarmState;
use crate::model::World;
use std::collections::BTreeMap;

/// Policy-file metadata key of the state encoding, and its value for this version.
pub const ENCODING_KEY: &str = "encoding";
/// See [`ENCODING_KEY`].
pub const ENCODING: &str = "swarm-v1: per UAV (x/W*2-1, y/H*2-1, phi/phi_scale*2-1); action per UAV (ax, ay) velocity in the unit square";

/// The trained policies compiled into the binary: (file stem, safetensors bytes). Reproduced by
/// `scripts/train-bundled-policies.sh`.
pub const BUNDLED_POLICIES: &[(&str, &[u8])] = &[
    (
        "paper-n15",
        include_bytes!("../../policies/paper-n15.safetensors"),
    ),
    (
        "paper-n20",
        include_bytes!("../../policies/paper-n20.safetensors"),
    ),
];

/// A loaded DDPG policy.
#[derive(Debug, Clone)]
pub struct DdpgPolicy {
    name: String,
    actor: Mlp,
    n: usize,
    norm: Normalisation,
    shield: bool,
    metadata: BTreeMap<String, String>,
}

/// Policy-file metadata key saying whether the policy was trained (and is flown) through the
/// connectivity shield: `connectivity` or `none`.
pub const SHIELD_KEY: &str = "shield";

impl DdpgPolicy {
    /// Load a policy from the bytes of a policy file; `name` is how clients select it.
    pub fn from_bytes(name: &str, bytes: &[u8]) -> Result<Self, String> {
        let (actor, metadata) =
            decode_policy(bytes).map_err(|e| format!("not a skycover policy file: {e}"))?;
        match metadata.get(ENCODING_KEY) {
            Some(e) if e == ENCODING => {}
            Some(e) => {
                return Err(format!(
                    "policy uses state encoding {e:?}; this build reads {ENCODING:?}"
                ))
            }
            None => return Err(format!("policy metadata lacks {ENCODING_KEY}")),
        }
        let n: usize = metadata
            .get("n")
            .and_then(|v| v.parse().ok())
            .ok_or("policy metadata lacks the swarm size n")?;
        if n == 0 || actor.in_dim() != 3 * n || actor.out_dim() != 2 * n {
            return Err(format!(
                "policy for N = {n} has an actor of {} inputs and {} outputs (expected {} and {})",
                actor.in_dim(),
                actor.out_dim(),
                3 * n,
                2 * n
            ));
        }
        let norm = Normalisation::from_metadata(&metadata)?;
        let shield = match metadata.get(SHIELD_KEY).map(String::as_str) {
            Some("connectivity") => true,
            Some("none") | None => false,
            Some(other) => {
                return Err(format!(
                    "policy metadata {SHIELD_KEY} = {other:?}: expected connectivity or none"
                ))
            }
        };
        Ok(DdpgPolicy {
            name: name.to_string(),
            actor,
            n,
            norm,
            shield,
            metadata,
        })
    }

    /// The swarm size the policy was trained for.
    pub fn n(&self) -> usize {
        self.n
    }

    /// The policy file's metadata (scenario, episodes, seed, reward mode, ...).
    pub fn metadata(&self) -> &BTreeMap<String, String> {
        &self.metadata
    }

    /// Whether plans go through the connectivity shield.
    pub fn shielded(&self) -> bool {
        self.shield
    }

    /// The policy's actor network.
    pub fn actor(&self) -> &Mlp {
        &self.actor
    }
}

impl Planner for DdpgPolicy {
    fn name(&self) -> &str {
        &self.name
    }

    fn description(&self) -> String {
        format!(
            "DDPG policy trained on {} ({} episodes, {} reward{})",
            self.metadata
                .get("scenario")
                .map(String::as_str)
                .unwrap_or("?"),
            self.metadata
                .get("episodes")
                .map(String::as_str)
                .unwrap_or("?"),
            self.metadata
                .get("reward_mode")
                .map(String::as_str)
                .unwrap_or("?"),
            if self.shield {
                ", flown through the connectivity shield"
            } else {
                ""
            }
        )
    }

    fn swarm_size(&self) -> Option<usize> {
        Some(self.n)
    }

    fn work(&self, s: &crate::model::scenario::Scenario, n: usize) -> Option<f64> {
        // The actor's multiply-adds, and the shield's checks: at worst 1 + 6 + 8 steps and
        // Dijkstras.
        let step = n as f64 * (s.samples_per_period() * s.field.bases().len()) as f64;
        let checks = (1 + crate::model::shield::PER_UAV_ROUNDS + 8) as f64;
        Some(self.actor.num_params() as f64 * super::MAC_UNITS + checks * (step + (n * n) as f64))
    }

    fn work_is_bounded(&self) -> bool {
        // A forward pass of fixed size, and at worst the shield's 1 + 6 + 8 checks.
        true
    }

    fn recovers(&self) -> bool {
        self.shield
    }

    fn policy(&self, _scenario: &crate::model::scenario::Scenario, _n: usize) -> Option<String> {
        Some(self.name.clone())
    }

    fn plan(&self, world: &World, state: &SwarmState) -> Result<Plan, PlanError> {
        if state.ids.len() != self.n {
            return Err(PlanError {
                code: "swarm_size",
                message: format!(
                    "policy {:?} was trained for N = {} UAVs; the request lists {}",
                    self.name,
                    self.n,
                    state.ids.len()
                ),
            });
        }
        // The policy knows UAVs by slot: the sink in the slot it was trained with, the others in
        // natural id order, so the answer does not depend on the order of the request's list.
        let order = self.slots(world, state);
        let original = state;
        let state = &original.permuted(&order);
        let obs = self.norm.encode(&state.positions, &state.sensed);
        let mut scratch = InferenceScratch::default();
        let action = self.actor.forward_one(&obs, &mut scratch);
        let v_max = world.scenario.v_max;
        let mut commands: Vec<_> = decode_action(action, v_max)
            .into_iter()
            .map(|c| sanitize(c, v_max))
            .collect();
        if !world.scenario.sink_moves {
            commands[state.sink] = crate::model::swarm::Command::HOVER;
        }
        if self.shield {
            commands =
                crate::model::shield::shield(world, &state.positions, &commands, state.sink).0;
        }
        let mut in_request_order = vec![crate::model::swarm::Command::HOVER; commands.len()];
        for (slot, &i) in order.iter().enumerate() {
            in_request_order[i] = commands[slot];
        }
        Ok(Plan {
            commands: in_request_order,
            fallback: None,
        })
    }
}

impl DdpgPolicy {
    /// Slot k of the policy's input holds UAV `slots[k]`: the sink at the scenario's sink slot
    /// (where training put it), every other UAV in natural id order around it.
    fn slots(&self, world: &World, state: &SwarmState) -> Vec<usize> {
        let mut others: Vec<usize> = super::id_order(&state.ids)
            .into_iter()
            .filter(|&i| i != state.sink)
            .collect();
        let at = world.scenario.sink.min(others.len());
        others.insert(at, state.sink);
        others
    }
}

/// The planner `ddpg`: the general policy ([`GeneralPolicy`]) for every request when one is
/// loaded; otherwise, per request, the loaded fixed-N policy trained on the request's scenario,
/// else the one trained for the request's number of UAVs. The fixed-N policies stay selectable
/// by name (`ddpg:paper-n20`), for the paper's reproduction.
#[derive(Debug, Clone)]
pub struct DdpgSelector {
    policies: Vec<DdpgPolicy>,
    general: Option<GeneralPolicy>,
}

impl DdpgSelector {
    /// A selector over fixed-N `policies` (in priority order for equal N) and, when given, the
    /// general policy that plans every request.
    pub fn new(policies: Vec<DdpgPolicy>, general: Option<GeneralPolicy>) -> Self {
        DdpgSelector { policies, general }
    }

    /// The policy a request would be planned with.
    pub fn choose(&self, scenario: &str, n: usize) -> Result<&dyn Planner, PlanError> {
        if let Some(g) = &self.general {
            return Ok(g);
        }
        let by_scenario = self
            .policies
            .iter()
            .find(|p| p.n == n && p.metadata.get("scenario").map(String::as_str) == Some(scenario));
        by_scenario
            .or_else(|| self.policies.iter().find(|p| p.n == n))
            .map(|p| p as &dyn Planner)
            .ok_or_else(|| {
                let sizes: Vec<String> = self
                    .policies
                    .iter()
                    .map(|p| format!("{} (N = {})", p.name, p.n))
                    .collect();
                PlanError {
                    code: "swarm_size",
                    message: format!(
                        "no DDPG policy is trained for N = {n} UAVs; loaded: {}",
                        if sizes.is_empty() {
                            "none".to_string()
                        } else {
                            sizes.join(", ")
                        }
                    ),
                }
            })
    }
}

impl Planner for DdpgSelector {
    fn name(&self) -> &str {
        "ddpg"
    }

    fn description(&self) -> String {
        let names: Vec<String> = self
            .policies
            .iter()
            .map(|p| format!("{} (N = {})", p.name, p.n))
            .collect();
        match &self.general {
            Some(g) => format!(
                "the general policy {} for any N and any scenario; fixed-N policies by name: {}",
                g.name(),
                names.join(", ")
            ),
            None => format!(
                "the loaded DDPG policy for the request's scenario or swarm size: {}",
                names.join(", ")
            ),
        }
    }

    fn swarm_size(&self) -> Option<usize> {
        None
    }

    fn recovers(&self) -> bool {
        match &self.general {
            Some(_) => true,
            None => !self.policies.is_empty() && self.policies.iter().all(|p| p.shield),
        }
    }

    fn policy(&self, s: &crate::model::scenario::Scenario, n: usize) -> Option<String> {
        self.choose(&s.name, n).ok()?.policy(s, n)
    }

    fn plan(&self, world: &World, state: &SwarmState) -> Result<Plan, PlanError> {
        self.choose(&world.scenario.name, state.ids.len())?
            .plan(world, state)
    }

    fn work(&self, s: &crate::model::scenario::Scenario, n: usize) -> Option<f64> {
        self.choose(&s.name, n).ok()?.work(s, n)
    }

    fn work_is_bounded(&self) -> bool {
        // Every policy it chooses between is.
        true
    }
}

/// What a policy file holds: a fixed-N DDPG policy or the general policy, told apart by the
/// encoding in its metadata.
#[derive(Debug, Clone)]
pub enum LoadedPolicy {
    /// A policy for one swarm size.
    Fixed(DdpgPolicy),
    /// The general policy (any N).
    General(GeneralPolicy),
}

impl LoadedPolicy {
    /// Load a policy file's bytes as whichever kind it is; `name` is how clients select it.
    pub fn from_bytes(name: &str, bytes: &[u8]) -> Result<Self, String> {
        let (_, metadata) =
            decode_policy(bytes).map_err(|e| format!("not a skycover policy file: {e}"))?;
        if GeneralPolicy::is_general(&metadata) {
            GeneralPolicy::from_bytes(name, bytes).map(LoadedPolicy::General)
        } else {
            DdpgPolicy::from_bytes(name, bytes).map(LoadedPolicy::Fixed)
        }
    }

    /// The name clients select it by.
    pub fn name(&self) -> &str {
        match self {
            LoadedPolicy::Fixed(p) => p.name(),
            LoadedPolicy::General(p) => p.name(),
        }
    }

    /// As a planner.
    pub fn planner(&self) -> std::sync::Arc<dyn Planner> {
        match self {
            LoadedPolicy::Fixed(p) => std::sync::Arc::new(p.clone()),
            LoadedPolicy::General(p) => std::sync::Arc::new(p.clone()),
        }
    }
}

/// The policy files compiled into the binary, (file stem, bytes): the fixed-N paper policies,
/// the general policy and its network for beliefs.
pub fn bundled_files() -> impl Iterator<Item = (&'static str, &'static [u8])> {
    BUNDLED_POLICIES.iter().copied().chain([
        super::general::BUNDLED_GENERAL,
        super::general::BUNDLED_GENERAL_BLIND,
    ])
}

/// The policies compiled into the binary, named `ddpg:<stem>`: the fixed-N paper policies and
/// the general policy (with its network for beliefs, [`attach_blind`]).
pub fn bundled() -> Vec<LoadedPolicy> {
    attach_blind(
        bundled_files()
            .map(|(stem, bytes)| {
                LoadedPolicy::from_bytes(&format!("ddpg:{stem}"), bytes)
                    .expect("bundled policies are checked by the tests")
            })
            .collect(),
    )
}

/// Suffix of a policy file's stem that makes it the network for beliefs of the general policy
/// of the stem without it (`general-blind` for `general`), rather than a policy of its own.
pub const BLIND_SUFFIX: &str = "-blind";

/// `policies` with every general policy `ddpg:X-blind` attached to the general policy `ddpg:X`
/// as its network for beliefs ([`GeneralPolicy::with_blind`]) instead of listed; one without
/// such a partner stays a policy of its own.
pub fn attach_blind(policies: Vec<LoadedPolicy>) -> Vec<LoadedPolicy> {
    let (blind, mut rest): (Vec<_>, Vec<_>) = policies
        .into_iter()
        .partition(|p| matches!(p, LoadedPolicy::General(_)) && p.name().ends_with(BLIND_SUFFIX));
    for b in blind {
        let LoadedPolicy::General(b) = b else {
            unreachable!("partitioned on General")
        };
        let partner = b
            .name()
            .strip_suffix(BLIND_SUFFIX)
            .unwrap_or_default()
            .to_string();
        match rest.iter_mut().find(|p| p.name() == partner) {
            Some(LoadedPolicy::General(g)) => *g = g.clone().with_blind(b),
            _ => rest.push(LoadedPolicy::General(b)),
        }
    }
    rest
}

/// The planner `ddpg` over `policies`: the last general one (a file loaded later replaces a
/// bundled one) plans every request; the fixed-N ones plan when there is none.
pub fn selector(policies: &[LoadedPolicy]) -> DdpgSelector {
    let fixed = policies
        .iter()
        .filter_map(|p| match p {
            LoadedPolicy::Fixed(p) => Some(p.clone()),
            LoadedPolicy::General(_) => None,
        })
        .collect();
    let general = policies.iter().rev().find_map(|p| match p {
        LoadedPolicy::General(g) => Some(g.clone()),
        LoadedPolicy::Fixed(_) => None,
    });
    DdpgSelector::new(fixed, general)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::general::{GeneralPolicy, BUNDLED_GENERAL, BUNDLED_GENERAL_BLIND};

    fn general(name: &str, bytes: &[u8]) -> LoadedPolicy {
        LoadedPolicy::General(GeneralPolicy::from_bytes(name, bytes).unwrap())
    }

    #[test]
    fn a_blind_file_joins_its_partner_and_stands_alone_without_one() {
        let policies = attach_blind(vec![
            general("ddpg:x-blind", BUNDLED_GENERAL_BLIND.1),
            general("ddpg:x", BUNDLED_GENERAL.1),
            general("ddpg:y-blind", BUNDLED_GENERAL_BLIND.1),
        ]);
        let names: Vec<&str> = policies.iter().map(LoadedPolicy::name).collect();
        assert_eq!(names, ["ddpg:x", "ddpg:y-blind"]);
        let LoadedPolicy::General(x) = &policies[0] else {
            panic!("x is general")
        };
        let blind = x.blind_metadata().expect("x has a network for beliefs");
        assert_eq!(
            blind.get("train.field_knowledge").map(String::as_str),
            Some("sensed")
        );
        // The bundled ddpg:general comes with its network for beliefs, and is one policy.
        let bundled = bundled();
        assert_eq!(
            bundled
                .iter()
                .filter(|p| p.name().starts_with("ddpg:general"))
                .count(),
            1
        );
    }
}
