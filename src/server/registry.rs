//! The planners a service offers, by the name clients select them with.

use crate::planner::Planner;
use std::collections::BTreeMap;
use std::sync::Arc;

/// One registered planner and how it is listed.
#[derive(Clone)]
pub struct PlannerEntry {
    /// The planner.
    pub planner: Arc<dyn Planner>,
    /// One line for listings.
    pub description: String,
    /// The one swarm size it accepts (a policy with a fixed N), or `None` for any size.
    pub n: Option<usize>,
}

impl std::fmt::Debug for PlannerEntry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlannerEntry")
            .field("name", &self.planner.name())
            .field("description", &self.description)
            .field("n", &self.n)
            .finish()
    }
}

/// Planners by name (listed in name order).
#[derive(Clone, Debug, Default)]
pub struct PlannerRegistry {
    entries: BTreeMap<String, PlannerEntry>,
}

/// A planner whose name is already taken.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("a planner named {0:?} is already registered")]
pub struct DuplicatePlanner(pub String);

impl PlannerRegistry {
    /// An empty registry.
    pub fn new() -> Self {
        Self::default()
    }

    /// The planners built into the library. A new planner module adds one line here.
    pub fn builtin() -> Self {
        let mut r = Self::new();
        for name in crate::planner::BUILT_IN {
            let planner = crate::planner::by_name(name).expect("BUILT_IN names are built in");
            r.add(Arc::from(planner))
                .expect("builtin names are distinct");
        }
        // The disc-coverage expert: served, but not one of the library's default planners.
        r.add(Arc::new(crate::planner::Convex::disc_led()))
            .expect("builtin names are distinct");
        r
    }

    /// Register a planner, listed with its own [`Planner::description`] and
    /// [`Planner::swarm_size`].
    pub fn add(&mut self, planner: Arc<dyn Planner>) -> Result<(), DuplicatePlanner> {
        let description = planner.description();
        let n = planner.swarm_size();
        self.add_with(planner, description, n)
    }

    /// Register a planner with an explicit description and fixed swarm size (requests with
    /// another number of UAVs are refused with `swarm_size` before the planner runs).
    pub fn add_with(
        &mut self,
        planner: Arc<dyn Planner>,
        description: impl Into<String>,
        n: Option<usize>,
    ) -> Result<(), DuplicatePlanner> {
        let name = planner.name().to_string();
        if self.entries.contains_key(&name) {
            return Err(DuplicatePlanner(name));
        }
        self.entries.insert(
            name,
            PlannerEntry {
                planner,
                description: description.into(),
                n,
            },
        );
        Ok(())
    }

    /// A planner by name.
    pub fn get(&self, name: &str) -> Option<&PlannerEntry> {
        self.entries.get(name)
    }

    /// The names, in order.
    pub fn names(&self) -> Vec<&str> {
        self.entries.keys().map(String::as_str).collect()
    }

    /// Every entry, in name order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &PlannerEntry)> {
        self.entries.iter().map(|(k, v)| (k.as_str(), v))
    }

    /// Number of planners.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether no planner is registered.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}
