"""A short-lived memory of the range returns seen, as points in ENU, and the body-clearance queries on it.

A single narrow beam forgets a post the moment the rover turns away from it; the memory keeps every return
of the last `memory_s` seconds where it was seen, so a post that has left the beam still counts while the
rover swings past it. A return is projected from the pose at the time it arrived, across the beam's width
(a 45 degree proximity sector says only that something is somewhere in it, so all of it is remembered).
A fresh beam that now sees further than a remembered point along it erases the point: the obstacle moved
or was a misreading. Points are merged on a grid of GRID_M so a wall seen at 10 Hz stays a few hundred points.

A return ages only while the rover moves: standing still (a hold, a wait for a stale sensor) its beams see
no more than before, and a wall end beside a narrow beam, forgotten after a minute's hold, was driven into
the moment the rover moved again. What has gone while it stood is erased the usual way, by a beam seeing
through it.

The body is a disc of radius `half_width_m` (half of `[vehicle] width_m`); every query asks whether some
point lies closer than half_width_m + clearance_m to the body somewhere along a motion. Sans-IO: times come
in as t_s, poses as (east_m, north_m, yaw_rad) with yaw ENU (from east, counter-clockwise).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np

from companion.obstacles import Beams
from geo.angles import wrap_pi

GRID_M = 0.1
SPREAD_STEP_RAD = math.radians(5.0)  # a wide beam is remembered as points this far apart across its width
WIDE_BEAM_HALF_RAD = math.radians(10.0)  # beams at least twice this wide (proximity sectors) share edges
ERASE_MARGIN_M = 0.3  # a point is erased only by a beam that sees clearly beyond it
MIN_OBSTACLE_M = 0.6
PATH_STEP_M = 0.1  # spacing of the body positions a motion is checked at
APPROACH_TOLERANCE_M = 0.1  # a car arcing away from a point its nose first swings a few cm towards
WEDGE_SLACK_RAD = 1e-6  # a beam's candidate points are looked for this much wider than the beam
MAX_PENDING = 256  # records waiting for a read are applied at this many, so a memory nobody reads stays small


class ObstacleMemory:
    def __init__(self, memory_s: float, half_width_m: float, clearance_m: float):
        self.memory_s = memory_s
        self.reach_m = half_width_m + clearance_m  # centre-to-point distance the body must keep
        self._xy = np.zeros((0, 2))  # remembered points, east and north
        self._t = np.zeros(0)  # when each was last seen
        self._pending: list[tuple[Beams, float, float, float]] = []  # records not yet applied
        self._merged = True  # at most one point per grid cell
        self._still_total_s = 0.0  # time spent standing still so far, which does not age the points ...
        self._still_since_s: float | None = None  # ... and since when the rover stands, if it does

    def standing(self, t_s: float, still: bool) -> None:
        """Whether the rover stands still from t_s on (the points do not age meanwhile)."""
        if still and self._still_since_s is None:
            self._still_since_s = t_s
        elif not still and self._still_since_s is not None:
            self._still_total_s += max(0.0, t_s - self._still_since_s)
            self._still_since_s = None

    def _age_s(self, t_s: float) -> float:
        """t_s on the memory's own clock, which stops while the rover stands still."""
        standing = 0.0 if self._still_since_s is None else max(0.0, t_s - self._still_since_s)
        return t_s - self._still_total_s - standing

    def record(self, beams: Beams, east_m: float, north_m: float, yaw_rad: float) -> None:
        """Remember the returns of one range message seen from this pose; erase what it sees through.

        Range messages come at up to 90 Hz and the memory is read at the tick rate, so records wait and are
        applied together, with the outcome of applying them one by one, when the memory is next read."""
        if not self._pending and not len(self._xy) and not beams.hit.any():
            return  # nothing to erase and nothing to add: open ground leaves the memory empty at no cost
        self._pending.append((dataclasses.replace(beams, t_s=self._age_s(beams.t_s)), east_m, north_m, yaw_rad))
        if len(self._pending) >= MAX_PENDING:
            self._apply_pending()

    def _apply_pending(self) -> None:
        """Apply the waiting records in one pass over the points, to the outcome of applying them one by one:
        record i erases the points older than it that its beams see through; then the grid cells its returns
        fall in keep only the first of them and drop what was there (np.unique keeps the first occurrence)."""
        if not self._pending:
            return
        pending, self._pending = self._pending, []
        lone = [i for i, (beams, *_) in enumerate(pending) if len(beams.centre_rad) == 1]
        scans = [i for i, (beams, *_) in enumerate(pending) if len(beams.centre_rad) > 1]
        beams = _LoneBeams.of([pending[i] for i in lone], np.array(lone) + 1) if lone else None
        scan_records = [(i + 1, _scan_record(*pending[i])) for i in scans]
        scan_records = [(i, r) for i, r in scan_records if r is not None]
        if (beams is None or not len(beams.origin)) and not scan_records:
            return
        # Points: the new ones (origin = their record, 1-based, in the order one record would add them), then
        # the stored ones (origin 0).
        new_xy, new_origin, new_t = beams.returns() if beams is not None else (np.zeros((0, 2)), np.zeros(0, int),
                                                                                np.zeros(0))
        blocks = [new_xy] + [r.new_xy for _, r in scan_records] + [self._xy]
        xy = np.vstack(blocks)
        origin = np.concatenate([new_origin] + [np.full(len(r.new_xy), i) for i, r in scan_records]
                                + [np.zeros(len(self._t), dtype=int)])
        t = np.concatenate([new_t] + [np.full(len(r.new_xy), r.t_s) for _, r in scan_records] + [self._t])
        never = len(pending) + 1
        erased_at = np.full(len(xy), never)  # the first record that sees through each point
        geometry = _PoseGeometry(xy)
        if beams is not None:
            beams.erase(geometry, origin, erased_at)
        for i, r in scan_records:
            seen = _seen_through_scan(*geometry.at(r.pose), r.bearing, r.half, r.distance) & (origin < i)
            erased_at[seen] = np.minimum(erased_at[seen], i)
        if not len(new_origin) and not any(len(r.new_xy) for _, r in scan_records):
            keep = erased_at == never  # no returns: nothing merges
        else:
            keep = _cell_keepers(_grid_keys(xy), origin, erased_at, never, self._merged)
            self._merged = True
        self._xy, self._t = xy[keep], t[keep]

    def points(self, t_s: float) -> np.ndarray:
        """The remembered points (N x 2, east and north) not older than memory_s."""
        self._apply_pending()
        fresh = self._age_s(t_s) - self._t <= self.memory_s
        if not fresh.all():
            self._xy, self._t = self._xy[fresh], self._t[fresh]
        return self._xy

    def bump(self, t_s: float, east_m: float, north_m: float, yaw_rad: float) -> None:
        """Remember an obstacle no sensor showed, just beyond the body along yaw_rad: the rover was told to
        drive that way and did not move, so something it cannot see is holding it (a box beside a single
        narrow beam, say)."""
        d = self.reach_m - 0.3  # at the body's edge, inside the clearance
        angle = yaw_rad + np.radians([-30.0, 0.0, 30.0])
        self.suppose(t_s, *np.column_stack([east_m + d * np.cos(angle), north_m + d * np.sin(angle)]))

    def suppose(self, t_s: float, *points: np.ndarray) -> None:
        """Remember obstacles no sensor showed at these points (east, north): a bump, or ground a look did
        not show free. A beam that later sees clearly beyond one erases it, as it would a return."""
        self._apply_pending()
        new = np.reshape(np.asarray(points, dtype=float), (-1, 2))
        self._xy = np.vstack([new, self._xy])
        self._t = np.concatenate([np.full(len(new), self._age_s(t_s)), self._t])
        self._merged = False

    def forget(self) -> None:
        self._pending = []
        self._merged = True
        self._xy, self._t = np.zeros((0, 2)), np.zeros(0)

    # -- clearance queries --------------------------------------------------------------------------

    def nearest_m(self, t_s: float, east_m: float, north_m: float) -> float:
        """Distance from the body's centre to the nearest remembered point (inf if none)."""
        p = self.points(t_s)
        return float(np.hypot(p[:, 0] - east_m, p[:, 1] - north_m).min()) if len(p) else math.inf

    def path_blocked(self, t_s: float, path: np.ndarray, margin_m: float = 0.0) -> bool:
        """Would the body, its centre moving along path (M x 2, from where it is now), come closer than
        half_width + clearance (+ margin_m) to a remembered point? A point already that close counts only if
        the motion brings the body closer still, so a rover that ended up near an obstacle may always move
        away."""
        p = self.points(t_s)
        if not len(p) or len(path) == 0:
            return False
        reach = self.reach_m + margin_m
        lo, hi = path.min(axis=0) - reach, path.max(axis=0) + reach
        p = p[((p >= lo) & (p <= hi)).all(axis=1)]
        if not len(p):
            return False
        d = np.hypot(path[:, None, 0] - p[None, :, 0], path[:, None, 1] - p[None, :, 1])
        closest = d.min(axis=0)
        return bool(((closest < reach) & (closest < d[0] - APPROACH_TOLERANCE_M)).any())


class _LoneBeams:
    """The records of one beam each (a rangefinder or a proximity sector) that say something, side by side."""

    def __init__(self, origin, t_s, east_m, north_m, bearing_rad, half_rad, distance_m, hit):
        self.origin, self.t_s, self.east_m, self.north_m = origin, t_s, east_m, north_m
        self.bearing_rad, self.half_rad, self.distance_m, self.hit = bearing_rad, half_rad, distance_m, hit

    @classmethod
    def of(cls, pending: list[tuple[Beams, float, float, float]], origin: np.ndarray) -> "_LoneBeams":
        rows = np.array([(b.distance_m[0], b.t_s, e, n, yaw, b.centre_rad[0], b.half_width_rad[0], b.hit[0])
                         for b, e, n, yaw in pending], dtype=float).reshape(-1, 8)
        rows, origin = rows[~np.isnan(rows[:, 0])], origin[~np.isnan(rows[:, 0])]
        distance, t_s, east, north, yaw, centre, half, hit = rows.T
        # Body bearings are clockwise from the nose.
        return cls(origin, t_s, east, north, yaw - centre, half, distance, hit.astype(bool))

    def returns(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The points the hits leave (N x 2), the record and the time of each."""
        h = self.hit
        bearing, dist = self.bearing_rad[h], self.distance_m[h]
        # A lone narrow beam (a rangefinder) shows a speck of a surface: the thing is taken to be at least
        # MIN_OBSTACLE_M across and as deep, so a post's sides and back count while the rover swings round it.
        half = np.maximum(inside_edges(self.half_rad[h]), np.arctan2(MIN_OBSTACLE_M / 2, np.maximum(dist, 0.1)))
        n = np.maximum(1, np.ceil(2 * half / SPREAD_STEP_RAD).astype(int) + 1)
        shapes = [_spread_and_deep(int(c)) for c in n]
        fraction = np.concatenate([f for f, _ in shapes] + [np.zeros(0)])
        deeper = np.concatenate([d for _, d in shapes] + [np.zeros(0)])
        per_record = n + 1
        # b + 0 * w is b, d + 0 is d: the deep point lies along the beam's centre, MIN_OBSTACLE_M beyond
        angle = np.repeat(bearing, per_record) + fraction * np.repeat(half, per_record)
        d = np.repeat(dist, per_record) + deeper
        xy = np.column_stack([np.repeat(self.east_m[h], per_record) + d * np.cos(angle),
                              np.repeat(self.north_m[h], per_record) + d * np.sin(angle)])
        return xy, np.repeat(self.origin[h], per_record), np.repeat(self.t_s[h], per_record)

    def erase(self, geometry: "_PoseGeometry", origin: np.ndarray, erased_at: np.ndarray) -> None:
        """Mark in erased_at the first of these records that sees clearly beyond each point older than it."""
        by_pose: dict[tuple[float, float], list[int]] = {}
        for i, pose in enumerate(zip(self.east_m.tolist(), self.north_m.tolist())):
            by_pose.setdefault(pose, []).append(i)
        reach = self.distance_m - ERASE_MARGIN_M
        for pose, rows in by_pose.items():
            rows = np.array(rows) if len(by_pose) > 1 else np.arange(len(self.origin))
            rng, angle = geometry.at(pose)[2], geometry.bearing(pose)
            point, row = geometry.within(pose, self.bearing_rad[rows], self.half_rad[rows])
            row = rows[row]
            off = np.abs(wrap_pi(angle[point] - self.bearing_rad[row]))
            record = self.origin[row]
            seen = (off <= self.half_rad[row]) & (rng[point] < reach[row]) & (origin[point] < record)
            np.minimum.at(erased_at, point[seen], record[seen])


class _PoseGeometry:
    """Offsets, ranges and bearings of a set of points from the poses asked about, each worked out once."""

    def __init__(self, xy: np.ndarray):
        self.xy = xy
        self._at: dict[tuple[float, float], tuple] = {}
        self._bearing: dict[tuple[float, float], np.ndarray] = {}

    def at(self, pose: tuple[float, float]):
        """(de, dn, range) of every point."""
        if pose not in self._at:
            de, dn = self.xy[:, 0] - pose[0], self.xy[:, 1] - pose[1]
            self._at[pose] = de, dn, np.hypot(de, dn)
        return self._at[pose]

    def bearing(self, pose: tuple[float, float]) -> np.ndarray:
        """ENU bearing of every point."""
        if pose not in self._bearing:
            de, dn, _ = self.at(pose)
            self._bearing[pose] = np.arctan2(dn, de)
        return self._bearing[pose]

    def within(self, pose, bearing_rad: np.ndarray, half_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pairs (point, beam) with the point's bearing within a hair more than half_rad of the beam's: every
        pair the exact test can pass, found by bisecting the points sorted by bearing (repeated a turn
        either side, so that no window wraps)."""
        angle = self.bearing(pose)
        order = np.argsort(angle)
        turns = angle[order]
        order, turns = np.concatenate((order, order, order)), np.concatenate((turns - math.tau, turns, turns + math.tau))
        centre = wrap_pi(bearing_rad)
        starts = np.searchsorted(turns, centre - half_rad - WEDGE_SLACK_RAD, "left")
        lengths = np.searchsorted(turns, centre + half_rad + WEDGE_SLACK_RAD, "right") - starts
        beam = np.repeat(np.arange(len(starts)), lengths)
        position = np.arange(lengths.sum()) + np.repeat(starts - np.cumsum(lengths) + lengths, lengths)
        return order[position], beam


@dataclass(frozen=True)
class _ScanRecord:
    """One message of many beams (OBSTACLE_DISTANCE) made ready: its known beams and the points it leaves."""
    t_s: float
    pose: tuple[float, float]
    bearing: np.ndarray  # ENU
    half: np.ndarray
    distance: np.ndarray
    new_xy: np.ndarray


def _scan_record(beams: Beams, east_m: float, north_m: float, yaw_rad: float) -> _ScanRecord | None:
    known = ~np.isnan(beams.distance_m)
    if not known.any():
        return None
    bearing = yaw_rad - beams.centre_rad[known]  # body bearings are clockwise from the nose
    half, dist, hit = inside_edges(beams.half_width_rad[known]), beams.distance_m[known], beams.hit[known]
    # A scan of many beams shows the shape itself: each return is remembered across its beam's width.
    angle, n = spread_across(bearing[hit], half[hit])
    d = np.repeat(dist[hit], n)
    new = np.column_stack([east_m + d * np.cos(angle), north_m + d * np.sin(angle)])
    return _ScanRecord(beams.t_s, (east_m, north_m), bearing, half, dist, new)


def _grid_keys(xy: np.ndarray) -> np.ndarray:
    """One integer per GRID_M cell."""
    keys = np.round(xy / GRID_M).astype(np.int64)
    return keys[:, 0] * 1_000_003 + keys[:, 1]


def _cell_keepers(keys, origin, erased_at, never: int, merged: bool) -> np.ndarray:
    """Indices of the points left, one per grid cell in the order of the cells' keys (np.unique's), when the
    records apply one by one. A record's returns drop whatever holds their cells, so a cell ends with the
    first point of the newest record that reached it, or nothing if that point is erased later; a cell no
    return reached keeps its stored point unless erased. Stored points not yet merged (a bump adds points
    without merging) share cells: the first one still there when the first record with returns merges
    them is the one that counts."""
    first_hit = origin[origin > 0].min()
    rank = never - origin  # newest record first, the stored points last
    if not merged:
        rank = 2 * rank + ((origin == 0) & (erased_at <= first_hit))
    # One integer per point orders it by cell, then rank, then place: what np.lexsort would, in one sort.
    order = np.argsort((keys * (2 * never + 2) + rank) * (len(keys) + 1) + np.arange(len(keys)))
    sorted_keys = keys[order]
    first = order[np.concatenate([[True], sorted_keys[1:] != sorted_keys[:-1]])]
    return first[erased_at[first] == never]


def inside_edges(half_rad: np.ndarray) -> np.ndarray:
    """The half-width a wide beam's return is remembered across: a sector's edge is its neighbour's as well,
    and what lies on it is that neighbour's to report just as much, so the return is kept half a spread step
    inside each edge. Without it a 45 degree sector beside a way out puts a return on the way's own edge, and
    a body that would pass clear is taken to touch it."""
    return np.where(half_rad >= WIDE_BEAM_HALF_RAD, half_rad - SPREAD_STEP_RAD / 2, half_rad)


def spread_across(bearing_rad: np.ndarray, half_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The bearings a return is taken to lie at across each beam's width, SPREAD_STEP_RAD apart at most,
    and how many each beam has (to repeat its other fields by)."""
    n = np.maximum(1, np.ceil(2 * half_rad / SPREAD_STEP_RAD).astype(int) + 1)
    fraction = np.concatenate([_spread(int(c)) for c in n] + [np.zeros(0)])
    return np.repeat(bearing_rad, n) + fraction * np.repeat(half_rad, n), n


@functools.cache
def _spread_and_deep(count: int) -> tuple[np.ndarray, np.ndarray]:
    """A lone beam's points: where across its width (_spread), then one on its centre line; and how much
    deeper than the return each lies."""
    deeper = np.zeros(count + 1)
    deeper[-1] = MIN_OBSTACLE_M
    return np.append(_spread(count), 0.0), deeper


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
