//! One UAV in transit through a [`City`]: constant speed and altitude, a yaw change per step,
//! range-sensor rays, the observation a navigator sees, and the two rewards of the navigation
//! sources (docs/model.md, "Transit through a city").
//!
//! Conventions: headings in radians counter-clockwise from east; a yaw command `a` in [-1, 1] is
//! the heading change as a fraction of [`NavConfig::max_yaw_step`], positive to the left
//! (counter-clockwise). By default each step first turns, then flies `speed * dt` straight; with
//! [`NavConfig::turn_rate`] set it flies an arc at that turn rate until the commanded heading is
//! reached and straight for the rest of the step, as an airframe turns ([`step_motion`]).
//!
//! [`shield`] is the serve-time ray shield: it never lets a step fly into a ray shorter than the
//! step plus the UAV's radius plus a margin, picking the closest safe heading within the turn
//! limit or slowing down.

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
    /// The airframe's largest turn rate (radians/s). When set, a step flies an arc at this
    /// rate until the commanded heading is reached, then straight (the heading change of a step
    /// is then at most `turn_rate * dt`). Default none: turn on the spot, then fly straight.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub turn_rate: Option<f64>,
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
            turn_rate: None,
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
        if let Some(w) = self.turn_rate {
            if !pos(w) {
                return Err("turn_rate must be finite and > 0 (radians/s)".into());
            }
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
    /// The least distance from the flown path to an obstacle, walls left out (m; infinite in
    /// a city without obstacles).
    pub clearance: f64,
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

    /// Fly one step at full speed ([`NavState::step_at`] with speed fraction 1).
    pub fn step(&mut self, cfg: &NavConfig, city: &City, yaw_command: f64) -> StepResult {
        self.step_at(cfg, city, yaw_command, 1.0)
    }

    /// Fly one step ([`step_motion`]: the yaw command clamped to [-1, 1], non-finite reads as 0;
    /// `speed_fraction` of the speed) and say how it ended. Collisions are checked along the
    /// flown path, success at its end.
    pub fn step_at(
        &mut self,
        cfg: &NavConfig,
        city: &City,
        yaw_command: f64,
        speed_fraction: f64,
    ) -> StepResult {
        let prev_distance = self.distance();
        let m = step_motion(cfg, self.pos, self.heading, yaw_command, speed_fraction);
        let collided = m
            .points
            .windows(2)
            .any(|w| !city.segment_clear(w[0], w[1], cfg.uav_radius));
        let clearance = m
            .points
            .windows(2)
            .map(|w| city.obstacle_clearance_along(w[0], w[1], 0.25))
            .fold(f64::INFINITY, f64::min);
        self.heading = m.heading;
        self.pos = m.end();
        self.steps += 1;
        self.path_length += m.length;
        let distance = self.distance();
        let outcome = if collided {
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
            yaw: m.yaw,
            rays: cfg.cast_rays(city, self.pos, self.heading),
            clearance,
        }
    }
}

/// One step's flight ([`step_motion`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    /// Heading change flown (radians, left positive).
    pub yaw: f64,
    /// Heading at the end (radians, in [0, 2 pi)).
    pub heading: f64,
    /// Metres flown.
    pub length: f64,
    /// Points of the path, the start first and the end last: the two ends of a straight step;
    /// along an arc, points at most 0.5 m apart (the path between them is their chord).
    pub points: Vec<Vec2>,
}

impl Motion {
    /// Where the step ends.
    pub fn end(&self) -> Vec2 {
        *self.points.last().expect("a motion has its start and end")
    }
}

/// The flight of one step from `pos` with `heading`: the yaw command `yaw_command` (clamped to
/// [-1, 1]; non-finite reads as 0) asks for a heading change of `yaw_command * max_yaw_step`,
/// flown at `speed_fraction` (clamped to [0, 1]; non-finite reads as 1) of the speed for `dt`.
/// Without [`NavConfig::turn_rate`] the UAV turns on the spot, then flies straight. With it, the
/// change is at most `turn_rate * dt`, flown as an arc of radius `speed / turn_rate` until the
/// new heading is reached, then straight for the rest of the step.
pub fn step_motion(
    cfg: &NavConfig,
    pos: Vec2,
    heading: f64,
    yaw_command: f64,
    speed_fraction: f64,
) -> Motion {
    let a = if yaw_command.is_finite() {
        yaw_command.clamp(-1.0, 1.0)
    } else {
        0.0
    };
    let f = if speed_fraction.is_finite() {
        speed_fraction.clamp(0.0, 1.0)
    } else {
        1.0
    };
    let v = cfg.speed * f;
    let length = v * cfg.dt;
    let mut yaw = a * cfg.max_yaw_step;
    let points = match cfg.turn_rate {
        None => {
            let h = normalize_heading(heading + yaw);
            vec![pos, pos + Vec2::new(h.cos(), h.sin()) * length]
        }
        Some(w) => {
            yaw = yaw.clamp(-w * cfg.dt, w * cfg.dt);
            let n = ((length / 0.5).ceil() as usize).max(1);
            (0..=n)
                .map(|k| arc_point(pos, heading, yaw, w, v, cfg.dt * k as f64 / n as f64))
                .collect()
        }
    };
    Motion {
        yaw,
        heading: normalize_heading(heading + yaw),
        length,
        points,
    }
}

/// Position `t` seconds into a step that turns by `yaw` at rate `w` (radians/s), then flies
/// straight, at speed `v` from `pos` with `heading`.
fn arc_point(pos: Vec2, heading: f64, yaw: f64, w: f64, v: f64, t: f64) -> Vec2 {
    let t_turn = yaw.abs() / w;
    let turned = if yaw == 0.0 {
        pos
    } else {
        // Heading h(s) = heading + r s with r = sign(yaw) w: the integral of v (cos h, sin h).
        let r = yaw.signum() * w;
        let h = heading + r * t.min(t_turn);
        pos + Vec2::new(h.sin() - heading.sin(), heading.cos() - h.cos()) * (v / r)
    };
    if t > t_turn {
        let h = heading + yaw;
        turned + Vec2::new(h.cos(), h.sin()) * (v * (t - t_turn))
    } else {
        turned
    }
}

/// Settings of the ray shield ([`shield`]). Every field has a default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShieldConfig {
    /// Whether commands are shielded at all. Default true.
    pub enabled: bool,
    /// Clearance kept beyond the UAV's radius (m). Default 0.5 (A*'s own margin).
    pub margin: f64,
}

impl Default for ShieldConfig {
    fn default() -> Self {
        ShieldConfig {
            enabled: true,
            margin: 0.5,
        }
    }
}

/// What the shield lets the UAV fly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shielded {
    /// The yaw command to fly, in [-1, 1].
    pub yaw_command: f64,
    /// Share of the speed to fly at, in [0, 1].
    pub speed_fraction: f64,
    /// Whether this differs from the navigator's command at full speed.
    pub changed: bool,
}

/// The range (m) along `offset` radians off the heading (left positive), interpolated linearly
/// in angle between the two nearest rays of `rays` (laid out as [`NavConfig::ray_offset`]).
/// Readings are clamped to [0, ray_range], a non-finite one reads as 0; a direction outside
/// the fan is unseen and reads as 0.
pub fn ray_towards(cfg: &NavConfig, rays: &[f64], offset: f64) -> f64 {
    let read = |k: usize| {
        let r = rays[k];
        if r.is_finite() {
            r.clamp(0.0, cfg.ray_range)
        } else {
            0.0
        }
    };
    let n = rays.len();
    if n == 0 {
        return 0.0;
    }
    if n == 1 {
        return if offset.abs() < 1e-9 { read(0) } else { 0.0 };
    }
    let (lo, hi) = (cfg.ray_offset(0), cfg.ray_offset(n - 1));
    if offset < lo - 1e-9 || offset > hi + 1e-9 || hi <= lo {
        return 0.0;
    }
    let x = ((offset - lo) / ((hi - lo) / (n - 1) as f64)).clamp(0.0, (n - 1) as f64);
    let k = (x.floor() as usize).min(n - 2);
    let f = x - k as f64;
    read(k) * (1.0 - f) + read(k + 1) * f
}

/// Distance from `q` to the polyline through `points`.
fn distance_to_path(q: Vec2, points: &[Vec2]) -> f64 {
    if points.len() == 1 {
        return (q - points[0]).norm();
    }
    points
        .windows(2)
        .map(|w| {
            let (a, d) = (w[0], w[1] - w[0]);
            let l2 = d.dot(&d);
            let t = if l2 > 0.0 {
                ((q - a).dot(&d) / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (q - (a + d * t)).norm()
        })
        .fold(f64::INFINITY, f64::min)
}

/// The ray shield: whether the step `yaw_command` asks for may be flown, given the ray
/// readings `rays` (laid out as [`NavConfig::ray_offset`]), and if not what to fly instead.
///
/// A step (its path from [`step_motion`], in the UAV's own frame) is safe when
/// - the range towards its end ([`ray_towards`]) is at least the distance flown to that end
///   plus the UAV's radius plus `margin`, and
/// - every point a ray hit (a reading shorter than the reach) keeps `keep` from the path,
///   `keep` being the UAV's radius plus `margin`, or the nearest hit's range when the UAV is
///   already closer than that (it may then fly along an obstacle but not towards it).
///
/// The navigator's command is kept when it is safe at full speed; otherwise the safe command
/// closest to it (commands 1/30 of the turn limit apart) at full speed, then at half and a
/// quarter of it; when none is safe the UAV hovers (speed 0) and turns towards the longest
/// range within the turn limit. Errors when the reading count is not [`NavConfig::rays`].
pub fn shield(
    cfg: &NavConfig,
    sh: &ShieldConfig,
    rays: &[f64],
    yaw_command: f64,
) -> Result<Shielded, String> {
    let a0 = if yaw_command.is_finite() {
        yaw_command.clamp(-1.0, 1.0)
    } else {
        0.0
    };
    if !sh.enabled {
        return Ok(Shielded {
            yaw_command: a0,
            speed_fraction: 1.0,
            changed: false,
        });
    }
    if rays.len() != cfg.rays {
        return Err(format!(
            "{} ray readings; the shield needs {}",
            rays.len(),
            cfg.rays
        ));
    }
    if !(sh.margin.is_finite() && sh.margin >= 0.0) {
        return Err("the shield's margin must be finite and >= 0".into());
    }
    let hits: Vec<Vec2> = rays
        .iter()
        .enumerate()
        .filter(|(_, r)| r.is_finite() && **r < cfg.ray_range)
        .map(|(k, &r)| {
            let t = cfg.ray_offset(k);
            Vec2::new(t.cos(), t.sin()) * r.max(0.0)
        })
        .collect();
    let nearest = hits.iter().map(|q| q.norm()).fold(f64::INFINITY, f64::min);
    let keep = (cfg.uav_radius + sh.margin).min(nearest);
    let origin = Vec2::new(0.0, 0.0);
    let safe = |a: f64, f: f64| {
        let m = step_motion(cfg, origin, 0.0, a, f);
        let end = m.end();
        let d = end.norm();
        if d > 1e-9 && ray_towards(cfg, rays, end.y.atan2(end.x)) < d + cfg.uav_radius + sh.margin {
            return false;
        }
        hits.iter()
            .all(|&q| distance_to_path(q, &m.points) >= keep - 1e-9)
    };
    let mut candidates: Vec<f64> = (0..=60).map(|j| -1.0 + j as f64 / 30.0).collect();
    candidates.sort_by(|x, y| {
        (x - a0)
            .abs()
            .total_cmp(&(y - a0).abs())
            .then(x.abs().total_cmp(&y.abs()))
    });
    for f in [1.0, 0.5, 0.25] {
        if let Some(a) = std::iter::once(a0)
            .chain(candidates.iter().copied())
            .find(|&a| safe(a, f))
        {
            return Ok(Shielded {
                yaw_command: a,
                speed_fraction: f,
                changed: a != a0 || f != 1.0,
            });
        }
    }
    let open = |a: f64| ray_towards(cfg, rays, step_motion(cfg, origin, 0.0, a, 0.0).yaw);
    let a = candidates
        .iter()
        .copied()
        .fold(a0, |best, a| if open(a) > open(best) { a } else { best });
    Ok(Shielded {
        yaw_command: a,
        speed_fraction: 0.0,
        changed: true,
    })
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
/// ray is the middle one); a transition penalty `-transition` every step; and this project's
/// clearance penalty `-clearance * max(0, 1 - c / clearance_distance)`, `c` the step's least
/// distance to a building ([`StepResult::clearance`]), off by default. Reaching the goal adds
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
    /// Largest clearance penalty (at zero distance to a building). Default 0 (off).
    pub clearance: f64,
    /// Distance to a building below which the clearance penalty starts (m). Default 4.
    pub clearance_distance: f64,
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
            clearance: 0.0,
            clearance_distance: 4.0,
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
                let near = if w.clearance > 0.0 && w.clearance_distance > 0.0 {
                    w.clearance * (1.0 - s.clearance / w.clearance_distance).max(0.0)
                } else {
                    0.0
                };
                terminal + w.target * progress - obstacle + free - w.transition - near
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
            clearance: 3.0,
        };
        let air = NavReward::by_name("airsim").unwrap();
        // -0.1 + 3 - 0.5
        assert!((air.reward(&cfg, &s) - 2.4).abs() < 1e-12);
        let fr = NavReward::by_name("fast_rdpg").unwrap();
        // progress 3; obstacle 1 * (1 - 4/8) = 0.5; free 0.1 * 4/40 = 0.01; transition 0.1.
        assert!((fr.reward(&cfg, &s) - (3.0 - 0.5 + 0.01 - 0.1)).abs() < 1e-12);
        // The clearance term: 3 m from a building, penalty 2 below 4 m: 2 (1 - 3/4) = 0.5;
        // none without a building.
        let near = NavReward::FastRdpg(FastRdpgReward {
            clearance: 2.0,
            clearance_distance: 4.0,
            ..FastRdpgReward::default()
        });
        let r = near.reward(&cfg, &s);
        assert!((r - (3.0 - 0.5 + 0.01 - 0.1 - 0.5)).abs() < 1e-12, "{r}");
        let open = StepResult {
            clearance: f64::INFINITY,
            ..s.clone()
        };
        assert!((near.reward(&cfg, &open) - fr.reward(&cfg, &open)).abs() < 1e-12);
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

    #[test]
    fn a_turn_rate_flies_arcs_of_radius_speed_over_rate() {
        let w = PI / 6.0; // 30 degrees/s
        let cfg = NavConfig {
            turn_rate: Some(w),
            ..NavConfig::default()
        };
        cfg.validate().unwrap();
        let rho = 4.0 / w; // 7.639 m
                           // A full 30-degree command turns for the whole second: an arc from (0, 0) heading east
                           // ends at (rho sin 30, rho (1 - cos 30)).
        let m = step_motion(&cfg, Vec2::new(0.0, 0.0), 0.0, 1.0, 1.0);
        assert!((m.end().x - rho * 0.5).abs() < 1e-9);
        assert!((m.end().y - rho * (1.0 - (PI / 6.0).cos())).abs() < 1e-9);
        assert!((m.heading - PI / 6.0).abs() < 1e-12 && m.length == 4.0);
        // Every point lies on the circle of radius rho centred (0, rho).
        for p in &m.points {
            assert!(((p - Vec2::new(0.0, rho)).norm() - rho).abs() < 1e-9);
        }
        // Half the command to the right: 0.5 s of arc (15 degrees), then 2 m straight.
        let m = step_motion(&cfg, Vec2::new(0.0, 0.0), 0.0, -0.5, 1.0);
        let a = PI / 12.0;
        let want =
            Vec2::new(rho * a.sin(), -rho * (1.0 - a.cos())) + Vec2::new(a.cos(), -a.sin()) * 2.0;
        assert!((m.end() - want).norm() < 1e-9, "{:?} vs {want:?}", m.end());
        // The turn per step is capped at turn_rate * dt.
        let wide = NavConfig {
            max_yaw_step: PI / 3.0,
            ..cfg.clone()
        };
        assert!((step_motion(&wide, Vec2::new(0.0, 0.0), 0.0, 1.0, 1.0).yaw - w).abs() < 1e-12);
        // Turn-then-fly at half speed: 2 m along the new heading.
        let m = step_motion(&NavConfig::default(), Vec2::new(1.0, 1.0), 0.0, 1.0, 0.5);
        assert!((m.end() - Vec2::new(1.0 + 2.0 * (PI / 6.0).cos(), 2.0)).norm() < 1e-12);
        assert!(NavConfig {
            turn_rate: Some(0.0),
            ..NavConfig::default()
        }
        .validate()
        .is_err());
    }

    #[test]
    fn an_arc_collides_where_turn_then_fly_does_not() {
        // A post 1 m east of where a 30-degree arc ends: turn-then-fly ends at
        // (4 cos 30, 4 sin 30) = (3.46, 2.00), the arc at (3.82, 1.02), 0.7 m from the post's
        // edge (a collision with the 1 m radius).
        let post = City::new(
            100.0,
            100.0,
            vec![Obstacle::Circle {
                x: 50.0 + 3.82 + 1.0,
                y: 50.0 + 1.02,
                radius: 0.3,
            }],
        )
        .unwrap();
        let mut s = NavState::new(Vec2::new(50.0, 50.0), 0.0, Vec2::new(90.0, 90.0));
        let r = s.step(&NavConfig::default(), &post, 1.0);
        assert_eq!(r.outcome, Outcome::Flying);
        // Its least distance to the post: the end (3.46, 2.00) to (4.82, 1.02) (the segment's
        // nearest point), minus 0.3: 1.37 m.
        let want = (4.82f64 - 3.0f64.sqrt() * 2.0).hypot(2.0 - 1.02) - 0.3;
        assert!(
            (r.clearance - want).abs() < 0.05,
            "{} vs {want}",
            r.clearance
        );
        let cfg = NavConfig {
            turn_rate: Some(PI / 6.0),
            ..NavConfig::default()
        };
        let mut s = NavState::new(Vec2::new(50.0, 50.0), 0.0, Vec2::new(90.0, 90.0));
        assert_eq!(s.step(&cfg, &post, 1.0).outcome, Outcome::Collided);
    }

    #[test]
    fn rays_are_interpolated_in_angle() {
        let cfg = NavConfig {
            rays: 3,
            ray_fan: PI,
            ..NavConfig::default()
        };
        let rays = [10.0, 20.0, 30.0]; // at -90, 0, +90 degrees
        assert!((ray_towards(&cfg, &rays, PI / 4.0) - 25.0).abs() < 1e-12);
        assert!((ray_towards(&cfg, &rays, -PI / 4.0) - 15.0).abs() < 1e-12);
        assert!((ray_towards(&cfg, &rays, PI / 6.0) - (20.0 + 10.0 / 3.0)).abs() < 1e-12);
        assert_eq!(ray_towards(&cfg, &rays, 0.0), 20.0);
        // Outside the fan nothing is seen.
        assert_eq!(ray_towards(&cfg, &rays, 1.8), 0.0);
    }

    /// Readings of a straight wall `d` m ahead, across the fan of `cfg`.
    fn wall_ahead(cfg: &NavConfig, d: f64) -> Vec<f64> {
        (0..cfg.rays)
            .map(|k| {
                let c = cfg.ray_offset(k).cos();
                if c > 1e-9 {
                    (d / c).min(cfg.ray_range)
                } else {
                    cfg.ray_range
                }
            })
            .collect()
    }

    #[test]
    fn the_shield_keeps_safe_commands_and_turns_away_from_a_wall() {
        let cfg = NavConfig::default();
        let sh = ShieldConfig::default();
        let open = vec![40.0; 13];
        let k = shield(&cfg, &sh, &open, 0.3).unwrap();
        assert_eq!(
            (k.yaw_command, k.speed_fraction, k.changed),
            (0.3, 1.0, false)
        );
        // A wall 5 m ahead. Straight on needs 4 + 1 + 0.5 = 5.5 m of ray: unsafe. Rays are
        // 20 degrees apart: between 0 and 20 degrees the interpolated ray is at most
        // 5 / cos 20 = 5.32 m; the wall's hit at 20 degrees is (5, 1.820) and a 4 m step at
        // angle p ends at 4 (cos p, sin p), which keeps 1.5 m from it only for
        // 40 cos p + 14.559 sin p <= 42.062, i.e. p >= 20.0 + 8.83 = 28.8 degrees: the first
        // candidate is 29 degrees (commands are 1 degree apart), on the side asked for.
        let rays = wall_ahead(&cfg, 5.0);
        let k = shield(&cfg, &sh, &rays, 0.1).unwrap();
        assert!((k.yaw_command - 29.0 / 30.0).abs() < 1e-12, "{k:?}");
        assert_eq!(k.speed_fraction, 1.0);
        assert!(k.changed);
        let k = shield(&cfg, &sh, &rays, -0.1).unwrap();
        assert!((k.yaw_command + 29.0 / 30.0).abs() < 1e-12, "{k:?}");
        // Already turning hard enough: kept.
        let k = shield(&cfg, &sh, &rays, 1.0).unwrap();
        assert_eq!((k.yaw_command, k.changed), (1.0, false));
        // Off: unchanged.
        let off = ShieldConfig {
            enabled: false,
            ..sh.clone()
        };
        assert!(!shield(&cfg, &off, &rays, 0.0).unwrap().changed);
    }

    #[test]
    fn the_shield_slows_down_then_hovers() {
        let cfg = NavConfig::default();
        let sh = ShieldConfig::default();
        // Ringed at 4 m: a 4 m step needs 5.5 m; half speed (2 m) needs 3.5 m and keeps 2 m
        // from every hit: the command is kept at half speed.
        let k = shield(&cfg, &sh, &[4.0; 13], 0.2).unwrap();
        assert_eq!(
            (k.yaw_command, k.speed_fraction, k.changed),
            (0.2, 0.5, true)
        );
        // Ringed at 2 m: even a quarter step (1 m) needs 2.5 m: hover, still turning.
        let k = shield(&cfg, &sh, &[2.0; 13], 0.2).unwrap();
        assert_eq!((k.yaw_command, k.speed_fraction), (0.2, 0.0));
        // Hovering, it turns towards the longest range within the turn limit.
        let mut rays = [2.0; 13];
        rays[5] = 3.0; // 20 degrees right
        let k = shield(&cfg, &sh, &rays, 0.5).unwrap();
        assert_eq!(k.speed_fraction, 0.0);
        assert!((k.yaw_command + 20.0 / 30.0).abs() < 1e-12, "{k:?}");
        // Wrong reading counts are refused.
        assert!(shield(&cfg, &sh, &[40.0; 5], 0.0).is_err());
    }
}
