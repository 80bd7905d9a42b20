//! A position track per UAV: a Kalman filter on each UAV's reported position, so that metres of
//! GNSS error cost neither links nor energy.
//!
//! The state is the UAV's horizontal position; its error is taken as independent and of equal
//! variance on both axes, so one number (m^2 per axis) carries the covariance. Each period:
//!
//! - **predict**: the UAV flew its last command for one period (a UAV that obeyed is predicted
//!   where it was sent), with process noise `q^2` per axis for what the autopilot and the wind
//!   add (`track_process_sd` of the scenario);
//! - **update**: the report `z`, of measurement variance `r` (from the receiver's `accuracy_m`
//!   when it gives one, else estimated from the swarm's innovations, [`measurement_variance`]),
//!   is fused with gain `k = p / (p + r)`.
//!
//! A report far from its prediction (normalised innovation beyond [`GATE_CHI2`]) is not fused: if
//! the UAV could have flown there from its last estimate in one period it did not move as
//! commanded, and the track restarts at the report; if it could not (a jump no UAV can fly) the
//! report is **rejected** and the prediction kept, but only once in a row: a second such report
//! restarts the track there, since a receiver that keeps saying so is likelier right than the
//! prediction.
//!
//! No I/O here: the service keeps the tracks in the swarm's memory (`api::memory`).

use super::field::Vec2;
use serde::{Deserialize, Serialize};

/// Gate on the normalised innovation: a report whose squared innovation exceeds
/// `GATE_CHI2 * (p + r)` is not fused. 13.8, the 99.9% point of the chi-square law with two
/// degrees of freedom: a report consistent with its track is turned away once in a thousand.
pub const GATE_CHI2: f64 = 13.8;

/// Smallest measurement standard deviation the filter assumes (m): 0.1. Exact reports then
/// still converge at once, and a variance of zero never makes the gain undefined.
pub const MIN_MEASUREMENT_SD: f64 = 0.1;

/// How reported positions become the positions planned with, for a swarm the service
/// remembers (a `swarm_id`); without one every report is taken as it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PositionFilter {
    /// A Kalman track per UAV (this module): the default.
    Track,
    /// The fixed blend `report_smoothing` sets (chosen by setting it above 0).
    Smoothing,
    /// Reports taken as they are.
    Raw,
}

impl PositionFilter {
    /// The name as written in scenarios and answers.
    pub fn name(self) -> &'static str {
        match self {
            PositionFilter::Track => "track",
            PositionFilter::Smoothing => "smoothing",
            PositionFilter::Raw => "raw",
        }
    }
}

/// Default `track_process_sd` (m per axis per period): 1. What an autopilot holding position
/// setpoints in light wind adds to a commanded step; with 5 m reports it lets the track settle
/// at 2.1 m ([`steady_state_variance`]).
pub const DEFAULT_TRACK_PROCESS_SD: f64 = 1.0;

/// The report error assumed (m, one standard deviation per axis) until the swarm's innovations
/// say otherwise: 3, consumer GNSS in the open. It sizes the gate of the first comparison, so a
/// swarm that did not fly its first commands is restarted where it reports, not averaged
/// toward where it was sent.
pub const PRIOR_REPORT_SD: f64 = 3.0;

/// What became of one report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackUpdate {
    /// The first report of a UAV: the track starts there with the measurement's variance.
    Started,
    /// Fused with the prediction.
    Fused,
    /// Far from the prediction but within a period's flight of the last estimate: the UAV did
    /// not fly as commanded, so the track restarts at the report.
    Restarted,
    /// A jump no UAV can fly: the prediction is kept and the report flagged.
    Rejected,
}

/// One UAV's track after a period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackStep {
    /// The estimated position (m).
    pub position: Vec2,
    /// Its error variance per axis (m^2).
    pub variance: f64,
    /// What became of the report.
    pub update: TrackUpdate,
}

/// The prediction of a track: its estimate moved by the commanded `step` (m), with variance
/// grown by the process noise `q2` (m^2 per axis).
pub fn predict(estimate: Vec2, variance: f64, step: Vec2, q2: f64) -> (Vec2, f64) {
    (estimate + step, variance + q2)
}

/// One report `z` of measurement variance `r` (m^2 per axis) against the prediction
/// (`predicted`, `p`). `last` is the track's previous estimate and `reach` how far a UAV can fly
/// in a period (m); `rejected_before` says the previous report was rejected.
pub fn update(
    predicted: Vec2,
    p: f64,
    z: Vec2,
    r: f64,
    last: Vec2,
    reach: f64,
    rejected_before: bool,
) -> TrackStep {
    let r = r.max(MIN_MEASUREMENT_SD * MIN_MEASUREMENT_SD);
    let innovation = z - predicted;
    let s = p + r;
    if innovation.norm_squared() <= GATE_CHI2 * s {
        let k = p / s;
        return TrackStep {
            position: predicted + innovation * k,
            variance: (1.0 - k) * p,
            update: TrackUpdate::Fused,
        };
    }
    // Beyond the gate. A UAV can be anywhere within `reach` of where it truly was, which is
    // within the gate of the last estimate.
    let flyable = reach + (GATE_CHI2 * p).sqrt();
    if (z - last).norm() > flyable && !rejected_before {
        TrackStep {
            position: predicted,
            variance: p,
            update: TrackUpdate::Rejected,
        }
    } else {
        TrackStep {
            position: z,
            variance: r,
            update: TrackUpdate::Restarted,
        }
    }
}

/// The measurement variance (m^2 per axis) taken from a mean squared innovation `ms` (per
/// axis): all of it. An innovation is the measurement error minus the prediction's, so its
/// variance is the report's plus the prediction's; the latter being unknown (and at least 0),
/// `ms` is an upper bound on the report's, the side that widens margins. At least
/// [`MIN_MEASUREMENT_SD`]^2.
pub fn measurement_variance(ms: f64) -> f64 {
    ms.max(MIN_MEASUREMENT_SD * MIN_MEASUREMENT_SD)
}

/// The variance (m^2 per axis) a track settles at with process noise `q2` and measurement
/// variance `r`: the fixed point of `p = (p + q2) r / (p + q2 + r)`.
pub fn steady_state_variance(q2: f64, r: f64) -> f64 {
    let predicted = 0.5 * (q2 + (q2 * q2 + 4.0 * q2 * r).sqrt());
    predicted * r / (predicted + r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fused_report_weighs_prediction_and_report_by_their_variances() {
        // p = 3, r = 1: gain 3/4, so 3/4 of the 4 m innovation, variance 3 * 1/4.
        let t = update(
            Vec2::new(10.0, 0.0),
            3.0,
            Vec2::new(14.0, 0.0),
            1.0,
            Vec2::new(0.0, 0.0),
            20.0,
            false,
        );
        assert_eq!(t.update, TrackUpdate::Fused);
        assert!((t.position.x - 13.0).abs() < 1e-12);
        assert!((t.variance - 0.75).abs() < 1e-12);
    }

    #[test]
    fn the_steady_state_is_the_filters_fixed_point() {
        // q2 = 1, r = 25: predicted variance (1 + sqrt(101)) / 2 = 5.5249, posterior
        // 5.5249 * 25 / 30.5249 = 4.5249 (by hand).
        let p = steady_state_variance(1.0, 25.0);
        assert!((p - 4.5249).abs() < 1e-3, "{p}");
        let mut v = 25.0;
        for _ in 0..200 {
            let (_, pp) = predict(Vec2::zeros(), v, Vec2::zeros(), 1.0);
            v = update(
                Vec2::zeros(),
                pp,
                Vec2::zeros(),
                25.0,
                Vec2::zeros(),
                1.0,
                false,
            )
            .variance;
        }
        assert!((v - p).abs() < 1e-9, "iterated {v}, closed form {p}");
    }

    #[test]
    fn a_jump_no_uav_can_fly_is_rejected_once_then_followed() {
        let at = Vec2::new(100.0, 100.0);
        let far = Vec2::new(400.0, 100.0);
        let once = update(at, 4.0, far, 4.0, at, 30.0, false);
        assert_eq!(once.update, TrackUpdate::Rejected);
        assert_eq!(once.position, at);
        let twice = update(at, 4.0, far, 4.0, at, 30.0, true);
        assert_eq!(twice.update, TrackUpdate::Restarted);
        assert_eq!(twice.position, far);
        assert_eq!(twice.variance, 4.0);
    }

    #[test]
    fn a_uav_that_did_not_fly_as_commanded_restarts_its_track_where_it_reports() {
        // Commanded 25 m east, reported where it was: beyond the gate of a 1 m track, but
        // within a period's flight of the last estimate.
        let last = Vec2::new(0.0, 0.0);
        let (pred, p) = predict(last, 1.0, Vec2::new(25.0, 0.0), 0.25);
        let t = update(pred, p, last, 1.0, last, 30.0, false);
        assert_eq!(t.update, TrackUpdate::Restarted);
        assert_eq!(t.position, last);
    }

    #[test]
    fn the_measurement_variance_bounds_the_report_error_from_above() {
        assert_eq!(measurement_variance(30.0), 30.0);
        assert_eq!(measurement_variance(0.0), MIN_MEASUREMENT_SD.powi(2));
    }
}
