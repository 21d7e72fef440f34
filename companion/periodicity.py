"""Detects periodic motion from the path itself (paper section 5).

The path is resampled every `spacing_m` of arc length. The motion is called periodic when the last stretch
of path, at least one whole period long and never shorter than `window_m`, retraces the stretch one period
earlier to within `tolerance_m` at every sample. A chaotic orbit comes close to its own past often, but it
does not retrace a whole loop of it within centimetres; a loop forced by finite precision or by obstacles
does.
"""

from __future__ import annotations

import math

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
        self._xy = np.empty((self._capacity, 2))
        self._t = np.empty(self._capacity)
        self._count = 0
        self._since_check = 0
        self._last = None  # last raw point, for resampling
        self._carry_m = 0.0

    def reset(self) -> None:
        self._count = 0
        self._since_check = 0
        self._last = None
        self._carry_m = 0.0

    def truncate_after(self, t_s: float) -> None:
        """Forget samples later than t_s (the path after a re-seed was never driven)."""
        n = self._count
        while n and self._t[n - 1] > t_s:
            n -= 1
        if n != self._count:
            self._count = n
            self._last = (self._t[n - 1], self._xy[n - 1, 0], self._xy[n - 1, 1]) if n else None
            self._carry_m = 0.0

    def feed(self, t_s: float, east_m: float, north_m: float) -> float | None:
        """Add a point of the path; returns the period in metres when periodic motion is detected."""
        if self._last is None:
            self._append(t_s, east_m, north_m)
            self._last = (t_s, east_m, north_m)
            return None
        t0, e0, n0 = self._last
        seg = math.hypot(east_m - e0, north_m - n0)
        found = None
        if seg > 0.0:
            # Place samples every spacing_m along the straight piece from the last point.
            pos = self.spacing_m - self._carry_m
            while pos <= seg:
                f = pos / seg
                self._append(t0 + f * (t_s - t0), e0 + f * (east_m - e0), n0 + f * (north_m - n0))
                self._since_check += 1
                if self._since_check >= self._check_every:
                    self._since_check = 0
                    found = found or self._check()
                pos += self.spacing_m
            self._carry_m = seg - (pos - self.spacing_m)
        self._last = (t_s, east_m, north_m)
        return found

    def _append(self, t_s: float, e: float, n: float) -> None:
        if self._count == self._capacity:
            keep = self._capacity // 2
            self._xy[:keep] = self._xy[self._count - keep:self._count]
            self._t[:keep] = self._t[self._count - keep:self._count]
            self._count = keep
        self._xy[self._count] = (e, n)
        self._t[self._count] = t_s
        self._count += 1

    def _check(self) -> float | None:
        n = self._count
        xy = self._xy[:n]
        last = xy[n - 1]
        hi = n - 1 - self._min_lag
        lo = max(0, n - 1 - self._max_lag)
        if hi <= lo:
            return None
        d2 = np.sum((xy[lo:hi] - last) ** 2, axis=1)
        tol2 = self.tolerance_m ** 2
        for j in np.flatnonzero(d2 < tol2)[::-1] + lo:  # shortest period first
            lag = n - 1 - j
            length = max(self._window, lag)
            if n - length - lag < 0:
                continue
            a = xy[n - length:n]
            b = xy[n - length - lag:n - lag]
            if np.all(np.sum((a - b) ** 2, axis=1) < tol2):
                return lag * self.spacing_m
        return None
