"""The daemon's clock, injected so that `sim --speedup K` and tests run the same code on simulated time."""

from __future__ import annotations

import asyncio
import time


class WallClock:
    """Monotonic seconds since the clock was made."""

    def __init__(self):
        self._t0 = time.monotonic()

    def now_s(self) -> float:
        return time.monotonic() - self._t0

    async def sleep(self, seconds: float) -> None:
        await asyncio.sleep(max(seconds, 0.0))


class ScaledClock:
    """Simulated seconds running `speedup` times faster than the wall clock (the mock rover server's pace)."""

    def __init__(self, speedup: float):
        if not speedup > 0:
            raise ValueError("speedup must be > 0")
        self.speedup = speedup
        self._t0 = time.monotonic()

    def now_s(self) -> float:
        return (time.monotonic() - self._t0) * self.speedup

    async def sleep(self, seconds: float) -> None:
        await asyncio.sleep(max(seconds, 0.0) / self.speedup)
