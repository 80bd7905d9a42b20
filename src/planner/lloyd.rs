//! Lloyd's algorithm for coverage (Cortes, Martinez, Karatas and Bullo 2004): every UAV moves
//! toward the interest-weighted centroid of its Voronoi cell, which descends the Lloyd cost
//! `H(P) = sum_i int_{V_i} ||q - p_i||^2 delta(q) dq` (the `lloyd_cost` metric).
//!
//! The Voronoi cells and the centroids are computed on the scenario's metrics grid: each cell
//! centre belongs to its nearest UAV ([`CoverageGrid::for_each_nearest`]) and weighs
//! `delta(centre)`, so the centroid of UAV i is `sum_{q in V_i} delta(q) q / sum_{q in V_i}
//! delta(q)`. The command covers the distance to the centroid at bounded speed,
//! `min(dist / tau, v_max)` along it ([`Command::toward`]). The sink hovers unless the scenario
//! lets it move; a UAV whose cell has no mass (or owns no cell) hovers.
//!
//! Lloyd ignores connectivity and no-fly zones: it is the classical coverage baseline, not a safe
//! planner.
//!
//! [`CoverageGrid::for_each_nearest`]: crate::model::metrics::CoverageGrid::for_each_nearest

use super::{sanitize, Plan, PlanError, Planner};
use crate::model::field::Vec2;
use crate::model::swarm::Command;
use crate::model::SwarmState;
use crate::model::World;

/// The Lloyd / centroidal-Voronoi planner (`lloyd`).
#[derive(Debug, Clone, Copy, Default)]
pub struct Lloyd;

impl Lloyd {
    /// The interest-weighted centroid of every UAV's Voronoi cell on the metrics grid, `None` for
    /// a cell of zero mass.
    pub fn centroids(world: &World, positions: &[Vec2]) -> Vec<Option<Vec2>> {
        Self::centroids_and_masses(world, positions)
            .into_iter()
            .map(|(c, _)| c)
            .collect()
    }

    /// Each UAV's cell centroid (as [`Lloyd::centroids`]) and its mass
    /// ([`CoverageGrid::cell_centroids_and_masses`]).
    ///
    /// [`CoverageGrid::cell_centroids_and_masses`]: crate::model::metrics::CoverageGrid::cell_centroids_and_masses
    pub fn centroids_and_masses(world: &World, positions: &[Vec2]) -> Vec<(Option<Vec2>, f64)> {
        world.grid.cell_centroids_and_masses(positions)
    }
}

impl Planner for Lloyd {
    fn name(&self) -> &str {
        "lloyd"
    }

    fn description(&self) -> String {
        "Lloyd / centroidal-Voronoi coverage weighted by the interest field (Cortes et al. 2004); ignores connectivity".into()
    }

    fn work(&self, scenario: &crate::model::scenario::Scenario, n: usize) -> Option<f64> {
        // The Voronoi partition (cells + rows x N) and one pass over the cells for the centroids.
        let (nx, ny) = crate::model::metrics::grid_dims(&scenario.area, scenario.cell);
        Some((2 * nx * ny + ny * n) as f64)
    }

    fn is_cheap(&self) -> bool {
        true
    }

    fn plan(&self, world: &World, state: &SwarmState) -> Result<Plan, PlanError> {
        let s = &world.scenario;
        let centroids = Lloyd::centroids(world, &state.positions);
        let commands = centroids
            .iter()
            .enumerate()
            .map(|(i, c)| match c {
                Some(c) if s.sink_moves || i != state.sink => sanitize(
                    Command::toward(c - state.positions[i], s.tau, s.v_max),
                    s.v_max,
                ),
                _ => Command::HOVER,
            })
            .collect();
        Ok(Plan {
            commands,
            fallback: None,
        })
    }
}
