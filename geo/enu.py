"""WGS84 <-> local East-North-Up about a fixed origin, exact (topocentric), through pyproj."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pyproj import Transformer


@dataclass(frozen=True)
class GeoPoint:
    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0


class LocalFrame:
    """Topocentric ENU frame tangent to the WGS84 ellipsoid at `origin`.

    The conversion goes geodetic -> ECEF -> ENU with pyproj's `topocentric` operation, so it is exact at any
    distance (no flat-earth approximation); altitudes are ellipsoidal heights.
    """

    def __init__(self, origin: GeoPoint):
        self.origin = origin
        pipeline = (
            "+proj=pipeline +step +proj=axisswap +order=2,1 +step +proj=unitconvert +xy_in=deg +xy_out=rad "
            "+step +proj=cart +ellps=WGS84 "
            f"+step +proj=topocentric +ellps=WGS84 +lat_0={origin.lat_deg!r} +lon_0={origin.lon_deg!r} "
            f"+h_0={origin.alt_m!r}"
        )
        # Input order is (lat, lon, h) so that callers never have to remember pyproj's lon/lat order.
        self._transformer = Transformer.from_pipeline(pipeline)

    def to_enu(self, lat_deg, lon_deg, alt_m=None):
        """(lat, lon[, alt]) -> (east_m, north_m, up_m); scalars or arrays."""
        if alt_m is None:
            alt_m = float(self.origin.alt_m) if _scalars(lat_deg, lon_deg) else \
                np.zeros_like(np.asarray(lat_deg, dtype=float)) + self.origin.alt_m
        east, north, up = self._transformer.transform(lat_deg, lon_deg, alt_m)
        return east, north, up

    def to_geodetic(self, east_m, north_m, up_m=None):
        """(east, north[, up]) -> (lat_deg, lon_deg, alt_m); scalars or arrays."""
        if up_m is None:
            up_m = 0.0 if _scalars(east_m, north_m) else np.zeros_like(np.asarray(east_m, dtype=float))
        lat, lon, alt = self._transformer.transform(east_m, north_m, up_m, direction="INVERSE")
        return lat, lon, alt


def _scalars(a, b) -> bool:
    """Both plain floats: pyproj then takes its single-point path, the same numbers several times faster."""
    return isinstance(a, float) and isinstance(b, float)  # no generator: this runs for every message
