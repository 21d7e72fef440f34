"""The planner's cell switches for surveillance: cells that end on visits, cells entered from far away."""

import numpy as np
import pytest

from companion.cells import build_cells, distance_m
from companion.commands.compare import sample_path
from companion.metrics import VisitCounter, farthest_from_pois_m
from companion.planner import SWITCH_SEARCH_S, Planner
from helpers import five_poi_mission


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



def share_of_cells_that_see_the_poi_they_start_away_from(m, seed, duration_s):
    planner = Planner(m, np.random.default_rng(seed))
    path = sample_path(planner, duration_s)
    counter = VisitCounter([(p.name, p.east_m, p.north_m) for p in m.pois], m.visit_radius_m)
    counter.feed(path.t_s, path.east_m, path.north_m)
    index = {n: k for k, n in enumerate(counter.names)}
    seen = []
    for label, start, end in cell_spans(planner)[1:]:
        i = min(np.searchsorted(path.t_s, start), path.t_s.size - 1)
        far = max((m.poi(n) for n in label.split("-")),
                  key=lambda p: np.hypot(path.east_m[i] - p.east_m, path.north_m[i] - p.north_m))
        seen.append(any(start <= s <= end for s in counter.starts[index[far.name]]))
    return float(np.mean(seen))


def test_a_new_cell_steers_for_the_poi_it_starts_away_from(monkeypatch):
    m = five_poi_mission("maxent", schedule={"cell_end": "visits"})
    steered = np.mean([share_of_cells_that_see_the_poi_they_start_away_from(m, seed, 2400.0) for seed in (1, 2)])
    monkeypatch.setattr(Planner, "_start_seek", lambda self, east, north: None)
    drifting = np.mean([share_of_cells_that_see_the_poi_they_start_away_from(m, seed, 2400.0) for seed in (1, 2)])
    assert steered > 0.9 and steered > drifting + 0.1
