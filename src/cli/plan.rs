//! `skycover plan`: one plan from the command line. The body is `POST /v1/plan`'s and so is the
//! answer: the request goes through the service's own code (its catalog of scenarios and
//! planners, the work budget, validation, the swarm's tolerances), without a socket.

use crate::api::{PlanRequest, PlanResponse};
use crate::model::scenario::json_path;
use crate::server::handlers::plan_request;
use crate::server::{load_catalog, AppState, ServerConfig};
use anyhow::{Context, Result};
use std::path::Path;

/// Plan the request in `text` (read from `source`, named in errors) with the bundled scenarios
/// and policies, plus those in `scenarios` and `policies` as `serve` would load them.
pub fn plan(
    text: &str,
    source: &str,
    scenarios: Option<&Path>,
    policies: Option<&Path>,
) -> Result<PlanResponse> {
    let de = &mut serde_json::Deserializer::from_str(text);
    let req: PlanRequest =
        serde_path_to_error::deserialize(de).map_err(|e| match json_path(e.path()) {
            p if p.is_empty() => anyhow::anyhow!("{source}: {}", e.inner()),
            p => anyhow::anyhow!("{source}: field `{p}`: {}", e.inner()),
        })?;
    let catalog = load_catalog(scenarios, policies)?;
    let state = AppState::with_catalog(ServerConfig::default(), catalog);
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("cannot start the async runtime")?;
    rt.block_on(plan_request(&state, req))
        .map_err(|e| match &e.field {
            Some(f) => anyhow::anyhow!("{source}: field `{f}`: {} ({})", e.message, e.code),
            None => anyhow::anyhow!("{source}: {} ({})", e.message, e.code),
        })
}
