//! The interest field of docs/model.md (Eq. 1-2): a sum of Gaussian radial basis functions.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// A point or displacement in the area, metres (x east, y north).
pub type Vec2 = Vector2<f64>;

/// Whether the offset (dx, dy) lies within distance `r` (strictly inside when `strict`), for any
/// finite inputs: the squares are compared while they are finite, and the lengths themselves
/// (`hypot`, which does not overflow) when a square would be infinite.
pub fn within(dx: f64, dy: f64, r: f64, strict: bool) -> bool {
    let (d2, r2) = (dx * dx + dy * dy, r * r);
    let (d, r) = if d2.is_finite() && r2.is_finite() {
        (d2, r2)
    } else {
        (dx.hypot(dy), r)
    };
    if strict {
        d < r
    } else {
        d <= r
    }
}

/// One Gaussian radial basis function `beta * exp(-||p - q||^2 / (2 sigma^2))`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rbf {
    /// Centre q, east coordinate (m).
    pub x: f64,
    /// Centre q, north coordinate (m).
    pub y: f64,
    /// Width sigma (m), > 0.
    pub sigma: f64,
    /// Weight beta, > 0.
    pub beta: f64,
}

/// The interest field delta(p) = sum_k beta_k f_k(p).
#[derive(Debug, Clone, PartialEq)]
pub struct InterestField {
    bases: Vec<Rbf>,
}

impl InterestField {
    /// A field from its basis functions (validated by the scenario loader).
    pub fn new(bases: Vec<Rbf>) -> Self {
        InterestField { bases }
    }

    /// The basis functions, in file order.
    pub fn bases(&self) -> &[Rbf] {
        &self.bases
    }

    /// delta(p).
    pub fn value(&self, p: Vec2) -> f64 {
        self.bases
            .iter()
            .map(|b| {
                let dx = p.x - b.x;
                let dy = p.y - b.y;
                b.beta * (-(dx * dx + dy * dy) / (2.0 * b.sigma * b.sigma)).exp()
            })
            .sum()
    }

    /// grad delta(p) = sum_k -beta_k f_k(p) (p - q_k) / sigma_k^2.
    pub fn gradient(&self, p: Vec2) -> Vec2 {
        let mut g = Vec2::zeros();
        for b in &self.bases {
            let d = Vec2::new(p.x - b.x, p.y - b.y);
            let s2 = b.sigma * b.sigma;
            let f = b.beta * (-d.norm_squared() / (2.0 * s2)).exp();
            g -= d * (f / s2);
        }
        g
    }

    /// The largest value any point can have is at most sum(beta); used to normalise observations.
    pub fn beta_sum(&self) -> f64 {
        self.bases.iter().map(|b| b.beta).sum()
    }
}
