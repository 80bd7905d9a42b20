//! What a swarm believes of an interest field it was never told: a Bayesian fit of the field
//! to what its UAVs sensed, which planners can fly on in place of the true field.
//!
//! **The model.** The field is taken to be a sum of Gaussians of one width `l` (the length
//! scale) centred on a square lattice of spacing `l` over the area,
//! `f(x) = prior(x) + sum_j w_j phi_j(x)`, `phi_j(x) = exp(-|x - z_j|^2 / (2 l^2))`, cut to 0
//! beyond [`CUTOFF_LENGTHS`] `l` (so each observation touches a few dozen weights). The weights
//! have the prior `w ~ N(0, s_w^2 I)` (`s_w` = [`BeliefConfig::weight_std`]); `prior` is 0 when
//! nothing is known ([`FieldKnowledge::Sensed`]) and the scenario's field when it is a prior
//! ([`FieldKnowledge::Prior`]). This is the field's own model class (a sum of Gaussian RBFs),
//! and also a Gaussian process with a Gaussian kernel written in weight space.
//!
//! **Observations** are linear functionals of the field: a UAV's sensed value over a period is
//! the sum of the field at its M sample points (docs/model.md, Eq. 7), so it is observed as
//! `y = sum_k f(x_k) + e` with feature row `a = sum_k phi(x_k)`; one raw sample is the case
//! M = 1. The noise `e` has standard deviation `sqrt((M noise_floor)^2 + (noise_rel y)^2)`, so
//! a relative error on the sensor is expected rather than fitted; the defaults are wider than
//! a sensor's noise, to cover the belief's own error of representation too.
//!
//! **Information form.** The belief keeps `A = I / s_w^2 + sum a a^T / var` and
//! `b = sum a y / var`; the posterior mean of the weights solves `A w = b`. History costs nothing
//! beyond `A` and `b`: their size is fixed by the area and `l` ([`FieldBelief::bytes`]), whatever
//! the number of periods or UAVs. `A` is banded on the lattice (two weights are coupled only
//! when some observation touched both, at most `2 CUTOFF_LENGTHS l` plus one path apart), and
//! only its upper half-stencil is stored. The mean is solved by conjugate gradients with a
//! Jacobi preconditioner, warm-started from the last period's weights.
//!
//! **Forgetting** (fields that drift): each period first shrinks the information toward the
//! prior, `A <- lambda A + (1 - lambda) I / s_w^2`, `b <- lambda b`, so an observation `t`
//! periods old weighs `lambda^t`. `lambda` = 1 (the default) never forgets.
//!
//! **Uncertainty.** The standard deviation reported is `sqrt(sum_j phi_j(x)^2 / A_jj)`, the
//! posterior standard deviation with each weight's variance taken as its conditional one
//! (`1 / A_jj`): exact where nothing was observed (the prior's), and an underestimate near
//! data, where the weights are correlated. It serves to tell explored from unexplored ground
//! ([`BeliefMaps::unexplored_share`]) and to drive exploration, not as a calibrated interval.
//!
//! **Planning on the belief** ([`FieldBelief::planning_world`]): the planners are written for a
//! [`World`]; the belief's world has the belief's mean as its field (the lattice Gaussians with
//! their signed weights, plus the prior), and as its metrics-grid density the mean clipped at 0
//! plus an exploration bonus `(kappa(t) + kappa_u(u)) std`. `kappa(t) = explore_weight exp(-t /
//! explore_periods)` is off by default (measured, it parked UAVs on empty ground on a 1 km
//! square). `kappa_u(u) = explore_share_weight max(0, (u - u_0) / (1 - u_0))` grows with the
//! share u of the area still unexplored: on a small area the swarm soon sees half of it and
//! the bonus is gone; on a large one it keeps drawing the swarm out until it has.

use crate::model::field::{InterestField, Rbf, Vec2};
use crate::model::metrics::CoverageGrid;
use crate::model::scenario::Area;
use crate::model::World;
use serde::{Deserialize, Serialize};

/// How much of the interest field the planners are told.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FieldKnowledge {
    /// The field is known exactly (the scenario's field): every planner reads it. The default.
    #[default]
    Known,
    /// Nothing of the field is known: planners fly on what the swarm sensed
    /// ([`FieldBelief`], from a zero prior). The scenario's field is then only the simulator's
    /// truth (batch runs, training, the demo), which planners never read.
    Sensed,
    /// The scenario's field is a prior, corrected by what the swarm senses.
    Prior,
}

impl FieldKnowledge {
    /// The name as written in scenarios and requests.
    pub fn name(self) -> &'static str {
        match self {
            FieldKnowledge::Known => "known",
            FieldKnowledge::Sensed => "sensed",
            FieldKnowledge::Prior => "prior",
        }
    }

    /// The mode of a name ([`FieldKnowledge::name`]).
    pub fn parse(s: &str) -> Option<FieldKnowledge> {
        match s {
            "known" => Some(FieldKnowledge::Known),
            "sensed" => Some(FieldKnowledge::Sensed),
            "prior" => Some(FieldKnowledge::Prior),
            _ => None,
        }
    }
}

/// Features are cut to 0 beyond this many length scales (exp(-3.125) = 0.044 of the peak).
pub const CUTOFF_LENGTHS: f64 = 2.5;

/// The settings of a belief. Every field has a default ([`BeliefConfig::default`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BeliefConfig {
    /// l: the width of the belief's Gaussians and the spacing of their lattice (m), > 0.
    /// Default 50, the narrowest width of the generated scenarios' Gaussians (50-150 m): a
    /// belief can represent fields as wide or wider, and smooths narrower peaks.
    pub length_scale_m: f64,
    /// s_w: prior standard deviation of each weight, > 0. Default 0.5: with the lattice at
    /// spacing l, about 0.9 of prior standard deviation of the field at a point, the height of
    /// the scenarios' peaks (beta 0.5-1).
    pub weight_std: f64,
    /// Noise of one sample, absolute (interest units), >= 0. Default 0.05.
    pub noise_floor: f64,
    /// Noise of a sensed value relative to the value, >= 0. Default 0.5. Both stand for the
    /// sensor's noise plus the belief's own error (one width of Gaussians, cut off, cannot
    /// represent every field): set to a 10% sensor's 0.01 and 0.1, blind convex fell to 0.90x
    /// of its coverage under 10% noise on four tuning fields; at 0.05 and 0.5 it kept 0.98-1.0x
    /// with 0% and 10% noise and 0.90x with 20% (docs/blindness.md).
    pub noise_rel: f64,
    /// lambda: the weight kept each period of what was learned before, in (0, 1]. Default 1
    /// (a field that does not change; 0.95 tracked a plume drifting at 0.75 m/s).
    pub forgetting: f64,
    /// kappa_0: exploration bonus at the start, in units of the belief's standard deviation,
    /// >= 0. Default 0 (off): the mean's own reach beyond the samples (each Gaussian of the
    /// lattice extends 2.5 l) drew the swarm out fastest; on four tuning fields a bonus of 1
    /// decaying over 30 periods cost blind convex 13% of its coverage, a constant 0.5 (UCB)
    /// 21%, a constant 0.1 6% (`scripts/blindness-report.sh`, docs/blindness.md).
    pub explore_weight: f64,
    /// T: periods over which the exploration bonus decays by e, > 0. Default 30.
    pub explore_periods: f64,
    /// kappa_u: exploration bonus, in standard deviations, that grows with the share u of the
    /// area still unexplored ([`BeliefMaps::unexplored_share`]): `kappa_u max(0, (u - u_0) /
    /// (1 - u_0))` ([`FieldBelief::share_bonus`]), >= 0. Default 0.05. Unlike the bonus that
    /// decays with time, it is gone once the swarm has seen half the area (u_0), so it pulls a
    /// swarm out over a large area and leaves it to the peaks it found on a small one. With
    /// convex's idle pull ([`crate::planner::ConvexConfig::belief_idle_mass`]) it took blind
    /// convex from 0.78x to 1.02x of clairvoyant convex at N = 100 (2.2 km) and from 0.49x to
    /// 1.13x at N = 200 (3.2 km), and held 1.00x at N = 20 (1 km); 0.03 and 0.07 did about
    /// as well, 0.1 cost 1% at N = 20 (docs/blindness.md).
    pub explore_share_weight: f64,
    /// u_0: the unexplored share at or below which the share bonus is 0, in [0, 1). Default
    /// 0.5 (0.7 lost 8% at N = 100; 0.3 lost 2% at N = 20).
    pub explore_share_floor: f64,
    /// The share bonus is left off unexplored cells farther than this (m) from explored ones,
    /// so it lies on explored ground and a frontier band beyond, >= 0; 0 (the default) puts it
    /// on every cell. Measured, the band did worse on large areas than the bonus everywhere.
    pub explore_frontier_m: f64,
}

impl Default for BeliefConfig {
    fn default() -> Self {
        BeliefConfig {
            length_scale_m: 50.0,
            weight_std: 0.5,
            noise_floor: 0.05,
            noise_rel: 0.5,
            forgetting: 1.0,
            explore_weight: 0.0,
            explore_periods: 30.0,
            explore_share_weight: 0.05,
            explore_share_floor: 0.5,
            explore_frontier_m: 0.0,
        }
    }
}

impl BeliefConfig {
    /// The first setting out of range, as (field name, what it must be), or `None`.
    pub fn invalid(&self) -> Option<(&'static str, &'static str)> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        if !pos(self.length_scale_m) {
            return Some(("length_scale_m", "a finite number of metres > 0"));
        }
        if !pos(self.weight_std) {
            return Some(("weight_std", "a finite number > 0"));
        }
        if !nonneg(self.noise_floor) {
            return Some(("noise_floor", "a finite number >= 0"));
        }
        if !nonneg(self.noise_rel) {
            return Some(("noise_rel", "a finite number >= 0"));
        }
        if !(self.forgetting > 0.0 && self.forgetting <= 1.0) {
            return Some(("forgetting", "a number in (0, 1]"));
        }
        if !nonneg(self.explore_weight) {
            return Some(("explore_weight", "a finite number >= 0"));
        }
        if !pos(self.explore_periods) {
            return Some(("explore_periods", "a finite number of periods > 0"));
        }
        if !nonneg(self.explore_share_weight) {
            return Some(("explore_share_weight", "a finite number >= 0"));
        }
        if !(self.explore_share_floor >= 0.0 && self.explore_share_floor < 1.0) {
            return Some(("explore_share_floor", "a number in [0, 1)"));
        }
        if !nonneg(self.explore_frontier_m) {
            return Some(("explore_frontier_m", "a finite number of metres >= 0"));
        }
        None
    }
}

/// The longest spread of one observation's sample points that keeps its couplings inside the
/// stored stencil, in length scales; an observation spread wider is taken at its last point.
pub const MAX_SPAN_LENGTHS: f64 = 0.5;

/// Conjugate-gradient iterations of one period's solve, at most: 20 did as well as 60 on the
/// tuning fields (blind convex 0.997x and 1.001x of clairvoyant convex at 0% and 10% sensed noise,
/// against 0.984x and 0.996x), warm-started period after period, at a third of the cost.
pub const MAX_CG_ITERATIONS: usize = 20;

/// A period's solve stops once its residual has fallen to this share of what it was at the
/// solve's start (the new information of the period, on a warm start).
pub const PERIOD_RESIDUAL_DROP: f64 = 1e-3;

/// A swarm's belief of the field (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FieldBelief {
    config: BeliefConfig,
    /// The area the lattice covers.
    area: Area,
    /// The lattice: `nx` by `ny` weights at `(ix l, iy l)`.
    nx: usize,
    ny: usize,
    /// Stencil radius in lattice steps: weights up to `radius` steps apart (per axis) couple.
    radius: usize,
    /// Upper half of `A`: per weight, the entries toward the offsets of [`half_stencil`].
    precision: Vec<f64>,
    /// b.
    info: Vec<f64>,
    /// The posterior mean of the weights (the last solve).
    weights: Vec<f64>,
    /// Periods observed (each [`FieldBelief::advance_period`]).
    periods: u64,
    /// Observations taken.
    observations: u64,
}

/// The offsets (dx, dy) of the upper half-stencil of radius `r`: (0, 0), then dx > 0 on the
/// row dy = 0, then every dx on the rows dy > 0.
fn half_stencil(r: usize) -> Vec<(isize, isize)> {
    let r = r as isize;
    let mut out = vec![(0, 0)];
    out.extend((1..=r).map(|dx| (dx, 0)));
    for dy in 1..=r {
        out.extend((-r..=r).map(|dx| (dx, dy)));
    }
    out
}

/// A belief on a grid ([`FieldBelief::maps`]): each cell centre's value, row-major with y
/// outer, as the metrics grid.
#[derive(Debug, Clone, PartialEq)]
pub struct BeliefMaps {
    /// The mean, without the prior field.
    pub mean: Vec<f64>,
    /// The standard deviation (module docs).
    pub std: Vec<f64>,
    /// The prior's standard deviation: what `std` was before any observation.
    pub prior_std: Vec<f64>,
}

/// The distance from each cell's centre to the nearest cell of `mask` (row-major, y outer,
/// `gx` by `gy` cells of `cw` by `ch` m), along steps between the eight neighbouring cells
/// (a chamfer distance: exact along rows, columns and diagonals, up to 8% long in between).
/// Infinite everywhere when no cell is in `mask`.
pub fn distance_to(mask: &[bool], gx: usize, gy: usize, cw: f64, ch: f64) -> Vec<f64> {
    let diag = cw.hypot(ch);
    let mut d: Vec<f64> = mask
        .iter()
        .map(|m| if *m { 0.0 } else { f64::INFINITY })
        .collect();
    // Forward pass from the neighbours before a cell (left, below), then back from those after.
    for iy in 0..gy {
        for ix in 0..gx {
            let i = iy * gx + ix;
            let mut v = d[i];
            if ix > 0 {
                v = v.min(d[i - 1] + cw);
            }
            if iy > 0 {
                v = v.min(d[i - gx] + ch);
                if ix > 0 {
                    v = v.min(d[i - gx - 1] + diag);
                }
                if ix + 1 < gx {
                    v = v.min(d[i - gx + 1] + diag);
                }
            }
            d[i] = v;
        }
    }
    for iy in (0..gy).rev() {
        for ix in (0..gx).rev() {
            let i = iy * gx + ix;
            let mut v = d[i];
            if ix + 1 < gx {
                v = v.min(d[i + 1] + cw);
            }
            if iy + 1 < gy {
                v = v.min(d[i + gx] + ch);
                if ix + 1 < gx {
                    v = v.min(d[i + gx + 1] + diag);
                }
                if ix > 0 {
                    v = v.min(d[i + gx - 1] + diag);
                }
            }
            d[i] = v;
        }
    }
    d
}

impl BeliefMaps {
    /// The share of cells where the standard deviation is still above half the prior's:
    /// ground the swarm has not explored.
    pub fn unexplored_share(&self) -> f64 {
        let n = self.std.len().max(1) as f64;
        self.std
            .iter()
            .zip(&self.prior_std)
            .filter(|(a, b)| **a > 0.5 * **b)
            .count() as f64
            / n
    }

    /// Whether each cell is unexplored ([`BeliefMaps::unexplored_share`]).
    pub fn unexplored(&self) -> Vec<bool> {
        self.std
            .iter()
            .zip(&self.prior_std)
            .map(|(a, b)| *a > 0.5 * *b)
            .collect()
    }

    /// The cells within `width` metres of explored ground, on the grid of `area` at `cell`
    /// (the metrics grid these maps were made on): the explored cells and the unexplored ones
    /// whose centre lies within `width` of an explored cell's centre, by [`distance_to`].
    /// No cell while nothing is explored.
    pub fn within_reach(&self, area: &Area, cell: f64, width: f64) -> Vec<bool> {
        let (gx, gy) = crate::model::metrics::grid_dims(area, cell);
        let explored: Vec<bool> = self.unexplored().iter().map(|u| !u).collect();
        let d = distance_to(
            &explored,
            gx,
            gy,
            area.width / gx as f64,
            area.height / gy as f64,
        );
        d.into_iter().map(|d| d <= width).collect()
    }

    /// The belief's error against the true field on `truth`'s metrics grid (these maps must be
    /// on that grid): the root-mean-square difference of the mean (plus `prior`, the prior
    /// field on the grid, in `prior` mode) from the true density, over the true density's
    /// largest value (NRMSE). 0 for a field that is 0 everywhere and believed so.
    pub fn nrmse(&self, truth: &World, prior: Option<&[f64]>) -> f64 {
        let t = truth.grid.density();
        let mut sq = 0.0;
        for (i, (m, v)) in self.mean.iter().zip(t).enumerate() {
            let m = m + prior.map_or(0.0, |p| p[i]);
            sq += (m - v) * (m - v);
        }
        let rmse = (sq / t.len().max(1) as f64).sqrt();
        let scale = truth.grid.max_density();
        if scale > 0.0 {
            rmse / scale
        } else {
            rmse
        }
    }
}

impl FieldBelief {
    /// A belief of nothing yet over `area` (the prior alone). `config` must be valid
    /// ([`BeliefConfig::invalid`]).
    pub fn new(area: &Area, config: BeliefConfig) -> FieldBelief {
        debug_assert!(config.invalid().is_none(), "{:?}", config.invalid());
        let l = config.length_scale_m;
        let nx = (area.width / l).ceil() as usize + 1;
        let ny = (area.height / l).ceil() as usize + 1;
        let span = 2.0 * CUTOFF_LENGTHS + MAX_SPAN_LENGTHS;
        let radius = span.ceil() as usize;
        let s = half_stencil(radius).len();
        let mut precision = vec![0.0; nx * ny * s];
        let prior = 1.0 / (config.weight_std * config.weight_std);
        for j in 0..nx * ny {
            precision[j * s] = prior;
        }
        FieldBelief {
            config,
            area: *area,
            nx,
            ny,
            radius,
            precision,
            info: vec![0.0; nx * ny],
            weights: vec![0.0; nx * ny],
            periods: 0,
            observations: 0,
        }
    }

    /// The settings.
    pub fn config(&self) -> &BeliefConfig {
        &self.config
    }

    /// The area the belief covers.
    pub fn area(&self) -> &Area {
        &self.area
    }

    /// Periods observed so far.
    pub fn periods(&self) -> u64 {
        self.periods
    }

    /// Observations taken so far.
    pub fn observations(&self) -> u64 {
        self.observations
    }

    /// The lattice's size, weights along x and y.
    pub fn lattice(&self) -> (usize, usize) {
        (self.nx, self.ny)
    }

    /// Bytes the belief's numbers take (the information matrix's half-stencil, `b` and the
    /// weights, 8 bytes each): fixed by the area and the length scale. At l = 50 m, 300 kB for
    /// a 1 km square and 2.8 MB for a 3.2 km one.
    pub fn bytes(&self) -> usize {
        8 * (self.precision.len() + self.info.len() + self.weights.len())
    }

    /// Entries per weight of the half-stencil: 1 + r + r (2 r + 1).
    fn stencil_len(&self) -> usize {
        2 * self.radius * (self.radius + 1) + 1
    }

    /// The centre of weight j.
    fn centre(&self, j: usize) -> Vec2 {
        let l = self.config.length_scale_m;
        Vec2::new((j % self.nx) as f64 * l, (j / self.nx) as f64 * l)
    }

    /// Calls `visit(j, phi_j(p))` for every weight whose feature reaches p.
    fn features_at(&self, p: Vec2, mut visit: impl FnMut(usize, f64)) {
        let l = self.config.length_scale_m;
        let c = CUTOFF_LENGTHS * l;
        let range = |v: f64, n: usize| {
            let lo = ((v - c) / l).ceil().max(0.0) as usize;
            let hi = (((v + c) / l).floor().max(-1.0) + 1.0).min(n as f64) as usize;
            lo..hi
        };
        let inv = 1.0 / (2.0 * l * l);
        for iy in range(p.y, self.ny) {
            let dy = p.y - iy as f64 * l;
            for ix in range(p.x, self.nx) {
                let dx = p.x - ix as f64 * l;
                let d2 = dx * dx + dy * dy;
                if d2 < c * c {
                    visit(iy * self.nx + ix, (-d2 * inv).exp());
                }
            }
        }
    }

    /// The offset slot of the pair (j, k) in j's half-stencil when k >= j in stencil order;
    /// `None` when they are too far apart to be stored.
    fn slot(&self, j: usize, k: usize) -> Option<usize> {
        let r = self.radius as isize;
        let dx = (k % self.nx) as isize - (j % self.nx) as isize;
        let dy = (k / self.nx) as isize - (j / self.nx) as isize;
        if dx.abs() > r || dy.abs() > r {
            return None;
        }
        match dy {
            0 if dx >= 0 => Some(dx as usize),
            d if d > 0 => {
                Some(self.radius + 1 + (d as usize - 1) * (2 * self.radius + 1) + (dx + r) as usize)
            }
            _ => None,
        }
    }

    /// Starts a new period: what was learned before is kept at weight `forgetting` (module
    /// docs). Call once per control period, before its observations.
    pub fn advance_period(&mut self) {
        self.periods += 1;
        let lambda = self.config.forgetting;
        if lambda >= 1.0 {
            return;
        }
        let prior = 1.0 / (self.config.weight_std * self.config.weight_std);
        let s = self.stencil_len();
        for (j, row) in self.precision.chunks_mut(s).enumerate() {
            for v in row.iter_mut() {
                *v *= lambda;
            }
            row[0] += (1.0 - lambda) * prior;
            self.info[j] *= lambda;
        }
    }

    /// Takes one observation: `value` is the sum of the field at `points` (a UAV's sensed
    /// value over a period, at its M sample points; or one raw sample), less `prior_sum`, the
    /// prior field's sum at the same points (0 without a prior). Points spread wider than
    /// [`MAX_SPAN_LENGTHS`] length scales are taken as all at the last point. Non-finite
    /// values and an empty point list are ignored (the caller validates reports).
    pub fn observe(&mut self, points: &[Vec2], value: f64, prior_sum: f64) {
        let Some(last) = points.last() else {
            return;
        };
        if !(value.is_finite() && prior_sum.is_finite())
            || points.iter().any(|p| !p.x.is_finite() || !p.y.is_finite())
        {
            return;
        }
        let span = points
            .iter()
            .map(|p| (p - points[0]).norm())
            .fold(0.0, f64::max);
        let collapsed;
        let points = if span > MAX_SPAN_LENGTHS * self.config.length_scale_m {
            collapsed = vec![*last; points.len()];
            &collapsed[..]
        } else {
            points
        };
        // The feature row a = sum_k phi(x_k), as (weight, value) pairs.
        let mut row: Vec<(usize, f64)> = Vec::with_capacity(64);
        for p in points {
            self.features_at(*p, |j, v| match row.iter_mut().find(|(k, _)| *k == j) {
                Some((_, a)) => *a += v,
                None => row.push((j, v)),
            });
        }
        let m = points.len() as f64;
        let sd_floor = m * self.config.noise_floor;
        let sd_rel = self.config.noise_rel * value.abs();
        // A floor keeps an exact, noise-free observation from being weighted infinitely.
        let var = (sd_floor * sd_floor + sd_rel * sd_rel).max(1e-12);
        let y = value - prior_sum;
        let s = self.stencil_len();
        for &(j, aj) in &row {
            self.info[j] += aj * y / var;
            for &(k, ak) in &row {
                if let Some(slot) = self.slot(j, k) {
                    self.precision[j * s + slot] += aj * ak / var;
                }
            }
        }
        self.observations += 1;
    }

    /// `out = A x`, from the upper half-stencil (each stored entry used for (j, k) and (k, j)).
    /// `offsets`: [`half_stencil`] of the belief's radius.
    fn apply(&self, offsets: &[(isize, isize)], x: &[f64], out: &mut [f64]) {
        let s = self.stencil_len();
        let (nx, ny) = (self.nx as isize, self.ny as isize);
        let r = self.radius as isize;
        out.iter_mut().for_each(|v| *v = 0.0);
        for j in 0..self.nx * self.ny {
            let (jx, jy) = ((j % self.nx) as isize, (j / self.nx) as isize);
            let row = &self.precision[j * s..(j + 1) * s];
            let xj = x[j];
            let mut acc = row[0] * xj;
            // Rows whose whole stencil lies on the lattice skip the bounds checks.
            let interior = jx >= r && jx < nx - r && jy < ny - r;
            for (slot, &(dx, dy)) in offsets.iter().enumerate().skip(1) {
                let a = row[slot];
                if a == 0.0 {
                    continue;
                }
                let (kx, ky) = (jx + dx, jy + dy);
                if !interior && (kx < 0 || kx >= nx || ky >= ny) {
                    continue;
                }
                let k = (ky * nx + kx) as usize;
                acc += a * x[k];
                out[k] += a * xj;
            }
            out[j] += acc;
        }
    }

    /// Solves `A w = b` for the posterior mean, as a period's update does: preconditioned
    /// conjugate gradients from the last weights, until the residual is 1e-6 of `|b|` or
    /// [`PERIOD_RESIDUAL_DROP`] of what it was at the start of this solve, or after
    /// [`MAX_CG_ITERATIONS`]. Warm-started period after period, the solves go on converging
    /// where the last stopped. Returns the iterations taken.
    pub fn solve(&mut self) -> usize {
        self.solve_to(1e-6, PERIOD_RESIDUAL_DROP, MAX_CG_ITERATIONS)
    }

    /// [`FieldBelief::solve`] until the residual is `tolerance` of `|b|` or `drop` of its
    /// value at the start (0: no such stop), or after `max_iterations`.
    pub fn solve_to(&mut self, tolerance: f64, drop: f64, max_iterations: usize) -> usize {
        let n = self.nx * self.ny;
        let norm_b = self.info.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm_b == 0.0 {
            self.weights.iter_mut().for_each(|w| *w = 0.0);
            return 0;
        }
        let mut x = std::mem::take(&mut self.weights);
        let mut ax = vec![0.0; n];
        self.apply(&half_stencil(self.radius), &x, &mut ax);
        let offsets = half_stencil(self.radius);
        let s = self.stencil_len();
        let diag: Vec<f64> = (0..n).map(|j| self.precision[j * s]).collect();
        let mut r: Vec<f64> = (0..n).map(|j| self.info[j] - ax[j]).collect();
        let mut z: Vec<f64> = (0..n).map(|j| r[j] / diag[j]).collect();
        let mut p = z.clone();
        let mut rz: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
        let mut ap = vec![0.0; n];
        let norm_r0 = r.iter().map(|v| v * v).sum::<f64>().sqrt();
        let mut iterations = 0;
        while iterations < max_iterations {
            let norm_r = r.iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm_r <= tolerance * norm_b || norm_r <= drop * norm_r0 {
                break;
            }
            self.apply(&offsets, &p, &mut ap);
            let pap: f64 = p.iter().zip(&ap).map(|(a, b)| a * b).sum();
            if !(pap > 0.0) {
                break;
            }
            let alpha = rz / pap;
            for j in 0..n {
                x[j] += alpha * p[j];
                r[j] -= alpha * ap[j];
                z[j] = r[j] / diag[j];
            }
            let rz_new: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
            let beta = rz_new / rz;
            rz = rz_new;
            for j in 0..n {
                p[j] = z[j] + beta * p[j];
            }
            iterations += 1;
        }
        self.weights = x;
        iterations
    }

    /// The residual mean at p (without the prior): `sum_j w_j phi_j(p)`, from the last solve.
    pub fn mean_at(&self, p: Vec2) -> f64 {
        let mut sum = 0.0;
        self.features_at(p, |j, v| sum += self.weights[j] * v);
        sum
    }

    /// The standard deviation at p (module docs: each weight at its conditional variance).
    pub fn std_at(&self, p: Vec2) -> f64 {
        let s = self.stencil_len();
        let mut var = 0.0;
        self.features_at(p, |j, v| var += v * v / self.precision[j * s]);
        var.sqrt()
    }

    /// The prior's standard deviation at p (what [`FieldBelief::std_at`] is before any
    /// observation).
    pub fn prior_std_at(&self, p: Vec2) -> f64 {
        let mut sum = 0.0;
        self.features_at(p, |_, v| sum += v * v);
        self.config.weight_std * sum.sqrt()
    }

    /// The residual mean and the standard deviation at every cell centre of a grid of `area`
    /// at `cell` (the metrics grid; row-major, y outer), in one pass over the weights: each
    /// feature is separable, `phi = e_x(dx) e_y(dy)`, so a weight costs one `exp` per row and
    /// column it reaches.
    pub fn maps(&self, area: &Area, cell: f64) -> BeliefMaps {
        let (gx, gy) = crate::model::metrics::grid_dims(area, cell);
        let (cw, ch) = (area.width / gx as f64, area.height / gy as f64);
        let l = self.config.length_scale_m;
        let c = CUTOFF_LENGTHS * l;
        let inv = 1.0 / (2.0 * l * l);
        let s = self.stencil_len();
        let mut mean = vec![0.0; gx * gy];
        let mut var = vec![0.0; gx * gy];
        let mut prior_var = vec![0.0; gx * gy];
        let prior = self.config.weight_std * self.config.weight_std;
        let mut ex = Vec::new();
        let mut ey = Vec::new();
        for j in 0..self.nx * self.ny {
            let z = self.centre(j);
            let w = self.weights[j];
            let v = 1.0 / self.precision[j * s];
            // Cells whose centre (i + 0.5) cell lies within c of z.
            let cells = |zc: f64, size: f64, n: usize| {
                let lo = ((zc - c) / size - 0.5).ceil().max(0.0) as usize;
                let hi = ((((zc + c) / size - 0.5).floor() + 1.0).max(0.0) as usize).min(n);
                lo..hi.max(lo)
            };
            let (xs, ys) = (cells(z.x, cw, gx), cells(z.y, ch, gy));
            ex.clear();
            ex.extend(xs.clone().map(|ix| {
                let dx = (ix as f64 + 0.5) * cw - z.x;
                (dx * dx, (-dx * dx * inv).exp())
            }));
            ey.clear();
            ey.extend(ys.clone().map(|iy| {
                let dy = (iy as f64 + 0.5) * ch - z.y;
                (dy * dy, (-dy * dy * inv).exp())
            }));
            for (iy, &(dy2, fy)) in ys.zip(&ey) {
                let base = iy * gx;
                for (ix, &(dx2, fx)) in xs.clone().zip(&ex) {
                    if dx2 + dy2 < c * c {
                        let phi = fx * fy;
                        mean[base + ix] += w * phi;
                        var[base + ix] += v * phi * phi;
                        prior_var[base + ix] += prior * phi * phi;
                    }
                }
            }
        }
        BeliefMaps {
            mean,
            std: var.into_iter().map(f64::sqrt).collect(),
            prior_std: prior_var.into_iter().map(f64::sqrt).collect(),
        }
    }

    /// The exploration bonus now, in standard deviations: `kappa(t)` of the module docs.
    pub fn explore_bonus(&self) -> f64 {
        self.config.explore_weight * (-(self.periods as f64) / self.config.explore_periods).exp()
    }

    /// The share bonus in standard deviations when a share `unexplored` of the area is still
    /// unexplored: `kappa_u max(0, (u - u_0) / (1 - u_0))` ([`BeliefConfig::explore_share_weight`]).
    pub fn share_bonus(&self, unexplored: f64) -> f64 {
        let c = &self.config;
        c.explore_share_weight
            * ((unexplored - c.explore_share_floor) / (1.0 - c.explore_share_floor)).max(0.0)
    }

    /// The belief's mean as a field: the lattice's Gaussians with their signed weights
    /// (weights below 1e-9 in magnitude left out), after the prior's bases when `prior` is
    /// given. (Unlike the belief itself, these Gaussians are not cut off: their values differ
    /// from [`FieldBelief::mean_at`] by less than 5% of a weight.)
    pub fn mean_field(&self, prior: Option<&InterestField>) -> InterestField {
        let l = self.config.length_scale_m;
        let mut bases: Vec<Rbf> = prior.map(|f| f.bases().to_vec()).unwrap_or_default();
        for (j, &w) in self.weights.iter().enumerate() {
            if w.abs() > 1e-9 {
                let z = self.centre(j);
                bases.push(Rbf {
                    x: z.x,
                    y: z.y,
                    sigma: l,
                    beta: w,
                });
            }
        }
        InterestField::new(bases)
    }

    /// The world planners fly on (module docs): `truth`'s scenario with the belief's mean as
    /// its field and, on its metrics grid, the mean (plus `prior_density`, the prior field on
    /// that grid, when there is a prior) clipped at 0 plus the exploration bonus.
    pub fn planning_world(&self, truth: &World, knowledge: FieldKnowledge) -> World {
        let s = &truth.scenario;
        self.planning_world_on(&self.maps(&s.area, s.cell), truth, knowledge)
    }

    /// [`FieldBelief::planning_world`] from this belief's `maps` on `truth`'s metrics grid.
    pub fn planning_world_on(
        &self,
        maps: &BeliefMaps,
        truth: &World,
        knowledge: FieldKnowledge,
    ) -> World {
        let s = &truth.scenario;
        let (mut mean, std) = (maps.mean.clone(), &maps.std);
        let with_prior = knowledge == FieldKnowledge::Prior;
        if with_prior {
            for (m, p) in mean.iter_mut().zip(truth.grid.density()) {
                *m += p;
            }
        }
        let kappa = self.explore_bonus();
        let kappa_u = self.share_bonus(maps.unexplored_share());
        // Where the share bonus lies: every cell, or up to the frontier band.
        let c = &self.config;
        let band = (kappa_u > 0.0 && c.explore_frontier_m > 0.0)
            .then(|| maps.within_reach(&s.area, s.cell, c.explore_frontier_m));
        let density: Vec<f64> = mean
            .iter()
            .zip(std)
            .enumerate()
            .map(|(i, (m, sd))| {
                let on = band.as_ref().is_none_or(|b| b[i]);
                m.max(0.0) + (kappa + if on { kappa_u } else { 0.0 }) * sd
            })
            .collect();
        let mut scenario = s.clone();
        scenario.field = self.mean_field(with_prior.then_some(&s.field));
        World {
            grid: CoverageGrid::from_density(&s.area, s.cell, density),
            scenario,
        }
    }

    /// One control period of a swarm: starts the period ([`FieldBelief::advance_period`]),
    /// takes each UAV's sensed value as the sum of the field at its `samples` points along the
    /// straight path from `from[i]` to `to[i]` (clamped to `area`, as the model samples them),
    /// less the prior's sum there when `prior` is given, and solves. Returns the solve's
    /// iterations.
    pub fn observe_period(
        &mut self,
        area: &Area,
        from: &[Vec2],
        to: &[Vec2],
        sensed: &[f64],
        samples: usize,
        prior: Option<&InterestField>,
    ) -> usize {
        self.advance_period();
        let m = samples.max(1);
        let mut points = Vec::with_capacity(m);
        for ((a, b), y) in from.iter().zip(to).zip(sensed) {
            points.clear();
            points.extend((1..=m).map(|k| area.clamp(a + (b - a) * (k as f64 / m as f64))));
            let prior_sum = prior.map_or(0.0, |f| points.iter().map(|p| f.value(*p)).sum());
            self.observe(&points, *y, prior_sum);
        }
        self.solve()
    }
}

/// The belief of one closed-loop episode whose scenario does not know its field: what a blind
/// planner flies on (batch runs, training). It starts with what the swarm senses hovering where
/// it starts and takes in each period's sensed values along the paths flown.
#[derive(Debug, Clone)]
pub struct EpisodeBelief {
    /// What the swarm has learned.
    pub belief: FieldBelief,
    /// How much the planners are told (never [`FieldKnowledge::Known`]).
    pub knowledge: FieldKnowledge,
}

impl EpisodeBelief {
    /// `None` when `world`'s scenario knows its field; otherwise a belief that has taken in
    /// `start` (each UAV hovering at its position, having sensed `start.sensed`).
    pub fn new(world: &World, start: &crate::model::SwarmState) -> Option<EpisodeBelief> {
        let s = &world.scenario;
        if s.field_knowledge == FieldKnowledge::Known {
            return None;
        }
        let mut e = EpisodeBelief {
            belief: FieldBelief::new(&s.area, s.belief),
            knowledge: s.field_knowledge,
        };
        e.observe(world, &start.positions, &start.positions, &start.sensed);
        Some(e)
    }

    /// The world a blind planner flies on ([`FieldBelief::planning_world`]).
    pub fn planning_world(&self, world: &World) -> World {
        self.belief.planning_world(world, self.knowledge)
    }

    /// Takes in one period's sensed values, flown from `from` to `to` in `given` (whose field
    /// is the prior in `prior` mode). Returns the solve's iterations.
    pub fn observe(&mut self, given: &World, from: &[Vec2], to: &[Vec2], sensed: &[f64]) -> usize {
        let s = &given.scenario;
        let prior = (self.knowledge == FieldKnowledge::Prior).then_some(&s.field);
        self.belief
            .observe_period(&s.area, from, to, sensed, s.samples_per_period(), prior)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    fn area(w: f64, h: f64) -> Area {
        Area {
            width: w,
            height: h,
        }
    }

    /// phi_j(p) with the cutoff, written out from the module docs (not through the belief).
    fn feature(cfg: &BeliefConfig, centre: Vec2, p: Vec2) -> f64 {
        let l = cfg.length_scale_m;
        let d2 = (p - centre).norm_squared();
        if d2 < (CUTOFF_LENGTHS * l).powi(2) {
            (-d2 / (2.0 * l * l)).exp()
        } else {
            0.0
        }
    }

    #[test]
    fn the_stored_stencil_is_the_upper_half_of_the_square() {
        for r in 1..8 {
            let s = half_stencil(r);
            assert_eq!(s.len(), 2 * r * (r + 1) + 1);
            // With each offset's mirror, the full (2r+1)^2 square, the centre once.
            let mut all: Vec<(isize, isize)> =
                s.iter().flat_map(|&(x, y)| [(x, y), (-x, -y)]).collect();
            all.sort();
            all.dedup();
            assert_eq!(all.len(), (2 * r + 1) * (2 * r + 1));
        }
    }

    #[test]
    fn the_mean_solves_the_dense_normal_equations() {
        // A 250 m x 200 m area: a 6 x 5 lattice, small enough to write A out in full.
        let a = area(250.0, 200.0);
        let cfg = BeliefConfig::default();
        let mut belief = FieldBelief::new(&a, cfg);
        let (nx, ny) = belief.lattice();
        assert_eq!((nx, ny), (6, 5));
        let centres: Vec<Vec2> = (0..nx * ny)
            .map(|j| Vec2::new((j % nx) as f64 * 50.0, (j / nx) as f64 * 50.0))
            .collect();
        // Observations: four-sample path sums and raw samples, values of either sign.
        let obs: Vec<(Vec<Vec2>, f64)> = (0..40)
            .map(|k| {
                let t = k as f64;
                let start = Vec2::new((37.0 * t) % 250.0, (53.0 * t + 11.0) % 200.0);
                let step = Vec2::new(4.0 * (t * 0.7).cos(), 4.0 * (t * 0.7).sin());
                let m = if k % 3 == 0 { 1 } else { 4 };
                let pts: Vec<Vec2> = (1..=m).map(|i| a.clamp(start + step * i as f64)).collect();
                (pts, 0.8 * (t * 0.37).sin() + 0.3)
            })
            .collect();
        let n = nx * ny;
        let mut dense = DMatrix::<f64>::identity(n, n) / (cfg.weight_std * cfg.weight_std);
        let mut rhs = DVector::<f64>::zeros(n);
        for (pts, y) in &obs {
            belief.observe(pts, *y, 0.0);
            let row = DVector::from_iterator(
                n,
                centres
                    .iter()
                    .map(|c| pts.iter().map(|p| feature(&cfg, *c, *p)).sum::<f64>()),
            );
            let sd =
                ((pts.len() as f64 * cfg.noise_floor).powi(2) + (cfg.noise_rel * y).powi(2)).sqrt();
            dense += &row * row.transpose() / (sd * sd);
            rhs += &row * (*y / (sd * sd));
        }
        // Solved tightly: this checks the equations, not the period's tolerance.
        assert!(
            belief.solve_to(1e-12, 0.0, 1000) < 1000,
            "conjugate gradients did not converge"
        );
        let w = dense.cholesky().expect("positive definite").solve(&rhs);
        for p in [
            Vec2::new(10.0, 10.0),
            Vec2::new(120.0, 95.0),
            Vec2::new(240.0, 180.0),
        ] {
            let want: f64 = centres
                .iter()
                .zip(w.iter())
                .map(|(c, wj)| wj * feature(&cfg, *c, p))
                .sum();
            let got = belief.mean_at(p);
            assert!(
                (got - want).abs() < 1e-5 * (1.0 + want.abs()),
                "at {p:?}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn a_field_of_the_model_class_is_recovered_from_dense_samples() {
        // The truth: two Gaussians on lattice points at the belief's width, one of them negative
        // in weight is not a field, so both positive; sampled without noise on a 10 m grid.
        let a = area(400.0, 400.0);
        let cfg = BeliefConfig {
            noise_rel: 0.0,
            noise_floor: 1e-3,
            ..BeliefConfig::default()
        };
        let truth = InterestField::new(vec![
            Rbf {
                x: 150.0,
                y: 200.0,
                sigma: 50.0,
                beta: 0.9,
            },
            Rbf {
                x: 300.0,
                y: 100.0,
                sigma: 50.0,
                beta: 0.5,
            },
        ]);
        let mut belief = FieldBelief::new(&a, cfg);
        for iy in 0..40 {
            for ix in 0..40 {
                let p = Vec2::new(5.0 + 10.0 * ix as f64, 5.0 + 10.0 * iy as f64);
                belief.observe(&[p], truth.value(p), 0.0);
            }
        }
        // Conjugate gradients from zero: a few solves (as a few periods would) converge.
        for _ in 0..10 {
            belief.solve();
        }
        for p in [
            Vec2::new(150.0, 200.0),
            Vec2::new(300.0, 100.0),
            Vec2::new(50.0, 350.0),
            Vec2::new(230.0, 160.0),
        ] {
            let (got, want) = (belief.mean_at(p), truth.value(p));
            assert!((got - want).abs() < 0.03, "at {p:?}: {got} vs {want}");
        }
    }

    #[test]
    fn uncertainty_is_the_prior_far_from_data_and_falls_where_sensed() {
        let a = area(1000.0, 1000.0);
        let mut belief = FieldBelief::new(&a, BeliefConfig::default());
        let here = Vec2::new(500.0, 500.0);
        let far = Vec2::new(100.0, 900.0);
        assert!((belief.std_at(far) - belief.prior_std_at(far)).abs() < 1e-12);
        // A UAV hovering there for 100 periods.
        for _ in 0..100 {
            belief.observe(&[here; 4], 2.0, 0.0);
        }
        assert!(belief.std_at(here) < 0.2 * belief.prior_std_at(here));
        assert!((belief.std_at(far) - belief.prior_std_at(far)).abs() < 1e-12);
    }

    #[test]
    fn forgetting_returns_the_belief_to_its_prior() {
        let a = area(300.0, 300.0);
        let cfg = BeliefConfig {
            forgetting: 0.5,
            ..BeliefConfig::default()
        };
        let mut belief = FieldBelief::new(&a, cfg);
        let p = Vec2::new(150.0, 150.0);
        belief.advance_period();
        belief.observe(&[p; 4], 3.0, 0.0);
        belief.solve();
        let learned = belief.mean_at(p);
        assert!(learned > 0.5, "{learned}");
        for _ in 0..40 {
            belief.advance_period();
            belief.solve();
        }
        // 0.5^40 of the information is left.
        assert!(
            belief.mean_at(p).abs() < 1e-6 * learned,
            "{}",
            belief.mean_at(p)
        );
        assert!((belief.std_at(p) - belief.prior_std_at(p)).abs() < 1e-6);
    }

    #[test]
    fn the_planning_world_carries_the_mean_and_clips_it_at_zero() {
        let a = area(500.0, 500.0);
        let mut s = crate::model::scenario::Scenario::embedded_default();
        s.area = a;
        s.field_knowledge = FieldKnowledge::Sensed;
        let world = World::new(s);
        // Without the exploration bonus (the next test has it).
        let cfg = BeliefConfig {
            explore_share_weight: 0.0,
            ..BeliefConfig::default()
        };
        let mut belief = FieldBelief::new(&a, cfg);
        belief.observe(&[Vec2::new(100.0, 100.0); 4], 4.0, 0.0);
        belief.observe(&[Vec2::new(400.0, 400.0); 4], 0.0, 0.0);
        belief.solve();
        let planning = belief.planning_world(&world, FieldKnowledge::Sensed);
        assert!(planning.grid.density().iter().all(|d| *d >= 0.0));
        // The grid and the field agree with the belief's mean at a cell centre near the data.
        let (gx, _) = planning.grid.dims();
        let (ix, iy) = (10, 10);
        let c = planning.grid.centre(ix, iy);
        let mean = belief.mean_at(c);
        assert!((planning.grid.density()[iy * gx + ix] - mean.max(0.0)).abs() < 1e-12);
        assert!((planning.scenario.field.value(c) - mean).abs() < 0.05 * mean.abs().max(0.1));
        // The truth's field is not what the planners get.
        assert_ne!(planning.scenario.field, world.scenario.field);
    }

    #[test]
    fn new_settings_out_of_range_are_named() {
        let bad = |c: BeliefConfig| c.invalid().map(|(f, _)| f);
        let d = BeliefConfig::default();
        assert_eq!(bad(d), None);
        for (cfg, field) in [
            (
                BeliefConfig {
                    explore_share_weight: -0.1,
                    ..d
                },
                "explore_share_weight",
            ),
            (
                BeliefConfig {
                    explore_share_weight: f64::NAN,
                    ..d
                },
                "explore_share_weight",
            ),
            (
                BeliefConfig {
                    explore_share_floor: 1.0,
                    ..d
                },
                "explore_share_floor",
            ),
            (
                BeliefConfig {
                    explore_share_floor: -0.01,
                    ..d
                },
                "explore_share_floor",
            ),
            (
                BeliefConfig {
                    explore_frontier_m: f64::INFINITY,
                    ..d
                },
                "explore_frontier_m",
            ),
        ] {
            assert_eq!(bad(cfg), Some(field));
        }
        // The edges of the ranges are valid.
        let edge = BeliefConfig {
            explore_share_weight: 0.0,
            explore_share_floor: 0.0,
            explore_frontier_m: 0.0,
            ..d
        };
        assert_eq!(bad(edge), None);
    }

    #[test]
    fn the_share_bonus_ramps_from_the_floor_to_the_weight() {
        let cfg = BeliefConfig {
            explore_share_weight: 0.1,
            explore_share_floor: 0.6,
            ..BeliefConfig::default()
        };
        let b = FieldBelief::new(&area(100.0, 100.0), cfg);
        // 0.1 (u - 0.6) / 0.4, and 0 at or below 0.6.
        for (u, want) in [
            (1.0, 0.1),
            (0.8, 0.05),
            (0.7, 0.025),
            (0.6, 0.0),
            (0.2, 0.0),
        ] {
            assert!((b.share_bonus(u) - want).abs() < 1e-12, "u {u}");
        }
    }

    #[test]
    fn chamfer_distances_follow_rows_columns_and_diagonals() {
        // 4 x 3 cells of 10 m x 20 m, the mask at the lower-left cell.
        let mut mask = vec![false; 12];
        mask[0] = true;
        let d = distance_to(&mask, 4, 3, 10.0, 20.0);
        let diag = (10.0f64 * 10.0 + 20.0 * 20.0).sqrt();
        let want = [
            0.0,
            10.0,
            20.0,
            30.0,
            20.0,
            diag,
            diag + 10.0,
            diag + 20.0,
            40.0,
            diag + 20.0,
            2.0 * diag,
            2.0 * diag + 10.0,
        ];
        for (i, (got, want)) in d.iter().zip(want).enumerate() {
            assert!((got - want).abs() < 1e-9, "cell {i}: {got} vs {want}");
        }
        // A cell of the mask in the upper-right corner too: the nearer one counts.
        mask[11] = true;
        let d = distance_to(&mask, 4, 3, 10.0, 20.0);
        assert!((d[7] - 20.0).abs() < 1e-9 && (d[3] - 30.0).abs() < 1e-9);
        assert!(distance_to(&[false; 6], 3, 2, 1.0, 1.0)
            .iter()
            .all(|v| v.is_infinite()));
    }

    #[test]
    fn within_reach_takes_explored_cells_and_a_band_beyond() {
        // 6 x 1 cells of 10 m over 60 m x 10 m: cell 1 explored (std 0.4 of the prior's), the
        // rest not (0.9 of it).
        let prior = vec![1.0; 6];
        let mut std = vec![0.9; 6];
        std[1] = 0.4;
        let maps = BeliefMaps {
            mean: vec![0.0; 6],
            std,
            prior_std: prior,
        };
        assert!((maps.unexplored_share() - 5.0 / 6.0).abs() < 1e-12);
        // Centres 10 m apart: within 15 m of cell 1 are cells 0 and 2; within 20 m, 3 too.
        let got = maps.within_reach(&area(60.0, 10.0), 10.0, 15.0);
        assert_eq!(got, vec![true, true, true, false, false, false]);
        let got = maps.within_reach(&area(60.0, 10.0), 10.0, 20.0);
        assert_eq!(got, vec![true, true, true, true, false, false]);
    }

    #[test]
    fn the_share_bonus_lies_on_the_planning_grid_until_half_is_explored() {
        let a = area(500.0, 500.0);
        let mut s = crate::model::scenario::Scenario::embedded_default();
        s.area = a;
        s.field_knowledge = FieldKnowledge::Sensed;
        let world = World::new(s);
        let cfg = BeliefConfig {
            explore_share_weight: 0.2,
            explore_share_floor: 0.5,
            ..BeliefConfig::default()
        };
        let belief = FieldBelief::new(&a, cfg);
        // Nothing observed: all unexplored, the bonus is the full 0.2 prior standard deviations,
        // s_w sqrt(sum_j phi_j(c)^2) written out over the lattice.
        let planning = belief.planning_world(&world, FieldKnowledge::Sensed);
        let (gx, _) = planning.grid.dims();
        for (ix, iy) in [(3, 4), (25, 25), (49, 0)] {
            let c = planning.grid.centre(ix, iy);
            let mut sum = 0.0;
            for jy in 0..=10 {
                for jx in 0..=10 {
                    let z = Vec2::new(50.0 * jx as f64, 50.0 * jy as f64);
                    sum += feature(&cfg, z, c).powi(2);
                }
            }
            let want = 0.2 * cfg.weight_std * sum.sqrt();
            let got = planning.grid.density()[iy * gx + ix];
            assert!((got - want).abs() < 1e-9, "({ix}, {iy}): {got} vs {want}");
        }
        // The same belief after sensing zero over most of the area: no bonus is left.
        let mut seen = belief.clone();
        for iy in 0..25 {
            for ix in 0..25 {
                let p = Vec2::new(10.0 + 20.0 * ix as f64, 10.0 + 20.0 * iy as f64);
                seen.observe(&[p; 4], 0.0, 0.0);
            }
        }
        seen.solve();
        let maps = seen.maps(&a, world.scenario.cell);
        assert!(
            maps.unexplored_share() <= 0.5,
            "{}",
            maps.unexplored_share()
        );
        let planning = seen.planning_world(&world, FieldKnowledge::Sensed);
        for (d, m) in planning.grid.density().iter().zip(&maps.mean) {
            assert!((d - m.max(0.0)).abs() < 1e-12);
        }
    }
}
