"""The geofence in ENU: the polygon shrunk by its margin, less the keep-out zones grown by theirs, where every
setpoint must stay.

One object, one shrink rule (`shrink`), used by the mission loader's checks, the planner, the schedule's
synthetic POIs, the safety gate and the plots. A keep-out is a hole in the area, so whatever keeps a path
inside the fence keeps it out of the keep-outs by the same rule. Keep-outs without a fence make the area
the plane less the keep-outs (a square far larger than any yard stands in for the plane).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

# Half the side of the square that stands in for an unfenced yard, beyond the keep-outs' own extent.
OPEN_GROUND_M = 10_000.0
CIRCLE_QUAD_SEGS = 16  # a round keep-out as a polygon of 64 edges: within 0.1 % of its radius


@dataclass(frozen=True)
class KeepOut:
    """A zone the rover never enters, in ENU about the mission origin: a polygon's vertices, or a circle's
    (east_m, north_m, radius_m); setpoints keep margin_m from it."""

    name: str
    margin_m: float
    polygon_enu: tuple[tuple[float, float], ...] = ()
    circle_enu: tuple[float, float, float] | None = None
    learned: bool = False  # learned by the rover from its range returns (companion.learned_yard), not declared

    @property
    def shape(self) -> shapely.Polygon:
        if self.circle_enu is not None:
            east, north, radius = self.circle_enu
            return shapely.Point(east, north).buffer(radius, quad_segs=CIRCLE_QUAD_SEGS)
        return shapely.Polygon(self.polygon_enu)

    @property
    def zone(self) -> shapely.Polygon:
        """The keep-out grown by its margin: no setpoint inside."""
        return self.shape.buffer(self.margin_m, quad_segs=CIRCLE_QUAD_SEGS) if self.margin_m > 0 else self.shape


def shrink(polygon_enu, margin_m: float, keep_outs: tuple[KeepOut, ...] = ()) -> list[shapely.Polygon]:
    """The pieces the fence falls into when shrunk by its margin and cut by the keep-outs grown by theirs: one
    for a usable fence, none when no room is left, several when a passage narrower than the margins joins two
    areas. polygon_enu None: no fence, the plane less the keep-outs."""
    outer = shapely.Polygon(polygon_enu) if polygon_enu is not None else _open_ground(keep_outs)
    if keep_outs:
        inner = outer.buffer(-margin_m) if margin_m > 0 else outer
        return shrink_area(inner.difference(shapely.unary_union([k.zone for k in keep_outs])), 0.0)
    return shrink_area(outer, margin_m)


def shrink_area(area, margin_m: float) -> list[shapely.Polygon]:
    """The pieces an area falls into when shrunk by margin_m (none: no room left)."""
    inner = area.buffer(-margin_m) if margin_m > 0 else area
    if inner.is_empty:
        return []
    pieces = list(inner.geoms) if hasattr(inner, "geoms") else [inner]
    return [p for p in pieces if isinstance(p, shapely.Polygon) and p.area > 0]


def _open_ground(keep_outs: tuple[KeepOut, ...]) -> shapely.Polygon:
    e0, n0, e1, n1 = shapely.unary_union([k.shape for k in keep_outs]).bounds
    return shapely.box(e0 - OPEN_GROUND_M, n0 - OPEN_GROUND_M, e1 + OPEN_GROUND_M, n1 + OPEN_GROUND_M)


class Fence:
    """The area setpoints stay in: a fence (or none, polygon_enu None) less its keep-outs, one piece (the
    mission loader refuses the others)."""

    def __init__(self, polygon_enu, margin_m: float, keep_outs: tuple[KeepOut, ...] = ()):
        self.polygon_enu = None if polygon_enu is None else tuple((float(e), float(n)) for e, n in polygon_enu)
        self.margin_m = float(margin_m)
        self.keep_outs = tuple(keep_outs)
        if self.polygon_enu is None and not self.keep_outs:
            raise ValueError("an area needs a fence or a keep-out")
        self.polygon = shapely.Polygon(self.polygon_enu) if self.polygon_enu is not None else \
            _open_ground(self.keep_outs)
        pieces = shrink(self.polygon_enu, margin_m, self.keep_outs)
        if len(pieces) != 1:
            raise ValueError(f"the fence shrunk by {margin_m:g} m is {len(pieces)} pieces, not one")
        self.inner = pieces[0]
        shapely.prepare(self.inner)
        self._boundary = self.inner.boundary  # the shrunk fence's ring and every keep-out's grown one
        shapely.prepare(self._boundary)
        fenced_inner = shrink(self.polygon_enu, margin_m)[0] if self.polygon_enu is not None else None
        self._fenced_inner = fenced_inner  # the fence shrunk by its margin, before the keep-outs cut it
        if fenced_inner is not None:
            shapely.prepare(fenced_inner)
        self._forbidden = shapely.unary_union([k.shape for k in self.keep_outs]) if self.keep_outs else None
        if self._forbidden is not None:
            shapely.prepare(self._forbidden)

    @property
    def fenced(self) -> bool:
        """The mission declares a fence (not only keep-outs)."""
        return self.polygon_enu is not None

    def contains(self, east_m: float, north_m: float) -> bool:
        return bool(shapely.contains_xy(self.inner, east_m, north_m))

    def breached(self, east_m: float, north_m: float) -> bool:
        """Beyond the fence itself or inside a keep-out itself, not just in a margin: no plan starts there."""
        fenced = self._fenced_inner
        if fenced is not None and not shapely.contains_xy(fenced, east_m, north_m) and \
                fenced.distance(shapely.Point(east_m, north_m)) > self.margin_m:
            return True
        return self._forbidden is not None and bool(shapely.intersects_xy(self._forbidden, east_m, north_m))

    def beyond_fence_m(self, east_m: float, north_m: float) -> float:
        """How far (east, north) lies outside the fence itself (not its margin; keep-outs aside); 0 inside or
        without a fence."""
        if self.polygon_enu is None or shapely.contains_xy(self.polygon, east_m, north_m):
            return 0.0
        return float(self.polygon.distance(shapely.Point(east_m, north_m)))

    def near_keep_out(self, points_enu: np.ndarray, tolerance_m: float) -> np.ndarray:
        """For each point (N x 2): whether it lies within tolerance_m of a keep-out itself (not its margin)."""
        if self._forbidden is None:
            return np.zeros(len(points_enu), dtype=bool)
        return shapely.dwithin(self._forbidden, shapely.points(points_enu), tolerance_m)

    def clearance_m(self, east_m: float, north_m: float) -> float:
        """How far a point inside the area lies from its boundary (the fence's and the keep-outs'): every
        point closer to it than this is inside too, so a path moving less than this needs no further test."""
        return float(self._boundary.distance(shapely.Point(east_m, north_m)))

    def distance_m(self, east_m: float, north_m: float) -> float:
        """How far (east, north) lies outside the area; 0 inside."""
        if self.contains(east_m, north_m):  # the prepared polygon answers this far faster than distance()
            return 0.0
        return float(self.inner.distance(shapely.Point(east_m, north_m)))

    def distances_m(self, points_enu: np.ndarray) -> np.ndarray:
        """distance_m of each point (N x 2, east and north) at once."""
        out = np.zeros(len(points_enu))
        outside = ~shapely.contains_xy(self.inner, points_enu[:, 0], points_enu[:, 1])
        if outside.any():  # most paths stay inside, where the distance is 0 without measuring it
            out[outside] = shapely.distance(self.inner, shapely.points(points_enu[outside]))
        return out

    def inward_normal(self, east_m: float, north_m: float) -> tuple[float, float]:
        """Unit vector from (east, north) toward the nearest point of the area's boundary, pointing into the
        area: the direction a setpoint that has left (or is about to leave) must turn to. Near a keep-out
        that is away from it."""
        point = shapely.Point(east_m, north_m)
        nearest = shapely.shortest_line(point, self._boundary).coords[1]
        d_e, d_n = nearest[0] - east_m, nearest[1] - north_m
        norm = math.hypot(d_e, d_n)
        if norm == 0:
            return self._toward_inside(east_m, north_m)
        if not self.contains(east_m, north_m):
            return d_e / norm, d_n / norm
        return -d_e / norm, -d_n / norm  # inside: away from the nearest boundary point

    def _toward_inside(self, east_m: float, north_m: float) -> tuple[float, float]:
        c = self.inner.representative_point()
        d_e, d_n = c.x - east_m, c.y - north_m
        norm = math.hypot(d_e, d_n) or 1.0
        return d_e / norm, d_n / norm
