//! Landing on a moving platform: the UAV, its velocity controller, the platform's trajectories,
//! touchdown, measurement noise, and the landing scenario file that sets all of them.
//!
//! **UAV.** A point mass whose horizontal velocity follows the commanded velocity reference
//! through a first-order lag, `dv/dt = (v_ref - v) / T`, with `T` the velocity loop's time
//! constant (`uav.time_constant`, default 0.3 s). A small quadrotor's attitude loop settles in
//! about 0.1 s and its velocity loop is tuned three to five times slower than that, so it follows
//! a step in velocity reference with a time constant of 0.2-0.5 s; 0.3 s is the middle of that
//! range. The reference is held over each agent period `dt` and the lag is integrated exactly:
//! with `alpha = exp(-dt / T)`, `v' = v_ref + (v - v_ref) alpha` and
//! `p' = p + v_ref dt + (v - v_ref) T (1 - alpha)`. The reference's norm is capped at `uav.v_max`.
//! The UAV descends at the constant `uav.descent_speed`, whatever the horizontal command, and is
//! kept inside the flight area (a geofence: a position past an edge is put back on it and the
//! velocity across the edge is zeroed).
//!
//! **Platform.** A square of side `platform.size` whose centre follows one of three
//! trajectories drawn per episode, each with a top speed drawn in
//! `[platform.min_top_speed, platform.top_speed]`:
//! - `linear`: back and forth along the area's longer side, `c + A sin(w t + phase)` with
//!   `A` the half length less the platform's half size and `w = v / A` (top speed `v` at the
//!   centre of the track), at a random offset across the track;
//! - `circular`: a circle about the area's centre of radius half the shorter side less the
//!   platform's half size, at speed `v`, in a random direction from a random phase;
//! - `random`: per axis a sum of three sinusoids of random frequency (0.1-0.6 rad/s), phase and
//!   weight, scaled so that the speed never exceeds `v` (the sum of each axis' `|amplitude x
//!   frequency|` is at most `v / sqrt 2`) and the platform never leaves the area: smooth and
//!   not periodic over an episode.
//!
//! **Touchdown.** The UAV's altitude is measured above the platform's surface; touchdown is the
//! moment it reaches 0 (the step is interpolated to the exact crossing). It is on the platform
//! (contact sensor `C = 1`) when its offset from the platform's centre is within half the
//! platform's size on both axes, and a success when within half of `platform.success_zone`
//! (the paper: a 1.0 m x 1.0 m zone on a 1.2 m x 1.2 m platform). Either way the episode ends;
//! so does running out of `max_steps`.

use crate::model::field::Vec2;
use crate::model::scenario::{json_path, scenario_name, ScenarioError};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, SQRT_2};

/// The landing scenarios shipped in `scenarios/landing/` and compiled into the binary.
pub const BUNDLED_LANDING: &[(&str, &str)] = &[
    (
        "land-train",
        include_str!("../../scenarios/landing/land-train.json"),
    ),
    (
        "land-train-noisy",
        include_str!("../../scenarios/landing/land-train-noisy.json"),
    ),
    (
        "land-train-altitude-noise",
        include_str!("../../scenarios/landing/land-train-altitude-noise.json"),
    ),
    (
        "land-slow",
        include_str!("../../scenarios/landing/land-slow.json"),
    ),
    (
        "land-fast",
        include_str!("../../scenarios/landing/land-fast.json"),
    ),
    (
        "land-random",
        include_str!("../../scenarios/landing/land-random.json"),
    ),
    (
        "land-circular",
        include_str!("../../scenarios/landing/land-circular.json"),
    ),
];

/// How the platform moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TrajectoryKind {
    /// Back and forth along the area's longer side (sinusoidal, periodic).
    Linear,
    /// A circle about the area's centre.
    Circular,
    /// A smooth non-periodic sum of sinusoids per axis.
    Random,
}

/// The UAV section of a landing scenario file (every field optional).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UavFile {
    /// Time constant of the velocity loop (s). Default 0.3.
    pub time_constant: Option<f64>,
    /// Largest horizontal velocity reference (m/s). Default 3.
    pub v_max: Option<f64>,
    /// Constant descent speed (m/s). Default 0.3.
    pub descent_speed: Option<f64>,
    /// Lowest start altitude above the platform's surface (m). Default 3.5.
    pub min_start_height: Option<f64>,
    /// Highest start altitude above the platform's surface (m). Default 4.5.
    pub max_start_height: Option<f64>,
}

/// The platform section of a landing scenario file (every field optional).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlatformFile {
    /// Side of the square platform (m). Default 1.2.
    pub size: Option<f64>,
    /// Side of the centred square a touchdown must be in to count as a success (m). Default 1.0.
    pub success_zone: Option<f64>,
    /// Trajectory kinds; each episode draws one uniformly. Default `["linear"]`.
    pub trajectories: Option<Vec<TrajectoryKind>>,
    /// Largest top speed (m/s). Default 1.
    pub top_speed: Option<f64>,
    /// Smallest top speed (m/s); each episode draws its top speed uniformly in
    /// `[min_top_speed, top_speed]`. Default: `top_speed`.
    pub min_top_speed: Option<f64>,
}

/// Measurement noise: a zero-mean Gaussian added to each state variable the controller reads.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MeasurementNoise {
    /// Standard deviation on each horizontal position offset (m). Default 0.
    pub position: f64,
    /// Standard deviation on the altitude above the platform (m). Default 0.
    pub height: f64,
    /// Standard deviation on each horizontal velocity (m/s), relative and absolute. Default 0.
    pub velocity: f64,
    /// Standard deviation on the contact sensor's 0/1 reading. Default 0.
    pub contact: f64,
}

impl MeasurementNoise {
    /// No noise.
    pub const NONE: MeasurementNoise = MeasurementNoise {
        position: 0.0,
        height: 0.0,
        velocity: 0.0,
        contact: 0.0,
    };

    /// Whether every standard deviation is zero.
    pub fn is_none(&self) -> bool {
        *self == Self::NONE
    }
}

/// Weights of the shaping function (Eq. 10 of the landing paper):
/// `shaping = -position |p_xy| - velocity |v_xy| - action |a| + contact C (1 - |a_x|) + contact
/// C (1 - |a_y|)` on the normalised state and action; the reward is its change over a step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ShapingWeights {
    /// Weight of the horizontal distance to the platform. Default 100.
    pub position: f64,
    /// Weight of the horizontal relative speed. Default 10.
    pub velocity: f64,
    /// Weight of the action's norm. Default 1.
    pub action: f64,
    /// Weight of each axis' contact term. Default 10.
    pub contact: f64,
}

impl Default for ShapingWeights {
    fn default() -> Self {
        ShapingWeights {
            position: 100.0,
            velocity: 10.0,
            action: 1.0,
            contact: 10.0,
        }
    }
}

/// The flight area, [0, width] x [0, height] (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LandingArea {
    /// Extent east (m).
    pub width: f64,
    /// Extent north (m).
    pub height: f64,
}

/// A landing scenario file as written: every field optional, unknown fields rejected.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LandingScenarioFile {
    /// Name (1-64 of `A-Z a-z 0-9 . _ -`). Default: the file stem.
    pub name: Option<String>,
    /// Free text. Default empty.
    pub description: Option<String>,
    /// The flight area (m). Default 3 x 6 (the paper's training area).
    pub area: Option<LandingArea>,
    /// Agent period (s). Default 0.05 (20 Hz).
    pub dt: Option<f64>,
    /// Most agent steps an episode. Default 900.
    pub max_steps: Option<u32>,
    /// The UAV.
    pub uav: Option<UavFile>,
    /// The platform.
    pub platform: Option<PlatformFile>,
    /// Measurement noise. Default none.
    pub noise: Option<MeasurementNoise>,
    /// Shaping weights. Default the paper's.
    pub shaping: Option<ShapingWeights>,
    /// Seed for anything random derived from the scenario. Default 0.
    pub seed: Option<u64>,
}

/// A validated landing scenario with every default filled in.
#[derive(Debug, Clone, PartialEq)]
pub struct LandingScenario {
    /// Name.
    pub name: String,
    /// Free text.
    pub description: String,
    /// Flight area (m).
    pub area: LandingArea,
    /// Agent period (s).
    pub dt: f64,
    /// Most agent steps an episode.
    pub max_steps: u32,
    /// Velocity-loop time constant T (s).
    pub time_constant: f64,
    /// Largest horizontal velocity reference (m/s).
    pub v_max: f64,
    /// Constant descent speed (m/s).
    pub descent_speed: f64,
    /// Start altitude range above the platform's surface (m).
    pub start_height: (f64, f64),
    /// Platform side (m).
    pub platform_size: f64,
    /// Success zone side (m).
    pub success_zone: f64,
    /// Trajectory kinds drawn from.
    pub trajectories: Vec<TrajectoryKind>,
    /// Top speed range (m/s).
    pub top_speed: (f64, f64),
    /// Measurement noise.
    pub noise: MeasurementNoise,
    /// Shaping weights.
    pub shaping: ShapingWeights,
    /// Seed.
    pub seed: u64,
}

fn positive(v: f64, unit: &str) -> Result<f64, String> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("expected a finite number > 0 ({unit}), got {v}"))
    }
}

fn nonneg(v: f64, unit: &str) -> Result<f64, String> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("expected a finite number >= 0 ({unit}), got {v}"))
    }
}

impl LandingScenario {
    /// Parse and validate a landing scenario from JSON text; `source_name` names it in errors
    /// and gives the default name (its stem).
    pub fn from_json(text: &str, source_name: &str) -> Result<Self, ScenarioError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let file: LandingScenarioFile =
            serde_path_to_error::deserialize(de).map_err(|e| ScenarioError {
                source_name: source_name.to_string(),
                path: json_path(e.path()),
                message: e.into_inner().to_string(),
            })?;
        Self::resolve(file, source_name)
    }

    /// A bundled landing scenario by name.
    pub fn bundled(name: &str) -> Option<Self> {
        BUNDLED_LANDING
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(n, text)| Self::from_json(text, n).expect("bundled scenarios are tested"))
    }

    /// Fill in the defaults and check every value.
    pub fn resolve(file: LandingScenarioFile, source_name: &str) -> Result<Self, ScenarioError> {
        let err = |path: &str, message: String| ScenarioError {
            source_name: source_name.to_string(),
            path: path.to_string(),
            message,
        };
        let name = scenario_name(file.name.as_deref(), source_name).map_err(|m| err("name", m))?;
        let area = file.area.unwrap_or(LandingArea {
            width: 3.0,
            height: 6.0,
        });
        positive(area.width, "m").map_err(|m| err("area.width", m))?;
        positive(area.height, "m").map_err(|m| err("area.height", m))?;
        if area.width > 10_000.0 || area.height > 10_000.0 {
            return Err(err(
                "area",
                format!(
                    "expected sides of at most 10000 m, got {} x {}",
                    area.width, area.height
                ),
            ));
        }
        let dt = positive(file.dt.unwrap_or(0.05), "s").map_err(|m| err("dt", m))?;
        if dt > 10.0 {
            return Err(err("dt", format!("expected at most 10 s, got {dt}")));
        }
        let max_steps = file.max_steps.unwrap_or(900);
        if !(1..=1_000_000).contains(&max_steps) {
            return Err(err(
                "max_steps",
                format!("expected 1..=1000000 steps, got {max_steps}"),
            ));
        }
        let u = file.uav.clone().unwrap_or_default();
        let time_constant = positive(u.time_constant.unwrap_or(0.3), "s")
            .map_err(|m| err("uav.time_constant", m))?;
        let v_max = positive(u.v_max.unwrap_or(3.0), "m/s").map_err(|m| err("uav.v_max", m))?;
        let descent_speed = positive(u.descent_speed.unwrap_or(0.3), "m/s")
            .map_err(|m| err("uav.descent_speed", m))?;
        let h_min = positive(u.min_start_height.unwrap_or(3.5), "m")
            .map_err(|m| err("uav.min_start_height", m))?;
        let h_max = positive(u.max_start_height.unwrap_or(4.5), "m")
            .map_err(|m| err("uav.max_start_height", m))?;
        if h_max < h_min {
            return Err(err(
                "uav.max_start_height",
                format!("must be >= uav.min_start_height ({h_min} m), got {h_max}"),
            ));
        }
        let p = file.platform.clone().unwrap_or_default();
        let size = positive(p.size.unwrap_or(1.2), "m").map_err(|m| err("platform.size", m))?;
        if size >= area.width.min(area.height) {
            return Err(err(
                "platform.size",
                format!(
                    "the platform must be smaller than the area's shorter side ({} m), got {size}",
                    area.width.min(area.height)
                ),
            ));
        }
        let zone = positive(p.success_zone.unwrap_or(1.0), "m")
            .map_err(|m| err("platform.success_zone", m))?;
        if zone > size {
            return Err(err(
                "platform.success_zone",
                format!("must be at most platform.size ({size} m), got {zone}"),
            ));
        }
        let trajectories = p
            .trajectories
            .clone()
            .unwrap_or_else(|| vec![TrajectoryKind::Linear]);
        if trajectories.is_empty() || trajectories.len() > 16 {
            return Err(err(
                "platform.trajectories",
                "expected 1-16 of linear, circular, random".into(),
            ));
        }
        let top =
            nonneg(p.top_speed.unwrap_or(1.0), "m/s").map_err(|m| err("platform.top_speed", m))?;
        let min_top = nonneg(p.min_top_speed.unwrap_or(top), "m/s")
            .map_err(|m| err("platform.min_top_speed", m))?;
        if min_top > top {
            return Err(err(
                "platform.min_top_speed",
                format!("must be at most platform.top_speed ({top} m/s), got {min_top}"),
            ));
        }
        if top >= v_max {
            return Err(err(
                "platform.top_speed",
                format!("must be below uav.v_max ({v_max} m/s), or the UAV cannot catch the platform, got {top}"),
            ));
        }
        let noise = file.noise.unwrap_or_default();
        for (k, v, unit) in [
            ("position", noise.position, "m"),
            ("height", noise.height, "m"),
            ("velocity", noise.velocity, "m/s"),
            ("contact", noise.contact, "1"),
        ] {
            nonneg(v, unit).map_err(|m| err(&format!("noise.{k}"), m))?;
        }
        let shaping = file.shaping.unwrap_or_default();
        for (k, v) in [
            ("position", shaping.position),
            ("velocity", shaping.velocity),
            ("action", shaping.action),
            ("contact", shaping.contact),
        ] {
            nonneg(v, "1").map_err(|m| err(&format!("shaping.{k}"), m))?;
        }
        Ok(LandingScenario {
            name,
            description: file.description.clone().unwrap_or_default(),
            area,
            dt,
            max_steps,
            time_constant,
            v_max,
            descent_speed,
            start_height: (h_min, h_max),
            platform_size: size,
            success_zone: zone,
            trajectories,
            top_speed: (min_top, top),
            noise,
            shaping,
            seed: file.seed.unwrap_or(0),
        })
    }

    /// The resolved scenario as a file (itself a valid landing scenario file).
    pub fn to_file(&self) -> LandingScenarioFile {
        LandingScenarioFile {
            name: Some(self.name.clone()),
            description: Some(self.description.clone()),
            area: Some(self.area),
            dt: Some(self.dt),
            max_steps: Some(self.max_steps),
            uav: Some(UavFile {
                time_constant: Some(self.time_constant),
                v_max: Some(self.v_max),
                descent_speed: Some(self.descent_speed),
                min_start_height: Some(self.start_height.0),
                max_start_height: Some(self.start_height.1),
            }),
            platform: Some(PlatformFile {
                size: Some(self.platform_size),
                success_zone: Some(self.success_zone),
                trajectories: Some(self.trajectories.clone()),
                top_speed: Some(self.top_speed.1),
                min_top_speed: Some(self.top_speed.0),
            }),
            noise: Some(self.noise),
            shaping: Some(self.shaping),
            seed: Some(self.seed),
        }
    }
}

/// A platform trajectory: the centre's position and velocity at any time, in closed form.
#[derive(Debug, Clone, PartialEq)]
pub enum Trajectory {
    /// `centre + axis A sin(w t + phase)`.
    Linear {
        /// Centre of the track (m).
        centre: Vec2,
        /// Unit vector along the track.
        axis: Vec2,
        /// Amplitude A (m).
        amplitude: f64,
        /// Angular frequency w (rad/s).
        omega: f64,
        /// Phase (rad).
        phase: f64,
    },
    /// `centre + R (cos, sin)(w t + phase)`.
    Circular {
        /// Centre of the circle (m).
        centre: Vec2,
        /// Radius R (m).
        radius: f64,
        /// Signed angular speed w (rad/s).
        omega: f64,
        /// Phase (rad).
        phase: f64,
    },
    /// Per axis `centre + sum_k a_k sin(w_k t + phase_k)`.
    Random {
        /// Centre (m).
        centre: Vec2,
        /// Per axis (x, then y): (amplitude m, angular frequency rad/s, phase rad) of each term.
        terms: [Vec<(f64, f64, f64)>; 2],
    },
}

impl Trajectory {
    /// A trajectory of `kind` with top speed `v` (m/s) inside `area` for a platform of side
    /// `size`, its free parameters drawn from `rng`.
    pub fn draw(
        kind: TrajectoryKind,
        v: f64,
        area: LandingArea,
        size: f64,
        rng: &mut ChaCha8Rng,
    ) -> Self {
        let half = size / 2.0;
        let centre = Vec2::new(area.width / 2.0, area.height / 2.0);
        match kind {
            TrajectoryKind::Linear => {
                let along_x = area.width >= area.height;
                let (long, short) = if along_x {
                    (area.width, area.height)
                } else {
                    (area.height, area.width)
                };
                let amplitude = long / 2.0 - half;
                let across = rng.random_range(half..=short - half);
                let (centre, axis) = if along_x {
                    (Vec2::new(centre.x, across), Vec2::new(1.0, 0.0))
                } else {
                    (Vec2::new(across, centre.y), Vec2::new(0.0, 1.0))
                };
                Trajectory::Linear {
                    centre,
                    axis,
                    amplitude,
                    omega: v / amplitude,
                    phase: rng.random_range(0.0..2.0 * PI),
                }
            }
            TrajectoryKind::Circular => {
                let radius = area.width.min(area.height) / 2.0 - half;
                let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                Trajectory::Circular {
                    centre,
                    radius,
                    omega: sign * v / radius,
                    phase: rng.random_range(0.0..2.0 * PI),
                }
            }
            TrajectoryKind::Random => {
                let mut axis_terms = |reach: f64| {
                    let raw: Vec<(f64, f64, f64)> = (0..3)
                        .map(|_| {
                            (
                                rng.random_range(0.5..=1.0),
                                rng.random_range(0.1..=0.6),
                                rng.random_range(0.0..2.0 * PI),
                            )
                        })
                        .collect();
                    let w_sum: f64 = raw.iter().map(|t| t.0).sum();
                    let speed_sum: f64 = raw.iter().map(|t| t.0 * t.1).sum();
                    let scale = (reach / w_sum).min(v / SQRT_2 / speed_sum);
                    raw.into_iter()
                        .map(|(a, w, ph)| (a * scale, w, ph))
                        .collect::<Vec<_>>()
                };
                let tx = axis_terms(area.width / 2.0 - half);
                let ty = axis_terms(area.height / 2.0 - half);
                Trajectory::Random {
                    centre,
                    terms: [tx, ty],
                }
            }
        }
    }

    /// The platform centre's position (m) at time `t` (s).
    pub fn position(&self, t: f64) -> Vec2 {
        match self {
            Trajectory::Linear {
                centre,
                axis,
                amplitude,
                omega,
                phase,
            } => centre + axis * (amplitude * (omega * t + phase).sin()),
            Trajectory::Circular {
                centre,
                radius,
                omega,
                phase,
            } => {
                let a = omega * t + phase;
                centre + Vec2::new(a.cos(), a.sin()) * *radius
            }
            Trajectory::Random { centre, terms } => {
                let f = |ts: &[(f64, f64, f64)]| {
                    ts.iter()
                        .map(|(a, w, ph)| a * (w * t + ph).sin())
                        .sum::<f64>()
                };
                centre + Vec2::new(f(&terms[0]), f(&terms[1]))
            }
        }
    }

    /// The platform centre's velocity (m/s) at time `t` (s).
    pub fn velocity(&self, t: f64) -> Vec2 {
        match self {
            Trajectory::Linear {
                axis,
                amplitude,
                omega,
                phase,
                ..
            } => axis * (amplitude * omega * (omega * t + phase).cos()),
            Trajectory::Circular {
                radius,
                omega,
                phase,
                ..
            } => {
                let a = omega * t + phase;
                Vec2::new(-a.sin(), a.cos()) * (radius * omega)
            }
            Trajectory::Random { terms, .. } => {
                let f = |ts: &[(f64, f64, f64)]| {
                    ts.iter()
                        .map(|(a, w, ph)| a * w * (w * t + ph).cos())
                        .sum::<f64>()
                };
                Vec2::new(f(&terms[0]), f(&terms[1]))
            }
        }
    }
}

/// What a controller reads each step: the state relative to the platform (the paper's six
/// variables) and, for controllers that feed it forward, the platform's own velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// UAV minus platform horizontal position (m).
    pub position: Vec2,
    /// UAV altitude above the platform's surface (m).
    pub height: f64,
    /// UAV minus platform horizontal velocity (m/s).
    pub velocity: Vec2,
    /// Contact sensor: 1 on the platform, 0 otherwise (noise makes it any real number).
    pub contact: f64,
    /// The platform's horizontal velocity (m/s).
    pub platform_velocity: Vec2,
}

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Touchdown {
    /// Time from the start to touchdown (s).
    pub t: f64,
    /// UAV minus platform centre at touchdown (m).
    pub offset: Vec2,
    /// The UAV came down on the platform (contact).
    pub on_platform: bool,
    /// The UAV came down inside the success zone.
    pub success: bool,
}

/// One landing episode: the UAV, the platform and the clock.
#[derive(Debug, Clone)]
pub struct LandingSim {
    /// The platform's trajectory this episode.
    pub trajectory: Trajectory,
    /// The UAV's horizontal position (m).
    pub uav_position: Vec2,
    /// The UAV's altitude above the platform's surface (m).
    pub uav_height: f64,
    /// The UAV's horizontal velocity (m/s).
    pub uav_velocity: Vec2,
    /// Time since the start (s).
    pub t: f64,
    /// Steps taken.
    pub steps: u32,
    /// Set once the UAV has touched down.
    pub touchdown: Option<Touchdown>,
    dt: f64,
    time_constant: f64,
    v_max: f64,
    descent_speed: f64,
    area: LandingArea,
    platform_half: f64,
    zone_half: f64,
    max_steps: u32,
}

impl LandingSim {
    /// A new episode of `sc`: trajectory kind, top speed, trajectory parameters, UAV start
    /// position (uniform over the area, at rest) and altitude drawn from `rng`.
    pub fn new(sc: &LandingScenario, rng: &mut ChaCha8Rng) -> Self {
        let kind = sc.trajectories[rng.random_range(0..sc.trajectories.len())];
        let (lo, hi) = sc.top_speed;
        let v = if hi > lo {
            rng.random_range(lo..=hi)
        } else {
            hi
        };
        let trajectory = Trajectory::draw(kind, v, sc.area, sc.platform_size, rng);
        let uav_position = Vec2::new(
            rng.random_range(0.0..=sc.area.width),
            rng.random_range(0.0..=sc.area.height),
        );
        let (h0, h1) = sc.start_height;
        let uav_height = if h1 > h0 {
            rng.random_range(h0..=h1)
        } else {
            h0
        };
        Self::with_start(sc, trajectory, uav_position, uav_height)
    }

    /// An episode of `sc` from a given start (the UAV at rest).
    pub fn with_start(
        sc: &LandingScenario,
        trajectory: Trajectory,
        uav_position: Vec2,
        uav_height: f64,
    ) -> Self {
        LandingSim {
            trajectory,
            uav_position,
            uav_height,
            uav_velocity: Vec2::zeros(),
            t: 0.0,
            steps: 0,
            touchdown: None,
            dt: sc.dt,
            time_constant: sc.time_constant,
            v_max: sc.v_max,
            descent_speed: sc.descent_speed,
            area: sc.area,
            platform_half: sc.platform_size / 2.0,
            zone_half: sc.success_zone / 2.0,
            max_steps: sc.max_steps,
        }
    }

    /// The platform centre's position now (m).
    pub fn platform_position(&self) -> Vec2 {
        self.trajectory.position(self.t)
    }

    /// The platform's velocity now (m/s).
    pub fn platform_velocity(&self) -> Vec2 {
        self.trajectory.velocity(self.t)
    }

    /// The true state a controller would read without noise.
    pub fn measure(&self) -> Measurement {
        let pv = self.platform_velocity();
        Measurement {
            position: self.uav_position - self.platform_position(),
            height: self.uav_height,
            velocity: self.uav_velocity - pv,
            contact: if self.touchdown.is_some_and(|t| t.on_platform) {
                1.0
            } else {
                0.0
            },
            platform_velocity: pv,
        }
    }

    /// Whether the episode is over (touched down, or out of steps).
    pub fn done(&self) -> bool {
        self.touchdown.is_some() || self.steps >= self.max_steps
    }

    /// Fly one agent period with the horizontal velocity reference `v_ref` (m/s; capped at
    /// `v_max`, a non-finite reference is taken as 0). Does nothing once the episode is over.
    pub fn step(&mut self, v_ref: Vec2) {
        if self.done() {
            return;
        }
        let mut r = if v_ref.x.is_finite() && v_ref.y.is_finite() {
            v_ref
        } else {
            Vec2::zeros()
        };
        let n = r.norm();
        if n > self.v_max {
            r *= self.v_max / n;
        }
        let alpha = (-self.dt / self.time_constant).exp();
        let (p0, z0) = (self.uav_position, self.uav_height);
        let mut p =
            p0 + r * self.dt + (self.uav_velocity - r) * (self.time_constant * (1.0 - alpha));
        let mut v = r + (self.uav_velocity - r) * alpha;
        let extent = [self.area.width, self.area.height];
        for k in 0..2 {
            if p[k] < 0.0 {
                p[k] = 0.0;
                v[k] = v[k].max(0.0);
            } else if p[k] > extent[k] {
                p[k] = extent[k];
                v[k] = v[k].min(0.0);
            }
        }
        let z = z0 - self.descent_speed * self.dt;
        self.steps += 1;
        if z <= 0.0 {
            // Interpolate to the moment the altitude crosses the surface.
            let f = if z0 > 0.0 { z0 / (z0 - z) } else { 0.0 };
            let t = self.t + f * self.dt;
            let at = p0 + (p - p0) * f;
            let offset = at - self.trajectory.position(t);
            let inside = |h: f64| offset.x.abs() <= h && offset.y.abs() <= h;
            self.touchdown = Some(Touchdown {
                t,
                offset,
                on_platform: inside(self.platform_half),
                success: inside(self.zone_half),
            });
            self.uav_position = at;
            self.uav_velocity = v;
            self.uav_height = 0.0;
            self.t = t;
            return;
        }
        self.uav_position = p;
        self.uav_velocity = v;
        self.uav_height = z;
        self.t += self.dt;
    }
}

/// `m` with `noise` added: a zero-mean Gaussian of the given standard deviation on every
/// variable (the platform's velocity gets the velocity noise too).
pub fn add_noise(m: &Measurement, noise: &MeasurementNoise, rng: &mut ChaCha8Rng) -> Measurement {
    if noise.is_none() {
        return *m;
    }
    let mut g = |s: f64| if s > 0.0 { s * normal(rng) } else { 0.0 };
    Measurement {
        position: m.position + Vec2::new(g(noise.position), g(noise.position)),
        height: m.height + g(noise.height),
        velocity: m.velocity + Vec2::new(g(noise.velocity), g(noise.velocity)),
        contact: m.contact + g(noise.contact),
        platform_velocity: m.platform_velocity + Vec2::new(g(noise.velocity), g(noise.velocity)),
    }
}

/// A standard normal draw (Box-Muller), value-stable across platforms.
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn sc() -> LandingScenario {
        LandingScenario::from_json("{}", "t.json").unwrap()
    }

    #[test]
    fn first_order_lag_matches_the_closed_form() {
        // From rest, a constant reference r: v(t) = r (1 - e^{-t/T}),
        // x(t) = r (t - T (1 - e^{-t/T})). T = 0.3 s, after 20 steps of 0.05 s (t = 1 s).
        let s = sc();
        let traj = Trajectory::Linear {
            centre: Vec2::new(1.5, 3.0),
            axis: Vec2::new(0.0, 1.0),
            amplitude: 2.4,
            omega: 0.0,
            phase: 0.0,
        };
        let mut sim = LandingSim::with_start(&s, traj, Vec2::new(0.5, 0.5), 4.0);
        for _ in 0..20 {
            sim.step(Vec2::new(1.0, 0.0));
        }
        let e = (-1.0f64 / 0.3).exp();
        assert!((sim.uav_velocity.x - (1.0 - e)).abs() < 1e-12);
        assert!((sim.uav_position.x - (0.5 + 1.0 - 0.3 * (1.0 - e))).abs() < 1e-12);
        assert!((sim.uav_height - (4.0 - 0.3)).abs() < 1e-12);
    }

    #[test]
    fn trajectories_keep_their_top_speed_and_stay_in_the_area() {
        let s = sc();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for kind in [
            TrajectoryKind::Linear,
            TrajectoryKind::Circular,
            TrajectoryKind::Random,
        ] {
            for _ in 0..20 {
                let tr = Trajectory::draw(kind, 1.0, s.area, 1.2, &mut rng);
                let mut top: f64 = 0.0;
                for k in 0..2000 {
                    let t = k as f64 * 0.05;
                    let p = tr.position(t);
                    assert!(p.x >= 0.6 - 1e-9 && p.x <= 2.4 + 1e-9, "{kind:?} {p}");
                    assert!(p.y >= 0.6 - 1e-9 && p.y <= 5.4 + 1e-9, "{kind:?} {p}");
                    // The velocity is the position's derivative (central difference).
                    let d = (tr.position(t + 1e-5) - tr.position(t - 1e-5)) / 2e-5;
                    assert!((d - tr.velocity(t)).norm() < 1e-6);
                    top = top.max(tr.velocity(t).norm());
                }
                assert!(top <= 1.0 + 1e-9, "{kind:?} top speed {top}");
                if kind != TrajectoryKind::Random {
                    assert!(top > 0.99, "{kind:?} reaches its top speed, got {top}");
                }
            }
        }
    }

    #[test]
    fn touchdown_is_interpolated_and_judged_on_the_offset() {
        let s = sc();
        // A static platform at (1.5, 3); the UAV hovers 0.45 m east of its centre.
        let traj = Trajectory::Circular {
            centre: Vec2::new(1.5, 3.0),
            radius: 0.0,
            omega: 0.0,
            phase: 0.0,
        };
        let mut sim = LandingSim::with_start(&s, traj.clone(), Vec2::new(1.95, 3.0), 0.1);
        // 0.1 m at 0.3 m/s: 1/3 s, i.e. 6.67 steps of 0.05 s.
        while !sim.done() {
            sim.step(Vec2::zeros());
        }
        let td = sim.touchdown.unwrap();
        assert_eq!(sim.steps, 7);
        assert!((td.t - 0.1 / 0.3).abs() < 1e-12);
        assert!(td.on_platform && td.success);
        let mut sim = LandingSim::with_start(&s, traj.clone(), Vec2::new(2.05, 3.0), 0.1);
        while !sim.done() {
            sim.step(Vec2::zeros());
        }
        let td = sim.touchdown.unwrap();
        assert!(
            td.on_platform && !td.success,
            "0.55 m off: on, not in the zone"
        );
        let mut sim = LandingSim::with_start(&s, traj, Vec2::new(2.2, 3.0), 0.1);
        while !sim.done() {
            sim.step(Vec2::zeros());
        }
        assert!(!sim.touchdown.unwrap().on_platform, "0.7 m off: missed");
    }

    #[test]
    fn the_geofence_holds_and_references_are_capped() {
        let s = sc();
        let traj = Trajectory::Circular {
            centre: Vec2::new(1.5, 3.0),
            radius: 0.0,
            omega: 0.0,
            phase: 0.0,
        };
        let mut sim = LandingSim::with_start(&s, traj, Vec2::new(1.5, 3.0), 4.0);
        let mut still = sim.clone();
        still.step(Vec2::new(100.0, f64::NAN));
        assert_eq!(
            still.uav_position,
            Vec2::new(1.5, 3.0),
            "a non-finite reference is 0"
        );
        for _ in 0..100 {
            sim.step(Vec2::new(100.0, 0.0));
        }
        assert_eq!(sim.uav_position.x, 3.0);
        assert_eq!(sim.uav_velocity.x, 0.0);
        let mut sim2 = sim.clone();
        sim2.uav_position.x = 1.0;
        sim2.uav_velocity = Vec2::zeros();
        sim2.step(Vec2::new(100.0, 0.0));
        let e = (-0.05f64 / 0.3).exp();
        assert!(
            (sim2.uav_velocity.x - 3.0 * (1.0 - e)).abs() < 1e-12,
            "capped at v_max"
        );
    }

    #[test]
    fn scenario_errors_name_the_field() {
        for (text, path) in [
            (r#"{"uav": {"time_constant": -1}}"#, "uav.time_constant"),
            (r#"{"platform": {"top_speed": 5}}"#, "platform.top_speed"),
            (
                r#"{"platform": {"size": 0.5, "success_zone": 1}}"#,
                "platform.success_zone",
            ),
            (r#"{"noise": {"position": -1}}"#, "noise.position"),
            (
                r#"{"platform": {"trajectories": ["zigzag"]}}"#,
                "platform.trajectories[0]",
            ),
            (r#"{"uav": {"speed": 1}}"#, "uav"),
            (
                r#"{"uav": {"min_start_height": 5, "max_start_height": 4}}"#,
                "uav.max_start_height",
            ),
        ] {
            let e = LandingScenario::from_json(text, "bad.json").unwrap_err();
            assert!(e.path.starts_with(path), "{text}: {e}");
            assert!(e.to_string().starts_with("bad.json: field `"), "{e}");
        }
    }

    #[test]
    fn bundled_scenarios_resolve_and_round_trip() {
        for (name, _) in BUNDLED_LANDING {
            let s = LandingScenario::bundled(name).unwrap();
            let text = serde_json::to_string(&s.to_file()).unwrap();
            assert_eq!(LandingScenario::from_json(&text, "x").unwrap(), s);
        }
    }
}
