//! A* on the known map, in two layers:
//!
//! - [`grid_distances`]: Dijkstra from the goal over an 8-connected grid of the city, cells
//!   blocked within a clearance of an obstacle or wall: the shortest grid path length from every
//!   cell (reported beside the flown paths, and the heuristic below);
//! - [`plan_flight`]: A* over the flight's own motion primitives (each step yaw right, straight
//!   or left by the full turn, then fly `speed * dt`), so the plan is flyable at constant speed
//!   with the turn limit. States are (position, heading); two states in the same 1 m cell with
//!   the same heading count as one. The cost is the number of steps, the heuristic the grid
//!   distance to the goal (computed once by Dijkstra from the goal) divided by the step length
//!   and shrunk by the octile-to-Euclidean worst case (1.082) so that it stays a lower bound.
//!
//! The [`Astar`] navigator flies the planned commands and replans when the UAV is not where the
//! plan expected (a client that flew something else). This is the baseline with full knowledge
//! that a reactive learned policy is measured against.

use super::{NavError, NavInput, NavMemory, Navigator, PlannedFlight};
use crate::model::city::City;
use crate::model::field::Vec2;
use crate::model::navigation::{step_motion, NavConfig, NavState, Outcome};
use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};

/// Settings of the A* navigator.
#[derive(Debug, Clone, PartialEq)]
pub struct AstarConfig {
    /// Grid cell edge of the heuristic (m). Default 2.
    pub cell: f64,
    /// Clearance kept beyond the UAV's radius along the flight (m). Default 0.5.
    pub margin: f64,
    /// Most states expanded before giving up. Default 200 000.
    pub max_expansions: usize,
}

impl Default for AstarConfig {
    fn default() -> Self {
        AstarConfig {
            cell: 2.0,
            margin: 0.5,
            max_expansions: 200_000,
        }
    }
}

#[derive(Clone, Copy, PartialEq)]
struct Open {
    f: f64,
    cell: usize,
}
impl Eq for Open {}
impl Ord for Open {
    fn cmp(&self, o: &Self) -> Ordering {
        o.f.partial_cmp(&self.f)
            .unwrap_or(Ordering::Equal)
            .then(o.cell.cmp(&self.cell))
    }
}
impl PartialOrd for Open {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

/// Dijkstra from `goal` over the 8-connected grid of cells at least `clearance` from every
/// obstacle and wall: the grid distance (m) of every cell to the goal's cell (infinite where
/// blocked or cut off), with the grid's width in cells.
pub fn grid_distances(city: &City, goal: Vec2, cell: f64, clearance: f64) -> (usize, Vec<f64>) {
    let nx = (city.width / cell).ceil().max(1.0) as usize;
    let ny = (city.height / cell).ceil().max(1.0) as usize;
    let centre = |i: usize| {
        Vec2::new(
            (i % nx) as f64 * cell + cell / 2.0,
            (i / nx) as f64 * cell + cell / 2.0,
        )
    };
    let free: Vec<bool> = (0..nx * ny)
        .map(|i| city.clearance(centre(i)) >= clearance)
        .collect();
    let gx = ((goal.x / cell).floor().max(0.0) as usize).min(nx - 1);
    let gy = ((goal.y / cell).floor().max(0.0) as usize).min(ny - 1);
    let g = gy * nx + gx;
    let mut dist = vec![f64::INFINITY; nx * ny];
    let mut heap = BinaryHeap::new();
    // The goal's own cell counts as reachable even when inside the clearance band.
    dist[g] = 0.0;
    heap.push(Open { f: 0.0, cell: g });
    while let Some(Open { f, cell: i }) = heap.pop() {
        if f > dist[i] {
            continue;
        }
        let (x, y) = ((i % nx) as i64, (i / nx) as i64);
        for (dx, dy) in [
            (1, 0),
            (-1, 0),
            (0, 1),
            (0, -1),
            (1, 1),
            (1, -1),
            (-1, 1),
            (-1, -1),
        ] {
            let (qx, qy) = (x + dx, y + dy);
            if qx < 0 || qy < 0 || qx >= nx as i64 || qy >= ny as i64 {
                continue;
            }
            let j = qy as usize * nx + qx as usize;
            if !free[j] {
                continue;
            }
            let step = if dx != 0 && dy != 0 {
                cell * std::f64::consts::SQRT_2
            } else {
                cell
            };
            if f + step < dist[j] {
                dist[j] = f + step;
                heap.push(Open {
                    f: f + step,
                    cell: j,
                });
            }
        }
    }
    (nx, dist)
}

/// A* over the flight's motion primitives from `(start, heading)` to within the goal radius,
/// never closer than `nav.uav_radius + cfg.margin` to an obstacle or wall (or, from a state
/// already closer, than that state is, and never closer than `nav.uav_radius`), in at most
/// `nav.max_steps` steps. `None` when no such flight was found within `cfg.max_expansions`.
pub fn plan_flight(
    city: &City,
    nav: &NavConfig,
    cfg: &AstarConfig,
    start: Vec2,
    heading: f64,
    goal: Vec2,
) -> Option<PlannedFlight> {
    let step_len = nav.speed * nav.dt;
    let clearance = nav.uav_radius + cfg.margin;
    if (city.width / cfg.cell).ceil() * (city.height / cfg.cell).ceil() > 4.0e6 {
        return None; // too large a map to grid
    }
    // A UAV that starts closer than the clearance to an obstacle or wall (a client may be
    // anywhere) can still leave: a step from a state nearer than the clearance has to keep only
    // what that state has (and at least the UAV's radius), so the flight never gets closer
    // than where it started.
    let need = |p: Vec2| {
        let c = city.clearance(p);
        if c < clearance {
            c.max(nav.uav_radius)
        } else {
            clearance
        }
    };
    // A cell centre lies within half a cell diagonal of any point of its cell: with the
    // clearance shrunk by that much, every cell a flight passes is free (a lower bound).
    let (nx, grid) = grid_distances(
        city,
        goal,
        cfg.cell,
        (need(start) - cfg.cell * std::f64::consts::FRAC_1_SQRT_2).max(0.0),
    );
    let ny = grid.len() / nx;
    let h = |p: Vec2| -> f64 {
        let x = ((p.x / cfg.cell).floor().max(0.0) as usize).min(nx - 1);
        let y = ((p.y / cfg.cell).floor().max(0.0) as usize).min(ny - 1);
        let d = grid[y * nx + x];
        // Octile over-estimates a straight line by at most 8.24%; the cell offsets by a diagonal.
        ((d / 1.0824 - cfg.cell * std::f64::consts::SQRT_2 - nav.goal_radius).max(0.0)) / step_len
    };
    #[derive(Clone, Copy)]
    struct Node {
        pos: Vec2,
        heading: f64,
        g: usize,
        parent: usize,
        command: f64,
    }
    let key = |p: Vec2, k: i64| -> (i64, i64, i64) { (p.x.floor() as i64, p.y.floor() as i64, k) };
    // The heading change of a full command (the turn rate may cap it below max_yaw_step).
    let unit = step_motion(nav, start, heading, 1.0, 1.0).yaw;
    let turns = (std::f64::consts::TAU / unit).round() as i64;
    let mut nodes = vec![Node {
        pos: start,
        heading,
        g: 0,
        parent: usize::MAX,
        command: 0.0,
    }];
    let mut best: HashMap<(i64, i64, i64), usize> = HashMap::new();
    let mut heap = BinaryHeap::new();
    heap.push(Open {
        f: h(start),
        cell: 0,
    });
    let mut found = None;
    let mut expanded = 0;
    while let Some(Open { cell: i, .. }) = heap.pop() {
        let n = nodes[i];
        if (goal - n.pos).norm() <= nav.goal_radius {
            found = Some(i);
            break;
        }
        expanded += 1;
        if expanded > cfg.max_expansions || n.g >= nav.max_steps {
            if expanded > cfg.max_expansions {
                break;
            }
            continue;
        }
        let k0 = ((n.heading - heading) / unit).round() as i64;
        let keep = need(n.pos);
        for a in [-1.0, 0.0, 1.0] {
            let m = step_motion(nav, n.pos, n.heading, a, 1.0);
            let hd = n.heading + m.yaw;
            let pos = m.end();
            let k = (k0 + a as i64).rem_euclid(turns.max(1));
            let kk = key(pos, k);
            if let Some(&j) = best.get(&kk) {
                if nodes[j].g <= n.g + 1 {
                    continue;
                }
            }
            if !m
                .points
                .windows(2)
                .all(|w| city.segment_clear(w[0], w[1], keep))
            {
                continue;
            }
            let hv = h(pos);
            if !hv.is_finite() {
                continue;
            }
            nodes.push(Node {
                pos,
                heading: hd,
                g: n.g + 1,
                parent: i,
                command: a,
            });
            let j = nodes.len() - 1;
            best.insert(kk, j);
            heap.push(Open {
                f: (n.g + 1) as f64 + hv,
                cell: j,
            });
        }
    }
    let mut i = found?;
    let mut states = Vec::new();
    let mut commands = Vec::new();
    while nodes[i].parent != usize::MAX {
        commands.push(nodes[i].command);
        let p = nodes[nodes[i].parent];
        states.push((p.pos, p.heading));
        i = nodes[i].parent;
    }
    states.reverse();
    commands.reverse();
    Some(PlannedFlight {
        goal,
        states,
        commands,
    })
}

/// Whether flying `plan` from its first state reaches the goal without a collision (the
/// flight model's own check, independent of the search's).
pub fn plan_is_flyable(city: &City, nav: &NavConfig, plan: &PlannedFlight) -> bool {
    let Some(&(p, h)) = plan.states.first() else {
        return false;
    };
    let mut s = NavState::new(p, h, plan.goal);
    plan.commands.iter().all(|&a| {
        let r = s.step(nav, city, a);
        r.outcome != Outcome::Collided
    }) && s.distance() <= nav.goal_radius
}

/// The A* navigator.
#[derive(Debug, Clone)]
pub struct Astar {
    /// Flight and sensors.
    pub nav: NavConfig,
    /// Grid and pursuit settings.
    pub cfg: AstarConfig,
}

impl Astar {
    /// An A* navigator for `nav` with default grid settings.
    pub fn new(nav: NavConfig) -> Self {
        Astar {
            nav,
            cfg: AstarConfig::default(),
        }
    }
}

impl Navigator for Astar {
    fn name(&self) -> &str {
        "astar"
    }

    fn description(&self) -> String {
        "A* over the flight's own turns on the known map (needs the obstacles)".into()
    }

    fn config(&self) -> &NavConfig {
        &self.nav
    }

    fn needs_map(&self) -> bool {
        true
    }

    fn recurrent(&self) -> bool {
        true
    }

    fn yaw(&self, input: &NavInput, memory: &mut NavMemory) -> Result<f64, NavError> {
        let Some(city) = input.city else {
            return Err(NavError {
                code: "map_required",
                message: "the astar navigator needs the map: send obstacles (or a scenario)".into(),
            });
        };
        // Where the plan expects the UAV now: the state at the step it has reached.
        let on_plan = memory.path.as_ref().and_then(|p| {
            if p.goal != input.goal {
                return None;
            }
            let k = p.states.iter().position(|(q, h)| {
                (*q - input.pos).norm() < 0.5
                    && (crate::model::navigation::relative_bearing(
                        *q,
                        *h,
                        *q + Vec2::new(input.heading.cos(), input.heading.sin()),
                    ))
                    .abs()
                        < 0.05
            })?;
            Some(p.commands[k])
        });
        if let Some(a) = on_plan {
            return Ok(a);
        }
        let p = plan_flight(
            city,
            &self.nav,
            &self.cfg,
            input.pos,
            input.heading,
            input.goal,
        )
        .ok_or_else(|| NavError {
            code: "no_path",
            message: "no collision-free flight to the goal found on the map".into(),
        })?;
        let a = p.commands.first().copied().unwrap_or(0.0);
        memory.path = Some(p);
        Ok(a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::city::Obstacle;

    fn at(nx: usize, d: &[f64], p: Vec2) -> f64 {
        d[(p.y / 2.0).floor() as usize * nx + (p.x / 2.0).floor() as usize]
    }

    #[test]
    fn open_grid_distance_is_the_octile_distance() {
        let city = City::new(100.0, 100.0, vec![]).unwrap();
        let (nx, d) = grid_distances(&city, Vec2::new(51.0, 31.0), 2.0, 3.0);
        // Cells (5,5) -> (25,15): 10 diagonal + 10 straight cells of 2 m.
        let want = 2.0 * (10.0 * std::f64::consts::SQRT_2 + 10.0);
        assert!((at(nx, &d, Vec2::new(11.0, 11.0)) - want).abs() < 1e-9);
    }

    #[test]
    fn wall_forces_a_detour_and_a_closed_wall_cuts_off() {
        let wall = Obstacle::Rect {
            x: 50.0,
            y: 40.0,
            half_width: 2.0,
            half_height: 40.0,
        };
        let city = City::new(100.0, 100.0, vec![wall]).unwrap();
        let (s, g) = (Vec2::new(20.0, 20.0), Vec2::new(80.0, 20.0));
        let (nx, d) = grid_distances(&city, g, 2.0, 3.0);
        // Around the top end at y = 80 (+3 m clearance): at least the two straight legs.
        let lower = 2.0 * (30.0f64.hypot(63.0)) - 4.0;
        assert!(at(nx, &d, s) >= lower, "{} < {lower}", at(nx, &d, s));
        let closed = City::new(
            100.0,
            100.0,
            vec![Obstacle::Rect {
                x: 50.0,
                y: 50.0,
                half_width: 2.0,
                half_height: 50.0,
            }],
        )
        .unwrap();
        let (nx, d) = grid_distances(&closed, g, 2.0, 3.0);
        assert!(at(nx, &d, s).is_infinite());
    }

    #[test]
    fn a_start_inside_the_clearance_band_still_gets_a_plan() {
        // 1.2 m from the area's west wall, inside A*'s 1.5 m band but clear of the 1 m radius:
        // flying east (or north, along the wall) is plainly possible.
        let city = City::new(200.0, 200.0, vec![]).unwrap();
        let nav = NavConfig::default();
        let cfg = AstarConfig::default();
        for (start, heading, goal) in [
            (Vec2::new(1.2, 100.0), 0.0, Vec2::new(120.0, 100.0)),
            (
                Vec2::new(1.2, 20.0),
                std::f64::consts::FRAC_PI_2,
                Vec2::new(10.0, 180.0),
            ),
        ] {
            let p = plan_flight(&city, &nav, &cfg, start, heading, goal)
                .unwrap_or_else(|| panic!("no plan from {start:?} heading {heading}"));
            assert!(plan_is_flyable(&city, &nav, &p));
            // It never gets closer to the wall than it started.
            assert!(p.states.iter().all(|(q, _)| q.x >= 1.2 - 1e-9));
        }
        // Straight east, 118.8 m to the goal's 6 m radius: ceil(112.8 / 4) = 29 steps at least.
        let p = plan_flight(
            &city,
            &nav,
            &cfg,
            Vec2::new(1.2, 100.0),
            0.0,
            Vec2::new(120.0, 100.0),
        )
        .unwrap();
        assert_eq!(p.commands.len(), 29);
    }
}
