"""Hostile and implausible input at the adapters: spoofed reboots and heartbeats, impossible fields, signing."""

import hashlib
import math
import os

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from companion.adapters import LinkNote
from companion.adapters.ardupilot import ArduPilotCodec
from companion.adapters.boot_clock import BootClock, BootVerdict
from companion.adapters.mavlink_signing import SigningSetup
from companion.adapters.px4 import Px4Link
from companion.config import parse_mission
from companion.errors import MissionError
from companion.patrol import DistanceSensor, Heartbeat, ObstacleDistance, Position, PositionDoubted, Rebooted
from companion.signing import SigningTimestamps, wall_timestamp
from companion.signing_key import load_key
from geo.enu import GeoPoint, LocalFrame

FRAME = LocalFrame(GeoPoint(44.4268, 26.1025, 80.0))
KEY = hashlib.sha256(b"patrol secret").digest()


class Autopilot:
    """Packs what ArduPilot Rover sends (signed when given a key)."""

    def __init__(self, key=None, sysid=1, compid=1):
        self.mav = mavlink2.MAVLink(file=None, srcSystem=sysid, srcComponent=compid)
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = wall_timestamp()

    def pack(self, msg):
        return msg.pack(self.mav)

    def heartbeat(self, custom_mode=15, armed=True, mav_type=mavlink2.MAV_TYPE_GROUND_ROVER,
                  autopilot=mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA):
        base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        return self.pack(mavlink2.MAVLink_heartbeat_message(mav_type, autopilot, base, custom_mode, 4, 3))

    def position(self, boot_ms, east_m=0.0, north_m=0.0):
        lat, lon, _ = FRAME.to_geodetic(east_m, north_m)
        return self.pack(mavlink2.MAVLink_global_position_int_message(boot_ms, round(lat * 1e7), round(lon * 1e7),
                                                                      80000, 0, 100, 0, 0, 9000))

    def attitude(self, boot_ms, yaw=0.0):
        return self.pack(mavlink2.MAVLink_attitude_message(boot_ms, 0.0, 0.0, yaw, 0.0, 0.0, 0.0))

    def distance(self, current_cm=500, min_cm=20, max_cm=1200, fov=0.17):
        return self.pack(mavlink2.MAVLink_distance_sensor_message(100, min_cm, max_cm, current_cm, 0, 0, 0, 0, fov,
                                                                  fov, [0, 0, 0, 0], 0))


def attached(key=None, require=True):
    signing = None if key is None else SigningSetup(key, require, wall_timestamp())
    codec, ap = ArduPilotCodec(FRAME, signing=signing), Autopilot(key)
    codec.receive(ap.heartbeat(), 0.0)
    codec.take_output()
    return codec, ap


def of(events, kind):
    return [e for e in events if isinstance(e, kind)]


# -- reboots --------------------------------------------------------------------------------------------

def test_ten_minutes_of_spoofed_time_boot_ms_zero_make_no_false_reboot_and_a_real_one_is_still_seen():
    """The issue's spoof: GLOBAL_POSITION_INT and ATTITUDE with time_boot_ms = 0 from the autopilot's own ids,
    about 7 a second among the real 10 Hz streams, once gave more than 4,000 false reboots in 10 minutes."""
    codec, ap = attached()
    rng = np.random.default_rng(3)
    events, spoofs = [], 0
    for k in range(6000):  # 10 minutes at 10 Hz
        t_s = 1.0 + 0.1 * k
        boot_ms = 60_000 + 100 * k
        events += codec.receive(ap.attitude(boot_ms) + ap.position(boot_ms, 0.001 * k), t_s)
        for _ in range(rng.poisson(0.7)):
            spoofs += 1
            spoof = ap.position(0, 30.0, 30.0) if rng.random() < 0.5 else ap.attitude(0, math.nan)
            events += codec.receive(spoof, t_s + 0.05)
    assert spoofs > 4000
    assert of(events, Rebooted) == []
    positions = of(events, Position)
    assert len(positions) == 6000 and max(abs(p.east_m) for p in positions) < 7.0  # no spoofed fix got in
    assert codec.input_report()["time_boot_ms off the autopilot's clock"] == spoofs
    # The log got a line at 1, 10, 100, 1000 drops, not one per drop.
    assert len([e for e in events if isinstance(e, LinkNote) and e.kind == "dropped"]) == 4
    # A real reboot: silence, then every stream from zero.
    reboot = []
    for k in range(20):
        t_s = 700.0 + 0.1 * k
        reboot += codec.receive(ap.attitude(500 + 100 * k) + ap.position(500 + 100 * k), t_s)
    assert len(of(reboot, Rebooted)) == 1


def test_one_frame_far_ahead_of_its_stream_is_dropped_and_does_not_turn_real_frames_into_a_reboot():
    clock = BootClock()
    assert clock.observe("ATTITUDE", 10_000, 1.0) is BootVerdict.ON_CLOCK
    assert clock.observe("ATTITUDE", 2**32 - 1, 1.05) is BootVerdict.OFF_CLOCK
    assert clock.observe("GLOBAL_POSITION_INT", 2**32 - 1, 1.06) is BootVerdict.ON_CLOCK  # first of its stream
    verdicts = [clock.observe("ATTITUDE", 10_100 + 100 * k, 1.1 + 0.1 * k) for k in range(30)]
    assert set(verdicts) == {BootVerdict.ON_CLOCK}


def test_a_reboot_needs_two_streams_and_a_second_without_the_old_boot():
    clock = BootClock()
    clock.observe("ATTITUDE", 100_000, 0.0)
    clock.observe("SYSTEM_TIME", 100_000, 0.0)
    # One stream going back for good is not enough ...
    assert {clock.observe("ATTITUDE", 100 * k, 0.1 * k) for k in range(1, 30)} == {BootVerdict.OFF_CLOCK}
    # ... a second stream on the same new boot, a second after it began, is.
    assert clock.observe("SYSTEM_TIME", 3_000, 3.0) is BootVerdict.REBOOTED
    assert clock.observe("ATTITUDE", 3_100, 3.1) is BootVerdict.ON_CLOCK


# -- heartbeats -----------------------------------------------------------------------------------------

@pytest.mark.parametrize("mav_type, autopilot", [
    (mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA),
    (mavlink2.MAV_TYPE_GROUND_ROVER, mavlink2.MAV_AUTOPILOT_PX4),
    (mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID),
])
def test_only_an_ardupilot_rover_heartbeat_is_taken_as_the_autopilot(mav_type, autopilot):
    codec, ap = ArduPilotCodec(FRAME), Autopilot()
    assert codec.receive(ap.heartbeat(mav_type=mav_type, autopilot=autopilot), 0.0) == []
    assert codec.target_system is None and codec.take_output() == b""
    (hb,) = codec.receive(ap.heartbeat(), 1.0)
    assert isinstance(hb, Heartbeat) and codec.target_system == 1


def test_a_heartbeat_of_another_type_from_the_autopilot_ids_is_dropped_and_counted():
    codec, ap = attached()
    events = codec.receive(ap.heartbeat(custom_mode=0, armed=False, mav_type=mavlink2.MAV_TYPE_FIXED_WING), 1.0)
    assert of(events, Heartbeat) == [] and of(events, LinkNote)[0].kind == "dropped"
    assert sum(codec.input_report().values()) == 1
    other_component = Autopilot(compid=2)
    assert codec.receive(other_component.heartbeat(custom_mode=0, armed=False), 1.5) == []


# -- fields ---------------------------------------------------------------------------------------------

def test_nan_yaw_is_dropped_and_the_last_good_yaw_kept():
    codec, ap = attached()
    codec.receive(ap.attitude(1000, yaw=0.0), 1.0)
    events = codec.receive(ap.attitude(1100, yaw=math.nan) + ap.position(1100), 1.1)
    (pos,) = of(events, Position)
    assert math.isfinite(pos.yaw_rad) and pos.yaw_rad == pytest.approx(math.pi / 2)
    assert codec.input_report() == {"yaw not finite or beyond a full turn": 1}


def test_a_position_jump_no_rover_can_make_is_dropped_until_fixes_agree_there_for_a_second():
    codec, ap = attached()
    codec.receive(ap.attitude(1000), 1.0)
    assert len(of(codec.receive(ap.position(1000), 1.0), Position)) == 1
    jumped = codec.receive(ap.position(1100, 500.0, 0.0), 1.1)  # 500 m in 0.1 s
    assert of(jumped, Position) == [] and of(jumped, PositionDoubted)  # the rover may be there: in doubt
    assert of(codec.receive(ap.position(1200, 0.1, 0.0), 1.2), Position)  # the real stream goes on
    # An EKF reset that moves the fix for good: believed once it has held for a second.
    got = [of(codec.receive(ap.position(1300 + 100 * k, 40.0, 0.0), 1.3 + 0.1 * k), Position) for k in range(13)]
    believed_at = next(k for k, g in enumerate(got) if g)
    assert believed_at in (10, 11) and all(got[believed_at:])  # a second after the jump, give or take a frame
    assert codec.input_report()["position jump no rover can make"] == 1 + believed_at


@pytest.mark.parametrize("current_cm, min_cm, max_cm, fov", [
    (500, 1200, 20, 0.17),  # inverted range
    (500, 20, 20, 0.17),  # empty range
    (500, 20, 1200, math.nan),
    (500, 20, 1200, 7.0),
])
def test_impossible_distance_sensor_readings_are_dropped(current_cm, min_cm, max_cm, fov):
    codec, ap = attached()
    assert of(codec.receive(ap.distance(current_cm, min_cm, max_cm, fov), 1.0), DistanceSensor) == []
    assert sum(codec.input_report().values()) == 1
    assert of(codec.receive(ap.distance(), 1.1), DistanceSensor)


@pytest.mark.parametrize("change", [
    {"increment_f": math.nan}, {"angle_offset": math.nan}, {"angle_offset": math.inf}, {"increment": 0},
    {"min_distance": 2000}, {"frame": 99}, {"distances": [-5] * 72},
])
def test_impossible_obstacle_distance_is_dropped_on_both_adapters(change):
    good = {"time_usec": 9, "distances": [500] * 72, "increment": 5, "increment_f": 0.0, "angle_offset": 0.0,
            "min_distance": 20, "max_distance": 1000, "frame": 12}
    px4 = Px4Link("udpin://0.0.0.0:14540", FRAME, None)
    assert of(px4.decoder.decode("OBSTACLE_DISTANCE", good, 1.0), ObstacleDistance)
    assert of(px4.decoder.decode("OBSTACLE_DISTANCE", dict(good, **change), 1.1), ObstacleDistance) == []
    assert sum(px4.input_report().values()) == 1
    if change != {"distances": [-5] * 72}:  # uint16 on the wire: no negative distance to pack
        codec, ap = attached()
        f = dict(good, **change)
        msg = mavlink2.MAVLink_obstacle_distance_message(9, 0, f["distances"], f["increment"], f["min_distance"],
                                                         f["max_distance"], f["increment_f"], f["angle_offset"],
                                                         f["frame"])
        assert of(codec.receive(ap.pack(msg), 1.0), ObstacleDistance) == []


def test_px4_nan_yaw_negative_range_and_wrong_heartbeat_are_dropped():
    px4 = Px4Link("udpin://0.0.0.0:14540", FRAME, None)
    assert px4.decoder.decode("ATTITUDE", {"time_boot_ms": 10, "yaw": math.nan}, 1.0) == [
        LinkNote(1.0, "dropped", "yaw not finite or beyond a full turn (1 so far)")]
    assert px4.decoder._yaw_ned_rad is None
    ds = {"time_boot_ms": 20, "id": 0, "orientation": 0, "current_distance": -3, "min_distance": 20,
          "max_distance": 1200}
    assert of(px4.decoder.decode("DISTANCE_SENSOR", ds, 1.1), DistanceSensor) == []
    hb = {"custom_mode": 6 << 16, "base_mode": 129, "type": 2, "autopilot": 12}
    assert of(px4.decoder.decode("HEARTBEAT", hb, 1.2), Heartbeat) == []
    assert of(px4.decoder.decode("HEARTBEAT", dict(hb, type=10), 1.3), Heartbeat)


# -- signing --------------------------------------------------------------------------------------------

def test_signed_link_drops_unsigned_and_wrongly_signed_input_and_signs_its_own():
    codec, ap = attached(KEY)
    assert codec.target_system == 1
    intruder, wrong_key = Autopilot(), Autopilot(hashlib.sha256(b"guess").digest())
    for attacker in (intruder, wrong_key):
        assert codec.receive(attacker.heartbeat(custom_mode=0, armed=False) + attacker.attitude(5000) +
                             attacker.position(5000, 3.0, 3.0) + attacker.distance(30), 1.0) == []
    assert codec.input_report() == {"unsigned or wrongly signed": 8}
    # Unsigned RADIO_STATUS from a telemetry radio is still accepted, as the autopilots do.
    codec.receive(intruder.pack(mavlink2.MAVLink_radio_status_message(200, 190, 100, 0, 0, 0, 0)), 1.1)
    assert codec.mav.signing.unsigned_count == 1
    assert of(codec.receive(ap.heartbeat(), 1.2), Heartbeat)
    reader = mavlink2.MAVLink(file=None)
    reader.signing.secret_key = KEY
    reader.signing.allow_unsigned_callback = lambda _mav, _id: False
    codec.take_output()
    codec.heartbeat()
    (hb,) = reader.parse_buffer(codec.take_output())
    assert hb.get_type() == "HEARTBEAT" and hb.get_signed()


def test_frames_leave_in_the_order_they_were_signed_so_the_autopilot_refuses_none_as_a_replay():
    signing = SigningSetup(KEY, True, wall_timestamp())
    codec, ap = ArduPilotCodec(FRAME, signing=signing), Autopilot(KEY)
    codec.receive(ap.heartbeat(), 0.0)  # queues stream requests and a parameter read ...
    codec.heartbeat()  # ... and our heartbeat, signed after them, goes out after them
    autopilot = mavlink2.MAVLink(file=None)
    autopilot.signing.secret_key = KEY
    autopilot.signing.allow_unsigned_callback = lambda _mav, _id: False
    received = autopilot.parse_buffer(codec.take_output())
    assert len(received) > 3 and received[-1].get_type() == "HEARTBEAT"
    assert all(m.get_type() != "BAD_DATA" for m in received) and autopilot.signing.reject_count == 0


def test_a_forged_frame_with_a_far_future_timestamp_does_not_lock_out_the_real_stream():
    codec, ap = attached(KEY)
    forger = Autopilot(hashlib.sha256(b"guess").digest())
    forger.mav.signing.timestamp = 2**48 - 10
    codec.receive(forger.heartbeat(), 1.0)
    assert of(codec.receive(ap.heartbeat(), 1.1), Heartbeat)


def test_without_require_signing_unsigned_input_is_taken_but_a_wrong_signature_is_not():
    codec, ap = attached(KEY, require=False)
    assert of(codec.receive(Autopilot().heartbeat(), 1.0), Heartbeat)
    assert codec.receive(Autopilot(hashlib.sha256(b"guess").digest()).heartbeat(), 1.1) == []


def test_a_replay_is_refused_after_a_restart(tmp_path):
    codec, ap = attached(KEY)
    recorded = ap.heartbeat()
    assert of(codec.receive(recorded, 1.0), Heartbeat)
    stamps = tmp_path / "signing-timestamps.json"
    SigningTimestamps(*codec.mav.timestamps()).save(stamps)
    loaded = SigningTimestamps.load(stamps)
    restarted = ArduPilotCodec(FRAME, signing=SigningSetup(KEY, True, max(wall_timestamp(), loaded.own + 1),
                                                           loaded.streams))
    assert restarted.receive(recorded, 0.0) == []
    assert of(restarted.receive(ap.heartbeat(), 0.1), Heartbeat)  # the live stream goes on
    # Without the persisted timestamps the same replay would have been taken.
    assert of(ArduPilotCodec(FRAME, signing=SigningSetup(KEY, True, wall_timestamp())).receive(recorded, 0.0),
              Heartbeat)


# -- the key file ---------------------------------------------------------------------------------------

def write_key(path, data, mode=0o600):
    path.write_bytes(data)
    os.chmod(path, mode)
    return path


def test_key_file_holds_raw_bytes_or_a_mavproxy_passphrase(tmp_path):
    SigningModule = pytest.importorskip("MAVProxy.modules.mavproxy_signing",
                                        reason="MAVProxy is the [gcs] extra").SigningModule

    assert load_key(write_key(tmp_path / "raw.key", KEY)) == KEY
    assert load_key(write_key(tmp_path / "pass.key", b"patrol secret\n")) == KEY
    assert SigningModule.passphrase_to_key(None, "patrol secret") == KEY  # MAVProxy's `signing setup`


def vehicle_mission(tmp_path, **vehicle):
    data = {"mission": {"name": "m", "speed_m_s": 1.0},
            "poi": [{"name": "A", "lat": 44.4268, "lon": 26.1025}, {"name": "B", "east_m": 10.0, "north_m": 0.0}],
            "vehicle": vehicle}
    return parse_mission(data, str(tmp_path / "mission.toml"))


def test_mission_reads_the_key_relative_to_itself_and_requires_signing_by_default(tmp_path):
    write_key(tmp_path / "link.key", b"patrol secret\n")
    v = vehicle_mission(tmp_path, signing_key_file="link.key").vehicle
    assert v.signing_key == KEY and v.require_signing
    assert KEY.hex() not in repr(v)


@pytest.mark.parametrize("vehicle, rule", [
    ({"signing_key_file": "open.key"}, "readable or writable by group or others"),
    ({"signing_key_file": "missing.key"}, "cannot read"),
    ({"signing_key_file": "link.key", "autopilot": "px4"}, "cannot sign MAVLink 2"),
    ({"require_signing": True}, "needs vehicle.signing_key_file"),
])
def test_unusable_signing_settings_are_one_line_errors(tmp_path, vehicle, rule):
    write_key(tmp_path / "open.key", KEY, 0o644)
    write_key(tmp_path / "link.key", KEY)
    with pytest.raises(MissionError) as err:
        vehicle_mission(tmp_path, **vehicle)
    assert rule in str(err.value) and "\n" not in str(err.value) and str(err.value).startswith(str(tmp_path))


@pytest.mark.parametrize("autopilot, url, signed, warned", [
    ("ardupilot", "udpin:0.0.0.0:14550", False, True),
    ("ardupilot", "udpin:192.168.1.5:14550", False, True),
    ("ardupilot", "udpin:0.0.0.0:14550", True, False),
    ("ardupilot", "udpin:127.0.0.1:14550", False, False),
    ("ardupilot", "udpout:10.0.0.2:14550", False, False),  # sends to one address, listens to no one
    ("ardupilot", "serial:/dev/ttyAMA0:921600", False, False),
    ("px4", "udpin://0.0.0.0:14540", False, True),
    ("px4", "udpin://127.0.0.1:14540", False, False),
])
def test_listening_beyond_this_machine_without_signing_is_warned_about(autopilot, url, signed, warned):
    from companion.runtime import open_port_warning

    text = open_port_warning(autopilot, url, signed)
    assert (text is not None) == warned
    if warned:
        assert url in text and "signing" in text


def test_on_udpin_replies_go_to_the_autopilot_not_to_whoever_sent_last():
    import asyncio
    import socket

    from companion.runtime.shell import MavlinkLink
    from companion.runtime.transport import open_transport

    def sock():
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        s.settimeout(0.3)
        return s

    async def go():
        transport = await open_transport("udpin:127.0.0.1:0")
        port = transport._udp.get_extra_info("sockname")[1]
        link = MavlinkLink(transport, ArduPilotCodec(FRAME))
        autopilot, stray = sock(), sock()
        gcs = Autopilot(sysid=255)
        stray.sendto(gcs.heartbeat(mav_type=mavlink2.MAV_TYPE_GCS, autopilot=mavlink2.MAV_AUTOPILOT_INVALID),
                     ("127.0.0.1", port))
        await link.next_events(lambda: 0.0)
        autopilot.sendto(Autopilot().heartbeat(), ("127.0.0.1", port))
        await link.next_events(lambda: 1.0)
        stray.sendto(b"\xfd garbage from elsewhere", ("127.0.0.1", port))
        await link.next_events(lambda: 1.1)
        link.flush()  # the stream requests queued when the autopilot was found
        link.heartbeat()
        await asyncio.sleep(0.1)
        got = {name: _received(s) for name, s in (("autopilot", autopilot), ("stray", stray))}
        await transport.close()
        autopilot.close()
        stray.close()
        return got

    got = asyncio.run(go())
    assert got["autopilot"] and got["stray"] == b""


def _received(s) -> bytes:
    try:
        return s.recv(65535)
    except TimeoutError:
        return b""
