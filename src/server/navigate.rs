//! `POST /v1/navigate`: the navigators the service offers, and what it keeps per UAV between
//! calls (a recurrent navigator's history, A*'s plan) in a bounded store: at most
//! `max_swarms` UAVs (the swarm store's bound), the least recently used forgotten first.

use super::error::{ApiError, ApiJson};
use super::state::AppState;
use crate::api::navigate::{
    navigate, request_map, NavigateRequest, NavigateResponse, DEFAULT_NAVIGATOR,
};
use crate::api::RequestError;
use crate::model::navigation::NavConfig;
use crate::planner::navigate::astar::Astar;
use crate::planner::navigate::learned::Learned;
use crate::planner::navigate::potential::Potential;
use crate::planner::navigate::{NavMemory, Navigator};
use axum::extract::State;
use axum::Json;
use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, Mutex};

/// What is kept about one UAV.
#[derive(Debug, Clone)]
struct Entry {
    navigator: String,
    memory: NavMemory,
    touched: u64,
}

/// The UAVs' kept navigation state, bounded in count.
#[derive(Debug)]
pub struct NavStore {
    entries: HashMap<String, Entry>,
    max: usize,
    clock: u64,
    evicted: u64,
}

impl NavStore {
    /// An empty store for at most `max` UAVs (at least 1).
    pub fn new(max: usize) -> Self {
        NavStore {
            entries: HashMap::new(),
            max: max.max(1),
            clock: 0,
            evicted: 0,
        }
    }

    /// The kept memory of `uav_id` for `navigator` (fresh when absent, reset, or kept for
    /// another navigator).
    pub fn take(&mut self, uav_id: &str, navigator: &str, reset: bool) -> NavMemory {
        match self.entries.remove(uav_id) {
            Some(e) if !reset && e.navigator == navigator => e.memory,
            _ => NavMemory::default(),
        }
    }

    /// Keep `memory` for `uav_id`, forgetting the least recently used UAV beyond the bound.
    pub fn put(&mut self, uav_id: &str, navigator: &str, memory: NavMemory) {
        self.clock += 1;
        if !self.entries.contains_key(uav_id) && self.entries.len() >= self.max {
            if let Some(old) = self
                .entries
                .iter()
                .min_by_key(|(_, e)| e.touched)
                .map(|(k, _)| k.clone())
            {
                self.entries.remove(&old);
                self.evicted += 1;
            }
        }
        self.entries.insert(
            uav_id.to_string(),
            Entry {
                navigator: navigator.to_string(),
                memory,
                touched: self.clock,
            },
        );
    }

    /// UAVs kept.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True when nothing is kept.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// UAVs forgotten to stay within the bound.
    pub fn evicted(&self) -> u64 {
        self.evicted
    }
}

/// The navigators and the per-UAV store.
#[derive(Debug)]
pub struct NavService {
    /// Navigators by name.
    pub navigators: BTreeMap<String, Arc<dyn Navigator>>,
    /// Kept state per UAV.
    pub store: Mutex<NavStore>,
}

impl std::fmt::Debug for dyn Navigator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Navigator({})", self.name())
    }
}

impl NavService {
    /// The bundled navigators, A* and the potential field, with a store for `max_uavs`.
    pub fn new(max_uavs: usize) -> Self {
        let mut navigators: BTreeMap<String, Arc<dyn Navigator>> = BTreeMap::new();
        for n in Learned::bundled() {
            navigators.insert(n.name.clone(), Arc::new(n));
        }
        navigators.insert("astar".into(), Arc::new(Astar::new(NavConfig::default())));
        navigators.insert(
            "potential".into(),
            Arc::new(Potential::new(NavConfig::default())),
        );
        NavService {
            navigators,
            store: Mutex::new(NavStore::new(max_uavs)),
        }
    }
}

/// `POST /v1/navigate`.
pub async fn navigate_route(
    State(st): State<Arc<AppState>>,
    ApiJson(req): ApiJson<NavigateRequest>,
) -> Result<Json<NavigateResponse>, ApiError> {
    let svc = &st.navigation;
    let name = req
        .navigator
        .clone()
        .unwrap_or_else(|| DEFAULT_NAVIGATOR.to_string());
    let nav = svc.navigators.get(&name).cloned().ok_or_else(|| {
        ApiError::from(RequestError::at(
            "unknown_navigator",
            "navigator",
            format!(
                "unknown navigator {name:?}; known navigators: {}",
                svc.navigators
                    .keys()
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ))
    })?;
    let scenario = match &req.scenario {
        Some(s) => {
            let cat = st.catalog().cloned().ok_or_else(|| {
                ApiError::new(
                    axum::http::StatusCode::SERVICE_UNAVAILABLE,
                    "not_ready",
                    "the service is still loading its scenarios",
                )
            })?;
            let w = cat.scenarios.get(s).cloned().ok_or_else(|| {
                ApiError::from(RequestError::at(
                    "unknown_scenario",
                    "scenario",
                    format!(
                        "unknown scenario {s:?}; known scenarios: {}",
                        cat.scenario_names().join(", ")
                    ),
                ))
            })?;
            Some(w)
        }
        None => None,
    };
    let map = request_map(&req, scenario.as_ref().map(|w| &w.scenario))?;
    let memory = match &req.uav_id {
        Some(id) => svc
            .store
            .lock()
            .expect("navigation store lock")
            .take(id, &name, req.reset),
        None => NavMemory::default(),
    };
    // Ray casting and the networks take microseconds, an A* plan milliseconds: off the async
    // threads either way, under the planning permits.
    let req2 = req.clone();
    let (resp, memory) = super::handlers::blocking(&st, move || {
        let mut memory = memory;
        let r = navigate(nav.as_ref(), &req2, map.as_ref(), &mut memory);
        (r, memory)
    })
    .await?;
    let resp = resp?;
    if let Some(id) = &req.uav_id {
        svc.store
            .lock()
            .expect("navigation store lock")
            .put(id, &name, memory);
    }
    if !response_is_finite(&resp) {
        return Err(ApiError::internal(
            "the navigator produced a non-finite number",
        ));
    }
    Ok(Json(resp))
}

fn response_is_finite(r: &NavigateResponse) -> bool {
    [
        r.speed,
        r.heading,
        r.yaw,
        r.yaw_command,
        r.goal_distance,
        r.goal_bearing,
    ]
    .iter()
    .chain(&r.rays)
    .all(|v| v.is_finite())
}
