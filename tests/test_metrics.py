import math
import numpy as np
import pytest

from companion.metrics import SharpestTurn, VisitCounter


def test_visits_count_entries_with_hysteresis_and_longest_gap():
    t = np.arange(0.0, 100.0, 1.0)
    # distance to the POI: far, in (t=10..14), wobble on the circle edge (t=15..19), far, in again at 60
    d = np.full(t.size, 10.0)
    d[10:15] = 0.5
    d[15:20] = [2.1, 1.9, 2.2, 1.8, 2.3]  # between radius 2 and 3: still the same visit
    d[60:65] = 1.0
    counter = VisitCounter([("P", 0.0, 0.0)], radius_m=2.0)
    for chunk in np.array_split(np.arange(t.size), 7):  # chunking must not matter
        counter.feed(t[chunk], d[chunk], np.zeros(chunk.size))
    (stats,) = counter.stats()
    assert stats.visits == 2
    assert stats.first_visit_s == 10.0
    assert stats.longest_gap_s == pytest.approx(60.0 - 20.0)


def test_never_visited_poi_has_the_whole_run_as_gap():
    counter = VisitCounter([("P", 100.0, 0.0)], radius_m=2.0)
    counter.feed(np.arange(0.0, 50.0), np.zeros(50), np.zeros(50))
    (stats,) = counter.stats()
    assert stats.visits == 0 and stats.first_visit_s is None and stats.longest_gap_s == 49.0


def test_sharpest_turn_per_metre_of_a_circle_and_of_a_corner():
    t = np.arange(0.0, 60.0, 0.1)
    circle = SharpestTurn()
    circle.feed(t, 2.0 * np.cos(t / 2.0), 2.0 * np.sin(t / 2.0))  # radius 2 m at 1 m/s
    assert circle.deg_per_m == pytest.approx(math.degrees(1 / 2.0), rel=0.02)
    corner = SharpestTurn()
    x = np.concatenate([np.arange(0.0, 5.0, 0.1), np.full(50, 5.0)])
    y = np.concatenate([np.zeros(50), np.arange(0.0, 5.0, 0.1)])
    corner.feed(np.arange(100) * 0.1, x, y)
    assert corner.deg_per_m > 400.0 and corner.at_t_s == pytest.approx(5.0, abs=0.15)
    creeping = SharpestTurn()
    creeping.feed(t, 1e-3 * np.cos(7 * t), 1e-3 * np.sin(7 * t))  # jitter below the step: not a turn
    assert creeping.deg_per_m == 0.0
