"""Plausibility of what the autopilot reports, before it reaches the patrol (both adapters use it).

Every field must be finite, in its MAVLink range and physically possible for a rover; what is not is
dropped and counted by rule, and the log gets a line at the first drop of each rule and at every power of
ten after it, so a flood of bad frames cannot flood the log. Sans-IO.

Positions: a fix further from the last believed one than a rover can drive in the time between them is
dropped, unless fixes keep agreeing with each other there for JUMP_CONFIRM_S, which is what a real EKF
reset or GPS glitch recovery looks like, and what a spoofer interleaved with the real stream cannot do.
"""

from __future__ import annotations

import math
from collections import Counter

from companion.adapters import LinkNote
from companion.patrol import PositionDoubted

MAX_ROVER_SPEED_M_S = 20.0  # no ground rover this daemon drives goes faster
POSITION_NOISE_M = 5.0  # a GPS fix may wander this far between two fixes
JUMP_CONFIRM_S = 1.0
MAX_RANGE_CM = 65535
FRAMES_OBSTACLE_DISTANCE = (0, 1, 12)  # MAV_FRAME_GLOBAL, MAV_FRAME_LOCAL_NED, MAV_FRAME_BODY_FRD


def finite(*values: float) -> bool:
    for v in values:  # a loop, not all() over a generator: this runs for every message
        if not math.isfinite(v):
            return False
    return True


class InputGuard:
    def __init__(self):
        self.dropped: Counter[str] = Counter()
        self._fix: tuple[float, float, float] | None = None  # t_s, east_m, north_m of the last believed fix
        self._jump: tuple[float, float, float, float] | None = None  # first t_s, then t_s, east_m, north_m

    def drop(self, now_s: float, rule: str) -> list:
        """Count a dropped input; a LinkNote for the log at counts 1, 10, 100, ..."""
        self.dropped[rule] += 1
        count = self.dropped[rule]
        if count == 10 ** int(math.log10(count)):
            return [LinkNote(now_s, "dropped", f"{rule} ({count} so far)")]
        return []

    def forget_fix(self) -> None:
        """After a reboot the rover may have been moved: the next fix is believed wherever it is."""
        self._fix = self._jump = None

    @staticmethod
    def latlon_problem(lat_deg: float, lon_deg: float) -> str | None:
        if not finite(lat_deg, lon_deg) or abs(lat_deg) > 90.0 or abs(lon_deg) > 180.0:
            return "position outside the globe"
        return None

    def reject_position(self, now_s: float, east_m: float, north_m: float) -> list | None:
        """None when the fix is possible for a rover: it becomes the believed one. Otherwise the events that
        say it was dropped: a jump also puts the believed position in doubt (PositionDoubted), since the
        rover may really be there; a fix that is not finite says nothing about where it is."""
        if not finite(east_m, north_m):
            return self.drop(now_s, "position not finite")
        if self._jumped(now_s, east_m, north_m):
            return [PositionDoubted(now_s), *self.drop(now_s, "position jump no rover can make")]
        return None

    def _jumped(self, now_s: float, east_m: float, north_m: float) -> bool:
        if self._fix is None or self._reachable(self._fix, now_s, east_m, north_m):
            self._fix, self._jump = (now_s, east_m, north_m), None
            return False
        if self._jump is not None and self._reachable(self._jump[1:], now_s, east_m, north_m):
            if now_s - self._jump[0] >= JUMP_CONFIRM_S:
                self._fix, self._jump = (now_s, east_m, north_m), None
                return False
            self._jump = (self._jump[0], now_s, east_m, north_m)
        else:
            self._jump = (now_s, now_s, east_m, north_m)
        return True

    @staticmethod
    def _reachable(fix: tuple[float, float, float], now_s: float, east_m: float, north_m: float) -> bool:
        t_s, e, n = fix
        return math.hypot(east_m - e, north_m - n) <= POSITION_NOISE_M + MAX_ROVER_SPEED_M_S * abs(now_s - t_s)

    @staticmethod
    def speed_problem(vel_north_cm_s: float, vel_east_cm_s: float) -> str | None:
        if not finite(vel_north_cm_s, vel_east_cm_s) or math.hypot(vel_north_cm_s, vel_east_cm_s) / 100.0 > \
                MAX_ROVER_SPEED_M_S:
            return "ground speed no rover can make"
        return None

    @staticmethod
    def yaw_problem(yaw_rad: float) -> str | None:
        if not finite(yaw_rad) or abs(yaw_rad) > 2 * math.pi:
            return "yaw not finite or beyond a full turn"
        return None

    @staticmethod
    def distance_sensor_problem(current_cm: float, min_cm: float, max_cm: float, fov_rad: float) -> str | None:
        if not finite(current_cm, min_cm, max_cm, fov_rad):
            return "DISTANCE_SENSOR field not finite"
        if not 0 <= min_cm < max_cm <= MAX_RANGE_CM or not 0 <= current_cm <= MAX_RANGE_CM:
            return "DISTANCE_SENSOR range negative or inverted"
        if not 0.0 <= fov_rad <= 2 * math.pi:
            return "DISTANCE_SENSOR field of view beyond a full turn"
        return None

    @staticmethod
    def obstacle_distance_problem(distances_cm, increment_deg: float, increment_f_deg: float,
                                  angle_offset_deg: float, min_cm: float, max_cm: float, frame: int) -> str | None:
        if not finite(increment_deg, increment_f_deg, angle_offset_deg, min_cm, max_cm, *distances_cm):
            return "OBSTACLE_DISTANCE field not finite"
        if not 0 <= min_cm < max_cm <= MAX_RANGE_CM or any(not 0 <= d <= MAX_RANGE_CM for d in distances_cm):
            return "OBSTACLE_DISTANCE range negative or inverted"
        step = increment_f_deg if increment_f_deg > 0 else increment_deg
        if not 0 < step <= 360.0 or increment_f_deg < 0 or increment_deg < 0 or abs(angle_offset_deg) > 360.0:
            return "OBSTACLE_DISTANCE sectors not within one turn"
        if frame not in FRAMES_OBSTACLE_DISTANCE:
            return "OBSTACLE_DISTANCE in an unknown frame"
        return None
