import math

import pytest

from companion.avoidance import STOP, Drive, Heading, Steering, TurnOnSpot
from companion.fence_return import RETURN_SPEED_M_S, way_back_in
from companion.obstacle_memory import ObstacleMemory
from geo.fence import Fence

FENCE = Fence([(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)], 1.0)
OUT = (10.5, 5.0)  # half a metre beyond the east edge: in is west


def back(yaw_rad, steering=Steering.ACKERMANN, can_reverse=True, memory=None):
    memory = memory or ObstacleMemory(30.0, 0.3, 0.5)
    return way_back_in(FENCE, memory, 0.0, *OUT, yaw_rad, steering, can_reverse, 1.5)


def end_distance(command, yaw_rad, seconds=1.0):
    """How far outside the shrunk fence the rover ends after driving the command for a while."""
    e, n, yaw = *OUT, yaw_rad
    for _ in range(int(seconds / 0.01)):
        yaw += command.yaw_rate_rad_s * 0.01
        e += command.speed_m_s * math.cos(yaw) * 0.01
        n += command.speed_m_s * math.sin(yaw) * 0.01
    return FENCE.distance_m(e, n)


@pytest.mark.parametrize("yaw_deg", [180.0, 135.0, -120.0, 90.0, 0.0, 45.0, -60.0])
def test_a_car_goes_back_in_forward_or_backing_up_and_never_further_out(yaw_deg):
    yaw = math.radians(yaw_deg)
    command = back(yaw)
    assert isinstance(command, Drive)
    assert abs(command.speed_m_s) == RETURN_SPEED_M_S
    assert (command.speed_m_s > 0) == (abs(yaw_deg) >= 90.0)  # the nose points in (west): forward
    assert end_distance(command, yaw) < FENCE.distance_m(*OUT)
    if yaw_deg not in (0.0, 180.0):  # the nose swings towards the inside, whichever way the car rolls
        assert math.copysign(1.0, command.yaw_rate_rad_s) == (1.0 if 0.0 < yaw_deg < 180.0 else -1.0)


def test_a_car_that_cannot_reverse_and_faces_out_stands():
    assert back(0.0, can_reverse=False) == STOP  # facing out
    assert isinstance(back(math.pi, can_reverse=False), Drive)


def test_a_skid_steer_turns_to_face_the_inside_then_drives_in():
    turn = back(0.0, Steering.SKID)
    assert isinstance(turn, TurnOnSpot) and abs(turn.yaw_rate_rad_s) == pytest.approx(math.radians(45.0))
    command = back(math.radians(175.0), Steering.SKID)
    assert isinstance(command, Heading) and command.yaw_rad == pytest.approx(math.pi)


def test_a_way_back_the_memory_blocks_is_not_taken():
    memory = ObstacleMemory(30.0, 0.3, 0.5)
    memory.suppose(0.0, (9.8, 5.0))
    assert back(math.pi, memory=memory) == STOP
