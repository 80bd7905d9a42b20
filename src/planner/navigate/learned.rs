//! Trained navigators: a DQN (argmax over yaw right / straight / left), a DDPG actor (continuous
//! yaw) or an RDPG recurrent actor (LSTM over the recent history), read from a policy file
//! written by `skycover train-nav`, and the bundled ones compiled into the binary.
//!
//! A navigator file carries its flight and sensor settings in the metadata (`nav.config`, JSON
//! of [`NavConfig`]), so the observation it is fed is the one it was trained on.

use std::collections::BTreeMap;

use super::{observe, NavError, NavInput, NavMemory, Navigator};
use crate::learn::checkpoint::{decode_dqn_policy, decode_policy, decode_rdpg_policy};
use crate::learn::dqn::argmax;
use crate::learn::nn::{Mlp, Workspace};
use crate::learn::rdpg::RecurrentPolicy;
use crate::model::navigation::NavConfig;

/// Metadata key of the navigator's [`NavConfig`] (JSON).
pub const NAV_CONFIG_KEY: &str = "nav.config";
/// Metadata key of the learning algorithm (`dqn`, `ddpg`, `rdpg`).
pub const NAV_ALGO_KEY: &str = "nav.algo";

/// The bundled navigators: (name, policy file), trained by `scripts/train-navigators.sh`.
pub const BUNDLED: &[(&str, &[u8])] = &[
    (
        "dqn",
        include_bytes!("../../../policies/nav/dqn.safetensors"),
    ),
    (
        "ddpg",
        include_bytes!("../../../policies/nav/ddpg.safetensors"),
    ),
    (
        "rdpg",
        include_bytes!("../../../policies/nav/rdpg.safetensors"),
    ),
    (
        "ddpg-short",
        include_bytes!("../../../policies/nav/ddpg-short.safetensors"),
    ),
    (
        "rdpg-short",
        include_bytes!("../../../policies/nav/rdpg-short.safetensors"),
    ),
];

/// The network behind a learned navigator.
#[derive(Debug, Clone)]
pub enum Policy {
    /// Q network and its action vectors.
    Dqn {
        /// Q network.
        q: Mlp,
        /// One action vector per output.
        actions: Vec<Vec<f32>>,
    },
    /// Deterministic actor (tanh output).
    Ddpg(Mlp),
    /// Recurrent actor.
    Rdpg(RecurrentPolicy),
}

/// A trained navigator.
#[derive(Debug, Clone)]
pub struct Learned {
    /// Name clients select it by.
    pub name: String,
    /// What it was trained for.
    pub nav: NavConfig,
    /// The network.
    pub policy: Policy,
    /// The file's metadata.
    pub metadata: BTreeMap<String, String>,
}

impl Learned {
    /// Read a navigator file (any of the three encodings) and name it `name`.
    pub fn from_bytes(name: &str, bytes: &[u8]) -> Result<Self, String> {
        let (policy, meta) = if let Ok((q, actions, m)) = decode_dqn_policy(bytes) {
            (Policy::Dqn { q, actions }, m)
        } else if let Ok((p, m)) = decode_rdpg_policy(bytes) {
            (Policy::Rdpg(p), m)
        } else {
            let (a, m) = decode_policy(bytes).map_err(|e| format!("not a navigator file: {e}"))?;
            (Policy::Ddpg(a), m)
        };
        let nav: NavConfig = serde_json::from_str(
            meta.get(NAV_CONFIG_KEY)
                .ok_or_else(|| format!("no {NAV_CONFIG_KEY} in the metadata: not a navigator"))?,
        )
        .map_err(|e| format!("{NAV_CONFIG_KEY}: {e}"))?;
        nav.validate()?;
        let (ins, outs) = match &policy {
            Policy::Dqn { q, .. } => (q.in_dim(), 1),
            Policy::Ddpg(a) => (a.in_dim(), a.out_dim()),
            Policy::Rdpg(p) => (p.obs_dim, p.act_dim),
        };
        if ins != nav.obs_dim() || outs != 1 {
            return Err(format!(
                "network takes {ins} inputs and gives {outs} outputs; the navigation settings need {} and 1",
                nav.obs_dim()
            ));
        }
        Ok(Learned {
            name: name.to_string(),
            nav,
            policy,
            metadata: meta,
        })
    }

    /// The bundled navigators, decoded.
    pub fn bundled() -> Vec<Learned> {
        BUNDLED
            .iter()
            .map(|(n, b)| Learned::from_bytes(n, b).expect("bundled navigator decodes"))
            .collect()
    }
}

impl Navigator for Learned {
    fn name(&self) -> &str {
        &self.name
    }

    fn description(&self) -> String {
        let what = match &self.policy {
            Policy::Dqn { .. } => "DQN: yaw right / straight / left by 30 degrees",
            Policy::Ddpg(_) => "DDPG: continuous yaw rate",
            Policy::Rdpg(_) => "fast recurrent DPG: LSTM over the recent history",
        };
        format!(
            "{what}; {} rays over {:.0} degrees, {} m reach",
            self.nav.rays,
            self.nav.ray_fan.to_degrees(),
            self.nav.ray_range
        )
    }

    fn config(&self) -> &NavConfig {
        &self.nav
    }

    fn recurrent(&self) -> bool {
        matches!(self.policy, Policy::Rdpg(_))
    }

    fn yaw(&self, input: &NavInput, memory: &mut NavMemory) -> Result<f64, NavError> {
        if input.rays.len() != self.nav.rays {
            return Err(NavError {
                code: "invalid_value",
                message: format!(
                    "{} rays, the {} navigator reads {}",
                    input.rays.len(),
                    self.name,
                    self.nav.rays
                ),
            });
        }
        let obs = observe(&self.nav, input);
        let a = match &self.policy {
            Policy::Dqn { q, actions } => {
                actions[argmax(q.forward(&obs, 1, &mut Workspace::new()))][0]
            }
            Policy::Ddpg(actor) => actor.forward(&obs, 1, &mut Workspace::new())[0],
            Policy::Rdpg(p) => {
                let mut x = obs;
                x.push(memory.prev_yaw);
                memory.history.push_back(x);
                while memory.history.len() > p.window {
                    memory.history.pop_front();
                }
                p.act(memory.history.make_contiguous())[0]
            }
        };
        let a = if a.is_finite() {
            a.clamp(-1.0, 1.0)
        } else {
            0.0
        };
        memory.prev_yaw = a;
        Ok(a as f64)
    }
}
