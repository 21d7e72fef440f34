"""The geofence in ENU: the polygon shrunk by its margin, where every setpoint must stay."""

from __future__ import annotations

import math

import shapely


class Fence:
    def __init__(self, polygon_enu, margin_m: float):
        self.polygon = shapely.Polygon(polygon_enu)
        self.margin_m = margin_m
        inner = self.polygon.buffer(-margin_m)
        # A margin can split a non-convex fence in pieces; patrolling happens in the largest one.
        if isinstance(inner, shapely.MultiPolygon):
            inner = max(inner.geoms, key=lambda g: g.area)
        self.inner = inner
        shapely.prepare(self.inner)
        self._boundary = self.inner.exterior

    def contains(self, east_m: float, north_m: float) -> bool:
        return bool(shapely.contains_xy(self.inner, east_m, north_m))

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
