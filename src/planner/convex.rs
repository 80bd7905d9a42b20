//! A convex receding-horizon planner: one second-order cone program (SOCP) per control period,
//! solved with clarabel.
//!
//! # Formulation
//!
//! Variables, 3 per UAV: the displacement `u_i` (m, 2 numbers) for the coming period and an
//! epigraph variable `t_i >= ||u_i||` (m), which is the distance flown, so the period's energy is
//! `e0 * t_i` (J) (`e_i = tau e0 v_i` with `v_i = ||u_i|| / tau`).
//!
//! Objective (minimised; every term is "reward units", the paper reward's scale):
//!
//! ```text
//! min  sum_i [ -w_I M g_i . u_i  +  (w_I M L_i / 2) ||u_i||^2  +  w_E e0 t_i  -  s_i . u_i
//!              +  w_H (m_i / m_avg) (||u_i||^2 - 2 (C_i - p_i) . u_i)  -  r_i . u_i ]
//! ```
//!
//! - `g_i = grad delta(p_i)`, `M` the samples a period: the interest of the new position,
//!   linearised (a UAV that moves by `u_i` then senses `M delta(p_i + u_i)` each period).
//! - `L_i`, the curvature term (on by default, `curvature = 1`): a local bound on the Hessian of
//!   delta over the trust region, `L_i = sum_k beta_k / sigma_k^2 * h(max(0, |p_i - q_k| - T) /
//!   sigma_k)`, where `h(x) = sup_{y >= x} exp(-y^2/2) max(|y^2 - 1|, 1)` bounds the Hessian of one
//!   Gaussian at distance `y sigma`. Then `g.u - L/2 |u|^2` is a lower bound on
//!   `delta(p + u) - delta(p)`, so the planner maximises a minorant of the true gain
//!   (majorise-minimise) instead of a linear model that always prefers a full trust-radius step.
//!   Measured effect is small (coverage_interest after 200 periods 0.731 with it, 0.691 without
//!   on paper-n20; 0.743 and 0.749 on urban-nofly-n20): the coverage term below already
//!   supplies curvature. `P` is diagonal (clarabel reads its upper triangle).
//! - `s_i`, the spreading term: for every pair closer than `d_th = sqrt(3) r_s` (the hexagonal
//!   spacing of Eq. 8), a linearised repulsion `w_S k_ij e_ij . (u_i - u_j)`, with `e_ij` the unit
//!   vector from j to i and `k_ij = (d_th - d_ij) / d_th` in (0, 1]. It is the gradient of the
//!   convex penalty `w_S sum (d_th - d_ij)^2 / (2 d_th)` over close pairs, i.e. it only pushes
//!   apart pairs that overlap more than a hexagonal packing; unlike the paper's S it never
//!   rewards drifting apart beyond d_th (which works against connectivity).
//! - coverage (Lloyd-cost majoriser, `w_coverage`): with `C_i` and `m_i` the interest-weighted
//!   centroid and mass of UAV i's Voronoi cell on the metrics grid (as in [`super::Lloyd`]) and
//!   `m_avg` the mean cell mass, `H_i(p_i + u) = H_i(p_i) - 2 m_i (C_i - p_i) . u + m_i |u|^2`
//!   holds exactly for the current partition, and re-partitioning after the move only lowers H,
//!   so the term is a convex upper bound on the Lloyd cost after the move (Cortes et al. 2004).
//!   Alone it gives Lloyd's step; with the cones below it is a connectivity-constrained Lloyd
//!   step. The paper's interest term I alone rewards sitting on peaks; this term spreads the
//!   swarm over the interest mass. Measured on paper-n20 after 200 periods: coverage_interest
//!   0.731 with it and 0.345 without, at the price of the paper's interest sum I over the
//!   episode (13.5k with it, 16.9k without) and twice the energy (65 kJ, 34 kJ). Set
//!   `w_coverage = 0` to plan for the paper's reward.
//! - disconnected UAVs (not reached from the sink over links `d <= r_c` at the start of the
//!   period) get an extra pull `w_R n_i . u_i` toward the nearest connected UAV (`n_i` the unit
//!   vector to it) as `r_i`; `w_R` is large, so they fly toward it at full speed until they rejoin.
//!
//! Constraints:
//! - trust region and speed limit: `||u_i|| <= t_i <= T`, `T = tau v_max (1 - 1e-9)` (one
//!   second-order cone and one linear row per UAV).
//! - area box: `0 <= p_i + u_i <= (W, H)` (linear).
//! - connectivity: `||(p_i + u_i) - (p_j + u_j)|| <= b_ij (1 - shrink)` on every edge of a spanning
//!   tree toward the sink of the current radio graph (one second-order cone per edge), with
//!   `b_ij = max(r_plan, min(d_ij, r_c) - a T)`: links are planned to stay within the planning
//!   radius `r_plan = r_c - link_margin`, and a tree edge now longer than that (after noise, or
//!   at a loose start) is pulled back by `a T` a period (`a = margin_approach`) until it is
//!   inside, never allowed to grow, and never beyond r_c. The tree is
//!   the minimum spanning tree of the sink's component (Prim from the sink), which minimises the
//!   longest tree edge and so leaves the most slack; a BFS tree is available
//!   ([`TreeKind::Bfs`]), but it pins the swarm (coverage_interest 0.264 against 0.731 on
//!   paper-n20). So a swarm connected before a period is connected after it, and its links
//!   end inside the margin once they are there.
//!   Disconnected UAVs are not constrained (see the pull above).
//! - the sink: `u_sink = 0` (zero cone) unless `scenario.sink_moves`.
//! - no-fly zones, linearised: for a zone (c, R) with `|p_i - c| <= T + R + margin`, the half-plane
//!   `n . (p_i + u_i - c) >= R + margin`, `n = (p_i - c) / |p_i - c|` (the tangent half-plane,
//!   an inner approximation of the outside of the circle). A UAV already inside must move out
//!   along n by `min(R + margin - |p_i - c|, T / 2)`, i.e. it is pushed out over one or more
//!   periods.
//!
//! # Status handling
//! `Solved` is used after verification; `AlmostSolved` likewise (the shrink margin on r_c absorbs
//! the reduced accuracy). Verification: the solution is finite, and the positions the
//! *commands* produce (speed and heading, clamped to the area, exactly as [`World::step`] moves)
//! keep every tree edge within its bound `b_ij` (a fixed sink is always commanded to hover). No-fly zones
//! are not re-verified (a zone is a collision, not a safety invariant here). Anything else (`MaxTime`,
//! `MaxIterations`, infeasible, numerical errors, failed verification) falls back to hover, which
//! is always safe for connectivity, with [`Plan::fallback`] saying why.

use super::{sanitize, Plan, PlanError, Planner};
use crate::model::connectivity::spanning_tree;
pub use crate::model::connectivity::{SpanningTree, TreeKind};
use crate::model::field::{InterestField, Vec2};
use crate::model::metrics::{idle_targets, IDLE_MASS_ON_BELIEF};
use crate::model::recovery;
use crate::model::swarm::Command;
use crate::model::SwarmState;
use crate::model::World;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

/// clarabel's solver status, as reported in [`ConvexReport::status`].
pub use clarabel::solver::SolverStatus as ConvexStatus;

/// Weights and solver settings of [`Convex`]. Objective terms are in reward units (the paper
/// reward's scale: interest sensed, and joules weighted like `w_energy`).
#[derive(Debug, Clone, PartialEq)]
pub struct ConvexConfig {
    /// w_I: weight of the linearised interest gain `M grad delta . u` (1/interest). Default 1
    /// (the paper reward's `w_interest`).
    pub w_interest: f64,
    /// w_E: weight of the energy `e0 t_i` (1/J). Default 0.001 (the paper reward's `w_energy`),
    /// so a metre costs 0.008 at e0 = 8 J/m.
    pub w_energy: f64,
    /// w_S: weight of the linearised repulsion between pairs closer than d_th (per metre of
    /// displacement). Default 0.02: a fully overlapping pair pushes with about half the pull of
    /// the steepest slope of a sigma = 50 m, beta = 1 Gaussian (M = 4).
    pub w_spread: f64,
    /// w_H: weight of the Lloyd-cost majoriser (per m^2 of displacement, for a UAV whose Voronoi
    /// cell holds the average mass). Default 0.001: 100 m from its centroid a UAV is pulled with
    /// 0.2 per metre, well above the 0.008 a metre costs in energy. 0 turns it off.
    pub w_coverage: f64,
    /// w_D: weight of the linearised disc-coverage gain, `w_D N grad S_i . u_i` with S the
    /// interest share within r_s of the swarm, each disc's rim smoothed over `disc_edge`
    /// ([`crate::model::metrics::CoverageGrid::smoothed_share_gradient`]); scaled by N so a
    /// weight means the same at every swarm size (a UAV's average share is 1/N). It aims the
    /// plan at the coverage metric itself: the Lloyd term pulls each UAV to its cell's
    /// centroid, which is not where its disc holds the most mass. 0 turns it off.
    pub w_disc: f64,
    /// The logistic scale of a disc's rim in the disc-coverage term (m): the rim's 12%-88% band
    /// is 4 times this wide. Default 2.5 (a 10 m band).
    pub disc_edge: f64,
    /// The step (m) the disc-coverage term alone would take a period: its gain is damped by
    /// `w_D N |grad S_i| / (2 disc_step) |u_i|^2`, so the UAVs step toward more covered mass
    /// instead of flying at full speed on a linear gain that turns with every period (which
    /// costs energy for little coverage). 0: undamped. Default 0.
    pub disc_step: f64,
    /// w_R: pull of a disconnected UAV toward its nearest connected UAV (per metre). Default 1,
    /// larger than any interest slope, so it flies back at full speed.
    pub w_rejoin: f64,
    /// Scale of the curvature (majorise-minimise) term `w_I M L_i / 2 |u_i|^2`; 0 turns it off
    /// (a purely linear objective). Default 1.
    pub curvature: f64,
    /// Relative shrink of r_c in the connectivity cones, so numerical slack cannot break a link.
    /// Default 1e-5 (1.6 mm at r_c = 160 m; with the default tolerances the longest link after a
    /// period was measured 1.5 mm inside r_c, whereas with 1e-6 the margin was only 0.06 mm).
    pub r_c_shrink: f64,
    /// a: how fast a tree edge longer than the planning radius `r_c - link_margin` is pulled
    /// back inside it, as a share of the distance a UAV flies in a period (tau v_max). Default
    /// 0.25 (5 m a period at 20 m/s): fast enough to restore a 10 m margin in two periods, slow
    /// enough that a UAV with several such edges can meet them all.
    pub margin_approach: f64,
    /// Whether a UAV cut off from the sink in the reported positions flies the shared recovery
    /// command ([`recovery::recovery_command`]: straight toward the nearest tightly connected
    /// UAV, at most v_max, to end `link_margin` inside r_plan of it) instead of the solver's
    /// move. Default true.
    pub recovery_override: bool,
    /// Clearance kept outside no-fly zones (m). Default 1.
    pub no_fly_margin: f64,
    /// Spanning tree for the connectivity cones. Default [`TreeKind::MinSpanning`].
    pub tree: TreeKind,
    /// Solver time limit per period (s). Default 0.5.
    pub time_limit_s: f64,
    /// Solver iteration limit. Default 100.
    pub max_iter: u32,
    /// Solver feasibility tolerance (clarabel `tol_feas`). Default 1e-6: clarabel's default
    /// 1e-8 is tighter than this problem needs and ended 27% of N = 200 solves `AlmostSolved`
    /// (1e-6: 0.5%), at no gain in the plan.
    pub tol_feas: f64,
    /// Solver duality-gap tolerances, absolute and relative. Default 1e-6.
    pub tol_gap: f64,
    /// Iterative refinement of clarabel's KKT solves (clarabel's own default is on: at most 10
    /// rounds to 1e-13 relative). Default off: compared over whole episodes (`cargo bench
    /// --bench convex_settings`, solving the same states both ways) it took 0.75x the solve
    /// time at N = 20 and 0.79x at N = 200, with the same iteration counts, no fallbacks either
    /// way, full connectivity, and `AlmostSolved` in 2 of 200 periods at N = 200 (1 with
    /// refinement); the displacements agreed within 1 cm at N = 20 and in 194 of 200 periods at
    /// N = 200.
    pub iterative_refinement: bool,
    /// On a belief of the field (a scenario whose `field_knowledge` is not `known`,
    /// [`crate::model::belief`]), `w_coverage` is multiplied by this. Default 30: the gradient
    /// of a belief at the UAVs is flat wherever the swarm has not been, so the Lloyd cost on
    /// the belief's grid (which carries the exploration bonus) has to lead.
    pub belief_coverage_scale: f64,
    /// On a belief, `w_spread` is multiplied by this. Default 0: the Voronoi term spreads the
    /// swarm already, and the repulsion held UAVs off the peaks they had found.
    pub belief_spread_scale: f64,
    /// A UAV whose Voronoi cell holds less than this share of the average cell's mass is idle:
    /// the Lloyd term pulls it, as if its cell held the average mass, toward the centroid of
    /// the nearest cell that holds more than the average. A Lloyd step leaves such a UAV where
    /// it is (no mass, no pull): in a swarm packed at its start most UAVs own no cell of the
    /// grid, and on explored empty ground they stay idle while the swarm's outer UAVs alone
    /// hold the ground beyond. 0 turns it off. Default 0.
    pub idle_mass: f64,
    /// `idle_mass` on a belief. Default 0.5: on the tuning fields it took blind convex from
    /// 0.78x to 0.94x of clairvoyant convex at N = 100 and from 0.49x to 0.88x at N = 200 (2.2
    /// and 3.2 km squares), and from 1.00x to 1.02x at N = 20; with the belief's share bonus
    /// ([`crate::model::belief::BeliefConfig::explore_share_weight`]) to 1.02x at N = 100 and
    /// 1.13x at N = 200, 1.00x at N = 20 (docs/blindness.md). 0.1 and 1 did worse everywhere.
    /// A threshold of 2 average masses for the full cells, so that a swarm near its Lloyd
    /// optimum would see no pulls, did worse at N = 20.
    pub belief_idle_mass: f64,
}

impl ConvexConfig {
    /// The weights to plan `world` with: these, or on a belief of the field, with
    /// `belief_coverage_scale` and `belief_spread_scale` applied.
    pub fn for_world(&self, world: &World) -> ConvexConfig {
        if world.scenario.field_knowledge == crate::model::belief::FieldKnowledge::Known {
            return self.clone();
        }
        ConvexConfig {
            w_coverage: self.w_coverage * self.belief_coverage_scale,
            w_spread: self.w_spread * self.belief_spread_scale,
            idle_mass: self.belief_idle_mass,
            ..self.clone()
        }
    }
}

impl Default for ConvexConfig {
    fn default() -> Self {
        ConvexConfig {
            w_interest: 1.0,
            w_energy: 0.001,
            w_spread: 0.02,
            w_coverage: 0.001,
            w_disc: 0.0,
            disc_edge: 2.5,
            disc_step: 0.0,
            w_rejoin: 1.0,
            curvature: 1.0,
            r_c_shrink: 1e-5,
            margin_approach: 0.25,
            recovery_override: true,
            no_fly_margin: 1.0,
            tree: TreeKind::MinSpanning,
            time_limit_s: 0.5,
            max_iter: 100,
            tol_feas: 1e-6,
            tol_gap: 1e-6,
            iterative_refinement: false,
            belief_coverage_scale: 30.0,
            belief_spread_scale: 0.0,
            idle_mass: 0.0,
            belief_idle_mass: IDLE_MASS_ON_BELIEF,
        }
    }
}

/// The convex receding-horizon planner (`convex`, and `convex-cvt` with
/// [`Convex::coverage_led`]'s weights).
#[derive(Debug, Clone)]
pub struct Convex {
    /// Weights and solver settings.
    pub config: ConvexConfig,
    name: &'static str,
}

impl Default for Convex {
    fn default() -> Self {
        Convex::new(ConvexConfig::default())
    }
}

/// What one convex solve did, beyond the plan.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvexReport {
    /// The plan (hover with `fallback` set when the solve could not be used).
    pub plan: Plan,
    /// clarabel's status, `None` when no solve ran (a single UAV, or a malformed problem).
    pub status: Option<SolverStatus>,
    /// The displacements the solver chose (m), before conversion to commands; empty when no
    /// solution was available.
    pub displacements: Vec<Vec2>,
    /// Solver iterations.
    pub iterations: u32,
    /// Solver wall time (s).
    pub solve_time_s: f64,
    /// Tree edges (child, parent) carrying connectivity cones.
    pub tree_edges: Vec<(usize, usize)>,
}

impl Convex {
    /// A convex planner with the given configuration.
    pub fn new(config: ConvexConfig) -> Self {
        Convex {
            config,
            name: "convex",
        }
    }

    /// `convex-cvt`: convex with the weights `convex` plans a belief with on every field
    /// (the Lloyd-cost majoriser at `belief_coverage_scale` times its weight, spreading at
    /// `belief_spread_scale`), so a blind `convex` can be compared with the same planner
    /// knowing the field; without the idle pull (`idle_mass` 0 on every field), so its
    /// measured figures (docs/planners.md) stand and its blind runs are blind convex without it.
    pub fn coverage_led() -> Self {
        let d = ConvexConfig::default();
        Convex {
            config: ConvexConfig {
                w_coverage: d.w_coverage * d.belief_coverage_scale,
                w_spread: d.w_spread * d.belief_spread_scale,
                belief_idle_mass: 0.0,
                belief_coverage_scale: 1.0,
                belief_spread_scale: 1.0,
                ..d
            },
            name: "convex-cvt",
        }
    }

    /// `convex-disc`: convex led by the disc-coverage term (`w_disc` 3000 on discs with a
    /// 2.5 m rim, damped to a 20 m step, the Lloyd-cost majoriser at 30 times its weight, no
    /// spreading term), the setting chosen on the tuning fields for coverage above Lloyd's at
    /// the least energy (docs/planners.md, "A connected expert against Lloyd").
    pub fn disc_led() -> Self {
        let d = ConvexConfig::default();
        Convex {
            config: ConvexConfig {
                w_coverage: d.w_coverage * 30.0,
                w_spread: 0.0,
                w_disc: 3000.0,
                disc_edge: 2.5,
                disc_step: 20.0,
                belief_coverage_scale: 1.0,
                belief_spread_scale: 1.0,
                belief_idle_mass: 0.0,
                ..d
            },
            name: "convex-disc",
        }
    }

    /// Plan one period and report the solver's status and raw solution.
    pub fn solve(&self, world: &World, state: &SwarmState) -> ConvexReport {
        let s = &world.scenario;
        let c = &self.config.for_world(world);
        let n = state.positions.len();
        let p = &state.positions;
        let sink = state.sink;
        let trust = s.tau * s.v_max * (1.0 - 1e-9);
        let hover = |reason: String| Plan {
            commands: vec![Command::HOVER; n],
            fallback: Some(reason),
        };

        let tree = spanning_tree(p, s.r_c, sink, c.tree);
        let connected: Vec<bool> = (0..n)
            .map(|i| i == sink || tree.parent[i].is_some())
            .collect();
        let tree_edges: Vec<(usize, usize)> = (0..n)
            .filter_map(|i| tree.parent[i].map(|j| (i, j)))
            .collect();
        let mut report = ConvexReport {
            plan: hover(String::new()),
            status: None,
            displacements: Vec::new(),
            iterations: 0,
            solve_time_s: 0.0,
            tree_edges: tree_edges.clone(),
        };
        if n == 0 {
            report.plan = Plan {
                commands: vec![],
                fallback: None,
            };
            return report;
        }
        let sink_fixed = !s.sink_moves;
        let movable = |i: usize| !(sink_fixed && i == sink);

        // Linear objective q and diagonal P.
        let nv = 3 * n;
        let mut q = vec![0.0; nv];
        let mut p_diag = vec![0.0; nv];
        let m = s.samples_per_period() as f64;
        for i in 0..n {
            let g = s.field.gradient(p[i]);
            q[3 * i] -= c.w_interest * m * g.x;
            q[3 * i + 1] -= c.w_interest * m * g.y;
            q[3 * i + 2] += c.w_energy * s.e0;
            if c.curvature > 0.0 {
                let l = curvature_bound(&s.field, p[i], trust);
                let h = c.curvature * c.w_interest * m * l;
                p_diag[3 * i] = h;
                p_diag[3 * i + 1] = h;
            }
        }
        // Spreading: pairs closer than d_th.
        let d_th = s.d_th();
        for i in 0..n {
            for j in i + 1..n {
                let d = p[i] - p[j];
                let dist = d.norm();
                if dist >= d_th {
                    continue;
                }
                let e = if dist > 1e-9 {
                    d / dist
                } else {
                    // Coincident: a deterministic direction from the indices.
                    let a = (i * 7919 + j * 104_729) as f64 * 2.399_963_229_728_653;
                    Vec2::new(a.cos(), a.sin())
                };
                let k = (d_th - dist) / d_th;
                let f = e * (c.w_spread * k);
                q[3 * i] -= f.x;
                q[3 * i + 1] -= f.y;
                q[3 * j] += f.x;
                q[3 * j + 1] += f.y;
            }
        }
        // Lloyd-cost majoriser: for the current Voronoi partition, H_i(p_i + u) = H_i(p_i)
        // - 2 m_i (C_i - p_i) . u + m_i |u|^2 exactly, an upper bound on H after the move.
        if c.w_coverage > 0.0 {
            let centroids = super::lloyd::Lloyd::centroids_and_masses(world, p);
            let mean = centroids.iter().map(|(_, m)| m).sum::<f64>() / n as f64;
            if mean > 0.0 {
                for (i, (ci, mi)) in centroids.iter().enumerate() {
                    if let Some(ci) = ci {
                        let w = c.w_coverage * mi / mean;
                        let d = ci - p[i];
                        q[3 * i] -= 2.0 * w * d.x;
                        q[3 * i + 1] -= 2.0 * w * d.y;
                        p_diag[3 * i] += 2.0 * w;
                        p_diag[3 * i + 1] += 2.0 * w;
                    }
                }
                if c.idle_mass > 0.0 {
                    for (i, target) in idle_targets(p, &centroids, c.idle_mass * mean, mean) {
                        if !movable(i) {
                            continue;
                        }
                        let d = target - p[i];
                        q[3 * i] -= 2.0 * c.w_coverage * d.x;
                        q[3 * i + 1] -= 2.0 * c.w_coverage * d.y;
                        p_diag[3 * i] += 2.0 * c.w_coverage;
                        p_diag[3 * i + 1] += 2.0 * c.w_coverage;
                    }
                }
            }
        }
        // Disc coverage: the smoothed share's gradient, linearised at the current positions.
        if c.w_disc > 0.0 {
            let grad = world.grid.smoothed_share_gradient(p, s.r_s, c.disc_edge);
            for (i, g) in grad.iter().enumerate() {
                let w = c.w_disc * n as f64;
                q[3 * i] -= w * g.x;
                q[3 * i + 1] -= w * g.y;
                if c.disc_step > 0.0 {
                    let h = w * g.norm() / c.disc_step;
                    p_diag[3 * i] += h;
                    p_diag[3 * i + 1] += h;
                }
            }
        }
        // Rejoin pull for disconnected UAVs.
        for i in 0..n {
            if connected[i] || !movable(i) {
                continue;
            }
            let nearest = (0..n)
                .filter(|&j| connected[j])
                .min_by(|&a, &b| {
                    (p[a] - p[i])
                        .norm_squared()
                        .total_cmp(&(p[b] - p[i]).norm_squared())
                })
                .expect("the sink is connected");
            let d = p[nearest] - p[i];
            if d.norm() > 1e-9 {
                let dir = d / d.norm();
                q[3 * i] -= c.w_rejoin * dir.x;
                q[3 * i + 1] -= c.w_rejoin * dir.y;
            }
        }

        // Constraints: A x + s = b, s in K. Rows are grouped by cone: zero, nonnegative, SOCs.
        let mut zero = Rows::default();
        let mut nonneg = Rows::default();
        let mut socs: Vec<Rows> = Vec::new();
        for (i, pi) in p.iter().enumerate() {
            let (ux, uy, t) = (3 * i, 3 * i + 1, 3 * i + 2);
            if !movable(i) {
                zero.push(&[(ux, 1.0)], 0.0);
                zero.push(&[(uy, 1.0)], 0.0);
            }
            // t_i <= T.
            nonneg.push(&[(t, 1.0)], trust);
            // Area box: -u <= p and u <= W - p.
            nonneg.push(&[(ux, -1.0)], pi.x);
            nonneg.push(&[(ux, 1.0)], s.area.width - pi.x);
            nonneg.push(&[(uy, -1.0)], pi.y);
            nonneg.push(&[(uy, 1.0)], s.area.height - pi.y);
            // ||u_i|| <= t_i: s = (t, ux, uy).
            let mut cone = Rows::default();
            cone.push(&[(t, -1.0)], 0.0);
            cone.push(&[(ux, -1.0)], 0.0);
            cone.push(&[(uy, -1.0)], 0.0);
            socs.push(cone);
            // No-fly zones.
            if movable(i) {
                for z in &s.no_fly_zones {
                    let cz = Vec2::new(z.x, z.y);
                    let d = pi - cz;
                    let dist = d.norm();
                    let need = z.radius + c.no_fly_margin.max(s.no_fly_clearance);
                    if dist > trust + need {
                        continue;
                    }
                    let nrm = if dist > 1e-9 {
                        d / dist
                    } else {
                        Vec2::new(1.0, 0.0)
                    };
                    // n . u >= min(need - dist, T / 2) when inside, else n . u >= need - dist.
                    let lower = if dist < need {
                        (need - dist).min(0.5 * trust)
                    } else {
                        need - dist
                    };
                    nonneg.push(&[(ux, -nrm.x), (uy, -nrm.y)], -lower);
                }
            }
        }
        let edge_bound = link_bounds(p, &tree_edges, s.r_c, s.r_plan(), c.margin_approach * trust);
        for (&(i, j), bound) in tree_edges.iter().zip(&edge_bound) {
            let d = p[i] - p[j];
            let mut cone = Rows::default();
            cone.push(&[], bound * (1.0 - c.r_c_shrink));
            cone.push(&[(3 * i, -1.0), (3 * j, 1.0)], d.x);
            cone.push(&[(3 * i + 1, -1.0), (3 * j + 1, 1.0)], d.y);
            socs.push(cone);
        }

        let mut cones = Vec::new();
        let mut all = Rows::default();
        if !zero.b.is_empty() {
            cones.push(SupportedConeT::ZeroConeT(zero.b.len()));
            all.append(zero);
        }
        cones.push(SupportedConeT::NonnegativeConeT(nonneg.b.len()));
        all.append(nonneg);
        for cone in socs {
            cones.push(SupportedConeT::SecondOrderConeT(cone.b.len()));
            all.append(cone);
        }
        let rows = all.b.len();
        let a = CscMatrix::new_from_triplets(rows, nv, all.i, all.j, all.v);
        let (pi, pj, pv): (Vec<usize>, Vec<usize>, Vec<f64>) = {
            let mut pi = Vec::new();
            let mut pv = Vec::new();
            for (k, v) in p_diag.iter().enumerate() {
                if *v > 0.0 {
                    pi.push(k);
                    pv.push(*v);
                }
            }
            (pi.clone(), pi, pv)
        };
        let pm = CscMatrix::new_from_triplets(nv, nv, pi, pj, pv);
        if a.check_format().is_err() || pm.check_format().is_err() {
            report.plan = hover("convex: malformed problem matrices".into());
            return report;
        }
        let settings = match DefaultSettingsBuilder::default()
            .verbose(false)
            .time_limit(c.time_limit_s)
            .max_iter(c.max_iter)
            .tol_feas(c.tol_feas)
            .tol_gap_abs(c.tol_gap)
            .tol_gap_rel(c.tol_gap)
            .iterative_refinement_enable(c.iterative_refinement)
            .build()
        {
            Ok(s) => s,
            Err(e) => {
                report.plan = hover(format!("convex: invalid solver settings: {e}"));
                return report;
            }
        };
        let mut solver = match DefaultSolver::new(&pm, &q, &a, &all.b, &cones, settings) {
            Ok(s) => s,
            Err(e) => {
                report.plan = hover(format!("convex: solver setup failed: {e}"));
                return report;
            }
        };
        if let Some(cancel) = crate::model::cancel::current() {
            // A cancelled job stops the iterations (then it hovers; the answer is discarded).
            solver.set_termination_callback(move |_| cancel.is_cancelled());
        }
        solver.solve();
        let sol = &solver.solution;
        report.status = Some(sol.status);
        report.iterations = sol.iterations;
        report.solve_time_s = sol.solve_time;
        match sol.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {}
            other => {
                report.plan = hover(format!("convex: solver status {other:?}; hovering"));
                return report;
            }
        }
        if sol.x.len() != nv || sol.x.iter().any(|v| !v.is_finite()) {
            report.plan = hover("convex: non-finite solution; hovering".into());
            return report;
        }
        let u: Vec<Vec2> = (0..n)
            .map(|i| Vec2::new(sol.x[3 * i], sol.x[3 * i + 1]))
            .collect();
        report.displacements = u.clone();
        let commands: Vec<Command> = (0..n)
            .map(|i| {
                if !movable(i) || u[i].norm() < SNAP_M {
                    Command::HOVER
                } else {
                    sanitize(Command::toward(u[i], s.tau, s.v_max), s.v_max)
                }
            })
            .collect();
        // Verify on the positions the commands actually produce.
        let next: Vec<Vec2> = (0..n)
            .map(|i| {
                s.area
                    .clamp(p[i] + commands[i].direction() * (s.tau * commands[i].speed))
            })
            .collect();
        for (&(i, j), bound) in tree_edges.iter().zip(&edge_bound) {
            let d = (next[i] - next[j]).norm();
            // (A NaN distance fails too.)
            if d.is_nan() || d > *bound {
                report.plan = hover(format!(
                    "convex: status {:?} but link {i}-{j} would be {d:.6} m > its bound {bound:.6} m (r_c = {} m); hovering",
                    sol.status, s.r_c
                ));
                return report;
            }
        }
        report.plan = Plan {
            commands: self.with_recovery(world, state, commands),
            fallback: None,
        };
        report
    }

    /// The commands with every UAV cut off from the sink in the reported positions flown by
    /// [`recovery::recovery_command`] toward the nearest tightly connected UAV (when
    /// `recovery_override`). Such a UAV carries no cone, so overriding it cannot break a tree
    /// edge; the solver's pull alone competes with the coverage terms and can stall far away.
    fn with_recovery(
        &self,
        world: &World,
        state: &SwarmState,
        mut commands: Vec<Command>,
    ) -> Vec<Command> {
        if !self.config.recovery_override {
            return commands;
        }
        for r in recovery::classify(world, &state.positions, state.sink) {
            let fixed_sink = r.uav == state.sink && !world.scenario.sink_moves;
            if r.kind == recovery::RecoveryKind::Disconnected && !fixed_sink {
                commands[r.uav] = recovery::recovery_command(world, &state.positions, &r);
            }
        }
        commands
    }
}

/// The longest each tree edge (i, j) may be after the period (m): the planning radius `r_plan`,
/// or for an edge already longer, its length (at most r_c) less `approach`, but not below r_plan.
pub fn link_bounds(
    positions: &[Vec2],
    edges: &[(usize, usize)],
    r_c: f64,
    r_plan: f64,
    approach: f64,
) -> Vec<f64> {
    edges
        .iter()
        .map(|&(i, j)| {
            let d = (positions[i] - positions[j]).norm().min(r_c);
            r_plan.max(d - approach).min(r_c)
        })
        .collect()
}

/// Displacements shorter than this (m) are sent as hover (solver noise, not a move).
const SNAP_M: f64 = 1e-4;

impl Planner for Convex {
    fn name(&self) -> &str {
        self.name
    }

    fn description(&self) -> String {
        if self.config.w_disc > 0.0 {
            return "convex led by the coverage metric itself (a smoothed disc-coverage gain and the Lloyd cost): at or above Lloyd's coverage on most fields with every UAV connected, at more energy than convex".into();
        }
        "receding-horizon second-order cone program (clarabel): interest, coverage and spreading against energy, connectivity kept by cones on a spanning tree; hovers when a solve fails".into()
    }

    fn plan(&self, world: &World, state: &SwarmState) -> Result<Plan, PlanError> {
        Ok(self.solve(world, state).plan)
    }

    fn work(&self, s: &crate::model::scenario::Scenario, n: usize) -> Option<f64> {
        // Gradients and curvature bounds, pairs and tree, the Lloyd partition, the zones, and
        // the solver (fitted to the planners bench: 0.7 ms at N = 20, 12 ms at N = 200).
        let (nx, ny) = crate::model::metrics::grid_dims(&s.area, s.cell);
        let (nf, b) = (n as f64, s.field.bases().len() as f64);
        let z = s.no_fly_zones.len() as f64;
        // The disc term visits each UAV's window of r_s + 8 rim scales.
        let disc = if self.config.w_disc > 0.0 {
            let r = s.r_s + 8.0 * self.config.disc_edge;
            nf * std::f64::consts::PI * r * r / (s.cell * s.cell)
        } else {
            0.0
        };
        Some(
            2.0 * nf * b
                + nf * nf
                + (2 * nx * ny + ny * n) as f64
                + nf * z
                + 4000.0 * nf.powf(1.2)
                + disc,
        )
    }

    fn recovers(&self) -> bool {
        true
    }
}

/// Sparse rows being assembled: triplets and right-hand sides.
#[derive(Default)]
struct Rows {
    i: Vec<usize>,
    j: Vec<usize>,
    v: Vec<f64>,
    b: Vec<f64>,
}

impl Rows {
    fn push(&mut self, coefs: &[(usize, f64)], rhs: f64) {
        let r = self.b.len();
        for &(col, val) in coefs {
            if val != 0.0 {
                self.i.push(r);
                self.j.push(col);
                self.v.push(val);
            }
        }
        self.b.push(rhs);
    }

    fn append(&mut self, other: Rows) {
        let off = self.b.len();
        self.i.extend(other.i.into_iter().map(|r| r + off));
        self.j.extend(other.j);
        self.v.extend(other.v);
        self.b.extend(other.b);
    }
}

/// `h(x) = sup_{y >= x} exp(-y^2/2) max(|y^2 - 1|, 1)`: a bound on the Hessian's spectral norm of
/// a unit Gaussian (in units of beta / sigma^2) at distance at least x sigma from its centre.
fn hessian_envelope(x: f64) -> f64 {
    let g = |y: f64| (-0.5 * y * y).exp() * (y * y - 1.0).abs().max(1.0);
    // g decreases on [0, 1], rises to its local maximum 2 exp(-3/2) at y = sqrt(3), then decays.
    let peak = 2.0 * (-1.5f64).exp();
    if x <= 3f64.sqrt() {
        g(x.max(0.0)).max(peak)
    } else {
        g(x)
    }
}

/// L_i: a bound on ||Hessian delta|| over the disc of radius `reach` around p.
pub fn curvature_bound(field: &InterestField, p: Vec2, reach: f64) -> f64 {
    field
        .bases()
        .iter()
        .map(|b| {
            let r = (p - Vec2::new(b.x, b.y)).norm();
            let x = (r - reach).max(0.0) / b.sigma;
            // A signed weight (a belief's mean, `model::belief`) curves as much either way.
            b.beta.abs() / (b.sigma * b.sigma) * hessian_envelope(x)
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 400 m square whose only interest lies near its east edge, with the sink in the middle,
    /// one UAV east of it (its Voronoi cell holds it all) and one west (an empty cell).
    fn east_patch(knowledge: crate::model::belief::FieldKnowledge) -> (World, SwarmState) {
        let text = r#"{
            "area": {"width": 400, "height": 400},
            "start": {"positions": [{"x": 200, "y": 200}, {"x": 260, "y": 200}, {"x": 150, "y": 200}]},
            "field": [{"x": 380, "y": 200, "sigma": 30, "beta": 1}]
        }"#;
        let mut s = crate::model::scenario::Scenario::from_json(text, "east").expect("valid");
        s.field_knowledge = knowledge;
        let mut world = World::new(s.clone());
        // Interest only on the east patch (the true field's tails cleared).
        let density: Vec<f64> = (0..world.grid.density().len())
            .map(|i| {
                let (gx, _) = world.grid.dims();
                let c = world.grid.centre(i % gx, i / gx);
                if c.x > 340.0 && (c.y - 200.0).abs() < 40.0 {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        world.grid = crate::model::metrics::CoverageGrid::from_density(&s.area, s.cell, density);
        let state = SwarmState::at_start(&world, s.start.clone());
        (world, state)
    }

    #[test]
    fn on_a_belief_an_idle_uav_heads_for_the_full_cell() {
        use crate::model::belief::FieldKnowledge;
        let (world, state) = east_patch(FieldKnowledge::Sensed);
        let plan = |cfg: ConvexConfig| {
            let r = Convex::new(cfg).solve(&world, &state);
            assert!(r.plan.fallback.is_none(), "{:?}", r.plan.fallback);
            r.displacements
        };
        let on = plan(ConvexConfig::default());
        let off = plan(ConvexConfig {
            belief_idle_mass: 0.0,
            ..ConvexConfig::default()
        });
        // UAV 2 (west, empty cell) flies east with the pull, and stays put without it.
        assert!(on[2].x > 5.0, "{:?}", on[2]);
        assert!(off[2].norm() < 1.0, "{:?}", off[2]);
        // Knowing the field, `idle_mass` (0 by default) applies, not `belief_idle_mass`.
        let (known, state) = east_patch(FieldKnowledge::Known);
        let with = Convex::default().solve(&known, &state).displacements;
        let without = Convex::new(ConvexConfig {
            belief_idle_mass: 0.0,
            ..ConvexConfig::default()
        })
        .solve(&known, &state)
        .displacements;
        assert_eq!(with, without);
        assert!(with[2].x < 1.0, "{:?}", with[2]);
    }
}
