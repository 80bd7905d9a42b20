//! A city for transit flights: buildings in a rectangular area, seen from a fixed flight level.
//!
//! Buildings are circles and axis-aligned rectangles. A building taller than the flight level is
//! an obstacle; lower ones are flown over and never enter a [`City`]. The area's edges are walls
//! (a UAV may not leave it), and a scenario's no-fly zones are circular obstacles of any height.
//!
//! What the navigators and the learning environment need from the geometry lives here: collision
//! tests with a safety margin, clearance, range-sensor rays, and seeded random cities
//! ([`CityConfig::generate`]).

use crate::model::field::Vec2;
use crate::model::scenario::Scenario;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Largest number of obstacles a city (or a request) may hold.
pub const MAX_OBSTACLES: usize = 2000;

/// One obstacle seen at the flight level.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
pub enum Obstacle {
    /// A round building or a no-fly zone.
    Circle {
        /// Centre, east (m).
        x: f64,
        /// Centre, north (m).
        y: f64,
        /// Radius (m), > 0.
        radius: f64,
    },
    /// A rectangular building, sides along the axes.
    Rect {
        /// Centre, east (m).
        x: f64,
        /// Centre, north (m).
        y: f64,
        /// Half of the east-west side (m), > 0.
        half_width: f64,
        /// Half of the north-south side (m), > 0.
        half_height: f64,
    },
}

impl Obstacle {
    /// Distance from `p` to the obstacle's boundary, negative inside.
    pub fn signed_distance(&self, p: Vec2) -> f64 {
        match *self {
            Obstacle::Circle { x, y, radius } => ((p.x - x).hypot(p.y - y)) - radius,
            Obstacle::Rect {
                x,
                y,
                half_width,
                half_height,
            } => {
                let dx = (p.x - x).abs() - half_width;
                let dy = (p.y - y).abs() - half_height;
                let outside = dx.max(0.0).hypot(dy.max(0.0));
                outside + dx.max(dy).min(0.0)
            }
        }
    }

    /// Distance along the unit direction `d` from `p` to the first point of the obstacle, if the
    /// ray meets it (0 when `p` is inside).
    pub fn ray_hit(&self, p: Vec2, d: Vec2) -> Option<f64> {
        match *self {
            Obstacle::Circle { x, y, radius } => {
                let m = p - Vec2::new(x, y);
                let c = m.dot(&m) - radius * radius;
                if c <= 0.0 {
                    return Some(0.0);
                }
                let b = m.dot(&d);
                if b > 0.0 {
                    return None;
                }
                let disc = b * b - c;
                if disc < 0.0 {
                    return None;
                }
                Some(-b - disc.sqrt())
            }
            Obstacle::Rect {
                x,
                y,
                half_width,
                half_height,
            } => {
                // Slab method: the ray is inside the box for t in [t_near, t_far].
                let (mut t_near, mut t_far) = (f64::NEG_INFINITY, f64::INFINITY);
                for (pc, dc, lo, hi) in [
                    (p.x, d.x, x - half_width, x + half_width),
                    (p.y, d.y, y - half_height, y + half_height),
                ] {
                    if dc.abs() < 1e-12 {
                        if pc < lo || pc > hi {
                            return None;
                        }
                    } else {
                        let (t1, t2) = ((lo - pc) / dc, (hi - pc) / dc);
                        t_near = t_near.max(t1.min(t2));
                        t_far = t_far.min(t1.max(t2));
                    }
                }
                if t_near > t_far || t_far < 0.0 {
                    None
                } else {
                    Some(t_near.max(0.0))
                }
            }
        }
    }

    /// The centre (m).
    pub fn centre(&self) -> Vec2 {
        match *self {
            Obstacle::Circle { x, y, .. } | Obstacle::Rect { x, y, .. } => Vec2::new(x, y),
        }
    }

    /// Checks sizes are positive and every number finite and at most 1e6 m in magnitude.
    pub fn validate(&self) -> Result<(), String> {
        let big = match *self {
            Obstacle::Circle { x, y, radius } => [x, y, radius, 0.0],
            Obstacle::Rect {
                x,
                y,
                half_width,
                half_height,
            } => [x, y, half_width, half_height],
        }
        .iter()
        .any(|v| v.abs() > 1.0e6);
        if big {
            return Err("needs numbers of magnitude at most 1e6 m".into());
        }
        let ok = match *self {
            Obstacle::Circle { x, y, radius } => {
                x.is_finite() && y.is_finite() && radius.is_finite() && radius > 0.0
            }
            Obstacle::Rect {
                x,
                y,
                half_width,
                half_height,
            } => {
                [x, y, half_width, half_height]
                    .iter()
                    .all(|v| v.is_finite())
                    && half_width > 0.0
                    && half_height > 0.0
            }
        };
        if ok {
            Ok(())
        } else {
            Err("needs finite numbers and sizes > 0".into())
        }
    }
}

/// The obstacles at the flight level inside a `width` x `height` area whose edges are walls.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct City {
    /// East-west extent (m), the area spans [0, width].
    pub width: f64,
    /// North-south extent (m), the area spans [0, height].
    pub height: f64,
    /// Obstacles at the flight level.
    pub obstacles: Vec<Obstacle>,
}

impl City {
    /// A city from its parts, checked: positive finite area, valid obstacles, at most
    /// [`MAX_OBSTACLES`].
    pub fn new(width: f64, height: f64, obstacles: Vec<Obstacle>) -> Result<Self, String> {
        if !(width.is_finite() && height.is_finite() && width > 0.0 && height > 0.0) {
            return Err(format!(
                "area {width} x {height} m: width and height must be finite and > 0"
            ));
        }
        if obstacles.len() > MAX_OBSTACLES {
            return Err(format!(
                "{} obstacles: at most {MAX_OBSTACLES}",
                obstacles.len()
            ));
        }
        for (k, o) in obstacles.iter().enumerate() {
            o.validate().map_err(|m| format!("obstacles[{k}]: {m}"))?;
        }
        Ok(City {
            width,
            height,
            obstacles,
        })
    }

    /// The scenario's area with its no-fly zones as circular obstacles.
    pub fn from_scenario(s: &Scenario) -> Self {
        City {
            width: s.area.width,
            height: s.area.height,
            obstacles: s
                .no_fly_zones
                .iter()
                .map(|z| Obstacle::Circle {
                    x: z.x,
                    y: z.y,
                    radius: z.radius,
                })
                .collect(),
        }
    }

    /// Distance from `p` to the nearest obstacle, walls left out (infinite when there is none;
    /// negative inside one).
    pub fn obstacle_clearance(&self, p: Vec2) -> f64 {
        self.obstacles
            .iter()
            .map(|o| o.signed_distance(p))
            .fold(f64::INFINITY, f64::min)
    }

    /// The least [`City::obstacle_clearance`] along the segment from `a` to `b`, sampled at
    /// points at most `spacing` apart (at least 0.01 m).
    pub fn obstacle_clearance_along(&self, a: Vec2, b: Vec2, spacing: f64) -> f64 {
        let n = ((b - a).norm() / spacing.max(0.01)).ceil().max(1.0) as usize;
        (0..=n)
            .map(|k| self.obstacle_clearance(a + (b - a) * (k as f64 / n as f64)))
            .fold(f64::INFINITY, f64::min)
    }

    /// Distance from `p` to the nearest obstacle or wall (negative inside an obstacle or
    /// outside the area).
    pub fn clearance(&self, p: Vec2) -> f64 {
        let wall = p.x.min(self.width - p.x).min(p.y).min(self.height - p.y);
        self.obstacles
            .iter()
            .map(|o| o.signed_distance(p))
            .fold(wall, f64::min)
    }

    /// Whether a UAV of radius `margin` at `p` touches an obstacle or a wall.
    pub fn collides(&self, p: Vec2, margin: f64) -> bool {
        self.clearance(p) < margin
    }

    /// Whether the straight segment from `a` to `b` keeps at least `margin` from every obstacle
    /// and wall (checked at points at most `margin / 2` apart, at least 0.25 m apart).
    pub fn segment_clear(&self, a: Vec2, b: Vec2, margin: f64) -> bool {
        let len = (b - a).norm();
        let n = (len / (margin * 0.5).max(0.25)).ceil().max(1.0) as usize;
        (0..=n).all(|k| !self.collides(a + (b - a) * (k as f64 / n as f64), margin))
    }

    /// Range along `angle` (radians, counter-clockwise from east) from `p` to the first obstacle
    /// or wall, capped at `max_range`.
    pub fn ray(&self, p: Vec2, angle: f64, max_range: f64) -> f64 {
        let d = Vec2::new(angle.cos(), angle.sin());
        let mut best = max_range;
        // Walls: the exit distance from the area box (0 when already outside).
        for (pc, dc, hi) in [(p.x, d.x, self.width), (p.y, d.y, self.height)] {
            if pc < 0.0 || pc > hi {
                return 0.0;
            }
            if dc > 1e-12 {
                best = best.min((hi - pc) / dc);
            } else if dc < -1e-12 {
                best = best.min(-pc / dc);
            }
        }
        for o in &self.obstacles {
            if let Some(t) = o.ray_hit(p, d) {
                best = best.min(t);
            }
        }
        best.max(0.0)
    }
}

/// How random cities are drawn. Every field has a default ([`CityConfig::default`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CityConfig {
    /// East-west extent (m). Default 200.
    pub width: f64,
    /// North-south extent (m). Default 200.
    pub height: f64,
    /// Buildings drawn (before those lower than the flight level are dropped). Default 36
    /// (about 22 obstacles at the default heights and flight level). Unused when
    /// [`CityConfig::obstacles`] is set.
    pub buildings: usize,
    /// Obstacles at the flight level, drawn uniformly in `[lo, hi]` for every city: buildings
    /// are drawn until that many are taller than the flight level. Default none
    /// ([`CityConfig::buildings`] are drawn and the lower ones dropped).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub obstacles: Option<[usize; 2]>,
    /// Share of round buildings, the rest rectangular. Default 0.5.
    pub circle_fraction: f64,
    /// Radius of a round building (m), uniform in this range. Default [4, 12].
    pub radius: [f64; 2],
    /// Half side of a rectangular building (m), each side uniform in this range. Default [4, 12].
    pub half_side: [f64; 2],
    /// Building height (m), uniform in this range. Default [10, 60].
    pub building_height: [f64; 2],
    /// Flight level (m): only taller buildings are obstacles. Default 30.
    pub flight_altitude: f64,
    /// Free distance kept around the start and the goal (m). Default 10.
    pub endpoint_clearance: f64,
    /// Shortest straight distance from start to goal (m). Default 100.
    pub min_goal_distance: f64,
}

impl Default for CityConfig {
    fn default() -> Self {
        CityConfig {
            width: 200.0,
            height: 200.0,
            buildings: 36,
            obstacles: None,
            circle_fraction: 0.5,
            radius: [4.0, 12.0],
            half_side: [4.0, 12.0],
            building_height: [10.0, 60.0],
            flight_altitude: 30.0,
            endpoint_clearance: 10.0,
            min_goal_distance: 100.0,
        }
    }
}

/// A drawn transit task: the city, where the UAV starts, its heading, and the goal.
#[derive(Debug, Clone, PartialEq)]
pub struct Transit {
    /// The city.
    pub city: City,
    /// Start position (m).
    pub start: Vec2,
    /// Start heading (radians, counter-clockwise from east).
    pub heading: f64,
    /// Goal position (m).
    pub goal: Vec2,
}

impl CityConfig {
    /// Checks the ranges (positive sizes, ordered ranges, a goal distance that fits the area).
    pub fn validate(&self) -> Result<(), String> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let range = |r: [f64; 2]| pos(r[0]) && r[1].is_finite() && r[1] >= r[0];
        if !(pos(self.width) && pos(self.height)) {
            return Err("width and height must be finite and > 0".into());
        }
        if self.buildings > MAX_OBSTACLES {
            return Err(format!("buildings: at most {MAX_OBSTACLES}"));
        }
        if let Some([lo, hi]) = self.obstacles {
            if lo > hi || hi > MAX_OBSTACLES {
                return Err(format!("obstacles: need lo <= hi <= {MAX_OBSTACLES}"));
            }
            if hi > 0 && self.building_height[1] <= self.flight_altitude {
                return Err("obstacles: no building can be taller than the flight level".into());
            }
        }
        if !(0.0..=1.0).contains(&self.circle_fraction) {
            return Err("circle_fraction must be in [0, 1]".into());
        }
        if !(range(self.radius) && range(self.half_side) && range(self.building_height)) {
            return Err("radius, half_side and building_height need 0 < lo <= hi".into());
        }
        if !(self.flight_altitude.is_finite() && self.endpoint_clearance >= 0.0) {
            return Err("flight_altitude must be finite, endpoint_clearance >= 0".into());
        }
        if !(self.min_goal_distance >= 0.0
            && self.min_goal_distance < 0.9 * self.width.hypot(self.height))
        {
            return Err(
                "min_goal_distance must be >= 0 and well inside the area's diagonal".into(),
            );
        }
        Ok(())
    }

    /// One building: `Some` when it is taller than the flight level (an obstacle).
    fn draw_building<R: Rng + ?Sized>(&self, rng: &mut R) -> Option<Obstacle> {
        let x = rng.random_range(0.0..self.width);
        let y = rng.random_range(0.0..self.height);
        let round = rng.random::<f64>() < self.circle_fraction;
        let o = if round {
            Obstacle::Circle {
                x,
                y,
                radius: rng.random_range(self.radius[0]..=self.radius[1]),
            }
        } else {
            Obstacle::Rect {
                x,
                y,
                half_width: rng.random_range(self.half_side[0]..=self.half_side[1]),
                half_height: rng.random_range(self.half_side[0]..=self.half_side[1]),
            }
        };
        let h = rng.random_range(self.building_height[0]..=self.building_height[1]);
        (h > self.flight_altitude).then_some(o)
    }

    /// Draw a city and a start/goal pair from `rng`, adding the `fixed` obstacles (a scenario's
    /// no-fly zones) to the drawn buildings. Start and goal keep
    /// [`CityConfig::endpoint_clearance`] from every obstacle and wall; the goal is at least
    /// [`CityConfig::min_goal_distance`] from the start. After 200 failed tries at placing them
    /// the buildings are drawn anew; `None` after 50 such rounds (an area too crowded).
    pub fn generate<R: Rng + ?Sized>(&self, fixed: &[Obstacle], rng: &mut R) -> Option<Transit> {
        for _ in 0..50 {
            let mut obstacles = fixed.to_vec();
            match self.obstacles {
                None => {
                    for _ in 0..self.buildings {
                        if let Some(o) = self.draw_building(rng) {
                            obstacles.push(o);
                        }
                    }
                }
                Some([lo, hi]) => {
                    let want = obstacles.len() + rng.random_range(lo..=hi);
                    // Draws are capped (heights barely above the flight level): a round
                    // that falls short is drawn anew like a crowded one.
                    let mut draws = 0;
                    while obstacles.len() < want && draws < 1000 * (hi + 1) {
                        draws += 1;
                        if let Some(o) = self.draw_building(rng) {
                            obstacles.push(o);
                        }
                    }
                }
            }
            if let Some([lo, _]) = self.obstacles {
                if obstacles.len() < fixed.len() + lo {
                    continue;
                }
            }
            let city = City {
                width: self.width,
                height: self.height,
                obstacles,
            };
            let free = |rng: &mut R| -> Option<Vec2> {
                (0..200).find_map(|_| {
                    let p = Vec2::new(
                        rng.random_range(0.0..self.width),
                        rng.random_range(0.0..self.height),
                    );
                    (city.clearance(p) >= self.endpoint_clearance).then_some(p)
                })
            };
            let Some(start) = free(rng) else { continue };
            let goal = (0..200).find_map(|_| {
                let g = free(rng)?;
                ((g - start).norm() >= self.min_goal_distance).then_some(g)
            });
            let Some(goal) = goal else { continue };
            let heading = rng.random_range(0.0..std::f64::consts::TAU);
            return Some(Transit {
                city,
                start,
                heading,
                goal,
            });
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rays_hit_circles_rects_and_walls_at_hand_computed_ranges() {
        let city = City::new(
            100.0,
            50.0,
            vec![
                Obstacle::Circle {
                    x: 30.0,
                    y: 10.0,
                    radius: 5.0,
                },
                Obstacle::Rect {
                    x: 10.0,
                    y: 40.0,
                    half_width: 2.0,
                    half_height: 4.0,
                },
            ],
        )
        .unwrap();
        let p = Vec2::new(10.0, 10.0);
        // East: the circle's near side at x = 25.
        assert!((city.ray(p, 0.0, 100.0) - 15.0).abs() < 1e-9);
        // North: the rectangle's bottom at y = 36.
        assert!((city.ray(p, std::f64::consts::FRAC_PI_2, 100.0) - 26.0).abs() < 1e-9);
        // West: the wall at x = 0; south: the wall at y = 0.
        assert!((city.ray(p, std::f64::consts::PI, 100.0) - 10.0).abs() < 1e-9);
        assert!((city.ray(p, -std::f64::consts::FRAC_PI_2, 100.0) - 10.0).abs() < 1e-9);
        // Capped at max range.
        assert_eq!(city.ray(p, 0.0, 5.0), 5.0);
        // A ray grazing past the circle: from (10, 16) east passes above it (16 > 10 + 5).
        assert!((city.ray(Vec2::new(10.0, 16.0), 0.0, 200.0) - 90.0).abs() < 1e-9);
        // Diagonal into the circle: from (30 - 10, 10 - 10) at 45 degrees, the hit is at
        // distance |(10, 10)| - 5.
        let d = city.ray(Vec2::new(20.0, 0.5), std::f64::consts::FRAC_PI_4, 100.0);
        let want = {
            // Solve |(20 + t/sqrt2 - 30, 0.5 + t/sqrt2 - 10)| = 5 for the smaller t.
            let s = std::f64::consts::FRAC_1_SQRT_2;
            let (mx, my) = (-10.0, -9.5);
            let b = mx * s + my * s;
            let c = mx * mx + my * my - 25.0;
            -b - (b * b - c).sqrt()
        };
        assert!((d - want).abs() < 1e-9, "{d} vs {want}");
    }

    #[test]
    fn clearance_and_collisions() {
        let r = Obstacle::Rect {
            x: 0.0,
            y: 0.0,
            half_width: 2.0,
            half_height: 1.0,
        };
        assert!((r.signed_distance(Vec2::new(5.0, 0.0)) - 3.0).abs() < 1e-12);
        assert!((r.signed_distance(Vec2::new(5.0, 5.0)) - 5.0).abs() < 1e-12);
        assert!((r.signed_distance(Vec2::new(0.0, 0.5)) + 0.5).abs() < 1e-12);
        let city = City::new(
            20.0,
            20.0,
            vec![Obstacle::Circle {
                x: 10.0,
                y: 10.0,
                radius: 3.0,
            }],
        )
        .unwrap();
        // Walls left out: 1 m from the west wall, 6 m from the circle's edge.
        let p = Vec2::new(1.0, 10.0);
        assert!((city.clearance(p) - 1.0).abs() < 1e-12);
        assert!((city.obstacle_clearance(p) - 6.0).abs() < 1e-12);
        // Along y = 14 from x = 2 to 18 the closest point is (10, 14): 4 - 3 = 1 m.
        let c = city.obstacle_clearance_along(Vec2::new(2.0, 14.0), Vec2::new(18.0, 14.0), 0.1);
        assert!((c - 1.0).abs() < 1e-9, "{c}");
        assert!(City::new(5.0, 5.0, vec![])
            .unwrap()
            .obstacle_clearance(p)
            .is_infinite());
        assert!(city.collides(Vec2::new(10.0, 13.5), 1.0));
        assert!(!city.collides(Vec2::new(10.0, 14.5), 1.0));
        assert!(city.collides(Vec2::new(0.5, 5.0), 1.0));
        assert!(!city.segment_clear(Vec2::new(2.0, 10.0), Vec2::new(18.0, 10.0), 1.0));
        assert!(city.segment_clear(Vec2::new(2.0, 2.0), Vec2::new(18.0, 2.0), 1.0));
        assert!(City::new(
            10.0,
            10.0,
            vec![Obstacle::Circle {
                x: 1.0,
                y: 1.0,
                radius: -1.0
            }]
        )
        .is_err());
    }

    #[test]
    fn generated_cities_are_seeded_and_keep_endpoints_clear() {
        use rand::SeedableRng;
        let cfg = CityConfig::default();
        cfg.validate().unwrap();
        let a = cfg
            .generate(&[], &mut rand_chacha::ChaCha8Rng::seed_from_u64(3))
            .unwrap();
        let b = cfg
            .generate(&[], &mut rand_chacha::ChaCha8Rng::seed_from_u64(3))
            .unwrap();
        assert_eq!(a, b);
        for seed in 0..50 {
            let t = cfg
                .generate(&[], &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed))
                .unwrap();
            assert!(t.city.clearance(t.start) >= cfg.endpoint_clearance);
            assert!(t.city.clearance(t.goal) >= cfg.endpoint_clearance);
            assert!((t.goal - t.start).norm() >= cfg.min_goal_distance);
            // Roughly 60% of buildings are taller than 30 m with heights uniform in [10, 60].
            assert!(t.city.obstacles.len() <= cfg.buildings);
        }
    }

    #[test]
    fn a_density_range_sets_the_obstacle_count_of_every_city() {
        use rand::SeedableRng;
        let exact = CityConfig {
            obstacles: Some([40, 40]),
            ..CityConfig::default()
        };
        exact.validate().unwrap();
        for seed in 0..10 {
            let t = exact
                .generate(&[], &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed))
                .unwrap();
            assert_eq!(t.city.obstacles.len(), 40);
            assert!(t.city.clearance(t.start) >= exact.endpoint_clearance);
            assert!(t.city.clearance(t.goal) >= exact.endpoint_clearance);
        }
        // A fixed obstacle comes on top of the drawn ones.
        let zone = Obstacle::Circle {
            x: 5.0,
            y: 5.0,
            radius: 2.0,
        };
        let t = exact
            .generate(&[zone], &mut rand_chacha::ChaCha8Rng::seed_from_u64(1))
            .unwrap();
        assert_eq!(t.city.obstacles.len(), 41);
        assert_eq!(t.city.obstacles[0], zone);
        let mixed = CityConfig {
            obstacles: Some([10, 60]),
            ..CityConfig::default()
        };
        let counts: Vec<usize> = (0..60)
            .map(|seed| {
                mixed
                    .generate(&[], &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed))
                    .unwrap()
                    .city
                    .obstacles
                    .len()
            })
            .collect();
        assert!(counts.iter().all(|&n| (10..=60).contains(&n)));
        // Uniform over 51 counts: 60 cities all in [10, 30) or all in [40, 60] would be a
        // broken draw (each has chance below 1e-10).
        assert!(counts.iter().any(|&n| n < 30) && counts.iter().any(|&n| n >= 40));
        // Ranges are checked.
        let bad = CityConfig {
            obstacles: Some([5, 3]),
            ..CityConfig::default()
        };
        assert!(bad.validate().is_err());
        let low = CityConfig {
            obstacles: Some([1, 3]),
            building_height: [10.0, 20.0],
            ..CityConfig::default()
        };
        assert!(low.validate().is_err());
    }
}
