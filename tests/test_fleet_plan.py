"""A fleet at plan level: the draw that reads the fleet, K planners in lockstep, the fleet's idleness."""

import numpy as np
import pytest

from companion.cells import Handover, Schedule, longest_bound_s
from companion.commands.compare import sample_path
from companion.commands.report import Path2D, evaluate_fleet
from companion.fleet import FleetPicture, PeerIntent, PeerPosition, mission_digest
from companion.fleet_plan import plan_fleet
from companion.metrics import VisitCounter, fleet_visit_stats
from companion.planner import Planner
from helpers import five_poi_mission

MAXENT_VISITS = {"cell_end": "visits"}


def counter_of(mission, t_s, east_m, north_m):
    counter = VisitCounter([(p.name, p.east_m, p.north_m) for p in mission.pois], mission.visit_radius_m)
    counter.feed(np.asarray(t_s, float), np.asarray(east_m, float), np.asarray(north_m, float))
    return counter


def test_the_draw_leans_away_from_a_held_poi_until_it_has_waited_the_longest_bound():
    m = five_poi_mission("maxent")
    bound_s = longest_bound_s(m)
    picks = {}
    for label, poi5_idle_s in (("held", 100.0), ("held but overdue", bound_s + 1.0)):
        s = Schedule(m, np.random.default_rng(5))  # starts in POI1-POI2
        idle = {"POI3": 100.0, "POI4": 100.0, "POI5": poi5_idle_s}
        picks[label] = 0
        for _ in range(300):
            s._position = 0
            cell = s.advance(Handover("POI1", idle, frozenset({"POI5"})))
            picks[label] += "POI5" in (cell.a.name, cell.b.name)
    flat = Schedule(m, np.random.default_rng(5))
    free = 0
    for _ in range(300):
        flat._position = 0
        free += "POI5" in flat.advance(Handover("POI1", {"POI3": 100.0, "POI4": 100.0, "POI5": 100.0})).label
    assert picks["held"] < 0.1 * free  # leaned away from, not excluded: the weight is exp(-HOLD_TILT)
    assert picks["held but overdue"] > 0.9 * 300  # released: drawn for its idleness as if nobody held it


def test_a_schedule_can_start_in_a_given_cell():
    m = five_poi_mission("maxent")
    s = Schedule(m, np.random.default_rng(0), first=("POI4", "POI3"))
    assert s.current.label == "POI3-POI4"
    assert "POI3" in s.advance(Handover("POI3", {})).label


def test_a_planner_whose_fleet_is_silent_plans_as_one_alone():
    m = five_poi_mission("maxent", schedule=MAXENT_VISITS)
    start = (m.pois[3].east_m, m.pois[3].north_m)
    lone = sample_path(Planner(m, np.random.default_rng(4), *start), 900.0)
    picture = FleetPicture(1, frozenset({1, 2}), m.pois, m.visit_radius_m, 5.0, mission_digest(m))
    picture.on_peer_position(PeerPosition(-10.0, 2, 100.0, 100.0, 0.0, 0.0))  # heard once, long silent
    picture.on_peer_intent(PeerIntent(-10.0, 2, ("POI3", "POI4"), mission_digest(m)))
    with_fleet = sample_path(Planner(m, np.random.default_rng(4), *start, fleet=picture), 900.0)
    assert np.array_equal(lone.east_m, with_fleet.east_m) and np.array_equal(lone.north_m, with_fleet.north_m)


def test_fleet_idleness_merges_every_rovers_visits():
    m = five_poi_mission("maxent")
    # POI1 at (-5, 0): rover a passes it at 10-20 s, rover b at 15-30 s and again at 80-90 s.
    t = np.arange(0.0, 101.0)
    far = np.full(t.size, 50.0)
    a = np.where((t >= 10) & (t < 20), -5.0, 50.0)
    b = np.where(((t >= 15) & (t < 30)) | ((t >= 80) & (t < 90)), -5.0, 50.0)
    ca, cb = counter_of(m, t, a, np.zeros_like(t)), counter_of(m, t, b, np.zeros_like(t))
    poi1 = fleet_visit_stats([ca, cb])[0]
    assert poi1.visits == 2 and poi1.first_visit_s == 10.0
    assert poi1.longest_gap_s == 50.0 and poi1.mean_gap_s == 30.0  # 0-10 s and 30-80 s; 90-100 s still open
    alone = counter_of(m, t, far, far)
    assert [s.longest_gap_s for s in fleet_visit_stats([alone])] == [s.longest_gap_s for s in alone.stats()]


def test_a_fleet_in_lockstep_spreads_out_hears_itself_and_is_reproducible():
    m = five_poi_mission("maxent", schedule=MAXENT_VISITS)
    pictures, firsts = [], []

    def make(i, picture, east_m, north_m):
        pictures.append(picture)
        planner = Planner(m, np.random.default_rng((7, i)), east_m, north_m, fleet=picture)
        firsts.append(planner.cell.label)
        return planner

    paths = plan_fleet(m, 3, make, 600.0, 10.0)
    assert [p.system_id for p in paths] == [1, 2, 3]
    for path, poi in zip(paths, m.pois):
        assert (path.east_m[0], path.north_m[0]) == pytest.approx((poi.east_m, poi.north_m), abs=1e-9)
    assert len(set(firsts)) == 3  # each started in a cell of its own
    assert [sorted(p.system_id for p in pic.peers(600.0)) for pic in pictures] == [[2, 3], [1, 3], [1, 2]]
    again = plan_fleet(m, 3, lambda i, pic, e, n: Planner(m, np.random.default_rng((7, i)), e, n, fleet=pic),
                       600.0, 10.0)
    assert all(np.array_equal(p.east_m, q.east_m) for p, q in zip(paths, again))
    result = evaluate_fleet(m, [Path2D(p.t_s, p.east_m, p.north_m) for p in paths])
    assert result["rovers"] == 3 and result["all_visited"]
    assert result["worst_idle_s"] <= min(r["worst_idle_s"] for r in result["per_rover"])
    assert result["entropy_rate_bits"] == min(r["entropy_rate_bits"] for r in result["per_rover"])


def test_spoofed_claims_delay_a_poi_by_at_most_the_longest_bound():
    # Two members that are never anywhere near claim every cell round POI4 and POI5, and keep talking.
    m = five_poi_mission("maxent", schedule=MAXENT_VISITS)
    bound_s = longest_bound_s(m)
    duration_s = 2400.0
    for seed in (1, 2):
        alone = sample_path(Planner(m, np.random.default_rng(seed)), duration_s)
        picture = FleetPicture(1, frozenset({1, 2, 3}), m.pois, m.visit_radius_m, 5.0, mission_digest(m))
        planner = Planner(m, np.random.default_rng(seed), fleet=picture)
        east, north = [], []
        for start in np.arange(0.0, duration_s, 1.0):
            for sid, cell in ((2, ("POI4", "POI5")), (3, ("POI5", "POI4"))):
                picture.on_peer_position(PeerPosition(start, sid, 500.0, 500.0, 0.0, 0.0))
                picture.on_peer_intent(PeerIntent(start, sid, cell, mission_digest(m)))
            rows = planner.sample(start + np.arange(0.0, 1.0, 0.1))
            east.append(rows["east_m"])
            north.append(rows["north_m"])
            planner.forget_before(start)
        t = np.arange(0.0, duration_s, 0.1)
        spoofed = {s.name: s.longest_gap_s for s in counter_of(m, t, np.concatenate(east),
                                                                 np.concatenate(north)).stats()}
        usual = {s.name: s.longest_gap_s for s in counter_of(m, alone.t_s, alone.east_m, alone.north_m).stats()}
        for name in ("POI4", "POI5"):
            assert spoofed[name] <= usual[name] + bound_s, (seed, name, spoofed[name], usual[name])
