"""WGS84 <-> local East-North-Up about a fixed origin, exact (topocentric): geodetic -> ECEF -> ENU and back.

The textbook conversions (e.g. Hofmann-Wellenhof, GNSS, sections 5.6 and 10.2), so that the on-board install
needs no projection library; tests/test_geo.py checks them against PROJ's `topocentric` operation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

A_M = 6378137.0  # WGS84 semi-major axis
FLATTENING = 1 / 298.257223563
E2 = FLATTENING * (2 - FLATTENING)  # first eccentricity squared
# Each iteration of the latitude multiplies its error by about E2 (1/150), from a first guess already within
# 1e-5 rad of any point within 20 km of the surface: five reach double precision.
LATITUDE_ITERATIONS = 5

# The same formulas on plain floats (fast, and floats come back) or on arrays.
_SCALAR = SimpleNamespace(sin=math.sin, cos=math.cos, atan2=math.atan2, sqrt=math.sqrt, hypot=math.hypot,
                          degrees=math.degrees, radians=math.radians)
_ARRAY = SimpleNamespace(sin=np.sin, cos=np.cos, atan2=np.arctan2, sqrt=np.sqrt, hypot=np.hypot,
                         degrees=np.degrees, radians=np.radians)


@dataclass(frozen=True)
class GeoPoint:
    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0


class LocalFrame:
    """Topocentric ENU frame tangent to the WGS84 ellipsoid at `origin`: exact at any distance (no flat-earth
    approximation); altitudes are ellipsoidal heights."""

    def __init__(self, origin: GeoPoint):
        self.origin = origin
        lat0, lon0 = math.radians(origin.lat_deg), math.radians(origin.lon_deg)
        self._sin_lat0, self._cos_lat0 = math.sin(lat0), math.cos(lat0)
        self._sin_lon0, self._cos_lon0 = math.sin(lon0), math.cos(lon0)
        self._x0, self._y0, self._z0 = _ecef(_SCALAR, lat0, lon0, float(origin.alt_m))

    def to_enu(self, lat_deg, lon_deg, alt_m=None):
        """(lat, lon[, alt]) -> (east_m, north_m, up_m); scalars or arrays."""
        f, (lat_deg, lon_deg) = _kind(lat_deg, lon_deg)
        if alt_m is None:
            alt_m = float(self.origin.alt_m) if f is _SCALAR else np.zeros_like(lat_deg) + self.origin.alt_m
        elif f is _ARRAY:
            alt_m = np.asarray(alt_m, dtype=float)
        x, y, z = _ecef(f, f.radians(lat_deg), f.radians(lon_deg), alt_m)
        dx, dy, dz = x - self._x0, y - self._y0, z - self._z0
        east = -self._sin_lon0 * dx + self._cos_lon0 * dy
        north = (-self._sin_lat0 * self._cos_lon0 * dx - self._sin_lat0 * self._sin_lon0 * dy
                 + self._cos_lat0 * dz)
        up = self._cos_lat0 * self._cos_lon0 * dx + self._cos_lat0 * self._sin_lon0 * dy + self._sin_lat0 * dz
        return east, north, up

    def to_geodetic(self, east_m, north_m, up_m=None):
        """(east, north[, up]) -> (lat_deg, lon_deg, alt_m); scalars or arrays."""
        f, (east_m, north_m) = _kind(east_m, north_m)
        if up_m is None:
            up_m = 0.0 if f is _SCALAR else np.zeros_like(east_m)
        elif f is _ARRAY:
            up_m = np.asarray(up_m, dtype=float)
        # The transpose of to_enu's rotation, then ECEF -> geodetic.
        x = (self._x0 - self._sin_lon0 * east_m - self._sin_lat0 * self._cos_lon0 * north_m
             + self._cos_lat0 * self._cos_lon0 * up_m)
        y = (self._y0 + self._cos_lon0 * east_m - self._sin_lat0 * self._sin_lon0 * north_m
             + self._cos_lat0 * self._sin_lon0 * up_m)
        z = self._z0 + self._cos_lat0 * north_m + self._sin_lat0 * up_m
        p = f.hypot(x, y)
        lat = f.atan2(z, p * (1 - E2))
        for _ in range(LATITUDE_ITERATIONS):
            sin_lat = f.sin(lat)
            lat = f.atan2(z + E2 * _prime_vertical_radius(f, sin_lat) * sin_lat, p)
        sin_lat = f.sin(lat)
        # Stable at every latitude (no division by cos(lat)).
        alt = p * f.cos(lat) + z * sin_lat - A_M * f.sqrt(1 - E2 * sin_lat * sin_lat)
        return f.degrees(lat), f.degrees(f.atan2(y, x)), alt


def _ecef(f, lat_rad, lon_rad, alt_m):
    sin_lat, cos_lat = f.sin(lat_rad), f.cos(lat_rad)
    n = _prime_vertical_radius(f, sin_lat)
    return ((n + alt_m) * cos_lat * f.cos(lon_rad), (n + alt_m) * cos_lat * f.sin(lon_rad),
            (n * (1 - E2) + alt_m) * sin_lat)


def _prime_vertical_radius(f, sin_lat):
    return A_M / f.sqrt(1 - E2 * sin_lat * sin_lat)


def _kind(a, b):
    """Plain floats (ints too) stay floats; anything else becomes float arrays."""
    if isinstance(a, (float, int)) and isinstance(b, (float, int)):
        return _SCALAR, (float(a), float(b))
    return _ARRAY, (np.asarray(a, dtype=float), np.asarray(b, dtype=float))
