#!/usr/bin/env python3
"""A fleet of simulated PX4 or ArduPilot vehicles on real MAVLink (pymavlink), for the bridge.

Each vehicle is its own MAVLink system (system ids 1..K, component 1) listening on its own UDP
port (BASE_PORT + i, as PX4 SITL instances do), and replies to whoever last sent it a message.
It follows a kinematic model: in offboard (PX4) or guided (ArduPilot) mode it flies at the
velocity of its latest SET_POSITION_TARGET_LOCAL_NED (capped at v_max), and holds position when
none came for OFFBOARD_LOSS_S, in any other mode, or after a land / return command. It reports
HEARTBEAT (1 Hz and at each mode change), GLOBAL_POSITION_INT (with Gaussian noise per axis),
HIL_STATE_QUATERNION (its true position: the simulator's ground truth), and one
NAMED_VALUE_FLOAT "sensed" reading of the scenario's field at its true position per sample
period (1 / f of the scenario). Any report may be dropped with probability --drop.

Time runs --period-s wall seconds per scenario period (tau), so a 200-period flight can take a
minute. Events: --leave-offboard SYSID:PERIOD switches a vehicle to position-hold mode;
--dropout SYSID:PERIOD silences it (it keeps hovering). The positions are converted from the
scenario's frame (x east, y north) to WGS84 exactly through ECEF, independently of the
bridge's own conversion.

At the end (after --duration-s, or SIGTERM) it prints one JSON object of counts:
set-points received, and those received while not commandable (after leaving offboard).
"""

import argparse
import json
import math
import random
import signal
import sys
import time

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

A = 6378137.0
F = 1.0 / 298.257223563
E2 = F * (2.0 - F)
OFFBOARD_LOSS_S = 0.5
PX4 = mav.MAV_AUTOPILOT_PX4
ARDUPILOT = mav.MAV_AUTOPILOT_ARDUPILOTMEGA


def ecef(lat, lon, h):
    sl, cl = math.sin(lat), math.cos(lat)
    n = A / math.sqrt(1.0 - E2 * sl * sl)
    return ((n + h) * cl * math.cos(lon), (n + h) * cl * math.sin(lon), (n * (1.0 - E2) + h) * sl)


def geodetic(x, y, z):
    """ECEF to latitude, longitude (radians), height: fixed-point iteration on the latitude."""
    p = math.hypot(x, y)
    lon = math.atan2(y, x)
    lat = math.atan2(z, p * (1.0 - E2))
    h = 0.0
    for _ in range(20):
        n = A / math.sqrt(1.0 - E2 * math.sin(lat) ** 2)
        h = p / math.cos(lat) - n
        lat = math.atan2(z, p * (1.0 - E2 * n / (n + h)))
    return lat, lon, h


class Frame:
    """The scenario's local east-north-up frame at a WGS84 origin."""

    def __init__(self, lat, lon, alt):
        self.lat0, self.lon0, self.alt0 = math.radians(lat), math.radians(lon), alt
        self.o = ecef(self.lat0, self.lon0, alt)

    def to_wgs84(self, east, north, up):
        sl, cl = math.sin(self.lat0), math.cos(self.lat0)
        so, co = math.sin(self.lon0), math.cos(self.lon0)
        x = self.o[0] - so * east - sl * co * north + cl * co * up
        y = self.o[1] + co * east - sl * so * north + cl * so * up
        z = self.o[2] + cl * north + sl * up
        lat, lon, h = geodetic(x, y, z)
        return math.degrees(lat), math.degrees(lon), h


def field_value(field, x, y):
    return sum(b["beta"] * math.exp(-((x - b["x"]) ** 2 + (y - b["y"]) ** 2) / (2 * b["sigma"] ** 2)) for b in field)


def parse_event(text):
    sysid, period = text.split(":")
    return int(sysid), float(period)


class Vehicle:
    def __init__(self, sysid, port, x, y, autopilot):
        self.sysid = sysid
        self.conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=sysid, source_component=1, dialect="common"
        )
        self.x, self.y = x, y
        self.vn = self.ve = 0.0
        self.last_setpoint = -1e9
        self.autopilot = autopilot
        self.commandable = True
        self.left_at = None
        self.silent = False
        self.landing = False
        self.setpoints = 0
        self.setpoints_not_commandable = 0
        self.setpoints_not_commandable_after_heartbeat = 0
        self.commands = 0

    def custom_mode(self):
        if self.autopilot == PX4:
            return (6 if self.commandable else 3) << 16  # OFFBOARD, or POSCTL
        return 4 if self.commandable else 5  # ArduCopter GUIDED, or LOITER


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", required=True, help="a scenario as `skycover scenario NAME` prints it")
    ap.add_argument("--origin", required=True, help="LAT,LON[,ALT] of the scenario's frame")
    ap.add_argument("--base-port", type=int, default=14600)
    ap.add_argument("--count", type=int, help="vehicles (default: the scenario's N less the sink)")
    ap.add_argument("--include-sink", action="store_true",
                    help="fly the sink too: vehicle 1 starts at the sink's start (bridge: --sink-vehicle v1)")
    ap.add_argument("--period-s", type=float, default=1.0, help="wall seconds per scenario period")
    ap.add_argument("--duration-s", type=float, default=60.0)
    ap.add_argument("--noise-m", type=float, default=0.0, help="report noise per axis (m)")
    ap.add_argument("--sensed-noise", type=float, default=0.0, help="relative noise on readings")
    ap.add_argument("--drop", type=float, default=0.0, help="probability a report is lost")
    ap.add_argument("--reports-per-period", type=float, default=5.0)
    ap.add_argument("--leave-offboard", action="append", default=[], type=parse_event, metavar="SYSID:PERIOD")
    ap.add_argument("--dropout", action="append", default=[], type=parse_event, metavar="SYSID:PERIOD")
    ap.add_argument("--autopilot", choices=["px4", "ardupilot"], default="px4")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    sc = json.load(open(args.scenario))
    origin = [float(v) for v in args.origin.split(",")]
    frame = Frame(origin[0], origin[1], origin[2] if len(origin) > 2 else 0.0)
    tau, v_max, f = sc["tau"], sc["v_max"], sc["f"]
    starts = [(p["x"], p["y"]) for p in sc["start"]["positions"]]
    if args.include_sink:
        starts = [starts[sc["sink"]]] + [p for i, p in enumerate(starts) if i != sc["sink"]]
    else:
        starts = [p for i, p in enumerate(starts) if i != sc["sink"]]
    count = args.count or len(starts)
    rng = random.Random(args.seed)
    autopilot = PX4 if args.autopilot == "px4" else ARDUPILOT
    fleet = [Vehicle(i + 1, args.base_port + i, *starts[i % len(starts)], autopilot) for i in range(count)]
    leave = dict(args.leave_offboard)
    dropout = dict(args.dropout)
    scale = tau / args.period_s  # scenario seconds per wall second
    report_every = args.period_s / args.reports_per_period
    sample_every = args.period_s / (f * tau)
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    t0 = time.monotonic()
    last = t0
    next_report = t0
    next_sample = t0
    next_beat = t0

    def send(v, msg, droppable=True, truth=False):
        # The ground truth is the simulator's, not the vehicle's radio: it outlives a dropout.
        if (v.silent and not truth) or (droppable and rng.random() < args.drop):
            return
        try:
            v.conn.mav.send(msg)
        except OSError:
            pass  # nobody has spoken to this vehicle yet: no peer address

    def heartbeat(v):
        send(v, mav.MAVLink_heartbeat_message(
            mav.MAV_TYPE_QUADROTOR, v.autopilot,
            mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_SAFETY_ARMED,
            v.custom_mode(), mav.MAV_STATE_ACTIVE, 3), droppable=False)

    while not stop and time.monotonic() - t0 < args.duration_s:
        now = time.monotonic()
        dt = now - last
        last = now
        period = (now - t0) / args.period_s
        for v in fleet:
            while True:
                m = v.conn.recv_match(blocking=False)
                if m is None:
                    break
                kind = m.get_type()
                if kind == "SET_POSITION_TARGET_LOCAL_NED" and m.target_system == v.sysid:
                    v.setpoints += 1
                    if not v.commandable:
                        v.setpoints_not_commandable += 1
                        # More than one heartbeat interval after the switch the bridge knew.
                        if now - v.left_at > 1.0:
                            v.setpoints_not_commandable_after_heartbeat += 1
                        continue
                    v.vn, v.ve = m.vx, m.vy
                    v.last_setpoint = now
                elif kind == "COMMAND_LONG" and m.target_system == v.sysid:
                    v.commands += 1
                    if m.command in (mav.MAV_CMD_NAV_LAND, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH):
                        v.landing = True
            if v.sysid in leave and v.commandable and period >= leave[v.sysid]:
                v.commandable = False
                v.left_at = now
                heartbeat(v)
            if v.sysid in dropout and period >= dropout[v.sysid]:
                v.silent = True
            flying = v.commandable and not v.landing and now - v.last_setpoint <= OFFBOARD_LOSS_S
            vn, ve = (v.vn, v.ve) if flying else (0.0, 0.0)
            speed = math.hypot(vn, ve)
            if speed > v_max:
                vn, ve = vn * v_max / speed, ve * v_max / speed
            v.x += ve * dt * scale
            v.y += vn * dt * scale
        if now >= next_beat:
            next_beat += 1.0
            for v in fleet:
                heartbeat(v)
        if now >= next_report:
            next_report += report_every
            boot_ms = int((now - t0) * 1000) & 0xFFFFFFFF
            for v in fleet:
                ex = rng.gauss(0.0, args.noise_m) if args.noise_m > 0 else 0.0
                ey = rng.gauss(0.0, args.noise_m) if args.noise_m > 0 else 0.0
                lat, lon, _ = frame.to_wgs84(v.x + ex, v.y + ey, 50.0)
                send(v, mav.MAVLink_global_position_int_message(
                    boot_ms, int(round(lat * 1e7)), int(round(lon * 1e7)), 50000, 50000, 0, 0, 0, 0))
                lat, lon, _ = frame.to_wgs84(v.x, v.y, 50.0)
                send(v, mav.MAVLink_hil_state_quaternion_message(
                    int((now - t0) * 1e6), [1, 0, 0, 0], 0, 0, 0, int(round(lat * 1e7)),
                    int(round(lon * 1e7)), 50000, 0, 0, 0, 0, 0, 0, 0, 0), droppable=False, truth=True)
        if now >= next_sample:
            next_sample += sample_every
            boot_ms = int((now - t0) * 1000) & 0xFFFFFFFF
            for v in fleet:
                value = field_value(sc["field"], v.x, v.y)
                if args.sensed_noise > 0:
                    value = max(0.0, value * (1.0 + rng.gauss(0.0, args.sensed_noise)))
                send(v, mav.MAVLink_named_value_float_message(boot_ms, b"sensed", value))
        time.sleep(0.002)

    print(json.dumps({
        "vehicles": len(fleet),
        "setpoints": sum(v.setpoints for v in fleet),
        "setpoints_not_commandable": sum(v.setpoints_not_commandable for v in fleet),
        "setpoints_not_commandable_after_heartbeat": sum(v.setpoints_not_commandable_after_heartbeat for v in fleet),
        "commands": sum(v.commands for v in fleet),
        "landing": sum(1 for v in fleet if v.landing),
        "final_positions": {f"v{v.sysid}": [round(v.x, 2), round(v.y, 2)] for v in fleet},
    }))


if __name__ == "__main__":
    sys.exit(main())
