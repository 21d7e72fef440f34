"""How fast a rover that sees only along its nose may take a curve.

A forward beam looks along the tangent while the path bends away from it: something on the path at arc
length s lies about k s^2 / 2 to the side of the beam (k the path's curvature), so an obstacle SEEN_HALF_M
either side of its centre comes into the beam only from sqrt(2 SEEN_HALF_M / k) ahead. The rover must stop
within that, less the body's reach. On a straight path the beam's range is the limit and nothing here
slows the rover. (On real ArduPilot a car at 1 m/s curving onto one of SITL's posts first saw it 0.7 m
ahead and drove through it.)

Sans-IO: distances in metres, speeds in m/s.
"""

from __future__ import annotations

import math

import numpy as np

SEEN_HALF_M = 0.75  # an obstacle at least 1.5 m across is seen in time (SITL's posts are two)
REACTION_S = 0.5  # the daemon's tick and Rover's speed controller answer about this late ...
BRAKE_M_S2 = 1.0  # ... then it brakes at about this (bench/bench_mock_response.py)
MIN_SPEED_M_S = 0.3  # slower than this a car's turn-rate controller barely steers (docs/real-autopilots.md)
CURVE_STEP_M = 0.3  # the path's heading is taken over chords this long


def visible_m(curvature_1_m: float) -> float:
    """How far along a curve of this curvature an obstacle SEEN_HALF_M across its centre is in the beam."""
    return math.inf if curvature_1_m <= 1e-9 else math.sqrt(2.0 * SEEN_HALF_M / curvature_1_m)


def curve_speed_m_s(curvature_1_m: float, reach_m: float, speed_m_s: float) -> float:
    """The fastest speed (at most speed_m_s, at least MIN_SPEED_M_S) that stops within what the beam shows of a
    curve: reaction plus braking no longer than visible_m less the body's reach."""
    room_m = visible_m(curvature_1_m) - reach_m
    if not math.isfinite(room_m):
        return speed_m_s
    fits = BRAKE_M_S2 * (math.sqrt(REACTION_S ** 2 + 2.0 * max(room_m, 0.0) / BRAKE_M_S2) - REACTION_S)
    return min(speed_m_s, max(MIN_SPEED_M_S, fits))


def max_curvature_1_m(path: np.ndarray) -> float:
    """The largest curvature of a polyline (N x 2, east and north), its heading taken over CURVE_STEP_M chords;
    0 for a path too short to bend."""
    if len(path) < 2:
        return 0.0
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
    if along[-1] < 2 * CURVE_STEP_M:
        return 0.0
    s = np.arange(0.0, along[-1] + 1e-9, CURVE_STEP_M)
    points = np.column_stack([np.interp(s, along, path[:, 0]), np.interp(s, along, path[:, 1])])
    step = np.diff(points, axis=0)
    heading = np.unwrap(np.arctan2(step[:, 1], step[:, 0]))
    return float(np.abs(np.diff(heading)).max() / CURVE_STEP_M) if len(heading) > 1 else 0.0
