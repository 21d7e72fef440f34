import math

import numpy as np
import pytest

from companion.metrics import VisitCounter
from companion.planner import SWITCH_SEARCH_S, Planner
from helpers import five_poi_mission, two_poi_mission


def run(planner, duration_s, rate_hz=10.0):
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    out = []
    for i in range(0, t.size, 600):
        out.append(planner.sample(t[i:i + 600]))
    return {k: np.concatenate([o[k] for o in out]) for k in out[0]}


def test_rover_drives_the_path_at_the_mission_speed():
    m = two_poi_mission()
    rows = run(Planner(m, np.random.default_rng(3)), 900.0)
    speed = np.hypot(np.diff(rows["east_m"]), np.diff(rows["north_m"])) * 10.0
    assert np.median(speed) == pytest.approx(1.0, abs=0.01)
    assert speed.max() < 1.05  # never faster than asked
    assert np.mean(speed > 0.95) > 0.9  # slowing down only near stalls of the planar flow


def test_segments_alternate_in_order_with_durations_from_the_range():
    m = two_poi_mission(chaos={"segment_time_s": [20.0, 40.0]}, schedule={"cell_time_s": 5000.0})
    p = Planner(m, np.random.default_rng(5))
    first_system = p.system
    rows = run(p, 1500.0)
    changes = np.flatnonzero(rows["system"][1:] != rows["system"][:-1]) + 1
    assert len(changes) > 20
    seq = [rows["system"][0]] + [rows["system"][i] for i in changes]
    assert all(a != b for a, b in zip(seq, seq[1:]))
    assert first_system == seq[0] == "lorenz"
    durations = np.diff(rows["t_s"][changes])
    step_s = 0.5 + 0.1  # a switch waits for the end of the RK4 step (ARC_STEP_M at 1 m/s) and the next row
    trap_cut = durations < 20.0 - step_s
    # ... and, for at most SWITCH_SEARCH_S, for a point where the next system starts within 45 degrees
    assert np.all(durations[~trap_cut] <= 40.0 + SWITCH_SEARCH_S + step_s)
    assert np.median(durations[~trap_cut]) <= 40.0
    assert np.mean(trap_cut) < 0.2  # only trap escapes end a segment before its drawn time


def test_state_carries_over_at_a_system_switch_and_position_is_continuous():
    m = two_poi_mission(chaos={"segment_time_s": [20.0, 40.0]})
    rows = run(Planner(m, np.random.default_rng(6)), 600.0)
    step = np.hypot(np.diff(rows["east_m"]), np.diff(rows["north_m"]))
    assert step.max() < 0.11
    changes = np.flatnonzero(rows["system"][1:] != rows["system"][:-1])
    # zhat carries over, unless the new system would then start off more than 45 degrees from the heading
    assert np.mean(np.abs(np.diff(rows["zhat"])[changes]) < 1.0) > 0.5


def heading_turns_at_switches(mission, seed, duration_s):
    """The heading change across every system and cell switch: just before against just after."""
    p = Planner(mission, np.random.default_rng(seed))
    turns = []
    for start in np.arange(0.0, duration_s, 10.0):
        p.sample(np.arange(start, start + 10.0, 0.1))
        for ev in p.drain_events():
            if ev.kind in ("segment", "cell"):
                a, b = p.setpoint_at(ev.t_s - 1e-3), p.setpoint_at(ev.t_s + 1e-3)
                turns.append(abs(math.degrees(math.remainder(b.yaw_rad - a.yaw_rad, 2 * math.pi))))
        p.forget_before(start)
    return turns


@pytest.mark.parametrize("mission", [two_poi_mission(), five_poi_mission()], ids=["two", "five"])
def test_no_heading_jump_sharper_than_45_degrees_at_switches(mission):
    turns = [t for seed in range(1, 9) for t in heading_turns_at_switches(mission, seed, 1200.0)]
    assert len(turns) > 100
    assert max(turns) <= 45.0 + 1.0, sorted(turns)[-5:]  # 1 degree: the path's own turning within 2 ms


def test_cell_change_keeps_the_position_and_reframes_the_state():
    m = five_poi_mission()
    p = Planner(m, np.random.default_rng(7))
    rows = run(p, 800.0)
    changes = np.flatnonzero(rows["cell"][1:] != rows["cell"][:-1])
    assert len(changes) >= 2
    for i in changes:
        assert math.hypot(rows["east_m"][i + 1] - rows["east_m"][i], rows["north_m"][i + 1] - rows["north_m"][i]) < 0.11
        cell = p.cell_by_index(int(rows["cell"][i + 1]))
        assert cell.frame.to_enu(rows["xhat"][i + 1], rows["yhat"][i + 1]) == pytest.approx(
            (rows["east_m"][i + 1], rows["north_m"][i + 1]), abs=0.02)


def test_same_seed_same_path_other_seed_other_path():
    m = five_poi_mission()
    a = run(Planner(m, np.random.default_rng(1)), 300.0)
    b = run(Planner(m, np.random.default_rng(1)), 300.0)
    c = run(Planner(m, np.random.default_rng(2)), 300.0)
    assert np.array_equal(a["east_m"], b["east_m"])
    assert np.max(np.hypot(a["east_m"] - c["east_m"], a["north_m"] - c["north_m"])) > 5.0


def test_nearby_starts_diverge_as_chaos_should():
    m = two_poi_mission(chaos={"order": ["lorenz"]}, schedule={"cell_time_s": 5000.0})
    a = Planner(m, np.random.default_rng(1), start_east_m=1.0, start_north_m=2.0)
    b = Planner(m, np.random.default_rng(1), start_east_m=1.0 + 1e-6, start_north_m=2.0)
    early = [math.hypot(a.setpoint_at(t).east_m - b.setpoint_at(t).east_m,
                        a.setpoint_at(t).north_m - b.setpoint_at(t).north_m) for t in (5.0, 10.0)]
    late = max(math.hypot(a.setpoint_at(t).east_m - b.setpoint_at(t).east_m,
                          a.setpoint_at(t).north_m - b.setpoint_at(t).north_m) for t in np.arange(300, 600, 5.0))
    assert max(early) < 1e-3 and late > 3.0


def test_figure_10_visits_all_five_pois_within_one_schedule_cycle():
    m = five_poi_mission()
    for seed in range(5):
        p = Planner(m, np.random.default_rng(seed))
        cycle_s = sum(p.schedule.current.time_s if i == 0 else p.schedule.advance().time_s for i in range(5))
        p = Planner(m, np.random.default_rng(seed))
        rows = run(p, cycle_s)
        counter = VisitCounter([(q.name, q.east_m, q.north_m) for q in m.pois], m.visit_radius_m)
        counter.feed(rows["t_s"], rows["east_m"], rows["north_m"])
        assert all(s.visits > 0 for s in counter.stats()), (seed, counter.stats())


def test_setpoints_never_leave_the_shrunk_fence():
    fence = {"polygon_enu": [[-9.0, -6.0], [9.0, -6.0], [9.0, 6.0], [0.0, 3.0], [-9.0, 6.0]], "margin_m": 1.0}
    m = two_poi_mission(fence=fence, poi=[{"name": "A", "east_m": -4.0, "north_m": 0.0},
                                          {"name": "B", "east_m": 4.0, "north_m": 0.0}])
    p = Planner(m, np.random.default_rng(2))
    rows = run(p, 3600.0)
    import shapely
    inner = shapely.Polygon(fence["polygon_enu"]).buffer(-1.0)
    inside = shapely.contains_xy(inner.buffer(0.02), rows["east_m"], rows["north_m"])
    assert inside.all()
    kinds = [e.kind for e in p.drain_events()]
    assert kinds.count("fence_steer") > 10
    speed = np.hypot(np.diff(rows["east_m"]), np.diff(rows["north_m"])) * 10.0
    assert np.median(speed) == pytest.approx(1.0, abs=0.02)  # steering, not stopping at the fence


def test_reseed_restarts_from_the_rover_position_and_carries_zhat():
    m = two_poi_mission()
    p = Planner(m, np.random.default_rng(4))
    before = p.setpoint_at(30.0)
    p.setpoint_at(32.0)  # the planner has run ahead of the rover
    p.reseed(30.0, 7.5, -3.0)
    after = p.setpoint_at(30.0)
    assert (after.east_m, after.north_m) == pytest.approx((7.5, -3.0))
    assert after.zhat == pytest.approx(before.zhat)
    nxt = p.setpoint_at(30.5)
    assert math.hypot(nxt.east_m - 7.5, nxt.north_m + 3.0) == pytest.approx(0.5, abs=0.05)
    assert "reseed" in [e.kind for e in p.drain_events()]


def test_twin_equilibrium_trap_is_left():
    m = two_poi_mission(chaos={"order": ["lorenz", "chen"]})
    p = Planner(m, np.random.default_rng(1))
    p.setpoint_at(1.0)
    p.reseed(1.0, -5.0, 0.0, zhat=27.0)  # exactly on P3 = (-mu, 0, r - 1)
    rows = run_from(p, 1.0, 120.0)
    kinds = [e.kind for e in p.drain_events()]
    assert "trap" in kinds
    assert np.max(np.hypot(rows[:, 0] + 5.0, rows[:, 1])) > 3.0  # it got away from A


def test_origin_trap_is_left_although_a_zhat_jump_cannot_leave_it():
    m = two_poi_mission(chaos={"order": ["lorenz"]})
    p = Planner(m, np.random.default_rng(1))
    p.setpoint_at(1.0)
    p.reseed(1.0, 0.0, 0.0, zhat=0.0)  # exactly on P1, whose stable manifold is the zhat axis
    rows = run_from(p, 1.0, 120.0)
    assert "trap" in [e.kind for e in p.drain_events()]
    assert np.max(np.hypot(rows[:, 0], rows[:, 1])) > 3.0


def run_from(p, t0, duration_s):
    return np.array([(sp.east_m, sp.north_m) for sp in (p.setpoint_at(t) for t in np.arange(t0, t0 + duration_s, 0.1))])


def test_forced_loop_switches_system_then_adds_a_synthetic_poi():
    """Figure 13/14: something (here a re-seed every 8 s at the same spot, as an obstacle would) forces the
    orbit into a loop. The planner notices from its own path, first ends the segment early, and when the
    loop persists it brings in a synthetic POI S with the cells (A, S) and (S, B)."""
    m = two_poi_mission(schedule={"cell_time_s": 3000.0}, chaos={"segment_time_s": [1000.0, 1000.0]},
                        fence={"polygon_enu": [[-40, -40], [40, -40], [40, 40], [-40, 40]], "margin_m": 1.0})
    p = Planner(m, np.random.default_rng(2))
    events = []
    for k in range(1, 2000):
        t = 0.1 * k
        p.setpoint_at(t)
        if k % 80 == 0:
            p.reseed(t, 2.0, 3.0)
        events += [e for e in p.drain_events() if e.kind != "reseed"]
        if any(e.kind == "periodic_detour" for e in events):
            break
    kinds = [e.kind for e in events]
    assert "periodic_switch" in kinds and "periodic_detour" in kinds
    assert kinds.index("periodic_switch") < kinds.index("periodic_detour")
    cell = p.cell
    assert cell.a.name == "A" and cell.b.synthetic and cell.b.name.startswith("S-detour")
    assert max(abs(cell.b.east_m), abs(cell.b.north_m)) < 39.0
    assert p.schedule.advance().a.name == cell.b.name  # then (S, B)


def test_no_periodicity_is_reported_on_free_chaotic_motion():
    m = five_poi_mission()
    p = Planner(m, np.random.default_rng(9))
    run(p, 7200.0)
    assert not [e for e in p.drain_events() if e.kind.startswith("periodic")]


def test_a_query_before_the_kept_history_is_an_error_not_a_clamp():
    p = Planner(two_poi_mission(), np.random.default_rng(1))
    p.setpoint_at(500.0)
    p.forget_before(400.0)
    with pytest.raises(ValueError, match="before the kept history"):
        p.setpoint_at(10.0)


def test_start_on_the_zhat_axis_above_the_origin_is_a_trap_at_once():
    m = two_poi_mission(chaos={"order": ["lorenz"]})
    p = Planner(m, np.random.default_rng(1), start_east_m=0.0, start_north_m=0.0)
    p.setpoint_at(0.5)
    assert [e.kind for e in p.drain_events()][:1] == ["trap"]


def test_rover_sent_back_to_the_same_spot_by_obstacles_counts_as_a_loop():
    """The Figure 13 case when the stretches between the obstacle hits differ (more or fewer turns around
    a POI each time): three re-seeds at the same spot, each after a loop of path, are periodic motion."""
    m = two_poi_mission(schedule={"cell_time_s": 3000.0}, chaos={"segment_time_s": [1000.0, 1000.0]})
    p = Planner(m, np.random.default_rng(3))
    t, kinds = 0.0, []
    for loop_s in (31.0, 24.0, 37.0):
        t += loop_s
        p.setpoint_at(t)
        p.reseed(t, 2.0 + 0.3 * len(kinds), 3.0)  # back within a metre or so, as a real rover would be
        kinds += [e.kind for e in p.drain_events()]
    p.setpoint_at(t + SWITCH_SEARCH_S + 1.0)  # the switch comes where the next system starts on the heading
    kinds += [e.kind for e in p.drain_events()]
    assert kinds.count("reseed") == 3 and "periodic_switch" in kinds
    assert kinds[kinds.index("periodic_switch"):].count("segment") == 1


def test_reseeds_at_one_obstacle_in_quick_succession_are_not_a_loop():
    m = two_poi_mission(schedule={"cell_time_s": 3000.0}, chaos={"segment_time_s": [1000.0, 1000.0]})
    p = Planner(m, np.random.default_rng(3))
    for k in range(1, 6):  # the rover pushed back at the same wall every 3 s: no loop of path in between
        p.setpoint_at(3.0 * k)
        p.reseed(3.0 * k, 2.0, 3.0)
    assert "periodic_switch" not in [e.kind for e in p.drain_events()]


@pytest.mark.parametrize("corner", [(19.5, -13.5), (19.5, 13.5), (-19.5, 13.5), (0.0, -13.8)])
def test_a_rover_re_seeded_far_out_by_the_fence_turns_back_instead_of_sliding_along_it(corner):
    import shapely

    fence = {"polygon_enu": [[-22, -16], [22, -16], [22, 16], [-22, 16]], "margin_m": 2.0}
    m = two_poi_mission(fence=fence)
    inner = shapely.Polygon(fence["polygon_enu"]).buffer(-2.0)
    for seed in range(4):
        p = Planner(m, np.random.default_rng(seed))
        p.setpoint_at(1.0)
        p.reseed(1.0, *corner, zhat=float(np.random.default_rng(seed).uniform(0.0, 60.0)))
        rows = p.sample(np.arange(1.0, 200.0, 0.1))
        assert shapely.contains_xy(inner.buffer(0.05), rows["east_m"], rows["north_m"]).all()
        hugging = shapely.distance(inner.exterior, shapely.points(rows["east_m"], rows["north_m"])) < 0.3
        longest = max((len(run) for run in "".join("x" if h else " " for h in hugging).split()), default=0)
        assert longest < 30  # under 3 s along the fence at a time


@pytest.mark.parametrize("outside", [(0.0, 15.0), (21.0, 0.0), (21.5, -15.5)])
def test_a_rover_re_seeded_in_the_fence_margin_is_led_straight_back_inside(outside):
    # An avoidance may end in the margin, outside the shrunk fence the plan keeps to. From there no zhat keeps
    # the next step inside; steering for one would never move the plan clock on (the daemon hung).
    import signal

    import shapely

    fence = {"polygon_enu": [[-22, -16], [22, -16], [22, 16], [-22, 16]], "margin_m": 2.0}
    m = two_poi_mission(fence=fence)
    inner = shapely.Polygon(fence["polygon_enu"]).buffer(-2.0)

    def hung(*_):
        raise TimeoutError("the plan did not move on")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(20)
    try:
        for seed in range(4):
            p = Planner(m, np.random.default_rng(seed))
            p.setpoint_at(1.0)
            p.reseed(1.0, *outside)
            back_s = shapely.distance(inner, shapely.Point(outside)) / m.speed_m_s
            rows = p.sample(np.arange(1.0, 120.0, 0.1))
            inside = shapely.contains_xy(inner.buffer(0.05), rows["east_m"], rows["north_m"])
            first = int(np.argmax(inside))
            assert inside[first] and rows["t_s"][first] <= 1.0 + back_s + 1.0, f"seed {seed}"
            assert inside[first:].all(), f"seed {seed}"
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def test_a_start_on_a_poi_leaves_it_at_once_whatever_the_first_zhat():
    # Lorenz's twin equilibria spiral out slowly: started on A with zhat near z*, the path would circle A
    # within a metre for tens of seconds (seeds 1 and 6 did, for 22 s).
    m = two_poi_mission()
    for seed in range(1, 21):
        p = Planner(m, np.random.default_rng(seed), -5.0, 0.0)
        rows = run(p, 5.0)
        assert np.max(np.hypot(rows["east_m"] + 5.0, rows["north_m"])) > 1.0, f"seed {seed}"



def test_positions_ahead_are_the_setpoints_positions_and_plan_the_same_path():
    m = five_poi_mission()
    asked, plain = Planner(m, np.random.default_rng(8)), Planner(m, np.random.default_rng(8))
    for tick in range(3000):
        t = tick * 0.1
        ahead = (t + 1.5 + np.arange(0.5, 2.01, 0.5)).tolist()
        positions = asked.positions_at(ahead)
        setpoints = [plain.setpoint_at(a) for a in ahead]
        assert positions == [(sp.east_m, sp.north_m) for sp in setpoints]
        assert asked.setpoint_at(t + 1.5) == plain.setpoint_at(t + 1.5)
