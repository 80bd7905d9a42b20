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
    pub fn coverage(&self, positions: &[Vec2], r_s: f64) -> GridCoverage {
        let covered = self.covered_mask(positions, r_s);
        let mut mass = 0.0;
        let mut count = 0usize;
        for (c, d) in covered.iter().zip(&self.density) {
            if *c {
                mass += d;
                count += 1;
            }
        }
        let cells = (self.nx * self.ny) as f64;
        GridCoverage {
            coverage_interest: if self.total_mass > 0.0 {
                (mass / self.total_mass).min(1.0)
            } else {
                0.0
            },
            coverage_area: count as f64 / cells,
            lloyd_cost: self.lloyd_cost(positions),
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
        (mass / self.total_mass).min(1.0)
    }

    /// The Voronoi owner (nearest UAV) of every cell, row-major. Ties between equidistant UAVs
    /// go to one of them, deterministically.
    pub fn voronoi_owners(&self, positions: &[Vec2]) -> Vec<usize> {
        let mut owners = Vec::with_capacity(self.nx * self.ny);
        self.for_each_nearest(positions, |_, owner, _| owners.push(owner));
        owners
    }

    /// H(P) of Cortes et al. on the grid.
    pub fn lloyd_cost(&self, positions: &[Vec2]) -> f64 {
        let mut h = 0.0;
        self.for_each_nearest(positions, |cell, _, d2| h += d2 * self.density[cell]);
        h * self.cell_w * self.cell_h
    }

    /// Calls `visit(cell, nearest UAV, squared distance)` for every cell in row-major order.
    ///
    /// Exact nearest-site search exploiting the grid: along one row of cells the squared distance
    /// to UAV i is the parabola (x - x_i)^2 + (y - y_i)^2, so the row's nearest UAVs are the lower
    /// envelope of N parabolas (Felzenszwalb and Huttenlocher's distance transform), built in
    /// O(N) per row from the UAVs sorted by x. A period costs O(ny (N + nx)), not O(cells N).
    fn for_each_nearest(&self, positions: &[Vec2], mut visit: impl FnMut(usize, usize, f64)) {
        if positions.is_empty() {
            return;
        }
        let mut order: Vec<usize> = (0..positions.len()).collect();
        order.sort_by(|&a, &b| positions[a].x.total_cmp(&positions[b].x).then(a.cmp(&b)));
        let mut hull: Vec<usize> = Vec::with_capacity(positions.len());
        let mut starts: Vec<f64> = Vec::with_capacity(positions.len());
        let mut h = vec![0.0; positions.len()];
        for iy in 0..self.ny {
            let y = (iy as f64 + 0.5) * self.cell_h;
            for (i, p) in positions.iter().enumerate() {
                h[i] = (y - p.y) * (y - p.y);
            }
            hull.clear();
            starts.clear();
            for &q in &order {
                let (xq, hq) = (positions[q].x, h[q]);
                loop {
                    let Some(&t) = hull.last() else {
                        hull.push(q);
                        starts.push(f64::NEG_INFINITY);
                        break;
                    };
                    let (xt, ht) = (positions[t].x, h[t]);
                    if xq == xt {
                        // Same column: the one nearer this row dominates the other everywhere.
                        if hq < ht {
                            hull.pop();
                            starts.pop();
                            continue;
                        }
                        break;
                    }
                    // Where q's parabola drops below t's.
                    let s = ((hq + xq * xq) - (ht + xt * xt)) / (2.0 * (xq - xt));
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
            let mut k = 0;
            for ix in 0..self.nx {
                let x = (ix as f64 + 0.5) * self.cell_w;
                while k + 1 < hull.len() && starts[k + 1] < x {
                    k += 1;
                }
                let i = hull[k];
                let dx = x - positions[i].x;
                visit(iy * self.nx + ix, i, dx * dx + h[i]);
            }
        }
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
