"""Two rovers of a fleet on Figure 10 in lockstep, each with its own daemon and system id, through the
in-process router: they keep separation_m, both patrol, and one whose radio is cut for 60 s keeps its own
link and every safety property while the other carries on alone; both re-join when it comes back."""

import math

import pytest

import sitl_tests.mock_rover as mock
from companion.commands.sim import _fleet_of
from companion.commands.sim_fleet import FleetRun
from companion.config import load_mission
from companion.patrol import State

FIG10 = "config/fig10-five-pois.toml"
MOVING = (State.PATROLLING, State.AVOIDING)
CUT_S = 60.0


def distance(positions):
    (a, b) = positions.values()
    return math.hypot(a[0] - b[0], a[1] - b[1])


@pytest.fixture
def fleet_run(tmp_path):
    mission = load_mission(FIG10)
    run = FleetRun(mock, mission, _fleet_of(mission, 2), 2, "ardupilot", 3, tmp_path)
    yield run
    for log in run.logs:
        log.close()


def step(run, seconds, each):
    for _ in range(int(round(seconds / 0.2))):
        run.lockstep.run_for(0.2)
        each()


def test_two_rovers_keep_separation_patrol_and_carry_on_through_a_cut_radio(fleet_run):
    run = fleet_run
    one, two = (m.daemon for m in run.lockstep.members)
    silence_s = run.fleet.silence_s
    connected_min = [math.inf]
    travelled = {1: 0.0, 2: 0.0}
    last = run.positions()

    def watch_connected():
        connected_min[0] = min(connected_min[0], distance(run.positions()))

    def watch_travel():
        nonlocal last
        now = run.positions()
        for sid in travelled:
            travelled[sid] += math.hypot(now[sid][0] - last[sid][0], now[sid][1] - last[sid][1])
        last = now

    step(run, 60.0, lambda: (watch_connected(), watch_travel()))
    assert one.patrol.state in MOVING and two.patrol.state in MOVING
    assert [p.system_id for p in one.patrol.fleet.peers(run.now_s())] == [2]
    assert [p.system_id for p in two.patrol.fleet.peers(run.now_s())] == [1]
    # Each hears the other's announced cell: the POIs of the cell the other patrols.
    assert one.patrol.fleet.held_pois(run.now_s()) == set(two.patrol.cell)
    assert two.patrol.fleet.held_pois(run.now_s()) == set(one.patrol.cell)

    run.router.cut_radio(2, CUT_S)
    cut_at = run.now_s()
    before = dict(travelled)
    states = {1: set(), 2: set()}

    def watch_cut():
        watch_travel()
        for sid, daemon in ((1, one), (2, two)):
            states[sid].add(daemon.patrol.state)
        if run.now_s() - cut_at > silence_s + 0.5:
            # Neither hears the other: each carries on alone, the other out of its picture.
            assert one.patrol.fleet.peers(run.now_s()) == [] and two.patrol.fleet.peers(run.now_s()) == []

    step(run, CUT_S, watch_cut)
    # The silenced rover kept its own link: never a link loss, never a pilot latch, still patrolling.
    for sid, daemon in ((1, one), (2, two)):
        assert State.LINK_LOST not in states[sid] and not daemon.gate.latch.latched, sid
        assert travelled[sid] - before[sid] > 0.4 * CUT_S * run.mission.speed_m_s, sid
    step(run, 20.0, lambda: (watch_connected(), watch_travel()))
    assert [p.system_id for p in one.patrol.fleet.peers(run.now_s())] == [2]
    assert [p.system_id for p in two.patrol.fleet.peers(run.now_s())] == [1]

    assert connected_min[0] >= run.fleet.separation_m
    assert all(r.kinematics.contacts == 0 for r in run.rovers)
    assert all(r.truth.mode == "GUIDED" and r.truth.armed for r in run.rovers)
    visited = [sum(counter.visit_count(k) for k in range(len(counter.names))) for counter in run.visits]
    assert all(v >= 1 for v in visited), visited
    codes = run.stop()
    assert codes == [0, 0]


def test_the_same_seed_gives_the_same_tracks(tmp_path):
    mission = load_mission(FIG10)
    tracks = []
    for name in ("first", "second"):
        out = tmp_path / name
        run = FleetRun(mock, mission, _fleet_of(mission, 2), 2, "ardupilot", 5, out)
        run.lockstep.run_for(40.0)
        for log in run.logs:
            log.close()
        tracks.append([(out / f"rover-{sid}" / "track.csv").read_bytes() for sid in run.ids])
    assert tracks[0] == tracks[1] and tracks[0][0] != tracks[0][1]
