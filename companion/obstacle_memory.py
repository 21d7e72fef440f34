"""A short-lived memory of the range returns seen, as points in ENU, and the body-clearance queries on it.

A single narrow beam forgets a post the moment the rover turns away from it; the memory keeps every return
of the last `memory_s` seconds where it was seen, so a post that has left the beam still counts while the
rover swings past it. A return is projected from the pose at the time it arrived, across the beam's width
(a 45 degree proximity sector says only that something is somewhere in it, so all of it is remembered).
A fresh beam that now sees further than a remembered point along it erases the point: the obstacle moved
or was a misreading. Points are merged on a grid of GRID_M so a wall seen at 10 Hz stays a few hundred points.

A wide sector's return spread across all of it puts points where there is nothing, beside the real return;
the only way to tell is another look. So each DISTANCE_SENSOR beam is also kept for EVIDENCE_S as proof
that its cone was free short of its distance, and the part of a wide sector's spread that lands on ground
some such beam saw through from another pose or heading is not remembered, as long as some of it is left
to explain the return: a rover turning in a gap narrows its 45 degree sectors down to the obstacles that
are really there, and something that walks onto ground seen free still counts.

The body is a disc of radius `half_width_m` (half of `[vehicle] width_m`); every query asks whether some
point lies closer than half_width_m + clearance_m to the body somewhere along a motion. Sans-IO: times come
in as t_s, poses as (east_m, north_m, yaw_rad) with yaw ENU (from east, counter-clockwise).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from companion.obstacles import Beams
from geo.angles import wrap_pi

GRID_M = 0.1
SPREAD_STEP_RAD = math.radians(5.0)  # a wide beam is remembered as points this far apart across its width
ERASE_MARGIN_M = 0.3  # a point is erased only by a beam that sees clearly beyond it
MIN_OBSTACLE_M = 0.6
EVIDENCE_S = 10.0
WIDE_HALF_RAD = math.radians(15.0)  # a beam this wide each side is a sector whose return may lie anywhere in it
PATH_STEP_M = 0.1  # spacing of the body positions a motion is checked at
APPROACH_TOLERANCE_M = 0.02


class ObstacleMemory:
    def __init__(self, memory_s: float, half_width_m: float, clearance_m: float):
        self.memory_s = memory_s
        self.reach_m = half_width_m + clearance_m  # centre-to-point distance the body must keep
        self._xy = np.zeros((0, 2))  # remembered points, east and north
        self._t = np.zeros(0)  # when each was last seen
        # Free cones of recent single-beam messages: apex east, apex north, bearing (ENU), half-width, free
        # range, time.
        self._free = np.zeros((0, 6))

    def record(self, beams: Beams, east_m: float, north_m: float, yaw_rad: float) -> None:
        """Remember the returns of one range message seen from this pose; erase what it sees through."""
        known = ~np.isnan(beams.distance_m)
        if not known.any():
            return
        bearing = yaw_rad - beams.centre_rad[known]  # body bearings are clockwise from the nose
        half, dist, hit = beams.half_width_rad[known], beams.distance_m[known], beams.hit[known]
        if len(self._t):
            self._erase(east_m, north_m, bearing, half, dist)
        if len(beams.centre_rad) == 1:
            self._keep_evidence(beams.t_s, east_m, north_m, float(bearing[0]), float(half[0]), float(dist[0]))
        if not hit.any():
            return
        bearing, half, dist = bearing[hit], half[hit], dist[hit]
        deep = np.zeros(0)
        if len(beams.centre_rad) == 1:
            # A lone narrow beam (a rangefinder) shows a speck of a surface: the thing is taken to be at least
            # MIN_OBSTACLE_M across and as deep, so a post's sides and back count while the rover swings
            # round it. A scan of many beams shows the shape itself.
            half = np.maximum(half, np.arctan2(MIN_OBSTACLE_M / 2, np.maximum(dist, 0.1)))
            deep = dist + MIN_OBSTACLE_M
        n = np.maximum(1, np.ceil(2 * half / SPREAD_STEP_RAD).astype(int) + 1)
        fraction = np.concatenate([_spread(int(k)) for k in n])
        angle = np.concatenate([np.repeat(bearing, n) + fraction * np.repeat(half, n), bearing[:len(deep)]])
        d = np.concatenate([np.repeat(dist, n), deep])
        new = np.column_stack([east_m + d * np.cos(angle), north_m + d * np.sin(angle)])
        if len(beams.centre_rad) == 1 and beams.half_width_rad[0] >= WIDE_HALF_RAD:
            seen_free = self._seen_free(beams.t_s, new)
            if not seen_free.all():  # else something came onto ground seen free: believe it everywhere
                new = new[~seen_free]
        xy = np.vstack([new, self._xy])
        t = np.concatenate([np.full(len(new), beams.t_s), self._t])
        # One point per grid cell, the newest (np.unique keeps the first occurrence).
        keys = np.round(xy / GRID_M).astype(np.int64)
        _, first = np.unique(keys[:, 0] * 1_000_003 + keys[:, 1], return_index=True)
        self._xy, self._t = xy[first], t[first]

    def _erase(self, east_m, north_m, bearing, half, distance) -> None:
        de, dn = self._xy[:, 0] - east_m, self._xy[:, 1] - north_m
        rng = np.hypot(de, dn)
        if len(bearing) == 1:  # one rangefinder or proximity sector: most range messages
            off = np.abs(wrap_pi(np.arctan2(dn, de) - bearing[0]))
            seen_through = (off <= half[0]) & (rng < distance[0] - ERASE_MARGIN_M)
        else:
            seen_through = _seen_through_scan(de, dn, rng, bearing, half, distance)
        if seen_through.any():
            self._xy, self._t = self._xy[~seen_through], self._t[~seen_through]

    def _keep_evidence(self, t_s, east_m, north_m, bearing_rad, half_rad, distance_m) -> None:
        fresh = self._free[:, 5] >= t_s - EVIDENCE_S
        free_m = distance_m - ERASE_MARGIN_M
        cone = np.array([[east_m, north_m, bearing_rad, half_rad, free_m, t_s]])
        self._free = np.vstack([self._free[fresh], cone]) if free_m > 0 else self._free[fresh]

    def _seen_free(self, t_s: float, points: np.ndarray) -> np.ndarray:
        """Which points lie where a beam of the last EVIDENCE_S saw clearly beyond them."""
        f = self._free[self._free[:, 5] >= t_s - EVIDENCE_S]
        if not len(f) or not len(points):
            return np.zeros(len(points), dtype=bool)
        de = points[:, None, 0] - f[None, :, 0]
        dn = points[:, None, 1] - f[None, :, 1]
        off = np.abs(wrap_pi(np.arctan2(dn, de) - f[None, :, 2]))
        return ((off <= f[None, :, 3]) & (np.hypot(de, dn) < f[None, :, 4])).any(axis=1)

    def points(self, t_s: float) -> np.ndarray:
        """The remembered points (N x 2, east and north) not older than memory_s."""
        fresh = t_s - self._t <= self.memory_s
        if not fresh.all():
            self._xy, self._t = self._xy[fresh], self._t[fresh]
        return self._xy

    def bump(self, t_s: float, east_m: float, north_m: float, yaw_rad: float) -> None:
        """Remember an obstacle no sensor showed, just beyond the body along yaw_rad: the rover was told to
        drive that way and did not move, so something it cannot see is holding it (a box beside a single
        narrow beam, say)."""
        d = self.reach_m - 0.3  # at the body's edge, inside the clearance
        angle = yaw_rad + np.radians([-30.0, 0.0, 30.0])
        new = np.column_stack([east_m + d * np.cos(angle), north_m + d * np.sin(angle)])
        self._xy = np.vstack([new, self._xy])
        self._t = np.concatenate([np.full(len(new), t_s), self._t])

    def forget(self) -> None:
        self._xy, self._t = np.zeros((0, 2)), np.zeros(0)
        self._free = np.zeros((0, 6))

    # -- clearance queries --------------------------------------------------------------------------

    def nearest_m(self, t_s: float, east_m: float, north_m: float) -> float:
        """Distance from the body's centre to the nearest remembered point (inf if none)."""
        p = self.points(t_s)
        return float(np.hypot(p[:, 0] - east_m, p[:, 1] - north_m).min()) if len(p) else math.inf

    def path_blocked(self, t_s: float, path: np.ndarray) -> bool:
        """Would the body, its centre moving along path (M x 2, from where it is now), come closer than
        half_width + clearance to a remembered point? A point already that close counts only if the motion
        brings the body closer still, so a rover that ended up near an obstacle may always move away."""
        p = self.points(t_s)
        if not len(p) or len(path) == 0:
            return False
        lo, hi = path.min(axis=0) - self.reach_m, path.max(axis=0) + self.reach_m
        p = p[((p >= lo) & (p <= hi)).all(axis=1)]
        if not len(p):
            return False
        d = np.hypot(path[:, None, 0] - p[None, :, 0], path[:, None, 1] - p[None, :, 1])
        closest = d.min(axis=0)
        return bool(((closest < self.reach_m) & (closest < d[0] - APPROACH_TOLERANCE_M)).any())


@functools.cache
def _spread(count: int) -> np.ndarray:
    """Where across a beam's width (-1 edge .. +1 edge) its return is remembered."""
    return np.linspace(-1.0, 1.0, count) if count > 1 else np.zeros(1)


def straight_path(east_m: float, north_m: float, yaw_rad: float, length_m: float) -> np.ndarray:
    """Body centres driving length_m along yaw_rad (negative: backwards), every PATH_STEP_M."""
    s = np.linspace(0.0, length_m, max(2, int(abs(length_m) / PATH_STEP_M) + 1))
    return np.column_stack([east_m + s * math.cos(yaw_rad), north_m + s * math.sin(yaw_rad)])


def arc_path(east_m: float, north_m: float, yaw_rad: float, radius_m: float, speed_sign: float,
             turn_sign: float, sweep_rad: float) -> np.ndarray:
    """Body centres driving sweep_rad round a circle of radius_m, forward (speed_sign +1) or backward,
    the nose turning left (turn_sign +1) or right."""
    side = speed_sign * turn_sign  # the centre of the turn: +1 to the left of the body, -1 to the right
    ce = east_m - side * radius_m * math.sin(yaw_rad)
    cn = north_m + side * radius_m * math.cos(yaw_rad)
    start = math.atan2(north_m - cn, east_m - ce)
    a = start + turn_sign * np.linspace(0.0, sweep_rad, max(2, int(radius_m * sweep_rad / PATH_STEP_M) + 1))
    return np.column_stack([ce + radius_m * np.cos(a), cn + radius_m * np.sin(a)])


def _seen_through_scan(de, dn, rng, bearing, half, distance) -> np.ndarray:
    """Which points (offsets de, dn at range rng from the pose) a scan of many beams sees clearly beyond."""
    # Each point is checked against the two beams whose centres bracket its bearing (a 72-sector scan
    # against hundreds of points would otherwise be a large all-pairs table at 10 Hz).
    base = bearing[0]
    rel = (bearing - base) % (2 * math.pi)
    order = np.argsort(rel)
    rel_sorted = rel[order]
    point_rel = (np.arctan2(dn, de) - base) % (2 * math.pi)
    after = np.searchsorted(rel_sorted, point_rel) % len(order)
    seen_through = np.zeros(len(rng), dtype=bool)
    for beam in (order[after], order[after - 1]):
        off = np.abs(wrap_pi(point_rel - rel[beam]))
        seen_through |= (off <= half[beam]) & (rng < distance[beam] - ERASE_MARGIN_M)
    return seen_through
