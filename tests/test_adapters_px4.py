"""The PX4 adapter's translation of MavlinkDirect's JSON fields into patrol events (no mavsdk needed)."""

import asyncio
import math

import pytest

from companion.adapters import LinkNote
from companion.adapters.px4_decode import Px4Decoder
from companion.adapters.px4 import Px4Link, steering_of_airframe
from companion.adapters.px4_offboard import ARC_LEAD_S, ARC_MAX_RAD, arc_heading
from companion.avoidance import Drive
from companion.patrol import DistanceSensor, Fault, Heartbeat, NavStatus, ObstacleDistance, Position, Rebooted
from geo.enu import GeoPoint, LocalFrame

FRAME = LocalFrame(GeoPoint(44.4268, 26.1025, 80.0))


class Clock:
    def now_s(self):
        return 0.0


def link():
    return Px4Link("udpin://0.0.0.0:14540", FRAME, Clock())


def decoder():
    return Px4Decoder(FRAME)


@pytest.mark.parametrize("custom_mode, offboard, name", [
    (6 << 16, True, "OFFBOARD"), ((4 << 16) | (3 << 24), False, "HOLD"), (1 << 16, False, "MANUAL"),
    ((4 << 16) | (4 << 24), False, "MISSION"),
])
def test_heartbeat_mode_and_armed(custom_mode, offboard, name):
    (hb,) = decoder().decode("HEARTBEAT", {"custom_mode": custom_mode, "base_mode": 128 | 1, "type": 10,
                                         "autopilot": 12}, 2.0)
    assert hb == Heartbeat(2.0, offboard, name, True)


def test_position_needs_attitude_and_converts_to_enu():
    lk = decoder()
    lat, lon, _ = FRAME.to_geodetic(-2.0, 5.0)
    fields = {"time_boot_ms": 1000, "lat": round(lat * 1e7), "lon": round(lon * 1e7), "vx": 0, "vy": -150}
    assert lk.decode("GLOBAL_POSITION_INT", fields, 1.0) == []
    lk.decode("ATTITUDE", {"time_boot_ms": 1000, "yaw": math.radians(-90)}, 1.0)  # heading west
    (pos,) = lk.decode("GLOBAL_POSITION_INT", dict(fields, time_boot_ms=1100), 1.1)
    assert isinstance(pos, Position)
    assert (pos.east_m, pos.north_m) == (pytest.approx(-2.0, abs=0.02), pytest.approx(5.0, abs=0.02))
    assert abs(pos.yaw_rad) == pytest.approx(math.pi)
    assert pos.speed_m_s == pytest.approx(1.5)


def test_fix_and_home_make_the_nav_status():
    lk = decoder()
    assert lk.decode("GPS_RAW_INT", {"time_usec": 0, "fix_type": 3}, 1.0) == [NavStatus(1.0, True, False)]
    assert lk.decode("HOME_POSITION", {}, 1.5) == [NavStatus(1.5, True, True)]
    assert lk.ekf_frame is None  # until then, targets go as global positions
    lat, lon, _ = FRAME.to_geodetic(1.0, 2.0)
    origin = {"latitude": round(lat * 1e7), "longitude": round(lon * 1e7), "altitude": 80000}
    assert lk.decode("GPS_GLOBAL_ORIGIN", origin, 2.0) == []
    east, north, _ = lk.ekf_frame.to_enu(*FRAME.to_geodetic(1.0, 2.0)[:2])
    assert (east, north) == (pytest.approx(0.0, abs=0.02), pytest.approx(0.0, abs=0.02))


def test_range_messages():
    lk = decoder()
    (ds,) = lk.decode("DISTANCE_SENSOR", {"time_boot_ms": 5, "id": 0, "orientation": 0, "current_distance": 180,
                                           "min_distance": 20, "max_distance": 1200, "horizontal_fov": 0.17}, 1.0)
    assert ds == DistanceSensor(1.0, 0, 0, 180, 20, 1200, pytest.approx(0.17))
    distances = [1001] * 72
    distances[0], distances[1], distances[71] = 150, 0, 65535  # ahead, touching, unknown
    (od,) = lk.decode("OBSTACLE_DISTANCE", {"time_usec": 9, "distances": distances, "increment": 5,
                                             "increment_f": 5.0, "angle_offset": -2.5, "min_distance": 20,
                                             "max_distance": 1000, "frame": 12}, 1.0)
    assert od == ObstacleDistance(1.0, tuple(distances), 5.0, 5.0, -2.5, 20, 1000, 12)


def test_a_mavsdk_task_that_dies_becomes_a_fault_for_the_patrol():
    async def run():
        lk = link()

        async def broken():
            raise RuntimeError("plugin gone")

        async def listener_that_ends():
            return None

        lk._spawn(broken(), "sending setpoints")
        lk._spawn(listener_that_ends(), "listening to HEARTBEAT")
        lk._spawn(listener_that_ends(), "requesting streams", forever=False)
        await asyncio.sleep(0)
        await asyncio.sleep(0)
        faults = []
        while not lk._events.empty():
            faults += lk._events.get_nowait()
        return faults

    faults = asyncio.run(run())
    assert [type(f) for f in faults] == [Fault, Fault]
    assert "sending setpoints failed: RuntimeError: plugin gone" in faults[0].detail
    assert faults[1].detail == "listening to HEARTBEAT ended"


def test_reboot_is_per_message_type_and_needs_two_streams_going_back_for_good():
    lk = decoder()
    lk.decode("ATTITUDE", {"time_boot_ms": 600_000, "yaw": 0.0}, 1.0)
    # Another type lagging behind in its own queue is not a reboot ...
    assert lk.decode("DISTANCE_SENSOR", {"time_boot_ms": 500_000, "id": 0, "orientation": 0, "current_distance": 500,
                                          "min_distance": 20, "max_distance": 1200}, 1.1)[0].__class__ is DistanceSensor
    # ... nor is one type going back once; both going back and staying there for a second is.
    assert not any(isinstance(e, Rebooted) for e in lk.decode("ATTITUDE", {"time_boot_ms": 1_000, "yaw": 0.0}, 2.0))
    events = lk.decode("DISTANCE_SENSOR", {"time_boot_ms": 2_000, "id": 0, "orientation": 0, "current_distance": 500,
                                           "min_distance": 20, "max_distance": 1200}, 3.0)
    assert Rebooted(3.0) in events and any(isinstance(e, LinkNote) for e in events)
    assert lk.take_streams_wanted() and not lk.take_streams_wanted()  # the driver asks for the streams once


def test_mavsdk_heartbeat_is_an_onboard_controller_on_component_191_at_1_hz():
    import asyncio
    import socket

    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    from companion.runtime.clock import WallClock

    async def run():
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("127.0.0.1", 0))
        sock.setblocking(False)
        lk = await Px4Link.connect(f"udpout://127.0.0.1:{sock.getsockname()[1]}", FRAME, WallClock())
        await asyncio.sleep(3.2)
        await lk.close()
        parser = mavlink2.MAVLink(file=None)
        beats = []
        while True:
            try:
                data = sock.recv(65535)
            except BlockingIOError:
                break
            beats += [m for m in parser.parse_buffer(data) or () if m.get_type() == "HEARTBEAT"]
        sock.close()
        return beats

    beats = asyncio.run(run())
    assert 2 <= len(beats) <= 5
    assert {(m.get_srcComponent(), m.type, m.autopilot) for m in beats} == {
        (191, mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_AUTOPILOT_INVALID)}


def test_steering_comes_from_the_control_allocator_airframe():
    assert steering_of_airframe(5) == "ackermann"
    assert steering_of_airframe(6) == "skid"
    assert steering_of_airframe(0) is None  # a multirotor is no rover


def test_a_forward_arc_is_a_velocity_pointing_ahead_of_the_nose_by_the_turn():
    assert arc_heading(0.0, Drive(0.4, 0.3)) == pytest.approx(0.3 * ARC_LEAD_S)
    assert arc_heading(1.0, Drive(0.4, -10.0)) == pytest.approx(1.0 - ARC_MAX_RAD)  # capped
