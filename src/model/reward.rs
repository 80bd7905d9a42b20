//! Reward terms (docs/model.md, Eq. 5-9), each kept separately, and their weighted sum.

use crate::model::field::Vec2;
use serde::{Deserialize, Serialize};

/// Which reward formula a scenario trains and scores with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardMode {
    /// Eq. 9 as printed, with the spread term given its own weight:
    /// `r = w_interest I + w_spread S + w_connect C - w_energy E - w_collision K`.
    #[default]
    Paper,
    /// A mode that rewards what users judge a plan by and never rewards breaking the swarm
    /// apart: `r = w_interest N Q_c + w_connect C - w_energy E - w_collision K`, where Q_c is the
    /// share of the field's interest mass within r_s of a UAV *connected to the sink* (a
    /// disconnected UAV's data never reaches it). Q_c counts overlapping discs once, so it
    /// rewards spreading up to where discs stop overlapping and no further; the factor N puts
    /// full coverage on the scale of full connectivity (C = N). Eq. 8's spread term is unused.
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

/// Weights of the reward terms. Defaults are docs/model.md's.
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
    /// Q_c = share of the field's interest mass (on the metrics grid) within r_s of a UAV
    /// connected to the sink, in [0, 1] (`coverage` mode).
    pub coverage_connected: f64,
}

impl RewardTerms {
    /// The weighted reward of `mode` for a swarm of `n` UAVs.
    pub fn reward(&self, mode: RewardMode, w: &RewardWeights, n: usize) -> f64 {
        match mode {
            RewardMode::Paper => {
                w.interest * self.interest + w.spread * self.spread + w.connect * self.connected
                    - w.energy * self.energy_j
                    - w.collision * self.collisions
            }
            RewardMode::Coverage => {
                w.interest * n as f64 * self.coverage_connected + w.connect * self.connected
                    - w.energy * self.energy_j
                    - w.collision * self.collisions
            }
        }
    }
}

/// Eq. 8's spread term over ordered pairs: `sum_i sum_{j != i} max(d_ij - d_th, 0)`.
pub fn spread_term(positions: &[Vec2], d_th: f64) -> f64 {
    let mut s = 0.0;
    for (i, p) in positions.iter().enumerate() {
        for q in &positions[i + 1..] {
            s += ((p - q).norm() - d_th).max(0.0);
        }
    }
    2.0 * s // each unordered pair counted for (i, j) and (j, i)
}
