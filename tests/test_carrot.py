import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from companion.carrot import asked_curvature, within_turn_radius
from companion.patrol import Position, PositionTarget


def pose(yaw_rad=0.0):
    return Position(t_s=0.0, east_m=0.0, north_m=0.0, yaw_rad=yaw_rad, speed_m_s=1.0)


def test_a_target_straight_ahead_or_on_a_wide_arc_is_left_alone():
    ahead = PositionTarget(1.5, 0.1, 1.0, 0.0, 0.0)
    assert within_turn_radius(pose(), ahead, 1.5) == ahead


def test_a_target_abeam_is_swung_to_the_tightest_arc_at_the_same_distance():
    abeam = PositionTarget(0.0, 1.5, 0.0, 1.0, math.pi / 2)
    got = within_turn_radius(pose(), abeam, 1.5)
    assert math.hypot(got.east_m, got.north_m) == pytest.approx(1.5)
    assert math.atan2(got.north_m, got.east_m) == pytest.approx(math.asin(0.5))  # to the left still
    assert asked_curvature(pose(), got.east_m, got.north_m) == pytest.approx(1 / 1.5)
    # velocity and yaw turn with it: the path's direction relative to the carrot is kept
    assert math.atan2(got.vel_north_m_s, got.vel_east_m_s) == pytest.approx(math.asin(0.5))
    assert got.yaw_rad == pytest.approx(math.asin(0.5))


@given(st.floats(-math.pi, math.pi), st.floats(0.3, 10.0), st.floats(-math.pi, math.pi), st.floats(0.5, 5.0))
def test_no_carrot_asks_for_a_turn_tighter_than_the_radius(yaw, distance, bearing, radius):
    p = pose(yaw)
    t = PositionTarget(distance * math.cos(bearing), distance * math.sin(bearing), 0.5, 0.5, 0.0)
    got = within_turn_radius(p, t, radius)
    assert abs(asked_curvature(p, got.east_m, got.north_m)) <= 1 / radius + 1e-9
    assert math.hypot(got.east_m, got.north_m) == pytest.approx(distance)
    assert math.hypot(got.vel_east_m_s, got.vel_north_m_s) == pytest.approx(math.hypot(0.5, 0.5))
    # the side the path turns to is kept (a carrot dead astern may go either way)
    alpha = math.remainder(bearing - yaw, math.tau)
    if 1e-6 < abs(alpha) < math.pi - 1e-6:
        assert asked_curvature(p, got.east_m, got.north_m) * math.sin(alpha) >= 0
