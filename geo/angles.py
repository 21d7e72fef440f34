"""Angles: wrapped to [-pi, pi), and yaw between the core's ENU (from east, counter-clockwise) and
MAVLink's NED (from north, clockwise)."""

from __future__ import annotations

import math


def wrap_pi(angle_rad):
    """angle_rad (a float or a numpy array) wrapped to [-pi, pi)."""
    return (angle_rad + math.pi) % math.tau - math.pi


def enu_yaw_from_ned(yaw_ned_rad: float) -> float:
    """A NED yaw (from north, clockwise) as an ENU one (from east, counter-clockwise), wrapped."""
    return wrap_pi(math.pi / 2 - yaw_ned_rad)


def ned_yaw_from_enu(yaw_enu_rad: float) -> float:
    """An ENU yaw as a NED one, wrapped: the same reflection about the north-east diagonal."""
    return wrap_pi(math.pi / 2 - yaw_enu_rad)


def compass_deg(yaw_enu_rad: float) -> float:
    """An ENU yaw as a compass heading in degrees, [0, 360)."""
    return math.degrees(math.pi / 2 - yaw_enu_rad) % 360.0
