"""Obstacle avoidance of the paper's section 4.2 / Figure 11, as a small sans-IO state machine.

A return in the sector ahead closer than the trigger distance: stop, turn left on the spot until the
sector ahead is clear beyond the clear distance, drive straight on a short way, then hand back to the
planner, which re-seeds the chaos from where the rover is. Unknown range data (stale) freezes the rover
in whatever phase it is in; a new obstacle while moving on starts the manoeuvre again.

ENU conventions: yaw_rad from east counter-clockwise, so a left turn is a positive yaw rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from companion.obstacles import Sector, SectorView

STOPPED_SPEED_M_S = 0.1
STOP_TIMEOUT_S = 3.0  # a rover that reports a small creep still turns after this long
STUCK_S = 3.0  # moving on without getting anywhere for this long (pushing against something): turn again
TURN_RATE_RAD_S = math.radians(45.0)
FULL_TURN_RAD = 2 * math.pi


@dataclass(frozen=True)
class TurnOnSpot:
    """Stand still and turn at yaw_rate_rad_s (ENU: positive = left); a rate of 0 brakes to a stop."""

    yaw_rate_rad_s: float


@dataclass(frozen=True)
class Heading:
    """Drive along yaw_rad (ENU) at speed_m_s."""

    yaw_rad: float
    speed_m_s: float


STOP = TurnOnSpot(0.0)


class Phase(Enum):
    STOPPING = "stopping"
    TURNING = "turning"
    MOVING_ON = "moving_on"
    DONE = "done"


def _wrap_pi(angle_rad: float) -> float:
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi


class Avoidance:
    """One avoidance manoeuvre; `step` once per control tick until `phase` is DONE."""

    def __init__(self, now_s: float, speed_m_s: float, move_on_m: float):
        self.phase = Phase.STOPPING
        self.started_s = now_s
        self._speed_m_s = speed_m_s
        self._move_on_m = move_on_m
        self._phase_since_s = now_s
        self._turned_rad = 0.0
        self._last_yaw_rad: float | None = None
        self._heading_rad = 0.0
        self._from: tuple[float, float] = (0.0, 0.0)
        self._moving_s = now_s  # last time the rover was seen moving while moving on
        self.turns = 0  # stop-turn cycles, for the log

    def _enter(self, phase: Phase, now_s: float) -> None:
        self.phase = phase
        self._phase_since_s = now_s

    def step(self, now_s: float, ahead: SectorView, east_m: float, north_m: float, yaw_rad: float,
             speed_m_s: float) -> TurnOnSpot | Heading | None:
        """The motion command for this tick; None once DONE."""
        if self.phase is Phase.STOPPING:
            if abs(speed_m_s) < STOPPED_SPEED_M_S or now_s - self._phase_since_s >= STOP_TIMEOUT_S:
                self._enter(Phase.TURNING, now_s)
                self._turned_rad = 0.0
                self._last_yaw_rad = yaw_rad
                self.turns += 1
            else:
                return STOP
        if self.phase is Phase.TURNING:
            self._turned_rad += abs(_wrap_pi(yaw_rad - self._last_yaw_rad))
            self._last_yaw_rad = yaw_rad
            # Boxed in: after a full turn without a clear view, any opening wider than the trigger will do.
            good_enough = ahead.state is Sector.CLEAR or (
                self._turned_rad >= FULL_TURN_RAD and ahead.state is Sector.NEAR)
            if ahead.state is Sector.UNKNOWN:
                return STOP
            if not good_enough:
                return TurnOnSpot(TURN_RATE_RAD_S)
            self._enter(Phase.MOVING_ON, now_s)
            self._moving_s = now_s
            self._heading_rad = yaw_rad
            self._from = (east_m, north_m)
        if self.phase is Phase.MOVING_ON:
            if ahead.state is Sector.BLOCKED:
                self._enter(Phase.STOPPING, now_s)
                return STOP
            if ahead.state is Sector.UNKNOWN:
                return STOP
            if math.hypot(east_m - self._from[0], north_m - self._from[1]) < self._move_on_m:
                if abs(speed_m_s) >= STOPPED_SPEED_M_S:
                    self._moving_s = now_s
                elif now_s - self._moving_s >= STUCK_S:
                    self._enter(Phase.STOPPING, now_s)
                    return STOP
                return Heading(self._heading_rad, self._speed_m_s)
            self._enter(Phase.DONE, now_s)
        return None
