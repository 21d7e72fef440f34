import math

import numpy as np
import pytest

from geo.cellframe import CellFrame
from geo.enu import GeoPoint, LocalFrame
from geo.fence import Fence


def test_enu_round_trip_under_a_millimetre_within_20_km():
    frame = LocalFrame(GeoPoint(44.4268, 26.1025, 80.0))
    rng = np.random.default_rng(3)
    east, north = rng.uniform(-20_000, 20_000, 2000), rng.uniform(-20_000, 20_000, 2000)
    lat, lon, alt = frame.to_geodetic(east, north)
    e2, n2, u2 = frame.to_enu(lat, lon, alt)
    assert np.max(np.hypot(e2 - east, n2 - north)) < 1e-3
    assert np.max(np.abs(u2)) < 1e-3


def test_enu_is_exact_not_flat_earth():
    # One arc-minute of latitude at 45 deg is 1852.2 m on WGS84 (meridian arc), not the spherical 1853.2.
    frame = LocalFrame(GeoPoint(45.0, 10.0, 0.0))
    _, north, up = frame.to_enu(45.0 + 1 / 60, 10.0, 0.0)
    assert north == pytest.approx(1852.25, abs=0.5)
    assert up < -0.2  # the ground falls away below the tangent plane


def test_origin_maps_to_zero():
    frame = LocalFrame(GeoPoint(-33.9, 151.2, 40.0))
    e, n, u = frame.to_enu(-33.9, 151.2, 40.0)
    assert abs(e) < 1e-9 and abs(n) < 1e-9 and abs(u) < 1e-9


@pytest.mark.parametrize("b", [(5.0, 0.0), (-5.0, 0.0), (0.0, 7.0), (0.0, -7.0), (-3.0, -4.0), (3.0, -4.0)])
def test_cell_frame_puts_a_and_b_on_the_local_x_axis_in_every_quadrant(b):
    a = (1.0, 2.0)
    bx, by = a[0] + b[0], a[1] + b[1]
    frame = CellFrame.from_points(*a, bx, by)
    mu = 0.5 * math.hypot(*b)
    assert frame.mu_m == pytest.approx(mu)
    assert frame.to_local(*a) == pytest.approx((-mu, 0.0), abs=1e-12)
    assert frame.to_local(bx, by) == pytest.approx((mu, 0.0), abs=1e-12)
    # Right-handed: local +y is 90 degrees counter-clockwise from AB.
    ye, yn = frame.rotate_to_enu(0.0, 1.0)
    assert b[0] * yn - b[1] * ye == pytest.approx(math.hypot(*b))
    x, y = 3.3, -1.7
    assert frame.to_local(*frame.to_enu(x, y)) == pytest.approx((x, y))


def test_paper_arctan_loses_a_quadrant_where_atan2_does_not():
    # eq. (2.10) gives alpha = arctan(0 / -10) = 0 for B west of A: the x axis would point from B to A.
    frame = CellFrame.from_points(5.0, 0.0, -5.0, 0.0)
    assert math.atan((0.0 - 0.0) / (-5.0 - 5.0)) == 0.0
    assert frame.theta_rad == pytest.approx(math.pi)


def test_fence_shrinks_by_margin_and_points_inward():
    fence = Fence([(0, 0), (10, 0), (10, 10), (0, 10)], margin_m=1.0)
    assert fence.contains(5, 5) and fence.contains(1.5, 5)
    assert not fence.contains(0.5, 5)
    ne, nn = fence.inward_normal(12.0, 5.0)
    assert (ne, nn) == pytest.approx((-1.0, 0.0))
    ne, nn = fence.inward_normal(8.5, 5.0)  # inside, nearest edge east: point west
    assert (ne, nn) == pytest.approx((-1.0, 0.0))
