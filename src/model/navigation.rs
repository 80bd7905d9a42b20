//! One UAV in transit through a [`City`]: constant speed and altitude, a yaw change per step,
//! range-sensor rays, the observation a navigator sees, and the two rewards of the navigation
//! sources (docs/model.md, "Transit through a city").
//!
//! Conventions: headings in radians counter-clockwise from east; a yaw command `a` in [-1, 1] is
//! the heading change as a fraction of [`NavConfig::max_yaw_step`], positive to the left
//! (counter-clockwise). Each step first turns, then flies `speed * dt` straight.

use crate::model::city::City;
use crate::model::field::Vec2;
use crate::model::swarm::normalize_heading;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Flight and sensor parameters of a transit. Every field has a default ([`NavConfig::default`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NavConfig {
    /// Constant ground speed (m/s). Default 4 (the AirSim source).
    pub speed: f64,
    /// Control step (s). Default 1.
    pub dt: f64,
    /// Largest heading change in one step (radians). Default 30 degrees (the AirSim source).
    pub max_yaw_step: f64,
    /// Number of range rays, spread evenly over [`NavConfig::ray_fan`] centred on the heading.
    /// Default 13.
    pub rays: usize,
    /// Angular span of the ray fan (radians). Default 240 degrees.
    pub ray_fan: f64,
    /// Reach of each ray (m). Default 40.
    pub ray_range: f64,
    /// The UAV's radius (m): closer than this to an obstacle or wall is a collision. Default 1.
    pub uav_radius: f64,
    /// Within this distance of the goal (m) the transit succeeds. Default 6.
    pub goal_radius: f64,
    /// Steps before the transit times out. Default 150.
    pub max_steps: usize,
    /// Goal distances are divided by this in the observation (m). Default 200.
    pub distance_scale: f64,
}

impl Default for NavConfig {
    fn default() -> Self {
        NavConfig {
            speed: 4.0,
            dt: 1.0,
            max_yaw_step: PI / 6.0,
            rays: 13,
            ray_fan: 4.0 * PI / 3.0,
            ray_range: 40.0,
            uav_radius: 1.0,
            goal_radius: 6.0,
            max_steps: 150,
            distance_scale: 200.0,
        }
    }
}

/// Width of the observation vector besides the rays (see [`observation`]).
pub const OBS_EXTRA: usize = 6;

impl NavConfig {
    /// Checks every range (positive sizes, at least one ray, a fan of at most a full turn).
    pub fn validate(&self) -> Result<(), String> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !(pos(self.speed) && pos(self.dt) && pos(self.max_yaw_step)) {
            return Err("speed, dt and max_yaw_step must be finite and > 0".into());
        }
        if self.rays == 0 || self.rays > 360 {
            return Err("rays must be in 1..=360".into());
        }
        if !(self.ray_fan.is_finite() && self.ray_fan >= 0.0 && self.ray_fan <= 2.0 * PI) {
            return Err("ray_fan must be in [0, 2 pi]".into());
        }
        if !(pos(self.ray_range) && pos(self.goal_radius) && pos(self.distance_scale)) {
            return Err("ray_range, goal_radius and distance_scale must be finite and > 0".into());
        }
        if !(self.uav_radius.is_finite() && self.uav_radius >= 0.0) {
            return Err("uav_radius must be finite and >= 0".into());
        }
        if self.max_steps == 0 {
            return Err("max_steps must be > 0".into());
        }
        Ok(())
    }

    /// Length of the observation vector: one entry per ray plus [`OBS_EXTRA`].
    pub fn obs_dim(&self) -> usize {
        self.rays + OBS_EXTRA
    }

    /// Direction of ray `k` relative to the heading (radians, left positive).
    pub fn ray_offset(&self, k: usize) -> f64 {
        if self.rays == 1 {
            return 0.0;
        }
        // A full-turn fan would count the backward ray twice: spread over fan * (n-1)/n then.
        let span = if self.ray_fan >= 2.0 * PI - 1e-9 {
            self.ray_fan * (self.rays - 1) as f64 / self.rays as f64
        } else {
            self.ray_fan
        };
        -span / 2.0 + span * k as f64 / (self.rays - 1) as f64
    }

    /// The ray ranges (m) from `pos` with heading `heading` in `city`.
    pub fn cast_rays(&self, city: &City, pos: Vec2, heading: f64) -> Vec<f64> {
        (0..self.rays)
            .map(|k| city.ray(pos, heading + self.ray_offset(k), self.ray_range))
            .collect()
    }
}

/// Bearing of `goal` from `pos` relative to `heading`, in (-pi, pi], left positive.
pub fn relative_bearing(pos: Vec2, heading: f64, goal: Vec2) -> f64 {
    let d = goal - pos;
    let b = d.y.atan2(d.x) - heading;
    let w = normalize_heading(b + PI) - PI;
    if w <= -PI {
        PI
    } else {
        w
    }
}

/// The observation a navigator sees, as f32 (what the networks take):
/// `[ray_0 / range, .., ray_{n-1} / range, min(d / distance_scale, 1), bearing / pi,
///   sin bearing, cos bearing, sin heading, cos heading]`, with `d` the goal distance and
/// `bearing` the goal's bearing relative to the heading ([`relative_bearing`]). Rays are clamped
/// to [0, range]; a non-finite ray reads as 0 (blocked).
pub fn observation(cfg: &NavConfig, rays: &[f64], pos: Vec2, heading: f64, goal: Vec2) -> Vec<f32> {
    let mut o = Vec::with_capacity(rays.len() + OBS_EXTRA);
    for &r in rays {
        let r = if r.is_finite() { r } else { 0.0 };
        o.push((r.clamp(0.0, cfg.ray_range) / cfg.ray_range) as f32);
    }
    let d = (goal - pos).norm();
    let b = relative_bearing(pos, heading, goal);
    o.push((d / cfg.distance_scale).min(1.0) as f32);
    o.push((b / PI) as f32);
    o.push(b.sin() as f32);
    o.push(b.cos() as f32);
    o.push(heading.sin() as f32);
    o.push(heading.cos() as f32);
    o
}

/// How a step ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Still flying.
    Flying,
    /// Reached the goal.
    Reached,
    /// Touched an obstacle or a wall.
    Collided,
    /// Ran out of steps.
    TimedOut,
}

/// The UAV's state in a transit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavState {
    /// Position (m).
    pub pos: Vec2,
    /// Heading (radians, counter-clockwise from east, in [0, 2 pi)).
    pub heading: f64,
    /// Goal (m).
    pub goal: Vec2,
    /// Steps taken so far.
    pub steps: usize,
    /// Metres flown so far.
    pub path_length: f64,
}

/// What one step did: the outcome and the quantities the rewards read.
#[derive(Debug, Clone, PartialEq)]
pub struct StepResult {
    /// How the step ended.
    pub outcome: Outcome,
    /// Goal distance before the step (m).
    pub prev_distance: f64,
    /// Goal distance after the step (m).
    pub distance: f64,
    /// Heading change commanded and flown (radians, left positive).
    pub yaw: f64,
    /// Ray ranges after the step (m).
    pub rays: Vec<f64>,
}

impl NavState {
    /// A transit starting at `pos` with `heading`, towards `goal`.
    pub fn new(pos: Vec2, heading: f64, goal: Vec2) -> Self {
        NavState {
            pos,
            heading: normalize_heading(heading),
            goal,
            steps: 0,
            path_length: 0.0,
        }
    }

    /// Goal distance (m).
    pub fn distance(&self) -> f64 {
        (self.goal - self.pos).norm()
    }

    /// Turn by `yaw_command * max_yaw_step` (the command clamped to [-1, 1]; non-finite reads
    /// as 0), fly one step, and say how it ended. Collisions are checked along the flown
    /// segment, success at its end.
    pub fn step(&mut self, cfg: &NavConfig, city: &City, yaw_command: f64) -> StepResult {
        let a = if yaw_command.is_finite() {
            yaw_command.clamp(-1.0, 1.0)
        } else {
            0.0
        };
        let prev_distance = self.distance();
        let yaw = a * cfg.max_yaw_step;
        self.heading = normalize_heading(self.heading + yaw);
        let from = self.pos;
        let len = cfg.speed * cfg.dt;
        self.pos = from + Vec2::new(self.heading.cos(), self.heading.sin()) * len;
        self.steps += 1;
        self.path_length += len;
        let distance = self.distance();
        let outcome = if !city.segment_clear(from, self.pos, cfg.uav_radius) {
            Outcome::Collided
        } else if distance <= cfg.goal_radius {
            Outcome::Reached
        } else if self.steps >= cfg.max_steps {
            Outcome::TimedOut
        } else {
            Outcome::Flying
        };
        StepResult {
            outcome,
            prev_distance,
            distance,
            yaw,
            rays: cfg.cast_rays(city, self.pos, self.heading),
        }
    }
}

/// The AirSim source's reward: `success` on reaching the goal, `collision` on a collision,
/// otherwise `step + progress * (d_(t-1) - d_t) - yaw * |yaw change in radians|`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AirSimReward {
    /// Reward on reaching the goal. Default +10.
    pub success: f64,
    /// Reward on a collision. Default -10.
    pub collision: f64,
    /// Reward of every other step. Default -0.1.
    pub step: f64,
    /// Weight of the distance progress (per metre). Default 1.
    pub progress: f64,
    /// Weight of the yaw penalty (per radian of heading change). Default 1.
    pub yaw: f64,
}

impl Default for AirSimReward {
    fn default() -> Self {
        AirSimReward {
            success: 10.0,
            collision: -10.0,
            step: -0.1,
            progress: 1.0,
            yaw: 1.0,
        }
    }
}

/// The Fast-RDPG source's four terms (the slides name them; the weights are this project's):
/// a target reward `target * (d_(t-1) - d_t)`; an obstacle penalty
/// `-obstacle * max(0, 1 - min_ray / safe_distance)`; a free-space reward
/// `free_space * forward_ray / ray_range` when the heading points into free space (the forward
/// ray is the middle one); a transition penalty `-transition` every step. Reaching the goal adds
/// `success`, a collision `collision` (and ends the episode).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FastRdpgReward {
    /// Reward on reaching the goal. Default +10.
    pub success: f64,
    /// Reward on a collision. Default -10.
    pub collision: f64,
    /// Weight of the goal-distance progress (per metre). Default 1.
    pub target: f64,
    /// Largest obstacle penalty (at zero clearance). Default 1.
    pub obstacle: f64,
    /// Nearest ray reading below which the obstacle penalty starts (m). Default 8.
    pub safe_distance: f64,
    /// Weight of the free-space reward. Default 0.1.
    pub free_space: f64,
    /// Penalty of every step. Default 0.1.
    pub transition: f64,
}

impl Default for FastRdpgReward {
    fn default() -> Self {
        FastRdpgReward {
            success: 10.0,
            collision: -10.0,
            target: 1.0,
            obstacle: 1.0,
            safe_distance: 8.0,
            free_space: 0.1,
            transition: 0.1,
        }
    }
}

/// Which reward a navigation environment pays.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum NavReward {
    /// [`AirSimReward`].
    Airsim(AirSimReward),
    /// [`FastRdpgReward`].
    FastRdpg(FastRdpgReward),
}

impl NavReward {
    /// `airsim` or `fast_rdpg` with default weights.
    pub fn by_name(name: &str) -> Option<Self> {
        match name {
            "airsim" => Some(NavReward::Airsim(AirSimReward::default())),
            "fast_rdpg" | "fast-rdpg" => Some(NavReward::FastRdpg(FastRdpgReward::default())),
            _ => None,
        }
    }

    /// The name [`NavReward::by_name`] reads.
    pub fn name(&self) -> &'static str {
        match self {
            NavReward::Airsim(_) => "airsim",
            NavReward::FastRdpg(_) => "fast_rdpg",
        }
    }

    /// The reward of one step.
    pub fn reward(&self, cfg: &NavConfig, s: &StepResult) -> f64 {
        let progress = s.prev_distance - s.distance;
        match self {
            NavReward::Airsim(w) => match s.outcome {
                Outcome::Reached => w.success,
                Outcome::Collided => w.collision,
                _ => w.step + w.progress * progress - w.yaw * s.yaw.abs(),
            },
            NavReward::FastRdpg(w) => {
                let terminal = match s.outcome {
                    Outcome::Reached => w.success,
                    Outcome::Collided => return w.collision,
                    _ => 0.0,
                };
                let nearest = s.rays.iter().copied().fold(f64::INFINITY, f64::min);
                let obstacle = if w.safe_distance > 0.0 && nearest.is_finite() {
                    w.obstacle * (1.0 - nearest / w.safe_distance).max(0.0)
                } else {
                    0.0
                };
                let forward = s.rays.get(s.rays.len() / 2).copied().unwrap_or(0.0);
                let free = w.free_space * (forward / cfg.ray_range).clamp(0.0, 1.0);
                terminal + w.target * progress - obstacle + free - w.transition
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::city::Obstacle;

    fn open_city() -> City {
        City::new(100.0, 100.0, vec![]).unwrap()
    }

    #[test]
    fn a_step_turns_then_flies_at_constant_speed() {
        let cfg = NavConfig::default();
        let mut s = NavState::new(Vec2::new(50.0, 50.0), 0.0, Vec2::new(90.0, 50.0));
        let r = s.step(&cfg, &open_city(), 1.0);
        // 30 degrees left, then 4 m: (50 + 4 cos 30, 50 + 4 sin 30).
        assert!((s.pos.x - (50.0 + 4.0 * (PI / 6.0).cos())).abs() < 1e-12);
        assert!((s.pos.y - 52.0).abs() < 1e-12);
        assert!((r.yaw - PI / 6.0).abs() < 1e-12);
        assert_eq!(r.outcome, Outcome::Flying);
        assert_eq!(s.path_length, 4.0);
        // Out-of-range and non-finite commands: clamped, and read as straight.
        let before = s.heading;
        s.step(&cfg, &open_city(), f64::NAN);
        assert_eq!(s.heading, before);
    }

    #[test]
    fn outcomes_collision_goal_timeout() {
        let cfg = NavConfig {
            max_steps: 3,
            ..NavConfig::default()
        };
        let wall = City::new(
            100.0,
            100.0,
            vec![Obstacle::Rect {
                x: 56.0,
                y: 50.0,
                half_width: 1.0,
                half_height: 10.0,
            }],
        )
        .unwrap();
        let mut s = NavState::new(Vec2::new(50.0, 50.0), 0.0, Vec2::new(90.0, 50.0));
        // First step to x = 54: 1 m from the wall face at 55 is a touch with radius 1? 55 - 54 = 1,
        // not < 1: still flying. The second step crosses it.
        assert_eq!(s.step(&cfg, &wall, 0.0).outcome, Outcome::Flying);
        assert_eq!(s.step(&cfg, &wall, 0.0).outcome, Outcome::Collided);
        let mut s = NavState::new(Vec2::new(50.0, 50.0), 0.0, Vec2::new(59.0, 50.0));
        assert_eq!(s.step(&cfg, &open_city(), 0.0).outcome, Outcome::Reached);
        let mut s = NavState::new(Vec2::new(50.0, 50.0), PI / 2.0, Vec2::new(10.0, 10.0));
        for _ in 0..2 {
            assert_eq!(s.step(&cfg, &open_city(), 0.0).outcome, Outcome::Flying);
        }
        assert_eq!(s.step(&cfg, &open_city(), 0.0).outcome, Outcome::TimedOut);
    }

    #[test]
    fn observation_layout_and_bearing() {
        let cfg = NavConfig {
            rays: 3,
            ray_fan: PI,
            ..NavConfig::default()
        };
        assert!((cfg.ray_offset(0) + PI / 2.0).abs() < 1e-12);
        assert!(cfg.ray_offset(1).abs() < 1e-12);
        // Goal due north of a UAV heading east: bearing +90 degrees (left).
        let b = relative_bearing(Vec2::new(0.0, 0.0), 0.0, Vec2::new(0.0, 10.0));
        assert!((b - PI / 2.0).abs() < 1e-12);
        // Behind: pi, not -pi.
        let b = relative_bearing(Vec2::new(0.0, 0.0), 0.0, Vec2::new(-10.0, 0.0));
        assert!((b - PI).abs() < 1e-12);
        let o = observation(
            &cfg,
            &[20.0, 80.0, f64::NAN],
            Vec2::new(0.0, 0.0),
            0.0,
            Vec2::new(0.0, 100.0),
        );
        assert_eq!(o.len(), cfg.obs_dim());
        assert_eq!(&o[..3], &[0.5, 1.0, 0.0]);
        assert_eq!(o[3], 0.5); // 100 m / 200 m
        assert!((o[4] - 0.5).abs() < 1e-7); // bearing / pi
        assert!((o[5] - 1.0).abs() < 1e-7 && o[6].abs() < 1e-7);
        assert!(o[7].abs() < 1e-7 && (o[8] - 1.0).abs() < 1e-7);
    }

    #[test]
    fn rewards_by_hand() {
        let cfg = NavConfig::default();
        let s = StepResult {
            outcome: Outcome::Flying,
            prev_distance: 100.0,
            distance: 97.0,
            yaw: -0.5,
            rays: vec![40.0, 4.0, 40.0],
        };
        let air = NavReward::by_name("airsim").unwrap();
        // -0.1 + 3 - 0.5
        assert!((air.reward(&cfg, &s) - 2.4).abs() < 1e-12);
        let fr = NavReward::by_name("fast_rdpg").unwrap();
        // progress 3; obstacle 1 * (1 - 4/8) = 0.5; free 0.1 * 4/40 = 0.01; transition 0.1.
        assert!((fr.reward(&cfg, &s) - (3.0 - 0.5 + 0.01 - 0.1)).abs() < 1e-12);
        let hit = StepResult {
            outcome: Outcome::Collided,
            ..s.clone()
        };
        assert_eq!(air.reward(&cfg, &hit), -10.0);
        assert_eq!(fr.reward(&cfg, &hit), -10.0);
        let won = StepResult {
            outcome: Outcome::Reached,
            ..s
        };
        assert_eq!(air.reward(&cfg, &won), 10.0);
        assert!((fr.reward(&cfg, &won) - (10.0 + 3.0 - 0.5 + 0.01 - 0.1)).abs() < 1e-12);
    }
}
