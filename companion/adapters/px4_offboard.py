"""What a patrol intent becomes in PX4 Offboard, sans-IO: one of the three setpoints mavsdk's Offboard plugin
sends (MAVSDK `offboard_impl.cpp`), worked out the same way for the mavsdk driver (companion.adapters.px4)
and for the lockstep codec (companion.adapters.px4_codec).

PX4 rovers take position and velocity setpoints only (no yaw-rate-only target, which PX4 rejects as invalid
and counts as no setpoint): a turn on the spot is a slow velocity pointing 75 degrees to the side, which a
differential rover pivots towards; a forward arc is a velocity pointing ahead of the nose by the turn rate
times ARC_LEAD_S; a stop is a position setpoint where the rover stood when it was asked to stop. Velocities
cannot make a PX4 rover reverse (an Ackermann one circles forward instead), so a backwards Drive is read as
a stop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.avoidance import STOP, Drive, Heading, TurnOnSpot
from companion.patrol import Position, PositionTarget
from geo.angles import compass_deg
from geo.enu import LocalFrame

TURN_SPEED_M_S = 0.1  # a slow velocity this far to the side makes a differential rover pivot on the spot
TURN_ANGLE_RAD = math.radians(75.0)  # beyond its pivot angle (60 deg), short of overshooting the turn
ARC_LEAD_S = 1.0  # an arc's velocity points where the turn rate would bring the nose this much later
ARC_MAX_RAD = math.radians(60.0)

SETPOINT_INTENTS = (PositionTarget, TurnOnSpot, Heading, Drive)


@dataclass(frozen=True)
class GlobalTarget:
    """mavsdk `set_position_global`: SET_POSITION_TARGET_GLOBAL_INT, altitude relative to home."""

    lat_deg: float
    lon_deg: float
    yaw_deg: float  # compass


@dataclass(frozen=True)
class LocalTarget:
    """mavsdk `set_position_velocity_ned`: SET_POSITION_TARGET_LOCAL_NED about PX4's EKF origin, the path's
    velocity as feed-forward."""

    north_m: float
    east_m: float
    vel_north_m_s: float
    vel_east_m_s: float
    yaw_deg: float


@dataclass(frozen=True)
class VelocityTarget:
    """mavsdk `set_velocity_ned`: SET_POSITION_TARGET_LOCAL_NED with the position ignored."""

    vel_north_m_s: float
    vel_east_m_s: float
    yaw_deg: float


def arc_heading(yaw_rad: float, intent: Drive) -> float:
    """The ENU heading a PX4 velocity setpoint points along to drive a forward arc at the intent's rate."""
    return yaw_rad + max(-ARC_MAX_RAD, min(ARC_MAX_RAD, intent.yaw_rate_rad_s * ARC_LEAD_S))


def _velocity(yaw_enu_rad: float, speed_m_s: float) -> VelocityTarget:
    return VelocityTarget(speed_m_s * math.sin(yaw_enu_rad), speed_m_s * math.cos(yaw_enu_rad), compass_deg(yaw_enu_rad))


class OffboardSetpoints:
    """Intents to Offboard setpoints. It remembers one thing: where a stop began, since a hold target that
    followed the rover would drag it along."""

    def __init__(self) -> None:
        self._stop_at: Position | None = None

    def setpoint(self, intent, pose: Position | None, frame: LocalFrame, ekf_frame: LocalFrame | None):
        """The setpoint for a motion intent, None when there is none to send (no pose yet to aim from)."""
        if isinstance(intent, Drive) and intent.speed_m_s <= 0:
            intent = STOP
        if not (isinstance(intent, TurnOnSpot) and intent.yaw_rate_rad_s == 0.0):
            self._stop_at = None
        match intent:
            case PositionTarget() if ekf_frame is not None:
                lat, lon, _ = frame.to_geodetic(intent.east_m, intent.north_m)
                east, north, _ = ekf_frame.to_enu(lat, lon)
                return LocalTarget(float(north), float(east), intent.vel_north_m_s, intent.vel_east_m_s,
                                   compass_deg(intent.yaw_rad))
            case PositionTarget():
                return self._global(frame, intent.east_m, intent.north_m, intent.yaw_rad)
            case TurnOnSpot() if intent.yaw_rate_rad_s == 0.0 and pose is not None:
                if self._stop_at is None:
                    self._stop_at = pose
                return self._global(frame, self._stop_at.east_m, self._stop_at.north_m, self._stop_at.yaw_rad)
            case TurnOnSpot() if pose is not None:
                return _velocity(pose.yaw_rad + math.copysign(TURN_ANGLE_RAD, intent.yaw_rate_rad_s), TURN_SPEED_M_S)
            case Heading():
                return _velocity(intent.yaw_rad, intent.speed_m_s)
            case Drive() if pose is not None:
                return _velocity(arc_heading(pose.yaw_rad, intent), intent.speed_m_s)
        return None

    @staticmethod
    def _global(frame: LocalFrame, east_m: float, north_m: float, yaw_enu_rad: float) -> GlobalTarget:
        lat, lon, _ = frame.to_geodetic(east_m, north_m)
        return GlobalTarget(float(lat), float(lon), compass_deg(yaw_enu_rad))
