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

/// Whether adding `beta * exp(arg)` (`arg <= 0`) to `sum` leaves `sum` unchanged, decided
/// without the `exp`, from the exponents alone: with `sum` normal in [2^e_s, 2^(e_s + 1)) and
/// |beta| < 2^(e_b + 1), a term below 2^(e_s - 54) is under half the spacing of the floats next to
/// `sum` and rounds away. `-arg log2(e) >= e_b - e_s + 58` puts the term below 2^(e_s - 56), two
/// powers of two of room for the rounding of `arg`, of the product and of `exp` (under one ulp).
/// A zero, subnormal or non-finite `sum`, or a NaN `arg`, is never negligible.
#[inline]
pub fn negligible(sum: f64, beta: f64, arg: f64) -> bool {
    let biased = |v: f64| ((v.to_bits() >> 52) & 0x7ff) as i64;
    let (e_s, e_b) = (biased(sum), biased(beta));
    if e_s == 0 || e_s == 0x7ff {
        return false;
    }
    -arg * std::f64::consts::LOG2_E >= (e_b - e_s + 58) as f64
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

    /// delta(p): the terms summed in file order, from -0.0 as `Iterator::sum` does.
    ///
    /// A term too small to change the sum so far is not evaluated: the sum is then the same
    /// float, bit for bit ([`negligible`]). Far from most of its bases (a large area of narrow
    /// Gaussians) most of the `exp` calls are skipped so.
    pub fn value(&self, p: Vec2) -> f64 {
        let mut sum = -0.0;
        for b in &self.bases {
            let dx = p.x - b.x;
            let dy = p.y - b.y;
            let arg = -(dx * dx + dy * dy) / (2.0 * b.sigma * b.sigma);
            if negligible(sum, b.beta, arg) {
                continue;
            }
            sum += b.beta * arg.exp();
        }
        sum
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
