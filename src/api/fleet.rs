//! A fleet of real vehicles as the planner sees it through a MAVLink bridge (`skycover mavlink`,
//! `src/bridge/`): which vehicles report, where they are in the scenario's frame, what their
//! sensor read over the period, whether their autopilot takes set-points now, and the velocity
//! set-point each is sent. No I/O and no clock: the bridge decodes the messages, converts
//! positions with the scenario's geodetic origin and passes the time in.
//!
//! What a period's request holds: every vehicle heard from within `lost_after_periods`
//! periods, at its latest position, and the ground station as the sink when no vehicle is the
//! sink. A vehicle that stops reporting leaves the request and is reported as lost once; a
//! service's swarm memory plans around it as any missing UAV ([`super::memory`]), the bridge's
//! own planning forgets it ([`super::SwarmMemory::forget`]): its radio may be gone too. A vehicle whose
//! autopilot is not in offboard (PX4) or guided (ArduPilot) mode is planned with, since it
//! still relays and covers, but is never sent a set-point.

#![warn(missing_docs)]
use super::{UavCommand, UavState};
use crate::model::field::Vec2;
use serde::Serialize;
use std::collections::BTreeMap;

/// `MAV_AUTOPILOT_PX4`.
pub const AUTOPILOT_PX4: u8 = 12;
/// `MAV_AUTOPILOT_ARDUPILOTMEGA`.
pub const AUTOPILOT_ARDUPILOT: u8 = 3;
/// `MAV_MODE_FLAG_CUSTOM_MODE_ENABLED`: `custom_mode` means something.
const MODE_FLAG_CUSTOM_MODE: u8 = 1;
/// PX4's main mode OFFBOARD (bits 16-23 of `custom_mode`).
const PX4_MAIN_MODE_OFFBOARD: u32 = 6;
/// ArduCopter's GUIDED mode number.
const COPTER_GUIDED: u32 = 4;
/// ArduPlane's and ArduRover's GUIDED mode number.
const PLANE_ROVER_GUIDED: u32 = 15;

/// The id the ground station goes by when it is the sink.
pub const GROUND_SINK_ID: &str = "sink";

/// What a vehicle's `HEARTBEAT` says of its autopilot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Heartbeat {
    /// `MAV_AUTOPILOT`.
    pub autopilot: u8,
    /// `MAV_TYPE`.
    pub mav_type: u8,
    /// `MAV_MODE_FLAG` bits.
    pub base_mode: u8,
    /// The autopilot's own mode number.
    pub custom_mode: u32,
}

impl Heartbeat {
    /// Whether the autopilot follows velocity set-points now: PX4 in OFFBOARD, ArduPilot in
    /// GUIDED (its number depends on the vehicle family). Anything else is never commanded.
    pub fn takes_setpoints(&self) -> bool {
        if self.base_mode & MODE_FLAG_CUSTOM_MODE == 0 {
            return false;
        }
        match self.autopilot {
            AUTOPILOT_PX4 => (self.custom_mode >> 16) & 0xff == PX4_MAIN_MODE_OFFBOARD,
            AUTOPILOT_ARDUPILOT => match self.mav_type {
                // Fixed wing, VTOLs (ArduPlane), ground rover, surface boat (ArduRover).
                1 | 10 | 11 | 19..=25 => self.custom_mode == PLANE_ROVER_GUIDED,
                _ => self.custom_mode == COPTER_GUIDED,
            },
            _ => false,
        }
    }

    /// A short name of the mode, for the log.
    pub fn mode_name(&self) -> String {
        match self.autopilot {
            AUTOPILOT_PX4 if self.takes_setpoints() => "px4 offboard".into(),
            AUTOPILOT_PX4 => format!("px4 main mode {}", (self.custom_mode >> 16) & 0xff),
            AUTOPILOT_ARDUPILOT if self.takes_setpoints() => "ardupilot guided".into(),
            AUTOPILOT_ARDUPILOT => format!("ardupilot mode {}", self.custom_mode),
            a => format!("autopilot {a} (not commanded)"),
        }
    }
}

/// How the fleet is read.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetConfig {
    /// How long a control period lasts (s of the bridge's clock).
    pub period_s: f64,
    /// A vehicle silent for this many periods is lost: left out of the plan and reported.
    pub lost_after_periods: f64,
    /// M, the samples of one period that the model's sensed value sums (Eq. 7): a period's
    /// sensed value is M times the mean of the readings received in it.
    pub samples_per_period: usize,
    /// The sink: the ground station at a fixed point (id [`GROUND_SINK_ID`]), or a vehicle.
    pub sink: FleetSink,
}

/// Where the swarm's sink is.
#[derive(Debug, Clone, PartialEq)]
pub enum FleetSink {
    /// The ground station, at this point of the scenario's frame.
    Ground(Vec2),
    /// The vehicle with this UAV id.
    Vehicle(String),
}

/// Something the operator should hear of, once, when it happens.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum FleetEvent {
    /// A vehicle reported its first position.
    Discovered {
        /// The UAV id it is planned under.
        uav_id: String,
        /// Its MAVLink system id.
        system_id: u8,
    },
    /// A vehicle's reports stopped: it is left out of the period's reports (a service plans
    /// around it as a missing UAV; the bridge's own planning forgets it at once).
    Lost {
        /// The UAV id.
        uav_id: String,
        /// Its MAVLink system id.
        system_id: u8,
        /// How long it has been silent (s).
        silent_s: f64,
    },
    /// A lost vehicle reports again.
    Back {
        /// The UAV id.
        uav_id: String,
        /// Its MAVLink system id.
        system_id: u8,
    },
    /// A vehicle's autopilot changed mode; `commanded` says whether it is now sent set-points.
    Mode {
        /// The UAV id.
        uav_id: String,
        /// Its MAVLink system id.
        system_id: u8,
        /// The mode's name.
        mode: String,
        /// Whether it takes set-points in this mode.
        commanded: bool,
    },
}

/// A velocity set-point for one vehicle, in the local north-east-down frame (m/s), held level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setpoint {
    /// The vehicle's MAVLink system id.
    pub system_id: u8,
    /// Velocity north (m/s).
    pub north: f64,
    /// Velocity east (m/s).
    pub east: f64,
}

impl Setpoint {
    /// The set-point of a command: speed v along heading h (counter-clockwise from east) is
    /// (north, east) = (v sin h, v cos h).
    pub fn of(system_id: u8, speed: f64, heading: f64) -> Setpoint {
        Setpoint {
            system_id,
            north: speed * heading.sin(),
            east: speed * heading.cos(),
        }
    }

    /// Zero velocity: hold position.
    pub fn hold(system_id: u8) -> Setpoint {
        Setpoint {
            system_id,
            north: 0.0,
            east: 0.0,
        }
    }
}

/// One period's view of the fleet: the reports to plan with, in a fixed order.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetPeriod {
    /// The reports of the vehicles heard from (and the ground sink, first, when it is one).
    pub uavs: Vec<UavState>,
    /// The sink's id in `uavs`, or `None` when the sink vehicle is not heard from.
    pub sink: Option<String>,
    /// The system id of each entry of `uavs` (`None` for the ground sink).
    pub system_ids: Vec<Option<u8>>,
    /// Whether each entry of `uavs` takes set-points now.
    pub commandable: Vec<bool>,
    /// The simulator's true positions of the same entries, then of the lost vehicles that sent
    /// one (they still fly and relay), when every entry's came this period
    /// (`HIL_STATE_QUATERNION` in SITL): for scoring, never for planning.
    pub truth: Option<Vec<UavState>>,
    /// What happened since the last period.
    pub events: Vec<FleetEvent>,
}

impl FleetPeriod {
    /// The set-points of a period's commands (matched by id): one for each vehicle that takes
    /// set-points now, none for the others or the ground sink.
    pub fn setpoints(&self, commands: &[UavCommand]) -> Vec<Setpoint> {
        let by_id: BTreeMap<&str, &UavCommand> =
            commands.iter().map(|c| (c.id.as_str(), c)).collect();
        self.uavs
            .iter()
            .zip(&self.system_ids)
            .zip(&self.commandable)
            .filter_map(|((u, sysid), &commandable)| {
                let sysid = (*sysid)?;
                if !commandable {
                    return None;
                }
                let sp = match by_id.get(u.id.as_str()) {
                    Some(c) => Setpoint::of(sysid, c.speed, c.heading),
                    None => Setpoint::hold(sysid),
                };
                Some(sp)
            })
            .collect()
    }
}

#[derive(Debug, Clone)]
struct Vehicle {
    uav_id: String,
    position: Option<Vec2>,
    truth: Option<Vec2>,
    last_report_s: f64,
    heartbeat: Option<Heartbeat>,
    reading_sum: f64,
    readings: usize,
    last_sensed: Option<f64>,
    lost: bool,
}

/// The fleet behind a bridge, by MAVLink system id.
#[derive(Debug, Clone)]
pub struct Fleet {
    config: FleetConfig,
    names: BTreeMap<u8, String>,
    vehicles: BTreeMap<u8, Vehicle>,
    events: Vec<FleetEvent>,
}

impl Fleet {
    /// A fleet whose vehicles are named by `names` (system id to UAV id); a vehicle not named
    /// there is planned as `v<system id>`. Refused: a period that is not positive and finite,
    /// two system ids with one name, or a vehicle named like the ground sink.
    pub fn new(config: FleetConfig, names: BTreeMap<u8, String>) -> Result<Fleet, String> {
        if !(config.period_s.is_finite() && config.period_s > 0.0) {
            return Err(format!(
                "the control period must be a positive number of seconds, got {}",
                config.period_s
            ));
        }
        if !(config.lost_after_periods.is_finite() && config.lost_after_periods > 0.0) {
            return Err(format!(
                "a vehicle must be lost after a positive number of periods, got {}",
                config.lost_after_periods
            ));
        }
        let mut seen = BTreeMap::new();
        for (sysid, name) in &names {
            if name.is_empty() || name.len() > super::MAX_ID_LEN {
                return Err(format!(
                    "system id {sysid}: a UAV id is 1-{} characters, got {name:?}",
                    super::MAX_ID_LEN
                ));
            }
            if let Some(other) = seen.insert(name.clone(), *sysid) {
                return Err(format!(
                    "system ids {other} and {sysid} are both named {name:?}: give each vehicle its own id"
                ));
            }
        }
        if matches!(config.sink, FleetSink::Ground(_))
            && (names.values().any(|n| n == GROUND_SINK_ID))
        {
            return Err(format!(
                "{GROUND_SINK_ID:?} is the ground station's id while it is the sink: name the vehicle otherwise"
            ));
        }
        Ok(Fleet {
            config,
            names,
            vehicles: BTreeMap::new(),
            events: Vec::new(),
        })
    }

    /// The UAV id system id `sysid` is planned under.
    pub fn uav_id(&self, sysid: u8) -> String {
        self.names
            .get(&sysid)
            .cloned()
            .unwrap_or_else(|| format!("v{sysid}"))
    }

    fn vehicle(&mut self, sysid: u8, now_s: f64) -> &mut Vehicle {
        let uav_id = self.uav_id(sysid);
        self.vehicles.entry(sysid).or_insert_with(|| Vehicle {
            uav_id,
            position: None,
            truth: None,
            last_report_s: now_s,
            heartbeat: None,
            reading_sum: 0.0,
            readings: 0,
            last_sensed: None,
            lost: false,
        })
    }

    /// A vehicle's heartbeat.
    pub fn heartbeat(&mut self, sysid: u8, hb: Heartbeat, now_s: f64) {
        let v = self.vehicle(sysid, now_s);
        let before = v.heartbeat.map(|h| (h.takes_setpoints(), h.mode_name()));
        v.heartbeat = Some(hb);
        let after = (hb.takes_setpoints(), hb.mode_name());
        if before.as_ref() != Some(&after) {
            let uav_id = v.uav_id.clone();
            self.events.push(FleetEvent::Mode {
                uav_id,
                system_id: sysid,
                mode: after.1,
                commanded: after.0,
            });
        }
    }

    /// A vehicle's position report, already in the scenario's frame. Non-finite positions are
    /// ignored (a receiver without a fix sends zeros or garbage, never planned with).
    pub fn position(&mut self, sysid: u8, p: Vec2, now_s: f64) {
        if !(p.x.is_finite() && p.y.is_finite()) {
            return;
        }
        let v = self.vehicle(sysid, now_s);
        let first = v.position.is_none();
        v.position = Some(p);
        v.last_report_s = now_s;
        let uav_id = v.uav_id.clone();
        if first {
            self.events.push(FleetEvent::Discovered {
                uav_id,
                system_id: sysid,
            });
        } else if v.lost {
            v.lost = false;
            self.events.push(FleetEvent::Back {
                uav_id,
                system_id: sysid,
            });
        }
    }

    /// A simulator's true position of a vehicle (scoring only).
    pub fn truth(&mut self, sysid: u8, p: Vec2, now_s: f64) {
        if p.x.is_finite() && p.y.is_finite() {
            self.vehicle(sysid, now_s).truth = Some(p);
        }
    }

    /// One reading of a vehicle's interest sensor; negative or non-finite readings are
    /// ignored.
    pub fn reading(&mut self, sysid: u8, value: f64, now_s: f64) {
        if value.is_finite() && value >= 0.0 {
            let v = self.vehicle(sysid, now_s);
            v.reading_sum += value;
            v.readings += 1;
        }
    }

    /// Close the period at `now_s`: the reports to plan with, and what happened. A vehicle's
    /// sensed value is M times the mean of its readings in the period, or its last one when
    /// none came.
    pub fn period(&mut self, now_s: f64) -> FleetPeriod {
        let lost_after = self.config.lost_after_periods * self.config.period_s;
        let m = self.config.samples_per_period as f64;
        let mut out = FleetPeriod {
            uavs: Vec::new(),
            sink: None,
            system_ids: Vec::new(),
            commandable: Vec::new(),
            truth: Some(Vec::new()),
            events: Vec::new(),
        };
        if let FleetSink::Ground(p) = self.config.sink {
            let sink = UavState {
                id: GROUND_SINK_ID.to_string(),
                x: p.x,
                y: p.y,
                sensed: None,
                accuracy_m: None,
                holds: false,
            };
            out.uavs.push(sink.clone());
            out.truth.as_mut().expect("set above").push(sink);
            out.system_ids.push(None);
            out.commandable.push(false);
            out.sink = Some(GROUND_SINK_ID.to_string());
        }
        let mut lost_truth = Vec::new();
        for (&sysid, v) in self.vehicles.iter_mut() {
            if v.readings > 0 {
                v.last_sensed = Some(m * v.reading_sum / v.readings as f64);
            }
            v.reading_sum = 0.0;
            v.readings = 0;
            let Some(p) = v.position else { continue };
            let silent = now_s - v.last_report_s;
            if silent > lost_after {
                if !v.lost {
                    v.lost = true;
                    self.events.push(FleetEvent::Lost {
                        uav_id: v.uav_id.clone(),
                        system_id: sysid,
                        silent_s: silent,
                    });
                }
                if let Some(t) = v.truth.take() {
                    lost_truth.push(UavState {
                        id: v.uav_id.clone(),
                        x: t.x,
                        y: t.y,
                        sensed: None,
                        accuracy_m: None,
                        holds: true,
                    });
                }
                continue;
            }
            // A vehicle that takes no set-points is planned hovering where it is.
            let commandable = v.heartbeat.is_some_and(|h| h.takes_setpoints());
            let report = |q: Vec2| UavState {
                id: v.uav_id.clone(),
                x: q.x,
                y: q.y,
                sensed: v.last_sensed,
                accuracy_m: None,
                holds: !commandable,
            };
            out.uavs.push(report(p));
            match (v.truth.take(), out.truth.as_mut()) {
                (Some(t), Some(truth)) => truth.push(report(t)),
                _ => out.truth = None,
            }
            out.system_ids.push(Some(sysid));
            out.commandable.push(commandable);
            if self.config.sink == FleetSink::Vehicle(v.uav_id.clone()) {
                out.sink = Some(v.uav_id.clone());
            }
        }
        if out.system_ids.iter().all(Option::is_none) {
            out.truth = None;
        }
        if let Some(t) = out.truth.as_mut() {
            t.extend(lost_truth);
        }
        out.events = std::mem::take(&mut self.events);
        out
    }

    /// Whether vehicle `sysid` takes set-points now (its last heartbeat).
    pub fn takes_setpoints(&self, sysid: u8) -> bool {
        self.vehicles
            .get(&sysid)
            .and_then(|v| v.heartbeat)
            .is_some_and(|h| h.takes_setpoints())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn px4(main_mode: u32) -> Heartbeat {
        Heartbeat {
            autopilot: AUTOPILOT_PX4,
            mav_type: 2,
            base_mode: 1 | 128,
            custom_mode: main_mode << 16,
        }
    }

    fn fleet(sink: FleetSink) -> Fleet {
        let config = FleetConfig {
            period_s: 1.0,
            lost_after_periods: 1.5,
            samples_per_period: 4,
            sink,
        };
        Fleet::new(config, BTreeMap::from([(7, "alpha".to_string())])).unwrap()
    }

    #[test]
    fn modes_that_take_setpoints() {
        // PX4: OFFBOARD is main mode 6; POSCTL is 3.
        assert!(px4(6).takes_setpoints());
        assert!(!px4(3).takes_setpoints());
        // Without the custom-mode flag the number means nothing.
        assert!(!Heartbeat {
            base_mode: 128,
            ..px4(6)
        }
        .takes_setpoints());
        let ardu = |mav_type, custom_mode| Heartbeat {
            autopilot: AUTOPILOT_ARDUPILOT,
            mav_type,
            base_mode: 1,
            custom_mode,
        };
        // ArduCopter's GUIDED is 4 (5 is LOITER); ArduPlane's and ArduRover's is 15 (Plane's 4
        // is ACRO).
        assert!(ardu(2, 4).takes_setpoints());
        assert!(!ardu(2, 5).takes_setpoints());
        assert!(ardu(1, 15).takes_setpoints());
        assert!(!ardu(1, 4).takes_setpoints());
        assert!(ardu(10, 15).takes_setpoints());
        // Another autopilot is never commanded.
        assert!(!Heartbeat {
            autopilot: 8,
            ..px4(6)
        }
        .takes_setpoints());
    }

    #[test]
    fn setpoint_of_a_heading_by_hand() {
        // Heading 0 is east; pi/2 is north.
        let e = Setpoint::of(1, 10.0, 0.0);
        assert!((e.east - 10.0).abs() < 1e-12 && e.north.abs() < 1e-12);
        let n = Setpoint::of(1, 4.0, std::f64::consts::FRAC_PI_2);
        assert!((n.north - 4.0).abs() < 1e-12 && n.east.abs() < 1e-12);
        // 30 degrees: (north, east) = (v / 2, v sqrt(3) / 2).
        let s = Setpoint::of(1, 2.0, std::f64::consts::PI / 6.0);
        assert!((s.north - 1.0).abs() < 1e-12 && (s.east - 3f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn a_period_lists_the_ground_sink_first_and_commands_only_offboard_vehicles() {
        let mut f = fleet(FleetSink::Ground(Vec2::new(500.0, 500.0)));
        f.heartbeat(7, px4(6), 0.0);
        f.position(7, Vec2::new(510.0, 500.0), 0.1);
        f.heartbeat(8, px4(3), 0.0);
        f.position(8, Vec2::new(490.0, 500.0), 0.1);
        for r in [1.0, 2.0, 3.0] {
            f.reading(7, r, 0.5);
        }
        let p = f.period(1.0);
        let ids: Vec<&str> = p.uavs.iter().map(|u| u.id.as_str()).collect();
        assert_eq!(ids, ["sink", "alpha", "v8"]);
        assert_eq!(p.sink.as_deref(), Some("sink"));
        assert_eq!(p.system_ids, [None, Some(7), Some(8)]);
        assert_eq!(p.commandable, [false, true, false]);
        // The vehicle out of offboard holds; the ground sink is the scenario's sink, which the
        // model never moves.
        let holds: Vec<bool> = p.uavs.iter().map(|u| u.holds).collect();
        assert_eq!(holds, [false, false, true]);
        // M = 4 times the mean reading 2.
        assert_eq!(p.uavs[1].sensed, Some(8.0));
        assert_eq!(p.uavs[2].sensed, None);
        assert!(p.truth.is_none(), "no simulator truth was sent");
        assert_eq!(p.events.len(), 4, "{:?}", p.events);
        let commands: Vec<UavCommand> = ["sink", "alpha", "v8"]
            .iter()
            .map(|id| UavCommand {
                id: id.to_string(),
                speed: 5.0,
                heading: 0.0,
            })
            .collect();
        let sp = p.setpoints(&commands);
        assert_eq!(sp, [Setpoint::of(7, 5.0, 0.0)]);
        // The next period without readings keeps the last sensed value.
        f.position(7, Vec2::new(515.0, 500.0), 1.5);
        f.position(8, Vec2::new(490.0, 500.0), 1.5);
        let q = f.period(2.0);
        assert_eq!(q.uavs[1].sensed, Some(8.0));
        assert!(q.events.is_empty());
    }

    #[test]
    fn a_silent_vehicle_is_lost_once_and_back_when_it_reports() {
        let mut f = fleet(FleetSink::Vehicle("alpha".into()));
        f.position(7, Vec2::new(500.0, 500.0), 0.0);
        f.position(9, Vec2::new(520.0, 500.0), 0.0);
        let p = f.period(1.0);
        assert_eq!(p.uavs.len(), 2);
        assert_eq!(p.sink.as_deref(), Some("alpha"));
        // v9 falls silent; alpha keeps reporting. 1.5 periods of silence is still present.
        f.position(7, Vec2::new(500.0, 500.0), 1.4);
        assert_eq!(f.period(1.5).uavs.len(), 2);
        f.position(7, Vec2::new(500.0, 500.0), 2.0);
        let p = f.period(2.1);
        assert_eq!(p.uavs.len(), 1);
        assert_eq!(
            p.events,
            [FleetEvent::Lost {
                uav_id: "v9".into(),
                system_id: 9,
                silent_s: 2.1
            }]
        );
        f.position(7, Vec2::new(500.0, 500.0), 2.9);
        assert!(f.period(3.0).events.is_empty(), "reported once");
        f.position(9, Vec2::new(520.0, 500.0), 3.5);
        f.position(7, Vec2::new(500.0, 500.0), 3.5);
        let p = f.period(4.0);
        assert_eq!(p.uavs.len(), 2);
        assert_eq!(
            p.events,
            [FleetEvent::Back {
                uav_id: "v9".into(),
                system_id: 9
            }]
        );
        // Without its sink vehicle the period names no sink.
        f.position(9, Vec2::new(520.0, 500.0), 9.0);
        assert_eq!(f.period(9.0).sink, None);
    }

    #[test]
    fn truth_is_given_only_when_every_vehicle_sent_it() {
        let mut f = fleet(FleetSink::Ground(Vec2::new(0.0, 0.0)));
        f.position(7, Vec2::new(1.0, 1.0), 0.0);
        f.position(8, Vec2::new(2.0, 2.0), 0.0);
        f.truth(7, Vec2::new(1.5, 1.0), 0.0);
        assert!(f.period(0.5).truth.is_none());
        f.truth(7, Vec2::new(1.5, 1.0), 0.6);
        f.truth(8, Vec2::new(2.5, 2.0), 0.6);
        let t = f.period(1.0).truth.expect("both sent");
        assert_eq!((t[1].x, t[2].x), (1.5, 2.5));
        // A lost vehicle's truth is listed after the others: it still flies.
        f.position(7, Vec2::new(1.0, 1.0), 2.0);
        f.truth(7, Vec2::new(1.6, 1.0), 2.0);
        f.truth(8, Vec2::new(2.6, 2.0), 2.0);
        let p = f.period(2.5);
        assert_eq!(p.uavs.len(), 2, "v8 is lost");
        let t = p.truth.expect("both sent");
        let ids: Vec<&str> = t.iter().map(|u| u.id.as_str()).collect();
        assert_eq!(ids, ["sink", "alpha", "v8"]);
    }

    #[test]
    fn bad_configurations_are_refused_by_name() {
        let config = FleetConfig {
            period_s: 1.0,
            lost_after_periods: 1.5,
            samples_per_period: 4,
            sink: FleetSink::Ground(Vec2::new(0.0, 0.0)),
        };
        let two = BTreeMap::from([(1, "a".to_string()), (2, "a".to_string())]);
        assert!(Fleet::new(config.clone(), two)
            .unwrap_err()
            .contains("both named"));
        let sink = BTreeMap::from([(1, "sink".to_string())]);
        assert!(Fleet::new(config.clone(), sink)
            .unwrap_err()
            .contains("ground station"));
        let zero = FleetConfig {
            period_s: 0.0,
            ..config
        };
        assert!(Fleet::new(zero, BTreeMap::new())
            .unwrap_err()
            .contains("period"));
    }
}
