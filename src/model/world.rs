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

    /// Estimated bytes the world holds: its grid, the field's bases and the zones (the rest of
    /// the scenario is a few hundred bytes).
    pub fn bytes(&self) -> usize {
        let s = &self.scenario;
        std::mem::size_of::<Self>()
            + self.grid.bytes()
            + std::mem::size_of_val(s.field.bases())
            + std::mem::size_of_val(s.no_fly_zones.as_slice())
            + s.name.len()
    }

    /// The world `t` seconds into a run when the scenario's field drifts
    /// ([`Scenario::field_at`]), `None` when it does not.
    pub fn drifted(&self, t: f64) -> Option<World> {
        self.scenario.drift.map(|_| {
            World::new(Scenario {
                field: self.scenario.field_at(t),
                ..self.scenario.clone()
            })
        })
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::field::{InterestField, Rbf, Vec2};
    use crate::model::scenario::Drift;

    #[test]
    fn a_drifting_field_moves_with_its_wind_and_grows() {
        let mut s = Scenario::embedded_default();
        s.field = InterestField::new(vec![Rbf {
            x: 100.0,
            y: 200.0,
            sigma: 50.0,
            beta: 0.8,
        }]);
        let still = World::new(s.clone());
        assert!(still.drifted(10.0).is_none());
        s.drift = Some(Drift {
            vx: 1.5,
            vy: -0.5,
            growth: 0.01,
        });
        let w = World::new(s).drifted(10.0).expect("a drifting field");
        // After 10 s the centre is 15 m east and 5 m south, the weight 0.8 e^0.1.
        let b = w.scenario.field.bases()[0];
        assert_eq!((b.x, b.y, b.sigma), (115.0, 195.0, 50.0));
        assert!((b.beta - 0.8 * 0.1f64.exp()).abs() < 1e-12);
        assert!(
            (w.scenario.field.value(Vec2::new(115.0, 195.0)) - 0.8 * 0.1f64.exp()).abs() < 1e-12
        );
        // And the metrics grid is the moved field's.
        let moved = CoverageGrid::new(&w.scenario.area, w.scenario.cell, &w.scenario.field);
        assert_eq!(w.grid.density(), moved.density());
    }

    #[test]
    fn a_drift_out_of_range_is_refused_naming_it() {
        let mut file = Scenario::embedded_default().to_file();
        file.drift = Some(Drift {
            vx: 200.0,
            vy: 0.0,
            growth: 0.0,
        });
        let e = Scenario::resolve(file.clone(), "test").unwrap_err();
        assert_eq!(e.path, "drift");
        file.drift = Some(Drift {
            vx: 1.0,
            vy: 0.0,
            growth: 2.0,
        });
        let e = Scenario::resolve(file, "test").unwrap_err();
        assert_eq!(e.path, "drift.growth");
    }
}
