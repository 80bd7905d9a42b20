//! The validated swarm state that planners read, and the reports it is validated from.
//!
//! A client (the service, the CLI, a batch run) reports each UAV's id, position and sensed value;
//! [`SwarmState::validate`] checks them against a scenario and gives planners positions in report
//! order and the sink's index. [`RequestError`] says what was wrong and where (a JSON path).

use crate::model::field::Vec2;
use crate::model::scenario::MAX_UAVS;
use crate::model::swarm::Command;
use crate::model::world::World;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::f64::consts::TAU;

/// Longest UAV id accepted.
pub const MAX_ID_LEN: usize = 64;

/// One UAV's state as a client reports it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UavState {
    /// The client's id for this UAV (unique in the request, 1-64 characters).
    pub id: String,
    /// East (m), inside the area.
    pub x: f64,
    /// North (m), inside the area.
    pub y: f64,
    /// phi, the interest sensed over the last period (Eq. 7); computed as a hover when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensed: Option<f64>,
    /// The receiver's horizontal accuracy (m, one standard deviation per axis), as GNSS
    /// receivers report it: the position track weighs this report by it. Absent: the track
    /// estimates the accuracy from how the swarm's reports scatter around their predictions.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accuracy_m: Option<f64>,
    /// This UAV will not follow a command this period (its autopilot is in a mode that takes
    /// none, a pilot has it): it is planned hovering where it is, as a UAV that did not report,
    /// and the rest of the plan is repaired around it. Default false.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub holds: bool,
}

impl UavState {
    /// Reports of UAVs at `positions` named `u0`, `u1`, ... in order, without `sensed`: the
    /// swarm of a scenario's start as the examples and the dashboard's demo send it.
    pub fn numbered(positions: &[Vec2]) -> Vec<UavState> {
        positions
            .iter()
            .enumerate()
            .map(|(i, p)| UavState {
                id: format!("u{i}"),
                x: p.x,
                y: p.y,
                sensed: None,
                accuracy_m: None,
                holds: false,
            })
            .collect()
    }
}

/// A command for one UAV, matched by id.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UavCommand {
    /// The UAV's id.
    pub id: String,
    /// Speed (m/s) in [0, v_max].
    pub speed: f64,
    /// Heading (rad) in [0, 2 pi), counter-clockwise from east.
    pub heading: f64,
}

/// A request that cannot be served: what was wrong, and where.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct RequestError {
    /// Machine-readable kind: `invalid_value`, `duplicate_id`, `unknown_id`, `missing_id`,
    /// `swarm_size`, ...
    pub code: &'static str,
    /// JSON path of the offending field, when there is one (`uavs[3].x`).
    pub field: Option<String>,
    /// What was wrong and what was expected.
    pub message: String,
}

impl RequestError {
    /// An error about one field.
    pub fn at(code: &'static str, field: impl Into<String>, message: impl Into<String>) -> Self {
        RequestError {
            code,
            field: Some(field.into()),
            message: message.into(),
        }
    }
}

/// A validated swarm: positions in request order and the sink's index.
#[derive(Debug, Clone, PartialEq)]
pub struct SwarmState {
    /// Ids in request order.
    pub ids: Vec<String>,
    /// Positions (m).
    pub positions: Vec<Vec2>,
    /// phi of each UAV (reported, or computed as a hover at its position).
    pub sensed: Vec<f64>,
    /// Index of the sink in `ids`.
    pub sink: usize,
}

/// How far outside the area a reported position may lie and still be accepted (clamped onto the
/// area's edge, with a warning), in control periods of flight at v_max: 1, i.e. `tau v_max`
/// (20 m at the defaults). A GPS fix of a UAV flying along the edge falls that far out; farther
/// is not noise but a broken report, and an error.
pub const POSITION_TOLERANCE_PERIODS: f64 = 1.0;

/// How far below zero a reported sensed value may lie and still be accepted (as 0, with a
/// warning), as a share of the largest value a period can give (`M delta_max`, delta_max the
/// field's largest value on the metrics grid): 0.1, a zero-mean sensor error of 10% of full
/// scale. Lower is an error.
pub const SENSED_TOLERANCE_SHARE: f64 = 0.1;

/// A reported value that was accepted after clamping: which UAV, which field, what was done.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputWarning {
    /// The UAV's id.
    pub id: String,
    /// JSON path of the field (`uavs[3].x`).
    pub field: String,
    /// The value reported.
    pub reported: f64,
    /// The value planned with.
    pub used: f64,
    /// What was done and why.
    pub message: String,
}

/// The warning for a swarm of `planned` UAVs (reported, plus those missing that are planned
/// around) in a scenario made for another number: accepted, since any planner but a fixed-N
/// policy plans for the UAVs it is given, but the scenario's own start, sink index and density
/// were chosen for its `uav_count`. `id` is empty: the warning is about the whole swarm.
pub fn swarm_size_warning(
    scenario: &crate::model::scenario::Scenario,
    planned: usize,
) -> Option<InputWarning> {
    let n = scenario.n();
    (planned != n).then(|| InputWarning {
        id: String::new(),
        field: "uavs".into(),
        reported: planned as f64,
        used: planned as f64,
        message: format!(
            "scenario {:?} is made for {n} UAVs (its uav_count); this swarm has {planned}: planned for the {planned} as they are",
            scenario.name
        ),
    })
}

/// A validated swarm and the warnings of the values that were clamped to validate it.
#[derive(Debug, Clone, PartialEq)]
pub struct Validated {
    /// The swarm.
    pub state: SwarmState,
    /// One per clamped value, in report order.
    pub warnings: Vec<InputWarning>,
    /// Each report's `accuracy_m`, in report order.
    pub accuracy_m: Vec<Option<f64>>,
}

/// Largest `accuracy_m` accepted (m): 1000. A receiver that claims worse has no fix.
pub const MAX_ACCURACY_M: f64 = 1000.0;

/// The tolerance of a reported position outside the area (m): [`POSITION_TOLERANCE_PERIODS`]
/// periods of flight.
pub fn position_tolerance_m(world: &World) -> f64 {
    POSITION_TOLERANCE_PERIODS * world.scenario.tau * world.scenario.v_max
}

/// The tolerance of a negative sensed value: [`SENSED_TOLERANCE_SHARE`] of `M delta_max`.
pub fn sensed_tolerance(world: &World) -> f64 {
    let peak = world.grid.max_density();
    SENSED_TOLERANCE_SHARE * world.scenario.samples_per_period() as f64 * peak
}

impl SwarmState {
    /// The same swarm with its UAVs listed in another order: slot k holds UAV `order[k]` (a
    /// permutation of the indices). A planner that knows UAVs by slot plans on this and maps its
    /// commands back, so its answer does not depend on the order of the request's list.
    pub fn permuted(&self, order: &[usize]) -> SwarmState {
        debug_assert_eq!(order.len(), self.ids.len());
        SwarmState {
            ids: order.iter().map(|&i| self.ids[i].clone()).collect(),
            positions: order.iter().map(|&i| self.positions[i]).collect(),
            sensed: order.iter().map(|&i| self.sensed[i]).collect(),
            sink: order
                .iter()
                .position(|&i| i == self.sink)
                .unwrap_or(self.sink),
        }
    }

    /// The swarm of `world`'s scenario at `positions`: the default ids, the exact sensed values
    /// there and the scenario's sink. How a simulated episode begins.
    pub fn at_start(world: &World, positions: Vec<Vec2>) -> SwarmState {
        let s = &world.scenario;
        SwarmState {
            ids: s.default_ids(),
            sensed: positions.iter().map(|p| world.sensed_at(*p)).collect(),
            positions,
            sink: s.sink,
        }
    }

    /// Check a reported swarm against a scenario ([`SwarmState::validate_reports`]), dropping
    /// the warnings.
    pub fn validate(
        world: &World,
        uavs: &[UavState],
        sink: Option<&str>,
    ) -> Result<SwarmState, RequestError> {
        Self::validate_reports(world, uavs, sink).map(|v| v.state)
    }

    /// Check a reported swarm against a scenario: size, ids, finite positions inside the area
    /// (up to [`position_tolerance_m`] outside is clamped onto the edge, with a warning), finite
    /// non-negative sensed values (down to -[`sensed_tolerance`] is read as 0, with a warning),
    /// and the sink.
    pub fn validate_reports(
        world: &World,
        uavs: &[UavState],
        sink: Option<&str>,
    ) -> Result<Validated, RequestError> {
        let s = &world.scenario;
        let tol_m = position_tolerance_m(world);
        let mut sensed_tol: Option<f64> = None;
        let mut warnings = Vec::new();
        if uavs.is_empty() {
            return Err(RequestError::at(
                "swarm_size",
                "uavs",
                "the swarm is empty: list at least one UAV",
            ));
        }
        if uavs.len() > MAX_UAVS {
            return Err(RequestError::at(
                "swarm_size",
                "uavs",
                format!(
                    "the swarm has {} UAVs; at most {MAX_UAVS} are accepted",
                    uavs.len()
                ),
            ));
        }
        let mut seen: HashMap<&str, usize> = HashMap::with_capacity(uavs.len());
        let mut positions = Vec::with_capacity(uavs.len());
        let mut sensed = Vec::with_capacity(uavs.len());
        for (i, u) in uavs.iter().enumerate() {
            // Field names are formatted only for an error or a warning: most reports need none.
            check_id(&u.id, || format!("uavs[{i}].id"))?;
            if let Some(j) = seen.insert(u.id.as_str(), i) {
                return Err(RequestError::at(
                    "duplicate_id",
                    format!("uavs[{i}].id"),
                    format!("UAV id {:?} appears twice (uavs[{j}] and uavs[{i}])", u.id),
                ));
            }
            let mut xy = [u.x, u.y];
            for (k, (name, limit)) in [("x", s.area.width), ("y", s.area.height)]
                .into_iter()
                .enumerate()
            {
                let v = xy[k];
                let field = || format!("uavs[{i}].{name}");
                if !v.is_finite() {
                    return Err(RequestError::at(
                        "invalid_value",
                        field(),
                        format!("UAV {:?}: {name} must be a finite number (m)", u.id),
                    ));
                }
                if (0.0..=limit).contains(&v) {
                    continue;
                }
                if !(-tol_m..=limit + tol_m).contains(&v) {
                    return Err(RequestError::at(
                        "invalid_value",
                        field(),
                        format!(
                            "UAV {:?}: {name} = {v} lies outside the area (expected 0 to {limit} m; up to {tol_m} m outside is accepted and clamped)",
                            u.id
                        ),
                    ));
                }
                let used = v.clamp(0.0, limit);
                warnings.push(InputWarning {
                    id: u.id.clone(),
                    field: field(),
                    reported: v,
                    used,
                    message: format!(
                        "{name} = {v} lies {:.3} m outside the area (within the {tol_m} m tolerance): planned at {name} = {used}",
                        (v - used).abs()
                    ),
                });
                xy[k] = used;
            }
            let p = Vec2::new(xy[0], xy[1]);
            let phi = match u.sensed {
                None => world.sensed_at(p),
                Some(v) if v.is_finite() && v >= 0.0 => v,
                Some(v) => {
                    let tol = *sensed_tol.get_or_insert_with(|| sensed_tolerance(world));
                    let field = format!("uavs[{i}].sensed");
                    if !(v.is_finite() && v >= -tol) {
                        return Err(RequestError::at(
                            "invalid_value",
                            field,
                            format!(
                                "UAV {:?}: sensed must be a finite number >= 0 (down to -{tol} is accepted as 0), got {v}",
                                u.id
                            ),
                        ));
                    }
                    warnings.push(InputWarning {
                        id: u.id.clone(),
                        field,
                        reported: v,
                        used: 0.0,
                        message: format!(
                            "sensed = {v} is below 0 (within the tolerance of -{tol}): planned with 0"
                        ),
                    });
                    0.0
                }
            };
            if let Some(a) = u.accuracy_m {
                if !(a.is_finite() && a > 0.0 && a <= MAX_ACCURACY_M) {
                    return Err(RequestError::at(
                        "invalid_value",
                        format!("uavs[{i}].accuracy_m"),
                        format!(
                            "UAV {:?}: accuracy_m must be a finite number above 0 and at most {MAX_ACCURACY_M} (m, one standard deviation per axis), got {a}",
                            u.id
                        ),
                    ));
                }
            }
            positions.push(p);
            sensed.push(phi);
        }
        let sink = match sink {
            Some(id) => *seen.get(id).ok_or_else(|| {
                RequestError::at("unknown_id", "sink", format!("sink {} is not one of the listed UAV ids", quote(id, MAX_ID_LEN)))
            })?,
            None if s.sink < uavs.len() => s.sink,
            None => {
                return Err(RequestError::at(
                    "swarm_size",
                    "uavs",
                    format!(
                        "the scenario's sink is UAV index {} but only {} UAVs are listed; list it or name it with \"sink\"",
                        s.sink,
                        uavs.len()
                    ),
                ))
            }
        };
        Ok(Validated {
            state: SwarmState {
                ids: uavs.iter().map(|u| u.id.clone()).collect(),
                positions,
                sensed,
                sink,
            },
            warnings,
            accuracy_m: uavs.iter().map(|u| u.accuracy_m).collect(),
        })
    }

    /// Match commands to UAVs by id: exactly one per UAV, speeds in [0, v_max], headings in
    /// [0, 2 pi] (2 pi is read as 0).
    pub fn match_commands(
        &self,
        world: &World,
        commands: &[UavCommand],
    ) -> Result<Vec<Command>, RequestError> {
        let v_max = world.scenario.v_max;
        let index: HashMap<&str, usize> = self
            .ids
            .iter()
            .enumerate()
            .map(|(i, id)| (id.as_str(), i))
            .collect();
        let mut out: Vec<Option<Command>> = vec![None; self.ids.len()];
        for (k, c) in commands.iter().enumerate() {
            let i = *index.get(c.id.as_str()).ok_or_else(|| {
                RequestError::at(
                    "unknown_id",
                    format!("commands[{k}].id"),
                    format!(
                        "command for {}, which is not one of the listed UAV ids",
                        quote(&c.id, MAX_ID_LEN)
                    ),
                )
            })?;
            if out[i].is_some() {
                return Err(RequestError::at(
                    "duplicate_id",
                    format!("commands[{k}].id"),
                    format!("UAV {:?} has more than one command", c.id),
                ));
            }
            if !(c.speed.is_finite() && (0.0..=v_max).contains(&c.speed)) {
                return Err(RequestError::at(
                    "invalid_value",
                    format!("commands[{k}].speed"),
                    format!(
                        "UAV {:?}: speed must be a finite number in [0, {v_max}] m/s, got {}",
                        c.id, c.speed
                    ),
                ));
            }
            if !(c.heading.is_finite() && (0.0..=TAU).contains(&c.heading)) {
                return Err(RequestError::at(
                    "invalid_value",
                    format!("commands[{k}].heading"),
                    format!(
                        "UAV {:?}: heading must be a finite angle in [0, 2*pi) rad, got {}",
                        c.id, c.heading
                    ),
                ));
            }
            let heading = if c.heading >= TAU { 0.0 } else { c.heading };
            out[i] = Some(Command {
                speed: c.speed,
                heading,
            });
        }
        out.into_iter()
            .enumerate()
            .map(|(i, c)| {
                c.ok_or_else(|| {
                    RequestError::at(
                        "missing_id",
                        "commands",
                        format!("no command for UAV {:?}: give one per UAV, or omit \"commands\" to hover", self.ids[i]),
                    )
                })
            })
            .collect()
    }
}

fn check_id(id: &str, field: impl FnOnce() -> String) -> Result<(), RequestError> {
    if id.is_empty() || id.chars().count() > MAX_ID_LEN || id.chars().any(|c| c.is_control()) {
        return Err(RequestError::at(
            "invalid_value",
            field(),
            format!(
                "a UAV id must be 1-{MAX_ID_LEN} printable characters, got {}",
                quote(id, MAX_ID_LEN)
            ),
        ));
    }
    Ok(())
}

/// `s` quoted (with Rust's string escapes) for an error message, at most `max` characters of it:
/// a longer value is cut and the message says how long it was, so errors never echo a large
/// input back.
pub fn quote(s: &str, max: usize) -> String {
    let n = s.chars().count();
    if n <= max {
        format!("{s:?}")
    } else {
        let head: String = s.chars().take(max).collect();
        format!("{head:?}... ({n} characters)")
    }
}
