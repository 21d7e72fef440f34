"""What chaos-patrol is measured against: straight-line patrols of the same POIs at the same speed (sans-IO).

- tour: the shortest closed tour, a ground station's waypoint loop (exact for up to 9 POIs, else nearest
  neighbour improved by 2-opt);
- random: the next POI drawn uniformly among the others;
- maxent-walk: the next POI drawn from the Markov chain of maximum entropy per second over the POIs, moves
  timed by their straight-line travel (companion.maxent; George, Jafarpour and Bullo).

`WaypointPlanner` offers the part of the Planner interface that `plan` and `compare` use (sample,
cell_by_index, drain_events, forget_before): a leg from POI a to POI b plays the part of a cell.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from companion.cells import Poi
from companion.config import Mission
from companion.maxent import max_entropy_chain

STRATEGIES = ("chaotic", "tour", "random", "maxent-walk")
EXACT_TOUR_MAX_POIS = 9


@dataclass(frozen=True)
class Leg:
    index: int
    a: Poi
    b: Poi
    t_start_s: float
    t_end_s: float


def _distances(pois: tuple[Poi, ...]) -> np.ndarray:
    xy = np.array([(p.east_m, p.north_m) for p in pois])
    return np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])


def shortest_tour(dist: np.ndarray) -> list[int]:
    """A shortest closed tour through every point, starting at point 0."""
    n = len(dist)
    if n <= 2:
        return list(range(n))
    if n <= EXACT_TOUR_MAX_POIS:
        best = min(itertools.permutations(range(1, n)),
                   key=lambda rest: sum(dist[a, b] for a, b in zip((0,) + rest, rest + (0,))))
        return [0, *best]
    tour = [0]
    while len(tour) < n:
        tour.append(min((j for j in range(n) if j not in tour), key=lambda j: dist[tour[-1], j]))
    improved = True
    while improved:
        improved = False
        for i in range(1, n - 1):
            for j in range(i + 1, n):
                a, b, c, d = tour[i - 1], tour[i], tour[j], tour[(j + 1) % n]
                if dist[a, c] + dist[b, d] < dist[a, b] + dist[c, d] - 1e-9:
                    tour[i:j + 1] = reversed(tour[i:j + 1])
                    improved = True
    return tour


class WaypointPlanner:
    """Straight legs between POIs at the mission speed, the next POI chosen by `strategy`."""

    def __init__(self, mission: Mission, strategy: str, rng: np.random.Generator):
        if strategy not in STRATEGIES[1:]:
            raise ValueError(f"unknown baseline strategy {strategy!r}")
        self._pois = mission.pois
        self._speed_m_s = mission.speed_m_s
        self._strategy = strategy
        self._rng = rng
        self._dist = _distances(mission.pois)
        self._tour = shortest_tour(self._dist)
        n = len(mission.pois)
        if strategy == "maxent-walk" and n > 1:
            self._chain = max_entropy_chain(~np.eye(n, dtype=bool), self._dist / mission.speed_m_s)[0]
        self._at = 0
        self._legs: list[Leg] = []

    def _next_poi(self) -> int:
        n = len(self._pois)
        if n == 1:
            return 0
        if self._strategy == "tour":
            return self._tour[(self._tour.index(self._at) + 1) % n]
        if self._strategy == "random":
            return int(self._rng.choice([j for j in range(n) if j != self._at]))
        return int(self._rng.choice(n, p=self._chain[self._at]))

    def _extend_to(self, t_s: float) -> None:
        while not self._legs or self._legs[-1].t_end_s < t_s:
            start = self._legs[-1].t_end_s if self._legs else 0.0
            to = self._next_poi()
            # A lone POI is held, not driven to: a leg of one second in place.
            duration = max(self._dist[self._at, to] / self._speed_m_s, 1.0 if to == self._at else 1e-6)
            self._legs.append(Leg(len(self._legs), self._pois[self._at], self._pois[to], start, start + duration))
            self._at = to

    def sample(self, times_s: np.ndarray) -> dict[str, np.ndarray]:
        times_s = np.asarray(times_s, dtype=float)
        if times_s.size:
            self._extend_to(float(times_s[-1]))
        starts = np.array([leg.t_start_s for leg in self._legs])
        i = np.clip(np.searchsorted(starts, times_s, side="right") - 1, 0, len(self._legs) - 1)
        legs = [self._legs[k] for k in i]
        s = np.array([(t - leg.t_start_s) / (leg.t_end_s - leg.t_start_s) for t, leg in zip(times_s, legs)])
        s = np.clip(s, 0.0, 1.0)
        east = np.array([leg.a.east_m for leg in legs]) * (1 - s) + np.array([leg.b.east_m for leg in legs]) * s
        north = np.array([leg.a.north_m for leg in legs]) * (1 - s) + np.array([leg.b.north_m for leg in legs]) * s
        nan = np.full(times_s.size, math.nan)  # no chaotic state on a straight leg
        return {"t_s": times_s, "east_m": east, "north_m": north, "cell": i,
                "system": np.full(times_s.size, self._strategy, dtype=object), "tau": nan, "xhat": nan,
                "yhat": nan, "zhat": nan}

    def cell_by_index(self, index: int) -> Leg:
        return self._legs[index]

    def drain_events(self) -> list:
        return []

    def forget_before(self, t_s: float) -> None:
        """Legs are a few numbers each; all are kept so that any leg index stays valid."""
