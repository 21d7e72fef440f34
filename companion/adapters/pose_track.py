"""Where the rover was at a moment of the autopilot's clock: the pose a range message was measured from.

Position and attitude come as streams of their own, each stamped with time_boot_ms and each up to a stream
period old when a range message arrives. Turning at 45 deg/s, a yaw 0.1 s old puts a return 3 m away 0.24 m
to one side of where it is, and paints free ground the beam never crossed. So the last position is carried
to the range message's own stamp by the velocity it came with, and the last yaw by the yaw rate, over at
most MAX_CARRY_S; beyond that (or without both) the pose is not known. Sans-IO; ENU out, NED in as sent.
"""

from __future__ import annotations

import math

from companion.patrol import MeasuredFrom

MAX_CARRY_S = 0.5
BOOT_MS_WRAP = 2**32  # time_boot_ms is a uint32


class PoseTrack:
    def __init__(self):
        self._attitude: tuple[int, float, float] | None = None  # (boot_ms, ENU yaw, ENU yaw rate)
        self._position: tuple[int, float, float, float, float] | None = None  # (boot_ms, e, n, v_e, v_n)

    def attitude(self, boot_ms: int, yaw_ned_rad: float, yawspeed_ned_rad_s: float) -> None:
        rate = -yawspeed_ned_rad_s if math.isfinite(yawspeed_ned_rad_s) else 0.0  # NED turns clockwise-positive
        self._attitude = (boot_ms, math.pi / 2 - yaw_ned_rad, rate)

    def position(self, boot_ms: int, east_m: float, north_m: float, vel_east_m_s: float,
                 vel_north_m_s: float) -> None:
        self._position = (boot_ms, east_m, north_m, vel_east_m_s, vel_north_m_s)

    def forget(self) -> None:
        """A reboot: the samples belong to a clock that has gone."""
        self._attitude = self._position = None

    def at(self, boot_ms: int) -> MeasuredFrom | None:
        """The pose at boot_ms, carried from the last samples; None if either is missing or too far off."""
        if self._attitude is None or self._position is None:
            return None
        yaw_ms, yaw, rate = self._attitude
        pos_ms, east, north, v_east, v_north = self._position
        yaw_dt, pos_dt = _seconds_between(yaw_ms, boot_ms), _seconds_between(pos_ms, boot_ms)
        if abs(yaw_dt) > MAX_CARRY_S or abs(pos_dt) > MAX_CARRY_S:
            return None
        return MeasuredFrom(east + v_east * pos_dt, north + v_north * pos_dt, yaw + rate * yaw_dt)

    def at_usec(self, time_usec: int) -> MeasuredFrom | None:
        """The same for a time_usec stamp (OBSTACLE_DISTANCE), which may be since boot or UNIX time: only the
        first says when on the autopilot's clock."""
        if not 0 <= time_usec < BOOT_MS_WRAP * 1000:
            return None
        return self.at(time_usec // 1000)


def _seconds_between(from_ms: int, to_ms: int) -> float:
    """to_ms - from_ms on the wrapping uint32 clock, in seconds."""
    return ((to_ms - from_ms + BOOT_MS_WRAP // 2) % BOOT_MS_WRAP - BOOT_MS_WRAP // 2) / 1000.0
