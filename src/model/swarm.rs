//! One control period of swarm motion: straight-line moves clamped to the area, path sampling
//! (Eq. 7) and movement energy (Eq. 5-6).

use crate::model::field::{InterestField, Vec2};
use crate::model::scenario::Area;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// A command for one UAV for one control period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Command {
    /// Speed (m/s), in [0, v_max].
    pub speed: f64,
    /// Heading (rad), in [0, 2 pi), counter-clockwise from east.
    pub heading: f64,
}

impl Command {
    /// Hover: speed 0, heading 0.
    pub const HOVER: Command = Command {
        speed: 0.0,
        heading: 0.0,
    };

    /// The command that moves by `d` in one period of `tau` seconds at most `v_max`: speed
    /// `min(|d| / tau, v_max)`, heading of `d` normalised to [0, 2 pi). A zero `d` hovers.
    pub fn toward(d: Vec2, tau: f64, v_max: f64) -> Command {
        let len = d.norm();
        if !len.is_finite() || len <= 1e-12 {
            return Command::HOVER;
        }
        Command {
            speed: (len / tau).min(v_max),
            heading: normalize_heading(d.y.atan2(d.x)),
        }
    }

    /// Unit vector of the heading.
    pub fn direction(&self) -> Vec2 {
        Vec2::new(self.heading.cos(), self.heading.sin())
    }
}

/// Any finite angle mapped into [0, 2 pi). (`rem_euclid` alone can return exactly 2 pi for tiny
/// negative inputs; that case is folded to 0.)
pub fn normalize_heading(a: f64) -> f64 {
    let h = a.rem_euclid(TAU);
    if h >= TAU {
        0.0
    } else {
        h
    }
}

/// What one control period did to each UAV.
#[derive(Debug, Clone, PartialEq)]
pub struct Moved {
    /// Positions after the move (m).
    pub positions: Vec<Vec2>,
    /// phi_i, the sum of the M samples taken along each path (Eq. 7).
    pub sensed: Vec<f64>,
    /// e_i = tau e0 v_i (J), 0 for a forced-hover sink.
    pub energy_j: Vec<f64>,
}

/// The physical constants one period needs.
#[derive(Debug, Clone, Copy)]
pub struct Kinematics {
    /// The area moves are clamped to.
    pub area: Area,
    /// Control period (s).
    pub tau: f64,
    /// Energy per metre (J/m).
    pub e0: f64,
    /// Samples per period M.
    pub samples: usize,
}

/// Apply one control period. `commands[i]` moves UAV i; the caller has already validated speeds
/// and forced the sink to hover where the scenario says so.
pub fn step(
    kin: &Kinematics,
    field: &InterestField,
    positions: &[Vec2],
    commands: &[Command],
) -> Moved {
    assert_eq!(positions.len(), commands.len(), "one command per UAV");
    let n = positions.len();
    let mut out = Moved {
        positions: Vec::with_capacity(n),
        sensed: Vec::with_capacity(n),
        energy_j: Vec::with_capacity(n),
    };
    let m = kin.samples.max(1);
    // A cancelled job skips the sampling (the values are discarded) but keeps one entry per UAV.
    let cancel = crate::model::cancel::current();
    let cancelled = || cancel.as_ref().is_some_and(|c| c.is_cancelled());
    for (p, c) in positions.iter().zip(commands) {
        let travel = c.direction() * (kin.tau * c.speed);
        let mut phi = 0.0;
        // A hovering UAV takes all M samples at one point: the field is evaluated once and
        // added M times, the same sum as evaluating it at every sample.
        let hover_value =
            (travel.x == 0.0 && travel.y == 0.0).then(|| field.value(kin.area.clamp(*p)));
        for k in 1..=m {
            if k % 64 == 1 && cancelled() {
                break;
            }
            phi += match hover_value {
                Some(v) => v,
                None => field.value(kin.area.clamp(p + travel * (k as f64 / m as f64))),
            };
        }
        out.positions.push(kin.area.clamp(p + travel));
        out.sensed.push(phi);
        out.energy_j.push(kin.tau * kin.e0 * c.speed);
    }
    out
}
