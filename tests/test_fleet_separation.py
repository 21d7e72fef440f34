"""Another rover as a moving obstacle: the patrol's early avoidance, the gate's separation, a silent peer
dropping out and re-joining; and the fleet run's summary and router."""

import dataclasses
import math

import numpy as np
import pytest

from companion.avoidance import STOP, Drive, Heading, closes_in
from companion.config import FleetSpec, load_mission
from companion.fleet import PeerIntent, PeerPosition, mission_digest
from companion.fleet_summary import ClosestApproach
from companion.patrol import (DistanceSensor, Heartbeat, NavStatus, Note, Patrol, PatrolConfig, Position,
                              PositionTarget, State, Tick, fleet_picture)
from companion.runtime.fleet_lockstep import Router
from companion.safety import Gate

BASE = load_mission("config/fig12-obstacles.toml")  # fence [-22, 22] x [-16, 16] shrunk by 2 m
MISSION = dataclasses.replace(BASE, fleet=FleetSpec((1, 2), separation_m=3.0, silence_s=5.0),
                              vehicle=dataclasses.replace(BASE.vehicle, system_id=1, steering="skid"))


def peer(t, e, n, system_id=2):
    return PeerPosition(t, system_id, e, n, 0.0, 0.0)


def gate_at(e=0.0, n=0.0):
    gate = Gate(MISSION.fence, MISSION.speed_m_s, arm=True, engage="switch", fleet=fleet_picture(MISSION),
                separation_m=3.0)
    gate.observe(NavStatus(0.0, True, True))
    gate.observe(Heartbeat(0.0, True, "GUIDED", True))
    gate.observe(Position(0.0, e, n, 0.0, 1.0))
    return gate


def test_closes_in_counts_only_getting_nearer_within_the_keep():
    points = np.array([[5.0, 0.0]])
    towards = np.array([[0.0, 0.0], [1.0, 0.0], [2.5, 0.0]])
    away = np.array([[3.0, 0.0], [2.0, 0.0], [1.0, 0.0]])
    past = np.array([[0.0, 4.0], [5.0, 4.0], [10.0, 4.0]])
    assert closes_in(towards, points, 3.0)
    assert not closes_in(away, points, 3.0)  # already too near, moving off: allowed
    assert not closes_in(past, points, 3.0)  # passes 4 m off
    assert not closes_in(towards, np.zeros((0, 2)), 3.0)


def test_the_gate_refuses_a_target_heading_or_drive_within_separation_of_a_live_peer():
    gate = gate_at()
    gate.observe(peer(0.0, 4.0, 0.0))
    near = PositionTarget(1.5, 0.0, 1.0, 0.0, 0.0)
    verdict = gate.check(near, 0.1)
    assert verdict.intent == STOP and "within 3 m of rover 2" in verdict.reason
    assert gate.check(Heading(0.0, 3.0), 0.1).intent == STOP  # 3 m/s: stopping distance 6 m, into the peer
    assert gate.check(Drive(2.0, 0.0), 0.1).intent == STOP
    away = PositionTarget(-1.5, 0.0, -1.0, 0.0, math.pi)
    assert gate.check(away, 0.1).intent == away
    assert gate.check(Heading(math.pi / 2, 1.0), 0.1).intent == Heading(math.pi / 2, 1.0)


def test_the_gate_lets_a_rover_already_too_near_move_away_and_forgets_a_silent_peer():
    gate = gate_at()
    gate.observe(peer(0.0, 2.0, 0.0))
    back = PositionTarget(-1.0, 0.0, 0.0, 0.0, 0.0)  # still within 3 m of the peer, but further off
    assert gate.check(back, 0.1).intent == back
    towards = PositionTarget(1.0, 0.0, 0.0, 0.0, 0.0)
    assert gate.check(towards, 0.1).intent == STOP
    gate.observe(Position(5.4, 0.0, 0.0, 0.0, 0.0))
    assert gate.check(towards, 5.5).intent == towards  # not heard for more than silence_s
    gate.observe(peer(5.6, 2.0, 0.0))
    gate.observe(Position(5.6, 0.0, 0.0, 0.0, 0.0))
    assert gate.check(towards, 5.7).intent == STOP  # heard again: back in the picture


def test_a_stranger_or_the_own_system_id_is_no_obstacle_for_the_gate():
    gate = gate_at()
    gate.observe(peer(0.0, 2.0, 0.0, system_id=9))
    gate.observe(peer(0.0, 2.0, 0.0, system_id=1))
    target = PositionTarget(1.0, 0.0, 0.0, 0.0, 0.0)
    assert gate.check(target, 0.1).intent == target


class Rover:
    """Feeds a patrol the events a skid-steer rover with a clear forward rangefinder would produce."""

    def __init__(self, patrol):
        self.p, self.t = patrol, 0.0
        self.e, self.n, self.yaw = -3.0, 1.0, 0.0

    def tick(self, *extra):
        self.t += 0.1
        out = []
        for ev in (Heartbeat(self.t, True, "GUIDED", True), NavStatus(self.t, True, True),
                   Position(self.t, self.e, self.n, self.yaw, 1.0), DistanceSensor(self.t, 0, 0, 1201, 20, 1200),
                   *extra, Tick(self.t)):
            out += self.p.handle(ev)
        return out


def patrolling():
    r = Rover(Patrol(MISSION, np.random.default_rng(1), PatrolConfig.from_mission(MISSION, False)))
    for _ in range(3):
        r.tick()
    assert r.p.state is State.PATROLLING
    return r


def test_a_peer_ahead_within_separation_and_stopping_distance_starts_the_avoidance():
    r = patrolling()
    target = r.p.target
    heading = math.atan2(target.north_m - r.n, target.east_m - r.e)
    r.yaw = heading
    far = (r.e + 9.0 * math.cos(heading), r.n + 9.0 * math.sin(heading))
    r.tick(peer(r.t, *far))
    assert r.p.state is State.PATROLLING  # 9 m ahead: not yet
    near = (r.e + 4.5 * math.cos(heading), r.n + 4.5 * math.sin(heading))
    out = r.tick(peer(r.t + 0.1, *near))
    assert r.p.state is State.AVOIDING
    assert any(isinstance(i, Note) and i.kind == "avoid_start" and "another rover" in i.detail for i in out)


def test_a_peer_behind_starts_nothing_and_a_silent_one_leaves_the_picture():
    r = patrolling()
    r.yaw = math.atan2(r.p.target.north_m - r.n, r.p.target.east_m - r.e)
    behind = (r.e - 3.5 * math.cos(r.yaw), r.n - 3.5 * math.sin(r.yaw))
    r.tick(peer(r.t, *behind))
    assert r.p.state is State.PATROLLING
    assert [p.system_id for p in r.p.fleet.peers(r.t)] == [2]
    for _ in range(60):
        r.tick()
    assert r.p.fleet.peers(r.t) == []


def test_the_patrol_picture_takes_intents_of_its_mission_only():
    r = patrolling()
    r.tick(peer(r.t, 15.0, 10.0), PeerIntent(r.t, 2, ("A", "B"), mission_digest(MISSION)))
    assert r.p.fleet.held_pois(r.t) == {"A", "B"}
    r.tick(PeerIntent(r.t + 0.1, 2, ("A", "B"), mission_digest(MISSION) ^ 1))
    assert r.p.fleet.held_pois(r.t) == {"A", "B"}  # the other mission's claim replaced nothing


def test_closest_approach_is_the_least_distance_of_any_pair():
    closest = ClosestApproach()
    closest.feed(0.0, {1: (0.0, 0.0), 2: (5.0, 0.0), 3: (0.0, 4.0)})
    closest.feed(1.0, {1: (0.0, 0.0), 2: (3.0, 0.0), 3: (0.0, 9.0)})
    assert closest.as_dict() == {"distance_m": 3.0, "t_s": 1.0, "rovers": [1, 2]}


class Port:
    def __init__(self):
        self.sent, self.pending = bytearray(), b""

    def send(self, data):
        self.sent += data

    def receive(self):
        out, self.pending = self.pending, b""
        return out


def test_the_router_joins_each_rover_and_cuts_a_radio_for_a_while():
    clock = [0.0]
    router = Router(lambda: clock[0])
    ports = {1: Port(), 2: Port()}
    ends = {sid: router.add(sid, port) for sid, port in ports.items()}
    ports[1].pending = b"telemetry-1"
    router.pump()
    assert ends[1].receive() == b"telemetry-1" and ends[2].receive() == b"telemetry-1"
    assert bytes(ports[2].sent) == b"telemetry-1"  # other vehicles' telemetry reaches the autopilot too
    router.cut_radio(2, 60.0)
    ends[1].send(b"setpoint-1")
    ports[2].pending = b"telemetry-2"
    router.pump()
    assert bytes(ports[1].sent) == b"setpoint-1" and ends[1].receive() == b""
    assert ends[2].receive() == b"telemetry-2"  # its own link goes on
    assert not router.radio_up(2)
    clock[0] = 60.0
    ports[2].pending = b"telemetry-2"
    router.pump()
    assert router.radio_up(2) and ends[1].receive() == b"telemetry-2"


@pytest.mark.parametrize("system_id", [1, 2])
def test_fleet_picture_is_the_members_view(system_id):
    mission = dataclasses.replace(MISSION, vehicle=dataclasses.replace(MISSION.vehicle, system_id=system_id))
    picture = fleet_picture(mission)
    picture.on_peer_position(peer(0.0, 1.0, 1.0, system_id=3 - system_id))
    picture.on_peer_position(peer(0.0, 1.0, 1.0, system_id=system_id))
    assert [p.system_id for p in picture.peers(0.0)] == [3 - system_id]


def test_the_daemon_refuses_and_logs_a_peer_on_another_mission_once_and_claims_nothing_before_it_patrols(tmp_path):
    from companion.adapters.ardupilot import ArduPilotCodec
    from companion.runtime.daemon import Daemon
    from companion.tracklog import TrackLog

    mission = dataclasses.replace(MISSION, vehicle=dataclasses.replace(MISSION.vehicle, log_dir=str(tmp_path)))
    codec = ArduPilotCodec.for_mission(mission)
    daemon = Daemon(mission, codec, TrackLog(tmp_path, mission), np.random.default_rng(1), prestream=False)
    other = PeerIntent(1.0, 2, ("A", "B"), mission_digest(MISSION) ^ 1)
    for t in (1.0, 2.0, 3.0):
        daemon.on_events([peer(t, 10.0, 10.0), dataclasses.replace(other, t_s=t)], t)
    assert daemon.log.summary()["events"].get("fleet_refused") == 1
    assert daemon.patrol.fleet.held_pois(3.0) == frozenset()
    announced = []
    codec.announce = lambda digest, cell: announced.append((digest, cell))
    daemon.on_tick(3.1)
    assert announced == []  # not patrolling: no claim
    daemon.log.close()
