"""ArduPilot Rover over MAVLink 2: a sans-IO codec (bytes in -> patrol events, intents -> bytes).

What it relies on from Rover (Rover/GCS_MAVLink_Rover.cpp, Rover/defines.h):
- targets are taken only in GUIDED (custom_mode 15) and silently dropped otherwise; no ack;
- SET_POSITION_TARGET_GLOBAL_INT with a position uses the position only (type_mask 0x0DFC: velocity,
  acceleration and yaw ignored); with the position ignored, a velocity alone is a heading-and-speed
  target and a yaw rate alone is a turn on the spot at speed 0 (only skid-steer rovers follow it); a
  velocity with a yaw rate is a speed and turn rate, backwards when vx < 0 (arcs and three-point turns
  for car-like rovers); every acceleration bit must be set or the target is refused with a STATUSTEXT;
- the steering is skid when a servo output has function 73 or 74 (throttle left / right; Rover's
  have_skid_steering), read by PARAM_REQUEST_READ of SERVO1..16_FUNCTION;
- obstacles come only as DISTANCE_SENSOR (rangefinders by instance, proximity sectors as ids 10-17);
- stream rates default low, so the messages the patrol needs are asked for with SET_MESSAGE_INTERVAL,
  again after a reboot (time_boot_ms going back for good, companion.adapters.boot_clock) and whenever
  they stop arriving while the heartbeat goes on;
- the autopilot is the first HEARTBEAT of a ground rover (MAV_TYPE_GROUND_ROVER) run by ArduPilot - with
  [vehicle] system_id, of that system only, so that on a network several rovers share it is this rover's;
  only its system and component ids are listened to afterwards, and every field is checked
  (companion.adapters.plausibility) before it becomes an event; the other members of a fleet are heard
  through companion.adapters.fleet_link;
- DO_SET_MODE is answered FAILED until the EKF has a position; newer firmware acks SET_MODE-style
  requests, mid-2025 builds do not, so the mode is always read back from HEARTBEAT.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from companion.adapters import COMPANION_COMPONENT_ID, STREAMS_US, LinkNote
from companion.adapters import mission_link
from companion.adapters.outbox import Outbox
from companion.adapters.autopilot_view import AutopilotView
from companion.adapters.fleet_link import FleetLink
from companion.adapters.mavlink_signing import SigningMAVLink, SigningSetup
from companion.config import FleetSpec, Mission
from companion.avoidance import Drive, Heading, StatusText, TurnOnSpot
from companion.patrol import (Arm, DistanceSensor, Heartbeat, Intent, NavStatus, ObstacleDistance, Position,
                              PositionTarget, RequestControl, RequestHold, SpeedLimit, SteeringReport)
from geo.enu import LocalFrame
from geo.angles import enu_yaw_from_ned, ned_yaw_from_enu

GUIDED = 15
HOLD = 4
MODE_NAMES = {0: "MANUAL", 1: "ACRO", 3: "STEERING", 4: "HOLD", 5: "LOITER", 6: "FOLLOW", 7: "SIMPLE",
              8: "DOCK", 9: "CIRCLE", 10: "AUTO", 11: "RTL", 12: "SMART_RTL", 15: "GUIDED", 16: "INITIALISING"}

# Rover's type_mask bits (Rover/defines.h): position x|y, velocity x|y, acceleration, yaw, yaw rate.
MASK_POSITION_ONLY = 0x0DFC
MASK_TURN_RATE_ONLY = 0x07 | 0x38 | 0x1C0 | 0x400  # position, velocity, acceleration and yaw ignored
MASK_VELOCITY_ONLY = 0x07 | 0x20 | 0x1C0 | 0x400 | 0x800  # heading and speed from (vx, vy)
MASK_SPEED_TURN_RATE = 0x07 | 0x20 | 0x1C0 | 0x400  # speed |(vx, vy)|, reversing when vx < 0, and a yaw rate
SERVO_FUNCTION_PARAMS = tuple(f"SERVO{i}_FUNCTION" for i in range(1, 17))
SKID_FUNCTIONS = (73, 74)  # ThrottleLeft, ThrottleRight
STEERING_RETRY_S = 5.0  # unanswered SERVOn_FUNCTION reads are asked again this often ...
STEERING_SETTLE_S = 15.0  # ... and this long after the first answer, the outputs heard decide

STREAM_CHECK_S = 3.0  # position silent this long while heartbeats arrive: ask for the streams again

# What Rover does if this daemon stops, read at start and logged as one `failsafe` line. Rover has no
# GUID_TIMEOUT (Copter's): a position target is driven to and held, turn and heading targets stop after a
# fixed 3 s (Rover/mode_guided.cpp); its GCS failsafe counts the heartbeats of the ground station
# (MAV_GCS_SYSID) only, never this daemon's, and acts by FS_ACTION (Rover/Rover.cpp, failsafe.cpp).
FAILSAFE_PARAMS = ("FS_GCS_ENABLE", "FS_GCS_TIMEOUT", "FS_ACTION", "FS_TIMEOUT")
FS_ACTIONS = {0: "nothing", 1: "RTL", 2: "Hold", 3: "SmartRTL or RTL", 4: "SmartRTL or Hold", 5: "Terminate",
              6: "Loiter or Hold"}
GUIDED_TARGET_TIMEOUT_S = 3.0
# Rover's own simple avoidance (AC_Avoid) with a proximity sensor changes every GUIDED speed demand: it backs
# the rover away from anything within AVOID_MARGIN (2 m) and stops it short of what lies ahead
# (libraries/AC_Avoidance/AC_Avoid.cpp, from Mode::calc_throttle and AR_PosControl), so that the daemon's own
# turns never finish (on SITL's 360 degree lidar a skid-steer shuttled on one heading for good). Read at
# start; a warning names the parameter to change.
AVOIDANCE_PARAMS = ("AVOID_ENABLE", "PRX1_TYPE")
# A car steers by Rover's turn-rate controller, whose feed-forward (ATC_STR_RAT_FF) gives the lock a turn rate
# needs at about cruise speed: at the avoidance's 0.4 m/s SITL's car turned 6 deg/s for 15 asked, a 3.8 m
# circle for a 1.5 m one (docs/real-autopilots.md). So a car's turn is asked as the turn rate of the same
# circle at this speed: the lock comes out right whatever the speed.
CAR_TURN_REFERENCE_M_S = 1.0
AVOID_USE_PROXIMITY = 2  # AVOID_ENABLE's bit for proximity sensors (AC_Avoid.h)


class ArduPilotCodec(AutopilotView, Outbox):
    """Decode the autopilot's messages into patrol events; encode intents for it. No I/O, no clock."""

    def __init__(self, frame: LocalFrame, source_system: int = 1, signing: SigningSetup | None = None,
                 autopilot_system_id: int | None = None, fleet: FleetSpec | None = None,
                 poi_names: tuple[str, ...] = ()):
        """fleet: the mission's [fleet], whose other members are heard (needs autopilot_system_id, this
        rover's, and the mission's POI names, which intents refer to by index)."""
        AutopilotView.__init__(self)
        Outbox.__init__(self)
        if fleet is not None and autopilot_system_id is None:
            raise ValueError("a fleet member's codec needs its autopilot's system id")
        self.frame = frame
        self.autopilot_system_id = autopilot_system_id  # None: the first ArduPilot ground rover heard
        self.fleet = None if fleet is None else FleetLink(frame, autopilot_system_id, fleet.system_ids, poi_names,
                                                          self.guard)
        self.mav = SigningMAVLink(file=None, srcSystem=source_system, srcComponent=COMPANION_COMPONENT_ID,
                                  signing=signing)
        self.mav.robust_parsing = True
        self.target_system: int | None = None
        self.target_component = 1
        self.autopilot_frames = 0  # frames decoded as the autopilot's (signed, when signing is required)
        self._last_position_s = -math.inf
        self._last_request_s = -math.inf
        self._servo_functions: dict[str, int] = {}
        self._steering_asked_s = -math.inf
        self._first_servo_s: float | None = None
        self._steering_known = False
        self._skid = False  # until the servo functions say otherwise, a car (as the patrol assumes)
        self._failsafe: dict[str, float] = {}
        self._failsafe_asked_s = -math.inf
        self._first_failsafe_s: float | None = None
        self._failsafe_logged = False
        self._avoidance: dict[str, float] = {}

    @classmethod
    def for_mission(cls, mission: Mission, signing: SigningSetup | None = None) -> "ArduPilotCodec":
        """The codec for a mission's rover: its autopilot by [vehicle] system_id if given, its fleet if any."""
        return cls(mission.frame, signing=signing, autopilot_system_id=mission.vehicle.system_id,
                   fleet=mission.fleet, poi_names=tuple(p.name for p in mission.pois))

    # -- inbound ------------------------------------------------------------------------------------

    def receive(self, data: bytes, now_s: float) -> list:
        events: list = []
        for msg in self.mav.parse_buffer(data) or ():
            events.extend(self._decode(msg, now_s))
        return events

    def _from_autopilot(self, msg) -> bool:
        return msg.get_srcSystem() == self.target_system and msg.get_srcComponent() == self.target_component

    def _decode(self, msg, now_s: float) -> list:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return []
        if self.target_system is None or not self._from_autopilot(msg):
            if self.fleet is not None and msg.get_srcSystem() != self.autopilot_system_id:
                return self.fleet.decode(msg, now_s)
            return self._heartbeat(msg, now_s) if kind == "HEARTBEAT" else []
        if kind == "HEARTBEAT":
            return self._heartbeat(msg, now_s)
        self.autopilot_frames += 1
        events, believed = self._check_boot(msg.get_type(), getattr(msg, "time_boot_ms", None), now_s)
        if not believed:
            return events
        problem = self._problem(kind, msg)
        if problem:
            return events + self.guard.drop(now_s, problem)
        if kind == "GLOBAL_POSITION_INT":
            if msg.lat == 0 and msg.lon == 0:
                return events  # no EKF position yet
            east, north, _ = self.frame.to_enu(msg.lat * 1e-7, msg.lon * 1e-7)
            rejected = self.guard.reject_position(now_s, float(east), float(north))
            if rejected is not None:
                return events + rejected
            self._last_position_s = now_s
            self._track.position(msg.time_boot_ms, float(east), float(north), msg.vy / 100.0, msg.vx / 100.0)
            if self._yaw_ned_rad is not None:
                yaw_ned = self._yaw_ned_rad
            elif msg.hdg != 65535:
                yaw_ned = math.radians(msg.hdg / 100.0)
            else:
                return events
            speed = math.hypot(msg.vx, msg.vy) / 100.0
            events.append(Position(now_s, float(east), float(north), enu_yaw_from_ned(yaw_ned), speed))
        elif kind == "ATTITUDE":
            self._yaw_ned_rad = msg.yaw
            self._track.attitude(msg.time_boot_ms, msg.yaw, msg.yawspeed)
        elif kind == "GPS_RAW_INT":
            self._fix_ok = msg.fix_type >= 3
            events.append(NavStatus(now_s, self._fix_ok, self._origin_known))
        elif kind == "GPS_GLOBAL_ORIGIN":
            if not self._origin_known:
                self._origin_known = True
                events.append(NavStatus(now_s, self._fix_ok, True))
        elif kind == "DISTANCE_SENSOR":
            events.append(DistanceSensor(now_s, msg.id, msg.orientation, msg.current_distance, msg.min_distance,
                                         msg.max_distance, msg.horizontal_fov, self._track.at(msg.time_boot_ms)))
        elif kind == "OBSTACLE_DISTANCE":
            events.append(ObstacleDistance(now_s, tuple(msg.distances), msg.increment, msg.increment_f,
                                           msg.angle_offset, msg.min_distance, msg.max_distance, msg.frame,
                                           self._track.at_usec(msg.time_usec)))
        elif kind == "PARAM_VALUE":
            events.extend(self._param(msg, now_s))
            events.extend(self._servo_function(msg, now_s))
        elif kind == "COMMAND_ACK":
            if msg.command != mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL or msg.result != mavlink2.MAV_RESULT_ACCEPTED:
                events.append(LinkNote(now_s, "ack", f"command {msg.command} result {msg.result}"))
        elif kind == "STATUSTEXT":
            events.append(LinkNote(now_s, "autopilot", msg.text))
        elif kind in mission_link.MISSION_MESSAGES:
            record = mission_link.decode(kind, msg.to_dict())
            if record is not None:
                events.append(record)
        return events

    def _problem(self, kind: str, msg) -> str | None:
        g = self.guard
        if kind == "GLOBAL_POSITION_INT":
            return g.latlon_problem(msg.lat * 1e-7, msg.lon * 1e-7) or g.speed_problem(msg.vx, msg.vy) or \
                (None if msg.hdg == 65535 or msg.hdg < 36000 else "heading beyond a full turn")
        if kind == "ATTITUDE":
            return g.yaw_problem(msg.yaw)
        if kind == "GPS_GLOBAL_ORIGIN":
            return g.latlon_problem(msg.latitude * 1e-7, msg.longitude * 1e-7)
        if kind == "DISTANCE_SENSOR":
            return g.distance_sensor_problem(msg.current_distance, msg.min_distance, msg.max_distance,
                                             msg.horizontal_fov)
        if kind == "OBSTACLE_DISTANCE":
            return g.obstacle_distance_problem(msg.distances, msg.increment, msg.increment_f, msg.angle_offset,
                                               msg.min_distance, msg.max_distance, msg.frame)
        return None

    def _servo_function(self, msg, now_s: float) -> list:
        name = msg.param_id
        if self._steering_known or name not in SERVO_FUNCTION_PARAMS:
            return []
        self._servo_functions[name] = int(round(msg.param_value))
        if self._first_servo_s is None:
            self._first_servo_s = now_s
        return self._decide_steering(now_s)

    def _decide_steering(self, now_s: float) -> list:
        skid = [f"{n}={v}" for n, v in self._servo_functions.items() if v in SKID_FUNCTIONS]
        settled = len(self._servo_functions) == len(SERVO_FUNCTION_PARAMS) or (
            self._first_servo_s is not None and now_s - self._first_servo_s >= STEERING_SETTLE_S)
        if not skid and not settled:
            return []
        self._steering_known = True
        self._skid = bool(skid)
        if skid:
            return [SteeringReport(now_s, "skid", ", ".join(skid))]
        return [SteeringReport(now_s, "ackermann", f"no throttle left/right among {len(self._servo_functions)} "
                                                   f"SERVOn_FUNCTION")]

    def _ask_steering(self, now_s: float) -> list:
        """Ask (again) for the servo functions not yet heard; decide once enough time has passed."""
        if self._steering_known or now_s - self._steering_asked_s < STEERING_RETRY_S:
            return []
        self._steering_asked_s = now_s
        for name in SERVO_FUNCTION_PARAMS:
            if name not in self._servo_functions:
                self._send(self.mav.param_request_read_encode(self.target_system, self.target_component,
                                                              name.encode(), -1))
        return self._decide_steering(now_s)

    def _heartbeat(self, msg, now_s: float) -> list:
        rover = msg.type == mavlink2.MAV_TYPE_GROUND_ROVER and msg.autopilot == mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA
        if self.target_system is None:
            if not rover or self.autopilot_system_id not in (None, msg.get_srcSystem()):
                return []  # a ground station, another companion, a camera, a vehicle we do not drive ...
            self.target_system = msg.get_srcSystem()
            self.target_component = msg.get_srcComponent()
            self.mav.srcSystem = self.target_system  # a companion shares its vehicle's system id
            self.request_streams(now_s)
        elif not self._from_autopilot(msg):
            return []
        elif not rover:
            return self.guard.drop(now_s, f"HEARTBEAT from the autopilot's ids as type {msg.type} autopilot "
                                          f"{msg.autopilot}")
        elif now_s - self._last_position_s > STREAM_CHECK_S and now_s - self._last_request_s > STREAM_CHECK_S:
            self.request_streams(now_s)
        self.autopilot_frames += 1
        armed = bool(msg.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED)
        mode = MODE_NAMES.get(msg.custom_mode, str(msg.custom_mode))
        return [Heartbeat(now_s, msg.custom_mode == GUIDED, mode, armed), *self._ask_failsafe(now_s),
                *self._ask_steering(now_s)]

    def _ask_failsafe(self, now_s: float) -> list:
        """Ask (again) for the failsafe parameters not yet heard; log once all are, or what was heard once
        enough time has passed (a firmware without one of them)."""
        if self._failsafe_logged or now_s - self._failsafe_asked_s < STEERING_RETRY_S:
            return []
        self._failsafe_asked_s = now_s
        for name in FAILSAFE_PARAMS + AVOIDANCE_PARAMS:
            if name not in self._failsafe and name not in self._avoidance:
                self._send(self.mav.param_request_read_encode(self.target_system, self.target_component,
                                                              name.encode(), -1))
        return self._failsafe_note(now_s)

    def _param(self, msg, now_s: float) -> list:
        if not math.isfinite(msg.param_value):
            return []
        if msg.param_id in AVOIDANCE_PARAMS:
            return self._avoidance_note(msg.param_id, msg.param_value, now_s)
        if self._failsafe_logged or msg.param_id not in FAILSAFE_PARAMS:
            return []
        self._failsafe[msg.param_id] = msg.param_value
        if self._first_failsafe_s is None:
            self._first_failsafe_s = now_s
        return self._failsafe_note(now_s)

    def _failsafe_note(self, now_s: float) -> list:
        settled = len(self._failsafe) == len(FAILSAFE_PARAMS) or (
            self._first_failsafe_s is not None and now_s - self._first_failsafe_s >= STEERING_SETTLE_S)
        if not settled:
            return []
        self._failsafe_logged = True
        fs = self._failsafe
        parts = []
        if "FS_GCS_ENABLE" in fs:
            on = int(fs["FS_GCS_ENABLE"]) != 0
            parts.append(f"FS_GCS_ENABLE = {fs['FS_GCS_ENABLE']:g} ({'on' if on else 'off'}: the GCS failsafe "
                         f"counts the ground station's heartbeats, not this daemon's)")
        if "FS_GCS_TIMEOUT" in fs:
            parts.append(f"FS_GCS_TIMEOUT = {fs['FS_GCS_TIMEOUT']:g} s")
        if "FS_ACTION" in fs:
            action = FS_ACTIONS.get(int(fs["FS_ACTION"]), "unknown")
            parts.append(f"FS_ACTION = {fs['FS_ACTION']:g} ({action})")
        if "FS_TIMEOUT" in fs:
            parts.append(f"FS_TIMEOUT = {fs['FS_TIMEOUT']:g} s")
        missing = [n for n in FAILSAFE_PARAMS if n not in fs]
        if missing:
            parts.append(f"not reported: {', '.join(missing)}")
        return [LinkNote(now_s, "failsafe", f"if this daemon stops, Rover drives on to the last position target "
                                            f"and stops there in GUIDED (position targets never time out; "
                                            f"turns and headings stop after {GUIDED_TARGET_TIMEOUT_S:g} s); "
                                            + "; ".join(parts))]

    def _avoidance_note(self, name: str, value: float, now_s: float) -> list:
        """A warning, once both are heard, when the autopilot's own proximity avoidance is on."""
        if len(self._avoidance) == len(AVOIDANCE_PARAMS):
            return []
        self._avoidance[name] = value
        if len(self._avoidance) < len(AVOIDANCE_PARAMS):
            return []
        enable, sensor = int(self._avoidance["AVOID_ENABLE"]), int(self._avoidance["PRX1_TYPE"])
        if not enable & AVOID_USE_PROXIMITY or sensor == 0:
            return []
        return [LinkNote(now_s, "autopilot_avoidance",
                         f"AVOID_ENABLE = {enable} uses the proximity sensor (PRX1_TYPE = {sensor}): Rover's own "
                         f"avoidance backs the rover away from anything within AVOID_MARGIN and stops it short "
                         f"of what lies ahead, overriding this daemon's turns; set AVOID_ENABLE = "
                         f"{enable & ~AVOID_USE_PROXIMITY} (keeps the rest)")]

    def _request_streams_again(self, now_s: float) -> None:
        self.request_streams(now_s)

    def input_report(self) -> dict[str, int]:
        """Input dropped so far, by rule (for the run's summary)."""
        report = dict(self.guard.dropped)
        if self.mav.rejected:
            report["unsigned or wrongly signed"] = self.mav.rejected
        return report

    # -- outbound -----------------------------------------------------------------------------------

    def announce(self, mission_digest: int, cell: tuple[str, str]) -> None:
        """Queue this daemon's fleet intent for every other member (companion.adapters.fleet_link)."""
        if self.fleet is None or self.target_system is None:
            return
        for msg in self.fleet.intent_messages(self.mav, mission_digest, cell):
            self._send(msg)

    def request_streams(self, now_s: float) -> None:
        self._last_request_s = now_s
        for msg_id, interval_us in STREAMS_US.items():
            self._command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval_us)

    def send_mission(self, record) -> None:
        """Queue one mission-protocol request (companion.mission_download) for the autopilot."""
        if self.target_system is None:
            return
        name, fields = mission_link.encode(record, self.target_system, self.target_component)
        self._send(getattr(self.mav, f"{name.lower()}_encode")(**fields))

    def request_mission_current(self) -> None:
        """MISSION_CURRENT, which announces a changed plan, at 1 Hz."""
        if self.target_system is None:
            return
        self._command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, mission_link.MISSION_CURRENT,
                      mission_link.MISSION_CURRENT_INTERVAL_US)

    def _command(self, command: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self._send(self.mav.command_long_encode(self.target_system, self.target_component, command, 0, *p))

    def execute(self, intent: Intent, time_boot_ms: int = 0) -> None:
        """Queue the MAVLink for one intent (take_output() collects it)."""
        if self.target_system is None:
            return
        match intent:
            case PositionTarget():
                lat, lon, _ = self.frame.to_geodetic(intent.east_m, intent.north_m)
                self._target(MASK_POSITION_ONLY, time_boot_ms, round(lat * 1e7), round(lon * 1e7),
                             vx=intent.vel_north_m_s, vy=intent.vel_east_m_s, yaw=ned_yaw_from_enu(intent.yaw_rad))
            case TurnOnSpot():
                # NED yaw rate is clockwise-positive: a left turn (ENU positive) is negative here.
                self._target(MASK_TURN_RATE_ONLY, time_boot_ms, yaw_rate=-intent.yaw_rate_rad_s)
            case Heading():
                self._target(MASK_VELOCITY_ONLY, time_boot_ms, vx=intent.speed_m_s * math.sin(intent.yaw_rad),
                             vy=intent.speed_m_s * math.cos(intent.yaw_rad))
            case Drive():
                # Rover reads the direction from vx's sign alone (even in a global frame) and the speed from
                # the vector's length; the yaw rate is NED, clockwise-positive.
                rate = intent.yaw_rate_rad_s
                if not self._skid and intent.speed_m_s:
                    rate *= max(1.0, CAR_TURN_REFERENCE_M_S / abs(intent.speed_m_s))
                self._target(MASK_SPEED_TURN_RATE, time_boot_ms, vx=intent.speed_m_s, yaw_rate=-rate)
            case StatusText():
                self._send(self.mav.statustext_encode(intent.severity, intent.text[:50].encode()))
            case RequestControl():
                self._command(mavlink2.MAV_CMD_DO_SET_MODE, mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED)
            case RequestHold():
                self._command(mavlink2.MAV_CMD_DO_SET_MODE, mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, HOLD)
            case Arm():
                self._command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            case SpeedLimit():
                # Ground speed (param1 1), throttle unchanged (-1): GUIDED drives to position targets at it.
                self._command(mavlink2.MAV_CMD_DO_CHANGE_SPEED, 1, intent.speed_m_s, -1)

    def _target(self, type_mask: int, time_boot_ms: int, lat_int: int = 0, lon_int: int = 0, vx: float = 0.0,
                vy: float = 0.0, yaw: float = 0.0, yaw_rate: float = 0.0) -> None:
        self._send(self.mav.set_position_target_global_int_encode(
            time_boot_ms & 0xFFFFFFFF, self.target_system, self.target_component,
            mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, type_mask, lat_int, lon_int, 0.0, vx, vy, 0.0, 0.0, 0.0, 0.0,
            yaw, yaw_rate))


