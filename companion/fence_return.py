"""The way back in for a rover that a curve or a manoeuvre carried just past the fence.

Outside the fence no plan starts (safety invariant 3), and a rover left standing there stays there for
good. One only a little way out (at most RETURN_MAX_M beyond the fence; further is a position jump or a
push, not an overshoot) is brought back in by motions that never take it further out: a skid-steer turns
on the spot to face the inside and drives in; a car facing out backs up if it can, its nose swinging
towards the inside (the first leg of a three-point turn: its tail goes in until it lies along the fence),
and facing in or along it drives forward, swinging towards the inside; a car that cannot reverse and faces
out stands. A car is done only once it no longer faces out: put back inside facing out, the turn round
to its next target would take it out again. The motion is checked against the obstacle memory; a blocked
one stops the rover instead.

Sans-IO; ENU, yaw from east counter-clockwise.
"""

from __future__ import annotations

import math

from companion.avoidance import STOP, Drive, Heading, Steering, TurnOnSpot, TURN_RATE_RAD_S
from companion.obstacle_memory import ObstacleMemory, arc_path, straight_path
from geo.angles import wrap_pi
from geo.fence import Fence

RETURN_MAX_M = 3.0
RETURN_SPEED_M_S = 0.4
FACING_RAD = math.radians(20.0)  # a skid-steer drives in once its nose points this close to the inside
CHECK_M = 1.0  # the motion is checked against the memory this far


def way_back_in(fence: Fence, memory: ObstacleMemory, t_s: float, east_m: float, north_m: float, yaw_rad: float,
                steering: Steering, can_reverse: bool, turn_radius_m: float) -> TurnOnSpot | Heading | Drive:
    """The motion that brings the rover back towards the inside of the fence, or a stop."""
    inward_e, inward_n = fence.inward_normal(east_m, north_m)
    inward = math.atan2(inward_n, inward_e)
    off = wrap_pi(inward - yaw_rad)
    if steering is Steering.SKID:
        if abs(off) > FACING_RAD:
            return TurnOnSpot(math.copysign(TURN_RATE_RAD_S, off))
        path = straight_path(east_m, north_m, inward, CHECK_M)
        return STOP if memory.path_blocked(t_s, path) else Heading(inward, RETURN_SPEED_M_S)
    forward = not faces_out(fence, east_m, north_m, yaw_rad)
    if not forward and not can_reverse:
        return STOP
    # Either way the nose swings towards the inside: backing up, the tail then turns from the inside towards
    # along the fence, so the rover never goes further out.
    turn = math.copysign(1.0, off) if abs(off) > FACING_RAD else 0.0
    speed_sign = 1.0 if forward else -1.0
    if turn:
        path = arc_path(east_m, north_m, yaw_rad, turn_radius_m, speed_sign, turn, CHECK_M / turn_radius_m)
    else:
        path = straight_path(east_m, north_m, yaw_rad, speed_sign * CHECK_M)
    if memory.path_blocked(t_s, path):
        return STOP
    return Drive(speed_sign * RETURN_SPEED_M_S, turn * RETURN_SPEED_M_S / turn_radius_m)


def faces_out(fence: Fence, east_m: float, north_m: float, yaw_rad: float) -> bool:
    """The nose points away from the inside of the fence (more than a right angle from the way in)."""
    inward_e, inward_n = fence.inward_normal(east_m, north_m)
    return abs(wrap_pi(math.atan2(inward_n, inward_e) - yaw_rad)) > math.pi / 2
