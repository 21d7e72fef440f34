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
        self._since_check = 0
        self._last = None  # last raw point, for resampling
        self._carry_m = 0.0

    def reset(self) -> None:
        del self._e[:], self._n[:], self._t[:]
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
        self._e.append(e)
        self._n.append(n)
        self._t.append(t_s)

    def _check(self) -> float | None:
        es, ns = self._e, self._n
        n = len(es)
        hi = n - 1 - self._min_lag
        lo = max(0, n - 1 - self._max_lag)
        if hi <= lo:
            return None
        e, north = np.frombuffer(es), np.frombuffer(ns)
        d2, dn = e[lo:hi] - es[n - 1], north[lo:hi] - ns[n - 1]
        d2 *= d2  # in place, and .nonzero() rather than np.flatnonzero: this runs every check_every_m of path
        dn *= dn
        d2 += dn
        tol2 = self.tolerance_m ** 2
        for j in ((d2 < tol2).nonzero()[0][::-1] + lo).tolist():  # shortest period first
            lag = n - 1 - j
            length = max(self._window, lag)
            first = n - length
            if first - lag < 0:
                continue
            # The oldest sample of the stretch first: a chaotic pass near the present point rarely matches it.
            d_e, d_n = es[first] - es[first - lag], ns[first] - ns[first - lag]
            if d_e * d_e + d_n * d_n >= tol2:
                continue
            de, dn = e[first:n] - e[first - lag:n - lag], north[first:n] - north[first - lag:n - lag]
            if np.all(de * de + dn * dn < tol2):
                return lag * self.spacing_m
        return None
