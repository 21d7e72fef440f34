import math

import numpy as np
import pytest

from geo.angles import compass_deg, enu_yaw_from_ned, ned_yaw_from_enu, wrap_pi


@pytest.mark.parametrize("yaw_enu_deg, heading_deg", [(90, 0), (0, 90), (180, 270), (-90, 180)])
def test_compass_heading(yaw_enu_deg, heading_deg):
    assert compass_deg(math.radians(yaw_enu_deg)) == pytest.approx(heading_deg)


@pytest.mark.parametrize("yaw_ned_deg, yaw_enu_deg", [(0, 90), (90, 0), (180, -90), (-90, -180), (45, 45)])
def test_ned_and_enu_yaw_are_each_others_reflection(yaw_ned_deg, yaw_enu_deg):
    assert enu_yaw_from_ned(math.radians(yaw_ned_deg)) == pytest.approx(math.radians(yaw_enu_deg))
    assert ned_yaw_from_enu(enu_yaw_from_ned(math.radians(yaw_ned_deg))) == pytest.approx(
        wrap_pi(math.radians(yaw_ned_deg)))


def test_wrap_pi_takes_floats_and_arrays_into_minus_pi_to_pi():
    angles = np.linspace(-20.0, 20.0, 401)
    wrapped = wrap_pi(angles)
    assert np.all((wrapped >= -math.pi) & (wrapped < math.pi))
    assert np.allclose(np.sin(wrapped), np.sin(angles)) and np.allclose(np.cos(wrapped), np.cos(angles))
    assert wrap_pi(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
