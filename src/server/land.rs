//! `POST /v1/land`: velocity references for a UAV landing on its moving platform, from the
//! bundled landing policy (compiled into the binary) or the PD tracker.

use super::error::{ApiError, ApiJson};
use crate::api::land::{land, LandRequest, LandResponse};
use crate::planner::land::LandingPolicy;
use axum::Json;
use std::sync::OnceLock;

/// The bundled landing policy, decoded once.
pub fn landing_policy() -> &'static LandingPolicy {
    static POLICY: OnceLock<LandingPolicy> = OnceLock::new();
    POLICY.get_or_init(LandingPolicy::bundled)
}

/// `POST /v1/land`. Answered on the async worker: one forward pass of the 6-200-100-2 actor
/// takes microseconds, less than a hop to a blocking thread would.
pub async fn land_route(
    ApiJson(req): ApiJson<LandRequest>,
) -> Result<Json<LandResponse>, ApiError> {
    Ok(Json(land(&req, landing_policy())?))
}
