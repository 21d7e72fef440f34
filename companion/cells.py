"""Points of interest paired into cells, and the schedule that visits the cells (paper section 2).

Kinds of schedule:
- chain: Pseudocode 1, (P1,P2), (P2,P3), ..., (Pn-1,Pn), then again from the first cell;
- ring: the chain closed by (Pn,P1), as in Figure 10;
- random: K is every pair of POIs; each next cell is drawn uniformly among the cells that share exactly
  one POI with the current one, so the rover always hands over from a POI it is already near;
- maxent: K is every pair of POIs, as for random; the next cell keeps the POI of the ending one that has
  waited longer (the planner says which), and is drawn from the maximum-entropy-per-second chain over
  cells (companion.maxent; a move's time is the next cell's time) tilted towards the POI that has waited longest: p(c) ~ p_maxent(c) exp(IDLE_TILT w_c),
  w_c the idleness of c's new POI over the largest among the choices. Among all draws that bring in as much
  waiting on average, this is the one of largest entropy relative to the maximum-entropy chain (a Gibbs
  tilt), so IDLE_TILT alone trades unpredictability for idleness (the watchfulness dial scales it:
  companion.watchfulness). In a fleet the idleness is the fleet's, and a choice whose new POI another rover
  holds weighs exp(-HOLD_TILT) as much, until that POI has waited longer than the longest bound of eq. (2.8):
  a claim (true or spoofed) delays a POI by at most that bound;
- custom: the mission's own list of pairs, in order, repeated.

One real POI and no synthetic one: a synthetic POI is placed at a random bearing and distance inside the
fence, and placed anew every time its cell starts again, as section 4.1.2 suggests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from companion.maxent import max_entropy_chain
from geo.cellframe import CellFrame

if TYPE_CHECKING:
    from companion.config import Mission



@dataclass(frozen=True)
class Poi:
    """A point of interest in the mission's local ENU frame (and where it is on the globe); synthetic ones
    are placed by the program (section 4.1.2)."""

    name: str
    east_m: float
    north_m: float
    lat_deg: float
    lon_deg: float
    synthetic: bool


EQ_2_8_FACTOR = 15.0
# "auto" cell time: this much above the lower bound of eq. (2.8), so that a cell is never cut at the bound.
AUTO_CELL_TIME_MARGIN = 1.5
AUTO_SYNTHETIC_NAME = "S-auto"
DETOUR_SYNTHETIC_PREFIX = "S-detour"
IDLE_TILT = 30.0  # maxent: the weight of idleness against the maximum-entropy draw (tuned with `compare`)
MAXENT_CELL_TIME_MARGIN = 1.01  # maxent's "auto": just above the bound (tuned with `compare`)
HOLD_TILT = 10.0  # maxent in a fleet: the weight against a POI another rover holds (tuned with `compare`)


def distance_m(a: Poi, b: Poi) -> float:
    return math.hypot(b.east_m - a.east_m, b.north_m - a.north_m)


def min_cell_time_s(a: Poi, b: Poi, speed_m_s: float) -> float:
    """The lower bound of eq. (2.8): time(l) > 15 * dist(A, B) / v_robot."""
    return EQ_2_8_FACTOR * distance_m(a, b) / speed_m_s


def needs_auto_synthetic(mission: "Mission") -> bool:
    return len(mission.pois) == 1


def build_cells(mission: "Mission") -> list[tuple[Poi, Poi]]:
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


def _synthetic(mission: "Mission", name: str, east_m: float, north_m: float) -> Poi:
    lat, lon, _ = mission.frame.to_geodetic(east_m, north_m)
    return Poi(name, float(east_m), float(north_m), float(lat), float(lon), synthetic=True)


def shares_one_poi(a: tuple[Poi, Poi], b: tuple[Poi, Poi]) -> bool:
    return len({a[0].name, a[1].name} & {b[0].name, b[1].name}) == 1


def auto_margin(mission: "Mission") -> float:
    """The factor above the bound of eq. (2.8) that an "auto" cell time takes."""
    if mission.schedule.cell_end == "visits":
        return 1.0
    return MAXENT_CELL_TIME_MARGIN if mission.schedule.kind == "maxent" else AUTO_CELL_TIME_MARGIN


def cell_time_s(mission: "Mission", a: Poi, b: Poi) -> float:
    """The cell's time: the mission's, else "auto": the margin above eq. (2.8), or with cell_end = "visits"
    the bound itself, the time by which the cell has surely done its job."""
    if mission.schedule.cell_time_s:
        return float(mission.schedule.cell_time_s)
    return float(math.ceil(auto_margin(mission) * min_cell_time_s(a, b, mission.speed_m_s)))


def longest_bound_s(mission: "Mission") -> float:
    """The longest bound of eq. (2.8) among the cells: no cell needs longer to do its job."""
    return max(min_cell_time_s(a, b, mission.speed_m_s) for a, b in build_cells(mission))


def overdue_s(mission: "Mission") -> float | None:
    """maxent with cell_end = "visits": the idleness past which a POI left out of the current cell is
    overdue, the longest bound of eq. (2.8) among the cells (no cell needs longer to do its job); with
    `watchfulness`, the dial's fraction of that bound. None for the other schedules, whose next cell does not
    depend on who waits, and at watchfulness 0."""
    dial = mission.schedule.watchfulness
    if mission.schedule.kind != "maxent" or needs_auto_synthetic(mission):
        return None
    if dial is not None:
        fraction = dial.overdue_fraction
    else:
        fraction = 1.0 if mission.schedule.cell_end == "visits" else None
    if fraction is None:
        return None
    return fraction * longest_bound_s(mission)


def idle_tilt(mission: "Mission") -> float:
    """maxent: the weight of idleness in the draw, IDLE_TILT or the watchfulness dial's share of it."""
    dial = mission.schedule.watchfulness
    return IDLE_TILT if dial is None else dial.tilt(IDLE_TILT)


def cell_chain(mission: "Mission") -> tuple[list[tuple[Poi, Poi]], np.ndarray]:
    """The schedule as a Markov chain over build_cells(): the transition matrix (before any idleness tilt)."""
    cells = build_cells(mission)
    n = len(cells)
    kind = mission.schedule.kind
    if kind in ("random", "maxent") and n > 1 and not needs_auto_synthetic(mission):
        allowed = np.array([[shares_one_poi(c, d) for d in cells] for c in cells])
        if kind == "random":
            return cells, allowed / allowed.sum(axis=1, keepdims=True)
        hold = np.array([cell_time_s(mission, *c) for c in cells])
        return cells, max_entropy_chain(allowed, np.broadcast_to(hold, (n, n)))[0]
    return cells, np.roll(np.eye(n), 1, axis=1)  # in order, then again


@dataclass(frozen=True)
class Handover:
    """What the planner tells the schedule as a cell ends: the cell POI the next cell keeps, how long
    every POI has gone unwatched (by the fleet, in a fleet), and the POIs other rovers of the fleet hold."""

    kept: str
    idle_s: dict[str, float]
    held: frozenset[str] = frozenset()


@dataclass(frozen=True)
class Cell:
    """One visit of the schedule: the pair (A, B), its frame, and how long the rover stays."""

    index: int  # position in the schedule sequence, counting every visit
    a: Poi
    b: Poi
    time_s: float
    frame: CellFrame

    @property
    def label(self) -> str:
        return f"{self.a.name}-{self.b.name}"


class Schedule:
    """The sequence S_cells of eq. (2.5) with its times (2.7), drawn lazily with a seeded generator."""

    def __init__(self, mission: "Mission", rng: np.random.Generator, first: tuple[str, str] | None = None):
        """`first`: the POI names of the cell to start in (one of K), else the schedule's own first."""
        self._mission = mission
        self._rng = rng
        self._fence = mission.fence
        self._cells, self._chain = cell_chain(mission)
        self._idle_tilt = idle_tilt(mission)
        self._position = -1  # index into self._cells of the current cell
        self._detours: list[tuple[Poi, Poi]] = []
        self._visits = 0
        self._detour_count = 0
        self._hold_release_s = longest_bound_s(mission)
        self.current: Cell = self.advance() if first is None else self._start_in(first)

    @property
    def cycle_length(self) -> int | None:
        """Cells in one full cycle, or None for a random schedule, which has no cycle."""
        if self._mission.schedule.kind in ("random", "maxent") and not needs_auto_synthetic(self._mission):
            return None
        return len(self._cells)

    def advance(self, handover: Handover | None = None) -> Cell:
        """Leave the current cell for the next one."""
        if self._detours:
            a, b = self._detours.pop(0)
        elif self._mission.schedule.kind == "maxent" and self._position >= 0 and len(self._cells) > 1:
            a, b = self._next_maxent_pair(handover)
        else:
            a, b = self._next_pair()
        self.current = self._make_cell(a, b)
        self._visits += 1
        return self.current

    def _start_in(self, names: tuple[str, str]) -> Cell:
        self._position = next(i for i, (a, b) in enumerate(self._cells) if {a.name, b.name} == set(names))
        self.current = self._make_cell(*self._cells[self._position])
        self._visits += 1
        return self.current

    def insert_detour(self, b_first: bool = False) -> Poi:
        """Section 5: a synthetic POI S and the two cells (A, S), (S, B) come next, then the schedule goes on;
        (S, B) first with b_first (B is overdue: a detour must not keep it waiting a cell longer)."""
        a, b = self.current.a, self.current.b
        self._detour_count += 1
        mid_e, mid_n = 0.5 * (a.east_m + b.east_m), 0.5 * (a.north_m + b.north_m)
        s = self._place_synthetic(f"{DETOUR_SYNTHETIC_PREFIX}{self._detour_count}", mid_e, mid_n,
                                  avoid=(a, b))
        self._detours = [(s, b), (a, s)] if b_first else [(a, s), (s, b)]
        return s

    def _next_pair(self) -> tuple[Poi, Poi]:
        m = self._mission
        if needs_auto_synthetic(m):
            p = m.pois[0]
            return p, self._place_synthetic(AUTO_SYNTHETIC_NAME, p.east_m, p.north_m, avoid=(p,))
        if m.schedule.kind == "random" and self._position >= 0:
            cur = self._cells[self._position]
            options = [i for i, c in enumerate(self._cells) if shares_one_poi(c, cur)]
            if options:
                self._position = int(self._rng.choice(options))
                return self._cells[self._position]
            return cur
        self._position = (self._position + 1) % len(self._cells)
        return self._cells[self._position]

    def _next_maxent_pair(self, handover: Handover | None) -> tuple[Poi, Poi]:
        cur = self._cells[self._position]
        options = [i for i, c in enumerate(self._cells) if shares_one_poi(c, cur)]
        holding = [i for i in options if handover is not None and
                   handover.kept in (self._cells[i][0].name, self._cells[i][1].name)]
        if holding:  # hand over from the kept POI (none of K after a detour's synthetic POI)
            options = holding
        weights = self._chain[self._position, options]
        if holding:
            new = [self._cells[i][1] if self._cells[i][0].name == handover.kept else self._cells[i][0]
                   for i in options]
            idle = np.array([handover.idle_s.get(p.name, 0.0) for p in new])
            if idle.max() > 0.0:
                weights = weights * np.exp(self._idle_tilt * (idle / idle.max() - 1.0))
            held = np.array([p.name in handover.held and handover.idle_s.get(p.name, 0.0) <= self._hold_release_s
                             for p in new])
            weights = weights * np.where(held, math.exp(-HOLD_TILT), 1.0)
        self._position = int(self._rng.choice(options, p=weights / weights.sum()))
        return self._cells[self._position]

    def _make_cell(self, a: Poi, b: Poi) -> Cell:
        frame = CellFrame.from_points(a.east_m, a.north_m, b.east_m, b.north_m)
        return Cell(self._visits, a, b, cell_time_s(self._mission, a, b), frame)

    def _place_synthetic(self, name: str, center_east_m: float, center_north_m: float,
                         avoid: tuple[Poi, ...]) -> Poi:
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
