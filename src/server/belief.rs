//! `GET /v1/swarms/{id}/field`: what a swarm that was not told its field believes of it
//! ([`crate::model::belief`]), on a coarse grid for heat maps.

use super::error::ApiError;
use super::handlers::FIELD_CELLS_DEFAULT;
use super::AppState;
use crate::model::belief::FieldKnowledge;
use crate::model::scenario::Area;
use crate::model::state::quote;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::Json;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// `GET /v1/swarms/{id}/field` body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BeliefGrid {
    /// The swarm.
    pub swarm_id: String,
    /// The scenario it plans in.
    pub scenario: String,
    /// The area.
    pub area: Area,
    /// Cells along x (east).
    pub nx: usize,
    /// Cells along y (north).
    pub ny: usize,
    /// Cell width (m).
    pub cell_w: f64,
    /// Cell height (m).
    pub cell_h: f64,
    /// The belief's mean at each cell centre (without a prior field), row-major with y outer
    /// (row 0 is the southern edge).
    pub mean: Vec<f64>,
    /// Its standard deviation there.
    pub std: Vec<f64>,
    /// Per cell: whether its standard deviation is still above half the prior's (ground the
    /// swarm has not explored; a map dims it).
    pub unexplored: Vec<bool>,
    /// Share of the cells whose standard deviation is above half the prior's.
    pub unexplored_share: f64,
    /// Control periods the belief has taken in.
    pub periods: u64,
    /// Sensed values it has taken in.
    pub observations: u64,
}

/// `GET /v1/swarms/{id}/field`: 404 `unknown_swarm` for a swarm with no recorded call, 404
/// `no_belief` for one whose scenario knows its field.
pub async fn swarm_field(
    State(st): State<Arc<AppState>>,
    Path(id): Path<String>,
) -> Result<Json<BeliefGrid>, ApiError> {
    let memory = st
        .swarms
        .memory(&id)
        .await
        .map_err(super::handlers::store_unavailable)?
        .ok_or_else(|| super::handlers::unknown_swarm(&id))?;
    let Some(belief) = memory.belief else {
        return Err(ApiError::new(
            StatusCode::NOT_FOUND,
            "no_belief",
            format!(
                "swarm_id {} plans in a scenario whose field is known (field_knowledge {:?}): it keeps no belief",
                quote(&id, 40),
                FieldKnowledge::Known.name()
            ),
        ));
    };
    let area = *belief.area();
    // A square cell giving about FIELD_CELLS_DEFAULT cells along the longer side.
    let cell = area.width.max(area.height) / FIELD_CELLS_DEFAULT as f64;
    let grid = tokio::task::spawn_blocking(move || {
        let (nx, ny) = crate::model::metrics::grid_dims(&area, cell);
        let maps = belief.maps(&area, cell);
        BeliefGrid {
            swarm_id: id,
            scenario: memory.scenario,
            area,
            nx,
            ny,
            cell_w: area.width / nx as f64,
            cell_h: area.height / ny as f64,
            unexplored_share: maps.unexplored_share(),
            unexplored: maps.unexplored(),
            mean: maps.mean,
            std: maps.std,
            periods: belief.periods(),
            observations: belief.observations(),
        }
    })
    .await
    .map_err(|_| ApiError::internal("the belief's grid could not be computed"))?;
    if !grid.mean.iter().chain(&grid.std).all(|v| v.is_finite()) {
        return Err(crate::api::non_finite_error().into());
    }
    Ok(Json(grid))
}
