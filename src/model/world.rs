//! The swarm model of a scenario: one control period, its reward terms and its coverage
//! metrics, with everything that depends only on the scenario computed once.

use crate::model::connectivity::{self, Reach};
use crate::model::field::Vec2;
use crate::model::metrics::{CoverageGrid, CoverageMetrics};
use crate::model::reward::{spread_term, RewardTerms};
use crate::model::scenario::Scenario;
use crate::model::swarm::{self, Command, Kinematics, Moved};

/// A scenario prepared for stepping: its metrics grid and kinematic constants.
#[derive(Debug, Clone)]
pub struct World {
    /// The scenario.
    pub scenario: Scenario,
    /// The metrics grid with the field precomputed at each cell.
    pub grid: CoverageGrid,
}

/// Everything a period's outcome is judged by.
#[derive(Debug, Clone, PartialEq)]
pub struct Assessment {
    /// Each UAV's path to the sink.
    pub reach: Vec<Reach>,
    /// Whether each UAV lies inside a no-fly zone.
    pub in_no_fly_zone: Vec<bool>,
    /// The unweighted reward terms.
    pub terms: RewardTerms,
    /// The weighted reward of the scenario's mode.
    pub reward: f64,
    /// The coverage metrics, when asked for.
    pub metrics: Option<CoverageMetrics>,
}

impl World {
    /// Prepare a scenario (builds the metrics grid: O(cells x bases)).
    pub fn new(scenario: Scenario) -> Self {
        let grid = CoverageGrid::new(&scenario.area, scenario.cell, &scenario.field);
        World { scenario, grid }
    }

    /// The kinematic constants of a period.
    pub fn kinematics(&self) -> Kinematics {
        let s = &self.scenario;
        Kinematics {
            area: s.area,
            tau: s.tau,
            e0: s.e0,
            samples: s.samples_per_period(),
        }
    }

    /// One control period. Commands must already be in range; the sink is forced to hover unless
    /// the scenario lets it move.
    pub fn step(&self, positions: &[Vec2], commands: &[Command], sink: usize) -> Moved {
        let mut commands = commands.to_vec();
        if !self.scenario.sink_moves && sink < commands.len() {
            commands[sink] = Command::HOVER;
        }
        swarm::step(
            &self.kinematics(),
            &self.scenario.field,
            positions,
            &commands,
        )
    }

    /// phi of a hovering UAV at p: M samples at its own position.
    pub fn sensed_at(&self, p: Vec2) -> f64 {
        self.scenario.samples_per_period() as f64 * self.scenario.field.value(p)
    }

    /// Judge the outcome of a period: reward terms on the positions after the move, and the
    /// coverage metrics when `with_metrics` (they cost more than the rest together).
    pub fn assess(&self, moved: &Moved, sink: usize, with_metrics: bool) -> Assessment {
        let s = &self.scenario;
        let reach = connectivity::reach(&moved.positions, s.r_c, sink);
        let connected = connectivity::connected_count(&reach) as f64;
        let in_no_fly_zone: Vec<bool> = moved
            .positions
            .iter()
            .map(|p| s.no_fly_zones.iter().any(|z| z.contains(*p)))
            .collect();
        let collisions = in_no_fly_zone.iter().filter(|c| **c).count() as f64;
        let grid = with_metrics.then(|| self.grid.coverage(&moved.positions, s.r_s));
        let all_connected = connected as usize == moved.positions.len();
        // Q_c is the coverage of the connected UAVs: the whole swarm's when all are connected.
        let coverage_connected = match grid {
            Some(g) if all_connected => g.coverage_interest,
            _ => {
                let connected_positions: Vec<Vec2> = moved
                    .positions
                    .iter()
                    .zip(&reach)
                    .filter(|(_, r)| r.connected)
                    .map(|(p, _)| *p)
                    .collect();
                self.grid.interest_share(&connected_positions, s.r_s)
            }
        };
        let terms = RewardTerms {
            interest: moved.sensed.iter().sum(),
            spread: spread_term(&moved.positions, s.d_th()),
            coverage_connected,
            connected,
            energy_j: moved.energy_j.iter().sum(),
            collisions,
        };
        let reward = terms.reward(s.reward_mode, &s.weights, moved.positions.len());
        let metrics = grid.map(|g| CoverageMetrics {
            coverage_interest: g.coverage_interest,
            coverage_area: g.coverage_area,
            connected_fraction: if moved.positions.is_empty() {
                0.0
            } else {
                connected / moved.positions.len() as f64
            },
            lloyd_cost: g.lloyd_cost,
            energy_j: terms.energy_j,
            collisions,
        });
        Assessment {
            reach,
            in_no_fly_zone,
            terms,
            reward,
            metrics,
        }
    }
}
