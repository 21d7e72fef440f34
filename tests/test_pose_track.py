"""The pose a range message was measured from: the last position and yaw carried to its stamp."""

import math

import pytest

from companion.adapters.pose_track import MAX_CARRY_S, PoseTrack


def track(yaw_ms=1000, pos_ms=1000):
    t = PoseTrack()
    t.attitude(yaw_ms, 0.0, math.radians(-45.0))  # facing north, turning left (NED: anticlockwise) 45 deg/s
    t.position(pos_ms, 2.0, 3.0, 0.0, 1.0)  # driving north at 1 m/s
    return t


def test_position_and_yaw_are_carried_to_the_stamp_either_way():
    at = track(yaw_ms=1000, pos_ms=1050).at(1100)
    assert (at.east_m, at.north_m) == (pytest.approx(2.0), pytest.approx(3.05))
    assert at.yaw_rad == pytest.approx(math.pi / 2 + math.radians(4.5))
    before = track().at(900)
    assert before.north_m == pytest.approx(2.9) and before.yaw_rad == pytest.approx(math.pi / 2 - math.radians(4.5))


def test_no_pose_without_both_samples_or_beyond_the_carry():
    t = PoseTrack()
    t.attitude(1000, 0.0, 0.0)
    assert t.at(1000) is None
    t.position(1000, 0.0, 0.0, 0.0, 0.0)
    assert t.at(1000 + int(MAX_CARRY_S * 1000)) is not None
    assert t.at(1001 + int(MAX_CARRY_S * 1000)) is None
    t.forget()  # a reboot
    assert t.at(1000) is None


def test_the_uint32_boot_clock_wraps():
    t = track(yaw_ms=2**32 - 50, pos_ms=2**32 - 50)
    assert t.at(50).north_m == pytest.approx(3.1)


def test_a_time_usec_stamp_counts_only_when_it_is_since_boot():
    t = track()
    assert t.at_usec(1_100_000).north_m == pytest.approx(3.1)
    assert t.at_usec(1_765_000_000_000_000) is None  # UNIX time: nothing to say when on the autopilot's clock


def test_a_non_finite_yaw_rate_is_no_rate():
    t = PoseTrack()
    t.attitude(1000, 0.0, math.nan)
    t.position(1000, 0.0, 0.0, 0.0, 0.0)
    assert t.at(1200).yaw_rad == pytest.approx(math.pi / 2)
