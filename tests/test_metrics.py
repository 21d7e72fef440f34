import numpy as np
import pytest

from companion.metrics import VisitCounter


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
