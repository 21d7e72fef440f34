"""An attacker on the daemon's channel, in lockstep: what signing stops, and what it stops nothing without.

The attacker knows the protocol and the ids but not the key: it sends the rover a ground station's mode
change and disarm, and sends the daemon heartbeats, positions and ranges that carry the autopilot's own
system and component ids and its running time_boot_ms.
"""

import hashlib
import math

import numpy as np
import pytest

from sitl_tests.daemon_harness import events, read_track
from sitl_tests.hostile import Attacker, attached, fuzz_frame

FIG10 = "config/fig10-five-pois.toml"  # no obstacles: any avoidance is the attacker's
KEY = hashlib.sha256(b"fig10 link").digest()


def attack(tmp_path, signing_key):
    run, channel = attached(FIG10, tmp_path, signing_key)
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
    # Every frame was refused: by the daemon (two for a reboot spoof), and the commands by the rover too.
    assert run.codec.input_report()["unsigned or wrongly signed"] == sum(attacker.sent.values()) + 300
    # ... and nothing else: the daemon's own frames all reach the rover in the order they were signed.
    assert run.rover.ports[0].rejected_unsigned == sum(attacker.sent.values()) + 300
    assert len(run.port.setpoints(start_s)) > 500  # and the patrol went on
    summary = run.finish()
    assert summary["input_dropped"]["unsigned or wrongly signed"] > 0


def test_the_same_attack_on_an_unsigned_link_takes_the_rover(tmp_path):
    # What the signed test proves is only worth something if the attack works without signing.
    run, _, _, modes, states, _ = attack(tmp_path, None)
    assert "MANUAL" in modes and "paused" in states
    run.finish()


@pytest.mark.parametrize("signing_key", [None, KEY], ids=["unsigned", "signed"])
def test_random_truncated_and_bit_flipped_frames_are_dropped_without_an_exception(tmp_path, signing_key):
    run, channel = attached(FIG10, tmp_path, signing_key)
    run.run_until_state("patrolling", 60.0)
    rng = np.random.default_rng(5)
    attacker = Attacker(run)
    states = set()
    for _ in range(200):
        channel.inject(fuzz_frame(rng, attacker)[1])
        run.run(0.1)
        states.add(run.state)
    # Not even for a moment link_lost: a damaged frame costs no genuine HEARTBEAT after it.
    assert states == {"patrolling"} and run.rover.truth.mode == "GUIDED"
    run.finish()
