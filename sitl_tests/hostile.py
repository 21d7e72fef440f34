"""Hostile input on the daemon's channel, in lockstep: an attacker who knows the protocol and the ids but not
the signing key, and fuzz (random bytes, truncated and bit-flipped frames).

Shared by test_daemon_hostile.py and bench/bench_robustness.py.
"""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl_tests.daemon_harness import LockstepRun

SPOOFS = ("mode_change", "disarm", "heartbeat", "position", "range", "reboot")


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
    """Frames as a ground station (to the rover) and as the autopilot itself (to the daemon): ids right,
    time_boot_ms the rover's own, contents false."""

    def __init__(self, run: LockstepRun):
        self.run = run
        self.as_autopilot = mavlink2.MAVLink(file=None, srcSystem=1, srcComponent=1)
        self.as_gcs = mavlink2.MAVLink(file=None, srcSystem=255, srcComponent=190)
        self.sent = dict.fromkeys(SPOOFS, 0)

    def frame(self, spoof: str) -> bytes:
        self.sent[spoof] += 1
        rover, ap, gcs = self.run.rover, self.as_autopilot, self.as_gcs
        boot_ms = rover.time_boot_ms
        if spoof == "mode_change":
            return mavlink2.MAVLink_command_long_message(1, 1, mavlink2.MAV_CMD_DO_SET_MODE, 0, 1, 0, 0, 0, 0, 0,
                                                         0).pack(gcs)
        if spoof == "disarm":
            return mavlink2.MAVLink_command_long_message(1, 1, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0,
                                                         0, 0, 0, 0).pack(gcs)
        if spoof == "heartbeat":  # MANUAL, disarmed
            return mavlink2.MAVLink_heartbeat_message(mavlink2.MAV_TYPE_GROUND_ROVER,
                                                      mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, 1, 0, 4, 3).pack(ap)
        if spoof == "position":  # 15 m east of the rover
            lat, lon, _ = self.run.mission.frame.to_geodetic(rover.truth.east_m + 15.0, rover.truth.north_m)
            return mavlink2.MAVLink_global_position_int_message(boot_ms, round(lat * 1e7), round(lon * 1e7), 0, 0,
                                                                0, 0, 0, 0).pack(ap)
        if spoof == "range":  # an obstacle 0.3 m ahead
            return mavlink2.MAVLink_distance_sensor_message(boot_ms, 20, 1200, 30, 0, 0, 0, 0, 0.2, 0.2,
                                                            [0, 0, 0, 0], 0).pack(ap)
        if spoof == "reboot":  # time_boot_ms = 0 on two streams, NaN yaw
            return (mavlink2.MAVLink_attitude_message(0, 0, 0, math.nan, 0, 0, 0).pack(ap) +
                    mavlink2.MAVLink_system_time_message(0, 0).pack(ap))
        raise ValueError(spoof)

    def volley(self) -> bytes:
        return b"".join(self.frame(s) for s in SPOOFS)


def fuzz_frame(rng: np.random.Generator, attacker: Attacker) -> tuple[str, bytes]:
    """One of: random bytes, a truncated frame, a bit-flipped frame (of a spoof, so it parses that far)."""
    kind = ("random", "truncated", "bitflip")[int(rng.integers(0, 3))]
    if kind == "random":
        return kind, rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8).tobytes()
    frame = bytearray(attacker.frame(SPOOFS[int(rng.integers(0, len(SPOOFS)))]))
    if kind == "truncated":
        return kind, bytes(frame[:int(rng.integers(1, len(frame)))])
    # 1 to 3 distinct bits: a bit flipped twice would leave the spoof intact
    for bit in rng.choice(len(frame) * 8, int(rng.integers(1, 4)), replace=False):
        frame[bit // 8] ^= 1 << int(bit % 8)
    return kind, bytes(frame)


def attached(mission: str, out, signing_key: bytes | None) -> tuple[LockstepRun, SharedChannel]:
    run = LockstepRun(mission, out, signing_key=signing_key)
    channel = SharedChannel(run.port)
    run.lockstep.port = channel
    return run, channel
