"""PX4's messages to patrol events, sans-IO: what the mavsdk driver (companion.adapters.px4) hands over from
MavlinkDirect, decoded and checked without an event loop. A reboot seen here sets `streams_wanted`, which
the driver acts on."""

from __future__ import annotations

import json
import math

from companion.adapters import LinkNote
from companion.adapters.autopilot_view import AutopilotView
from companion.patrol import DistanceSensor, Heartbeat, NavStatus, ObstacleDistance, Position
from geo.angles import enu_yaw_from_ned
from geo.enu import GeoPoint, LocalFrame

OFFBOARD_MAIN = 6
MODE_NAMES = {(1, 0): "MANUAL", (2, 0): "ALTCTL", (3, 0): "POSCTL", (4, 2): "TAKEOFF", (4, 3): "HOLD",
              (4, 4): "MISSION", (4, 5): "RTL", (4, 6): "LAND", (5, 0): "ACRO", (6, 0): "OFFBOARD",
              (7, 0): "STABILIZED"}
MESSAGES = ("HEARTBEAT", "GLOBAL_POSITION_INT", "ATTITUDE", "GPS_RAW_INT", "HOME_POSITION", "GPS_GLOBAL_ORIGIN",
            "DISTANCE_SENSOR", "OBSTACLE_DISTANCE", "STATUSTEXT")  # what the driver subscribes to
MAV_TYPE_GROUND_ROVER = 10
MAV_AUTOPILOT_PX4 = 12


class Px4Decoder(AutopilotView):
    def __init__(self, frame: LocalFrame):
        super().__init__()
        self.frame = frame
        self.pose: Position | None = None  # the last position decoded
        self.ekf_frame: LocalFrame | None = None  # PX4's local NED origin, once GPS_GLOBAL_ORIGIN is heard
        self.streams_wanted = False

    def take_streams_wanted(self) -> bool:
        wanted, self.streams_wanted = self.streams_wanted, False
        return wanted

    def input_report(self) -> dict[str, int]:
        """Input dropped so far, by rule (for the run's summary)."""
        return dict(self.guard.dropped)

    def _request_streams_again(self, now_s: float) -> None:
        self.streams_wanted = True

    def decode_json(self, name: str, fields_json: str, now_s: float) -> list:
        """A message as mavsdk's MavlinkDirect hands it over (its fields as JSON)."""
        try:
            return self.decode(name, json.loads(fields_json), now_s)
        except (ValueError, TypeError, KeyError, OverflowError) as exc:
            return self.guard.drop(now_s, f"{name} fields unreadable ({type(exc).__name__})")

    def decode(self, name: str, f: dict, now_s: float) -> list:
        events, believed = self._check_boot(name, f.get("time_boot_ms"), now_s)
        if not believed:
            return events
        problem = self._problem(name, f)
        if problem:
            return events + self.guard.drop(now_s, problem)
        if name == "HEARTBEAT":
            mode = int(f["custom_mode"])
            main, sub = (mode >> 16) & 0xFF, (mode >> 24) & 0xFF
            armed = bool(int(f["base_mode"]) & 128)
            events.append(Heartbeat(now_s, main == OFFBOARD_MAIN, MODE_NAMES.get((main, sub if main == 4 else 0),
                                                                                   f"{main}.{sub}"), armed))
        elif name == "ATTITUDE":
            self._yaw_ned_rad = float(f["yaw"])
            if "time_boot_ms" in f:
                self._track.attitude(int(f["time_boot_ms"]), self._yaw_ned_rad, float(f.get("yawspeed", 0.0)))
        elif name == "GLOBAL_POSITION_INT" and (f["lat"] or f["lon"]) and self._yaw_ned_rad is not None:
            east, north, _ = self.frame.to_enu(f["lat"] * 1e-7, f["lon"] * 1e-7)
            rejected = self.guard.reject_position(now_s, float(east), float(north))
            if rejected is not None:
                return events + rejected
            if "time_boot_ms" in f:
                self._track.position(int(f["time_boot_ms"]), float(east), float(north), f["vy"] / 100.0,
                                     f["vx"] / 100.0)
            yaw = enu_yaw_from_ned(self._yaw_ned_rad)
            self.pose = Position(now_s, float(east), float(north), yaw, math.hypot(f["vx"], f["vy"]) / 100.0)
            events.append(self.pose)
        elif name == "GPS_RAW_INT":
            self._fix_ok = int(f["fix_type"]) >= 3
            events.append(NavStatus(now_s, self._fix_ok, self._origin_known))
        elif name in ("HOME_POSITION", "GPS_GLOBAL_ORIGIN"):
            if name == "GPS_GLOBAL_ORIGIN":
                self.ekf_frame = LocalFrame(GeoPoint(f["latitude"] * 1e-7, f["longitude"] * 1e-7,
                                                      f.get("altitude", 0) * 1e-3))
            if not self._origin_known:
                self._origin_known = True
                events.append(NavStatus(now_s, self._fix_ok, True))
        elif name == "DISTANCE_SENSOR":
            events.append(DistanceSensor(now_s, int(f["id"]), int(f["orientation"]), int(f["current_distance"]),
                                         int(f["min_distance"]), int(f["max_distance"]),
                                         float(f.get("horizontal_fov", 0.0)), self._measured_at(f)))
        elif name == "OBSTACLE_DISTANCE":
            events.append(ObstacleDistance(now_s, tuple(int(d) for d in f["distances"]), float(f["increment"]),
                                           float(f.get("increment_f", 0.0)), float(f.get("angle_offset", 0.0)),
                                           int(f["min_distance"]), int(f["max_distance"]), int(f.get("frame", 0)),
                                           self._track.at_usec(int(f.get("time_usec", -1)))))
        elif name == "STATUSTEXT":
            events.append(LinkNote(now_s, "autopilot", str(f.get("text", ""))))
        return events

    def _measured_at(self, f: dict):
        return self._track.at(int(f["time_boot_ms"])) if "time_boot_ms" in f else None

    def _problem(self, name: str, f: dict) -> str | None:
        g = self.guard
        if name == "HEARTBEAT":
            if int(f.get("type", MAV_TYPE_GROUND_ROVER)) != MAV_TYPE_GROUND_ROVER or \
                    int(f.get("autopilot", MAV_AUTOPILOT_PX4)) != MAV_AUTOPILOT_PX4:
                return f"HEARTBEAT from the autopilot's ids as type {f.get('type')} autopilot {f.get('autopilot')}"
            return None
        if name == "GLOBAL_POSITION_INT":
            return g.latlon_problem(f["lat"] * 1e-7, f["lon"] * 1e-7) or g.speed_problem(f["vx"], f["vy"])
        if name == "ATTITUDE":
            return g.yaw_problem(float(f["yaw"]))
        if name == "GPS_GLOBAL_ORIGIN":
            return g.latlon_problem(f["latitude"] * 1e-7, f["longitude"] * 1e-7)
        if name == "DISTANCE_SENSOR":
            return g.distance_sensor_problem(float(f["current_distance"]), float(f["min_distance"]),
                                             float(f["max_distance"]), float(f.get("horizontal_fov", 0.0)))
        if name == "OBSTACLE_DISTANCE":
            return g.obstacle_distance_problem([float(d) for d in f["distances"]], float(f["increment"]),
                                               float(f.get("increment_f", 0.0)), float(f.get("angle_offset", 0.0)),
                                               float(f["min_distance"]), float(f["max_distance"]),
                                               int(f.get("frame", 0)))
        return None
