//! Coverage metrics on a grid (docs/model.md "Coverage metrics"): what users judge a plan by.
//!
//! Everything that depends only on the scenario (cell centres, the field at each centre, the total
//! interest mass) is computed once in [`CoverageGrid::new`], so a period costs
//! O(N (r_s / cell)^2) for the coverage shares and O(rows (N + columns)) for the Lloyd cost.

use crate::model::field::{InterestField, Vec2};
use crate::model::scenario::Area;
use serde::{Deserialize, Serialize};

/// The coverage metrics of one swarm configuration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CoverageMetrics {
    /// Share of the field's interest mass in cells within r_s of some UAV, in [0, 1].
    pub coverage_interest: f64,
    /// Share of cells within r_s of some UAV, in [0, 1].
    pub coverage_area: f64,
    /// C / N, in [0, 1].
    pub connected_fraction: f64,
    /// H(P) = sum_i sum_{q in V_i} ||q - p_i||^2 delta(q) cell_area (Cortes et al. 2004), m^4 units
    /// of interest; lower is better.
    pub lloyd_cost: f64,
    /// Movement energy of the period (J).
    pub energy_j: f64,
    /// UAVs inside a no-fly zone.
    pub collisions: f64,
}

/// The grid cells' shares of the two coverage metrics and the Lloyd cost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridCoverage {
    /// See [`CoverageMetrics::coverage_interest`].
    pub coverage_interest: f64,
    /// See [`CoverageMetrics::coverage_area`].
    pub coverage_area: f64,
    /// See [`CoverageMetrics::lloyd_cost`].
    pub lloyd_cost: f64,
}

/// Cells along x and y of the grid of about `cell` metres over `area`: round(W / cell) x
/// round(H / cell), at least 1 x 1.
pub fn grid_dims(area: &Area, cell: f64) -> (usize, usize) {
    let nx = ((area.width / cell).round() as usize).max(1);
    let ny = ((area.height / cell).round() as usize).max(1);
    (nx, ny)
}

/// A grid of square-ish cells tiling the area, with the field precomputed at each centre.
#[derive(Debug, Clone)]
pub struct CoverageGrid {
    nx: usize,
    ny: usize,
    cell_w: f64,
    cell_h: f64,
    /// delta at each cell centre, row-major (y outer).
    density: Vec<f64>,
    total_mass: f64,
    /// The largest delta of a cell (0 for an empty or negative field).
    max_density: f64,
    /// x of each column's cell centres, `(ix + 0.5) cell_w`.
    xs: Vec<f64>,
    /// `1 / cell_w`, for estimates only.
    inv_cell_w: f64,
}

impl CoverageGrid {
    /// Cells of about `cell` metres: round(W / cell) x round(H / cell) cells that tile the area
    /// exactly, each valued at its centre.
    pub fn new(area: &Area, cell: f64, field: &InterestField) -> Self {
        let (nx, ny) = grid_dims(area, cell);
        let cell_w = area.width / nx as f64;
        let cell_h = area.height / ny as f64;
        let mut density = Vec::with_capacity(nx * ny);
        for iy in 0..ny {
            // A cancelled job fills the rest with zeros (the grid is discarded with the job).
            if crate::model::cancel::requested() {
                density.resize(nx * ny, 0.0);
                break;
            }
            for ix in 0..nx {
                density.push(field.value(centre(ix, iy, cell_w, cell_h)));
            }
        }
        Self::from_density(area, cell, density)
    }

    /// A grid of `area` at `cell` whose density is given, one value per cell in the order of
    /// [`CoverageGrid::density`] (row-major, y outer): a density that is not a sum of basis
    /// functions, such as what a swarm believes of the field ([`crate::model::belief`]).
    /// Panics unless there is one value per cell.
    pub fn from_density(area: &Area, cell: f64, density: Vec<f64>) -> Self {
        let (nx, ny) = grid_dims(area, cell);
        assert_eq!(density.len(), nx * ny, "one density value per cell");
        let cell_w = area.width / nx as f64;
        let cell_h = area.height / ny as f64;
        let total_mass = density.iter().sum();
        let max_density = density.iter().cloned().fold(0.0, f64::max);
        CoverageGrid {
            nx,
            ny,
            cell_w,
            cell_h,
            density,
            total_mass,
            max_density,
            xs: (0..nx).map(|ix| (ix as f64 + 0.5) * cell_w).collect(),
            inv_cell_w: 1.0 / cell_w,
        }
    }

    /// Cells along x and y.
    pub fn dims(&self) -> (usize, usize) {
        (self.nx, self.ny)
    }

    /// Cell edge lengths (m).
    pub fn cell_size(&self) -> (f64, f64) {
        (self.cell_w, self.cell_h)
    }

    /// The centre of cell (ix, iy).
    pub fn centre(&self, ix: usize, iy: usize) -> Vec2 {
        centre(ix, iy, self.cell_w, self.cell_h)
    }

    /// delta at each cell centre, row-major with y outer.
    pub fn density(&self) -> &[f64] {
        &self.density
    }

    /// Estimated bytes the grid holds (its cells and column centres).
    pub fn bytes(&self) -> usize {
        std::mem::size_of::<Self>() + 8 * (self.density.capacity() + self.xs.capacity())
    }

    /// Sum of delta over all cells.
    pub fn total_mass(&self) -> f64 {
        self.total_mass
    }

    /// The largest delta of a cell, at least 0.
    pub fn max_density(&self) -> f64 {
        self.max_density
    }

    /// Which cells lie within r_s of some UAV (row-major, y outer).
    pub fn covered_mask(&self, positions: &[Vec2], r_s: f64) -> Vec<bool> {
        let mut covered = vec![false; self.nx * self.ny];
        let r2 = r_s * r_s;
        for p in positions {
            if crate::model::cancel::requested() {
                break;
            }
            let (x0, x1) = self.index_range(p.x - r_s, p.x + r_s, self.cell_w, self.nx);
            let (y0, y1) = self.index_range(p.y - r_s, p.y + r_s, self.cell_h, self.ny);
            for iy in y0..y1 {
                let dy = (iy as f64 + 0.5) * self.cell_h - p.y;
                let row = iy * self.nx;
                for ix in x0..x1 {
                    let dx = (ix as f64 + 0.5) * self.cell_w - p.x;
                    if dx * dx + dy * dy <= r2 {
                        covered[row + ix] = true;
                    }
                }
            }
        }
        covered
    }

    /// Coverage shares and Lloyd cost of a configuration. An empty swarm covers nothing and has
    /// Lloyd cost 0 (no UAV owns a cell).
    ///
    /// One pass over the grid: a cell lies within r_s of some UAV exactly when it lies within
    /// r_s of its nearest UAV, so the nearest-UAV search that gives the Lloyd cost also decides
    /// coverage, and no covered-cell mask is built.
    pub fn coverage(&self, positions: &[Vec2], r_s: f64) -> GridCoverage {
        let r2 = r_s * r_s;
        let (mut mass, mut count, mut h) = (0.0, 0usize, 0.0);
        // Run by run, the sums held in registers; the same additions in the same order as a
        // visit per cell.
        self.for_each_run(positions, |r| {
            let cells = r.row + r.ix0..r.row + r.ix1;
            (mass, count, h) = cover_run(
                &self.xs[r.ix0..r.ix1],
                &self.density[cells],
                (r.px, r.hi, r2),
                (mass, count, h),
            );
        });
        let cells = (self.nx * self.ny) as f64;
        GridCoverage {
            coverage_interest: self.share_of_mass(mass),
            coverage_area: count as f64 / cells,
            lloyd_cost: h * self.cell_w * self.cell_h,
        }
    }

    /// `mass` as a share of the field's total mass, in [0, 1].
    fn share_of_mass(&self, mass: f64) -> f64 {
        if self.total_mass > 0.0 {
            (mass / self.total_mass).min(1.0)
        } else {
            0.0
        }
    }

    /// Share of the interest mass within r_s of some UAV (coverage_interest alone, without the
    /// Lloyd cost).
    pub fn interest_share(&self, positions: &[Vec2], r_s: f64) -> f64 {
        if positions.is_empty() || self.total_mass <= 0.0 {
            return 0.0;
        }
        let covered = self.covered_mask(positions, r_s);
        let mass: f64 = covered
            .iter()
            .zip(&self.density)
            .filter(|(c, _)| **c)
            .map(|(_, d)| d)
            .sum();
        self.share_of_mass(mass)
    }

    /// The gradient, at each UAV, of a smoothed interest share: the share of the mass within
    /// r_s of some UAV with each disc's rim a logistic of scale `edge` (m), cell g covered by
    /// UAV i with weight `s_ig = 1 / (1 + exp((|g - p_i| - r_s) / edge))` and by the swarm with
    /// `1 - prod_i (1 - s_ig)`. Its derivative in p_i is `P_g s_ig / edge` along the unit vector
    /// from p_i to g, with `P_g = prod_j (1 - s_jg)` the chance the cell is missed (the `1 - s_ig`
    /// of the chain rule cancels against the product over the others). Cells beyond `r_s + 8
    /// edge` of a UAV are left out (`s < 3.4e-4` there). Unlike the hard share, this is
    /// differentiable, so a planner can see which way a disc gains mass. Zero for a field of no
    /// mass; a UAV exactly on a cell centre takes no gradient from that cell.
    pub fn smoothed_share_gradient(&self, positions: &[Vec2], r_s: f64, edge: f64) -> Vec<Vec2> {
        let mut grad = vec![Vec2::zeros(); positions.len()];
        if self.total_mass <= 0.0 || !(edge > 0.0) {
            return grad;
        }
        let reach = r_s + 8.0 * edge;
        let reach2 = reach * reach;
        let logistic = |z: f64| 1.0 / (1.0 + z.exp());
        // P_g, the product of the misses of the UAVs that reach g.
        let mut missed = vec![1.0; self.nx * self.ny];
        self.for_each_reached(positions, reach, reach2, |_, cell, d| {
            missed[cell] *= logistic((r_s - d) / edge);
        });
        self.for_each_reached(positions, reach, reach2, |i, cell, d| {
            if d > 0.0 {
                let s = logistic((d - r_s) / edge);
                let g = self.centre(cell % self.nx, cell / self.nx);
                grad[i] +=
                    (g - positions[i]) * (self.density[cell] * missed[cell] * s / (edge * d));
            }
        });
        for g in &mut grad {
            *g /= self.total_mass;
        }
        grad
    }

    /// Every (UAV, cell) pair with the cell's centre within `reach` of the UAV, with their
    /// distance: `visit(uav, cell index, distance)`.
    fn for_each_reached(
        &self,
        positions: &[Vec2],
        reach: f64,
        reach2: f64,
        mut visit: impl FnMut(usize, usize, f64),
    ) {
        for (i, p) in positions.iter().enumerate() {
            let (x0, x1) = self.index_range(p.x - reach, p.x + reach, self.cell_w, self.nx);
            let (y0, y1) = self.index_range(p.y - reach, p.y + reach, self.cell_h, self.ny);
            for iy in y0..y1 {
                let dy = (iy as f64 + 0.5) * self.cell_h - p.y;
                for ix in x0..x1 {
                    let dx = (ix as f64 + 0.5) * self.cell_w - p.x;
                    let d2 = dx * dx + dy * dy;
                    if d2 <= reach2 {
                        visit(i, iy * self.nx + ix, d2.sqrt());
                    }
                }
            }
        }
    }

    /// The Voronoi owner (nearest UAV) of every cell, row-major. Ties between equidistant UAVs
    /// go to one of them, deterministically.
    pub fn voronoi_owners(&self, positions: &[Vec2]) -> Vec<usize> {
        let mut owners = Vec::with_capacity(self.nx * self.ny);
        self.for_each_nearest(positions, |_, owner, _| owners.push(owner));
        owners
    }

    /// Each UAV's Voronoi cell on the grid: its interest-weighted centroid (`None` for a cell of
    /// zero mass) and its mass, the sum of delta over its cells (interest units; multiply by the
    /// cell area for the integral).
    pub fn cell_centroids_and_masses(&self, positions: &[Vec2]) -> Vec<(Option<Vec2>, f64)> {
        let n = positions.len();
        let mut mass = vec![0.0; n];
        let mut moment = vec![Vec2::zeros(); n];
        // A run's cells all belong to one UAV: its sums are held in registers over the run, the
        // same additions in the same (row-major) order as a visit per cell.
        self.for_each_run(positions, |r| {
            let o = r.owner;
            let cells = r.row + r.ix0..r.row + r.ix1;
            let (m, mx, my) = moment_run(
                &self.xs[r.ix0..r.ix1],
                &self.density[cells],
                (r.iy as f64 + 0.5) * self.cell_h,
                (mass[o], moment[o].x, moment[o].y),
            );
            mass[o] = m;
            moment[o] = Vec2::new(mx, my);
        });
        (0..n)
            .map(|i| ((mass[i] > 0.0).then(|| moment[i] / mass[i]), mass[i]))
            .collect()
    }

    /// H(P) of Cortes et al. on the grid.
    pub fn lloyd_cost(&self, positions: &[Vec2]) -> f64 {
        let mut h = 0.0;
        self.for_each_nearest(positions, |cell, _, d2| h += d2 * self.density[cell]);
        h * self.cell_w * self.cell_h
    }

    /// Calls `visit(cell, nearest UAV, squared distance)` for every cell, in row-major order
    /// (cell `iy * nx + ix`, centre [`CoverageGrid::centre`]; callers may count rows and columns
    /// as the calls come).
    ///
    /// Exact nearest-site search exploiting the grid: along one row of cells the squared distance
    /// to UAV i is the parabola (x - x_i)^2 + (y - y_i)^2, so the row's nearest UAVs are the lower
    /// envelope of N parabolas (Felzenszwalb and Huttenlocher's distance transform), built in
    /// O(N) per row from the UAVs sorted by x. A period costs O(ny (N + nx)), not O(cells N).
    pub fn for_each_nearest(&self, positions: &[Vec2], mut visit: impl FnMut(usize, usize, f64)) {
        self.for_each_run(positions, |r| {
            for (jx, &x) in self.xs[r.ix0..r.ix1].iter().enumerate() {
                let dx = x - r.px;
                visit(r.row + r.ix0 + jx, r.owner, dx * dx + r.hi);
            }
        });
    }

    /// The cells of [`CoverageGrid::for_each_nearest`] as runs: along each row, in order, the
    /// columns `ix0..ix1` whose nearest UAV is `owner` (at most one run per UAV and row, none
    /// empty). Cell `row + ix` of a run is at squared distance `(xs[ix] - px)^2 + hi` from it.
    fn for_each_run(&self, positions: &[Vec2], mut run: impl FnMut(Run)) {
        if positions.is_empty() {
            return;
        }
        let mut order: Vec<usize> = (0..positions.len()).collect();
        order.sort_by(|&a, &b| positions[a].x.total_cmp(&positions[b].x).then(a.cmp(&b)));
        // The sites in x order, in contiguous arrays: the envelope is rebuilt for every row.
        let sx: Vec<f64> = order.iter().map(|&i| positions[i].x).collect();
        let sy: Vec<f64> = order.iter().map(|&i| positions[i].y).collect();
        let sxx: Vec<f64> = sx.iter().map(|x| x * x).collect();
        // Per site of this row: h = (y - y_i)^2 and f = h + x_i^2 (the parabola
        // (x' - x_i)^2 + h is x'^2 - 2 x_i x' + f).
        let mut hf = vec![(0.0, 0.0); order.len()];
        // The envelope so far: (site, its x, h and f, where it starts).
        let mut hull = vec![
            HullSite {
                site: 0,
                x: 0.0,
                h: 0.0,
                f: 0.0,
                start: 0.0,
            };
            order.len()
        ];
        for iy in 0..self.ny {
            let y = (iy as f64 + 0.5) * self.cell_h;
            for (j, v) in hf.iter_mut().enumerate() {
                let h = (y - sy[j]) * (y - sy[j]);
                *v = (h, h + sxx[j]);
            }
            let len = lower_envelope(&sx, &hf, &mut hull);
            let hull = &hull[..len];
            // Site hull[k] owns the cells with start[k] < x <= start[k + 1]: walk the hull's
            // segments, each one's run of cells without a comparison per cell.
            let row = iy * self.nx;
            let mut ix = 0;
            for (k, t) in hull.iter().enumerate() {
                let end = match hull.get(k + 1) {
                    Some(next) => self.first_column_right_of(next.start, ix),
                    None => self.nx,
                };
                if end > ix {
                    run(Run {
                        iy,
                        row,
                        ix0: ix,
                        ix1: end,
                        owner: order[t.site],
                        px: t.x,
                        hi: t.h,
                    });
                }
                ix = end;
                if ix == self.nx {
                    break;
                }
            }
        }
    }

    /// The first column at or after `from` whose centre lies strictly right of `s` (or `nx`):
    /// an estimate from the cell width, corrected by exact comparisons with the centres.
    fn first_column_right_of(&self, s: f64, from: usize) -> usize {
        // Any start inside [from, nx] is corrected to the same column (for a finite `s`; a NaN
        // or -inf `s` starts, and stays, at `from`), so the guess multiplies by the inverse cell
        // width and compares in f64 rather than dividing, flooring and clamping.
        let guess = s * self.inv_cell_w + 0.5;
        let mut e = if guess.is_nan() || guess < from as f64 {
            from
        } else if guess >= self.nx as f64 {
            self.nx
        } else {
            guess as usize
        };
        while e > from && self.xs[e - 1] > s {
            e -= 1;
        }
        while e < self.nx && self.xs[e] <= s {
            e += 1;
        }
        e
    }

    fn index_range(&self, lo: f64, hi: f64, size: f64, n: usize) -> (usize, usize) {
        let a = ((lo / size - 0.5).floor().max(0.0) as usize).min(n);
        let b = (((hi / size - 0.5).ceil() + 1.0).max(0.0) as usize).min(n);
        (a, b)
    }
}

/// [`CoverageGrid::coverage`]'s sums `(mass, count, h)` carried over one run of cells (centres
/// `xs`, densities `dens`) of the UAV at x `px` and squared distance `hi` from the row, for
/// `r2 = r_s^2`. Apart from the per-cell loop so the sums stay in registers.
#[inline(never)]
fn cover_run(
    xs: &[f64],
    dens: &[f64],
    (px, hi, r2): (f64, f64, f64),
    (mut mass, mut count, mut h): (f64, usize, f64),
) -> (f64, usize, f64) {
    for (&x, &d) in xs.iter().zip(dens) {
        let dx = x - px;
        let d2 = dx * dx + hi;
        h += d2 * d;
        if d2 <= r2 {
            mass += d;
            count += 1;
        }
    }
    (mass, count, h)
}

/// [`CoverageGrid::cell_centroids_and_masses`]'s sums `(mass, x moment, y moment)` of one UAV
/// carried over one run of cells (centres `xs` at height `y`, densities `dens`).
#[inline(never)]
fn moment_run(
    xs: &[f64],
    dens: &[f64],
    y: f64,
    (mut m, mut mx, mut my): (f64, f64, f64),
) -> (f64, f64, f64) {
    for (&x, &d) in xs.iter().zip(dens) {
        m += d;
        mx += x * d;
        my += y * d;
    }
    (m, mx, my)
}

/// The lower envelope of one row's parabolas `(x' - sx[q])^2 + h_q`, `hf[q] = (h_q, h_q +
/// sx[q]^2)`, sites in x order, into `hull` (room for every site); returns its length. Apart
/// from the row loop so its state stays in registers.
#[inline(never)]
fn lower_envelope(sx: &[f64], hf: &[(f64, f64)], hull: &mut [HullSite]) -> usize {
    let mut len = 0;
    for (q, (&xq, &(hq, fq))) in sx.iter().zip(hf).enumerate() {
        loop {
            if len == 0 {
                hull[0] = HullSite {
                    site: q,
                    x: xq,
                    h: hq,
                    f: fq,
                    start: f64::NEG_INFINITY,
                };
                len = 1;
                break;
            }
            let t = &hull[len - 1];
            if xq == t.x {
                // Same column: the one nearer this row dominates the other everywhere.
                if hq < t.h {
                    len -= 1;
                    continue;
                }
                break;
            }
            // Where q's parabola drops below t's.
            let s = (fq - t.f) / (2.0 * (xq - t.x));
            if s <= t.start {
                len -= 1;
                continue;
            }
            hull[len] = HullSite {
                site: q,
                x: xq,
                h: hq,
                f: fq,
                start: s,
            };
            len += 1;
            break;
        }
    }
    len
}

/// One site of a row's lower envelope ([`CoverageGrid::for_each_run`]).
#[derive(Clone, Copy)]
struct HullSite {
    /// Index in x order.
    site: usize,
    x: f64,
    h: f64,
    f: f64,
    start: f64,
}

/// A run of cells of one row with the same nearest UAV ([`CoverageGrid::for_each_run`]).
#[derive(Clone, Copy)]
struct Run {
    iy: usize,
    /// `iy * nx`, the index of the row's first cell.
    row: usize,
    ix0: usize,
    ix1: usize,
    owner: usize,
    /// The owner's x.
    px: f64,
    /// Its squared distance to the row's line of centres.
    hi: f64,
}

fn centre(ix: usize, iy: usize, w: f64, h: f64) -> Vec2 {
    Vec2::new((ix as f64 + 0.5) * w, (iy as f64 + 0.5) * h)
}

/// The share of the average Voronoi cell's mass under which a UAV flying on a belief is idle
/// ([`idle_targets`]): convex's default `belief_idle_mass`, and what the general policy's
/// features use on a belief (`learn::env::general`), so the policy sees the pull it imitates.
pub const IDLE_MASS_ON_BELIEF: f64 = 0.5;

/// The idle UAVs of a Voronoi partition and where they are sent (convex's `idle_mass`):
/// each UAV whose cell holds less than `idle` (mass), with the centroid of the cell nearest to
/// it (by its owner's position, not itself) among those holding more than `full`. None when no
/// cell holds more than `full`.
pub fn idle_targets(
    positions: &[Vec2],
    cells: &[(Option<Vec2>, f64)],
    idle: f64,
    full: f64,
) -> Vec<(usize, Vec2)> {
    let full_cells: Vec<(Vec2, Vec2)> = cells
        .iter()
        .zip(positions)
        .filter_map(|((c, m), p)| c.filter(|_| *m > full).map(|c| (*p, c)))
        .collect();
    let mut out = Vec::new();
    for (i, (p, (_, m))) in positions.iter().zip(cells).enumerate() {
        if *m >= idle {
            continue;
        }
        let nearest = full_cells
            .iter()
            .map(|(q, c)| ((q - p).norm_squared(), *c))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((_, c)) = nearest {
            out.push((i, c));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::field::Rbf;

    #[test]
    fn idle_uavs_are_sent_to_the_nearest_full_cell() {
        let p = [
            Vec2::new(0.0, 0.0),
            Vec2::new(5.0, 0.0),
            Vec2::new(-50.0, 0.0),
            Vec2::new(6.0, 0.0),
            Vec2::new(-60.0, 0.0),
        ];
        let cells = [
            (None, 0.0),
            (Some(Vec2::new(100.0, 0.0)), 10.0),
            (Some(Vec2::new(-200.0, 0.0)), 10.0),
            (Some(Vec2::new(6.0, 1.0)), 1.0),
            (Some(Vec2::new(-61.0, 0.0)), 3.0),
        ];
        // Idle below 2, full above 5: UAVs 0 and 3 are idle, both nearest to UAV 1 (5 m and
        // 1 m) of the full ones; UAV 4 (3) is neither.
        let got = idle_targets(&p, &cells, 2.0, 5.0);
        assert_eq!(
            got,
            vec![(0, Vec2::new(100.0, 0.0)), (3, Vec2::new(100.0, 0.0))]
        );
        // No cell full: nobody is sent anywhere.
        assert!(idle_targets(&p, &cells, 2.0, 20.0).is_empty());
    }

    /// The smoothed share written out over every cell, no cut-off: the reference the gradient is
    /// checked against by central differences.
    fn smoothed_share(grid: &CoverageGrid, positions: &[Vec2], r_s: f64, edge: f64) -> f64 {
        let (nx, ny) = grid.dims();
        let mut mass = 0.0;
        for iy in 0..ny {
            for ix in 0..nx {
                let g = grid.centre(ix, iy);
                let missed: f64 = positions
                    .iter()
                    .map(|p| 1.0 - 1.0 / (1.0 + (((g - p).norm() - r_s) / edge).exp()))
                    .product();
                mass += grid.density()[iy * nx + ix] * (1.0 - missed);
            }
        }
        mass / grid.total_mass()
    }

    fn field() -> InterestField {
        InterestField::new(vec![
            Rbf {
                x: 300.0,
                y: 400.0,
                sigma: 60.0,
                beta: 1.0,
            },
            Rbf {
                x: 650.0,
                y: 620.0,
                sigma: 110.0,
                beta: 0.6,
            },
        ])
    }

    #[test]
    fn smoothed_share_gradient_matches_central_differences() {
        let area = Area {
            width: 1000.0,
            height: 1000.0,
        };
        let grid = CoverageGrid::new(&area, 10.0, &field());
        // Overlapping discs, one alone on a slope, one far from any mass.
        let ps = vec![
            Vec2::new(330.0, 420.0),
            Vec2::new(380.0, 450.0),
            Vec2::new(600.0, 560.0),
            Vec2::new(950.0, 60.0),
        ];
        let (r_s, edge) = (80.0, 2.5);
        let grad = grid.smoothed_share_gradient(&ps, r_s, edge);
        let h = 1e-3;
        for i in 0..ps.len() {
            for axis in 0..2 {
                let mut up = ps.clone();
                let mut down = ps.clone();
                up[i][axis] += h;
                down[i][axis] -= h;
                let fd = (smoothed_share(&grid, &up, r_s, edge)
                    - smoothed_share(&grid, &down, r_s, edge))
                    / (2.0 * h);
                let tol = 1e-3 * fd.abs() + 1e-9;
                assert!(
                    (grad[i][axis] - fd).abs() <= tol,
                    "UAV {i} axis {axis}: gradient {} against central difference {fd}",
                    grad[i][axis]
                );
            }
        }
        // By hand: the UAV at (600, 560) sits south-west of the wide Gaussian's centre and west
        // of nothing else, so its disc gains mass moving north-east; the far one gains nothing.
        assert!(grad[2].x > 0.0 && grad[2].y > 0.0, "{:?}", grad[2]);
        assert!(grad[3].norm() < 1e-4 * grad[2].norm(), "{:?}", grad[3]);
    }

    #[test]
    fn smoothed_share_gradient_is_zero_without_mass() {
        let area = Area {
            width: 200.0,
            height: 200.0,
        };
        let grid = CoverageGrid::from_density(&area, 10.0, vec![0.0; 400]);
        let grad = grid.smoothed_share_gradient(&[Vec2::new(50.0, 50.0)], 80.0, 2.5);
        assert_eq!(grad, vec![Vec2::zeros()]);
    }
}
