"""Detects periodic motion from the path itself (paper section 5).

The path is resampled every `spacing_m` of arc length. The motion is called periodic when the last stretch
of path, at least one whole period long and never shorter than `window_m`, retraces the stretch one period
earlier to within `tolerance_m` at every sample. A chaotic orbit comes close to its own past often, but it
does not retrace a whole loop of it within centimetres; a loop forced by finite precision or by obstacles
does.
"""

from __future__ import annotations

import math
from array import array

import numpy as np


class PeriodicityDetector:
    def __init__(self, tolerance_m: float, spacing_m: float = 0.5, window_m: float = 15.0,
                 min_period_m: float = 5.0, max_period_m: float = 600.0, check_every_m: float = 5.0):
        self.tolerance_m = tolerance_m
        self.spacing_m = spacing_m
        self._window = max(2, int(round(window_m / spacing_m)))
        self._min_lag = max(2, int(round(min_period_m / spacing_m)))
        self._max_lag = int(round(max_period_m / spacing_m))
        self._capacity = 2 * self._max_lag + self._window
        self._check_every = max(1, int(round(check_every_m / spacing_m)))
        # Samples in growable C arrays: cheap appends (one a step of the planner), read as numpy views by _check.
        self._e, self._n, self._t = array("d"), array("d"), array("d")
        # The samples by square of a grid a little coarser than the tolerance, so that those within the
        # tolerance of a point lie in the 3 x 3 squares around it: _check looks at those only. Values are the
        # samples' indices counted from the first ever kept (_base is the one at position 0), ascending.
        self._square_m = 1.001 * tolerance_m
        self._grid: dict[tuple[int, int], list[int]] = {}
        self._base = 0
        self._since_check = 0
        self._last = None  # last raw point, for resampling
        self._carry_m = 0.0

    def reset(self) -> None:
        del self._e[:], self._n[:], self._t[:]
        self._grid.clear()
        self._since_check = 0
        self._last = None
        self._carry_m = 0.0

    def truncate_after(self, t_s: float) -> None:
        """Forget samples later than t_s (the path after a re-seed was never driven)."""
        count = n = len(self._t)
        while n and self._t[n - 1] > t_s:
            n -= 1
        if n != count:
            del self._e[n:], self._n[n:], self._t[n:]
            self._index_grid()
            self._last = (self._t[n - 1], self._e[n - 1], self._n[n - 1]) if n else None
            self._carry_m = 0.0

    def feed(self, t_s: float, east_m: float, north_m: float) -> float | None:
        """Add a point of the path; returns the period in metres when periodic motion is detected."""
        if self._last is None:
            self._append(t_s, east_m, north_m)
            self._last = (t_s, east_m, north_m)
            return None
        t0, e0, n0 = self._last
        self._last = (t_s, east_m, north_m)
        seg = math.hypot(east_m - e0, north_m - n0)
        if seg <= 0.0:
            return None
        # Place samples every spacing_m along the straight piece from the last point.
        spacing = self.spacing_m
        pos = spacing - self._carry_m
        found = None
        while pos <= seg:
            f = pos / seg
            self._append(t0 + f * (t_s - t0), e0 + f * (east_m - e0), n0 + f * (north_m - n0))
            self._since_check += 1
            if self._since_check >= self._check_every:
                self._since_check = 0
                found = found or self._check()
            pos += spacing
        self._carry_m = seg - (pos - spacing)
        return found

    def _append(self, t_s: float, e: float, n: float) -> None:
        if len(self._t) == self._capacity:
            drop = self._capacity - self._capacity // 2
            del self._e[:drop], self._n[:drop], self._t[:drop]
            self._base += drop
            self._index_grid()
        self._file(self._base + len(self._e), e, n)
        self._e.append(e)
        self._n.append(n)
        self._t.append(t_s)

    def _file(self, index: int, e: float, n: float) -> None:
        key = (math.floor(e / self._square_m), math.floor(n / self._square_m))
        square = self._grid.get(key)
        if square is None:
            self._grid[key] = [index]
        else:
            square.append(index)

    def _index_grid(self) -> None:
        self._grid.clear()
        for position, (e, n) in enumerate(zip(self._e, self._n)):
            self._file(self._base + position, e, n)

    def _near_last(self, lo: int, hi: int) -> list[int]:
        """Positions in [lo, hi) of the samples within the tolerance of the last one, latest first."""
        es, ns = self._e, self._n
        last_e, last_n = es[-1], ns[-1]
        col, row = math.floor(last_e / self._square_m), math.floor(last_n / self._square_m)
        tol2 = self.tolerance_m ** 2
        base = self._base
        near = []
        for key in ((col + i, row + j) for i in (-1, 0, 1) for j in (-1, 0, 1)):
            for index in reversed(self._grid.get(key, ())):
                position = index - base
                if position >= hi:
                    continue
                if position < lo:
                    break
                de, dn = es[position] - last_e, ns[position] - last_n
                if de * de + dn * dn < tol2:
                    near.append(position)
        return sorted(near, reverse=True)

    def _check(self) -> float | None:
        es, ns = self._e, self._n
        n = len(es)
        hi = n - 1 - self._min_lag
        lo = max(0, n - 1 - self._max_lag)
        if hi <= lo:
            return None
        tol2 = self.tolerance_m ** 2
        for j in self._near_last(lo, hi):  # shortest period first
            lag = n - 1 - j
            length = max(self._window, lag)
            first = n - length
            if first - lag < 0:
                continue
            # The oldest sample of the stretch first: a chaotic pass near the present point rarely matches it.
            d_e, d_n = es[first] - es[first - lag], ns[first] - ns[first - lag]
            if d_e * d_e + d_n * d_n >= tol2:
                continue
            e, north = np.frombuffer(es), np.frombuffer(ns)
            de, dn = e[first:n] - e[first - lag:n - lag], north[first:n] - north[first - lag:n - lag]
            if np.all(de * de + dn * dn < tol2):
                return lag * self.spacing_m
        return None
