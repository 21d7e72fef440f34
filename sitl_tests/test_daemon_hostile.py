"""An attacker on the daemon's channel, in lockstep: what signing stops, and what it stops nothing without.

The attacker knows the protocol and the ids but not the key: it sends the rover a ground station's mode
change and disarm, and sends the daemon heartbeats, positions and ranges that carry the autopilot's own
system and component ids and its running time_boot_ms.
"""

import hashlib
import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl_tests.daemon_harness import LockstepRun, events, read_track

FIG10 = "config/fig10-five-pois.toml"  # no obstacles: any avoidance is the attacker's
KEY = hashlib.sha256(b"fig10 link").digest()


class SharedChannel:
    """The daemon's channel with an attacker on it: the attacker's bytes reach both the rover and the daemon."""

    def __init__(self, spy):
        self.spy = spy
        self._to_daemon = bytearray()

    def __getattr__(self, name):
        return getattr(self.spy, name)

    def send(self, data: bytes) -> None:
        self.spy.send(data)

    def receive(self) -> bytes:
        data, self._to_daemon = self.spy.receive() + bytes(self._to_daemon), bytearray()
        return data

    def inject(self, data: bytes) -> None:
        self.spy.port.send(data)
        self._to_daemon += data


class Attacker:
    def __init__(self, run):
        self.run = run
        self.as_autopilot = mavlink2.MAVLink(file=None, srcSystem=1, srcComponent=1)
        self.as_gcs = mavlink2.MAVLink(file=None, srcSystem=255, srcComponent=190)
        self.frames = 0

    def _pack(self, mav, msg) -> bytes:
        self.frames += 1
        return msg.pack(mav)

    def volley(self) -> bytes:
        rover, ap, gcs = self.run.rover, self.as_autopilot, self.as_gcs
        lat, lon, _ = self.run.mission.frame.to_geodetic(rover.truth.east_m + 15.0, rover.truth.north_m)
        boot_ms = rover.time_boot_ms
        return b"".join((
            self._pack(ap, mavlink2.MAVLink_heartbeat_message(mavlink2.MAV_TYPE_GROUND_ROVER,
                                                              mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, 1, 0, 4, 3)),
            self._pack(ap, mavlink2.MAVLink_global_position_int_message(boot_ms, round(lat * 1e7), round(lon * 1e7),
                                                                        0, 0, 0, 0, 0, 0)),
            self._pack(ap, mavlink2.MAVLink_distance_sensor_message(boot_ms, 20, 1200, 30, 0, 0, 0, 0, 0.2, 0.2,
                                                                    [0, 0, 0, 0], 0)),
            self._pack(gcs, mavlink2.MAVLink_command_long_message(1, 1, mavlink2.MAV_CMD_DO_SET_MODE, 0, 1, 0,
                                                                  0, 0, 0, 0, 0)),
            self._pack(gcs, mavlink2.MAVLink_command_long_message(1, 1, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0,
                                                                  21196, 0, 0, 0, 0, 0)),
        ))


def attack(tmp_path, signing_key):
    run = LockstepRun(FIG10, tmp_path, signing_key=signing_key)
    channel = SharedChannel(run.port)
    run.lockstep.port = channel
    run.run_until_state("patrolling", 60.0)
    run.run(10.0)
    start_s = run.rover.now_s
    attacker = Attacker(run)
    modes, states, worst_m = set(), set(), 0.0
    for _ in range(300):  # 5 volleys a second for a minute
        channel.inject(attacker.volley())
        run.run(0.2)
        modes.add(run.rover.truth.mode)
        states.add(run.state)
        pose = run.daemon.patrol.pose
        worst_m = max(worst_m, math.hypot(pose.east_m - run.rover.truth.east_m, pose.north_m - run.rover.truth.north_m))
    return run, start_s, attacker, modes, states, worst_m


def test_without_the_key_an_attacker_changes_neither_the_rover_mode_nor_what_the_daemon_believes(tmp_path):
    run, start_s, attacker, modes, states, worst_m = attack(tmp_path, KEY)
    assert modes == {"GUIDED"} and run.rover.truth.armed
    assert states <= {"patrolling"}  # never paused by a false MANUAL, never avoiding a false obstacle
    assert worst_m < 1.0  # the daemon's position is the rover's, not the attacker's 15 m off
    run.log.flush()
    rows = read_track(tmp_path / "track.csv")
    assert events(rows, "avoid_start") == [] and events(rows, "reboot") == []
    assert run.codec.input_report()["unsigned or wrongly signed"] >= attacker.frames * 3 // 5
    assert run.rover.ports[0].rejected_unsigned >= 2 * 300  # the rover refused every command
    assert len(run.port.setpoints(start_s)) > 500  # and the patrol went on
    summary = run.finish()
    assert summary["input_dropped"]["unsigned or wrongly signed"] > 0


def test_the_same_attack_on_an_unsigned_link_takes_the_rover(tmp_path):
    # What the signed test proves is only worth something if the attack works without signing.
    run, _, _, modes, states, _ = attack(tmp_path, None)
    assert "MANUAL" in modes and "paused" in states
    run.finish()


@pytest.mark.parametrize("garbage", ["random", "bitflip"])
def test_random_and_bit_flipped_frames_on_a_signed_link_are_dropped_without_an_exception(tmp_path, garbage):
    import numpy as np

    run = LockstepRun(FIG10, tmp_path, signing_key=KEY)
    channel = SharedChannel(run.port)
    run.lockstep.port = channel
    run.run_until_state("patrolling", 60.0)
    rng = np.random.default_rng(5)
    attacker = Attacker(run)
    for _ in range(100):
        if garbage == "random":
            data = rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8).tobytes()
        else:
            frame = bytearray(attacker.volley())
            for i in rng.integers(0, len(frame), 3):
                frame[i] ^= 1 << int(rng.integers(0, 8))
            data = bytes(frame)
        channel.inject(data)
        run.run(0.2)
    assert run.state == "patrolling" and run.rover.truth.mode == "GUIDED"
    run.finish()
