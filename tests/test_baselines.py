import math

import numpy as np
import pytest

from companion.baselines import WaypointPlanner, shortest_tour
from companion.commands.compare import sample_path
from companion.metrics import VisitCounter
from helpers import five_poi_mission


def test_shortest_tour_of_a_square_goes_round_it():
    xy = np.array([[0, 0], [10, 10], [10, 0], [0, 10]], dtype=float)
    d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
    tour = shortest_tour(d)
    assert sum(d[a, b] for a, b in zip(tour, tour[1:] + tour[:1])) == pytest.approx(40.0)


def test_two_opt_tour_of_many_points_on_a_circle_is_the_circle():
    angles = np.random.default_rng(2).permutation(np.linspace(0, 2 * math.pi, 12, endpoint=False))
    xy = np.column_stack([np.cos(angles), np.sin(angles)]) * 10
    d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
    tour = shortest_tour(d)
    assert sorted(tour) == list(range(12))
    assert sum(d[a, b] for a, b in zip(tour, tour[1:] + tour[:1])) == pytest.approx(12 * 2 * 10 * math.sin(math.pi / 12))


@pytest.mark.parametrize("strategy", ["tour", "random", "maxent-walk"])
def test_baselines_drive_straight_at_the_mission_speed_and_visit_every_poi(strategy):
    m = five_poi_mission()
    planner = WaypointPlanner(m, strategy, np.random.default_rng(1))
    path = sample_path(planner, 900.0)
    speed = np.hypot(np.diff(path.east_m), np.diff(path.north_m)) / np.diff(path.t_s)
    assert np.median(speed) == pytest.approx(m.speed_m_s, abs=1e-6) and speed.max() <= m.speed_m_s + 1e-6
    counter = VisitCounter([(p.name, p.east_m, p.north_m) for p in m.pois], m.visit_radius_m)
    counter.feed(path.t_s, path.east_m, path.north_m)
    assert all(s.visits > 0 for s in counter.stats())
    legs = [planner.cell_by_index(i) for i in range(10)]
    assert all(leg.a != leg.b for leg in legs)
    if strategy == "tour":
        assert [leg.a.name for leg in legs[:5]] == [leg.a.name for leg in legs[5:10]]
