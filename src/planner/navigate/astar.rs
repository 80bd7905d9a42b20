//! A* on the known map: an 8-connected grid over the city, cells blocked within
//! `uav_radius + margin` of an obstacle or wall, octile-distance heuristic (admissible, so the
//! grid path is shortest), then pure pursuit along the path at the flight's constant speed and
//! turn limit. This is the baseline with full knowledge that a reactive learned policy is
//! measured against.

use super::{yaw_towards, NavError, NavInput, NavMemory, Navigator};
use crate::model::city::City;
use crate::model::field::Vec2;
use crate::model::navigation::NavConfig;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Settings of the A* navigator.
#[derive(Debug, Clone, PartialEq)]
pub struct AstarConfig {
    /// Grid cell edge (m). Default 2.
    pub cell: f64,
    /// Clearance kept beyond the UAV's radius (m). Default 2.
    pub margin: f64,
    /// Pure-pursuit look-ahead along the path (m). Default 8.
    pub lookahead: f64,
}

impl Default for AstarConfig {
    fn default() -> Self {
        AstarConfig {
            cell: 2.0,
            margin: 2.0,
            lookahead: 8.0,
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

/// The shortest grid path from `start` to `goal` keeping `clearance` from every obstacle and
/// wall, as points (the start, cell centres, the goal); `None` when there is none. When the
/// start or goal cell is itself blocked, the nearest free cell stands in for it.
pub fn plan(city: &City, start: Vec2, goal: Vec2, cell: f64, clearance: f64) -> Option<Vec<Vec2>> {
    let nx = (city.width / cell).ceil().max(1.0) as usize;
    let ny = (city.height / cell).ceil().max(1.0) as usize;
    if nx * ny > 4_000_000 {
        return None;
    }
    let centre = |i: usize| {
        Vec2::new(
            (i % nx) as f64 * cell + cell / 2.0,
            (i / nx) as f64 * cell + cell / 2.0,
        )
    };
    let free: Vec<bool> = (0..nx * ny)
        .map(|i| city.clearance(centre(i)) >= clearance)
        .collect();
    let index = |p: Vec2| {
        let x = ((p.x / cell).floor().max(0.0) as usize).min(nx - 1);
        let y = ((p.y / cell).floor().max(0.0) as usize).min(ny - 1);
        y * nx + x
    };
    let nearest_free = |p: Vec2| -> Option<usize> {
        let i = index(p);
        if free[i] {
            return Some(i);
        }
        (0..nx * ny).filter(|&j| free[j]).min_by(|&a, &b| {
            (centre(a) - p)
                .norm()
                .partial_cmp(&(centre(b) - p).norm())
                .unwrap_or(Ordering::Equal)
        })
    };
    let (s, g) = (nearest_free(start)?, nearest_free(goal)?);
    let h = |i: usize| {
        let dx = ((i % nx) as f64 - (g % nx) as f64).abs();
        let dy = ((i / nx) as f64 - (g / nx) as f64).abs();
        cell * (dx.max(dy) + (std::f64::consts::SQRT_2 - 1.0) * dx.min(dy))
    };
    let mut dist = vec![f64::INFINITY; nx * ny];
    let mut from = vec![usize::MAX; nx * ny];
    let mut heap = BinaryHeap::new();
    dist[s] = 0.0;
    heap.push(Open { f: h(s), cell: s });
    while let Some(Open { f, cell: i }) = heap.pop() {
        if i == g {
            break;
        }
        if f > dist[i] + h(i) + 1e-9 {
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
            // No corner cutting: a diagonal move needs both orthogonal neighbours free.
            if dx != 0 && dy != 0 {
                let a = y as usize * nx + qx as usize;
                let b = qy as usize * nx + x as usize;
                if !free[a] || !free[b] {
                    continue;
                }
            }
            let step = if dx != 0 && dy != 0 {
                cell * std::f64::consts::SQRT_2
            } else {
                cell
            };
            let nd = dist[i] + step;
            if nd < dist[j] {
                dist[j] = nd;
                from[j] = i;
                heap.push(Open {
                    f: nd + h(j),
                    cell: j,
                });
            }
        }
    }
    if !dist[g].is_finite() {
        return None;
    }
    let mut cells = vec![g];
    while *cells.last().unwrap() != s {
        cells.push(from[*cells.last().unwrap()]);
    }
    cells.reverse();
    let mut path = vec![start];
    path.extend(
        cells
            .iter()
            .skip(1)
            .take(cells.len().saturating_sub(2))
            .map(|&i| centre(i)),
    );
    path.push(goal);
    Some(path)
}

/// Length of a polyline (m).
pub fn path_length(path: &[Vec2]) -> f64 {
    path.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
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
        "A* on a 2 m grid of the known map (needs the obstacles), followed by pure pursuit".into()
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
        let stale = !matches!(&memory.path, Some((g, _)) if *g == input.goal);
        if stale {
            let p = plan(
                city,
                input.pos,
                input.goal,
                self.cfg.cell,
                self.nav.uav_radius + self.cfg.margin,
            )
            .ok_or_else(|| NavError {
                code: "no_path",
                message: "no obstacle-free path to the goal on the map".into(),
            })?;
            memory.path = Some((input.goal, p));
        }
        let path = &memory.path.as_ref().expect("planned above").1;
        // Pure pursuit: the first path point beyond the look-ahead, counted from the nearest.
        let nearest = (0..path.len())
            .min_by(|&a, &b| {
                (path[a] - input.pos)
                    .norm()
                    .partial_cmp(&(path[b] - input.pos).norm())
                    .unwrap_or(Ordering::Equal)
            })
            .unwrap_or(0);
        let target = path[nearest..]
            .iter()
            .find(|p| (**p - input.pos).norm() >= self.cfg.lookahead)
            .copied()
            .unwrap_or(input.goal);
        let d = target - input.pos;
        Ok(yaw_towards(&self.nav, input.heading, d.y.atan2(d.x)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::city::Obstacle;

    #[test]
    fn open_grid_path_is_the_straight_octile_distance() {
        let city = City::new(100.0, 100.0, vec![]).unwrap();
        let p = plan(
            &city,
            Vec2::new(11.0, 11.0),
            Vec2::new(51.0, 31.0),
            2.0,
            3.0,
        )
        .unwrap();
        // Cells (5,5) -> (25,15): 10 diagonal + 10 straight cells of 2 m, plus the offsets of
        // the exact endpoints from the cell centres (both 0 here).
        let want = 2.0 * (10.0 * std::f64::consts::SQRT_2 + 10.0);
        assert!((path_length(&p) - want).abs() < 1e-9, "{}", path_length(&p));
    }

    #[test]
    fn wall_forces_a_detour_and_a_closed_wall_has_no_path() {
        let wall = Obstacle::Rect {
            x: 50.0,
            y: 40.0,
            half_width: 2.0,
            half_height: 40.0,
        };
        let city = City::new(100.0, 100.0, vec![wall]).unwrap();
        let (s, g) = (Vec2::new(20.0, 20.0), Vec2::new(80.0, 20.0));
        let p = plan(&city, s, g, 2.0, 3.0).unwrap();
        // Around the top end at y = 80 (+3 m clearance): at least the two straight legs.
        let lower = 2.0 * (30.0f64.hypot(63.0));
        assert!(
            path_length(&p) >= lower - 1e-6,
            "{} < {lower}",
            path_length(&p)
        );
        assert!(p
            .iter()
            .all(|q| city.clearance(*q) >= 3.0 || *q == s || *q == g));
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
        assert!(plan(&closed, s, g, 2.0, 3.0).is_none());
    }
}
