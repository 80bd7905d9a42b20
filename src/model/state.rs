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

impl SwarmState {
    /// Check a reported swarm against a scenario: size, ids, finite positions inside the area,
    /// finite non-negative sensed values, and the sink.
    pub fn validate(
        world: &World,
        uavs: &[UavState],
        sink: Option<&str>,
    ) -> Result<SwarmState, RequestError> {
        let s = &world.scenario;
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
            check_id(&u.id, &format!("uavs[{i}].id"))?;
            if let Some(j) = seen.insert(u.id.as_str(), i) {
                return Err(RequestError::at(
                    "duplicate_id",
                    format!("uavs[{i}].id"),
                    format!("UAV id {:?} appears twice (uavs[{j}] and uavs[{i}])", u.id),
                ));
            }
            for (name, v, limit) in [("x", u.x, s.area.width), ("y", u.y, s.area.height)] {
                if !v.is_finite() {
                    return Err(RequestError::at(
                        "invalid_value",
                        format!("uavs[{i}].{name}"),
                        format!("UAV {:?}: {name} must be a finite number (m)", u.id),
                    ));
                }
                if !(0.0..=limit).contains(&v) {
                    return Err(RequestError::at(
                        "invalid_value",
                        format!("uavs[{i}].{name}"),
                        format!(
                            "UAV {:?}: {name} = {v} lies outside the area (expected 0 to {limit} m)",
                            u.id
                        ),
                    ));
                }
            }
            let p = Vec2::new(u.x, u.y);
            let phi = match u.sensed {
                None => world.sensed_at(p),
                Some(v) if v.is_finite() && v >= 0.0 => v,
                Some(v) => {
                    return Err(RequestError::at(
                        "invalid_value",
                        format!("uavs[{i}].sensed"),
                        format!(
                            "UAV {:?}: sensed must be a finite number >= 0, got {v}",
                            u.id
                        ),
                    ))
                }
            };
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
        Ok(SwarmState {
            ids: uavs.iter().map(|u| u.id.clone()).collect(),
            positions,
            sensed,
            sink,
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

fn check_id(id: &str, field: &str) -> Result<(), RequestError> {
    if id.is_empty() || id.chars().count() > MAX_ID_LEN || id.chars().any(|c| c.is_control()) {
        return Err(RequestError::at(
            "invalid_value",
            field,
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
