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
    /// x of each column's cell centres, `(ix + 0.5) cell_w`.
    xs: Vec<f64>,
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
        let total_mass = density.iter().sum();
        CoverageGrid {
            nx,
            ny,
            cell_w,
            cell_h,
            density,
            total_mass,
            xs: (0..nx).map(|ix| (ix as f64 + 0.5) * cell_w).collect(),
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

    /// Sum of delta over all cells.
    pub fn total_mass(&self) -> f64 {
        self.total_mass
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
        self.for_each_nearest(positions, |cell, _, d2| {
            let d = self.density[cell];
            h += d2 * d;
            if d2 <= r2 {
                mass += d;
                count += 1;
            }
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
        // Cells come in row-major order: count the column and row instead of dividing.
        let (mut ix, mut iy) = (0, 0);
        self.for_each_nearest(positions, |k, o, _| {
            let d = self.density[k];
            mass[o] += d;
            moment[o] += self.centre(ix, iy) * d;
            ix += 1;
            if ix == self.nx {
                (ix, iy) = (0, iy + 1);
            }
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
        if positions.is_empty() {
            return;
        }
        let mut order: Vec<usize> = (0..positions.len()).collect();
        order.sort_by(|&a, &b| positions[a].x.total_cmp(&positions[b].x).then(a.cmp(&b)));
        // The sites in x order, in contiguous arrays: the envelope is rebuilt for every row.
        let sx: Vec<f64> = order.iter().map(|&i| positions[i].x).collect();
        let sy: Vec<f64> = order.iter().map(|&i| positions[i].y).collect();
        let sxx: Vec<f64> = sx.iter().map(|x| x * x).collect();
        let mut h = vec![0.0; order.len()];
        // f = h + x^2: the parabola (x' - x)^2 + h is x'^2 - 2 x x' + f.
        let mut f = vec![0.0; order.len()];
        let mut hull: Vec<usize> = Vec::with_capacity(order.len());
        let mut starts: Vec<f64> = Vec::with_capacity(order.len());
        for iy in 0..self.ny {
            let y = (iy as f64 + 0.5) * self.cell_h;
            for j in 0..order.len() {
                h[j] = (y - sy[j]) * (y - sy[j]);
                f[j] = h[j] + sxx[j];
            }
            hull.clear();
            starts.clear();
            for q in 0..order.len() {
                let (xq, hq) = (sx[q], h[q]);
                loop {
                    let Some(&t) = hull.last() else {
                        hull.push(q);
                        starts.push(f64::NEG_INFINITY);
                        break;
                    };
                    let xt = sx[t];
                    if xq == xt {
                        // Same column: the one nearer this row dominates the other everywhere.
                        if hq < h[t] {
                            hull.pop();
                            starts.pop();
                            continue;
                        }
                        break;
                    }
                    // Where q's parabola drops below t's.
                    let s = (f[q] - f[t]) / (2.0 * (xq - xt));
                    if s <= *starts.last().expect("starts has one entry per hull site") {
                        hull.pop();
                        starts.pop();
                        continue;
                    }
                    hull.push(q);
                    starts.push(s);
                    break;
                }
            }
            // Site hull[k] owns the cells with starts[k] < x <= starts[k + 1]: walk the hull's
            // segments and visit each one's run of cells without a comparison per cell.
            let row = iy * self.nx;
            let mut ix = 0;
            for (k, &i) in hull.iter().enumerate() {
                let end = match starts.get(k + 1) {
                    Some(&s) => self.first_column_right_of(s, ix),
                    None => self.nx,
                };
                let (px, hi, owner) = (sx[i], h[i], order[i]);
                for (jx, &x) in self.xs[ix..end].iter().enumerate() {
                    let dx = x - px;
                    visit(row + ix + jx, owner, dx * dx + hi);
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
        let guess = (s / self.cell_w + 0.5).floor();
        let mut e = if guess.is_finite() {
            (guess.max(0.0) as usize).clamp(from, self.nx)
        } else if s > 0.0 {
            self.nx
        } else {
            from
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

fn centre(ix: usize, iy: usize, w: f64, h: f64) -> Vec2 {
    Vec2::new((ix as f64 + 0.5) * w, (iy as f64 + 0.5) * h)
}
