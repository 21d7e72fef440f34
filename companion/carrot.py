"""A carrot a car can chase: a position target no tighter to reach than the rover's smallest turn.

A rover's position controller steers towards its target much as pure pursuit does: from the rover's pose, a
target at distance L and bearing alpha off the nose asks for the arc through both, of curvature
2 sin(alpha) / L. An Ackermann rover turns no tighter than 1 / turn_radius_m, so where the path bends harder
than that (Chen's tight loops, a switch) the carrot is swung towards the nose, at the same distance, until
its arc is the tightest the rover can drive. The rover then turns at full lock and the patrol's progress
tracking catches up with the path (or re-seeds from where the rover is), instead of the autopilot being
asked for a turn it cannot make. All in ENU; yaw counter-clockwise from east.
"""

from __future__ import annotations

import dataclasses
import math

from geo.angles import wrap_pi

MIN_DISTANCE_M = 0.2  # a target this close asks for no turn worth limiting


def turn_centre(pose, turn_radius_m: float, side: float) -> tuple[float, float]:
    """The centre of the tightest turn to `side` (+1 left, -1 right) from the pose."""
    a = pose.yaw_rad + side * math.pi / 2
    return pose.east_m + turn_radius_m * math.cos(a), pose.north_m + turn_radius_m * math.sin(a)


def asked_curvature(pose, east_m: float, north_m: float) -> float:
    """The signed curvature (1/m, positive to the left) of the arc from the pose (east_m, north_m, yaw_rad)
    through the point."""
    de, dn = east_m - pose.east_m, north_m - pose.north_m
    distance_m = math.hypot(de, dn)
    if distance_m < 1e-9:
        return 0.0
    alpha = math.atan2(dn, de) - pose.yaw_rad
    return 2.0 * math.sin(alpha) / distance_m


def within_turn_radius(pose, target, turn_radius_m: float, side: float | None = None):
    """The target (a patrol PositionTarget), or where it would lie swung towards the nose so that reaching it
    needs no turn tighter than turn_radius_m; its velocity and yaw swung by the same angle. The swing goes
    to the side the target lies on, or to `side` (+1 left, -1 right) if given: a target behind can be
    reached turning either way."""
    de, dn = target.east_m - pose.east_m, target.north_m - pose.north_m
    distance_m = math.hypot(de, dn)
    if distance_m < MIN_DISTANCE_M:
        return target
    alpha = wrap_pi(math.atan2(dn, de) - pose.yaw_rad)
    alpha_max = math.asin(min(1.0, distance_m / (2.0 * turn_radius_m)))
    if abs(alpha) <= alpha_max:
        return target
    if side is not None and side * alpha < 0:
        alpha += math.copysign(2 * math.pi, side)  # the same bearing, reached the other way round
    swing = math.copysign(alpha_max, alpha) - alpha
    bearing = pose.yaw_rad + alpha + swing
    c, s = math.cos(swing), math.sin(swing)
    return dataclasses.replace(
        target, east_m=pose.east_m + distance_m * math.cos(bearing), north_m=pose.north_m + distance_m * math.sin(bearing),
        vel_east_m_s=c * target.vel_east_m_s - s * target.vel_north_m_s,
        vel_north_m_s=s * target.vel_east_m_s + c * target.vel_north_m_s,
        yaw_rad=wrap_pi(target.yaw_rad + swing))
