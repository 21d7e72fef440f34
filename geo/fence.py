"""The geofence in ENU: the polygon shrunk by its margin, where every setpoint must stay.

One object, one shrink rule (`shrink`), used by the mission loader's checks, the planner, the schedule's
synthetic POIs, the safety gate and the plots.
"""

from __future__ import annotations

import math

import numpy as np
import shapely


def shrink(polygon_enu, margin_m: float) -> list[shapely.Polygon]:
    """The pieces the fence falls into when shrunk by its margin: one for a usable fence, none when the
    margin leaves no room, several when a passage narrower than twice the margin joins two areas."""
    inner = shapely.Polygon(polygon_enu).buffer(-margin_m)
    if inner.is_empty:
        return []
    return list(inner.geoms) if isinstance(inner, shapely.MultiPolygon) else [inner]


class Fence:
    """A fence whose shrunk area is one piece (the mission loader refuses the others)."""

    def __init__(self, polygon_enu, margin_m: float):
        self.polygon_enu = tuple((float(e), float(n)) for e, n in polygon_enu)
        self.margin_m = float(margin_m)
        self.polygon = shapely.Polygon(self.polygon_enu)
        pieces = shrink(self.polygon_enu, margin_m)
        if len(pieces) != 1:
            raise ValueError(f"the fence shrunk by {margin_m:g} m is {len(pieces)} pieces, not one")
        self.inner = pieces[0]
        shapely.prepare(self.inner)
        self._boundary = self.inner.exterior

    def contains(self, east_m: float, north_m: float) -> bool:
        return bool(shapely.contains_xy(self.inner, east_m, north_m))

    def clearance_m(self, east_m: float, north_m: float) -> float:
        """How far a point inside the shrunk fence lies from its boundary: every point closer to it than
        this is inside too, so a path moving less than this needs no further test."""
        return float(self._boundary.distance(shapely.Point(east_m, north_m)))

    def distance_m(self, east_m: float, north_m: float) -> float:
        """How far (east, north) lies outside the shrunk fence; 0 inside."""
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
        """Unit vector from (east, north) toward the nearest point of the shrunk fence's boundary, pointing
        into the fence: the direction a setpoint that has left (or is about to leave) must turn to."""
        nearest = self._boundary.interpolate(self._boundary.project(shapely.Point(east_m, north_m)))
        d_e, d_n = nearest.x - east_m, nearest.y - north_m
        if not self.contains(east_m, north_m):
            norm = math.hypot(d_e, d_n)
            return (d_e / norm, d_n / norm) if norm > 0 else self._toward_inside(east_m, north_m)
        # Inside: point away from the nearest boundary point.
        norm = math.hypot(d_e, d_n)
        return (-d_e / norm, -d_n / norm) if norm > 0 else self._toward_inside(east_m, north_m)

    def _toward_inside(self, east_m: float, north_m: float) -> tuple[float, float]:
        c = self.inner.representative_point()
        d_e, d_n = c.x - east_m, c.y - north_m
        norm = math.hypot(d_e, d_n) or 1.0
        return d_e / norm, d_n / norm
