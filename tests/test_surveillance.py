"""The planner's cell switches for surveillance: cells that end on visits, cells entered from far away, POIs
re-seeds keep out of sight."""

import numpy as np
import pytest

from companion.cells import build_cells, distance_m, overdue_s
from companion.commands.compare import sample_path
from companion.metrics import VisitCounter, farthest_from_pois_m
from companion.planner import SWITCH_SEARCH_S, Planner
from helpers import five_poi_mission, two_poi_mission


def cell_spans(planner):
    """(label, start, end) of every cell the planner went through."""
    events = [e for e in planner.drain_events() if e.kind == "cell"]
    starts = [0.0] + [e.t_s for e in events]
    labels = [None] + [e.detail.split()[0] for e in events]
    return list(zip(labels, starts, starts[1:]))


def test_a_visits_cell_ends_once_both_pois_were_seen_twice_or_at_its_time():
    m = five_poi_mission("ring", schedule={"cell_end": "visits"})
    planner = Planner(m, np.random.default_rng(3))
    counter = VisitCounter([(p.name, p.east_m, p.north_m) for p in m.pois], m.visit_radius_m)
    for start in np.arange(0.0, 3600.0, 60.0):  # at 100 Hz, so that brushes the planner sees on its knots count
        rows = planner.sample(start + np.arange(0.0, 60.0, 0.01))
        counter.feed(rows["t_s"], rows["east_m"], rows["north_m"])
    index = {n: k for k, n in enumerate(counter.names)}
    cells = {f"{a.name}-{b.name}": (a.name, b.name, distance_m(a, b) * 15.0) for a, b in build_cells(m)}
    early = 0
    for label, start, end in cell_spans(planner)[1:]:
        a, b, bound_s = cells[label]
        # A visit going on as the cell begins counts for it.
        seen = [sum(s <= end + 0.02 and e >= start for s, e in
                    zip(counter.starts[index[n]], counter.ends[index[n]] + [np.inf])) for n in (a, b)]
        # Never beyond the bound of (2.8), but for the wait of a due switch for a heading the rover can follow.
        assert end - start <= bound_s + SWITCH_SEARCH_S + 1.5
        if end - start < bound_s - 1.0:
            early += 1
            assert min(seen) >= 2, (label, start, end, seen)
    assert early >= 2  # some cells do end on their visits


def test_once_the_rover_reports_where_it_is_cells_end_on_its_visits_not_the_plans():
    # One mission driven two ways: a rover on the plan ends cells on its visits, as a plan alone does; a rover
    # that reports standing far from every POI makes no visit, however often the plan passes them, so every
    # cell runs to its bound.
    m = five_poi_mission("ring", schedule={"cell_end": "visits"})
    bounds = {f"{a.name}-{b.name}": distance_m(a, b) * 15.0 for a, b in build_cells(m)}
    early = {}
    for rover in ("on the plan", "away"):
        planner = Planner(m, np.random.default_rng(3))
        for t in np.arange(0.0, 1800.0, 0.1):
            sp = planner.setpoint_at(float(t))
            planner.rover_at(float(t), *((sp.east_m, sp.north_m) if rover == "on the plan" else (100.0, 100.0)))
        early[rover] = sum(end - start < bounds[label] - 1.0 for label, start, end in cell_spans(planner)[1:])
    assert early["on the plan"] >= 2 and early["away"] == 0


def test_time_cells_are_unchanged_by_the_visit_counting():
    m = five_poi_mission("ring")
    planner = Planner(m, np.random.default_rng(3))
    sample_path(planner, 1500.0)
    spans = cell_spans(planner)[1:]
    times = {f"{a.name}-{b.name}": 15.0 * 1.5 * distance_m(a, b) for a, b in build_cells(m)}
    # A due switch may wait up to SWITCH_SEARCH_S for a heading the rover can follow.
    assert all(-1.5 < (end - start) - times[label] < SWITCH_SEARCH_S + 1.5 for label, start, end in spans[:-1])


def test_a_chain_wrapping_round_steers_home_instead_of_looping_far_out():
    m = five_poi_mission("chain")
    planner = Planner(m, np.random.default_rng(1))
    path = sample_path(planner, 2400.0)
    kinds = [e.kind for e in planner.drain_events()]
    assert "far_entry" in kinds and "home_steer" in kinds
    pois = [(p.east_m, p.north_m) for p in m.pois]
    assert farthest_from_pois_m(path.east_m, path.north_m, pois) < 3 * max(
        distance_m(a, b) for a, b in build_cells(m))


@pytest.mark.parametrize("kind", ["chain", "ring", "random", "maxent"])
@pytest.mark.parametrize("cell_end", ["time", "visits"])
def test_no_schedule_takes_the_rover_beyond_three_cell_lengths_from_the_pois(kind, cell_end):
    m = five_poi_mission(kind, schedule={"cell_end": cell_end})
    largest = max(distance_m(a, b) for a, b in build_cells(m))
    for seed in (1, 2):
        path = sample_path(Planner(m, np.random.default_rng(seed)), 1800.0)
        assert farthest_from_pois_m(path.east_m, path.north_m, [(p.east_m, p.north_m) for p in m.pois]) \
            < 3 * largest, (kind, cell_end, seed)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["chain", "ring", "random", "maxent"])
@pytest.mark.parametrize("cell_end", ["time", "visits"])
def test_no_schedule_strays_over_ten_seeds_of_two_hours(kind, cell_end):
    m = five_poi_mission(kind, schedule={"cell_end": cell_end})
    largest = max(distance_m(a, b) for a, b in build_cells(m))
    for seed in range(1, 11):
        path = sample_path(Planner(m, np.random.default_rng(seed)), 7200.0)
        counter = VisitCounter([(p.name, p.east_m, p.north_m) for p in m.pois], m.visit_radius_m)
        counter.feed(path.t_s, path.east_m, path.north_m)
        assert all(s.visits > 0 for s in counter.stats()), (kind, cell_end, seed)
        assert farthest_from_pois_m(path.east_m, path.north_m, [(p.east_m, p.north_m) for p in m.pois]) \
            < 3 * largest, (kind, cell_end, seed)



def how_cells_reach_the_poi_they_start_away_from(m, seed, duration_s):
    """(share of cells that see it, mean time from the cell's start to its first visit or the cell's end)."""
    planner = Planner(m, np.random.default_rng(seed))
    path = sample_path(planner, duration_s)
    counter = VisitCounter([(p.name, p.east_m, p.north_m) for p in m.pois], m.visit_radius_m)
    counter.feed(path.t_s, path.east_m, path.north_m)
    index = {n: k for k, n in enumerate(counter.names)}
    seen, waited_s = [], []
    for label, start, end in cell_spans(planner)[1:]:
        i = min(np.searchsorted(path.t_s, start), path.t_s.size - 1)
        far = max((m.poi(n) for n in label.split("-")),
                  key=lambda p: np.hypot(path.east_m[i] - p.east_m, path.north_m[i] - p.north_m))
        first = [s for s in counter.starts[index[far.name]] if start <= s <= end]
        seen.append(bool(first))
        waited_s.append((first[0] if first else end) - start)
    return float(np.mean(seen)), float(np.mean(waited_s))


def test_a_new_cell_steers_for_the_poi_it_starts_away_from(monkeypatch):
    m = five_poi_mission("maxent", schedule={"cell_end": "visits"})
    steered = np.mean([how_cells_reach_the_poi_they_start_away_from(m, seed, 2400.0) for seed in (1, 2)], axis=0)
    monkeypatch.setattr(Planner, "_start_seek", lambda self, east, north: None)
    drifting = np.mean([how_cells_reach_the_poi_they_start_away_from(m, seed, 2400.0) for seed in (1, 2)], axis=0)
    assert steered[0] > 0.9 and steered[0] >= drifting[0]
    assert steered[1] < 0.5 * drifting[1]  # reached in a fraction of the time the free flow takes

def densely_counted_visits(planner, m, duration_s):
    """The planner's visits, counted at 100 Hz so that brushes it sees on its knots count too."""
    counter = VisitCounter([(p.name, p.east_m, p.north_m) for p in m.pois], m.visit_radius_m)
    for start in np.arange(0.0, duration_s, 60.0):
        rows = planner.sample(start + np.arange(0.0, 60.0, 0.01))
        counter.feed(rows["t_s"], rows["east_m"], rows["north_m"])
    return counter


def visits_in_cell(counter, label, start_s, end_s):
    """Visits of each of the cell's POIs while it lasted, a visit going on as it began included."""
    index = {n: k for k, n in enumerate(counter.names)}
    return [sum(s <= end_s + 0.02 and e >= start_s for s, e in
                zip(counter.starts[index[n]], counter.ends[index[n]] + [np.inf])) for n in label.split("-")]


def test_a_new_cell_sees_both_its_pois_even_the_one_the_rover_starts_near_but_not_on(monkeypatch):
    def share_of_cells_seeing_both(seeds):
        shares = []
        for end in ("time", "visits"):
            m = five_poi_mission("maxent", schedule={"cell_end": end})
            for seed in seeds:
                planner = Planner(m, np.random.default_rng(seed))
                counter = densely_counted_visits(planner, m, 2400.0)
                shares += [min(visits_in_cell(counter, label, start, stop)) >= 1
                           for label, start, stop in cell_spans(planner)[1:]]
        return float(np.mean(shares))

    steered = share_of_cells_seeing_both((1, 2, 3))
    monkeypatch.setattr(Planner, "_seek_after", lambda self, seek: None)
    first_only = share_of_cells_seeing_both((1, 2, 3))
    assert steered > 0.98 and steered > first_only + 0.02


def test_a_poi_left_out_past_the_longest_cell_bound_ends_the_cell_and_is_brought_in():
    m = five_poi_mission("maxent", schedule={"cell_end": "visits"})
    budget_s = overdue_s(m)
    assert budget_s == pytest.approx(max(15.0 * distance_m(a, b) for a, b in build_cells(m)))
    bounds = {f"{a.name}-{b.name}": 15.0 * distance_m(a, b) for a, b in build_cells(m)}
    cut_short = brought_in = 0
    for seed in (1, 2):
        planner = Planner(m, np.random.default_rng(seed))
        counter = densely_counted_visits(planner, m, 3600.0)
        index = {n: k for k, n in enumerate(counter.names)}
        spans = cell_spans(planner)[1:]
        idle = counter.idle_timeline(np.array([stop for _, _, stop in spans]))
        for i, ((label, start, stop), (next_label, _, _)) in enumerate(zip(spans, spans[1:])):
            inside = label.split("-")
            seen = visits_in_cell(counter, label, start, stop)
            if stop - start > bounds[label] - 1.0 or min(seen) >= 2:
                continue  # ended at its time, or on its visits
            # Ended early on one visit each: only because a POI left out of it was overdue.
            overdue = [n for n in counter.names if n not in inside and idle[index[n], i] > budget_s - 1.0]
            assert min(seen) >= 1 and overdue, (seed, label, start, stop, seen)
            cut_short += 1
            brought_in += any(n in next_label.split("-") for n in overdue)
    assert cut_short >= 4 and brought_in >= 0.8 * cut_short


@pytest.mark.parametrize("cell_end", ["time", "visits"])
def test_maxent_keeps_the_cell_poi_that_has_waited_longer(cell_end):
    m = five_poi_mission("maxent", schedule={"cell_end": cell_end})
    planner = Planner(m, np.random.default_rng(1))
    counter = densely_counted_visits(planner, m, 3600.0)
    index = {n: k for k, n in enumerate(counter.names)}
    spans = cell_spans(planner)[1:]
    judged = 0
    for (label, _, stop), (next_label, _, _) in zip(spans, spans[1:]):
        # The next cell is drawn when the switch falls due, up to SWITCH_SEARCH_S before it happens: judge
        # the switches where one of the two POIs has waited longer all through that time.
        idle = counter.idle_timeline(stop + np.arange(-SWITCH_SEARCH_S - 1.0, 0.5, 0.25))
        a, b = (index[n] for n in label.split("-"))
        if np.all(idle[a] > idle[b]) or np.all(idle[b] > idle[a]):
            judged += 1
            longer = counter.names[a if idle[a, 0] > idle[b, 0] else b]
            assert longer in next_label.split("-"), (label, next_label)
    assert judged >= 6


def reseeded_every_30_s(planner, m, duration_s):
    """The planner's visits (at 100 Hz) while it is re-seeded every 30 s where it is, as an avoidance that
    moved the rover nowhere would; and the POIs it steered for as unseen past the bound."""
    counter = VisitCounter([(p.name, p.east_m, p.north_m) for p in m.pois], m.visit_radius_m)
    sought = []
    for start in np.arange(0.0, duration_s, 30.0):
        rows = planner.sample(start + np.arange(0.0, 30.0, 0.01))
        counter.feed(rows["t_s"], rows["east_m"], rows["north_m"])
        here = planner.setpoint_at(start + 30.0)
        planner.reseed(start + 30.0, here.east_m, here.north_m)
        sought += [e.detail.split()[0] for e in planner.drain_events() if e.kind == "due_seek"]
    return counter, sought


def test_a_cell_poi_unseen_past_the_bound_while_reseeded_is_steered_for(monkeypatch):
    # One cell for good, as in the obstacle worlds: re-seeds round an obstacle near A kept the flow 2-3 m off
    # A for 30 minutes (corridor, car, one rangefinder, seed 4), and nothing looked at how long A waited.
    m = two_poi_mission()
    bound_s = 15.0 * distance_m(*m.pois)
    steered, sought = [], []
    for seed in (1, 2, 3, 4):
        counter, due = reseeded_every_30_s(Planner(m, np.random.default_rng(seed)), m, 1800.0)
        steered.append(max(s.longest_gap_s for s in counter.stats()))
        sought += due
    monkeypatch.setattr(Planner, "_seek_poi_unseen_past_bound", lambda self: None)
    free = [max(s.longest_gap_s for s in reseeded_every_30_s(Planner(m, np.random.default_rng(seed)), m,
                                                             1800.0)[0].stats()) for seed in (1, 2, 3, 4)]
    assert set(sought) == {"A", "B"}
    assert max(steered) < bound_s + 60.0 < max(free), (steered, free)


def test_without_reseeds_the_flow_is_left_to_the_schedule():
    # The flow's own gaps are the schedule's to close (maxent, cell_end = "visits"): a plan never re-seeded
    # is the same path as before the rule, which the measured surveillance figures describe.
    m = two_poi_mission()
    planner = Planner(m, np.random.default_rng(1))
    sample_path(planner, 3600.0)
    assert not [e for e in planner.drain_events() if e.kind == "due_seek"]
