//! Reward terms (MODEL.md, Eq. 5-9), each kept separately, and their weighted sum.

use crate::field::Vec2;
use serde::{Deserialize, Serialize};

/// Which reward formula a scenario trains and scores with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardMode {
    /// Eq. 9 as printed, with the spread term given its own weight:
    /// `r = w_interest I + w_spread S + w_connect C - w_energy E - w_collision K`.
    #[default]
    Paper,
    /// A mode that does not reward breaking the swarm apart:
    /// `r = w_interest I_c - w_spread O + w_connect C - w_energy E - w_collision K`, where
    /// I_c counts only the interest sensed by UAVs connected to the sink (a disconnected UAV's
    /// data never reaches it) and O = sum over ordered pairs of max(d_th - d_ij, 0) penalises
    /// overlapping sensing discs and saturates (at zero) once neighbours are d_th apart.
    Coverage,
}

impl RewardMode {
    /// The mode's name as written in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            RewardMode::Paper => "paper",
            RewardMode::Coverage => "coverage",
        }
    }
}

/// Weights of the reward terms. Defaults are MODEL.md's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RewardWeights {
    /// w_interest, default 1.
    pub interest: f64,
    /// w_spread, default 0.001.
    pub spread: f64,
    /// w_connect, default 1.
    pub connect: f64,
    /// w_energy (per joule), default 0.001.
    pub energy: f64,
    /// w_collision (per UAV in a no-fly zone), default 10.
    pub collision: f64,
}

impl Default for RewardWeights {
    fn default() -> Self {
        RewardWeights {
            interest: 1.0,
            spread: 0.001,
            connect: 1.0,
            energy: 0.001,
            collision: 10.0,
        }
    }
}

/// The unweighted reward terms of one control period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RewardTerms {
    /// I = sum_i phi_i, the interest sensed along the paths (Eq. 7).
    pub interest: f64,
    /// S = sum over ordered pairs i != j of max(d_ij - d_th, 0) (Eq. 8 as printed), m.
    pub spread: f64,
    /// C = number of UAVs with a radio path to the sink (the sink counts itself).
    pub connected: f64,
    /// E = sum_i tau e0 v_i (Eq. 5-6), J.
    pub energy_j: f64,
    /// K = number of UAVs inside a no-fly zone after the move.
    pub collisions: f64,
    /// I_c = the part of I sensed by UAVs connected to the sink (`coverage` mode).
    pub interest_connected: f64,
    /// O = sum over ordered pairs of max(d_th - d_ij, 0), m: overlap of sensing discs
    /// (`coverage` mode).
    pub overlap: f64,
}

impl RewardTerms {
    /// The weighted reward of `mode`.
    pub fn reward(&self, mode: RewardMode, w: &RewardWeights) -> f64 {
        match mode {
            RewardMode::Paper => {
                w.interest * self.interest + w.spread * self.spread + w.connect * self.connected
                    - w.energy * self.energy_j
                    - w.collision * self.collisions
            }
            RewardMode::Coverage => {
                w.interest * self.interest_connected - w.spread * self.overlap
                    + w.connect * self.connected
                    - w.energy * self.energy_j
                    - w.collision * self.collisions
            }
        }
    }
}

/// Over ordered pairs: Eq. 8's spread `sum_i sum_{j != i} max(d_ij - d_th, 0)` and the overlap
/// `sum_i sum_{j != i} max(d_th - d_ij, 0)`, in one pass.
pub fn spread_and_overlap(positions: &[Vec2], d_th: f64) -> (f64, f64) {
    let (mut spread, mut overlap) = (0.0, 0.0);
    for (i, p) in positions.iter().enumerate() {
        for q in &positions[i + 1..] {
            let d = (p - q).norm();
            spread += (d - d_th).max(0.0);
            overlap += (d_th - d).max(0.0);
        }
    }
    // Each unordered pair counts for (i, j) and (j, i).
    (2.0 * spread, 2.0 * overlap)
}
