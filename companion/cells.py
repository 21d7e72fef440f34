"""Points of interest paired into cells, and the schedule that visits the cells (paper section 2).

Kinds of schedule:
- chain: Pseudocode 1, (P1,P2), (P2,P3), ..., (Pn-1,Pn), then again from the first cell;
- ring: the chain closed by (Pn,P1), as in Figure 10;
- random: K is every pair of POIs; each next cell is drawn uniformly among the cells that share exactly
  one POI with the current one, so the rover always hands over from a POI it is already near;
- custom: the mission's own list of pairs, in order, repeated.

One real POI and no synthetic one: a synthetic POI is placed at a random bearing and distance inside the
fence, and placed anew every time its cell starts again, as section 4.1.2 suggests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from geo.cellframe import CellFrame

if TYPE_CHECKING:
    from companion.config import Mission, Poi

EQ_2_8_FACTOR = 15.0
# "auto" cell time: this much above the lower bound of eq. (2.8), so that a cell is never cut at the bound.
AUTO_CELL_TIME_MARGIN = 1.5
AUTO_SYNTHETIC_NAME = "S-auto"
DETOUR_SYNTHETIC_PREFIX = "S-detour"


def distance_m(a: "Poi", b: "Poi") -> float:
    return math.hypot(b.east_m - a.east_m, b.north_m - a.north_m)


def min_cell_time_s(a: "Poi", b: "Poi", speed_m_s: float) -> float:
    """The lower bound of eq. (2.8): time(l) > 15 * dist(A, B) / v_robot."""
    return EQ_2_8_FACTOR * distance_m(a, b) / speed_m_s


def auto_cell_time_s(a: "Poi", b: "Poi", speed_m_s: float) -> float:
    return math.ceil(AUTO_CELL_TIME_MARGIN * min_cell_time_s(a, b, speed_m_s))


def needs_auto_synthetic(mission: "Mission") -> bool:
    return len(mission.pois) == 1


def build_cells(mission: "Mission") -> list[tuple["Poi", "Poi"]]:
    """The set K of cells the schedule draws from, in schedule order for chain, ring and custom.

    With one POI the partner is the auto synthetic POI at its farthest allowed distance, which bounds
    every cell time the schedule can need.
    """
    pois = list(mission.pois)
    if needs_auto_synthetic(mission):
        far = mission.schedule.synthetic_distance_m[1]
        return [(pois[0], _synthetic(mission, AUTO_SYNTHETIC_NAME, pois[0].east_m + far, pois[0].north_m))]
    kind = mission.schedule.kind
    if kind == "custom":
        return [(mission.poi(a), mission.poi(b)) for a, b in mission.schedule.cells]
    chain = [(pois[i], pois[i + 1]) for i in range(len(pois) - 1)]
    if kind == "chain":
        return chain
    if kind == "ring":
        return chain + [(pois[-1], pois[0])] if len(pois) >= 3 else chain
    return [(pois[i], pois[j]) for i in range(len(pois)) for j in range(i + 1, len(pois))]


def _synthetic(mission: "Mission", name: str, east_m: float, north_m: float) -> "Poi":
    from companion.config import Poi

    lat, lon, _ = mission.frame.to_geodetic(east_m, north_m)
    return Poi(name, float(east_m), float(north_m), float(lat), float(lon), synthetic=True)


@dataclass(frozen=True)
class Cell:
    """One visit of the schedule: the pair (A, B), its frame, and how long the rover stays."""

    index: int  # position in the schedule sequence, counting every visit
    a: "Poi"
    b: "Poi"
    time_s: float
    frame: CellFrame

    @property
    def label(self) -> str:
        return f"{self.a.name}-{self.b.name}"


class Schedule:
    """The sequence S_cells of eq. (2.5) with its times (2.7), drawn lazily with a seeded generator."""

    def __init__(self, mission: "Mission", rng: np.random.Generator):
        self._mission = mission
        self._rng = rng
        self._fence = mission.fence
        self._cells = build_cells(mission)
        self._position = -1  # index into self._cells of the current cell
        self._detours: list[tuple["Poi", "Poi"]] = []
        self._visits = 0
        self._detour_count = 0
        self.current: Cell = self.advance()

    @property
    def cycle_length(self) -> int | None:
        """Cells in one full cycle, or None for a random schedule, which has no cycle."""
        if self._mission.schedule.kind == "random" and not needs_auto_synthetic(self._mission):
            return None
        return len(self._cells)

    def advance(self) -> Cell:
        """Leave the current cell for the next one."""
        if self._detours:
            a, b = self._detours.pop(0)
        else:
            a, b = self._next_pair()
        self.current = self._make_cell(a, b)
        self._visits += 1
        return self.current

    def insert_detour(self) -> "Poi":
        """Section 5: a synthetic POI S and the two cells (A, S), (S, B) come next, then the schedule goes on."""
        a, b = self.current.a, self.current.b
        self._detour_count += 1
        mid_e, mid_n = 0.5 * (a.east_m + b.east_m), 0.5 * (a.north_m + b.north_m)
        s = self._place_synthetic(f"{DETOUR_SYNTHETIC_PREFIX}{self._detour_count}", mid_e, mid_n,
                                  avoid=(a, b))
        self._detours = [(a, s), (s, b)]
        return s

    def _next_pair(self) -> tuple["Poi", "Poi"]:
        m = self._mission
        if needs_auto_synthetic(m):
            p = m.pois[0]
            return p, self._place_synthetic(AUTO_SYNTHETIC_NAME, p.east_m, p.north_m, avoid=(p,))
        if m.schedule.kind == "random" and self._position >= 0:
            cur = self._cells[self._position]
            options = [i for i, c in enumerate(self._cells) if len({c[0].name, c[1].name} &
                                                                    {cur[0].name, cur[1].name}) == 1]
            if options:
                self._position = int(self._rng.choice(options))
                return self._cells[self._position]
            return cur
        self._position = (self._position + 1) % len(self._cells)
        return self._cells[self._position]

    def _make_cell(self, a: "Poi", b: "Poi") -> Cell:
        m = self._mission
        time_s = m.schedule.cell_time_s or auto_cell_time_s(a, b, m.speed_m_s)
        frame = CellFrame.from_points(a.east_m, a.north_m, b.east_m, b.north_m)
        return Cell(self._visits, a, b, float(time_s), frame)

    def _place_synthetic(self, name: str, center_east_m: float, center_north_m: float,
                         avoid: tuple["Poi", ...]) -> "Poi":
        """A random bearing and distance from the centre, inside the shrunk fence, clear of the other POIs."""
        low, high = self._mission.schedule.synthetic_distance_m
        clearance_m = 2.0 * self._mission.visit_radius_m
        for attempt in range(200):
            # After many misses (a tight fence), try shorter distances rather than give up.
            shrink = 0.5 ** (attempt // 50)
            bearing = self._rng.uniform(0.0, 2.0 * math.pi)
            dist = self._rng.uniform(low, high) * shrink
            e, n = center_east_m + dist * math.cos(bearing), center_north_m + dist * math.sin(bearing)
            if self._fence is not None and not self._fence.contains(e, n):
                continue
            if any(math.hypot(e - p.east_m, n - p.north_m) < clearance_m for p in avoid):
                continue
            return _synthetic(self._mission, name, e, n)
        raise RuntimeError(f"no room for synthetic POI {name} inside the fence")
