"""How the mock ArduPilot rover answers speed commands, held to what SITL's rover did (bench/bench_mock_response.py
measures both side by side): late and gently, and no faster towards a target than DO_CHANGE_SPEED allows."""

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from sitl_tests.lockstep import GUIDED, guided_armed

VELOCITY_ONLY = 0x07 | 0x20 | 0x1C0 | 0x400 | 0x800
TURN_RATE_ONLY = 0x05FF


def _velocity(client, vx):
    client.send(client.mav.set_position_target_global_int_encode(
        0, 1, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, VELOCITY_ONLY, 0, 0, 0, vx, 0, 0, 0, 0, 0, 0, 0))


def _stop(client):
    client.send(client.mav.set_position_target_global_int_encode(
        0, 1, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, TURN_RATE_ONLY, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0))


def _speeds(rover, client, send, seconds):
    out = []
    for _ in range(int(seconds / 0.05)):
        send(client)
        client.run(0.05, dt_s=0.05)
        out.append(rover.truth.speed_m_s)
    return out


@pytest.mark.parametrize("frame", ["ackermann", "skid"])
def test_a_speed_step_is_answered_late_and_reaches_1_m_s_in_about_a_second_and_a_half(frame):
    # SITL (rover and rover-skid): 0.02-0.05 m/s at +0.3 s, 0.6-0.75 at +1 s, 1.1-1.3 at +2 s.
    rover, client = guided_armed(frame=frame)
    v = _speeds(rover, client, lambda c: _velocity(c, 1.0), 2.0)
    assert v[5] < 0.1 and 0.5 < v[19] < 0.9 and v[-1] > 0.95


@pytest.mark.parametrize("frame", ["ackermann", "skid"])
def test_a_stop_from_1_m_s_takes_about_a_second_and_half_a_metre(frame):
    # SITL: still 0.9 m/s at +0.3 s, 0.1-0.4 at +1 s, standing at +2 s.
    rover, client = guided_armed(frame=frame)
    _speeds(rover, client, lambda c: _velocity(c, 1.0), 4.0)
    start = (rover.truth.east_m, rover.truth.north_m)
    v = _speeds(rover, client, _stop, 2.5)
    assert v[5] > 0.8 and 0.05 < v[19] < 0.5 and abs(v[-1]) < 0.05
    assert 0.4 < math.dist(start, (rover.truth.east_m, rover.truth.north_m)) < 1.0


def test_do_change_speed_caps_the_speed_to_a_position_target_until_the_mode_changes():
    rover, client = guided_armed(frame="ackermann")
    assert client.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 1.2, -1).result == M.MAV_RESULT_ACCEPTED
    client.goto(0.0, 25.0)
    fastest = max(_speeds(rover, client, lambda c: None, 10.0))
    assert 1.1 < fastest < 1.3  # SITL: 1.5 peak (its speed controller overshoots), 3.8 without the cap
    client.command(M.MAV_CMD_DO_SET_MODE, 1, 4)  # HOLD
    client.command(M.MAV_CMD_DO_SET_MODE, 1, GUIDED)
    client.goto(0.0, -25.0)
    assert max(abs(s) for s in _speeds(rover, client, lambda c: None, 10.0)) > 2.0  # back at WP_SPEED


def test_do_change_speed_is_refused_outside_the_navigating_modes():
    rover, client = guided_armed(frame="ackermann")
    client.command(M.MAV_CMD_DO_SET_MODE, 1, 0)  # MANUAL
    assert client.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 1.2, -1).result == M.MAV_RESULT_FAILED
