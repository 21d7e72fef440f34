"""Lockstep tests of the PX4 personality: custom_mode encoding, Offboard entry and loss, params, PING."""

import math
import struct

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from sitl_tests import lockstep

OFFBOARD, HOLD, MANUAL = 0x00060000, 0x03040000, 0x00010000


def booted(**kw):
    return lockstep.booted("px4", **kw)


def setpoint(client, north_m=5.0, east_m=0.0):
    client.send(client.mav.set_position_target_local_ned_encode(
        0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0x0DF8, north_m, east_m, 0, 0, 0, 0, 0, 0, 0, 0, 0))


def stream(client, seconds, rate_hz=10.0):
    for _ in range(int(seconds * rate_hz)):
        setpoint(client)
        client.run(1.0 / rate_hz)


def offboard(client):
    return client.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0)


def test_heartbeat_identity_and_mode_encoding():
    rover, client = booted()
    hb = client.last("HEARTBEAT")
    assert hb.autopilot == M.MAV_AUTOPILOT_PX4 and hb.type == M.MAV_TYPE_GROUND_ROVER
    assert hb.custom_mode == HOLD and hb.get_srcComponent() == 1
    assert client.command(M.MAV_CMD_DO_SET_MODE, 1, 1, 0).result == M.MAV_RESULT_ACCEPTED
    client.run(1.1)
    assert client.last("HEARTBEAT").custom_mode == MANUAL
    assert client.last("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED


def test_set_mode_message_acked_as_do_set_mode():
    rover, client = booted()
    client.send(client.mav.set_mode_encode(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MANUAL))
    client.run(0.1)
    ack = client.last("COMMAND_ACK")
    assert ack.command == M.MAV_CMD_DO_SET_MODE and ack.result == M.MAV_RESULT_ACCEPTED
    assert rover.truth.mode == "MANUAL"


def test_offboard_needs_more_than_a_second_of_a_2hz_stream():
    rover, client = booted()
    assert offboard(client).result == M.MAV_RESULT_TEMPORARILY_REJECTED  # no stream at all
    assert any("Offboard" in m.text for m in client.received["STATUSTEXT"])
    stream(client, 0.6)
    assert offboard(client).result == M.MAV_RESULT_TEMPORARILY_REJECTED  # too short
    stream(client, 3.0, rate_hz=1.5)
    assert offboard(client).result == M.MAV_RESULT_TEMPORARILY_REJECTED  # too slow
    stream(client, 1.3)
    assert offboard(client).result == M.MAV_RESULT_ACCEPTED
    assert rover.truth.mode == "OFFBOARD"


def offboard_driving(**params):
    rover, client = booted()
    rover.params.update(params)
    assert client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    stream(client, 1.3)
    assert offboard(client).result == M.MAV_RESULT_ACCEPTED
    stream(client, 8.0)
    assert rover.truth.north_m == pytest.approx(5.0, abs=0.6)
    return rover, client


def test_offboard_loss_drives_on_then_holds_with_com_obl_rc_act_5():
    rover, client = offboard_driving(COM_OBL_RC_ACT=5)
    client.run(1.3)
    assert rover.truth.mode == "OFFBOARD"  # COM_OF_LOSS_T (1 s), and the failsafe's half-second delay
    client.run(0.4)
    assert rover.truth.mode == "HOLD"
    client.run(1.1)
    assert client.last("HEARTBEAT").custom_mode == HOLD
    assert any("offboard" in m.text.lower() for m in client.received["STATUSTEXT"])


def test_offboard_loss_without_rc_returns_to_launch_fast():
    rover, client = offboard_driving()
    client.run(1.7)
    assert rover.truth.mode == "RTL"
    top_speed = 0.0
    for _ in range(80):
        client.run(0.1)
        top_speed = max(top_speed, rover.truth.speed_m_s)
    assert top_speed > 2.0  # PX4's RTL drives home at about 3 m/s, above the Offboard speed limit
    assert abs(rover.truth.north_m) < 1.0


def test_do_set_mode_is_acked_accepted_first_then_with_the_real_result():
    rover, client = booted()
    offboard(client)  # no setpoint stream: refused
    acks = [m.result for _, m in client.log if m.get_type() == "COMMAND_ACK"]
    assert acks == [M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_TEMPORARILY_REJECTED]
    assert rover.truth.mode == "HOLD"


def test_yaw_only_setpoints_are_no_setpoints():
    rover, client = booted()
    client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    stream(client, 1.3)
    assert offboard(client).result == M.MAV_RESULT_ACCEPTED
    for _ in range(30):  # yaw only (position and velocity ignored), then yaw rate only
        client.send(client.mav.set_position_target_local_ned_encode(
            0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0x0BFF, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1.0, 0))
        client.send(client.mav.set_position_target_local_ned_encode(
            0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0x07FF, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0.5))
        client.run(0.1)
    assert rover.truth.mode == "RTL"  # the Offboard-loss failsafe: nothing valid arrived


def test_hold_on_a_car_loops_round_the_hold_point():
    rover, client = booted(frame="ackermann")
    client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    for i in range(110):
        setpoint(client, north_m=0.1 * i)
        client.run(0.1)
    assert offboard(client).result == M.MAV_RESULT_ACCEPTED or rover.truth.mode == "OFFBOARD"
    for i in range(100):
        setpoint(client, north_m=1.0 + 0.1 * i)
        client.run(0.1)
    assert client.command(M.MAV_CMD_DO_SET_MODE, 1, 4, 3).result == M.MAV_RESULT_ACCEPTED
    hold_e, hold_n = rover.truth.east_m, rover.truth.north_m
    yaws, moved = [], 0.0
    for _ in range(60):
        client.run(0.1)
        yaws.append(rover.truth.yaw_rad)
        moved = max(moved, math.hypot(rover.truth.east_m - hold_e, rover.truth.north_m - hold_n))
    assert rover.truth.mode == "HOLD"
    assert moved > 0.6  # it overshoots and comes back round: a car cannot stop and turn on the spot
    assert max(abs(math.atan2(math.sin(y - yaws[0]), math.cos(y - yaws[0]))) for y in yaws) > math.pi / 2


def test_setpoints_outside_offboard_do_not_move_the_rover():
    rover, client = booted()
    client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    stream(client, 3.0)
    assert rover.truth.mode == "HOLD" and abs(rover.truth.north_m) < 0.2


def test_integer_params_are_bytewise_encoded():
    rover, client = booted()
    client.send(client.mav.param_request_read_encode(1, 1, b"SYS_AUTOSTART", -1))
    client.run(0.1)
    pv = client.last("PARAM_VALUE")
    assert pv.param_id == "SYS_AUTOSTART" and pv.param_type == M.MAV_PARAM_TYPE_INT32
    assert struct.unpack("<i", struct.pack("<f", pv.param_value))[0] == 50000
    wire = struct.unpack("<f", struct.pack("<i", 1))[0]
    client.send(client.mav.param_set_encode(1, 1, b"COM_ARM_WO_GPS", wire, M.MAV_PARAM_TYPE_INT32))
    client.run(0.1)
    assert rover.params["COM_ARM_WO_GPS"] == 1


def test_ping_and_autopilot_version_as_mavsdk_asks():
    rover, client = booted()
    client.send(client.mav.ping_encode(123456, 7, 0, 0))
    client.run(0.1)
    pong = client.last("PING")
    assert (pong.time_usec, pong.seq, pong.target_system, pong.target_component) == (123456, 7, 255, 190)
    ack = client.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    client.run(0.1)
    av = client.last("AUTOPILOT_VERSION")
    assert av.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert av.capabilities & M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE


def test_reposition_holds_at_the_new_place():
    rover, client = booted()
    client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    lat, lon, _ = rover.frame.to_geodetic(3.0, 4.0)
    ack = client.command_int(M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL_INT, (-1, 0, 0, float("nan")),
                             int(lat * 1e7), int(lon * 1e7), 0)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    client.run(10.0)
    assert rover.truth.mode == "HOLD"
    assert abs(rover.truth.east_m - 3.0) < 0.6 and abs(rover.truth.north_m - 4.0) < 0.6


def test_offboard_velocity_setpoints_ned_and_body():
    rover, client = booted()
    client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)

    def vel(frame, vx, vy, seconds):
        for _ in range(int(seconds * 10)):
            client.send(client.mav.set_position_target_local_ned_encode(
                0, 1, 1, frame, 0x0DC7, 0, 0, 0, vx, vy, 0, 0, 0, 0, 0, 0))
            client.run(0.1)

    vel(M.MAV_FRAME_LOCAL_NED, 0.0, 1.0, 1.3)  # east at 1 m/s
    assert offboard(client).result == M.MAV_RESULT_ACCEPTED
    vel(M.MAV_FRAME_LOCAL_NED, 0.0, 1.0, 5.0)
    assert rover.truth.east_m > 2.0 and abs(rover.truth.north_m) < 0.5
    vel(M.MAV_FRAME_BODY_NED, 0.0, 0.0, 2.0)  # zero: stop where it is, heading kept
    yaw = rover.truth.yaw_rad
    assert abs(rover.truth.speed_m_s) < 0.05
    vel(M.MAV_FRAME_BODY_NED, 1.0, 0.0, 3.0)  # straight ahead in the body frame
    assert abs(rover.truth.yaw_rad - yaw) < 0.1 and rover.truth.speed_m_s > 0.8
    client.send(client.mav.set_position_target_local_ned_encode(
        0, 1, 1, M.MAV_FRAME_BODY_NED, 0x0DF8, 5, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0))  # body positions: ignored
    client.run(0.1)
    assert rover.guided.kind == "attitude"


def test_a_car_cannot_reverse_in_offboard_and_circles_forward_instead():
    rover, client = booted(frame="ackermann")
    client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    stream(client, 1.3)
    assert offboard(client).result == M.MAV_RESULT_ACCEPTED
    yaws, speeds = [], []
    for _ in range(60):  # body vx = -1 m/s: "behind me", turned by the heading of the moment, every time
        client.send(client.mav.set_position_target_local_ned_encode(
            0, 1, 1, M.MAV_FRAME_BODY_NED, 0x0DC7, 0, 0, 0, -1.0, 0, 0, 0, 0, 0, 0, 0))
        client.run(0.1)
        yaws.append(rover.truth.yaw_rad)
        speeds.append(rover.truth.speed_m_s)
    assert min(speeds) >= 0.0 and max(speeds) > 0.25  # forward only
    turned = np.unwrap(yaws)
    assert abs(turned[-1] - turned[0]) > math.pi  # it keeps turning after a direction it never faces
