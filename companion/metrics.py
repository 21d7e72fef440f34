"""Visits to POIs along a path: how often each POI was watched and the longest time it was not.

A visit starts when the path comes within `radius_m` of the POI and ends when it goes farther than
`EXIT_FACTOR * radius_m`, so a path wobbling on the circle counts once. A gap is the time from the start of
the patrol or the end of a visit to the start of the next visit (or the end of the patrol).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

EXIT_FACTOR = 1.5


@dataclass(frozen=True)
class VisitStats:
    name: str
    visits: int
    longest_gap_s: float
    first_visit_s: float | None


class VisitCounter:
    """Fed with the path chunk by chunk (arrays) or point by point; keeps only O(POIs) state."""

    def __init__(self, pois: list[tuple[str, float, float]], radius_m: float):
        self._names = [p[0] for p in pois]
        self._xy = np.array([(p[1], p[2]) for p in pois], dtype=float).reshape(-1, 2)
        self._radius_m = radius_m
        n = len(pois)
        self._visiting = np.zeros(n, dtype=bool)
        self._visits = np.zeros(n, dtype=int)
        self._gap_start_s = np.full(n, np.nan)  # when the current unwatched stretch began
        self._longest_gap_s = np.zeros(n)
        self._first_visit_s = np.full(n, np.nan)
        self._last_t_s = None

    def feed(self, t_s, east_m, north_m) -> None:
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        e = np.atleast_1d(np.asarray(east_m, dtype=float))
        n = np.atleast_1d(np.asarray(north_m, dtype=float))
        if t.size == 0:
            return
        if self._last_t_s is None:
            self._gap_start_s[:] = t[0]
        for k in range(len(self._names)):
            d = np.hypot(e - self._xy[k, 0], n - self._xy[k, 1])
            label = np.where(d < self._radius_m, 1, np.where(d > EXIT_FACTOR * self._radius_m, -1, 0))
            # Between the two circles the state does not change: carry the last decided label forward.
            carry = 1 if self._visiting[k] else -1
            label = np.concatenate([[carry], label])
            idx = np.where(label != 0, np.arange(label.size), 0)
            state = label[np.maximum.accumulate(idx)] == 1
            starts = np.flatnonzero(~state[:-1] & state[1:])
            ends = np.flatnonzero(state[:-1] & ~state[1:])
            for i in np.sort(np.concatenate([starts, ends])):
                if state[i + 1]:
                    self._longest_gap_s[k] = max(self._longest_gap_s[k], t[i] - self._gap_start_s[k])
                    self._visits[k] += 1
                    if np.isnan(self._first_visit_s[k]):
                        self._first_visit_s[k] = t[i]
                else:
                    self._gap_start_s[k] = t[i]
            self._visiting[k] = state[-1]
        self._last_t_s = float(t[-1])

    def stats(self) -> list[VisitStats]:
        out = []
        for k, name in enumerate(self._names):
            gap = self._longest_gap_s[k]
            if not self._visiting[k] and self._last_t_s is not None:
                gap = max(gap, self._last_t_s - self._gap_start_s[k])
            first = None if np.isnan(self._first_visit_s[k]) else float(self._first_visit_s[k])
            out.append(VisitStats(name, int(self._visits[k]), float(gap), first))
        return out


class SharpestTurn:
    """The largest heading change per metre of path, fed point by point or chunk by chunk.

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
        for t, e, n in zip(np.atleast_1d(t_s), np.atleast_1d(east_m), np.atleast_1d(north_m)):
            self._feed_point(float(t), float(e), float(n))

    def _feed_point(self, t: float, e: float, n: float) -> None:
        pts = self._points
        if pts and math.hypot(e - pts[-1][1], n - pts[-1][2]) < self._step_m:
            return
        pts.append((t, e, n))
        if len(pts) < 3:
            return
        (_, e0, n0), (t1, e1, n1), (_, e2, n2) = pts
        turn = abs(math.remainder(math.atan2(n2 - n1, e2 - e1) - math.atan2(n1 - n0, e1 - e0), 2 * math.pi))
        length = 0.5 * (math.hypot(e1 - e0, n1 - n0) + math.hypot(e2 - e1, n2 - n1))
        rate = math.degrees(turn) / length
        if rate > self.deg_per_m:
            self.deg_per_m, self.at_t_s = rate, t1
        pts.pop(0)
