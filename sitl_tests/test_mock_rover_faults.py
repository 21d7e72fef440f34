"""Fault hooks, several ground stations, and MAVLink 2 signing, in lockstep."""

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from sitl_tests.lockstep import GUIDED, booted, count, guided_armed
from sitl_tests.mock_rover import MockRover, Polygon, RoverConfig, World
from sitl_tests.mock_rover.client import LockstepClient

def test_packet_loss_is_seeded_and_proportional():
    rover, client = booted()
    client.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 20_000)  # 50 Hz
    rover.faults.packet_loss(0.3)
    t0 = rover.now_s
    client.run(20.0)
    n = count(client, "ATTITUDE", t0)
    assert 0.6 * 1000 < n < 0.8 * 1000
    rover.faults.packet_loss(1.0)
    t1 = rover.now_s
    client.run(3.0)
    assert count(client, "HEARTBEAT", t1) == 0
    assert client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) is None  # the command never got through


def test_packet_delay_applies_both_ways():
    rover, client = booted()
    rover.faults.packet_delay(0.4)
    t0 = rover.now_s
    ack = client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED
    delay = next(t for t, m in client.log if m is ack) - t0
    assert 0.8 - 1e-6 <= delay <= 0.9


def test_link_cut_for_a_while_then_back():
    rover, client = booted()
    rover.faults.cut_link(3.0)
    t0 = rover.now_s
    client.run(2.9)
    assert count(client, "HEARTBEAT", t0) == 0
    client.run(1.5)
    assert count(client, "HEARTBEAT", t0) >= 1


def test_reboot_resets_boot_time_mode_arming_and_stream_rates():
    rover, client = guided_armed()
    client.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 100_000)
    rover.params["CRUISE_SPEED"] = 1.5
    before = client.last("GLOBAL_POSITION_INT").time_boot_ms
    rover.faults.reboot(silent_s=2.0)
    t0 = rover.now_s
    client.run(1.9)
    assert count(client, "HEARTBEAT", t0) == 0  # rebooting: silent
    client.run(5.0)
    hbs = [m for t, m in client.log if t > t0 and m.get_type() == "HEARTBEAT"]
    assert hbs[0].custom_mode == 16 and hbs[-1].custom_mode == 0  # INITIALISING, then MANUAL
    assert not rover.truth.armed
    assert client.last("GLOBAL_POSITION_INT").time_boot_ms < before
    t1 = rover.now_s
    client.run(3.0)
    assert count(client, "GLOBAL_POSITION_INT", t1) <= 4  # back to the 1 Hz default
    assert rover.params["CRUISE_SPEED"] == 1.5  # parameters are in storage


def test_reboot_command_acks_then_reboots():
    rover, client = booted()
    ack = client.command(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    client.run(4.0)
    assert client.last("HEARTBEAT").custom_mode == 0 and rover.since_boot_s < 3.0


def test_reboot_while_armed_fails_unless_forced():
    """GCS_Common.cpp (handle_preflight_reboot): FAILED while armed, unless param6 is 20190226."""
    rover, client = guided_armed()
    assert client.command(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1).result == M.MAV_RESULT_FAILED
    client.run(1.0)
    assert rover.truth.armed and rover.since_boot_s > 4.0
    ack = client.command(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1, 0, 0, 0, 0, 20190226)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    client.run(4.0)
    assert not rover.truth.armed and rover.since_boot_s < 3.0


def test_gps_loss_triggers_the_ekf_failsafe_and_blocks_arming():
    rover, client = guided_armed()
    rover.faults.gps_loss(10.0)
    client.run(1.0)
    assert client.last("GPS_RAW_INT").fix_type <= M.GPS_FIX_TYPE_NO_FIX
    client.run(2.0)
    assert rover.truth.mode == "HOLD"
    assert any("EKF failsafe" in m.text for m in client.received["STATUSTEXT"])
    assert not client.last("SYS_STATUS").onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_GPS
    client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    assert client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_FAILED
    assert client.command(M.MAV_CMD_DO_SET_MODE, 1, GUIDED).result == M.MAV_RESULT_FAILED
    client.run(8.0)
    assert client.command(M.MAV_CMD_DO_SET_MODE, 1, GUIDED).result == M.MAV_RESULT_ACCEPTED


def test_pilot_switching_the_mode_away_stops_guided_control():
    rover, client = guided_armed()
    for _ in range(30):
        client.goto(0.0, 30.0)
        client.run(0.1)
    assert rover.truth.speed_m_s > 0.5
    assert rover.faults.pilot_mode_change("MANUAL")
    for _ in range(50):  # without sticks it rolls out: a few seconds from WP_SPEED, 0.35 s late and at 1 m/s^2
        client.goto(0.0, 30.0)
        client.run(0.1)
    assert rover.truth.mode == "MANUAL" and abs(rover.truth.speed_m_s) < 0.01
    assert client.last("HEARTBEAT").custom_mode == 0


def test_stuck_and_dead_range_sensor():
    wall = World([Polygon([(-20, 30), (20, 30), (20, 31), (-20, 31)])])
    rover, client = guided_armed(world=wall)
    client.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_DISTANCE_SENSOR, 100_000)
    client.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 1.0, -1)  # 1 m/s: still rolling when the sensor sticks

    def drive(seconds):
        for _ in range(int(seconds * 10)):
            client.goto(0.0, 28.0)
            client.run(0.1)

    drive(24.0)  # the wall well inside the rangefinder's 10 m by now
    rover.faults.range_sensor_stuck("rangefinder")
    t0 = rover.now_s
    drive(2.0)
    stuck = {m.current_distance for t, m in client.log if t > t0 and m.get_type() == "DISTANCE_SENSOR" and m.id == 0}
    assert len(stuck) == 1 and rover.truth.speed_m_s > 0.3
    rover.faults.range_sensor_dead("rangefinder")
    t1 = rover.now_s
    client.run(2.0)
    assert not any(m.get_type() == "DISTANCE_SENSOR" and m.id == 0 for t, m in client.log if t > t1)
    assert any(m.get_type() == "DISTANCE_SENSOR" and m.id == 10 for t, m in client.log if t > t1)
    assert not client.last("SYS_STATUS").onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_LASER_POSITION
    rover.faults.range_sensor_restore("rangefinder")
    t2 = rover.now_s
    client.run(1.0)
    fresh = [m.current_distance for t, m in client.log if t > t2 and m.get_type() == "DISTANCE_SENSOR" and m.id == 0]
    assert fresh and fresh[-1] != next(iter(stuck))
    with pytest.raises(ValueError):
        rover.faults.range_sensor_dead("sonar")


def test_two_ground_stations_have_their_own_streams():
    rover = MockRover(RoverConfig())
    gcs = LockstepClient(rover, system_id=255, component_id=190)
    companion = LockstepClient(rover, system_id=1, component_id=191)
    companion.run(6.0)
    gcs.pump()
    ack = companion.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 100_000)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    t0 = rover.now_s
    companion.run(3.0)
    gcs.pump()
    assert count(companion, "GLOBAL_POSITION_INT", t0) >= 28
    assert count(gcs, "GLOBAL_POSITION_INT", t0) <= 4
    assert not any(m.get_type() == "COMMAND_ACK" for _, m in gcs.log)  # the ack went to the asker only
    assert gcs.received["HEARTBEAT"] and gcs.received["STATUSTEXT"]  # broadcast traffic reaches both


def test_signing_refuses_unsigned_commands():
    key = bytes(range(32))
    rover = MockRover(RoverConfig(signing_key=key))
    unsigned = LockstepClient(rover, system_id=250)
    signed = LockstepClient(rover, system_id=251, signing_key=key)
    wrong = LockstepClient(rover, system_id=252, signing_key=bytes(32))
    signed.run(6.0)
    assert unsigned.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) is None
    assert wrong.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) is None
    assert not rover.truth.armed
    ack = signed.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED and rover.truth.armed
    assert signed.mav.signing.goodsig_count > 0 and signed.mav.signing.badsig_count == 0  # output is signed
    assert sum(p.rejected_unsigned for p in rover.ports) >= 2
