"""Lockstep tests of the ArduPilot personality against docs/autopilot-facts.md (memory ports, no sockets)."""

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from sitl_tests.lockstep import GUIDED, booted, guided_armed
from sitl_tests.mock_rover import MockRover, RoverConfig
from sitl_tests.mock_rover.client import LockstepClient

HOLD, MANUAL = 4, 0


def test_heartbeat_identity_and_rate():
    rover, client = booted()
    hbs = [m for t, m in client.log if m.get_type() == "HEARTBEAT"]
    assert 5 <= len(hbs) <= 7  # 1 Hz over 6 s
    hb = hbs[-1]
    assert hb.type == M.MAV_TYPE_GROUND_ROVER and hb.autopilot == M.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert hb.custom_mode == MANUAL and hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert hb.base_mode & M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert hbs[0].custom_mode == 16  # INITIALISING right after boot
    assert hb.get_srcComponent() == 1


def test_guided_refused_until_ekf_has_position():
    rover = MockRover(RoverConfig(ekf_settle_s=5.0))
    client = LockstepClient(rover)
    client.run(2.0)
    ack = client.command(M.MAV_CMD_DO_SET_MODE, 1, GUIDED)
    assert ack.result == M.MAV_RESULT_FAILED
    assert any("requires position" in m.text for m in client.received["STATUSTEXT"])
    client.run(4.0)
    assert client.command(M.MAV_CMD_DO_SET_MODE, 1, GUIDED).result == M.MAV_RESULT_ACCEPTED
    client.run(1.1)
    assert client.last("HEARTBEAT").custom_mode == GUIDED
    assert client.last("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_GUIDED_ENABLED


def test_set_mode_message_is_not_acked_the_mode_shows_in_heartbeat():
    """Rover SITL (2025-07) changes the mode for a SET_MODE message and sends no COMMAND_ACK for it."""
    rover, client = booted()
    seen = len(client.log)
    client.send(client.mav.set_mode_encode(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, HOLD))
    client.run(1.1)
    assert not any(m.get_type() == "COMMAND_ACK" for _, m in client.log[seen:])
    assert client.last("HEARTBEAT").custom_mode == HOLD


def test_builds_that_ack_set_mode_ack_it_as_command_11():
    rover, client = booted(ack_set_mode=True)
    client.send(client.mav.set_mode_encode(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, HOLD))
    client.run(0.1)
    ack = client.last("COMMAND_ACK")
    assert ack.command == 11 and ack.result == M.MAV_RESULT_ACCEPTED
    assert rover.truth.mode == "HOLD"


def test_arming_needs_a_gps_fix():
    rover = MockRover(RoverConfig(gps_fix_delay_s=3.0))
    client = LockstepClient(rover)
    client.run(1.5)
    assert client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_FAILED
    assert any(m.text.startswith("PreArm") for m in client.received["STATUSTEXT"])
    client.run(5.0)
    assert client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    client.run(1.1)
    assert client.last("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert rover.truth.armed


def test_position_target_drives_there_and_never_times_out():
    rover, client = guided_armed()
    client.goto(8.0, 6.0)
    client.run(20.0)  # far beyond the 3 s of turn and heading targets: position targets do not expire
    t = rover.truth
    assert math.hypot(t.east_m - 8.0, t.north_m - 6.0) < 0.6
    assert abs(t.speed_m_s) < 0.05
    assert len(client.received["MISSION_ITEM_REACHED"]) == 1


def test_targets_dropped_outside_guided():
    rover, client = booted()
    client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    seen = len(client.log)
    for _ in range(30):
        client.goto(10.0, 0.0)
        client.run(0.1)
    assert rover.truth.armed and rover.truth.mode == "MANUAL"
    assert math.hypot(rover.truth.east_m, rover.truth.north_m) < 0.01
    assert "COMMAND_ACK" not in {m.get_type() for _, m in client.log[seen:]}  # no ack for setpoints


def test_local_ned_dropped_until_ekf_origin_set():
    rover = MockRover(RoverConfig(ekf_settle_s=60.0))
    client = LockstepClient(rover)
    client.run(3.0)
    assert not rover.ekf_origin_set
    # GUIDED needs the EKF too, so force-arm in MANUAL and check the target has no effect either way.
    rover.mode = "GUIDED"  # as if the origin were set by hand: only the origin rule is under test
    client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196)
    for _ in range(20):
        client.send(client.mav.set_position_target_local_ned_encode(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0x0DFC,
                                                                     5, 5, 0, 0, 0, 0, 0, 0, 0, 0, 0))
        client.run(0.1)
    assert rover.guided.kind == "stop"


def test_velocity_target_stops_after_3_s():
    rover, client = guided_armed()
    vel_only = 0x0DC7  # velocity used, position/accel/yaw ignored
    client.send(client.mav.set_position_target_global_int_encode(0, 1, 1, M.MAV_FRAME_GLOBAL_INT, vel_only,
                                                                 0, 0, 0, 1.0, 0.0, 0, 0, 0, 0, 0, 0))
    client.run(2.0)
    assert rover.truth.speed_m_s > 0.5
    client.run(3.0)
    assert abs(rover.truth.speed_m_s) < 0.05
    assert any("target not received" in m.text for m in client.received["STATUSTEXT"])


def test_acceleration_bits_reject_the_target_with_statustext():
    rover, client = guided_armed()
    client.goto(10.0, 0.0, type_mask=0x0D3C)  # accel x/y not ignored
    client.run(2.0)
    assert rover.guided.kind == "stop"
    assert any("acceleration" in m.text for m in client.received["STATUSTEXT"])


def test_default_stream_rates_are_1hz_and_changeable():
    rover, client = booted()
    start = rover.now_s
    client.run(5.0)
    n = sum(1 for t, m in client.log if t > start and m.get_type() == "GLOBAL_POSITION_INT")
    assert 4 <= n <= 6
    ack = client.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 100_000)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    start = rover.now_s
    client.run(2.0)
    n = sum(1 for t, m in client.log if t > start and m.get_type() == "GLOBAL_POSITION_INT")
    assert 19 <= n <= 21
    assert client.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_OBSTACLE_DISTANCE, 100_000).result \
        == M.MAV_RESULT_FAILED  # ArduPilot consumes OBSTACLE_DISTANCE, never sends it


def test_lockstep_is_deterministic():
    def run():
        rover, client = guided_armed(seed=7, gps_bias_sigma_m=0.5)
        for k in range(50):
            client.goto(0.2 * k, 0.1 * k)
            client.run(0.1)
        return rover.truth, [m.get_msgbuf() for _, m in client.log]

    assert run() == run()


def test_heading_only_target_pivots_a_skid_steer_rover_in_place():
    rover, client = guided_armed(heading_deg=0.0)
    yaw_only = 0x09FF  # position, velocity, acceleration and yaw rate ignored: yaw alone
    client.send(client.mav.set_position_target_global_int_encode(0, 1, 1, M.MAV_FRAME_GLOBAL_INT, yaw_only,
                                                                 0, 0, 0, 0, 0, 0, 0, 0, 0, math.pi / 2, 0))
    client.run(2.5)
    t = rover.truth
    assert abs(t.yaw_rad) < 0.1  # compass 90 deg (east) is ENU yaw 0
    assert math.hypot(t.east_m, t.north_m) < 0.05  # turned on the spot


def test_attitude_target_thrust_and_yaw_rate():
    rover, client = guided_armed()
    for _ in range(20):
        # body yaw rate used (+0.5 rad/s = clockwise), quaternion ignored, thrust = half of CRUISE_SPEED
        client.send(client.mav.set_attitude_target_encode(0, 1, 1, 0x80 | 0x01 | 0x02, [1, 0, 0, 0],
                                                          0, 0, 0.5, 0.5))
        client.run(0.1)
    assert rover.truth.speed_m_s == pytest.approx(0.5 * rover.params["CRUISE_SPEED"], abs=0.1)
    assert rover.state.yaw_rate_rad_s == pytest.approx(-0.5, abs=0.05)


def test_gps_dropouts_are_seeded_and_repeatable():
    def dropouts(seed):
        rover = MockRover(RoverConfig(seed=seed, gps_dropout_every_s=20.0, gps_dropout_duration_s=3.0))
        client = LockstepClient(rover)
        client.run(120.0, dt_s=0.5)
        return [m.time_usec for m in client.received["GPS_RAW_INT"] if m.fix_type < M.GPS_FIX_TYPE_3D_FIX]

    a, b = dropouts(5), dropouts(5)
    assert a and a == b
    assert dropouts(6) != a


def test_ackermann_cannot_turn_on_the_spot_and_turns_on_a_radius():
    rover, client = guided_armed(frame="ackermann", heading_deg=0.0)
    client.send(client.mav.set_position_target_global_int_encode(0, 1, 1, M.MAV_FRAME_GLOBAL_INT, 0x09FF,
                                                                 0, 0, 0, 0, 0, 0, 0, 0, 0, math.pi / 2, 0))
    client.run(2.0)
    assert rover.truth.yaw_rad == pytest.approx(math.pi / 2, abs=1e-6)  # heading alone: a car cannot pivot
    client.goto(-6.0, 0.0)  # due west, 90 degrees off the nose
    client.run(1.5)
    t = rover.truth
    assert t.speed_m_s > 0.3 and t.north_m > 0.1  # it rolls forward to turn
    radius_m = abs(t.speed_m_s / rover.state.yaw_rate_rad_s) if rover.state.yaw_rate_rad_s else math.inf
    c = rover.config
    assert radius_m >= c.wheelbase_m / math.tan(c.steer_max_rad) - 1e-6


def test_ackermann_reverses_on_velocity_with_yaw_rate_and_negative_thrust_not_on_a_yaw_rate_alone():
    rover, client = guided_armed(frame="ackermann", heading_deg=0.0)

    def target(type_mask, vx, yaw_rate, seconds):
        for _ in range(int(seconds * 10)):
            client.send(client.mav.set_position_target_local_ned_encode(
                0, 1, 1, M.MAV_FRAME_BODY_NED, type_mask, 0, 0, 0, vx, 0, 0, 0, 0, 0, 0, yaw_rate))
            client.run(0.1)

    target(0x07FF, 0, 0.5, 2.0)  # yaw rate alone: speed 0, and a car does not turn standing still
    assert abs(rover.truth.yaw_rad - math.pi / 2) < 1e-6 and abs(rover.truth.speed_m_s) < 0.01
    target(0x07C7, -0.5, 0.3, 3.0)  # velocity + yaw rate, vx < 0: backs up while turning
    t = rover.truth
    assert t.speed_m_s < -0.3 and t.north_m < -0.5
    assert abs(t.yaw_rad - math.pi / 2) > 0.1  # the car turned while rolling backwards
    for _ in range(30):  # SET_ATTITUDE_TARGET: thrust -0.25 of CRUISE_SPEED (5 m/s in SITL): reverse at 1.25 m/s
        client.send(client.mav.set_attitude_target_encode(0, 1, 1, 0x80 | 0x01 | 0x02, [1, 0, 0, 0], 0, 0, 0.0,
                                                          -0.25))
        client.run(0.1)
    assert rover.truth.speed_m_s == pytest.approx(-0.25 * rover.params["CRUISE_SPEED"], abs=0.1)
