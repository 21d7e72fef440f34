"""How close a simulated fleet's rovers came to each other (sans-IO); how often the fleet watched each POI is
companion.metrics.fleet_visit_stats."""

from __future__ import annotations

import itertools
import math


class ClosestApproach:
    """The least distance between any two rovers' positions, fed at every instant the caller samples."""

    def __init__(self):
        self.distance_m = math.inf
        self.t_s: float | None = None
        self.pair: tuple[int, int] | None = None

    def feed(self, t_s: float, positions: dict[int, tuple[float, float]]) -> None:
        for (a, pa), (b, pb) in itertools.combinations(sorted(positions.items()), 2):
            d = math.hypot(pa[0] - pb[0], pa[1] - pb[1])
            if d < self.distance_m:
                self.distance_m, self.t_s, self.pair = d, t_s, (a, b)

    def as_dict(self) -> dict:
        return {"distance_m": round(self.distance_m, 3), "t_s": self.t_s, "rovers": list(self.pair or ())}
