"""How well a path watches its POIs: visits, idleness and coverage (sans-IO, arrays in, numbers out).

One definition of a visit, used by `plan`, the `sim`/`run` summaries, `report` and the planner itself
(VISIT_RULE says it in words): a visit starts when the path comes within `radius_m` of the POI, and the
next one counts only after the path has gone farther than `EXIT_FACTOR * radius_m`, so a path wobbling on
the circle counts once. A path that starts inside the radius (a plan starts on its first POI) does not
count a visit there: nothing arrived.

Idleness, as the patrolling literature uses it (Chevaleyre 2004): the time a POI goes unwatched. A POI is
watched from the start of a visit to its end (leaving twice the radius); its idle gaps run from the start
of the patrol or the end of a visit to the start of the next visit, so the time before the first visit
counts. The worst idleness also counts the gap still open when the path ends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from geo.angles import wrap_pi

EXIT_FACTOR = 2.0
VISIT_RULE = (f"a visit is an entry within visit_radius_m of a POI; the next one counts only after the rover has "
              f"been farther than {EXIT_FACTOR:g} x visit_radius_m; starting inside the radius is not a visit")
COVERAGE_GRID_M = 1.0
LOOKAHEAD = 8  # points SharpestTurn looks ahead at once for the next one a step away


@dataclass(frozen=True)
class VisitStats:
    name: str
    visits: int
    longest_gap_s: float  # the worst idleness
    mean_gap_s: float
    first_visit_s: float | None


class VisitCounter:
    """Fed with the path chunk by chunk (arrays) or point by point (`feed_point`, cheap enough for the
    planner's inner loop); keeps the start and end times of every visit."""

    def __init__(self, pois: list[tuple[str, float, float]], radius_m: float):
        self.names = [p[0] for p in pois]
        self._xy = np.array([(p[1], p[2]) for p in pois], dtype=float).reshape(-1, 2)
        self._x = [float(p[1]) for p in pois]
        self._y = [float(p[2]) for p in pois]
        self._radius_m = radius_m
        self._enter_d2 = radius_m * radius_m
        self._exit_d2 = (EXIT_FACTOR * radius_m) ** 2
        n = len(pois)
        self._inside = [False] * n
        self._counted = [False] * n  # inside because of a counted visit (not because the path began there)
        self.starts: list[list[float]] = [[] for _ in range(n)]
        self.ends: list[list[float]] = [[] for _ in range(n)]
        self._gap_start_s = [0.0] * n
        self.first_t_s: float | None = None
        self.last_t_s: float | None = None

    def _begin(self, t_s: float, east_m: float, north_m: float) -> None:
        self.first_t_s = t_s
        for k in range(len(self.names)):
            d2 = (east_m - self._x[k]) ** 2 + (north_m - self._y[k]) ** 2
            self._inside[k] = d2 < self._enter_d2
            self._gap_start_s[k] = t_s

    def _enter(self, k: int, t_s: float) -> None:
        self._inside[k] = self._counted[k] = True
        self.starts[k].append(t_s)

    def _leave(self, k: int, t_s: float) -> None:
        if self._counted[k]:
            self.ends[k].append(t_s)
            self._gap_start_s[k] = t_s
        self._inside[k] = self._counted[k] = False

    def feed_point(self, t_s: float, east_m: float, north_m: float) -> None:
        if self.first_t_s is None:
            self._begin(t_s, east_m, north_m)
        for k in range(len(self._x)):
            dx, dy = east_m - self._x[k], north_m - self._y[k]
            d2 = dx * dx + dy * dy
            if self._inside[k]:
                if d2 > self._exit_d2:
                    self._leave(k, t_s)
            elif d2 < self._enter_d2:
                self._enter(k, t_s)
        self.last_t_s = t_s

    def feed(self, t_s, east_m, north_m) -> None:
        if isinstance(t_s, float):
            self._feed_one(t_s, east_m, north_m)
            return
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        e = np.atleast_1d(np.asarray(east_m, dtype=float))
        n = np.atleast_1d(np.asarray(north_m, dtype=float))
        if t.size == 0:
            return
        if self.first_t_s is None:
            self._begin(float(t[0]), float(e[0]), float(n[0]))
        for k in range(len(self.names)):
            d = np.hypot(e - self._xy[k, 0], n - self._xy[k, 1])
            label = np.where(d < self._radius_m, 1, np.where(d > EXIT_FACTOR * self._radius_m, -1, 0))
            # Between the two circles the state does not change: carry the last decided label forward.
            label = np.concatenate([[1 if self._inside[k] else -1], label])
            idx = np.where(label != 0, np.arange(label.size), 0)
            state = label[np.maximum.accumulate(idx)] == 1
            changes = np.flatnonzero(state[:-1] != state[1:])
            for i in changes:
                if state[i + 1]:
                    self._enter(k, float(t[i]))
                else:
                    self._leave(k, float(t[i]))
        self.last_t_s = float(t[-1])

    def _feed_one(self, t_s: float, east_m: float, north_m: float) -> None:
        """feed() of one point, by the same arithmetic without the arrays (a track log feeds every row)."""
        if self.first_t_s is None:
            self._begin(t_s, east_m, north_m)
        for k in range(len(self.names)):
            d = np.hypot(east_m - self._xy[k, 0], north_m - self._xy[k, 1])
            if d < self._radius_m:
                inside = True
            elif d > EXIT_FACTOR * self._radius_m:
                inside = False
            else:
                continue  # between the two circles the state does not change
            if inside and not self._inside[k]:
                self._enter(k, t_s)
            elif not inside and self._inside[k]:
                self._leave(k, t_s)
        self.last_t_s = t_s

    def truncate_after(self, t_s: float) -> None:
        """Forget what was fed after t_s (a planned path dropped before it was driven): the visits that began
        later, and the ends of those going on at t_s, which go on again."""
        if self.last_t_s is None or t_s >= self.last_t_s:
            return
        for k in range(len(self.names)):
            while self.starts[k] and self.starts[k][-1] > t_s:
                if len(self.ends[k]) == len(self.starts[k]):
                    self.ends[k].pop()
                self.starts[k].pop()
            if self.ends[k] and self.ends[k][-1] > t_s:
                self.ends[k].pop()
            self._inside[k] = self._counted[k] = len(self.ends[k]) < len(self.starts[k])
            self._gap_start_s[k] = self.ends[k][-1] if self.ends[k] else self.first_t_s
        self.last_t_s = t_s

    def visit_count(self, k: int) -> int:
        return len(self.starts[k])

    def watching(self, k: int) -> bool:
        """Whether POI k is in a visit now."""
        return self._counted[k]

    def idle_s(self, k: int, t_s: float) -> float:
        """How long POI k has gone unwatched at t_s (0 during a visit)."""
        return 0.0 if self.watching(k) else t_s - self._gap_start_s[k]

    def gaps_s(self, k: int) -> list[float]:
        """The closed idle gaps of POI k: from the start (or a visit's end) to the next visit's start."""
        if self.first_t_s is None:
            return []
        return [s - e for s, e in zip(self.starts[k], [self.first_t_s] + self.ends[k])]

    def open_gap_s(self, k: int) -> float:
        return 0.0 if self._counted[k] or self.last_t_s is None else self.last_t_s - self._gap_start_s[k]

    def stats(self) -> list[VisitStats]:
        out = []
        for k, name in enumerate(self.names):
            gaps, open_gap = self.gaps_s(k), self.open_gap_s(k)
            first = self.starts[k][0] if self.starts[k] else None
            out.append(VisitStats(name, self.visit_count(k), float(max(gaps + [open_gap])),
                                  float(np.mean(gaps)) if gaps else float(open_gap), first))
        return out

    def sequence(self) -> list[str]:
        """The POI names in the order their visits started."""
        events = sorted((s, k) for k in range(len(self.names)) for s in self.starts[k])
        return [self.names[k] for _, k in events]

    def idle_timeline(self, times_s: np.ndarray) -> np.ndarray:
        """Idleness of every POI at the given times, shape (POIs, times): for plots."""
        times_s = np.asarray(times_s, dtype=float)
        out = np.zeros((len(self.names), times_s.size))
        for k in range(len(self.names)):
            starts = np.asarray(self.starts[k])
            ends = np.asarray(self.ends[k] + [np.inf] * (len(starts) - len(self.ends[k])))
            # The end of the last visit started by t (the patrol start if none): t before it is inside a visit.
            since = np.concatenate([[self.first_t_s], ends])[np.searchsorted(starts, times_s, side="right")]
            out[k] = np.where(times_s < since, 0.0, times_s - since)
        return out


def fleet_visit_stats(counters: list[VisitCounter]) -> list[VisitStats]:
    """Visits and idleness of a fleet, one counter a rover fed over the same span: a POI is watched while
    any rover is in a visit of it, so one rover's visit during another's counts once, and its idle gaps run
    between the fleet's watched spans (from the earliest start, to the latest end still open)."""
    first_s = min(c.first_t_s for c in counters if c.first_t_s is not None)
    last_s = max(c.last_t_s for c in counters if c.last_t_s is not None)
    out = []
    for k, name in enumerate(counters[0].names):
        spans = sorted((s, c.ends[k][i] if i < len(c.ends[k]) else math.inf)
                       for c in counters for i, s in enumerate(c.starts[k]))
        merged: list[list[float]] = []
        for start, end in spans:
            if merged and start <= merged[-1][1]:
                merged[-1][1] = max(merged[-1][1], end)
            else:
                merged.append([start, end])
        gaps = [start - end for (start, _), end in zip(merged, [first_s] + [m[1] for m in merged])]
        open_gap = 0.0 if merged and merged[-1][1] == math.inf else last_s - (merged[-1][1] if merged else first_s)
        out.append(VisitStats(name, len(merged), float(max(gaps + [open_gap])),
                              float(np.mean(gaps)) if gaps else float(open_gap),
                              merged[0][0] if merged else None))
    return out


def coverage_region(pois_xy: np.ndarray) -> shapely.Polygon:
    """The region a patrol of these POIs should cover, the same for every schedule and strategy: their convex
    hull grown by the mean distance from a POI to its nearest neighbour."""
    pois_xy = np.asarray(pois_xy, dtype=float).reshape(-1, 2)
    if len(pois_xy) > 1:
        d = np.hypot(pois_xy[:, None, 0] - pois_xy[None, :, 0], pois_xy[:, None, 1] - pois_xy[None, :, 1])
        np.fill_diagonal(d, np.inf)
        grow_m = float(d.min(axis=1).mean())
    else:
        grow_m = 10.0 * COVERAGE_GRID_M
    return shapely.MultiPoint([tuple(p) for p in pois_xy]).convex_hull.buffer(grow_m)


def coverage(east_m: np.ndarray, north_m: np.ndarray, pois_xy: np.ndarray,
             grid_m: float = COVERAGE_GRID_M) -> float:
    """The share of the squares of a `grid_m` grid over coverage_region() that the path passed over."""
    region = coverage_region(pois_xy)
    west, south, east_end, north_end = region.bounds
    ce, cn = np.meshgrid(np.arange(west + grid_m / 2, east_end, grid_m),
                         np.arange(south + grid_m / 2, north_end, grid_m))
    inside = shapely.contains_xy(region, ce, cn)
    i = np.floor((np.asarray(north_m) - south) / grid_m).astype(int)
    j = np.floor((np.asarray(east_m) - west) / grid_m).astype(int)
    ok = (i >= 0) & (i < ce.shape[0]) & (j >= 0) & (j < ce.shape[1])
    seen = np.zeros(ce.shape, dtype=bool)
    seen[i[ok], j[ok]] = True
    return float((seen & inside).sum() / max(inside.sum(), 1))


def path_length_m(east_m: np.ndarray, north_m: np.ndarray) -> float:
    return float(np.sum(np.hypot(np.diff(east_m), np.diff(north_m))))


def farthest_from_pois_m(east_m: np.ndarray, north_m: np.ndarray, pois_xy: np.ndarray) -> float:
    """The largest distance, along the path, from the path to its nearest POI."""
    pois_xy = np.asarray(pois_xy, dtype=float)
    nearest = np.full(np.shape(east_m), np.inf)
    for x, y in pois_xy:
        nearest = np.minimum(nearest, np.hypot(east_m - x, north_m - y))
    return float(nearest.max())


class SharpestTurn:
    """The largest heading change per metre of path, fed chunk by chunk.

    The path is taken at points at least `step_m` apart, so that a rover creeping near an equilibrium (a few
    millimetres per sample) does not turn rounding noise into huge rates; a heading jump at a switch shows
    as a turn of many degrees within one step.
    """

    def __init__(self, step_m: float = 0.1):
        self._step_m = step_m
        self._points: list[tuple[float, float, float]] = []  # the last two points kept: (t_s, east, north)
        self.deg_per_m = 0.0
        self.at_t_s: float | None = None

    def feed(self, t_s, east_m, north_m) -> None:
        t, e, n = (np.atleast_1d(np.asarray(a, dtype=float)) for a in (t_s, east_m, north_m))
        if t.size == 0:
            return
        kept = self._points
        if kept:  # the chain of kept points goes on from the last one
            t, e, n = np.r_[kept[-1][0], t], np.r_[kept[-1][1], e], np.r_[kept[-1][2], n]
        chain = np.array(self._chain(e, n))
        pt, pe, pn = t[chain], e[chain], n[chain]
        if len(kept) == 2:  # the point before the last kept one starts the first turn of this chunk
            pt, pe, pn = np.r_[kept[0][0], pt], np.r_[kept[0][1], pe], np.r_[kept[0][2], pn]
        if pt.size >= 3:
            de, dn = np.diff(pe), np.diff(pn)
            heading = np.arctan2(dn, de)
            turn = np.abs(wrap_pi(heading[1:] - heading[:-1]))
            seg = np.hypot(de, dn)
            rate = np.degrees(turn) / (0.5 * (seg[:-1] + seg[1:]))
            best = int(np.argmax(rate))  # the first of equal maxima, as point by point
            if rate[best] > self.deg_per_m:
                self.deg_per_m, self.at_t_s = float(rate[best]), float(pt[best + 1])
        self._points = list(zip(pt[-2:].tolist(), pe[-2:].tolist(), pn[-2:].tolist()))

    def _chain(self, e: np.ndarray, n: np.ndarray) -> list[int]:
        """Indices of the points kept: the first, then each next point at least step_m from the last kept."""
        # For every point, the next one far enough from it, looked for LOOKAHEAD points ahead at once.
        far = np.full(e.size, -1)
        for offset in range(LOOKAHEAD, 0, -1):
            reach = np.flatnonzero(np.hypot(e[offset:] - e[:-offset], n[offset:] - n[:-offset]) >= self._step_m)
            far[reach] = reach + offset
        far = far.tolist()
        chain = [0]
        i = 0
        while True:
            j = far[i]
            if j < 0:  # creeping: look further, point by point
                j = next((k for k in range(i + LOOKAHEAD + 1, e.size)
                          if math.hypot(e[k] - e[i], n[k] - n[i]) >= self._step_m), -1)
                if j < 0:
                    return chain
            chain.append(j)
            i = j
