"""Protocol odds and ends of the mock, in lockstep: message intervals, legacy stream requests, TIMESYNC,
missions, DO_REPOSITION, RTL and LOCAL_NED targets."""

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from sitl_tests.lockstep import booted, count, guided_armed


@pytest.mark.parametrize("personality", ["ardupilot", "px4"])
def test_get_message_interval_reports_current_rates(personality):
    rover, client = booted(personality)
    client.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_VFR_HUD, 250_000)
    client.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_SYS_STATUS, -1)
    got = {}
    for msg_id in (M.MAVLINK_MSG_ID_VFR_HUD, M.MAVLINK_MSG_ID_SYS_STATUS, M.MAVLINK_MSG_ID_HEARTBEAT):
        assert client.command(M.MAV_CMD_GET_MESSAGE_INTERVAL, msg_id).result == M.MAV_RESULT_ACCEPTED
        client.run(0.05)
        got[msg_id] = client.last("MESSAGE_INTERVAL").interval_us
    assert got == {M.MAVLINK_MSG_ID_VFR_HUD: 250_000, M.MAVLINK_MSG_ID_SYS_STATUS: -1,
                   M.MAVLINK_MSG_ID_HEARTBEAT: 1_000_000}
    t0 = rover.now_s
    client.run(2.0)
    assert count(client, "SYS_STATUS", t0) == 0 and 7 <= count(client, "VFR_HUD", t0) <= 9
    client.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_VFR_HUD, 0)  # back to the default
    client.command(M.MAV_CMD_GET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_VFR_HUD)
    client.run(0.05)
    default_hz = rover.personality.default_rates_hz["VFR_HUD"]
    assert client.last("MESSAGE_INTERVAL").interval_us == int(1e6 / default_hz)


def test_legacy_request_data_stream_sets_every_stream():
    rover, client = booted()
    client.send(client.mav.request_data_stream_encode(1, 1, M.MAV_DATA_STREAM_ALL, 4, 1))
    t0 = rover.now_s
    client.run(2.0)
    assert 7 <= count(client, "GLOBAL_POSITION_INT", t0) <= 9 and 7 <= count(client, "ATTITUDE", t0) <= 9


def test_timesync_and_empty_mission():
    rover, client = booted("px4")
    client.send(client.mav.timesync_encode(0, 42_000))
    client.send(client.mav.mission_request_list_encode(1, 1, M.MAV_MISSION_TYPE_MISSION))
    client.run(0.1)
    ts = client.last("TIMESYNC")
    assert ts.ts1 == 42_000 and ts.tc1 == pytest.approx(rover.now_s * 1e9, abs=0.2e9)
    assert client.last("MISSION_COUNT").count == 0


def test_ardupilot_reposition_only_as_command_int():
    rover, client = booted()
    client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    lat, lon, _ = rover.frame.to_geodetic(-4.0, 3.0)
    assert client.command(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, 0, lat, lon, 0).result == M.MAV_RESULT_UNSUPPORTED
    denied = client.command_int(M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL_INT, (-1, 0, 0, 0),
                                int(lat * 1e7), int(lon * 1e7), 0)
    assert denied.result == M.MAV_RESULT_DENIED  # not in GUIDED and no change-mode flag
    ack = client.command_int(M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL_INT,
                             (-1, M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, 0), int(lat * 1e7), int(lon * 1e7), 0)
    assert ack.result == M.MAV_RESULT_ACCEPTED and rover.truth.mode == "GUIDED"
    client.run(12.0)
    assert math.hypot(rover.truth.east_m + 4.0, rover.truth.north_m - 3.0) < 0.6


def test_rtl_drives_home_and_reports_the_target():
    rover, client = guided_armed()
    for _ in range(80):
        client.goto(8.0, 0.0)
        client.run(0.1)
    assert rover.truth.east_m > 7.0
    assert client.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == M.MAV_RESULT_ACCEPTED
    client.run(12.0)
    assert rover.truth.mode == "RTL" and math.hypot(rover.truth.east_m, rover.truth.north_m) < 0.6
    target = client.last("POSITION_TARGET_GLOBAL_INT")
    home = client.last("HOME_POSITION")
    assert abs(target.lat_int - home.latitude) < 20 and abs(target.lon_int - home.longitude) < 20


def test_local_ned_targets_once_the_origin_is_set():
    rover, client = guided_armed(heading_deg=90.0, gps_bias_sigma_m=0.0)  # facing east
    for _ in range(100):
        client.send(client.mav.set_position_target_local_ned_encode(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0x0DFC,
                                                                     4.0, -2.0, 0, 0, 0, 0, 0, 0, 0, 0, 0))
        client.run(0.1)
    assert math.hypot(rover.truth.east_m + 2.0, rover.truth.north_m - 4.0) < 0.4  # x north, y east
    local = client.last("LOCAL_POSITION_NED")
    assert local.x == pytest.approx(rover.truth.north_m, abs=0.05)
    assert local.y == pytest.approx(rover.truth.east_m, abs=0.05)
    yaw = rover.truth.yaw_rad
    client.send(client.mav.set_position_target_local_ned_encode(0, 1, 1, M.MAV_FRAME_BODY_OFFSET_NED, 0x0DFC,
                                                                 3.0, 0.0, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    client.run(10.0)
    moved = (rover.truth.east_m + 2.0, rover.truth.north_m - 4.0)
    assert math.hypot(*moved) == pytest.approx(3.0, abs=0.4)
    assert math.atan2(moved[1], moved[0]) == pytest.approx(yaw, abs=0.2)  # 3 m straight ahead
