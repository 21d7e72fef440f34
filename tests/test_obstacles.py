import math

import numpy as np
import pytest

from companion.obstacles import MAV_FRAME_BODY_FRD, ObstacleView, Sector


def view(**kw):
    args = dict(trigger_distance_m=2.0, clear_distance_m=4.0, sector_deg=60.0, stale_s=1.0)
    args.update(kw)
    return ObstacleView(**args)


def test_no_sensor_yet_is_unknown_and_reported_as_no_sensors():
    v = view()
    assert not v.has_sensors
    assert v.ahead(0.0).state is Sector.UNKNOWN


@pytest.mark.parametrize("distance_cm, state", [(150, Sector.BLOCKED), (300, Sector.NEAR), (800, Sector.CLEAR),
                                                (1201, Sector.CLEAR)])
def test_forward_rangefinder_classifies_the_sector(distance_cm, state):
    v = view()
    v.distance_sensor(0.0, sensor_id=0, orientation=0, current_cm=distance_cm, min_cm=20, max_cm=1200)
    got = v.ahead(0.5)
    assert got.state is state
    assert got.nearest_m == pytest.approx(min(distance_cm, 1200) / 100)


def test_out_of_range_proves_clear_only_up_to_the_maximum_range():
    v = view(clear_distance_m=5.0)
    v.distance_sensor(0.0, sensor_id=0, orientation=0, current_cm=401, min_cm=20, max_cm=400)
    assert v.ahead(0.1).state is Sector.NEAR  # a 4 m sensor cannot show the way clear beyond 5 m


def test_reading_below_minimum_counts_as_an_obstacle_at_the_minimum():
    v = view()
    v.distance_sensor(0.0, sensor_id=0, orientation=0, current_cm=5, min_cm=20, max_cm=1200)
    got = v.ahead(0.0)
    assert got.state is Sector.BLOCKED and got.nearest_m == pytest.approx(0.2)


def test_stale_data_is_unknown_never_clear():
    v = view()
    v.distance_sensor(0.0, sensor_id=0, orientation=0, current_cm=1000, min_cm=20, max_cm=1200)
    assert v.ahead(0.9).state is Sector.CLEAR
    assert v.ahead(1.1).state is Sector.UNKNOWN


def test_one_stale_sensor_over_the_sector_makes_it_unknown_even_if_another_is_fresh():
    v = view()
    v.distance_sensor(0.0, sensor_id=10, orientation=0, current_cm=900, min_cm=20, max_cm=1000)
    v.distance_sensor(2.0, sensor_id=0, orientation=0, current_cm=900, min_cm=20, max_cm=1200)
    assert v.ahead(2.1).state is Sector.UNKNOWN


def test_proximity_sectors_behind_and_beside_do_not_count():
    v = view()
    v.distance_sensor(0.0, sensor_id=0, orientation=0, current_cm=900, min_cm=20, max_cm=1200)
    for orientation in (2, 3, 4, 5, 6):  # 90..270 degrees: right, behind, left
        v.distance_sensor(0.0, sensor_id=10 + orientation, orientation=orientation, current_cm=50, min_cm=20,
                          max_cm=1000)
    assert v.ahead(0.0).state is Sector.CLEAR


@pytest.mark.parametrize("orientation", [1, 7])
def test_proximity_sector_reaching_into_the_sector_ahead_counts(orientation):
    v = view()
    v.distance_sensor(0.0, sensor_id=0, orientation=0, current_cm=900, min_cm=20, max_cm=1200)
    v.distance_sensor(0.0, sensor_id=10 + orientation, orientation=orientation, current_cm=150, min_cm=20, max_cm=1000)
    assert v.ahead(0.0).state is Sector.BLOCKED


def test_pitched_rangefinder_is_ignored():
    v = view()
    v.distance_sensor(0.0, sensor_id=1, orientation=25, current_cm=30, min_cm=20, max_cm=1200)  # PITCH_270: down
    assert not v.has_sensors


def _scan(obstacle_bearing_deg, distance_cm, n=72, step=5.0, offset=0.0):
    d = np.full(n, 1001)
    d[int(round((obstacle_bearing_deg - offset) / step)) % n] = distance_cm
    return d


def test_obstacle_distance_body_frame():
    v = view()
    v.obstacle_distance(0.0, _scan(20.0, 150), 5, 5.0, 0.0, 20, 1000, MAV_FRAME_BODY_FRD, heading_rad=0.0)
    assert v.ahead(0.0).state is Sector.BLOCKED
    v.obstacle_distance(0.1, _scan(90.0, 150), 5, 5.0, 0.0, 20, 1000, MAV_FRAME_BODY_FRD, heading_rad=0.0)
    assert v.ahead(0.1).state is Sector.CLEAR


def test_obstacle_distance_north_aligned_frame_uses_the_heading():
    v = view()
    # Obstacle due east (bearing 90 from north); the rover heads east, so it is dead ahead.
    v.obstacle_distance(0.0, _scan(90.0, 150), 5, 0.0, 0.0, 20, 1000, 0, heading_rad=math.pi / 2)
    assert v.ahead(0.0).state is Sector.BLOCKED
    # Heading north, the same obstacle is off to the right.
    v.obstacle_distance(0.1, _scan(90.0, 150), 5, 0.0, 0.0, 20, 1000, 0, heading_rad=0.0)
    assert v.ahead(0.1).state is Sector.CLEAR


def test_obstacle_distance_unknown_sectors_and_offset():
    v = view()
    d = np.full(72, 65535)  # every sector unknown
    v.obstacle_distance(0.0, d, 5, 5.0, 0.0, 20, 1000, MAV_FRAME_BODY_FRD, heading_rad=0.0)
    assert v.ahead(0.0).state is Sector.UNKNOWN
    # 36 sectors of 10 degrees from -180: the ray at index 18 looks straight ahead.
    d = np.full(36, 1001)
    d[18] = 120
    v.obstacle_distance(0.1, d, 0, 10.0, -180.0, 20, 1000, MAV_FRAME_BODY_FRD, heading_rad=0.0)
    assert v.ahead(0.1).state is Sector.BLOCKED


def test_obstacle_distance_zero_is_an_obstacle_touching_the_sensor_not_missing_data():
    v = view()
    d = np.full(72, 1001)  # max_distance + 1: nothing within range
    d[0] = 0
    beams = v.obstacle_distance(0.0, d, 5, 5.0, 0.0, 20, 1000, MAV_FRAME_BODY_FRD, heading_rad=0.0)
    got = v.ahead(0.0)
    assert got.state is Sector.BLOCKED and got.nearest_m == 0.0
    assert beams.hit[0] and not beams.hit[1:].any()


def test_obstacle_distance_beyond_max_is_clear_to_max_and_unknown_is_no_reading():
    v = view(clear_distance_m=5.0)
    d = np.full(72, 65535)
    d[0] = 1001
    v.obstacle_distance(0.0, d, 5, 5.0, 0.0, 20, 1000, MAV_FRAME_BODY_FRD, heading_rad=0.0)
    got = v.ahead(0.0)
    assert got.state is Sector.CLEAR and got.nearest_m == 10.0


def test_obstacle_distance_nan_increment_and_offset_fall_back_to_the_integer_fields():
    v = view()
    d = np.full(72, 1001)
    d[0] = 120
    v.obstacle_distance(0.0, d, 5, float("nan"), float("nan"), 20, 1000, MAV_FRAME_BODY_FRD, heading_rad=0.0)
    assert v.ahead(0.0).state is Sector.BLOCKED


def test_behind_and_longest_range():
    v = view()
    v.distance_sensor(0.0, sensor_id=0, orientation=0, current_cm=300, min_cm=20, max_cm=1200)
    v.distance_sensor(0.0, sensor_id=3, orientation=4, current_cm=900, min_cm=20, max_cm=1200)
    assert v.behind(0.1).state is Sector.CLEAR
    bearing, distance = v.longest_range(0.1)
    assert bearing == pytest.approx(-math.pi) or bearing == pytest.approx(math.pi)
    assert distance == 9.0


def test_a_view_through_forward_rangefinders_only_sees_ahead_only():
    v = view()
    assert not v.sees_ahead_only  # nothing reported: no view at all
    v.distance_sensor(0.0, 0, 0, 500, 20, 1200)
    assert v.sees_ahead_only
    v.distance_sensor(0.0, 1, 1, 500, 20, 1200)  # a second rangefinder 45 degrees right sees beside the rover
    assert not v.sees_ahead_only
    sectors = view()
    for orientation in range(8):
        sectors.distance_sensor(0.0, 10 + orientation, orientation, 500, 20, 1000)
    assert not sectors.sees_ahead_only


def test_a_reading_in_the_same_instant_changes_the_sector_asked_about_again():
    v = view()
    v.distance_sensor(1.0, sensor_id=0, orientation=0, current_cm=900, min_cm=20, max_cm=1200)
    assert v.ahead(1.0).state is Sector.CLEAR
    assert v.behind(1.0).state is Sector.UNKNOWN  # another sector in the same instant is its own question
    v.distance_sensor(1.0, sensor_id=0, orientation=0, current_cm=150, min_cm=20, max_cm=1200)
    assert v.ahead(1.0).state is Sector.BLOCKED
