//! Scenario files: the JSON format, its defaults (docs/model.md) and its validation.
//!
//! A file is parsed into [`ScenarioFile`] (every field optional except the field and the swarm
//! size, unknown fields rejected), then resolved into a [`Scenario`] with every default filled in
//! and every value checked. [`Scenario::to_file`] writes the resolved form back, so the output of
//! `skycover scenario NAME` is itself a valid scenario file.

use crate::model::belief::{BeliefConfig, FieldKnowledge};
use crate::model::field::{InterestField, Rbf, Vec2};
use crate::model::geodesy::Geodetic;
use crate::model::reward::{RewardMode, RewardWeights};
use crate::model::track::{PositionFilter, DEFAULT_TRACK_PROCESS_SD};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::fmt;

/// Largest swarm a scenario (or a request) may hold.
pub const MAX_UAVS: usize = 1000;
/// Largest number of basis functions in a field.
pub const MAX_BASES: usize = 10_000;
/// Largest number of no-fly zones.
pub const MAX_NO_FLY_ZONES: usize = 10_000;
/// Largest metrics grid (cells); beyond it a scenario must use coarser cells.
pub const MAX_GRID_CELLS: usize = 4_000_000;
/// Longest episode, in control periods.
pub const MAX_EPISODE_LENGTH: u32 = 1_000_000;

/// Default `adaptive_margin`: 4 link-error standard deviations. It only widens the margin when
/// the reports scatter around their predictions by more than the link margin absorbs (with
/// independent GNSS-grade errors of 2 m per axis, 4 deviations of a link's error are 11 m, about
/// the default margin), so accurate reports plan exactly as without it.
pub const DEFAULT_ADAPTIVE_MARGIN: f64 = 4.0;

/// Default `no_fly_clearance` (m): how far outside a no-fly zone's edge a path that had to be
/// turned away keeps (the convex planner's own margin).
pub const DEFAULT_NO_FLY_CLEARANCE: f64 = 1.0;

/// Default link margin (m). A single-frequency GNSS receiver of the kind small UAVs carry is
/// specified at about 1.5-2.5 m CEP horizontally, i.e. a standard deviation of about 1.3-2.1 m
/// per axis; the error of a link's length is the difference of two such errors (about 1.8-3 m).
/// 10 m is more than three of those, with room for a metre of autopilot tracking error over a
/// period. For noisier position reports raise it to about 3.5 sqrt(2) sigma.
pub const DEFAULT_LINK_MARGIN: f64 = 10.0;

/// The scenario compiled into the binary and used when none is named.
pub const DEFAULT_SCENARIO: &str = "paper-n20";

/// Scenarios shipped in `scenarios/` and compiled into the binary, by name.
pub const BUNDLED: &[(&str, &str)] = &[
    ("paper-n15", include_str!("../../scenarios/paper-n15.json")),
    ("paper-n20", include_str!("../../scenarios/paper-n20.json")),
    (
        "urban-nofly-n20",
        include_str!("../../scenarios/urban-nofly-n20.json"),
    ),
    (
        "large-n200",
        include_str!("../../scenarios/large-n200.json"),
    ),
];

/// A position in a scenario file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Point {
    /// East (m).
    pub x: f64,
    /// North (m).
    pub y: f64,
}

impl Point {
    /// As a vector.
    pub fn vec(self) -> Vec2 {
        Vec2::new(self.x, self.y)
    }
    /// From a vector.
    pub fn from_vec(v: Vec2) -> Self {
        Point { x: v.x, y: v.y }
    }
}

/// The monitored rectangle [0, width] x [0, height].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Area {
    /// Extent east (m). Default 1000.
    pub width: f64,
    /// Extent north (m). Default 1000.
    pub height: f64,
}

impl Area {
    /// Whether p lies in the closed rectangle.
    pub fn contains(&self, p: Vec2) -> bool {
        p.x >= 0.0 && p.x <= self.width && p.y >= 0.0 && p.y <= self.height
    }
    /// `clamp_area` of docs/model.md: each coordinate clamped to the area.
    pub fn clamp(&self, p: Vec2) -> Vec2 {
        Vec2::new(p.x.clamp(0.0, self.width), p.y.clamp(0.0, self.height))
    }
}

/// A field that changes in time, as a plume does: every basis function's centre moves with a
/// wind of (vx, vy) and its weight grows (or decays) at `growth` per second, so at time t (s)
/// basis k is centred at `q_k + v t` with weight `beta_k exp(growth t)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Drift {
    /// Wind east (m/s); |v| <= 100.
    #[serde(default)]
    pub vx: f64,
    /// Wind north (m/s).
    #[serde(default)]
    pub vy: f64,
    /// Relative growth of every weight per second, in [-1, 1]; 0 keeps the weights.
    #[serde(default)]
    pub growth: f64,
}

/// A circular no-fly zone (an urban obstacle); a UAV inside one after a move is a collision.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoFlyZone {
    /// Centre, east (m).
    pub x: f64,
    /// Centre, north (m).
    pub y: f64,
    /// Radius (m), > 0.
    pub radius: f64,
}

impl NoFlyZone {
    /// Whether p lies strictly inside the circle.
    pub fn contains(&self, p: Vec2) -> bool {
        crate::model::field::within(p.x - self.x, p.y - self.y, self.radius, true)
    }
}

/// How the UAVs start: generated around the hub, or listed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum StartFile {
    /// The sink at the hub, UAV j (the others, in index order) at hub + radius * (cos, sin)(2 pi (j-1)/(N-1)).
    Ring {
        /// Ring radius (m). Default 10.
        radius: f64,
    },
    /// The sink at the hub, the others on a square lattice around it, nearest points first.
    Grid {
        /// Lattice spacing (m).
        spacing: f64,
    },
    /// Every UAV's start position, in index order (length N).
    Positions(Vec<Point>),
}

/// Reward section of a scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RewardFile {
    /// Reward mode; default `paper`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mode: Option<RewardMode>,
    /// Weight of the interest term I. Default 1.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub w_interest: Option<f64>,
    /// Weight of the spread term S. Default 0.001.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub w_spread: Option<f64>,
    /// Weight of the connectivity term C. Default 1.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub w_connect: Option<f64>,
    /// Weight of the energy term E (J). Default 0.001.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub w_energy: Option<f64>,
    /// Weight of the collision count K. Default 10.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub w_collision: Option<f64>,
}

/// Metrics section of a scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct MetricsFile {
    /// Grid cell edge (m). Default 10.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cell: Option<f64>,
}

/// A scenario file as written: JSON, every docs/model.md parameter with its unit.
///
/// Only `field` and the swarm size (`uav_count` or `start.positions`) are required.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Name: 1-64 characters of `A-Z a-z 0-9 . _ -`. Default: the file's stem.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Free text.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// The area; default 1000 m x 1000 m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub area: Option<Area>,
    /// N, the number of UAVs including the sink.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub uav_count: Option<usize>,
    /// Index of the sink UAV. Default 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sink: Option<usize>,
    /// Whether the sink may move (when false its command is forced to hover). Default false.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sink_moves: Option<bool>,
    /// Where the sink starts. Default: the centre of the area.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hub: Option<Point>,
    /// Start positions. Default `{"ring": {"radius": 10}}`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start: Option<StartFile>,
    /// Sensing radius r_s (m). Default 80.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub r_s: Option<f64>,
    /// Communication radius r_c (m). Default 160.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub r_c: Option<f64>,
    /// Link margin (m): planners keep links within r_c minus this, so position errors of this
    /// size cannot break a link that connectivity is judged on at r_c. Default
    /// [`DEFAULT_LINK_MARGIN`] (or r_c / 4 if that is smaller); 0 <= margin < r_c.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub link_margin: Option<f64>,
    /// Report smoothing s in [0, 1): with a `swarm_id`, each reported position is blended with
    /// the position its last command predicts, `s * predicted + (1 - s) * reported`, unless the
    /// two differ by more than one period of flight (then the report is taken as it is).
    /// Default 0 (reports used as they are).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub report_smoothing: Option<f64>,
    /// How reports become the positions planned with, for a swarm with a `swarm_id`:
    /// `track` (a Kalman filter per UAV, [`crate::model::track`]), `smoothing` (the fixed
    /// blend of `report_smoothing`) or `raw`. Default `smoothing` when `report_smoothing` is
    /// above 0, else `track`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_filter: Option<PositionFilter>,
    /// The track's process noise (m per axis per period): how far a UAV may stray from its
    /// commanded step. Default [`DEFAULT_TRACK_PROCESS_SD`]; finite, 0.01 to 100.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub track_process_sd: Option<f64>,
    /// Adaptive margin z >= 0: with a `swarm_id`, links are planned within r_c minus the larger
    /// of `link_margin` and z standard deviations of a link's error as the spread of the
    /// swarm's reports around their predictions implies it (at most r_c / 2). Default
    /// [`DEFAULT_ADAPTIVE_MARGIN`]; 0 turns it off.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub adaptive_margin: Option<f64>,
    /// Energy per metre e0 (J/m). Default 8.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub e0: Option<f64>,
    /// Control period tau (s). Default 1.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tau: Option<f64>,
    /// Largest commanded speed v_max (m/s). Default 20.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub v_max: Option<f64>,
    /// Sensor sampling rate f (Hz); M = round(f tau) samples a period. Default 4.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub f: Option<f64>,
    /// Episode length (control periods). Default 200.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub episode_length: Option<u32>,
    /// The interest field's basis functions (required, non-empty).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field: Option<Vec<Rbf>>,
    /// No-fly zones. Default none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub no_fly_zones: Option<Vec<NoFlyZone>>,
    /// Clearance (m) a path turned away from a no-fly zone keeps from its edge; with a
    /// `swarm_id` widened, as the link margin is, to `adaptive_margin` standard deviations of a
    /// report's error. Default [`DEFAULT_NO_FLY_CLEARANCE`]; finite, 0 <= clearance <= r_c.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub no_fly_clearance: Option<f64>,
    /// Reward mode and weights.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reward: Option<RewardFile>,
    /// Coverage metrics grid.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub metrics: Option<MetricsFile>,
    /// Seed for anything random derived from this scenario (training, batch runs). Default 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// Where the area lies on the Earth and the flight altitude (for geodetic exports).
    /// Default: none (the scenario is not anchored; nothing else changes).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub geodetic: Option<Geodetic>,
    /// What the planners are told of `field` ([`FieldKnowledge`]): `known` (they read it),
    /// `sensed` (nothing: they fly on what the swarm senses, and `field` is only the
    /// simulator's truth) or `prior` (it is a prior, corrected by what is sensed). Default
    /// `known`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field_knowledge: Option<FieldKnowledge>,
    /// The settings of the swarm's field belief in `sensed` and `prior` mode
    /// ([`BeliefConfig`], each with its default).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub belief: Option<BeliefConfig>,
    /// How the field drifts in closed-loop runs ([`Drift`]); `field` is then the field at the
    /// start. Default: none (the field stays as it is). The service plans with `field` as given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub drift: Option<Drift>,
}

/// A resolved, validated scenario: every docs/model.md parameter with its value.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Name (URL-safe).
    pub name: String,
    /// Free text.
    pub description: String,
    /// The area.
    pub area: Area,
    /// Index of the sink UAV.
    pub sink: usize,
    /// Whether the sink may move.
    pub sink_moves: bool,
    /// The sink's start position.
    pub hub: Vec2,
    /// Start positions, N of them (the swarm size is `start.len()`).
    pub start: Vec<Vec2>,
    /// Sensing radius (m).
    pub r_s: f64,
    /// Communication radius (m): connectivity is judged at this range.
    pub r_c: f64,
    /// Link margin (m): planners keep links within `r_c - link_margin` ([`Scenario::r_plan`]).
    pub link_margin: f64,
    /// Report smoothing in [0, 1) (the file field's docs); 0 = off.
    pub report_smoothing: f64,
    /// How reports become planning positions (the file field's docs).
    pub position_filter: PositionFilter,
    /// The track's process noise (m per axis per period).
    pub track_process_sd: f64,
    /// Adaptive margin z, link-error standard deviations (the file field's docs); 0 = off.
    pub adaptive_margin: f64,
    /// Energy per metre (J/m).
    pub e0: f64,
    /// Control period (s).
    pub tau: f64,
    /// Largest speed (m/s).
    pub v_max: f64,
    /// Sampling rate (Hz).
    pub f: f64,
    /// Control periods per episode.
    pub episode_length: u32,
    /// Interest field.
    pub field: InterestField,
    /// No-fly zones.
    pub no_fly_zones: Vec<NoFlyZone>,
    /// Clearance kept from a zone's edge by a path turned away from it (m).
    pub no_fly_clearance: f64,
    /// Reward mode.
    pub reward_mode: RewardMode,
    /// Reward weights.
    pub weights: RewardWeights,
    /// Metrics grid cell edge (m).
    pub cell: f64,
    /// Seed.
    pub seed: u64,
    /// Geodetic origin and flight altitude, when the scenario is anchored to the Earth.
    pub geodetic: Option<Geodetic>,
    /// What the planners are told of the field.
    pub field_knowledge: FieldKnowledge,
    /// The settings of the field belief (used in `sensed` and `prior` mode).
    pub belief: BeliefConfig,
    /// How the field drifts in closed-loop runs, if it does.
    pub drift: Option<Drift>,
}

/// A scenario that failed to parse or validate: where, which field, what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct ScenarioError {
    /// The file (or `inline`, or the bundled name) the scenario came from.
    pub source_name: String,
    /// JSON path of the offending field (`field[3].sigma`), empty for the whole document.
    pub path: String,
    /// What was wrong and what was expected.
    pub message: String,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.path.is_empty() {
            write!(f, "{}: {}", self.source_name, self.message)
        } else {
            write!(
                f,
                "{}: field `{}`: {}",
                self.source_name, self.path, self.message
            )
        }
    }
}

impl Scenario {
    /// The field at `t` seconds into a run: `field` itself without a drift, else every basis
    /// moved and scaled as [`Drift`] says (not clamped to the area: a plume may drift out).
    pub fn field_at(&self, t: f64) -> InterestField {
        match self.drift {
            None => self.field.clone(),
            Some(d) => InterestField::new(
                self.field
                    .bases()
                    .iter()
                    .map(|b| Rbf {
                        x: b.x + d.vx * t,
                        y: b.y + d.vy * t,
                        sigma: b.sigma,
                        beta: b.beta * (d.growth * t).exp(),
                    })
                    .collect(),
            ),
        }
    }

    /// Number of UAVs, N.
    pub fn n(&self) -> usize {
        self.start.len()
    }

    /// Samples per period, M = round(f tau) (at least 1 by validation).
    pub fn samples_per_period(&self) -> usize {
        (self.f * self.tau).round() as usize
    }

    /// The planning radius `r_c - link_margin` (m): the longest link a planner plans for.
    pub fn r_plan(&self) -> f64 {
        self.r_c - self.link_margin
    }

    /// Hexagonal spacing d_th = sqrt(3) r_s (Eq. 8).
    pub fn d_th(&self) -> f64 {
        3f64.sqrt() * self.r_s
    }

    /// Default UAV ids for a scenario's swarm: `u0`, `u1`, ...
    pub fn default_ids(&self) -> Vec<String> {
        (0..self.n()).map(|i| format!("u{i}")).collect()
    }

    /// Parse and validate a scenario from JSON text. `source_name` names it in errors and is the
    /// default name (its stem, without directories and `.json`).
    pub fn from_json(text: &str, source_name: &str) -> Result<Scenario, ScenarioError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let file: ScenarioFile =
            serde_path_to_error::deserialize(de).map_err(|e| ScenarioError {
                source_name: source_name.to_string(),
                path: json_path(e.path()),
                message: e.into_inner().to_string(),
            })?;
        Scenario::resolve(file, source_name)
    }

    /// Parse and validate a scenario from an already-parsed JSON value (an inline scenario).
    pub fn from_value(
        value: serde_json::Value,
        source_name: &str,
    ) -> Result<Scenario, ScenarioError> {
        let file: ScenarioFile =
            serde_path_to_error::deserialize(value).map_err(|e| ScenarioError {
                source_name: source_name.to_string(),
                path: json_path(e.path()),
                message: e.into_inner().to_string(),
            })?;
        Scenario::resolve(file, source_name)
    }

    /// A bundled scenario by name.
    pub fn bundled(name: &str) -> Option<Scenario> {
        BUNDLED.iter().find(|(n, _)| *n == name).map(|(n, text)| {
            Scenario::from_json(text, n).expect("bundled scenarios are validated by the tests")
        })
    }

    /// The embedded default scenario (paper-n20).
    pub fn embedded_default() -> Scenario {
        Scenario::bundled(DEFAULT_SCENARIO).expect("the default scenario is bundled")
    }

    /// Fill in defaults and check every value.
    pub fn resolve(file: ScenarioFile, source_name: &str) -> Result<Scenario, ScenarioError> {
        let err = |path: &str, message: String| ScenarioError {
            source_name: source_name.to_string(),
            path: path.to_string(),
            message,
        };
        let name = scenario_name(file.name.as_deref(), source_name).map_err(|m| err("name", m))?;

        let area = file.area.unwrap_or(Area {
            width: 1000.0,
            height: 1000.0,
        });
        positive(area.width, "area.width", "m").map_err(|m| err("area.width", m))?;
        positive(area.height, "area.height", "m").map_err(|m| err("area.height", m))?;

        let r_s = opt_positive(file.r_s, 80.0, "m").map_err(|m| err("r_s", m))?;
        let r_c = opt_positive(file.r_c, 160.0, "m").map_err(|m| err("r_c", m))?;
        let link_margin = file
            .link_margin
            .unwrap_or(DEFAULT_LINK_MARGIN.min(r_c / 4.0));
        if !(link_margin.is_finite() && (0.0..r_c).contains(&link_margin)) {
            return Err(err(
                "link_margin",
                format!("expected a finite number >= 0 and < r_c = {r_c} (m), got {link_margin}"),
            ));
        }
        let report_smoothing = file.report_smoothing.unwrap_or(0.0);
        if !(report_smoothing.is_finite() && (0.0..1.0).contains(&report_smoothing)) {
            return Err(err(
                "report_smoothing",
                format!("expected a finite number >= 0 and < 1, got {report_smoothing}"),
            ));
        }
        let position_filter = match (file.position_filter, report_smoothing > 0.0) {
            (None, true) => PositionFilter::Smoothing,
            (None, false) => PositionFilter::Track,
            (Some(PositionFilter::Smoothing), false) => {
                return Err(err(
                    "position_filter",
                    "smoothing blends with the weight report_smoothing sets: set report_smoothing above 0 (0.7 is a common choice), or choose track or raw".to_string(),
                ))
            }
            (Some(f), true) if f != PositionFilter::Smoothing => {
                return Err(err(
                    "report_smoothing",
                    format!(
                        "report_smoothing {report_smoothing} applies only to position_filter smoothing, not {}: drop one of the two",
                        f.name()
                    ),
                ))
            }
            (Some(f), _) => f,
        };
        let track_process_sd = file.track_process_sd.unwrap_or(DEFAULT_TRACK_PROCESS_SD);
        if !(track_process_sd.is_finite() && (0.01..=100.0).contains(&track_process_sd)) {
            return Err(err(
                "track_process_sd",
                format!("expected a finite number in [0.01, 100] (m per period), got {track_process_sd}"),
            ));
        }
        if let Some(d) = file.drift {
            if !(d.vx.is_finite() && d.vy.is_finite() && d.vx.hypot(d.vy) <= 100.0) {
                return Err(err(
                    "drift",
                    format!(
                        "expected a finite wind of at most 100 m/s, got ({}, {})",
                        d.vx, d.vy
                    ),
                ));
            }
            if !(d.growth.is_finite() && (-1.0..=1.0).contains(&d.growth)) {
                return Err(err(
                    "drift.growth",
                    format!(
                        "expected a finite relative growth in [-1, 1] per second, got {}",
                        d.growth
                    ),
                ));
            }
        }
        let belief = file.belief.unwrap_or_default();
        if let Some((field, want)) = belief.invalid() {
            return Err(err(&format!("belief.{field}"), format!("expected {want}")));
        }
        let adaptive_margin = file.adaptive_margin.unwrap_or(DEFAULT_ADAPTIVE_MARGIN);
        if !(adaptive_margin.is_finite() && (0.0..=10.0).contains(&adaptive_margin)) {
            return Err(err(
                "adaptive_margin",
                format!("expected a finite number in [0, 10] (standard deviations), got {adaptive_margin}"),
            ));
        }
        let e0 = file.e0.unwrap_or(8.0);
        if !(e0.is_finite() && e0 >= 0.0) {
            return Err(err(
                "e0",
                format!("expected a finite number >= 0 (J/m), got {e0}"),
            ));
        }
        let tau = opt_positive(file.tau, 1.0, "s").map_err(|m| err("tau", m))?;
        let v_max = opt_positive(file.v_max, 20.0, "m/s").map_err(|m| err("v_max", m))?;
        let f = opt_positive(file.f, 4.0, "Hz").map_err(|m| err("f", m))?;
        let m = (f * tau).round();
        if !(1.0..=10_000.0).contains(&m) {
            return Err(err(
                "f",
                format!("f * tau must round to between 1 and 10000 samples a period, got {m}"),
            ));
        }
        let episode_length = file.episode_length.unwrap_or(200);
        if episode_length == 0 || episode_length > MAX_EPISODE_LENGTH {
            return Err(err(
                "episode_length",
                format!("expected 1..={MAX_EPISODE_LENGTH} control periods, got {episode_length}"),
            ));
        }

        let bases = match &file.field {
            None => return Err(err("field", "missing: expected a non-empty list of basis functions {\"x\", \"y\", \"sigma\", \"beta\"}".into())),
            Some(b) => b.clone(),
        };
        if bases.is_empty() || bases.len() > MAX_BASES {
            return Err(err(
                "field",
                format!(
                    "expected 1..={MAX_BASES} basis functions, got {}",
                    bases.len()
                ),
            ));
        }
        for (k, b) in bases.iter().enumerate() {
            finite(b.x, "m").map_err(|m| err(&format!("field[{k}].x"), m))?;
            finite(b.y, "m").map_err(|m| err(&format!("field[{k}].y"), m))?;
            positive(b.sigma, "sigma", "m").map_err(|m| err(&format!("field[{k}].sigma"), m))?;
            positive(b.beta, "beta", "").map_err(|m| err(&format!("field[{k}].beta"), m))?;
        }

        let zones = file.no_fly_zones.clone().unwrap_or_default();
        if zones.len() > MAX_NO_FLY_ZONES {
            return Err(err(
                "no_fly_zones",
                format!(
                    "expected at most {MAX_NO_FLY_ZONES} zones, got {}",
                    zones.len()
                ),
            ));
        }
        for (k, z) in zones.iter().enumerate() {
            finite(z.x, "m").map_err(|m| err(&format!("no_fly_zones[{k}].x"), m))?;
            finite(z.y, "m").map_err(|m| err(&format!("no_fly_zones[{k}].y"), m))?;
            positive(z.radius, "radius", "m")
                .map_err(|m| err(&format!("no_fly_zones[{k}].radius"), m))?;
        }
        let no_fly_clearance = file.no_fly_clearance.unwrap_or(DEFAULT_NO_FLY_CLEARANCE);
        if !(no_fly_clearance.is_finite() && (0.0..=r_c).contains(&no_fly_clearance)) {
            return Err(err(
                "no_fly_clearance",
                format!(
                    "expected a finite number >= 0 and <= r_c = {r_c} (m), got {no_fly_clearance}"
                ),
            ));
        }

        let reward = file.reward.clone().unwrap_or_default();
        let d = RewardWeights::default();
        let mut weights = d;
        for (path, value, slot) in [
            (
                "reward.w_interest",
                reward.w_interest,
                &mut weights.interest,
            ),
            ("reward.w_spread", reward.w_spread, &mut weights.spread),
            ("reward.w_connect", reward.w_connect, &mut weights.connect),
            ("reward.w_energy", reward.w_energy, &mut weights.energy),
            (
                "reward.w_collision",
                reward.w_collision,
                &mut weights.collision,
            ),
        ] {
            if let Some(v) = value {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(err(path, format!("expected a finite weight >= 0, got {v}")));
                }
                *slot = v;
            }
        }
        let reward_mode = reward.mode.unwrap_or_default();

        let cell = file.metrics.as_ref().and_then(|m| m.cell).unwrap_or(10.0);
        positive(cell, "cell", "m").map_err(|m| err("metrics.cell", m))?;
        let cells =
            ((area.width / cell).round().max(1.0)) * ((area.height / cell).round().max(1.0));
        if cells > MAX_GRID_CELLS as f64 {
            return Err(err(
                "metrics.cell",
                format!(
                    "the metrics grid would have {cells:.0} cells (at most {MAX_GRID_CELLS}); use a larger cell"
                ),
            ));
        }

        if let Some(g) = &file.geodetic {
            g.validate().map_err(|(path, m)| err(&path, m))?;
        }

        // Swarm size, sink, hub and start positions.
        let start_spec = file
            .start
            .clone()
            .unwrap_or(StartFile::Ring { radius: 10.0 });
        let n = match (&start_spec, file.uav_count) {
            (StartFile::Positions(p), None) => p.len(),
            (StartFile::Positions(p), Some(n)) if n != p.len() => {
                return Err(err(
                    "uav_count",
                    format!("is {n} but start.positions lists {} positions", p.len()),
                ))
            }
            (_, Some(n)) => n,
            (_, None) => return Err(err(
                "uav_count",
                "missing: give the number of UAVs (including the sink), or list start.positions"
                    .into(),
            )),
        };
        if n == 0 || n > MAX_UAVS {
            return Err(err(
                "uav_count",
                format!("expected 1..={MAX_UAVS} UAVs, got {n}"),
            ));
        }
        let sink = file.sink.unwrap_or(0);
        if sink >= n {
            return Err(err(
                "sink",
                format!("expected a UAV index in 0..{n} (N = {n}), got {sink}"),
            ));
        }
        let listed_hub = match &start_spec {
            StartFile::Positions(p) => Some(p[sink].vec()),
            _ => None,
        };
        let hub = match (file.hub, listed_hub) {
            (Some(h), Some(l)) if h.vec() != l => {
                return Err(err(
                    "hub",
                    format!(
                        "is ({}, {}) but start.positions[{sink}] (the sink) is ({}, {}); they must agree",
                        h.x, h.y, l.x, l.y
                    ),
                ))
            }
            (Some(h), _) => h.vec(),
            (None, Some(l)) => l,
            (None, None) => Vec2::new(area.width / 2.0, area.height / 2.0),
        };
        finite(hub.x, "m").map_err(|m| err("hub.x", m))?;
        finite(hub.y, "m").map_err(|m| err("hub.y", m))?;
        if !area.contains(hub) {
            return Err(err(
                "hub",
                format!(
                    "({}, {}) lies outside the area [0, {}] x [0, {}]",
                    hub.x, hub.y, area.width, area.height
                ),
            ));
        }
        let (start, start_path) = match &start_spec {
            StartFile::Ring { radius } => {
                finite_nonneg(*radius, "m").map_err(|m| err("start.ring.radius", m))?;
                (ring_start(n, sink, hub, *radius), "start.ring.radius")
            }
            StartFile::Grid { spacing } => {
                positive(*spacing, "spacing", "m").map_err(|m| err("start.grid.spacing", m))?;
                (grid_start(n, sink, hub, *spacing), "start.grid.spacing")
            }
            StartFile::Positions(p) => {
                for (i, q) in p.iter().enumerate() {
                    finite(q.x, "m").map_err(|m| err(&format!("start.positions[{i}].x"), m))?;
                    finite(q.y, "m").map_err(|m| err(&format!("start.positions[{i}].y"), m))?;
                }
                (p.iter().map(|q| q.vec()).collect(), "start.positions")
            }
        };
        for (i, p) in start.iter().enumerate() {
            let path = match start_spec {
                StartFile::Positions(_) => format!("start.positions[{i}]"),
                _ => start_path.to_string(),
            };
            if !area.contains(*p) {
                return Err(err(
                    &path,
                    format!(
                        "UAV {i} would start at ({:.3}, {:.3}), outside the area [0, {}] x [0, {}]",
                        p.x, p.y, area.width, area.height
                    ),
                ));
            }
            if let Some(k) = zones.iter().position(|z| z.contains(*p)) {
                return Err(err(
                    &path,
                    format!(
                        "UAV {i} would start at ({:.3}, {:.3}), inside no_fly_zones[{k}]",
                        p.x, p.y
                    ),
                ));
            }
        }

        Ok(Scenario {
            name,
            description: file.description.unwrap_or_default(),
            area,
            sink,
            sink_moves: file.sink_moves.unwrap_or(false),
            hub,
            start,
            r_s,
            r_c,
            link_margin,
            report_smoothing,
            position_filter,
            track_process_sd,
            adaptive_margin,
            e0,
            tau,
            v_max,
            f,
            episode_length,
            field: InterestField::new(bases),
            no_fly_zones: zones,
            no_fly_clearance,
            reward_mode,
            weights,
            cell,
            seed: file.seed.unwrap_or(0),
            geodetic: file.geodetic,
            field_knowledge: file.field_knowledge.unwrap_or_default(),
            belief,
            drift: file.drift,
        })
    }

    /// The resolved scenario as a file with every field written out.
    pub fn to_file(&self) -> ScenarioFile {
        ScenarioFile {
            name: Some(self.name.clone()),
            description: Some(self.description.clone()),
            area: Some(self.area),
            uav_count: Some(self.n()),
            sink: Some(self.sink),
            sink_moves: Some(self.sink_moves),
            hub: Some(Point::from_vec(self.hub)),
            start: Some(StartFile::Positions(
                self.start.iter().map(|p| Point::from_vec(*p)).collect(),
            )),
            r_s: Some(self.r_s),
            r_c: Some(self.r_c),
            link_margin: Some(self.link_margin),
            report_smoothing: Some(self.report_smoothing),
            // Written only where they differ from what the other fields imply, so files
            // resolved before the track existed read back unchanged.
            position_filter: (self.position_filter == PositionFilter::Raw)
                .then_some(PositionFilter::Raw),
            track_process_sd: (self.track_process_sd != DEFAULT_TRACK_PROCESS_SD)
                .then_some(self.track_process_sd),
            adaptive_margin: Some(self.adaptive_margin),
            e0: Some(self.e0),
            tau: Some(self.tau),
            v_max: Some(self.v_max),
            f: Some(self.f),
            episode_length: Some(self.episode_length),
            field: Some(self.field.bases().to_vec()),
            no_fly_zones: Some(self.no_fly_zones.clone()),
            // Written only when set, so files resolved before it existed read back unchanged.
            no_fly_clearance: (self.no_fly_clearance != DEFAULT_NO_FLY_CLEARANCE)
                .then_some(self.no_fly_clearance),
            reward: Some(RewardFile {
                mode: Some(self.reward_mode),
                w_interest: Some(self.weights.interest),
                w_spread: Some(self.weights.spread),
                w_connect: Some(self.weights.connect),
                w_energy: Some(self.weights.energy),
                w_collision: Some(self.weights.collision),
            }),
            metrics: Some(MetricsFile {
                cell: Some(self.cell),
            }),
            seed: Some(self.seed),
            geodetic: self.geodetic,
            // Written only where they differ from the defaults, so files of scenarios that
            // know their field read as they did before these settings existed.
            field_knowledge: (self.field_knowledge != FieldKnowledge::Known)
                .then_some(self.field_knowledge),
            belief: (self.belief != BeliefConfig::default()).then_some(self.belief),
            drift: self.drift,
        }
    }
}

/// A serde path as written in messages: empty for the document itself (serde_path_to_error
/// writes `.` there, and `?` where a syntax error leaves no path).
pub fn json_path(p: &serde_path_to_error::Path) -> String {
    let s = p.to_string();
    if s == "." || s == "?" {
        String::new()
    } else {
        s
    }
}

/// A scenario's name: the file's `name`, else the stem of its source; 1-64 characters of
/// `A-Z a-z 0-9 . _ -` (landing scenarios follow the same rule).
pub fn scenario_name(given: Option<&str>, source_name: &str) -> Result<String, String> {
    let name = given
        .map(String::from)
        .unwrap_or_else(|| default_name(source_name));
    if name.is_empty()
        || name.len() > 64
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "._-".contains(c))
    {
        return Err(format!(
            "expected 1-64 characters of A-Z a-z 0-9 . _ -, got {}",
            crate::model::state::quote(&name, 64)
        ));
    }
    Ok(name)
}

/// The name a scenario gets from its source when the file names none: the file stem.
fn default_name(source_name: &str) -> String {
    let base = source_name
        .rsplit(['/', '\\'])
        .next()
        .unwrap_or(source_name);
    base.strip_suffix(".json").unwrap_or(base).to_string()
}

fn finite(v: f64, unit: &str) -> Result<(), String> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(format!("expected a finite number ({unit}), got {v}"))
    }
}

fn finite_nonneg(v: f64, unit: &str) -> Result<(), String> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(format!("expected a finite number >= 0 ({unit}), got {v}"))
    }
}

fn positive(v: f64, what: &str, unit: &str) -> Result<(), String> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        let unit = if unit.is_empty() {
            String::new()
        } else {
            format!(" ({unit})")
        };
        Err(format!("{what} must be a finite number > 0{unit}, got {v}"))
    }
}

fn opt_positive(v: Option<f64>, default: f64, unit: &str) -> Result<f64, String> {
    let v = v.unwrap_or(default);
    positive(v, "value", unit).map(|_| v)
}

/// docs/model.md's start: sink at the hub, the others on a ring in index order.
fn ring_start(n: usize, sink: usize, hub: Vec2, radius: f64) -> Vec<Vec2> {
    let others = n.saturating_sub(1).max(1) as f64;
    let mut j = 0usize;
    (0..n)
        .map(|i| {
            if i == sink {
                hub
            } else {
                let a = 2.0 * PI * j as f64 / others;
                j += 1;
                hub + radius * Vec2::new(a.cos(), a.sin())
            }
        })
        .collect()
}

/// Sink at the hub, the others on the nearest points of a square lattice centred on it.
fn grid_start(n: usize, sink: usize, hub: Vec2, spacing: f64) -> Vec<Vec2> {
    let k = ((n as f64).sqrt().ceil() as i64) / 2 + 1;
    let mut pts: Vec<(i64, i64)> = (-k..=k)
        .flat_map(|i| (-k..=k).map(move |j| (i, j)))
        .collect();
    // Nearest first; ties broken by angle so the order is fixed.
    pts.sort_by(|a, b| {
        let ra = a.0 * a.0 + a.1 * a.1;
        let rb = b.0 * b.0 + b.1 * b.1;
        let ta = (a.1 as f64).atan2(a.0 as f64);
        let tb = (b.1 as f64).atan2(b.0 as f64);
        ra.cmp(&rb).then(ta.total_cmp(&tb))
    });
    let mut lattice = pts.into_iter().skip(1); // (0, 0) is the hub
    (0..n)
        .map(|i| {
            if i == sink {
                hub
            } else {
                let (a, b) = lattice.next().expect("lattice holds N points");
                hub + spacing * Vec2::new(a as f64, b as f64)
            }
        })
        .collect()
}
