//! Navigators: one UAV through a city to a goal at constant speed, one yaw command per step.
//!
//! - [`astar`]: A* on a grid of the known map, followed by pure pursuit (the upper bound a
//!   reactive policy is compared with);
//! - [`potential`]: a reactive potential field that sees only the rays;
//! - [`learned`]: trained DQN, DDPG and RDPG navigators, and the bundled ones compiled into the
//!   binary.
//!
//! [`fly`] runs one transit with any navigator; the service (`POST /v1/navigate`) and the
//! held-out evaluation (`skycover nav-eval`) both call [`Navigator::yaw`].

pub mod astar;
pub mod learned;
pub mod potential;

use crate::model::city::{City, Transit};
use crate::model::field::Vec2;
use crate::model::navigation::{observation, NavConfig, NavState, Outcome};
use std::collections::VecDeque;

/// What a navigator sees at one step.
#[derive(Debug, Clone, Copy)]
pub struct NavInput<'a> {
    /// Position (m).
    pub pos: Vec2,
    /// Heading (radians, counter-clockwise from east).
    pub heading: f64,
    /// Goal (m).
    pub goal: Vec2,
    /// Ray ranges (m), [`NavConfig::rays`] of them.
    pub rays: &'a [f64],
    /// The map, when known (A* needs it; the others ignore it).
    pub city: Option<&'a City>,
}

/// What a navigator keeps between the steps of one transit.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NavMemory {
    /// Recent LSTM inputs (observation and previous yaw command), oldest first.
    pub history: VecDeque<Vec<f32>>,
    /// The previous yaw command in [-1, 1].
    pub prev_yaw: f32,
    /// A planned flight (A*).
    pub path: Option<PlannedFlight>,
    /// Steps answered in this transit.
    pub steps: usize,
}

/// A flight planned step by step: the states it passes and the command at each.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedFlight {
    /// The goal it was planned for.
    pub goal: Vec2,
    /// Position and heading before each step.
    pub states: Vec<(Vec2, f64)>,
    /// The yaw command of each step.
    pub commands: Vec<f64>,
}

/// Why a navigator cannot answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct NavError {
    /// Machine-readable kind (`map_required`, `no_path`, `invalid_value`).
    pub code: &'static str,
    /// What was wrong.
    pub message: String,
}

/// A navigator behind one interface.
pub trait Navigator: Send + Sync {
    /// The name clients select it by.
    fn name(&self) -> &str;
    /// One line on what it does.
    fn description(&self) -> String;
    /// The flight and sensor settings it was built (or trained) for.
    fn config(&self) -> &NavConfig;
    /// Whether it needs the map (`NavInput::city`).
    fn needs_map(&self) -> bool {
        false
    }
    /// Whether it keeps state between steps in [`NavMemory`].
    fn recurrent(&self) -> bool {
        false
    }
    /// The yaw command in [-1, 1] (a fraction of [`NavConfig::max_yaw_step`], left positive).
    fn yaw(&self, input: &NavInput, memory: &mut NavMemory) -> Result<f64, NavError>;
}

/// The observation vector of `input` under `cfg` (what the learned navigators read).
pub fn observe(cfg: &NavConfig, input: &NavInput) -> Vec<f32> {
    observation(cfg, input.rays, input.pos, input.heading, input.goal)
}

/// One flown transit.
#[derive(Debug, Clone, PartialEq)]
pub struct Flight {
    /// How it ended.
    pub outcome: Outcome,
    /// Steps flown.
    pub steps: usize,
    /// Metres flown.
    pub path_length: f64,
    /// Positions, start first.
    pub trajectory: Vec<Vec2>,
}

/// Fly `nav` through `t` with its own flight and sensor settings ([`Navigator::config`]) until
/// the goal, a collision or the step limit. A navigator error ends the flight as a time-out.
pub fn fly(nav: &dyn Navigator, t: &Transit) -> Flight {
    let cfg = nav.config();
    let mut s = NavState::new(t.start, t.heading, t.goal);
    let mut memory = NavMemory::default();
    let mut trajectory = vec![s.pos];
    let mut rays = cfg.cast_rays(&t.city, s.pos, s.heading);
    loop {
        let input = NavInput {
            pos: s.pos,
            heading: s.heading,
            goal: s.goal,
            rays: &rays,
            city: Some(&t.city),
        };
        let Ok(a) = nav.yaw(&input, &mut memory) else {
            return Flight {
                outcome: Outcome::TimedOut,
                steps: s.steps,
                path_length: s.path_length,
                trajectory,
            };
        };
        let r = s.step(cfg, &t.city, a);
        trajectory.push(s.pos);
        rays = r.rays;
        if r.outcome != Outcome::Flying {
            return Flight {
                outcome: r.outcome,
                steps: s.steps,
                path_length: s.path_length,
                trajectory,
            };
        }
    }
}

/// The yaw command that turns from `heading` towards the absolute direction `want` as far as one
/// step allows.
pub fn yaw_towards(cfg: &NavConfig, heading: f64, want: f64) -> f64 {
    let d = (want - heading + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
        - std::f64::consts::PI;
    (d / cfg.max_yaw_step).clamp(-1.0, 1.0)
}
