"""The contract suite: real clients (pymavlink mavutil, mavsdk, MAVProxy) against the vehicle fixture.

Each test runs against the mock in both personalities over real UDP sockets and, with `pytest -m real_sitl`,
against real ArduPilot Rover SITL (car and skid steer) and PX4 SITL, each test with a SITL of its own. Tests
only look at MAVLink, never at the mock's internals, except where an extra ground-truth check is made
`if vehicle.rover`.
"""

from __future__ import annotations

import asyncio
import importlib.util
import math
import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import shapely

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from geo.enu import GeoPoint, LocalFrame  # noqa: E402
from sitl_tests.mavutil_wait import wait_for  # noqa: E402

M = mavutil.mavlink
GUIDED = 15
# Real ArduPilot SITL did not answer one parameter request within 5 s (docs/simulation.md, Contract suite): requests are
# re-sent each second for this long, and a full list may take as long as the link needs.
PARAM_TIMEOUT_S = 15.0
PARAM_LIST_TIMEOUT_S = 60.0
# Cross-track p95 of the square on real ArduPilot SITL (its default car-like rover) was 1.12 m: sharp
# corners at 1 m/s make a car swing wide. The bound leaves room for that, not for a rover that loses the path.
SQUARE_P95_MAX_M = 1.5


def require(vehicle, personality: str, why: str):
    if vehicle.personality != personality:
        pytest.skip(f"{why} is the {personality} contract")


def connect(vehicle, timeout_s: float = 15.0):
    m = mavutil.mavlink_connection(vehicle.url, source_system=255, source_component=190)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)  # lets a udpin side learn us
        hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=1.0)
        if hb is not None and hb.get_srcComponent() == 1:
            m.target_system, m.target_component = hb.get_srcSystem(), 1  # wait_heartbeat would leave 0
            return m
    m.close()
    raise AssertionError("no HEARTBEAT from the autopilot")


def recv(m, kind, timeout_s=10.0, cond=lambda msg: True):
    msg = wait_for(m, kind, timeout_s, cond, poll_s=1.0)
    if msg is None:
        raise AssertionError(f"no {kind} matching within {timeout_s} s")
    return msg


def command(m, cmd, *params, timeout_s=5.0):
    p = list(params) + [0.0] * (7 - len(params))
    m.mav.command_long_send(m.target_system, 1, cmd, 0, *p)
    return recv(m, "COMMAND_ACK", timeout_s, lambda a: a.command == cmd)


def set_interval(m, msg_id, hz):
    ack = command(m, M.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)
    assert ack.result == M.MAV_RESULT_ACCEPTED


def guided_and_armed(m, timeout_s=40.0):
    """DO_SET_MODE GUIDED is refused until the EKF has a position: retry, as docs/autopilot-facts.md says."""
    deadline = time.monotonic() + timeout_s
    while True:
        # DO_SET_MODE as COMMAND_LONG, which Rover acks; a SET_MODE message it obeys without a COMMAND_ACK, so
        # the command is sent as such rather than left to whichever one a pymavlink version's set_mode sends.
        m.mav.command_long_send(m.target_system, 1, M.MAV_CMD_DO_SET_MODE, 0, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                GUIDED, 0, 0, 0, 0, 0)
        ack = recv(m, "COMMAND_ACK", 5.0, lambda a: a.command == M.MAV_CMD_DO_SET_MODE)
        if ack.result == M.MAV_RESULT_ACCEPTED:
            break
        assert time.monotonic() < deadline, "GUIDED never accepted"
        time.sleep(0.5)
    recv(m, "HEARTBEAT", 5.0, lambda h: h.get_srcComponent() == 1 and h.custom_mode == GUIDED)
    assert m.flightmode == "GUIDED"
    m.arducopter_arm()
    recv(m, "COMMAND_ACK", 5.0, lambda a: a.command == M.MAV_CMD_COMPONENT_ARM_DISARM
         and a.result == M.MAV_RESULT_ACCEPTED)
    recv(m, "HEARTBEAT", 5.0, lambda h: h.get_srcComponent() == 1 and h.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
    assert m.motors_armed()


def test_heartbeat_identity(vehicle):
    m = connect(vehicle)
    try:
        hb = recv(m, "HEARTBEAT", 5.0, lambda h: h.get_srcComponent() == 1)
        assert hb.type == M.MAV_TYPE_GROUND_ROVER
        expected = M.MAV_AUTOPILOT_ARDUPILOTMEGA if vehicle.personality == "ardupilot" else M.MAV_AUTOPILOT_PX4
        assert hb.autopilot == expected
        assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        t0 = time.monotonic()
        n = sum(1 for _ in range(3) if recv(m, "HEARTBEAT", 5.0, lambda h: h.get_srcComponent() == 1))
        rate_hz = n / ((time.monotonic() - t0) * vehicle.speedup)
        assert 0.6 < rate_hz < 1.6  # 1 Hz of the vehicle's clock
    finally:
        m.close()


def test_mavutil_guided_arming_and_telemetry(vehicle):
    require(vehicle, "ardupilot", "pymavlink mavutil")
    m = connect(vehicle)
    try:
        guided_and_armed(m)
        set_interval(m, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 5)
        pos = recv(m, "GLOBAL_POSITION_INT", 5.0, lambda p: p.lat != 0)
        status = recv(m, "SYS_STATUS")
        assert status.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_GPS
        assert status.voltage_battery > 0
        gps = recv(m, "GPS_RAW_INT")
        assert gps.fix_type >= M.GPS_FIX_TYPE_3D_FIX
        assert abs(gps.lat - pos.lat) < 200 and abs(gps.lon - pos.lon) < 200  # within ~2 m
        recv(m, "ATTITUDE")
        recv(m, "VFR_HUD")
        assert command(m, M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION).result == M.MAV_RESULT_ACCEPTED
        home = recv(m, "HOME_POSITION")
        assert abs(home.latitude - pos.lat) < 1000
        assert command(m, M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION).result == M.MAV_RESULT_ACCEPTED
        version = recv(m, "AUTOPILOT_VERSION")
        assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
        if vehicle.rover:
            assert abs(pos.lat * 1e-7 - vehicle.rover.config.home.lat_deg) < 1e-4
        m.arducopter_disarm()
        recv(m, "HEARTBEAT", 5.0, lambda h: h.get_srcComponent() == 1 and not h.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
    finally:
        m.close()


def param_value(m, name, send, timeout_s=PARAM_TIMEOUT_S, cond=lambda p: True):
    """The PARAM_VALUE answering `send()`, re-sent every second as the parameter protocol asks of a client
    (a request or its answer may be lost, and a real autopilot may be busy streaming)."""
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        send()
        got = wait_for(m, "PARAM_VALUE", min(left, 1.0), lambda p: p.param_id == name and cond(p))
        if got is not None:
            return got
    raise AssertionError(f"no PARAM_VALUE for {name} within {timeout_s} s")


def test_parameters(vehicle):
    m = connect(vehicle)
    # Rover has no GUID_TIMEOUT (Copter's; Rover's GUIDED turn and heading targets stop after a fixed 3 s).
    name = "CRUISE_SPEED" if vehicle.personality == "ardupilot" else "COM_OF_LOSS_T"
    try:
        got = param_value(m, name, lambda: m.param_fetch_one(name))
        assert got.param_type == M.MAV_PARAM_TYPE_REAL32 and got.param_value > 0
        value, new = got.param_value, got.param_value + 0.5  # whatever it was (the mock's PX4 has a long one)
        got = param_value(m, name, lambda: m.param_set_send(name, new, M.MAV_PARAM_TYPE_REAL32),
                          cond=lambda p: abs(p.param_value - new) < 1e-6)
        assert got.param_value == pytest.approx(new)
        param_value(m, name, lambda: m.param_set_send(name, value, M.MAV_PARAM_TYPE_REAL32),
                    cond=lambda p: abs(p.param_value - value) < 1e-6)
        m.mav.param_request_list_send(m.target_system, 1)
        first = recv(m, "PARAM_VALUE", PARAM_TIMEOUT_S)
        names = {first.param_id}
        # ArduPilot streams its ~1000 parameters paced by the link's bandwidth: give the list time.
        deadline = time.monotonic() + PARAM_LIST_TIMEOUT_S
        while len(names) < first.param_count and time.monotonic() < deadline:
            names.add(recv(m, "PARAM_VALUE", PARAM_TIMEOUT_S).param_id)
        assert len(names) == first.param_count and name in names
    finally:
        m.close()


def test_square_track_by_global_int_targets(vehicle):
    """Drive a 12 m square with a moving SET_POSITION_TARGET_GLOBAL_INT 1.5 s ahead at 10 Hz."""
    require(vehicle, "ardupilot", "GUIDED position targets")
    side_m, speed_m_s, lead_s = 12.0, 1.0, 1.5
    m = connect(vehicle)
    try:
        guided_and_armed(m)
        set_interval(m, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 10)
        start = recv(m, "GLOBAL_POSITION_INT", 5.0, lambda p: p.lat != 0)
        frame = LocalFrame(GeoPoint(start.lat * 1e-7, start.lon * 1e-7, 0.0))
        corners = [(0, 0), (side_m, 0), (side_m, side_m), (0, side_m), (0, 0)]
        path = shapely.LineString(corners)
        perimeter = path.length

        def target_at(t_s):
            p = path.interpolate(min(speed_m_s * t_s, perimeter))
            return p.x, p.y

        t0_ms = start.time_boot_ms
        track = []
        while True:
            msg = recv(m, "GLOBAL_POSITION_INT", 5.0)
            t_s = (msg.time_boot_ms - t0_ms) / 1000.0
            e, n, _ = frame.to_enu(msg.lat * 1e-7, msg.lon * 1e-7, 0.0)
            track.append((t_s, float(e), float(n)))
            te, tn = target_at(t_s + lead_s)
            lat, lon, _ = frame.to_geodetic(te, tn, 0.0)
            m.mav.set_position_target_global_int_send(
                msg.time_boot_ms, m.target_system, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0x0DFC,
                int(round(lat * 1e7)), int(round(lon * 1e7)), 0, 0, 0, 0, 0, 0, 0, 0, 0)
            if t_s > perimeter / speed_m_s + 8.0:
                break
        moving = [(e, n) for t, e, n in track if t > 3.0]
        errors = sorted(path.distance(shapely.Point(e, n)) for e, n in moving)
        p95 = errors[int(0.95 * (len(errors) - 1))]
        print(f"square cross-track p95 {p95:.2f} m")
        assert p95 < SQUARE_P95_MAX_M, f"cross-track p95 {p95:.2f} m"
        for ce, cn in corners[1:4]:
            closest = min(math.hypot(e - ce, n - cn) for e, n in moving)
            assert closest < 2.0, f"corner ({ce}, {cn}) missed by {closest:.2f} m"
        end_e, end_n = moving[-1]
        assert math.hypot(end_e, end_n) < 1.0  # back at the start and stopped there
        m.arducopter_disarm()
        recv(m, "COMMAND_ACK", 5.0, lambda a: a.command == M.MAV_CMD_COMPONENT_ARM_DISARM)
    finally:
        m.close()


def test_mavsdk_offboard_position_ned_and_global(vehicle):
    require(vehicle, "px4", "mavsdk Offboard")
    from mavsdk.asyncio import Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.offboard import OffboardAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.component_type import ComponentType
    from mavsdk.plugins.offboard import PositionGlobalYaw, PositionNedYaw
    from mavsdk.plugins.telemetry import FlightMode

    async def until(probe, ok, timeout_s):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            value = await probe()
            if ok(value):
                return value
            await asyncio.sleep(0.1)
        raise AssertionError(f"condition not met within {timeout_s} s (last {value!r})")

    async def scenario():
        config = Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER)
        async with Mavsdk(config) as mavsdk:
            await mavsdk.add_any_connection(vehicle.mavsdk_url)
            system = await mavsdk.first_autopilot(timeout_s=15.0)
            assert system is not None
            telemetry, offboard, action = TelemetryAsync(system), OffboardAsync(system), ActionAsync(system)
            await until(telemetry.flight_mode, lambda f: f == FlightMode.HOLD, 10)
            start = await until(telemetry.position, lambda p: abs(p.latitude_deg) > 1e-6, 15)
            await until(telemetry.home, lambda h: abs(h.latitude_deg) > 1e-6, 15)
            health = await until(telemetry.health, lambda h: h.is_armable, 10)  # from SYS_STATUS
            assert health.is_global_position_ok and health.is_home_position_ok
            await action.arm()
            await until(telemetry.armed, bool, 5)
            await offboard.set_position_ned(PositionNedYaw(4.0, 3.0, 0.0, 0.0))
            await asyncio.sleep(1.5)  # PX4 wants >1 s of a >2 Hz setpoint stream before the switch
            await offboard.start()
            await until(telemetry.flight_mode, lambda f: f == FlightMode.OFFBOARD, 5)
            frame = LocalFrame(GeoPoint(start.latitude_deg, start.longitude_deg, 0.0))

            def enu(p):
                e, n, _ = frame.to_enu(p.latitude_deg, p.longitude_deg, 0.0)
                return float(e), float(n)

            drive_s = 30 / vehicle.speedup + 10
            await until(telemetry.position, lambda p: math.dist(enu(p), (3.0, 4.0)) < 1.0, drive_s)
            lat, lon, _ = frame.to_geodetic(-2.0, 1.0, 0.0)
            await offboard.set_position_global(PositionGlobalYaw(
                float(lat), float(lon), 0.0, 0.0, PositionGlobalYaw.AltitudeType.REL_HOME))
            await until(telemetry.position, lambda p: math.dist(enu(p), (-2.0, 1.0)) < 1.0, drive_s)
            await offboard.stop()
            await until(telemetry.flight_mode, lambda f: f == FlightMode.HOLD, 5)
            await action.disarm()
            await until(telemetry.armed, lambda a: not a, 5)

    asyncio.run(asyncio.wait_for(scenario(), timeout=90))


@pytest.mark.skipif(importlib.util.find_spec("MAVProxy") is None,
                    reason='MAVProxy is not installed (pip install -e ".[gcs]")')
def test_mavproxy_reads_mode_position_and_changes_mode(vehicle, tmp_path):
    """MAVProxy, non-interactive: it connects, prints mode and position, and its command changes the mode."""
    # MAVProxy's `mode NAME` passes PX4's (base, main, sub) tuple straight into COMMAND_LONG and fails,
    # so for PX4 the mode change goes through its generic `long` command (DO_SET_MODE main 1 = MANUAL).
    if vehicle.personality == "ardupilot":
        change, want = "mode HOLD", "HOLD"
    else:
        change, want = "long DO_SET_MODE 1 1 0", "MANUAL"
    exe = Path(sys.executable).with_name("mavproxy.py")
    args = [sys.executable, str(exe), f"--master={vehicle.url}", "--no-state", "--non-interactive",
            "--default-modules=mode,misc,cmdlong",
            f"--cmd=repeat add 1 status GLOBAL_POSITION_INT; repeat add 3 {change}"]
    proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, cwd=tmp_path, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 40
        pos_re = re.compile(r"GLOBAL_POSITION_INT \{.*lat : (-?\d+), lon : (-?\d+)")
        while time.monotonic() < deadline:
            text = "".join(lines)
            fixes = [(int(a), int(b)) for a, b in pos_re.findall(text) if int(a) != 0]
            modes = re.findall(r"Mode (\w+)", text)
            if fixes and want in modes[1:]:
                break
            time.sleep(0.2)
        else:
            raise AssertionError("MAVProxy never showed a position and the mode change:\n" + "".join(lines)[-3000:])
        assert "Detected vehicle" in text
        assert modes[0] != want  # it read the boot mode first, then saw the change it made
        if vehicle.rover:
            lat, lon = fixes[-1]
            assert abs(lat * 1e-7 - vehicle.rover.config.home.lat_deg) < 1e-4
            assert vehicle.rover.truth.mode == want
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
        reader.join(5)
