//! Coverage metrics on a grid (MODEL.md "Coverage metrics"): what users judge a plan by.
//!
//! Everything that depends only on the scenario (cell centres, the field at each centre, the total
//! interest mass) is computed once in [`CoverageGrid::new`], so a period costs
//! O(N (r_s / cell)^2) for the coverage shares and about O(cells) for the Lloyd cost (nearest UAV
//! found through a bucket grid).

use crate::field::{InterestField, Vec2};
use crate::scenario::Area;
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
        let nx = ((area.width / cell).round() as usize).max(1);
        let ny = ((area.height / cell).round() as usize).max(1);
        let cell_w = area.width / nx as f64;
        let cell_h = area.height / ny as f64;
        let mut density = Vec::with_capacity(nx * ny);
        for iy in 0..ny {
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

    /// The Voronoi owner (nearest UAV, lowest index on ties) of every cell, row-major.
    pub fn voronoi_owners(&self, positions: &[Vec2]) -> Vec<usize> {
        let mut owners = Vec::with_capacity(self.nx * self.ny);
        if positions.is_empty() {
            return owners;
        }
        let buckets = Buckets::new(
            positions,
            self.nx as f64 * self.cell_w,
            self.ny as f64 * self.cell_h,
        );
        for iy in 0..self.ny {
            for ix in 0..self.nx {
                owners.push(buckets.nearest(positions, self.centre(ix, iy)).0);
            }
        }
        owners
    }

    /// H(P) of Cortes et al. on the grid.
    pub fn lloyd_cost(&self, positions: &[Vec2]) -> f64 {
        if positions.is_empty() {
            return 0.0;
        }
        let buckets = Buckets::new(
            positions,
            self.nx as f64 * self.cell_w,
            self.ny as f64 * self.cell_h,
        );
        let mut h = 0.0;
        for iy in 0..self.ny {
            for ix in 0..self.nx {
                let (_, d2) = buckets.nearest(positions, self.centre(ix, iy));
                h += d2 * self.density[iy * self.nx + ix];
            }
        }
        h * self.cell_w * self.cell_h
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

/// UAV indices bucketed on a coarse grid, for nearest-UAV queries.
struct Buckets {
    size: f64,
    bx: usize,
    by: usize,
    cells: Vec<Vec<usize>>,
}

impl Buckets {
    fn new(positions: &[Vec2], width: f64, height: f64) -> Self {
        // About one UAV a bucket when they are spread out.
        let size = ((width * height) / positions.len() as f64).sqrt().max(1e-9);
        let bx = ((width / size).ceil() as usize).clamp(1, 4096);
        let by = ((height / size).ceil() as usize).clamp(1, 4096);
        let mut cells = vec![Vec::new(); bx * by];
        for (i, p) in positions.iter().enumerate() {
            let (cx, cy) = Self::index(p, size, bx, by);
            cells[cy * bx + cx].push(i);
        }
        Buckets {
            size,
            bx,
            by,
            cells,
        }
    }

    fn index(p: &Vec2, size: f64, bx: usize, by: usize) -> (usize, usize) {
        let cx = ((p.x / size).floor().max(0.0) as usize).min(bx - 1);
        let cy = ((p.y / size).floor().max(0.0) as usize).min(by - 1);
        (cx, cy)
    }

    /// (index, squared distance) of the UAV nearest q; lowest index among equals.
    fn nearest(&self, positions: &[Vec2], q: Vec2) -> (usize, f64) {
        let mut best = (usize::MAX, f64::INFINITY);
        let consider = |best: &mut (usize, f64), i: usize| {
            let d2 = (positions[i] - q).norm_squared();
            if d2 < best.1 || (d2 == best.1 && i < best.0) {
                *best = (i, d2);
            }
        };
        let (cx, cy) = Self::index(&q, self.size, self.bx, self.by);
        let max_ring = self.bx.max(self.by);
        for r in 0..=max_ring {
            // Scanning ring r costs about 8r buckets; past the swarm size a plain scan is cheaper.
            if (2 * r + 1) * (2 * r + 1) > positions.len() + 8 {
                for i in 0..positions.len() {
                    consider(&mut best, i);
                }
                return best;
            }
            let (x0, x1) = (cx as i64 - r as i64, cx as i64 + r as i64);
            let (y0, y1) = (cy as i64 - r as i64, cy as i64 + r as i64);
            for y in y0..=y1 {
                if y < 0 || y >= self.by as i64 {
                    continue;
                }
                let on_edge_row = y == y0 || y == y1;
                let mut x = x0;
                while x <= x1 {
                    if x >= 0 && x < self.bx as i64 {
                        for &i in &self.cells[y as usize * self.bx + x as usize] {
                            consider(&mut best, i);
                        }
                    }
                    // Inside rows only the two edge buckets belong to ring r.
                    x = if on_edge_row || x == x1 { x + 1 } else { x1 };
                }
            }
            // Every bucket beyond ring r is at least r * size away from q.
            let reach = r as f64 * self.size;
            if best.1 <= reach * reach {
                return best;
            }
        }
        best
    }
}
