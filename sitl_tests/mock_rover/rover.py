"""The mock rover: MAVLink protocol handling, modes, arming, streams and physics on one simulated clock.

Sans-IO: nothing here reads a clock or touches a socket. `step(dt_s)` advances simulated time; bytes
move through Port objects (see link.py) that a test or the socket server drains.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from geo.enu import GeoPoint, LocalFrame

from .config import RoverConfig
from .faults import Faults
from .link import Port
from .missions import MissionServer
from .personality import (ACCEPTED, DENIED, FAILED, PERSONALITIES, UNSUPPORTED, ArduPilotRover, PX4Rover,
                          make_personality)
from .sensors import Gps, RangeSensors, layout_messages
from .vehicle import (Controller, HeadingSpeedTarget, Kinematics, PositionTarget, Stop,
                      TurnRateSpeedTarget, VehicleState)
from .world import World

M = mavlink2
MSG_IDS = {cls.msgname: msg_id for msg_id, cls in M.mavlink_map.items()}
SETPOINT_TYPES = frozenset({"SET_POSITION_TARGET_GLOBAL_INT", "SET_POSITION_TARGET_LOCAL_NED",
                            "SET_ATTITUDE_TARGET"})
RANGE_STREAMS = frozenset({"DISTANCE_SENSOR", "OBSTACLE_DISTANCE"})
STREAMABLE = RANGE_STREAMS | {
    "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "GPS_RAW_INT", "ATTITUDE", "VFR_HUD", "SYS_STATUS",
    "BATTERY_STATUS", "HOME_POSITION", "GPS_GLOBAL_ORIGIN", "POSITION_TARGET_GLOBAL_INT", "SYSTEM_TIME",
    "EXTENDED_SYS_STATE", "AUTOPILOT_VERSION", "MISSION_CURRENT"}
EKF_GPS_TIMEOUT_S = 2.0  # dead reckoning before the EKF gives up its position after a GPS loss
EPOCH_UNIX_S = 1_767_225_600  # 2026-01-01T00:00:00Z: SYSTEM_TIME is deterministic, not the host clock


@dataclass(frozen=True)
class Truth:
    east_m: float
    north_m: float
    yaw_rad: float  # ENU: from east, counter-clockwise
    speed_m_s: float
    mode: str
    armed: bool
    contacts: int
    in_contact: bool
    lat_deg: float
    lon_deg: float


@dataclass(frozen=True)
class Contact:
    """The body touching an obstacle: when (now_s), where the rover was (ENU about home, and geodetic), and
    what it touched: the obstacle's index in the world's obstacles (for a [sim] world, its index in the
    [sim] obstacles list; after faults.replace_obstacles, in the list given there) and its kind."""

    t_s: float
    east_m: float
    north_m: float
    lat_deg: float
    lon_deg: float
    obstacle: int
    kind: str


class Guided:
    """The guided/offboard target and its timing (ArduPilot ModeGuided's submodes, simplified)."""

    FF_MAX_GAP_S = 1.0  # successive position targets further apart than this carry no velocity
    FF_STALE_S = 0.5  # a target not refreshed for this long is treated as standing still

    def __init__(self):
        self.stop()

    def stop(self):
        self.target = Stop()
        self.kind = "stop"
        self.set_s = -math.inf
        self.reached = False
        self.notify_reached = False
        self._prev = None
        self._ff = (0.0, 0.0)

    def set_position(self, east_m, north_m, now_s, notify=True):
        if self.kind == "position" and self._prev is not None:
            pe, pn, pt = self._prev
            gap = now_s - pt
            if 0 < gap <= self.FF_MAX_GAP_S:
                self._ff = ((east_m - pe) / gap, (north_m - pn) / gap)
            elif gap > self.FF_MAX_GAP_S:
                self._ff = (0.0, 0.0)
        else:
            self._ff = (0.0, 0.0)
        if not (self._prev and now_s == self._prev[2]):
            self._prev = (east_m, north_m, now_s)
        self.kind = "position"
        self.target = PositionTarget(east_m, north_m)
        self.set_s = now_s
        self.reached = False
        self.notify_reached = notify

    def set_heading_speed(self, yaw_rad, speed_m_s, now_s):
        self.kind = "attitude"
        self.target = HeadingSpeedTarget(yaw_rad, speed_m_s)
        self.set_s = now_s

    def set_turn_rate_speed(self, yaw_rate_rad_s, speed_m_s, now_s):
        self.kind = "attitude"
        self.target = TurnRateSpeedTarget(yaw_rate_rad_s, speed_m_s)
        self.set_s = now_s

    def expire_attitude(self, now_s, timeout_s) -> bool:
        """Velocity/heading targets stop after timeout_s (3 s on Rover); position targets never time out."""
        if self.kind == "attitude" and now_s - self.set_s > timeout_s:
            self.target, self.kind = Stop(), "stop"
            return True
        return False

    def current(self, now_s) -> object:
        if self.kind == "position":
            ff = self._ff if now_s - self.set_s <= self.FF_STALE_S else (0.0, 0.0)
            return PositionTarget(self.target.east_m, self.target.north_m, *ff)
        return self.target


class _Motion(NamedTuple):
    """The state as the telemetry reports it: estimated position, NED velocity and heading, altitude."""

    est_e: float
    est_n: float
    v_n: float
    v_e: float
    yaw_ned: float
    hdg_deg: float
    alt_mm: int


class MockRover:
    def __init__(self, config: RoverConfig = RoverConfig(), world: World | None = None):
        simulator = PERSONALITIES[config.personality].simulator
        config = dataclasses.replace(config, **{k: v for k, v in simulator.items() if getattr(config, k) is None})
        self.config = config
        self.world = world if world is not None else World()
        self.frame = LocalFrame(config.home)
        rng = np.random.default_rng(config.seed)
        self.gps_rng, self.range_rng, self.link_rng = (np.random.default_rng(s) for s in rng.integers(0, 2**63, 3))
        self.params: dict[str, float] = {}
        self.personality = make_personality(config.personality, self)
        self._param_types = {p.name: p.type for p in self.personality.params}
        self._param_order = [p.name for p in self.personality.params]
        self.params = {p.name: float(p.default) for p in self.personality.params}
        self.params.update(self.personality.frame_params(config.frame))
        self.params.update(self.personality.sensor_params(config.sensors))
        self.params.update({name: float(value) for name, value in config.params})
        self.params[self._param_order[0]] = float(config.system_id)
        yaw0 = math.pi / 2 - math.radians(config.heading_deg)
        self.state = VehicleState(0.0, 0.0, math.atan2(math.sin(yaw0), math.cos(yaw0)))
        self.kinematics = Kinematics(config, self.state)
        self.controller = Controller(config.frame == "skid", config.decel_max_m_s2, config.response_delay_s)
        self.gps = Gps(config, self.gps_rng)
        self.range_sensors = RangeSensors(config, self.world, self.range_rng)
        self.faults = Faults(self)
        self.ports: list[Port] = []
        self.now_s = 0.0
        self.statustexts: list[tuple[float, int, str]] = []  # (now_s, severity, text): a log for tests
        self.contact_log: list[Contact] = []  # every contact, as it began
        self.speed_limit_m_s: float | None = None  # DO_CHANGE_SPEED, until the next mode change
        self.statustexts_heard: list[tuple[float, int, str]] = []  # (now_s, severity, text) every STATUSTEXT received
        self.silent_until_s = -math.inf
        self.missions = MissionServer("px4" if isinstance(self.personality, PX4Rover) else "ardupilot",
                                      self._home_lat_lon_alt)
        self._mission_port: Port | None = None  # where the upload in progress came from
        self._boot(0.0)

    # -- boot and reboot ----------------------------------------------------------------------------
    def _boot(self, now_s: float) -> None:
        self.boot_at_s = now_s
        self.mode = self.personality.boot_mode()
        self.armed = False
        self.guided = Guided()
        self.personality.reset()
        self.ekf_origin_set = False
        self.home_enu = (0.0, 0.0)
        self.home_geo: GeoPoint | None = None
        self.proximity_ever_valid = 0
        self._gps_lost_since_s = None
        self._last_heartbeat_s = -math.inf
        for port in self.ports:
            port.reset_streams(self._default_intervals(), now_s)

    def reboot(self) -> None:
        """Back to boot: new boot time, default mode, disarmed, default stream rates (params persist)."""
        self._boot(self.now_s)

    def _default_intervals(self) -> dict[str, float | None]:
        out = {name: 1.0 / hz for name, hz in self.personality.default_rates_hz.items()}
        if self.config.range_rate_hz is not None:
            for name in self.personality.range_streams:
                out[name] = 1.0 / self.config.range_rate_hz
        return out

    # -- public API -------------------------------------------------------------------------------------
    def open_memory_port(self, name: str | None = None) -> Port:
        """A new MAVLink channel with no transport: `port.send(bytes)`, `port.receive() -> bytes`."""
        port = Port(self, name or f"port{len(self.ports)}")
        port.reset_streams(self._default_intervals(), self.now_s)
        self.ports.append(port)
        return port

    def close_port(self, port: Port) -> None:
        """Forget a channel (a TCP client went away)."""
        if port in self.ports:
            self.ports.remove(port)

    @property
    def truth(self) -> Truth:
        s = self.state
        lat, lon, _ = self.frame.to_geodetic(s.east_m, s.north_m)
        return Truth(s.east_m, s.north_m, s.yaw_rad, s.speed_m_s, self.mode, self.armed,
                     self.kinematics.contacts, self.kinematics.in_contact, float(lat), float(lon))

    @property
    def since_boot_s(self) -> float:
        return self.now_s - self.boot_at_s

    @property
    def time_boot_ms(self) -> int:
        return int(round(self.since_boot_s * 1000)) & 0xFFFFFFFF

    @property
    def time_usec(self) -> int:
        return int(round(self.since_boot_s * 1e6))

    @property
    def gps_fix(self) -> bool:
        return self.gps.has_fix(self.now_s, self.since_boot_s)

    @property
    def ekf_position_ok(self) -> bool:
        if not self.ekf_origin_set:
            return False
        return self._gps_lost_since_s is None or self.now_s - self._gps_lost_since_s < EKF_GPS_TIMEOUT_S

    @property
    def ekf_failsafe(self) -> bool:
        return self.ekf_origin_set and not self.ekf_position_ok

    def estimated_enu(self) -> tuple[float, float]:
        """The EKF's position: truth plus the GPS receiver's slowly wandering error."""
        return self.state.east_m + self.gps.bias_e_m, self.state.north_m + self.gps.bias_n_m

    def statustext(self, severity: int, text: str) -> None:
        self.statustexts.append((self.now_s, severity, text))
        msg = M.MAVLink_statustext_message(severity, text.encode()[:50], 0, 0)
        for port in self.ports:
            self._emit(port, msg)

    def change_mode(self, name: str) -> bool:
        ok, why = self.personality.enter_mode(self, name)
        if ok:
            self.mode = name
            self.speed_limit_m_s = None  # a new mode drives at its own default speed again
        elif why:
            self.statustext(M.MAV_SEVERITY_WARNING, why)
        return ok

    # -- the clock ------------------------------------------------------------------------------------
    def step(self, dt_s: float) -> None:
        """Advance simulated time by dt_s in physics sub-steps; handles input, physics and output."""
        if dt_s < 0:
            raise ValueError("dt_s must be >= 0")
        end = self.now_s + dt_s
        h = self.config.physics_dt_s
        while True:
            self._handle_input()
            if self.now_s >= end - 1e-9:
                break
            dt = min(h, end - self.now_s)
            self.now_s = end if end - self.now_s <= h + 1e-9 else self.now_s + dt
            self._update_estimator()
            self.personality.update(self)
            self._physics(dt)
            self._mission_timers()
            self._send_due()

    def _handle_input(self):
        silent = self.now_s < self.silent_until_s
        for port in self.ports:
            for msg in port.poll(self.now_s):
                if not silent:
                    self._handle(port, msg)

    def _update_estimator(self):
        now = self.now_s
        self.gps.update(now)
        fix = self.gps_fix
        if fix:
            self._gps_lost_since_s = None
            if not self.ekf_origin_set and self.since_boot_s >= self.config.ekf_settle_s:
                self._set_origin()
        elif self.ekf_origin_set and self._gps_lost_since_s is None:
            self._gps_lost_since_s = now
        if self.mode == "INITIALISING" and self.since_boot_s >= self.personality.BOOT_INIT_S:
            self.mode = self.personality.default_mode()
            self.guided.stop()

    def _set_origin(self):
        self.ekf_origin_set = True
        e, n = self.estimated_enu()
        self.home_enu = (e, n)
        lat, lon, _ = self.frame.to_geodetic(e, n)
        self.home_geo = GeoPoint(float(lat), float(lon), self.config.home.alt_m)
        if isinstance(self.personality, PX4Rover):
            self.statustext(M.MAV_SEVERITY_INFO, "[ekf2] home set")
        else:
            self.statustext(M.MAV_SEVERITY_INFO, "EKF3 IMU0 origin set")
        for port in self.ports:
            self._emit(port, self._build("GPS_GLOBAL_ORIGIN"))
            self._emit(port, self._build("HOME_POSITION"))

    def _physics(self, dt):
        if self.armed and self.mode not in ("INITIALISING",):
            est_e, est_n = self.estimated_enu()
            s = self.state
            est = VehicleState(est_e, est_n, s.yaw_rad, s.speed_m_s, s.yaw_rate_rad_s)
            nav = self.personality.nav_params(self)
            target = self.guided.current(self.now_s)
            if isinstance(target, PositionTarget) and not self.personality.position_feed_forward:
                target = PositionTarget(target.east_m, target.north_m)
            speed, yaw_rate = self.controller.demand(est, target, nav)
            if isinstance(target, PositionTarget) and speed == 0.0 and yaw_rate == 0.0 and not self.guided.reached:
                self.guided.reached = True
                if self.guided.notify_reached and self.config.personality == "ardupilot":
                    for port in self.ports:
                        self._emit(port, M.MAVLink_mission_item_reached_message(0))
            # Stopped (no target, or a position target reached), Rover brakes without its avoidance.
            if not isinstance(target, Stop) and not (isinstance(target, PositionTarget) and self.guided.reached):
                speed = self.personality.avoid(self, speed)
        else:
            speed, yaw_rate = 0.0, 0.0
        if self.kinematics.step(dt, speed, yaw_rate, self.world):
            self._record_contact()

    def _record_contact(self) -> None:
        s = self.state
        index = self.world.nearest(s.east_m, s.north_m)
        kind = self.world.obstacles[index].kind
        lat, lon, _ = self.frame.to_geodetic(s.east_m, s.north_m)
        self.contact_log.append(Contact(self.now_s, s.east_m, s.north_m, float(lat), float(lon), index, kind))
        self.statustext(M.MAV_SEVERITY_CRITICAL,
                        f"Collision: contact {self.kinematics.contacts} with obstacle {index} ({kind})")

    # -- output ---------------------------------------------------------------------------------------
    def _emit(self, port: Port, msg) -> None:
        if self.now_s < self.silent_until_s or msg is None:
            return
        port.emit(msg, self.now_s)

    def _send_due(self):
        now = self.now_s
        if now - self._last_heartbeat_s >= 1.0 - 1e-9:
            self._last_heartbeat_s = now
            hb = self._build("HEARTBEAT")
            for port in self.ports:
                self._emit(port, hb)
        for port in self.ports:
            for name, interval in port.intervals_s.items():
                if interval is None or now < port.next_due_s[name] - 1e-9:
                    continue
                nxt = port.next_due_s[name] + interval
                port.next_due_s[name] = nxt if nxt > now else now + interval
                for msg in self._build_all(name):
                    self._emit(port, msg)

    def _build_all(self, name: str) -> list:
        if name in self.personality.range_streams and self.config.sensors is not None:
            # A chosen layout goes out whole on the personality's first range stream.
            if name != self.personality.range_streams[0]:
                return []
            s = self.state
            readings = self.range_sensors.sweep(self.now_s, s.east_m, s.north_m, s.yaw_rad,
                                                proximity=self.config.sensors != "rangefinder")
            return layout_messages(self.config.sensors, self.config, readings, self.time_boot_ms, self.time_usec,
                                   self.range_sensors.dead, self.personality.sends_rangefinder_fov)
        if name in self.personality.range_streams:
            s = self.state
            # PX4's DISTANCE_SENSOR is the rangefinder alone; everything else needs the 360 degree ring.
            ring = not (name == "DISTANCE_SENSOR" and isinstance(self.personality, PX4Rover))
            readings = self.range_sensors.sweep(self.now_s, s.east_m, s.north_m, s.yaw_rad, proximity=ring)
            return self.personality.range_messages(self, readings, name)
        msg = self._build(name)
        return [] if msg is None else [msg]

    def _build(self, name: str):
        """One telemetry message from the current state, or None when the autopilot would not send it."""
        builder = _BUILDERS.get(name)
        return None if builder is None else builder(self)

    def _motion(self) -> _Motion:
        s = self.state
        est_e, est_n = self.estimated_enu()
        yaw_ned = (math.pi / 2 - s.yaw_rad) % (2 * math.pi)
        return _Motion(est_e, est_n, s.speed_m_s * math.sin(s.yaw_rad), s.speed_m_s * math.cos(s.yaw_rad), yaw_ned,
                       math.degrees(yaw_ned) % 360, int(round(self.config.home.alt_m * 1000)))

    def _heartbeat_msg(self):
        base, custom, status = self.personality.heartbeat(self)
        return M.MAVLink_heartbeat_message(self.personality.mav_type, self.personality.autopilot, base, custom, status, 3)

    def _global_position_msg(self):
        m = self._motion()
        lat_i = lon_i = 0
        if self.ekf_position_ok:
            lat, lon, _ = self.frame.to_geodetic(m.est_e, m.est_n)
            lat_i, lon_i = int(round(float(lat) * 1e7)), int(round(float(lon) * 1e7))
        elif isinstance(self.personality, PX4Rover):
            return None
        return M.MAVLink_global_position_int_message(
            self.time_boot_ms, lat_i, lon_i, m.alt_mm, 0, int(round(m.v_n * 100)), int(round(m.v_e * 100)), 0,
            int(round(m.hdg_deg * 100)) % 36000)

    def _local_position_msg(self):
        if not self.ekf_origin_set:
            return None
        m = self._motion()
        return M.MAVLink_local_position_ned_message(self.time_boot_ms, m.est_n, m.est_e, 0.0, m.v_n, m.v_e, 0.0)

    def _gps_raw_msg(self):
        s, m, fix = self.state, self._motion(), self.gps_fix
        raw_lat, raw_lon, _ = self.frame.to_geodetic(m.est_e + self.gps.raw_noise_e_m, m.est_n + self.gps.raw_noise_n_m)
        course = int(round(m.hdg_deg * 100)) % 36000 if abs(s.speed_m_s) > 0.1 else 0
        return M.MAVLink_gps_raw_int_message(
            self.time_usec, M.GPS_FIX_TYPE_3D_FIX if fix else M.GPS_FIX_TYPE_NO_FIX,
            int(round(float(raw_lat) * 1e7)) if fix else 0, int(round(float(raw_lon) * 1e7)) if fix else 0,
            m.alt_mm if fix else 0, 121 if fix else 9999, 200 if fix else 9999,
            int(round(abs(s.speed_m_s) * 100)), course, 10 if fix else 0,
            m.alt_mm, 300 if fix else 0, 500 if fix else 0, 30, 0, 0)

    def _attitude_msg(self):
        m = self._motion()
        return M.MAVLink_attitude_message(self.time_boot_ms, 0.0, 0.0, math.atan2(math.sin(m.yaw_ned), math.cos(m.yaw_ned)),
                                          0.0, 0.0, -self.state.yaw_rate_rad_s)

    def _vfr_hud_msg(self):
        s, c = self.state, self.config
        throttle = int(min(100, abs(s.speed_m_s) / c.speed_max_m_s * 100)) if self.armed else 0
        return M.MAVLink_vfr_hud_message(abs(s.speed_m_s), abs(s.speed_m_s), int(self._motion().hdg_deg) % 360,
                                         throttle, c.home.alt_m, 0.0)

    def _sys_status_msg(self):
        present = (M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                   | M.MAV_SYS_STATUS_SENSOR_3D_MAG | M.MAV_SYS_STATUS_SENSOR_GPS
                   | M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | M.MAV_SYS_STATUS_SENSOR_YAW_POSITION
                   | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
                   | M.MAV_SYS_STATUS_AHRS | M.MAV_SYS_STATUS_SENSOR_BATTERY
                   | M.MAV_SYS_STATUS_SENSOR_LASER_POSITION | M.MAV_SYS_STATUS_SENSOR_PROXIMITY
                   | M.MAV_SYS_STATUS_PREARM_CHECK)
        health = present
        if self.personality.name == "ardupilot":
            # GCS_Common sets the geofence health bit whenever the fence has not failed, present or not;
            # a ground station reads a clear bit as a breach (MAVProxy says "fence breach").
            health |= M.MAV_SYS_STATUS_GEOFENCE
        if self.mode == "INITIALISING" or self.personality.can_arm(self) is not None:
            health &= ~M.MAV_SYS_STATUS_PREARM_CHECK  # what MAVSDK reads as is_armable
        if not self.gps_fix:
            health &= ~M.MAV_SYS_STATUS_SENSOR_GPS
        if not self.ekf_position_ok:
            health &= ~M.MAV_SYS_STATUS_AHRS
        if self.range_sensors.dead["rangefinder"]:
            health &= ~M.MAV_SYS_STATUS_SENSOR_LASER_POSITION
        if self.range_sensors.dead["proximity"]:
            health &= ~M.MAV_SYS_STATUS_SENSOR_PROXIMITY
        enabled = present if self.armed else present & ~M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        volts, remaining = self._battery()
        return M.MAVLink_sys_status_message(present, enabled, health, 200, int(volts * 1000),
                                            150 if self.armed else 20, remaining, 0, 0, 0, 0, 0, 0)

    def _battery_status_msg(self):
        volts, remaining = self._battery()
        cells = [int(volts * 1000)] + [65535] * 9
        return M.MAVLink_battery_status_message(0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_LIPO,
                                                32767, cells, 150 if self.armed else 20,
                                                int(self.now_s / 3600 * 1500), -1, remaining)

    def _home_position_msg(self):
        if self.home_geo is None:
            return None
        h = self.home_geo
        return M.MAVLink_home_position_message(
            int(round(h.lat_deg * 1e7)), int(round(h.lon_deg * 1e7)), int(round(self.config.home.alt_m * 1000)),
            self.home_enu[1], self.home_enu[0], 0.0, [1, 0, 0, 0], 0.0, 0.0, 0.0, self.time_usec)

    def _gps_global_origin_msg(self):
        if not self.ekf_origin_set:
            return None
        o = self.config.home
        return M.MAVLink_gps_global_origin_message(int(round(o.lat_deg * 1e7)), int(round(o.lon_deg * 1e7)),
                                                   int(round(o.alt_m * 1000)), self.time_usec)

    def _position_target_msg(self):
        if self.guided.kind != "position" or self.mode not in ("GUIDED", "RTL", "SMART_RTL", "LOITER",
                                                                "OFFBOARD", "HOLD"):
            return None
        t = self.guided.target
        tlat, tlon, _ = self.frame.to_geodetic(t.east_m, t.north_m)
        return M.MAVLink_position_target_global_int_message(
            self.time_boot_ms, M.MAV_FRAME_GLOBAL, 0xFFF8, int(round(float(tlat) * 1e7)),
            int(round(float(tlon) * 1e7)), self.config.home.alt_m, 0, 0, 0, 0, 0, 0, 0, 0)

    def _system_time_msg(self):
        return M.MAVLink_system_time_message(int((EPOCH_UNIX_S + self.now_s) * 1e6), self.time_boot_ms)

    def _extended_sys_state_msg(self):
        return M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED, M.MAV_LANDED_STATE_ON_GROUND)

    def _autopilot_version_msg(self):
        p = self.personality
        return M.MAVLink_autopilot_version_message(
            p.capabilities, p.flight_sw_version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0x1209, 0x5740,
            0x4D4F434B00000000 | self.config.system_id, [0] * 18)

    def _protocol_version_msg(self):
        return M.MAVLink_protocol_version_message(200, 100, 200, [0] * 8, [0] * 8)

    def _battery(self) -> tuple[float, int]:
        c = self.config
        frac = max(0.0, 1.0 - self.now_s / (c.battery_hours * 3600))
        return c.battery_empty_v + (c.battery_full_v - c.battery_empty_v) * frac, int(round(frac * 100))

    # -- input ----------------------------------------------------------------------------------------
    def _for_me(self, target_system: int, target_component: int | None = None) -> bool:
        if target_system not in (0, self.config.system_id):
            return False
        return target_component is None or target_component in (0, 1)

    def _handle(self, port: Port, msg) -> None:
        kind = msg.get_type()
        if kind in SETPOINT_TYPES:
            if self._for_me(msg.target_system):
                self.personality.handle_setpoint(self, msg)
        elif kind == "COMMAND_LONG":
            if self._for_me(msg.target_system, msg.target_component):
                p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
                self._command(port, msg, msg.command, p, via_int=False)
        elif kind == "COMMAND_INT":
            if self._for_me(msg.target_system, msg.target_component):
                p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.x * 1e-7, msg.y * 1e-7, msg.z)
                self._command(port, msg, msg.command, p, via_int=True)
        elif kind == "SET_MODE":
            if self._for_me(msg.target_system):
                name = self._mode_from_set_mode(msg.custom_mode)
                ok = name is not None and self.change_mode(name)
                if self.config.ack_set_mode or isinstance(self.personality, PX4Rover):
                    self._ack(port, msg, self.personality.set_mode_ack_command, ACCEPTED if ok else FAILED)
        elif kind == "PARAM_REQUEST_LIST":
            if self._for_me(msg.target_system) and self.config.answers_params:
                for i in range(len(self._param_order)):
                    self._emit(port, self._param_value(i))
        elif kind == "PARAM_REQUEST_READ":
            if self._for_me(msg.target_system) and self.config.answers_params:
                i = msg.param_index
                if i < 0:
                    pid = _param_id(msg.param_id)
                    i = self._param_order.index(pid) if pid in self._param_order else -1
                if 0 <= i < len(self._param_order):
                    self._emit(port, self._param_value(i))
        elif kind == "PARAM_SET":
            if self._for_me(msg.target_system):
                pid = _param_id(msg.param_id)
                if pid in self.params:
                    ptype = self._param_types[pid]
                    value = self.personality.decode_param(msg.param_value, ptype)
                    self.params[pid] = float(round(value)) if ptype != M.MAV_PARAM_TYPE_REAL32 else value
                    reply = self._param_value(self._param_order.index(pid))
                    for p in self.ports:  # a parameter change is announced on every link
                        self._emit(p, reply)
        elif kind == "PING":
            if msg.target_system == 0:
                self._emit(port, M.MAVLink_ping_message(msg.time_usec, msg.seq, msg.get_srcSystem(),
                                                        msg.get_srcComponent()))
        elif kind == "TIMESYNC":
            if msg.tc1 == 0:
                self._emit(port, M.MAVLink_timesync_message(int(self.now_s * 1e9), msg.ts1))
        elif kind == "REQUEST_DATA_STREAM":
            if self._for_me(msg.target_system) and msg.req_stream_id == M.MAV_DATA_STREAM_ALL:
                # Legacy stream request (MAVProxy sends it): set every default stream to the asked rate.
                on = msg.start_stop and msg.req_message_rate > 0
                for name in self.personality.default_rates_hz:
                    port.intervals_s[name] = 1.0 / msg.req_message_rate if on else None
                    port.next_due_s[name] = self.now_s
        elif kind.startswith("MISSION_"):
            # MISSION_CURRENT and MISSION_ITEM_REACHED carry no target: another vehicle's telemetry, which a
            # router on a shared network passes on, and which ArduPilot leaves alone.
            if hasattr(msg, "target_system") and \
                    self._for_me(msg.target_system, getattr(msg, "target_component", None)):
                self._mission_message(port, msg)
        elif kind == "STATUSTEXT":
            self.statustexts_heard.append((self.now_s, msg.severity, msg.text))

    def _home_lat_lon_alt(self) -> tuple[float, float, float]:
        home = self.home_geo or self.config.home
        return home.lat_deg, home.lon_deg, home.alt_m

    def _mission_message(self, port: Port, msg) -> None:
        if msg.get_type() == "MISSION_COUNT":
            self._mission_port = port
        for reply in self.missions.handle(msg, self.now_s):
            self._emit(port, reply)
        self._mission_texts()

    def _mission_timers(self) -> None:
        replies = self.missions.update(self.now_s)
        if self._mission_port is not None:
            for reply in replies:
                self._emit(self._mission_port, reply)
        self._mission_texts()

    def _mission_texts(self) -> None:
        while self.missions.texts:
            self.statustext(M.MAV_SEVERITY_CRITICAL, self.missions.texts.pop(0))

    def _mission_current_msg(self):
        return self.missions.mission_current()

    def _mode_from_set_mode(self, custom_mode: int) -> str | None:
        if isinstance(self.personality, PX4Rover):
            return self.personality.mode_from_custom(custom_mode)
        return self.personality.modes.get(custom_mode)

    def _param_value(self, index: int):
        name = self._param_order[index]
        ptype = self._param_types[name]
        wire = self.personality.encode_param(self.params[name], ptype)
        return M.MAVLink_param_value_message(name.encode(), wire, ptype, len(self._param_order), index)

    def _ack(self, port, msg, command, result):
        self._emit(port, M.MAVLink_command_ack_message(command, result, 0, 0, msg.get_srcSystem(),
                                                       msg.get_srcComponent()))

    def _command(self, port: Port, msg, command: int, p: tuple, via_int: bool) -> None:
        follow_up = []
        if command == M.MAV_CMD_DO_SET_MODE:
            name = self.personality.mode_from_command(_int(p[0]), _int(p[1], -1), _int(p[2]))
            if name is None:
                result = FAILED
            else:
                if self.personality.acks_mode_command_first:
                    self._ack(port, msg, command, ACCEPTED)
                ok = self.change_mode(name)
                result = ACCEPTED if ok else (FAILED if self.config.personality == "ardupilot"
                                              else M.MAV_RESULT_TEMPORARILY_REJECTED)
        elif command == M.MAV_CMD_COMPONENT_ARM_DISARM:
            result = self._arm_disarm(p[0] > 0.5, _int(p[1]) == 21196)
        elif command == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = self._set_interval(port, _int(p[0], -1), p[1])
        elif command == M.MAV_CMD_GET_MESSAGE_INTERVAL:
            name = M.mavlink_map[_int(p[0], -1)].msgname if _int(p[0], -1) in M.mavlink_map else None
            interval = port.intervals_s.get(name) if name else None
            interval_us = -1 if interval is None else int(interval * 1e6)
            if name == "HEARTBEAT":
                interval_us = 1_000_000
            follow_up.append(M.MAVLink_message_interval_message(_int(p[0]), interval_us))
            result = ACCEPTED
        elif command in (M.MAV_CMD_REQUEST_MESSAGE, M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
                         M.MAV_CMD_GET_HOME_POSITION, M.MAV_CMD_REQUEST_PROTOCOL_VERSION):
            name = {M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: "AUTOPILOT_VERSION",
                    M.MAV_CMD_GET_HOME_POSITION: "HOME_POSITION",
                    M.MAV_CMD_REQUEST_PROTOCOL_VERSION: "PROTOCOL_VERSION"}.get(command)
            if name is None:
                msg_id = _int(p[0], -1)
                name = M.mavlink_map[msg_id].msgname if msg_id in M.mavlink_map else ""
            follow_up = self._build_all(name) if name else []
            if name == "AUTOPILOT_VERSION" or name == "PROTOCOL_VERSION":
                follow_up = [self._build(name)]
            result = ACCEPTED if follow_up else self.personality.result_unknown_message
        elif command == M.MAV_CMD_DO_REPOSITION and self.personality.handles_reposition(via_int):
            lat, lon = p[4], p[5]  # COMMAND_INT x/y were scaled to degrees above
            result = self.personality.reposition(self, lat, lon, p[0], _int(p[1]))
        elif command == M.MAV_CMD_DO_CHANGE_SPEED and self.config.personality == "ardupilot":
            # Rover: the mode's desired speed (GUIDED and the navigating modes), kept until the mode changes.
            ok = self.mode in ArduPilotRover.position_modes and p[1] > 0
            if ok:
                self.speed_limit_m_s = float(p[1])
            result = ACCEPTED if ok else FAILED
        elif command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            result = ACCEPTED if self.change_mode("RTL") else FAILED
        elif command == M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN and _int(p[0]) == 1:
            if self.config.personality == "ardupilot":
                # GCS_Common.cpp: FAILED while armed, unless param6 (COMMAND_INT's y) carries the force value
                force = (msg.y if via_int else _int(p[5])) == ArduPilotRover.FORCE_REBOOT
                result = FAILED if self.armed and not force else ACCEPTED
            else:
                result = DENIED if self.armed else ACCEPTED
            if result == ACCEPTED:
                self._ack(port, msg, command, result)
                self.faults.reboot()
                return
        else:
            result = UNSUPPORTED
        self._ack(port, msg, command, result)
        for m in follow_up:
            self._emit(port, m)

    def _arm_disarm(self, arm: bool, force: bool) -> int:
        if not arm:
            self.armed = False
            self.statustext(M.MAV_SEVERITY_INFO, "Disarming motors" if self.config.personality == "ardupilot"
                            else "Disarmed by external command")
            return ACCEPTED
        if self.armed:
            return ACCEPTED
        if self.mode == "INITIALISING":
            return FAILED
        why = None if force else self.personality.can_arm(self)
        if why:
            self.statustext(M.MAV_SEVERITY_CRITICAL, why)
            return FAILED
        self.armed = True
        self.statustext(M.MAV_SEVERITY_INFO, "Arming motors" if self.config.personality == "ardupilot"
                        else "Armed by external command")
        return ACCEPTED

    def _set_interval(self, port: Port, msg_id: int, interval_us: float) -> int:
        name = M.mavlink_map[msg_id].msgname if msg_id in M.mavlink_map else None
        if name == "HEARTBEAT":
            return ACCEPTED  # the heartbeat stays at 1 Hz
        if name not in STREAMABLE or (name in RANGE_STREAMS and name not in self.personality.range_streams):
            return self.personality.result_unknown_message
        if interval_us < 0:
            port.intervals_s[name] = None
        elif interval_us == 0:
            port.intervals_s[name] = self._default_intervals().get(name)
        else:
            port.intervals_s[name] = max(interval_us * 1e-6, 0.001)
        port.next_due_s[name] = self.now_s
        return ACCEPTED


def _int(value: float, default: int = 0) -> int:
    """Command params are floats and clients send NaN for 'unused'."""
    return int(round(value)) if math.isfinite(value) else default


def _param_id(raw) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode(errors="replace")
    return raw.rstrip("\x00")


# Telemetry by message name: what _build sends on a stream or a REQUEST_MESSAGE.
_BUILDERS = {
    "HEARTBEAT": MockRover._heartbeat_msg,
    "GLOBAL_POSITION_INT": MockRover._global_position_msg,
    "LOCAL_POSITION_NED": MockRover._local_position_msg,
    "GPS_RAW_INT": MockRover._gps_raw_msg,
    "ATTITUDE": MockRover._attitude_msg,
    "VFR_HUD": MockRover._vfr_hud_msg,
    "SYS_STATUS": MockRover._sys_status_msg,
    "BATTERY_STATUS": MockRover._battery_status_msg,
    "HOME_POSITION": MockRover._home_position_msg,
    "GPS_GLOBAL_ORIGIN": MockRover._gps_global_origin_msg,
    "POSITION_TARGET_GLOBAL_INT": MockRover._position_target_msg,
    "SYSTEM_TIME": MockRover._system_time_msg,
    "EXTENDED_SYS_STATE": MockRover._extended_sys_state_msg,
    "AUTOPILOT_VERSION": MockRover._autopilot_version_msg,
    "PROTOCOL_VERSION": MockRover._protocol_version_msg,
    "MISSION_CURRENT": MockRover._mission_current_msg,
}
