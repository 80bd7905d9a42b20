//! A reactive potential field that sees only the rays (Khatib 1986 in its simplest form): a unit
//! pull towards the goal plus, for every ray shorter than the influence distance `d0`, a push
//! away from the ray's direction of `k (1/r - 1/d0) / r`; the UAV turns towards the resultant as
//! far as one step allows. It has no memory, so it can be trapped in a local minimum (a concave
//! cluster of buildings): what a learned policy and A* are compared with.

use super::{yaw_towards, NavError, NavInput, NavMemory, Navigator};
use crate::model::field::Vec2;
use crate::model::navigation::{relative_bearing, NavConfig};

/// The potential-field navigator.
#[derive(Debug, Clone)]
pub struct Potential {
    /// Flight and sensors.
    pub nav: NavConfig,
    /// Influence distance of an obstacle (m). Default 15 (or the ray range, if shorter).
    pub influence: f64,
    /// Repulsion gain (m^2). Default 60.
    pub gain: f64,
}

impl Potential {
    /// Default gains for `nav`.
    pub fn new(nav: NavConfig) -> Self {
        Potential {
            influence: nav.ray_range.min(15.0),
            gain: 60.0,
            nav,
        }
    }
}

impl Navigator for Potential {
    fn name(&self) -> &str {
        "potential"
    }

    fn description(&self) -> String {
        "reactive potential field over the ray readings (goal pull, obstacle push)".into()
    }

    fn config(&self) -> &NavConfig {
        &self.nav
    }

    fn yaw(&self, input: &NavInput, _memory: &mut NavMemory) -> Result<f64, NavError> {
        if input.rays.len() != self.nav.rays {
            return Err(NavError {
                code: "invalid_value",
                message: format!("{} rays, expected {}", input.rays.len(), self.nav.rays),
            });
        }
        // Work in the UAV's frame: x forward, y left.
        let b = relative_bearing(input.pos, input.heading, input.goal);
        let mut f = Vec2::new(b.cos(), b.sin());
        let d0 = self.influence;
        for (k, &r) in input.rays.iter().enumerate() {
            let r = r.max(0.1);
            if r < d0 {
                let a = self.nav.ray_offset(k);
                let push = self.gain * (1.0 / r - 1.0 / d0) / r;
                f -= Vec2::new(a.cos(), a.sin()) * push;
            }
        }
        let want = input.heading + f.y.atan2(f.x);
        Ok(yaw_towards(&self.nav, input.heading, want))
    }
}
