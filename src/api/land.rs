//! The bodies of `POST /v1/land`: a UAV's state relative to its landing platform (or both
//! absolute states) in, the horizontal velocity reference out.

use crate::model::field::Vec2;
use crate::model::landing::Measurement;
use crate::model::state::RequestError;
use crate::planner::land::{LandingController, LandingPolicy, PdTracker};
use serde::{Deserialize, Serialize};

/// Largest magnitude accepted for a position (m) or velocity (m/s) in a landing request.
pub const MAX_LAND_VALUE: f64 = 1.0e5;

/// A horizontal velocity (m/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Velocity2 {
    /// East (m/s).
    pub vx: f64,
    /// North (m/s).
    pub vy: f64,
}

/// A position and horizontal velocity: the UAV's relative to the platform, or either one's own.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LandState {
    /// East (m).
    pub x: f64,
    /// North (m).
    pub y: f64,
    /// Up (m): relative, the UAV's altitude above the platform's surface; absolute, the
    /// altitude of the UAV, or of the platform's surface.
    pub z: f64,
    /// East velocity (m/s).
    pub vx: f64,
    /// North velocity (m/s).
    pub vy: f64,
}

/// Body of `POST /v1/land`: either `relative` (with `platform_velocity` when the controller
/// feeds it forward), or `uav` and `platform`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LandRequest {
    /// `ddpg` (the bundled trained policy, default) or `pd` (the PD tracker).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<String>,
    /// The UAV minus the platform.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relative: Option<LandState>,
    /// The platform's velocity (with `relative`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub platform_velocity: Option<Velocity2>,
    /// The UAV's absolute state (with `platform`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uav: Option<LandState>,
    /// The platform's absolute state (with `uav`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub platform: Option<LandState>,
    /// The platform's contact sensor. Default false.
    #[serde(default)]
    pub contact: bool,
}

/// Response of `POST /v1/land`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LandResponse {
    /// The controller that answered.
    pub controller: String,
    /// East velocity reference (m/s), its norm with `vy` capped at the UAV's largest.
    pub vx: f64,
    /// North velocity reference (m/s).
    pub vy: f64,
    /// Vertical velocity reference (m/s, negative down): the constant descent the controller
    /// was designed for.
    pub vz: f64,
    /// The state the controller read, relative to the platform.
    pub relative: LandState,
    /// Whether the UAV is at or below the platform's surface, or the contact sensor is set.
    pub touchdown: bool,
}

fn check(v: f64, field: &str) -> Result<f64, RequestError> {
    if v.is_finite() && v.abs() <= MAX_LAND_VALUE {
        Ok(v)
    } else {
        Err(RequestError::at(
            "invalid_value",
            field,
            format!("expected a finite number of magnitude at most {MAX_LAND_VALUE}, got {v}"),
        ))
    }
}

fn check_state(s: &LandState, field: &str) -> Result<(), RequestError> {
    check(s.x, &format!("{field}.x"))?;
    check(s.y, &format!("{field}.y"))?;
    check(s.z, &format!("{field}.z"))?;
    check(s.vx, &format!("{field}.vx"))?;
    check(s.vy, &format!("{field}.vy"))?;
    Ok(())
}

/// Validate a request into the measurement a controller reads (the platform velocity is
/// `None` when the request does not give it).
pub fn land_measurement(req: &LandRequest) -> Result<(Measurement, bool), RequestError> {
    let contact = if req.contact { 1.0 } else { 0.0 };
    match (&req.relative, &req.uav, &req.platform) {
        (Some(r), None, None) => {
            check_state(r, "relative")?;
            let pv = match &req.platform_velocity {
                Some(v) => {
                    check(v.vx, "platform_velocity.vx")?;
                    check(v.vy, "platform_velocity.vy")?;
                    Some(Vec2::new(v.vx, v.vy))
                }
                None => None,
            };
            Ok((
                Measurement {
                    position: Vec2::new(r.x, r.y),
                    height: r.z,
                    velocity: Vec2::new(r.vx, r.vy),
                    contact,
                    platform_velocity: pv.unwrap_or_else(Vec2::zeros),
                },
                pv.is_some(),
            ))
        }
        (None, Some(u), Some(p)) => {
            check_state(u, "uav")?;
            check_state(p, "platform")?;
            if req.platform_velocity.is_some() {
                return Err(RequestError::at(
                    "invalid_value",
                    "platform_velocity",
                    "platform_velocity goes with relative; with uav and platform the platform's velocity is platform.vx, platform.vy",
                ));
            }
            Ok((
                Measurement {
                    position: Vec2::new(u.x - p.x, u.y - p.y),
                    height: u.z - p.z,
                    velocity: Vec2::new(u.vx - p.vx, u.vy - p.vy),
                    contact,
                    platform_velocity: Vec2::new(p.vx, p.vy),
                },
                true,
            ))
        }
        (Some(_), _, _) => Err(RequestError::at(
            "invalid_value",
            "relative",
            "give either relative, or uav and platform, not both",
        )),
        (None, Some(_), None) => Err(RequestError::at(
            "invalid_value",
            "platform",
            "uav needs platform (the platform's absolute state)",
        )),
        (None, None, Some(_)) => Err(RequestError::at(
            "invalid_value",
            "uav",
            "platform needs uav (the UAV's absolute state)",
        )),
        (None, None, None) => Err(RequestError::at(
            "invalid_value",
            "relative",
            "missing: give relative (the UAV's state relative to the platform), or uav and platform",
        )),
    }
}

/// Answer a landing request with `policy` (for `ddpg`) or the default PD tracker.
pub fn land(req: &LandRequest, policy: &LandingPolicy) -> Result<LandResponse, RequestError> {
    let (m, has_pv) = land_measurement(req)?;
    let name = req.controller.as_deref().unwrap_or("ddpg");
    let pd = PdTracker::default();
    let (ctl, needs_pv): (&dyn LandingController, bool) = match name {
        "ddpg" => (policy, policy.needs_platform_velocity()),
        "pd" => (&pd, true),
        other => {
            return Err(RequestError::at(
                "unknown_controller",
                "controller",
                format!("unknown controller {other:?}; known controllers: ddpg, pd"),
            ))
        }
    };
    if needs_pv && !has_pv {
        return Err(RequestError::at(
            "invalid_value",
            "platform_velocity",
            format!("the {name} controller feeds the platform's velocity forward: give platform_velocity with relative, or uav and platform"),
        ));
    }
    let mut v = ctl.velocity_reference(&m);
    // The UAV's velocity loop saturates there (as in the simulation both were judged in).
    let n = v.norm();
    if n > policy.v_max() {
        v *= policy.v_max() / n;
    }
    if !(v.x.is_finite() && v.y.is_finite()) {
        return Err(RequestError {
            code: "non_finite",
            field: None,
            message: "the controller produced a non-finite reference for this state".into(),
        });
    }
    Ok(LandResponse {
        controller: name.to_string(),
        vx: v.x,
        vy: v.y,
        vz: -policy.descent_speed(),
        relative: LandState {
            x: m.position.x,
            y: m.position.y,
            z: m.height,
            vx: m.velocity.x,
            vy: m.velocity.y,
        },
        touchdown: m.height <= 0.0 || req.contact,
    })
}
