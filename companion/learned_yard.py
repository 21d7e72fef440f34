"""The yard the rover learns: range returns seen again and again at one place become static obstacles, which
the planner keeps the path off as it does declared keep-outs, and which are forgotten once the beams see the
ground there free.

The ground is a grid of CELL_M cells about the mission origin. A return puts a *sighting* on its cell; the
same cell counts another sighting only once SIGHTING_GAP_S have passed since its last counted one and the
rover sees it from SIGHTING_MOVE_M or more away from where that one was seen: a second look from another place
at another time, not the same stare repeated at 10 Hz. A cell with LEARN_SIGHTINGS sightings is learned. A
beam that sees clearly past a cell (its centre well inside the beam, CLEAR_MARGIN_M short of the reading) is a
*clear look*; FORGET_LOOKS of them, CLEAR_GAP_S apart with no return on the cell in between, forget it (a
cart moved, a person walked on), learned or not. So one return never learns anything, something met on one
pass only is not kept, and something that stays put is learned by the third pass (docs/keep-outs.md).

Learned cells become shapes (`shapes`): touching cells are one obstacle, its outline with the holes filled.
`plan_area` turns them into keep-outs of the fence's margin beside the declared ones, dropping any that would
cover a POI, cut the fence into pieces, or close the band between the two POIs of a cell (`closes_cell`). `to_record` / `cells_from_record` are the JSON the daemon keeps
per mission across runs; cells are written as lat/lon so a moved mission origin keeps them in place.

Sans-IO: times come in as t_s, poses as (east_m, north_m, yaw_rad) with yaw ENU (from east, counter-clockwise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np
import shapely

from companion import mission_format as fmt
from companion.obstacles import Beams
from geo.angles import wrap_pi
from geo.enu import LocalFrame
from geo.fence import Fence, KeepOut, shrink

CELL_M = 0.25
LEARN_SIGHTINGS = 3
SIGHTING_GAP_S = 30.0
SIGHTING_MOVE_M = 1.0
FORGET_LOOKS = 3
CLEAR_GAP_S = 1.0
CLEAR_MARGIN_M = 0.5  # a beam proves a cell free only if its reading lies this far beyond the cell
CLEAR_REACH_M = 8.0  # and no further away than this: far cells are crossed by beams at grazing widths
WIDE_BEAM_HALF_RAD = math.radians(10.0)  # a proximity sector: its return may lie anywhere across it ...
SPREAD_STEP_RAD = math.radians(5.0)  # ... so it is sighted at points this far apart across it
JOIN_M = 0.05  # cells are grown by this before they are joined, so that cells touching at a corner are one
SIMPLIFY_M = 0.02
WAY_M = 1.0  # a learned obstacle must leave a way this wide between the POIs of a cell
RECORD_VERSION = 1
RECORD_DECIMALS = 8  # degrees: about a millimetre, far finer than a cell


@dataclass
class _Cell:
    sightings: int
    sighted_s: float  # when the last counted sighting was made ...
    sighted_from: tuple[float, float]  # ... and from where
    looks: int = 0  # clear looks since the last return on it
    looked_s: float = -math.inf
    learned: bool = False


class LearnedYard:
    """The evidence for every cell a return fell in, and which cells are learned.

    `revision` changes whenever the set of learned cells does, so a caller can tell when to re-plan and
    save. Cells from an earlier run (`learned`) start learned."""

    def __init__(self, learned: Iterable[tuple[int, int]] = ()):
        self._cells: dict[tuple[int, int], _Cell] = {
            key: _Cell(LEARN_SIGHTINGS, -math.inf, (math.inf, math.inf), learned=True) for key in learned}
        self._centres: np.ndarray | None = None  # cached centres of the cells, in the order of _keys
        self._keys: list[tuple[int, int]] = []
        self.revision = 0

    @property
    def learned_cells(self) -> frozenset[tuple[int, int]]:
        return frozenset(k for k, c in self._cells.items() if c.learned)

    def observe(self, beams: Beams, east_m: float, north_m: float, yaw_rad: float) -> None:
        """One range message seen from this pose: clear looks first, then the returns (a cell both crossed
        and hit in one message, by different beams, was hit)."""
        known = ~np.isnan(beams.distance_m)
        if not known.any():
            return
        t_s = beams.t_s
        self._clear_looks(t_s, east_m, north_m, yaw_rad - beams.centre_rad[known], beams.half_width_rad[known],
                          beams.distance_m[known])
        hit = known & beams.hit & (np.nan_to_num(beams.distance_m) > 0)
        if hit.any():
            self._sightings(t_s, east_m, north_m, yaw_rad - beams.centre_rad[hit], beams.half_width_rad[hit],
                            beams.distance_m[hit])

    def _sightings(self, t_s: float, east_m: float, north_m: float, bearing_rad: np.ndarray, half_rad: np.ndarray,
                   distance_m: np.ndarray) -> None:
        angles, distances = [], []
        for bearing, half, distance in zip(bearing_rad.tolist(), half_rad.tolist(), distance_m.tolist()):
            if half < WIDE_BEAM_HALF_RAD:
                angles.append(bearing)
                distances.append(distance)
                continue
            inside = half - SPREAD_STEP_RAD / 2  # a sector's edge is its neighbour's to report as much
            count = int(math.ceil(2 * inside / SPREAD_STEP_RAD)) + 1
            angles.extend(np.linspace(bearing - inside, bearing + inside, count).tolist())
            distances.extend([distance] * count)
        a, d = np.array(angles), np.array(distances)
        keys = np.floor(np.column_stack([east_m + d * np.cos(a), north_m + d * np.sin(a)]) / CELL_M).astype(int)
        changed = False
        for key in {(int(i), int(j)) for i, j in keys.tolist()}:
            cell = self._cells.get(key)
            if cell is None:
                self._cells[key] = _Cell(1, t_s, (east_m, north_m))
                self._centres = None
                continue
            cell.looks = 0
            if t_s - cell.sighted_s >= SIGHTING_GAP_S and \
                    math.dist(cell.sighted_from, (east_m, north_m)) >= SIGHTING_MOVE_M:
                cell.sightings += 1
                cell.sighted_s, cell.sighted_from = t_s, (east_m, north_m)
                if cell.sightings >= LEARN_SIGHTINGS and not cell.learned:
                    cell.learned = changed = True
        if changed:
            self.revision += 1

    def _clear_looks(self, t_s: float, east_m: float, north_m: float, bearing_rad: np.ndarray, half_rad: np.ndarray,
                     distance_m: np.ndarray) -> None:
        if not self._cells:
            return
        centres = self._cell_centres()
        de, dn = centres[:, 0] - east_m, centres[:, 1] - north_m
        r = np.hypot(de, dn)
        near = np.flatnonzero((r < CLEAR_REACH_M) & (r < distance_m.max() - CLEAR_MARGIN_M) & (r > CELL_M))
        if not len(near):
            return
        r = r[near]
        off = np.abs(wrap_pi(np.arctan2(dn[near], de[near])[:, None] - bearing_rad[None, :]))
        # The whole cell inside the beam, not just its centre: a beam grazing a post's cell proves nothing.
        inside = off + np.arctan2(CELL_M * math.sqrt(0.5), r)[:, None] <= half_rad[None, :]
        clear = (inside & (r[:, None] < distance_m[None, :] - CLEAR_MARGIN_M)).any(axis=1)
        forgotten = []
        for index in near[clear].tolist():
            key = self._keys[index]
            cell = self._cells[key]
            if t_s - cell.looked_s < CLEAR_GAP_S:
                continue
            cell.looks += 1
            cell.looked_s = t_s
            if cell.looks >= FORGET_LOOKS:
                forgotten.append(key)
        for key in forgotten:
            if self._cells.pop(key).learned:
                self.revision += 1
        if forgotten:
            self._centres = None

    def _cell_centres(self) -> np.ndarray:
        if self._centres is None:
            self._keys = list(self._cells)
            self._centres = (np.array(self._keys, dtype=float).reshape(-1, 2) + 0.5) * CELL_M
        return self._centres


def shapes(cells: Iterable[tuple[int, int]]) -> list[shapely.Polygon]:
    """One outline per obstacle: cells that touch (at a side or a corner) joined, holes filled; ordered
    west to east, then south to north, so that names follow the ground."""
    boxes = [shapely.box(i * CELL_M, j * CELL_M, (i + 1) * CELL_M, (j + 1) * CELL_M) for i, j in cells]
    if not boxes:
        return []
    union = shapely.unary_union(boxes).buffer(JOIN_M, join_style="mitre")
    parts = list(union.geoms) if hasattr(union, "geoms") else [union]
    outlines = [shapely.Polygon(p.exterior).simplify(SIMPLIFY_M) for p in parts]
    return sorted(outlines, key=lambda p: (p.bounds[0], p.bounds[1]))


@dataclass(frozen=True)
class PlanArea:
    """The area the planner keeps the path in: the declared fence and keep-outs and the learned obstacles
    that may be added (`learned`), and why the others were dropped (`dropped`, one line each)."""

    fence: Fence | None
    learned: tuple[KeepOut, ...]
    dropped: tuple[str, ...]


def plan_area(declared: Fence | None, pois: Sequence, outlines: Sequence[shapely.Polygon],
              cells: Sequence[tuple] = ()) -> PlanArea:
    """The declared area (declared: the mission's fence, None without fence and keep-outs) with each learned
    outline as a keep-out of the fence's margin, unless it would cover a POI (grown by the margin), cut the
    area into pieces, or close a cell's band (cells: the schedule's POI pairs). Outlines whose grown zones
    overlap - the pieces of one wall seen in parts - are judged together: taken one by one, all but the last
    would leave the way open."""
    polygon = declared.polygon_enu if declared is not None else None
    margin_m = declared.margin_m if declared is not None else fmt.FENCE.default_of("margin_m")
    kept = list(declared.keep_outs) if declared is not None else []
    learned, dropped = [], []
    zones = []
    for outline in outlines:
        east, north = (round(v, 1) + 0.0 for v in outline.centroid.coords[0])  # + 0.0: no "-0.0"
        zone = KeepOut(f"learned obstacle at ({east:.1f}, {north:.1f})", margin_m,
                       polygon_enu=tuple(outline.exterior.coords[:-1]), learned=True)
        covered = [p.name for p in pois if zone.zone.intersects(shapely.Point(p.east_m, p.north_m))]
        if covered:
            dropped.append(f"{zone.name}: not planned round, it covers POI {covered[0]!r} grown by {margin_m:g} m")
        else:
            zones.append(zone)
    for group in _overlapping(zones):
        name = group[0].name if len(group) == 1 else f"{group[0].name} and {len(group) - 1} touching it"
        pieces = shrink(polygon, margin_m, tuple(kept + learned + group))
        if len(pieces) != 1:
            dropped.append(f"{name}: not planned round, grown by {margin_m:g} m it cuts the fence into "
                           f"{len(pieces)} pieces")
            continue
        closed = next(((a, b) for a, b in cells if closes_cell(pieces[0], a, b)), None)
        if closed is not None:
            dropped.append(f"{name}: not planned round, grown by {margin_m:g} m it closes the way between "
                           f"{closed[0].name!r} and {closed[1].name!r}; the range sensors keep to it")
            continue
        learned.extend(group)
    if not learned:
        return PlanArea(declared, (), tuple(dropped))
    return PlanArea(Fence(polygon, margin_m, tuple(kept + learned)), tuple(learned), tuple(dropped))


def _overlapping(zones: list[KeepOut]) -> list[list[KeepOut]]:
    """The zones in groups whose grown shapes overlap, each group in the zones' order."""
    if not zones:
        return []
    union = shapely.unary_union([z.zone for z in zones])
    parts = list(union.geoms) if hasattr(union, "geoms") else [union]
    groups: dict[int, list[KeepOut]] = {}
    for zone in zones:
        part = next(i for i, p in enumerate(parts) if p.intersects(zone.zone))
        groups.setdefault(part, []).append(zone)
    return sorted(groups.values(), key=lambda g: zones.index(g[0]))


def closes_cell(area: shapely.Polygon, a, b) -> bool:
    """Whether the area leaves no way WAY_M wide from POI a to POI b within the band about the line between
    them, as wide as they are apart: the band the chaotic path switches lobes across. A keep-out across the
    whole band, or all but a gap narrower than that, turns every switch back, and the planner has no other
    way round (an obstacle met by the range sensors instead re-seeds the path from where the rover turned,
    which finds one)."""
    line = shapely.LineString([(a.east_m, a.north_m), (b.east_m, b.north_m)])
    band = line.buffer(line.length / 2, cap_style="flat")
    ways = band.intersection(area).buffer(-WAY_M / 2)
    parts = list(ways.geoms) if hasattr(ways, "geoms") else [ways]
    # The band's ends pass through the POIs, so what is left of it keeps WAY_M / 2 off them.
    start, end = (shapely.Point(p.east_m, p.north_m).buffer(WAY_M) for p in (a, b))
    return not any(p.intersects(start) and p.intersects(end) for p in parts)


def to_record(cells: Iterable[tuple[int, int]], frame: LocalFrame, mission_name: str) -> dict:
    """The learned cells as JSON-ready data: their centres as lat/lon."""
    keys = sorted(cells)
    centres = (np.array(keys, dtype=float).reshape(-1, 2) + 0.5) * CELL_M
    lat, lon, _ = frame.to_geodetic(centres[:, 0], centres[:, 1])
    points = np.round(np.column_stack([np.atleast_1d(lat), np.atleast_1d(lon)]), RECORD_DECIMALS).tolist()
    return {"version": RECORD_VERSION, "mission": mission_name, "cell_m": CELL_M, "cells_lat_lon": points}


def cells_from_record(record, frame: LocalFrame) -> frozenset[tuple[int, int]]:
    """The learned cells of a record in this frame; ValueError naming what is wrong with it."""
    if not isinstance(record, dict):
        raise ValueError("not a JSON object")
    if record.get("version") != RECORD_VERSION:
        raise ValueError(f"version: {record.get('version')!r} is not {RECORD_VERSION}")
    points = record.get("cells_lat_lon")
    if not isinstance(points, list) or not all(
            isinstance(p, list) and len(p) == 2 and all(isinstance(v, (int, float)) and math.isfinite(v) for v in p)
            for p in points):
        raise ValueError("cells_lat_lon: not a list of [lat, lon] pairs of numbers")
    if not points:
        return frozenset()
    lat, lon = np.array(points, dtype=float).T
    if (np.abs(lat) > 90).any() or (np.abs(lon) > 180).any():
        raise ValueError("cells_lat_lon: a latitude or longitude out of range")
    east, north, _ = frame.to_enu(lat, lon)
    keys = np.floor(np.column_stack([np.atleast_1d(east), np.atleast_1d(north)]) / CELL_M).astype(int)
    return frozenset((int(i), int(j)) for i, j in keys.tolist())
