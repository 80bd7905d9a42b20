//! The lawnmower survey (`lawnmower`): what operators fly today with QGroundControl's survey
//! pattern, as a baseline for the coverage planners.
//!
//! The area is split into one vertical strip per UAV that may move (every UAV but the sink,
//! unless the scenario lets the sink move), in index order from west to east, each `W / K` wide.
//! Each UAV flies a boustrophedon over its strip: north-south lanes, evenly spaced, `L` of them
//! with `L = 2 ceil(w / (4 r_s))`, i.e. the fewest lanes no more than the sensing diameter
//! `2 r_s` apart (exactly `2 r_s` when the strip is a multiple of `4 r_s` wide) with an even
//! count. The even count makes the route a closed loop: up lane 0, down lane 1, ..., down the
//! last lane, then back west just south of the lanes to the start of lane 0. Lanes run from
//! `y0 = min(r_s, H / 4)` to `H - y0` (the sensing discs reach the area's edges); the way back
//! runs at `y0 / 2`.
//!
//! The planner keeps no memory between periods, so it can serve independent requests: each
//! period it projects the UAV onto its loop (the nearest point; the first along the loop on a
//! tie) and commands it to the point `v_max tau - d` further along the loop, `d` being its
//! distance from the loop. That point is always within `v_max tau` of the UAV (the loop's arc is
//! at least its chord), so a UAV on its loop stays exactly on it, and one off it (at the start)
//! joins it in a straight line.
//!
//! Like Lloyd it ignores connectivity, and it ignores the field and the no-fly zones: it is the
//! fixed survey an operator would fly, not a planner that reacts to the interest.

use super::{sanitize, Plan, PlanError, Planner};
use crate::model::field::Vec2;
use crate::model::scenario::Scenario;
use crate::model::swarm::Command;
use crate::model::SwarmState;
use crate::model::World;

/// The lawnmower survey planner (`lawnmower`).
#[derive(Debug, Clone, Copy, Default)]
pub struct Lawnmower;

/// A closed route: its vertices in flying order (the last joins back to the first).
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    /// Vertices (m).
    pub vertices: Vec<Vec2>,
}

impl Route {
    /// The loop's segments, each as (start, end, arc length at its start).
    fn segments(&self) -> impl Iterator<Item = (Vec2, Vec2, f64)> + '_ {
        let n = self.vertices.len();
        let mut s = 0.0;
        (0..n).map(move |k| {
            let (a, b) = (self.vertices[k], self.vertices[(k + 1) % n]);
            let start = s;
            s += (b - a).norm();
            (a, b, start)
        })
    }

    /// Length of the loop (m).
    pub fn length(&self) -> f64 {
        self.segments().map(|(a, b, _)| (b - a).norm()).sum()
    }

    /// The nearest point of the loop to `p`: its arc length and its distance from `p`. On a tie
    /// the point first along the loop wins.
    pub fn project(&self, p: Vec2) -> (f64, f64) {
        let mut best = (0.0, f64::INFINITY);
        for (a, b, s0) in self.segments() {
            let ab = b - a;
            let len2 = ab.norm_squared();
            let t = if len2 > 0.0 {
                ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let d = (a + ab * t - p).norm();
            if d < best.1 {
                best = (s0 + t * len2.sqrt(), d);
            }
        }
        best
    }

    /// The point at arc length `s` (taken modulo the loop's length).
    pub fn point_at(&self, s: f64) -> Vec2 {
        let total = self.length();
        let mut s = if total > 0.0 {
            s.rem_euclid(total)
        } else {
            0.0
        };
        for (a, b, _) in self.segments() {
            let len = (b - a).norm();
            if s <= len {
                return if len > 0.0 {
                    a + (b - a) * (s / len)
                } else {
                    a
                };
            }
            s -= len;
        }
        self.vertices[0]
    }
}

impl Lawnmower {
    /// The UAVs that survey, in strip order (west to east): every UAV but the sink, unless the
    /// sink may move, in natural id order ([`super::id_order`]), so a UAV keeps its strip
    /// whatever the order of the request's list.
    pub fn surveyors(scenario: &Scenario, ids: &[String], sink: usize) -> Vec<usize> {
        super::id_order(ids)
            .into_iter()
            .filter(|&i| scenario.sink_moves || i != sink)
            .collect()
    }

    /// The closed route of strip `strip` of `strips` (see the module doc).
    pub fn route(scenario: &Scenario, strip: usize, strips: usize) -> Route {
        let (w_area, h) = (scenario.area.width, scenario.area.height);
        let w = w_area / strips.max(1) as f64;
        let x_west = w * strip as f64;
        let lanes = 2 * (w / (4.0 * scenario.r_s)).ceil().max(1.0) as usize;
        let spacing = w / lanes as f64;
        let y0 = scenario.r_s.min(h / 4.0);
        let (y1, y_back) = (h - y0, y0 / 2.0);
        let lane_x = |k: usize| x_west + (k as f64 + 0.5) * spacing;
        let mut vertices = Vec::with_capacity(2 * lanes + 2);
        for k in 0..lanes {
            let (from, to) = if k % 2 == 0 { (y0, y1) } else { (y1, y0) };
            vertices.push(Vec2::new(lane_x(k), from));
            vertices.push(Vec2::new(lane_x(k), to));
        }
        vertices.push(Vec2::new(lane_x(lanes - 1), y_back));
        vertices.push(Vec2::new(lane_x(0), y_back));
        Route { vertices }
    }

    /// The command that keeps a UAV at `p` on `route` (see the module doc).
    pub fn follow(route: &Route, p: Vec2, tau: f64, v_max: f64) -> Command {
        let (s, d) = route.project(p);
        let target = route.point_at(s + (v_max * tau - d).max(0.0));
        sanitize(Command::toward(target - p, tau, v_max), v_max)
    }
}

impl Planner for Lawnmower {
    fn name(&self) -> &str {
        "lawnmower"
    }

    fn description(&self) -> String {
        "lawnmower survey (QGroundControl's survey pattern, the operators' default): one strip per UAV, flown as a boustrophedon loop with lanes at most the sensing diameter apart, strips by UAV id; ignores the field and connectivity".into()
    }

    fn work(&self, scenario: &Scenario, n: usize) -> Option<f64> {
        // Each surveyor builds its strip's route (2 lanes + 2 vertices, lanes as in `route`)
        // and projects onto it: a few operations per vertex. Bounded so a huge area with a tiny
        // r_s is refused by the service's work budget instead of building giant routes.
        let strip = scenario.area.width / n.max(1) as f64;
        let lanes = 2.0 * (strip / (4.0 * scenario.r_s)).ceil().max(1.0);
        Some(8.0 * n as f64 * (2.0 * lanes + 2.0))
    }

    fn is_cheap(&self) -> bool {
        true
    }

    fn plan(&self, world: &World, state: &SwarmState) -> Result<Plan, PlanError> {
        let s = &world.scenario;
        let n = state.positions.len();
        let surveyors = Lawnmower::surveyors(s, &state.ids, state.sink);
        let mut commands = vec![Command::HOVER; n];
        for (strip, &i) in surveyors.iter().enumerate() {
            let route = Lawnmower::route(s, strip, surveyors.len());
            commands[i] = Lawnmower::follow(&route, state.positions[i], s.tau, s.v_max);
        }
        Ok(Plan {
            commands,
            fallback: None,
        })
    }
}
