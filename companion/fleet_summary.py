"""What a simulated fleet run comes to (sans-IO): how close the rovers came to each other, and how often the
fleet watched each POI - a POI is watched while any rover visits it (the visit rule of companion.metrics),
so its idleness is the fleet's, not one rover's."""

from __future__ import annotations

import itertools
import math

from companion.metrics import VisitCounter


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


def fleet_idleness(counters: list[VisitCounter], start_s: float, end_s: float) -> dict[str, dict]:
    """Per POI: the visits of every rover together, and the longest and mean gap between the fleet's visits
    (a gap ends when any rover arrives; the one still open at end_s counts towards the longest)."""
    out = {}
    for k, name in enumerate(counters[0].names):
        intervals = sorted((s, e) for c in counters for s, e in
                           itertools.zip_longest(c.starts[k], c.ends[k], fillvalue=end_s))
        gaps, watched_until = [], start_s
        for s, e in intervals:
            if s > watched_until:
                gaps.append(s - watched_until)
            watched_until = max(watched_until, e)
        open_gap = max(0.0, end_s - watched_until)
        out[name] = {"visits": len(intervals), "longest_gap_s": round(max(gaps + [open_gap]), 1),
                     "mean_gap_s": round(sum(gaps) / len(gaps) if gaps else open_gap, 1)}
    return out
