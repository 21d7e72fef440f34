"""What differs between ArduPilot Rover and PX4: identity, modes, setpoint rules, parameters, stream
defaults and how range sensors are reported. Everything shared lives in rover.py.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from .sensors import PROXIMITY_RAYS, RangeReadings
from .simple_avoidance import AVOID_USE_PROXIMITY, adjusted_speed
from .vehicle import NavParams
from geo.angles import enu_yaw_from_ned, wrap_pi

if TYPE_CHECKING:
    from .rover import MockRover

M = mavlink2
ACCEPTED, TEMP_REJECTED, DENIED, UNSUPPORTED, FAILED = (
    M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_TEMPORARILY_REJECTED, M.MAV_RESULT_DENIED,
    M.MAV_RESULT_UNSUPPORTED, M.MAV_RESULT_FAILED,
)
# POSITION_TARGET_TYPEMASK bits as Rover/defines.h groups them: a rover only looks at x and y.
POS_IGNORE = 0x003
VEL_IGNORE = 0x018
ACC_IGNORE = 0x0C0
YAW_IGNORE = 0x400
YAW_RATE_IGNORE = 0x800
GLOBAL_FRAMES = frozenset({
    M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
})
INT_TYPES = frozenset({M.MAV_PARAM_TYPE_UINT8, M.MAV_PARAM_TYPE_INT8, M.MAV_PARAM_TYPE_UINT16,
                       M.MAV_PARAM_TYPE_INT16, M.MAV_PARAM_TYPE_UINT32, M.MAV_PARAM_TYPE_INT32})


@dataclass(frozen=True)
class Param:
    name: str
    default: float
    type: int = M.MAV_PARAM_TYPE_REAL32




class Personality:
    name = ""
    autopilot = 0
    mav_type = M.MAV_TYPE_GROUND_ROVER
    set_mode_ack_command = M.MAVLINK_MSG_ID_SET_MODE
    params: tuple[Param, ...] = ()
    default_rates_hz: dict[str, float] = {}
    range_streams: tuple[str, ...] = ()
    # ArduPilot's GCS_MAVLINK::send_distance_sensor leaves horizontal_fov 0; PX4 sends the sensor's h_fov.
    sends_rangefinder_fov = False
    capabilities = 0
    flight_sw_version = 0
    result_unknown_message = FAILED
    # Whether guidance to a position target also follows the target's own motion. ArduPilot ignores the
    # velocity of a target with a position (GCS_MAVLink_Rover.cpp) and chases the point; PX4 Offboard
    # takes the daemon's velocity feed-forward.
    position_feed_forward = True
    heading_p_1_s = 3.0  # heading error -> turn rate demand
    # The car and range sensors of the autopilot's own simulator, for the RoverConfig fields left None: the
    # car tuned so that the mock's cross-track error on the setpoint paths of real SITL runs matches what
    # those runs measured (bench/bench_mock_tracking.py).
    simulator: dict[str, float] = {}
    # PX4 answers DO_SET_MODE with COMMAND_ACK ACCEPTED at once, then again with the real result.
    acks_mode_command_first = False

    def boot_mode(self) -> str:
        raise NotImplementedError

    def default_mode(self) -> str:
        raise NotImplementedError

    # -- parameters ---------------------------------------------------------------------------------
    def encode_param(self, value: float, param_type: int) -> float:
        return float(value)

    def decode_param(self, wire_value: float, param_type: int) -> float:
        return float(wire_value)

    def sensor_params(self, sensors: str | None) -> dict[str, float]:
        """Parameters that say which range sensors a layout has."""
        return {}

    def avoid(self, rover: "MockRover", speed_m_s: float) -> float:
        """The speed demand once the autopilot's own obstacle avoidance has changed it."""
        return speed_m_s


class ArduPilotRover(Personality):
    """ArduPilot Rover 4.x as seen from MAVLink (Rover/GCS_Mavlink.cpp, mode_guided.cpp, GCS_Common.cpp)."""

    name = "ardupilot"
    autopilot = M.MAV_AUTOPILOT_ARDUPILOTMEGA
    position_feed_forward = False
    # SITL's rover takes curves late and settles slowly: 0.15 m median, 0.65 m p95 cross-track at 1 m/s.
    heading_p_1_s = 0.7
    # SITL's rover (car and skid alike) answers a speed step after about 0.3 s and reaches 1 m/s, or stops
    # from it, about 1.5 s after the command; it starts turning within 0.2 s (bench/bench_mock_response.py).
    # Its forward rangefinder is one ray along the nose (SIM::measure_distance_at_angle_bf), RNGFND1_MAX 10.
    # Its car steers through Rover's turn-rate controller (AR_AttitudeControl::get_steering_out_rate, SITL's
    # rover.parm ATC_STR_RAT_FF 0.75, P and I at their 0.2 defaults): the feed-forward gives the lock a turn
    # rate needs at about 1 m/s, so at the avoidance's 0.4 m/s the car turns much wider than it is asked.
    simulator = {"wheelbase_m": 0.5, "steer_max_rad": 0.6, "steer_lag_s": 0.3, "steer_slew_rad_s": 1.0,
                 "accel_max_m_s2": 1.0, "decel_max_m_s2": 1.0, "response_delay_s": 0.35,
                 "rangefinder_fov_deg": 0.0, "rangefinder_max_m": 10.0,
                 "steer_rate_ff": 0.75, "steer_rate_p": 0.2, "steer_rate_i": 0.2, "steer_rate_imax": 1.0}
    modes = {0: "MANUAL", 1: "ACRO", 3: "STEERING", 4: "HOLD", 5: "LOITER", 6: "FOLLOW", 7: "SIMPLE",
             10: "AUTO", 11: "RTL", 12: "SMART_RTL", 15: "GUIDED", 16: "INITIALISING"}
    numbers = {v: k for k, v in modes.items()}
    manual_modes = frozenset({"MANUAL", "ACRO", "STEERING"})
    autopilot_modes = frozenset({"AUTO", "GUIDED", "RTL", "SMART_RTL", "LOITER", "FOLLOW"})
    position_modes = frozenset({"AUTO", "GUIDED", "RTL", "SMART_RTL", "LOITER", "FOLLOW"})
    # Names and defaults as real Rover SITL (2025-07 master) lists them, which has no GUID_TIMEOUT (Copter's):
    # GUIDED's turn and heading targets stop after a fixed 3 s (GUIDED_TARGET_TIMEOUT_S below).
    params = (
        Param("MAV_SYSID", 1, M.MAV_PARAM_TYPE_INT16),
        Param("FRAME_CLASS", 1, M.MAV_PARAM_TYPE_INT8),
        Param("SERVO1_FUNCTION", 73, M.MAV_PARAM_TYPE_INT16),
        Param("SERVO2_FUNCTION", 0, M.MAV_PARAM_TYPE_INT16),
        Param("SERVO3_FUNCTION", 74, M.MAV_PARAM_TYPE_INT16),
        Param("SERVO4_FUNCTION", 0, M.MAV_PARAM_TYPE_INT16),
        Param("INITIAL_MODE", 0, M.MAV_PARAM_TYPE_INT8),
        Param("GUID_OPTIONS", 0, M.MAV_PARAM_TYPE_INT32),
        Param("CRUISE_SPEED", 5.0),  # SITL's rover.parm (the firmware's own default is 2)
        Param("CRUISE_THROTTLE", 50, M.MAV_PARAM_TYPE_INT8),
        Param("WP_SPEED", 5.0),  # SITL's rover.parm (the firmware's own default is 0: use CRUISE_SPEED)
        Param("WP_RADIUS", 2.0),
        Param("WP_PIVOT_ANGLE", 60, M.MAV_PARAM_TYPE_INT16),
        Param("WP_PIVOT_RATE", 60, M.MAV_PARAM_TYPE_INT16),
        Param("ATC_TURN_MAX_G", 0.6),
        Param("FS_EKF_ACTION", 1, M.MAV_PARAM_TYPE_INT8),
        Param("FS_ACTION", 2, M.MAV_PARAM_TYPE_INT8),  # Hold
        Param("FS_TIMEOUT", 1.5),
        Param("FS_GCS_ENABLE", 0, M.MAV_PARAM_TYPE_INT8),
        Param("FS_GCS_TIMEOUT", 5.0),
        Param("ARMING_CHECK", 1, M.MAV_PARAM_TYPE_INT32),
        Param("RNGFND1_TYPE", 100, M.MAV_PARAM_TYPE_INT8),
        Param("RNGFND1_ORIENT", 0, M.MAV_PARAM_TYPE_INT8),
        Param("RNGFND1_MIN", 0.2),
        Param("RNGFND1_MAX", 12.0),
        Param("PRX1_TYPE", 10, M.MAV_PARAM_TYPE_INT8),
        # AC_Avoid: the firmware's defaults, fence and proximity (simple_avoidance.py).
        Param("AVOID_ENABLE", 3, M.MAV_PARAM_TYPE_INT8),
        Param("AVOID_MARGIN", 2.0),
        Param("AVOID_BACKUP_SPD", 0.75),
        Param("AVOID_BACKUP_DZ", 0.1),
    )
    # SRn_* defaults are 1 Hz for every group (Rover/GCS_Mavlink.cpp); DISTANCE_SENSOR is in EXTRA3.
    default_rates_hz = {
        "SYS_STATUS": 1.0, "GPS_RAW_INT": 1.0, "POSITION_TARGET_GLOBAL_INT": 1.0,
        "GLOBAL_POSITION_INT": 1.0, "LOCAL_POSITION_NED": 1.0, "ATTITUDE": 1.0, "VFR_HUD": 1.0,
        "SYSTEM_TIME": 1.0, "BATTERY_STATUS": 1.0, "DISTANCE_SENSOR": 1.0, "MISSION_CURRENT": 1.0,
    }
    range_streams = ("DISTANCE_SENSOR",)
    capabilities = (M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                    | M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                    | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE | M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
                    | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST)
    flight_sw_version = (4 << 24) | (6 << 16) | (0 << 8) | M.FIRMWARE_VERSION_TYPE_OFFICIAL
    BOOT_INIT_S = 1.0  # INITIALISING until the scheduler is up
    GUIDED_TARGET_TIMEOUT_S = 3.0  # Rover/mode_guided.cpp: turn-rate and heading targets stop after 3 s
    FORCE_REBOOT = 20190226  # PREFLIGHT_REBOOT_SHUTDOWN's param6 that lets a reboot through while armed

    def __init__(self, rover: "MockRover"):
        self.rover = rover

    def boot_mode(self) -> str:
        return "INITIALISING"

    def default_mode(self) -> str:
        return self.modes.get(int(self.rover.params["INITIAL_MODE"]), "MANUAL")

    def reset(self):
        pass

    # -- HEARTBEAT ------------------------------------------------------------------------------------
    def heartbeat(self, rover: "MockRover") -> tuple[int, int, int]:
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if rover.mode in self.manual_modes:
            base |= M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if rover.mode in self.autopilot_modes:
            base |= M.MAV_MODE_FLAG_GUIDED_ENABLED
        if rover.mode != "INITIALISING" and rover.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        if rover.mode == "INITIALISING":
            status = M.MAV_STATE_CALIBRATING
        elif rover.ekf_failsafe:
            status = M.MAV_STATE_CRITICAL
        elif rover.mode == "HOLD":
            status = M.MAV_STATE_STANDBY
        else:
            status = M.MAV_STATE_ACTIVE
        return base, self.numbers[rover.mode], status

    def custom_mode_of(self, name: str) -> int:
        return self.numbers[name]

    def mode_from_command(self, base_mode: float, custom: float, sub: float) -> str | None:
        return self.modes.get(int(custom))

    # -- modes ------------------------------------------------------------------------------------------
    def enter_mode(self, rover: "MockRover", name: str) -> tuple[bool, str | None]:
        """(accepted, STATUSTEXT on refusal); on success also sets up the mode's guidance."""
        if name == "INITIALISING":
            return False, None
        if name in self.position_modes and not rover.ekf_position_ok:
            return False, f"Mode change to {name} failed: requires position"
        if name == "AUTO":
            return False, "No Mission. Can't set AUTO."
        if name == "FOLLOW":
            return False, "Mode change to FOLLOW failed: no target"
        if name in ("RTL", "SMART_RTL"):
            home = rover.home_enu
            rover.guided.set_position(home[0], home[1], rover.now_s, notify=False)
        elif name == "LOITER":
            rover.guided.set_position(rover.state.east_m, rover.state.north_m, rover.now_s, notify=False)
        else:
            rover.guided.stop()
        return True, None

    def can_arm(self, rover: "MockRover") -> str | None:
        """None when arming is allowed, else the PreArm STATUSTEXT."""
        if int(rover.params.get("ARMING_CHECK", 1)) == 0:
            return None
        if not rover.gps_fix:
            return "PreArm: GPS 1: Bad fix"
        if not rover.ekf_position_ok:
            return "PreArm: AHRS: waiting for home"
        return None

    def speed_max(self, rover: "MockRover") -> float:
        if rover.speed_limit_m_s is not None:
            return rover.speed_limit_m_s
        wp = float(rover.params.get("WP_SPEED", 0.0))
        return wp if wp > 0 else float(rover.params.get("CRUISE_SPEED", 2.0))

    def nav_params(self, rover) -> NavParams:
        return NavParams(self.speed_max(rover), math.radians(float(rover.params["WP_PIVOT_ANGLE"])),
                         math.radians(float(rover.params["WP_PIVOT_RATE"])), heading_p_1_s=self.heading_p_1_s)

    # -- setpoints (GUIDED only, silently dropped otherwise) --------------------------------------------
    def handle_setpoint(self, rover: "MockRover", msg) -> None:
        kind = msg.get_type()
        if rover.mode != "GUIDED":
            return
        if kind == "SET_ATTITUDE_TARGET":
            self._attitude_target(rover, msg)
            return
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            if not rover.ekf_origin_set:
                return
            if msg.coordinate_frame not in (M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_LOCAL_OFFSET_NED,
                                            M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_OFFSET_NED):
                return
        elif msg.coordinate_frame not in GLOBAL_FRAMES:
            return
        mask = msg.type_mask
        if mask & ACC_IGNORE != ACC_IGNORE:
            rover.statustext(M.MAV_SEVERITY_WARNING, "Guided: acceleration targets not supported, ignored")
            return
        body = kind == "SET_POSITION_TARGET_LOCAL_NED" and msg.coordinate_frame in (
            M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_OFFSET_NED)
        if not mask & POS_IGNORE:
            self._position_target(rover, msg, body)
        else:
            self._velocity_yaw_target(rover, msg, body)

    @staticmethod
    def _position_target(rover: "MockRover", msg, body: bool) -> None:
        """A position (with or without the rest): Rover drives to it and ignores the velocity."""
        s = rover.state
        if msg.get_type() == "SET_POSITION_TARGET_GLOBAL_INT":
            if (msg.lat_int == 0 and msg.lon_int == 0) or abs(msg.lat_int) > 900_000_000 \
                    or abs(msg.lon_int) > 1_800_000_000:
                return  # Rover's check_latlng
            e, n, _ = rover.frame.to_enu(msg.lat_int * 1e-7, msg.lon_int * 1e-7)
        elif msg.coordinate_frame == M.MAV_FRAME_LOCAL_NED:
            e, n = msg.y, msg.x  # offset from the EKF origin, which is home here
        elif body:
            # Body frame: x forward, y right, rotated by the current heading into north/east.
            yaw_ned = math.pi / 2 - s.yaw_rad
            n = s.north_m + msg.x * math.cos(yaw_ned) - msg.y * math.sin(yaw_ned)
            e = s.east_m + msg.x * math.sin(yaw_ned) + msg.y * math.cos(yaw_ned)
        else:
            e, n = s.east_m + msg.y, s.north_m + msg.x
        rover.guided.set_position(float(e), float(n), rover.now_s)

    def _velocity_yaw_target(self, rover: "MockRover", msg, body: bool) -> None:
        """Velocity, yaw and yaw rate without a position, in the combinations Rover's GUIDED takes."""
        mask = msg.type_mask
        vel_ignore = bool(mask & VEL_IGNORE)
        yaw_ignore, rate_ignore = bool(mask & YAW_IGNORE), bool(mask & YAW_RATE_IGNORE)
        s = rover.state
        speed = yaw_enu = 0.0
        if not vel_ignore:
            speed = min(math.hypot(msg.vx, msg.vy), self.speed_max(rover))
            # NED (vx north, vy east) -> ENU angle; a zero vector is atan2(0, 0) = heading north, as in Rover
            yaw_enu = math.atan2(msg.vx, msg.vy) if (msg.vx or msg.vy) else math.pi / 2
            if body:  # x forward, y right: clockwise of the current heading
                yaw_enu = wrap_pi(s.yaw_rad - math.atan2(msg.vy, msg.vx))
        if not yaw_ignore:
            yaw_enu = s.yaw_rad - msg.yaw if body else enu_yaw_from_ned(msg.yaw)
        direction = -1.0 if (not vel_ignore and (not yaw_ignore or not rate_ignore) and msg.vx < 0) else 1.0
        now = rover.now_s
        if not vel_ignore and yaw_ignore and rate_ignore:
            rover.guided.set_heading_speed(yaw_enu, direction * speed, now)
        elif not vel_ignore and yaw_ignore and not rate_ignore:
            rover.guided.set_turn_rate_speed(-msg.yaw_rate, direction * speed, now)
        elif not vel_ignore and not yaw_ignore and rate_ignore:
            rover.guided.set_heading_speed(yaw_enu, direction * speed, now)
        elif vel_ignore and not yaw_ignore and rate_ignore:
            rover.guided.set_heading_speed(yaw_enu, 0.0, now)
        elif vel_ignore and yaw_ignore and not rate_ignore:
            rover.guided.set_turn_rate_speed(-msg.yaw_rate, 0.0, now)

    def _attitude_target(self, rover, msg):
        if msg.type_mask & 0x40:  # ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE: thrust is the speed demand
            return
        speed = max(-1.0, min(1.0, msg.thrust)) * self.speed_max(rover)
        if msg.type_mask & 0x04:  # body yaw rate ignored: use the quaternion's heading
            w, x, y, z = msg.q
            yaw_ned = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
            rover.guided.set_heading_speed(enu_yaw_from_ned(yaw_ned), speed, rover.now_s)
        else:
            rover.guided.set_turn_rate_speed(-msg.body_yaw_rate, speed, rover.now_s)

    def update(self, rover: "MockRover") -> None:
        """Per-step rules: the 3 s timeout of velocity/heading targets, the EKF failsafe."""
        if rover.mode == "GUIDED" and rover.guided.expire_attitude(rover.now_s, self.GUIDED_TARGET_TIMEOUT_S):
            rover.statustext(M.MAV_SEVERITY_WARNING, "target not received last 3secs, stopping")
        if rover.mode in self.position_modes and rover.ekf_failsafe and int(rover.params["FS_EKF_ACTION"]) != 0:
            rover.statustext(M.MAV_SEVERITY_CRITICAL, "EKF failsafe")
            rover.change_mode("HOLD")

    def handles_reposition(self, via_command_int: bool) -> bool:
        return via_command_int  # Rover takes DO_REPOSITION only as COMMAND_INT

    def reposition(self, rover, lat_deg, lon_deg, speed_m_s, flags) -> int:
        change = int(flags) & M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
        if rover.mode != "GUIDED" and not change:
            return DENIED
        if lat_deg == 0 and lon_deg == 0:
            return DENIED
        if rover.mode != "GUIDED" and not rover.change_mode("GUIDED"):
            return FAILED
        if speed_m_s > 0:
            rover.params["WP_SPEED"] = float(speed_m_s)
        e, n, _ = rover.frame.to_enu(lat_deg, lon_deg)
        rover.guided.set_position(float(e), float(n), rover.now_s)
        return ACCEPTED

    def frame_params(self, frame: str) -> dict[str, float]:
        """Rover's skid defaults are throttle left/right on outputs 1 and 3; a car steers on 1, drives on 3.
        SITL's rover-skid.parm also slows the skid-steer rover to 3 m/s."""
        return {"SERVO1_FUNCTION": 73.0, "SERVO3_FUNCTION": 74.0, "CRUISE_SPEED": 3.0, "WP_SPEED": 3.0} \
            if frame == "skid" else {"SERVO1_FUNCTION": 26.0, "SERVO3_FUNCTION": 70.0}  # GroundSteering, Throttle

    def sensor_params(self, sensors: str | None) -> dict[str, float]:
        """A layout without the 360 degree ring has no proximity sensor."""
        return {} if sensors in (None, "proximity") else {"PRX1_TYPE": 0.0}

    def avoid(self, rover: "MockRover", speed_m_s: float) -> float:
        """Rover's simple avoidance against the proximity sensor, in the modes that drive to targets."""
        p = rover.params
        ring = rover.range_sensors.latest_ring()
        if (rover.mode not in self.position_modes or not int(p["AVOID_ENABLE"]) & AVOID_USE_PROXIMITY
                or int(p["PRX1_TYPE"]) == 0 or ring is None or rover.range_sensors.dead["proximity"]):
            return speed_m_s
        sectors = RangeReadings(math.inf, ring).sectors_45_m()
        # Mode::calc_throttle: half the deceleration limit, which SITL's ATC_DECEL_MAX 0 leaves at ATC_ACCEL_MAX.
        return adjusted_speed(speed_m_s, rover.state.yaw_rad, sectors, p["AVOID_MARGIN"], p["AVOID_BACKUP_SPD"],
                              p["AVOID_BACKUP_DZ"], 0.5 * rover.config.decel_max_m_s2)

    def range_messages(self, rover: "MockRover", readings: RangeReadings, which: str) -> list:
        """Rangefinder as DISTANCE_SENSOR id 0; proximity as ids 10-17, orientation 0-7 (GCS_Common.cpp)."""
        c, t = rover.config, rover.time_boot_ms
        out = []
        sensors = rover.range_sensors
        if not sensors.dead["rangefinder"]:
            max_cm = int(c.rangefinder_max_m * 100)
            cur = readings.forward_m
            cur_cm = max_cm + 1 if not math.isfinite(cur) else int(cur * 100)
            out.append(M.MAVLink_distance_sensor_message(
                t, int(c.rangefinder_min_m * 100), max_cm, min(cur_cm, 65535), M.MAV_DISTANCE_SENSOR_LASER,
                0, M.MAV_SENSOR_ROTATION_NONE, 0, 0, 0, [0, 0, 0, 0], 0))
        if not sensors.dead["proximity"]:
            min_cm, max_cm = int(c.proximity_min_m * 100), int(c.proximity_max_m * 100)
            for i, d in enumerate(readings.sectors_45_m()):
                valid = math.isfinite(d)
                if valid:
                    rover.proximity_ever_valid |= 1 << i
                elif not rover.proximity_ever_valid & (1 << i):
                    continue  # ArduPilot never sends a sector that has never been valid
                out.append(M.MAVLink_distance_sensor_message(
                    t, min_cm, max_cm, int(d * 100) if valid else max_cm, M.MAV_DISTANCE_SENSOR_LASER,
                    10 + i, i, 0, 0, 0, [0, 0, 0, 0], 0))
        return out


class PX4Rover(Personality):
    """PX4 (v1.15/1.16 rover) as seen from MAVLink: commander's mode rules, mavlink_receiver's offboard."""

    name = "px4"
    autopilot = M.MAV_AUTOPILOT_PX4
    # SIH's Ackermann rover under PX4's pure pursuit is tight: 0.04 m median, 0.16 m p95.
    heading_p_1_s = 5.0
    simulator = {"wheelbase_m": 0.5, "steer_max_rad": 0.8, "steer_lag_s": 0.1, "steer_slew_rad_s": 3.0,
                 "accel_max_m_s2": 1.5, "decel_max_m_s2": 3.0, "response_delay_s": 0.0,
                 "rangefinder_fov_deg": 10.0, "rangefinder_max_m": 12.0}
    set_mode_ack_command = M.MAV_CMD_DO_SET_MODE  # SET_MODE becomes a DO_SET_MODE vehicle command
    result_unknown_message = DENIED
    # (main, sub) -> name, custom_mode = main << 16 | sub << 24
    modes = {(1, 0): "MANUAL", (2, 0): "ALTCTL", (3, 0): "POSCTL", (4, 3): "HOLD", (4, 4): "MISSION",
             (4, 5): "RTL", (5, 0): "ACRO", (6, 0): "OFFBOARD", (7, 0): "STABILIZED"}
    numbers = {v: k for k, v in modes.items()}
    position_modes = frozenset({"POSCTL", "HOLD", "MISSION", "RTL", "OFFBOARD"})
    params = (
        Param("MAV_SYS_ID", 1, M.MAV_PARAM_TYPE_INT32),
        Param("SYS_AUTOSTART", 50000, M.MAV_PARAM_TYPE_INT32),
        Param("CA_AIRFRAME", 6, M.MAV_PARAM_TYPE_INT32),
        Param("COM_OF_LOSS_T", 1.0),
        Param("COM_OBL_RC_ACT", 0, M.MAV_PARAM_TYPE_INT32),
        Param("NAV_RCL_ACT", 2, M.MAV_PARAM_TYPE_INT32),  # RC loss (no RC at all here): Return
        Param("COM_ARM_WO_GPS", 0, M.MAV_PARAM_TYPE_INT32),
        Param("NAV_ACC_RAD", 0.5),
        Param("RO_SPEED_LIM", 2.0),
        Param("RO_YAW_RATE_LIM", 90.0),
        Param("PP_LOOKAHD_GAIN", 1.0),
        Param("CP_DIST", -1.0),
        Param("SENS_EN_SF1XX", 0, M.MAV_PARAM_TYPE_INT32),
    )
    # PX4 "normal" mode rates for a UDP GCS link (mavlink_main.cpp), range data at companion rates.
    default_rates_hz = {
        "SYS_STATUS": 1.0, "EXTENDED_SYS_STATE": 1.0, "GPS_RAW_INT": 1.0, "GLOBAL_POSITION_INT": 5.0,
        "LOCAL_POSITION_NED": 1.0, "ATTITUDE": 15.0, "VFR_HUD": 4.0, "HOME_POSITION": 0.5,
        "BATTERY_STATUS": 0.5, "POSITION_TARGET_GLOBAL_INT": 1.0, "GPS_GLOBAL_ORIGIN": 0.1,
        "DISTANCE_SENSOR": 10.0, "OBSTACLE_DISTANCE": 10.0, "MISSION_CURRENT": 1.0,
    }
    range_streams = ("DISTANCE_SENSOR", "OBSTACLE_DISTANCE")
    sends_rangefinder_fov = True
    capabilities = (M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                    | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE | M.MAV_PROTOCOL_CAPABILITY_FTP
                    | M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
                    | M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)
    flight_sw_version = (1 << 24) | (15 << 16) | (4 << 8) | M.FIRMWARE_VERSION_TYPE_OFFICIAL
    BOOT_INIT_S = 0.0
    OFFBOARD_MIN_RATE_HZ = 2.0
    OFFBOARD_MIN_STREAM_S = 1.0
    acks_mode_command_first = True
    # Measured on SIH (DESIGN.md): once COM_OF_LOSS_T has passed the rover drives on at the last setpoint for
    # about half a second more, then the failsafe acts: RTL at about 3 m/s with no RC, Hold with
    # COM_OBL_RC_ACT = 5.
    FAILSAFE_DELAY_S = 0.5
    OBL_ACTION_HOLD = 5
    RTL_SPEED_M_S = 3.0
    HOLD_CAR_POS_P_1_S = 2.0

    def __init__(self, rover: "MockRover"):
        self.rover = rover
        self._stream_start_s = None  # start of the current >2 Hz setpoint stream
        self._last_setpoint_s = -math.inf
        self._pending = None  # the latest setpoint, used only while in OFFBOARD

    def boot_mode(self) -> str:
        return "HOLD"

    def default_mode(self) -> str:
        return "HOLD"

    def heartbeat(self, rover: "MockRover") -> tuple[int, int, int]:
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if rover.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        if rover.mode in ("MANUAL", "ACRO", "STABILIZED", "ALTCTL", "POSCTL"):
            base |= M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if rover.mode in ("HOLD", "MISSION", "RTL", "OFFBOARD"):
            base |= M.MAV_MODE_FLAG_AUTO_ENABLED | M.MAV_MODE_FLAG_GUIDED_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
        status = M.MAV_STATE_ACTIVE if rover.armed else M.MAV_STATE_STANDBY
        return base, self.custom_mode_of(rover.mode), status

    def custom_mode_of(self, name: str) -> int:
        main, sub = self.numbers[name]
        return (main << 16) | (sub << 24)

    def mode_from_command(self, base_mode: float, custom: float, sub: float) -> str | None:
        main, sub = int(custom), int(sub)
        if main == 4 and sub == 0:
            sub = 3  # AUTO without a sub mode: PX4 picks Loiter/Hold
        return self.modes.get((main, sub if main == 4 else 0))

    def mode_from_custom(self, custom_mode: int) -> str | None:
        return self.modes.get(((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF))

    def offboard_available(self, now_s: float, rover: "MockRover") -> bool:
        loss_s = float(rover.params["COM_OF_LOSS_T"])
        return (self._stream_start_s is not None and now_s - self._last_setpoint_s <= loss_s
                and now_s - self._stream_start_s >= self.OFFBOARD_MIN_STREAM_S)

    def enter_mode(self, rover: "MockRover", name: str) -> tuple[bool, str | None]:
        if name in self.position_modes and not rover.ekf_position_ok:
            return False, f"Switching to {name.title()} is currently not available"
        if name == "MISSION":
            return False, "Mission rejected: no valid mission"
        if name == "OFFBOARD":
            if not self.offboard_available(rover.now_s, rover):
                return False, "Switching to Offboard is currently not available"
            self._apply(rover)
        elif name == "HOLD":
            rover.guided.set_position(rover.state.east_m, rover.state.north_m, rover.now_s, notify=False)
        elif name == "RTL":
            rover.guided.set_position(*rover.home_enu, rover.now_s, notify=False)
        else:
            rover.guided.stop()
        return True, None

    def can_arm(self, rover: "MockRover") -> str | None:
        if not rover.gps_fix and int(rover.params["COM_ARM_WO_GPS"]) == 0:
            return "Preflight Fail: GPS fix too low"
        if rover.mode in self.position_modes and not rover.ekf_position_ok:
            return "Preflight Fail: No valid global position"
        return None

    def speed_max(self, rover: "MockRover") -> float:
        return float(rover.params["RO_SPEED_LIM"])

    def nav_params(self, rover) -> NavParams:
        rate = math.radians(float(rover.params["RO_YAW_RATE_LIM"]))
        if rover.mode == "RTL":
            return NavParams(self.RTL_SPEED_M_S, math.radians(60), rate, heading_p_1_s=self.heading_p_1_s)
        if rover.mode == "HOLD" and rover.config.frame == "ackermann":
            # A car cannot turn on the spot to face a hold point it has passed: it loops round it rather
            # than standing still (SIH circled at up to 2.8 m/s; the mock's loop is slower).
            return NavParams(self.speed_max(rover), 0.0, rate, pos_p_1_s=self.HOLD_CAR_POS_P_1_S,
                             heading_p_1_s=self.heading_p_1_s)
        return NavParams(self.speed_max(rover), math.radians(60), rate, heading_p_1_s=self.heading_p_1_s)

    def handle_setpoint(self, rover: "MockRover", msg) -> None:
        """Setpoints are accepted in any mode (they make Offboard available) and used only in OFFBOARD."""
        kind = msg.get_type()
        if kind == "SET_ATTITUDE_TARGET":
            return  # a rover in PX4 does not take attitude setpoints
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            if msg.coordinate_frame not in (M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_FRD):
                return
        elif msg.coordinate_frame not in GLOBAL_FRAMES:
            return
        mask = msg.type_mask
        pos = not (mask & POS_IGNORE)
        vel = not (mask & VEL_IGNORE)
        if not (pos or vel):
            return
        body = kind == "SET_POSITION_TARGET_LOCAL_NED" and msg.coordinate_frame in (
            M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_FRD)
        if pos:
            if kind == "SET_POSITION_TARGET_GLOBAL_INT":
                e, n, _ = rover.frame.to_enu(msg.lat_int * 1e-7, msg.lon_int * 1e-7)
            elif msg.coordinate_frame == M.MAV_FRAME_LOCAL_NED:
                e, n = msg.y, msg.x
            else:
                return  # PX4 takes positions in the local (or global) frame only
            self._pending = ("pos", float(e), float(n))
        elif body:  # forward/right velocity, turned by the current heading
            heading = wrap_pi(rover.state.yaw_rad - math.atan2(msg.vy, msg.vx))
            self._pending = ("vel", heading, math.hypot(msg.vx, msg.vy))
        else:
            self._pending = ("vel", math.atan2(msg.vx, msg.vy), math.hypot(msg.vx, msg.vy))
        now = rover.now_s
        if self._stream_start_s is None or now - self._last_setpoint_s > 1.0 / self.OFFBOARD_MIN_RATE_HZ:
            self._stream_start_s = now
        self._last_setpoint_s = now
        if rover.mode == "OFFBOARD":
            self._apply(rover)

    def _apply(self, rover):
        if self._pending is None:
            rover.guided.stop()
        elif self._pending[0] == "pos":
            rover.guided.set_position(self._pending[1], self._pending[2], rover.now_s, notify=False)
        elif self._pending[2] < 0.05:
            rover.guided.stop()  # a zero velocity setpoint: stand still, keep the heading
        else:
            speed = min(self._pending[2], self.speed_max(rover))
            rover.guided.set_heading_speed(self._pending[1], speed, rover.now_s)

    def update(self, rover: "MockRover") -> None:
        now = rover.now_s
        loss_s = float(rover.params["COM_OF_LOSS_T"]) + self.FAILSAFE_DELAY_S
        if rover.mode == "OFFBOARD" and now - self._last_setpoint_s > loss_s:
            hold = int(rover.params["COM_OBL_RC_ACT"]) == self.OBL_ACTION_HOLD
            rover.statustext(M.MAV_SEVERITY_CRITICAL, "Failsafe activated: no offboard signal, "
                             + ("hold" if hold else "return to launch"))
            rover.change_mode("HOLD" if hold else "RTL")
        if rover.mode in self.position_modes and rover.ekf_failsafe:
            rover.statustext(M.MAV_SEVERITY_CRITICAL, "Failsafe activated: no global position")
            rover.change_mode("MANUAL")

    def reset(self):
        self.__init__(self.rover)

    def handles_reposition(self, via_command_int: bool) -> bool:
        return True

    def reposition(self, rover, lat_deg, lon_deg, speed_m_s, flags) -> int:
        """Navigator's reposition: Hold at the new position (switching to Hold)."""
        if not rover.ekf_position_ok:
            return TEMP_REJECTED
        if not (math.isfinite(lat_deg) and math.isfinite(lon_deg)):
            return DENIED
        if rover.mode != "HOLD" and not rover.change_mode("HOLD"):
            return TEMP_REJECTED
        e, n, _ = rover.frame.to_enu(lat_deg, lon_deg)
        rover.guided.set_position(float(e), float(n), rover.now_s, notify=False)
        return ACCEPTED

    def encode_param(self, value: float, param_type: int) -> float:
        """PX4 sends integer parameters bytewise: the int32's bytes reinterpreted as a float."""
        if param_type in INT_TYPES:
            return struct.unpack("<f", struct.pack("<i", int(value)))[0]
        return float(value)

    def decode_param(self, wire_value: float, param_type: int) -> float:
        if param_type in INT_TYPES:
            return float(struct.unpack("<i", struct.pack("<f", wire_value))[0])
        return float(wire_value)

    def frame_params(self, frame: str) -> dict[str, float]:
        return {"CA_AIRFRAME": 6.0 if frame == "skid" else 5.0}  # Rover (Differential) / Rover (Ackermann)

    def range_messages(self, rover: "MockRover", readings: RangeReadings, which: str) -> list:
        c, sensors = rover.config, rover.range_sensors
        if which == "DISTANCE_SENSOR":
            if sensors.dead["rangefinder"]:
                return []
            max_cm = int(c.rangefinder_max_m * 100)
            cur = readings.forward_m
            return [M.MAVLink_distance_sensor_message(
                rover.time_boot_ms, int(c.rangefinder_min_m * 100), max_cm,
                max_cm + 1 if not math.isfinite(cur) else int(cur * 100), M.MAV_DISTANCE_SENSOR_LASER, 0,
                M.MAV_SENSOR_ROTATION_NONE, 255, math.radians(c.rangefinder_fov_deg),
                math.radians(c.rangefinder_fov_deg), [1, 0, 0, 0], 100)]
        if sensors.dead["proximity"]:
            return []
        min_cm, max_cm = int(c.proximity_min_m * 100), int(c.proximity_max_m * 100)
        d = readings.proximity_m
        dist = np.where(np.isfinite(d), np.minimum(d * 100, max_cm), max_cm + 1).astype(int)
        step = 360.0 / PROXIMITY_RAYS
        return [M.MAVLink_obstacle_distance_message(
            rover.time_usec, M.MAV_DISTANCE_SENSOR_LASER, [int(x) for x in dist], int(step), min_cm, max_cm,
            step, 0.0, M.MAV_FRAME_BODY_FRD)]


PERSONALITIES = {"ardupilot": ArduPilotRover, "px4": PX4Rover}


def make_personality(name: str, rover: "MockRover") -> Personality:
    return PERSONALITIES[name](rover)
