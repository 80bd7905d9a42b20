//! What a request will cost before it runs: an estimate of its work from the swarm size N, the
//! metrics grid, the field and the samples per period, in **work units** (about one evaluation
//! of one Gaussian basis function of the field: an `exp`, a few multiplications). The service
//! refuses a request whose estimate exceeds its budget ([`DEFAULT_WORK_BUDGET`]) before any of
//! the work is done, and sends cheap requests to a lane of their own.
//!
//! Terms (docs/model.md for the symbols; `cells` = grid cells, `B` = basis functions, `M` =
//! samples per period, `Z` = no-fly zones, `ny` = grid rows):
//! - preparing an inline scenario's grid: cells x B;
//! - validating the swarm (a missing `sensed` is computed as a hover): N x B;
//! - one period of motion and sampling (scoring the plan): N x M x B;
//! - coverage shares (twice: the metrics and the connected coverage): 2 N min(cells, disc cells);
//! - the Lloyd cost: cells + ny x N; connectivity and links: 2 N^2; collisions: N x Z;
//! - the planner's own work, from [`crate::planner::Planner::work`].

use crate::model::scenario::Scenario;
use crate::planner::Planner;

/// Default budget of one request, in work units: a request of 9e7 units (inline, N = 1000,
/// M = 900 samples a period on each UAV's path, 100 bases) took a median 1.7-4.4 s on the build
/// machine shared with other jobs (load 10-13; `scripts/attack-bench.sh`). The bundled scenarios
/// need at most about 3e6 (`large-n200`, convex, N = 200); an inline scenario of 4 million cells and 100
/// basis functions needs 4e8 and is refused.
pub const DEFAULT_WORK_BUDGET: f64 = 1.0e8;

/// Plans of a cheap planner (`Planner::is_cheap`: hover, Lloyd) and evaluations estimated at or
/// below this many work units run in the service's cheap lane (about 10 ms here): hover and
/// Lloyd need about 5e4 at N = 20 (`paper-n20`) and 1e6 at N = 200 (`large-n200`).
pub const CHEAP_WORK: f64 = 2.0e6;

/// Plans estimated at or below this many work units, by a planner whose estimate bounds its
/// work ([`Planner::work_is_bounded`]: no solver iterations), are computed on the async worker
/// that received the request, without a hop to a thread pool: the hop (a wake-up of another
/// thread and back) costs about as much as such a plan. A unit of a whole plan request took
/// 1.2-1.6 ns on the build machine at load 1.9, 2.2-2.5 ns while a build ran beside it
/// (`cargo bench --bench cost_calibration`), so an inline plan holds a worker at most about a
/// quarter of a millisecond. Hover, Lloyd and the DDPG policies at N = 20 on `paper-n20`
/// (2.7e4-7.4e4 units) are inline; at N = 200 nothing is.
pub const INLINE_WORK: f64 = 1.0e5;

/// Where the service computes a request's work.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lane {
    /// Work smaller than a hop to another thread ([`INLINE_WORK`]): computed on the async worker
    /// itself.
    Inline,
    /// Work about as costly as scoring a plan: its own threads, never behind a solver.
    Cheap,
    /// Solvers, networks over the inline size, inline scenarios, anything the service cannot
    /// estimate.
    Costly,
}

impl Lane {
    /// The lane of a request with this estimate.
    pub fn of(cheap: bool) -> Lane {
        if cheap {
            Lane::Cheap
        } else {
            Lane::Costly
        }
    }

    /// The lane of a plan: inline when the estimate is tiny and bounds the planner's work; the
    /// cheap lane when the planner is cheap (no solver, no network) and the estimate within
    /// [`CHEAP_WORK`]; else the costly lane.
    pub fn of_plan(planner: &dyn Planner, est: &WorkEstimate) -> Lane {
        if planner.work_is_bounded() && est.is_inline() {
            Lane::Inline
        } else if planner.is_cheap() && est.is_cheap() {
            Lane::Cheap
        } else {
            Lane::Costly
        }
    }
}

/// A request's estimated work, by part (work units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorkEstimate {
    /// Preparing an inline scenario's grid (0 for a loaded scenario).
    pub prepare: f64,
    /// Validating, stepping and scoring the swarm.
    pub score: f64,
    /// The planner's own work; `None` when the planner cannot estimate it.
    pub plan: Option<f64>,
}

impl WorkEstimate {
    /// Everything that is known (an unknown planner counts 0 here and runs in the costly lane).
    pub fn total(&self) -> f64 {
        self.prepare + self.score + self.plan.unwrap_or(0.0)
    }

    /// Whether the work is small enough for the cheap lane (and known: the planner could say).
    pub fn is_cheap(&self) -> bool {
        self.plan.is_some() && self.total() <= CHEAP_WORK
    }

    /// Whether the work is small enough to compute inline, on the async worker
    /// ([`INLINE_WORK`]; known: the planner could say).
    pub fn is_inline(&self) -> bool {
        self.plan.is_some() && self.total() <= INLINE_WORK
    }

    /// The refusal of a request over `budget`: which parts, and the budget.
    pub fn over_budget(&self, s: &Scenario, n: usize, budget: f64) -> Option<String> {
        let total = self.total();
        (total > budget).then(|| {
            let (nx, ny) = grid_dims(s);
            format!(
                "the request's estimated work is {total:.3e} units (N = {n} UAVs, {} grid cells, {} basis functions, M = {} samples a period: preparing {:.3e}, scoring {:.3e}, planning {:.3e}), above the service's budget of {budget:.3e} units a request; use fewer UAVs, basis functions or samples a period (f tau), or a larger metrics.cell",
                nx * ny,
                s.field.bases().len(),
                s.samples_per_period(),
                self.prepare,
                self.score,
                self.plan.unwrap_or(0.0),
            )
        })
    }
}

/// Cells along x and y of the scenario's metrics grid.
pub fn grid_dims(s: &Scenario) -> (usize, usize) {
    crate::model::metrics::grid_dims(&s.area, s.cell)
}

/// Work of validating, stepping and scoring a swarm of `n` UAVs in `s` (and, when `inline`,
/// preparing its grid first), with the planner's own estimate `plan`.
pub fn estimate(s: &Scenario, n: usize, inline: bool, plan: Option<f64>) -> WorkEstimate {
    let (nx, ny) = grid_dims(s);
    let cells = (nx * ny) as f64;
    let bases = s.field.bases().len() as f64;
    let nf = n as f64;
    let m = s.samples_per_period() as f64;
    let (cw, ch) = (s.area.width / nx as f64, s.area.height / ny as f64);
    let disc = ((2.0 * s.r_s / cw + 2.0) * (2.0 * s.r_s / ch + 2.0)).min(cells);
    let score = nf * bases
        + nf * m * bases
        + 2.0 * nf * disc
        + cells
        + ny as f64 * nf
        + 2.0 * nf * nf
        + nf * s.no_fly_zones.len() as f64;
    WorkEstimate {
        prepare: if inline { cells * bases } else { 0.0 },
        score,
        plan,
    }
}

/// Work of the field endpoint: `cells` cells of the field.
pub fn field_work(s: &Scenario, cells: usize) -> f64 {
    cells as f64 * s.field.bases().len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn estimates_of_the_bundled_scenarios_match_a_count_by_hand() {
        // paper-n20: 10 bases, 100 x 100 cells of 10 m, r_s 80 m (a disc spans 18 x 18 cells
        // at most), M = 4, no zones, N = 20:
        // N B + N M B + 2 N 324 + cells + ny N + 2 N^2 = 200 + 800 + 12960 + 10000 + 2000 + 800.
        let s = Scenario::bundled("paper-n20").unwrap();
        let e = estimate(&s, 20, false, Some(0.0));
        assert_eq!(e.score, 26_760.0);
        assert_eq!(e.prepare, 0.0);
        assert!(e.is_cheap());
        // Inline, the grid costs cells x bases more.
        assert_eq!(estimate(&s, 20, true, Some(0.0)).prepare, 100_000.0);
        // large-n200: 40 bases, 300 x 300 cells, N = 200:
        // 8000 + 32000 + 129600 + 90000 + 60000 + 80000.
        let l = Scenario::bundled("large-n200").unwrap();
        assert_eq!(estimate(&l, 200, false, None).score, 399_600.0);
        assert!(
            !estimate(&l, 200, false, None).is_cheap(),
            "an unknown planner is costly"
        );
        let over = estimate(&l, 200, false, Some(1e9));
        let msg = over.over_budget(&l, 200, DEFAULT_WORK_BUDGET).unwrap();
        assert!(msg.contains("budget of 1.000e8"), "{msg}");
        assert!(estimate(&l, 200, false, Some(0.0))
            .over_budget(&l, 200, DEFAULT_WORK_BUDGET)
            .is_none());
        // The planners' own parts: Lloyd's partition and centroids (2 cells + ny N), convex's
        // gradients, pairs, partition and solver.
        let lloyd = crate::planner::by_name("lloyd").unwrap();
        assert_eq!(lloyd.work(&s, 20), Some(22_000.0));
        assert!(lloyd.is_cheap());
        let convex = crate::planner::by_name("convex").unwrap();
        let c = convex.work(&l, 200).unwrap();
        let by_hand = 16_000.0 + 40_000.0 + 240_000.0 + 4000.0 * 200f64.powf(1.2);
        assert!((c - by_hand).abs() < 1e-6 * by_hand, "{c} vs {by_hand}");
        assert!(!convex.is_cheap());
    }

    #[test]
    fn plans_are_inline_only_when_tiny_and_bounded() {
        let small = Scenario::bundled("paper-n20").unwrap();
        let large = Scenario::bundled("large-n200").unwrap();
        let lane = |planner: &str, s: &Scenario| {
            let p = crate::planner::bundled_by_name(planner).unwrap();
            let n = s.start.len();
            Lane::of_plan(p.as_ref(), &estimate(s, n, false, p.work(s, n)))
        };
        assert_eq!(lane("hover", &small), Lane::Inline);
        assert_eq!(lane("lloyd", &small), Lane::Inline);
        assert_eq!(lane("ddpg", &small), Lane::Inline);
        assert_eq!(lane("ddpg:paper-n20", &small), Lane::Inline);
        // Convex's estimate is of typical solver iterations, not a bound: never inline.
        let convex = crate::planner::by_name("convex").unwrap();
        assert!(!convex.work_is_bounded());
        assert_eq!(lane("convex", &small), Lane::Costly);
        assert_eq!(lane("hover", &large), Lane::Cheap);
        assert_eq!(lane("lloyd", &large), Lane::Cheap);
        assert_eq!(lane("ddpg", &large), Lane::Costly);
        // An inline scenario's grid counts too: hover with it is over the inline size.
        let p = crate::planner::by_name("hover").unwrap();
        let est = estimate(&small, 20, true, p.work(&small, 20));
        assert_eq!(Lane::of_plan(p.as_ref(), &est), Lane::Cheap);
    }
}
