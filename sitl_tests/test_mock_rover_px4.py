"""Lockstep tests of the PX4 personality: custom_mode encoding, Offboard entry and loss, params, PING."""

import struct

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


def test_offboard_drives_and_falls_back_to_hold_after_com_of_loss_t():
    rover, client = booted()
    assert client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    stream(client, 1.3)
    assert offboard(client).result == M.MAV_RESULT_ACCEPTED
    stream(client, 8.0)
    assert rover.truth.north_m == pytest.approx(5.0, abs=0.6)
    client.run(0.9)
    assert rover.truth.mode == "OFFBOARD"  # COM_OF_LOSS_T is 1 s
    client.run(0.3)
    assert rover.truth.mode == "HOLD"
    client.run(1.1)
    assert client.last("HEARTBEAT").custom_mode == HOLD
    assert any("offboard" in m.text.lower() for m in client.received["STATUSTEXT"])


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
