import math
import numpy as np
import pytest

from companion.metrics import (SharpestTurn, VisitCounter, coverage, coverage_region, farthest_from_pois_m,
                               path_length_m)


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


def test_what_was_fed_after_a_time_is_forgotten_as_if_it_had_never_been_fed():
    # A planned path dropped before it was driven: the planner re-seeds from where the rover is.
    t = np.arange(0.0, 30.0, 1.0)
    d = np.full(t.size, 10.0)
    d[5:8] = 0.5  # a visit from 5 to 8 s
    d[10:20] = 0.5  # and one from 10 to 20 s
    for cut_s, visits, watching in ((12.0, 2, True), (9.0, 1, False), (4.0, 0, False)):
        counter = VisitCounter([("P", 0.0, 0.0)], radius_m=2.0)
        counter.feed(t, d, np.zeros(t.size))
        counter.truncate_after(cut_s)
        fresh = VisitCounter([("P", 0.0, 0.0)], radius_m=2.0)
        kept = t <= cut_s
        fresh.feed(t[kept], d[kept], np.zeros(int(kept.sum())))
        assert (counter.visit_count(0), counter.watching(0)) == (visits, watching)
        assert (counter.starts, counter.ends) == (fresh.starts, fresh.ends)
        assert counter.idle_s(0, cut_s) == fresh.idle_s(0, cut_s)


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

def test_a_visit_ends_only_beyond_twice_the_radius():
    d = np.array([10.0, 1.0, 3.9, 1.0, 4.1, 1.0, 10.0])  # 3.9 m is still the visit, 4.1 m ends it
    counter = VisitCounter([("P", 0.0, 0.0)], radius_m=2.0)
    counter.feed(np.arange(d.size, dtype=float), d, np.zeros(d.size))
    assert counter.starts[0] == [1.0, 5.0] and counter.ends[0] == [4.0, 6.0]


def test_a_path_that_starts_on_the_poi_has_no_visit_at_the_start_and_is_idle_from_the_start():
    d = np.array([0.0, 1.0, 5.0, 8.0, 1.0, 5.0])
    for feed in ("feed", "feed_point"):
        counter = VisitCounter([("P", 0.0, 0.0)], radius_m=2.0)
        t = np.arange(d.size, dtype=float) * 10.0
        if feed == "feed":
            counter.feed(t, d, np.zeros(d.size))
        else:
            for ti, di in zip(t, d):
                counter.feed_point(ti, di, 0.0)
        (stats,) = counter.stats()
        assert stats.visits == 1 and stats.first_visit_s == 40.0
        assert counter.gaps_s(0) == [40.0]  # from the start, not from leaving the start
        assert stats.mean_gap_s == 40.0 and stats.longest_gap_s == 40.0


def test_point_by_point_and_chunked_feeds_agree_on_a_random_path():
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 2000.0, 0.5)
    e = 8.0 * np.sin(0.013 * t) + rng.normal(0, 1.0, t.size)
    n = 6.0 * np.sin(0.021 * t) + rng.normal(0, 1.0, t.size)
    pois = [("A", 0.0, 0.0), ("B", 5.0, 5.0), ("C", -8.0, 3.0)]
    chunked, pointwise = VisitCounter(pois, 2.0), VisitCounter(pois, 2.0)
    for chunk in np.array_split(np.arange(t.size), 13):
        chunked.feed(t[chunk], e[chunk], n[chunk])
    for ti, ei, ni in zip(t, e, n):
        pointwise.feed_point(ti, ei, ni)
    assert chunked.starts == pointwise.starts and chunked.ends == pointwise.ends
    assert chunked.stats() == pointwise.stats()
    assert sum(len(s) for s in chunked.starts) > 20


def test_idle_timeline_is_zero_during_visits_and_grows_between_them():
    counter = VisitCounter([("P", 0.0, 0.0)], radius_m=2.0)
    d = np.array([10.0, 10.0, 1.0, 1.0, 10.0, 10.0, 10.0])
    counter.feed(np.arange(d.size, dtype=float), d, np.zeros(d.size))
    idle = counter.idle_timeline(np.array([0.0, 1.5, 2.5, 3.5, 5.0, 6.0]))[0]
    assert idle.tolist() == [0.0, 1.5, 0.0, 0.0, 1.0, 2.0]
    assert counter.idle_s(0, 6.0) == 2.0


def test_visit_sequence_is_in_time_order():
    counter = VisitCounter([("A", 0.0, 0.0), ("B", 10.0, 0.0)], radius_m=1.0)
    e = np.array([5.0, 10.0, 5.0, 0.0, 5.0, 10.0])
    counter.feed(np.arange(e.size, dtype=float), e, np.zeros(e.size))
    assert counter.sequence() == ["B", "A", "B"]


def test_coverage_of_a_path_through_every_square_is_one_and_of_a_point_is_nearly_zero():
    pois = np.array([[0.0, 0.0], [10.0, 0.0]])
    region = coverage_region(pois)
    west, south, east, north = region.bounds
    ge, gn = np.meshgrid(np.arange(west, east, 0.25), np.arange(south, north, 0.25))
    assert coverage(ge.ravel(), gn.ravel(), pois) == pytest.approx(1.0)
    assert coverage(np.zeros(10), np.zeros(10), pois) < 0.01


def test_farthest_from_pois_and_path_length():
    e, n = np.array([0.0, 3.0, 3.0]), np.array([0.0, 0.0, 4.0])
    assert path_length_m(e, n) == 7.0
    assert farthest_from_pois_m(e, n, [(0.0, 0.0), (3.0, 0.0)]) == 4.0


def test_a_path_fed_one_float_point_at_a_time_counts_as_the_whole_array():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.05, 0.2, 2000))
    e, n = np.cumsum(rng.normal(0, 0.5, 2000)) % 14 - 7, np.cumsum(rng.normal(0, 0.3, 2000)) % 6 - 3
    pois = [("A", -5.0, 0.0), ("B", 5.0, 0.0)]
    whole, pointwise = VisitCounter(pois, 2.0), VisitCounter(pois, 2.0)
    whole.feed(t, e, n)
    for ti, ei, ni in zip(t.tolist(), e.tolist(), n.tolist()):
        pointwise.feed(ti, ei, ni)
    assert whole.visit_count(0) > 2 and whole.visit_count(1) > 2
    assert (whole.starts, whole.ends, whole.last_t_s) == (pointwise.starts, pointwise.ends, pointwise.last_t_s)
