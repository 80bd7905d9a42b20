//! Planners: given a scenario and the swarm's state, one command per UAV.
//!
//! Every planner implements [`Planner`]. Whatever a planner computes, [`Planner::plan`] must
//! return finite commands with speed in [0, v_max] and heading in [0, 2 pi); [`sanitize`] is the
//! last line of defence that enforces it.
//!
//! Landing on a moving platform has its own controllers ([`land`]: a PD tracker and the trained
//! DDPG landing policy) behind [`land::LandingController`].

pub mod convex;
pub mod ddpg;
pub mod general;
pub mod land;
pub mod lawnmower;
pub mod lloyd;
pub mod navigate;

pub use convex::{Convex, ConvexConfig, ConvexReport, ConvexStatus, TreeKind};
pub use lawnmower::Lawnmower;
pub use lloyd::Lloyd;

use crate::model::scenario::Scenario;
use crate::model::swarm::{normalize_heading, Command};
use crate::model::SwarmState;
use crate::model::World;

/// A plan for one control period.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// One command per UAV, in the state's order.
    pub commands: Vec<Command>,
    /// Set when the planner could not do its job and fell back to a safe command (hover, or the
    /// last feasible plan): why.
    pub fallback: Option<String>,
}

/// Why a planner refused a request (a client error: the request does not fit the planner).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct PlanError {
    /// Machine-readable kind, e.g. `swarm_size` when a policy was trained for another N.
    pub code: &'static str,
    /// What was wrong.
    pub message: String,
}

/// A planner behind one interface.
pub trait Planner: Send + Sync {
    /// The planner's name as clients select it (`hover`, `lloyd`, `convex`, `ddpg`, ...).
    fn name(&self) -> &str;

    /// Commands for the next control period.
    fn plan(&self, world: &World, state: &SwarmState) -> Result<Plan, PlanError>;

    /// One line on what the planner does, for listings (`GET /v1/planners`). Default: empty.
    fn description(&self) -> String {
        String::new()
    }

    /// The one swarm size N this planner accepts (a policy trained for a fixed N), or `None`
    /// when it plans for any size. Default: `None`.
    fn swarm_size(&self) -> Option<usize> {
        None
    }

    /// The estimated work of one [`Planner::plan`] call for `n` UAVs in `scenario`, in the work
    /// units of the service's cost estimate (`api::cost`: about one evaluation of one basis
    /// function of the field),
    /// or `None` when the planner cannot say. The service refuses requests over its budget and
    /// runs those it cannot estimate in its costly lane. Default: `None`.
    fn work(&self, scenario: &Scenario, n: usize) -> Option<f64> {
        let _ = (scenario, n);
        None
    }

    /// Whether a plan costs no more than scoring it (no solver, no network): the service runs
    /// such planners in a lane of their own, so they stay fast while costly planners are
    /// saturated. Default: `false`.
    fn is_cheap(&self) -> bool {
        false
    }

    /// Whether [`Planner::work`] bounds the work of every plan, whatever the state (a fixed
    /// count of operations, or a worst case, rather than a solver's typical iterations): the
    /// service computes plans estimated below [`crate::api::cost::INLINE_WORK`] inline only for
    /// such planners. Default: [`Planner::is_cheap`].
    fn work_is_bounded(&self) -> bool {
        self.is_cheap()
    }

    /// The trained policy that plans a request of `n` UAVs in `scenario` (a policy file's name,
    /// `ddpg:<stem>`), for planners that run one; `None` for the others. Default: `None`.
    fn policy(&self, scenario: &Scenario, n: usize) -> Option<String> {
        let _ = (scenario, n);
        None
    }

    /// Whether the planner keeps the swarm connected and steers lost UAVs back
    /// ([`crate::model::recovery`]); the response then lists the UAVs being recovered. Default:
    /// false.
    fn recovers(&self) -> bool {
        false
    }
}

/// Work units of one multiply-add of a network's forward pass (the DDPG policies'
/// [`Planner::work`]): with weights read in place or one matrix product over the swarm's rows, a
/// multiply-add costs a small fraction of a basis-function evaluation. At a twentieth of a unit
/// the two DDPG policies' plans at N = 20 cost 1.5-1.6 ns a unit against hover's and Lloyd's
/// 1.2-1.3 ns (load 1.9; 2.5 against 2.2 ns with a build running beside it;
/// `cargo bench --bench cost_calibration`).
pub const MAC_UNITS: f64 = 0.05;

/// Every UAV hovers: the baseline that spends nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct Hover;

impl Planner for Hover {
    fn name(&self) -> &str {
        "hover"
    }

    fn description(&self) -> String {
        "every UAV hovers: the baseline that spends no energy".into()
    }

    fn recovers(&self) -> bool {
        // Hovering keeps everyone connected, but brings no lost UAV back.
        false
    }

    fn plan(&self, _world: &World, state: &SwarmState) -> Result<Plan, PlanError> {
        Ok(Plan {
            commands: vec![Command::HOVER; state.ids.len()],
            fallback: None,
        })
    }

    fn work(&self, _scenario: &Scenario, _n: usize) -> Option<f64> {
        Some(0.0)
    }

    fn is_cheap(&self) -> bool {
        true
    }
}

/// Force a command into range: non-finite speeds become hover, speeds are clamped to
/// [0, v_max], headings normalised to [0, 2 pi).
pub fn sanitize(c: Command, v_max: f64) -> Command {
    if !c.speed.is_finite() || !c.heading.is_finite() {
        return Command::HOVER;
    }
    Command {
        speed: c.speed.clamp(0.0, v_max),
        heading: normalize_heading(c.heading),
    }
}

/// The indices of `ids` in natural order (`u2` before `u10`: runs of digits compare as numbers,
/// the rest as text; equal keys by the whole id). Planners that assign UAVs to slots or strips
/// use it, so reordering a request's list changes no UAV's command.
pub fn id_order(ids: &[String]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..ids.len()).collect();
    order.sort_by(|&a, &b| natural_cmp(&ids[a], &ids[b]).then_with(|| ids[a].cmp(&ids[b])));
    order
}

/// Natural order of two ids: digit runs by value, other characters as they are.
fn natural_cmp(a: &str, b: &str) -> std::cmp::Ordering {
    use std::cmp::Ordering;
    let (mut a, mut b) = (a.as_bytes(), b.as_bytes());
    loop {
        match (a.first(), b.first()) {
            (None, None) => return Ordering::Equal,
            (None, Some(_)) => return Ordering::Less,
            (Some(_), None) => return Ordering::Greater,
            (Some(x), Some(y)) if x.is_ascii_digit() && y.is_ascii_digit() => {
                let run = |s: &[u8]| s.iter().take_while(|c| c.is_ascii_digit()).count();
                let (ra, rb) = (run(a), run(b));
                let strip = |s: &[u8]| {
                    let z = s.iter().take_while(|&&c| c == b'0').count();
                    s[z..].to_vec()
                };
                let (da, db) = (strip(&a[..ra]), strip(&b[..rb]));
                let by_value = da.len().cmp(&db.len()).then_with(|| da.cmp(&db));
                if by_value != Ordering::Equal {
                    return by_value;
                }
                a = &a[ra..];
                b = &b[rb..];
            }
            (Some(x), Some(y)) => {
                if x != y {
                    return x.cmp(y);
                }
                a = &a[1..];
                b = &b[1..];
            }
        }
    }
}

/// Names of the built-in planners [`by_name`] constructs.
pub const BUILT_IN: &[&str] = &["hover", "lloyd", "convex", "lawnmower"];

/// A built-in planner with its default configuration, by name; `None` for an unknown name.
/// (Planners that need loaded state, such as a trained `ddpg` policy, are constructed by their
/// own modules.)
pub fn by_name(name: &str) -> Option<Box<dyn Planner>> {
    match name {
        "hover" => Some(Box::new(Hover)),
        "lloyd" => Some(Box::new(Lloyd)),
        "convex" => Some(Box::new(Convex::default())),
        // Not in BUILT_IN (the service's list): the clairvoyant reference of a blind convex.
        "convex-cvt" => Some(Box::new(Convex::coverage_led())),
        // Not in BUILT_IN either: the disc-coverage expert, measured against Lloyd.
        "convex-disc" => Some(Box::new(Convex::disc_led())),
        "lawnmower" => Some(Box::new(Lawnmower)),
        _ => None,
    }
}

/// A planner the binary carries, by the service's name for it: a built-in one ([`by_name`]),
/// `ddpg` over the bundled policies, or one bundled policy, `ddpg:<stem>`.
pub fn bundled_by_name(name: &str) -> Option<std::sync::Arc<dyn Planner>> {
    if let Some(p) = by_name(name) {
        return Some(p.into());
    }
    let policies = ddpg::bundled();
    if name == "ddpg" {
        return Some(std::sync::Arc::new(ddpg::selector(&policies)));
    }
    policies
        .iter()
        .find(|p| p.name() == name)
        .map(|p| p.planner())
}
