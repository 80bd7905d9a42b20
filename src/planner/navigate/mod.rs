//! Navigators: one UAV through a city to a goal at constant speed, one yaw command per step.
//!
//! - [`astar`]: A* on a grid of the known map, followed by pure pursuit (the upper bound a
//!   reactive policy is compared with);
//! - [`potential`]: a reactive potential field that sees only the rays;
//! - [`learned`]: trained DQN, DDPG and RDPG navigators, and the bundled ones compiled into the
//!   binary.
//!
//! [`fly`] runs one transit with any navigator; the service (`POST /v1/navigate`) and the
//! held-out evaluation (`skycover nav-eval`) both ask for a step through [`command`]: the
//! navigator's [`Navigator::yaw`] passed through the ray shield
//! ([`crate::model::navigation::shield`]).

pub mod astar;
pub mod learned;
pub mod potential;

use crate::model::city::{City, Transit};
use crate::model::field::Vec2;
use crate::model::navigation::{
    observation, shield, NavConfig, NavState, Outcome, ShieldConfig, Shielded,
};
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

/// One step's command, the navigator's own passed through the ray shield for the dynamics
/// `flown` (the navigator's settings, or the airframe's turn rate when it flies arcs): the
/// navigator's yaw command and what the shield lets the UAV fly. A recurrent navigator's memory
/// keeps its own command, as in training.
pub fn command(
    nav: &dyn Navigator,
    flown: &NavConfig,
    sh: &ShieldConfig,
    input: &NavInput,
    memory: &mut NavMemory,
) -> Result<(f64, Shielded), NavError> {
    let raw = nav.yaw(input, memory)?;
    let k = shield(flown, sh, input.rays, raw).map_err(|m| NavError {
        code: "invalid_value",
        message: m,
    })?;
    Ok((raw, k))
}

/// How [`fly`] flies: the shield, and the flight dynamics when they differ from the
/// navigator's own.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FlyOptions {
    /// The ray shield (on by default).
    pub shield: ShieldConfig,
    /// The dynamics whatever the navigator's settings say: `Some(Some(w))` arcs at turn rate
    /// `w` (radians/s), `Some(None)` turn-then-fly; `None` keeps the navigator's
    /// [`NavConfig::turn_rate`].
    pub turn_rate: Option<Option<f64>>,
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
    /// The least distance from the flown path to an obstacle (m; walls left out).
    pub closest_approach: f64,
    /// Steps the shield changed the navigator's command.
    pub shielded_steps: usize,
}

/// Fly `nav` through `t` with its own sensor settings ([`Navigator::config`]), the dynamics
/// and shield of `opts`, until the goal, a collision or the step limit. A navigator error ends
/// the flight as a time-out.
pub fn fly(nav: &dyn Navigator, t: &Transit, opts: &FlyOptions) -> Flight {
    let mut cfg = nav.config().clone();
    if let Some(w) = opts.turn_rate {
        cfg.turn_rate = w;
    }
    let mut s = NavState::new(t.start, t.heading, t.goal);
    let mut memory = NavMemory::default();
    let mut flight = Flight {
        outcome: Outcome::Flying,
        steps: 0,
        path_length: 0.0,
        trajectory: vec![s.pos],
        closest_approach: t.city.obstacle_clearance(s.pos),
        shielded_steps: 0,
    };
    let mut rays = cfg.cast_rays(&t.city, s.pos, s.heading);
    while flight.outcome == Outcome::Flying {
        let input = NavInput {
            pos: s.pos,
            heading: s.heading,
            goal: s.goal,
            rays: &rays,
            city: Some(&t.city),
        };
        let r = match command(nav, &cfg, &opts.shield, &input, &mut memory) {
            Ok((_, k)) => {
                flight.shielded_steps += k.changed as usize;
                s.step_at(&cfg, &t.city, k.yaw_command, k.speed_fraction)
            }
            Err(_) => {
                flight.outcome = Outcome::TimedOut;
                break;
            }
        };
        flight.trajectory.push(s.pos);
        flight.closest_approach = flight.closest_approach.min(r.clearance);
        flight.outcome = r.outcome;
        rays = r.rays;
    }
    flight.steps = s.steps;
    flight.path_length = s.path_length;
    flight
}

/// The yaw command that turns from `heading` towards the absolute direction `want` as far as one
/// step allows.
pub fn yaw_towards(cfg: &NavConfig, heading: f64, want: f64) -> f64 {
    let d = (want - heading + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
        - std::f64::consts::PI;
    (d / cfg.max_yaw_step).clamp(-1.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::city::Obstacle;

    /// Always straight on.
    struct Straight(NavConfig);

    impl Navigator for Straight {
        fn name(&self) -> &str {
            "straight"
        }
        fn description(&self) -> String {
            "straight on".into()
        }
        fn config(&self) -> &NavConfig {
            &self.0
        }
        fn yaw(&self, _: &NavInput, _: &mut NavMemory) -> Result<f64, NavError> {
            Ok(0.0)
        }
    }

    #[test]
    fn the_shield_keeps_a_straight_flyer_off_a_wall() {
        // A wall across the whole area, its face at x = 60; the UAV starts at (50, 50) heading
        // east at 4 m per step: x = 54, 58, then 62 is through it (1 m radius).
        let wall = Obstacle::Rect {
            x: 61.0,
            y: 50.0,
            half_width: 1.0,
            half_height: 50.0,
        };
        let t = Transit {
            city: City::new(100.0, 100.0, vec![wall]).unwrap(),
            start: Vec2::new(50.0, 50.0),
            heading: 0.0,
            goal: Vec2::new(90.0, 50.0),
        };
        let nav = Straight(NavConfig {
            max_steps: 60,
            ..NavConfig::default()
        });
        let off = FlyOptions {
            shield: ShieldConfig {
                enabled: false,
                ..ShieldConfig::default()
            },
            ..FlyOptions::default()
        };
        let f = fly(&nav, &t, &off);
        assert_eq!(
            (f.outcome, f.steps, f.shielded_steps),
            (Outcome::Collided, 3, 0)
        );
        // Shielded it never touches the wall (it cannot pass it either): a time-out, never
        // nearer than the UAV's radius to any building.
        for turn_rate in [None, Some(std::f64::consts::PI / 6.0)] {
            let opts = FlyOptions {
                turn_rate: Some(turn_rate),
                ..FlyOptions::default()
            };
            let f = fly(&nav, &t, &opts);
            assert_eq!(f.outcome, Outcome::TimedOut, "{turn_rate:?}");
            assert!(f.closest_approach >= 1.0, "{}", f.closest_approach);
            assert!(f.shielded_steps > 0);
        }
    }
}
