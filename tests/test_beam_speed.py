import math

import numpy as np
import pytest

from companion.beam_speed import (BRAKE_M_S2, MIN_SPEED_M_S, REACTION_S, curve_speed_m_s, max_curvature_1_m,
                                  visible_m)


def stopping_m(speed_m_s):
    return speed_m_s * REACTION_S + speed_m_s ** 2 / (2 * BRAKE_M_S2)


def test_a_straight_path_is_not_slowed():
    assert curve_speed_m_s(0.0, 0.8, 1.0) == 1.0
    assert visible_m(0.0) == math.inf


@pytest.mark.parametrize("radius_m", [1.0, 1.5, 2.0])
def test_in_a_bend_the_rover_stops_within_what_the_beam_shows(radius_m):
    speed = curve_speed_m_s(1.0 / radius_m, 0.8, 1.0)
    assert MIN_SPEED_M_S <= speed < 1.0
    if speed > MIN_SPEED_M_S:
        assert stopping_m(speed) == pytest.approx(visible_m(1.0 / radius_m) - 0.8, abs=1e-9)


def test_tighter_bends_are_slower_and_a_wide_one_is_not_slowed():
    speeds = [curve_speed_m_s(1.0 / r, 0.8, 1.0) for r in (0.5, 1.0, 2.0, 4.0, 10.0)]
    assert speeds == sorted(speeds)
    assert speeds[-1] == 1.0 and speeds[0] == MIN_SPEED_M_S


def test_the_curvature_of_a_circle_and_a_line():
    a = np.linspace(0.0, math.pi, 200)
    circle = np.column_stack([2.0 * np.cos(a), 2.0 * np.sin(a)])
    assert max_curvature_1_m(circle) == pytest.approx(0.5, rel=0.05)
    line = np.column_stack([np.linspace(0.0, 5.0, 50), np.zeros(50)])
    assert max_curvature_1_m(line) == pytest.approx(0.0, abs=1e-9)
    assert max_curvature_1_m(line[:2]) == 0.0
