"""ArduPilot Rover's own simple avoidance against its proximity sensor, as it changes the speed GUIDED asks for.

libraries/AC_Avoidance/AC_Avoid.cpp: `adjust_speed` turns the speed along the heading into a velocity,
`adjust_velocity_proximity` (Rover's AVOID_BEHAVE default is BEHAVIOR_STOP) stops the velocity short of an
obstacle whose margin the stopping path would cross, and every sector closer than AVOID_MARGIN less
AVOID_BACKUP_DZ adds a velocity away from it (`calc_backup_velocity_2D`, summed per quadrant, at most
AVOID_BACKUP_SPD); the result is a speed along the heading again, negative when it points backwards. Rover
calls it with kP 0 and half its deceleration limit (Mode::calc_throttle; AR_PosControl for position targets).
On real SITL with its 360 degree lidar this backed a skid-steer away from a post within 2 m whenever the
daemon turned it, for a whole run.
"""

from __future__ import annotations

import math

import numpy as np

AVOID_USE_PROXIMITY = 2  # AVOID_ENABLE's bit (AC_Avoid.h)
SECTOR_RAD = math.radians(45.0)  # the proximity sectors, 0..7 clockwise from the nose
BACKUP_ACCEL_SHARE = 0.4  # calc_backup_velocity_2D backs away at 0.4 x the acceleration
STOP_SLACK_M = 0.02  # adjust_velocity_proximity's 2 cm beyond the stopping point plus margin


def _quadrant_sum(vectors: list[np.ndarray]) -> np.ndarray:
    """find_max_quadrant_velocity: the largest component of the vectors in each of the four quadrants, summed."""
    total = np.zeros(2)
    for axis in (0, 1):
        components = [v[axis] for v in vectors]
        total[axis] = max([c for c in components if c > 0], default=0.0) + min(
            [c for c in components if c < 0], default=0.0)
    return total


def adjusted_speed(speed_m_s: float, yaw_rad: float, sectors_m: np.ndarray, margin_m: float, backup_max_m_s: float,
                   deadzone_m: float, accel_m_s2: float) -> float:
    """The speed along the heading (negative: backwards) once AC_Avoid has changed speed_m_s. sectors_m: the 8
    proximity distances (inf where nothing is seen); yaw_rad ENU."""
    heading = np.array([math.cos(yaw_rad), math.sin(yaw_rad)])
    velocity = heading * speed_m_s
    safe = velocity.copy()
    backups = []
    moving = abs(speed_m_s) > 1e-9
    if moving:
        direction = velocity / abs(speed_m_s)
        reach_m = margin_m + STOP_SLACK_M + speed_m_s ** 2 / (2 * accel_m_s2)
    for i, distance_m in enumerate(sectors_m):
        if not math.isfinite(distance_m) or distance_m <= 0:
            continue
        bearing = yaw_rad - i * SECTOR_RAD
        towards = np.array([math.cos(bearing), math.sin(bearing)])
        breach_m = margin_m - distance_m
        if breach_m > deadzone_m:
            backups.append(-towards * math.sqrt(2 * breach_m * BACKUP_ACCEL_SHARE * accel_m_s2))
        if not moving:
            continue
        obstacle = towards * distance_m
        along = float(obstacle @ direction)
        closest = direction * min(max(along, 0.0), reach_m)
        if along <= 0 or np.hypot(*(obstacle - closest)) > margin_m:
            continue  # the stretch to the stopping point does not come within the margin of it
        if distance_m <= margin_m:
            safe = np.zeros(2)
        else:
            limit = math.sqrt(2 * (distance_m - margin_m) * accel_m_s2)
            towards_speed = float(safe @ towards)
            if towards_speed > limit:
                safe = safe + towards * (limit - towards_speed)
    backup = _quadrant_sum(backups) if backups else np.zeros(2)
    length = float(np.hypot(*backup))
    if length > 0 and backup_max_m_s > 0:
        backup *= min(1.0, backup_max_m_s / length)
        safe = np.array([max(s, b) if b > 0 else min(s, b) if b < 0 else s for s, b in zip(safe, backup)])
        backwards = float(safe @ heading) < 0
        return -float(np.hypot(*safe)) if backwards else float(np.hypot(*safe))
    return math.copysign(float(np.hypot(*safe)), speed_m_s) if moving else 0.0
