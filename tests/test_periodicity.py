import math

import numpy as np

from companion.periodicity import PeriodicityDetector


def feed_path(detector, points, dt_s=0.1, t0_s=0.0):
    hits = []
    for i, (e, n) in enumerate(points):
        found = detector.feed(t0_s + i * dt_s, e, n)
        if found:
            hits.append((i, found))
    return hits


def circle(radius_m, laps, step_m=0.1, center=(0.0, 0.0)):
    n = int(2 * math.pi * radius_m * laps / step_m)
    a = np.arange(n) * step_m / radius_m
    return np.column_stack([center[0] + radius_m * np.cos(a), center[1] + radius_m * np.sin(a)])


def test_a_loop_driven_again_is_detected_with_its_length():
    hits = feed_path(PeriodicityDetector(tolerance_m=0.3), circle(4.0, 3))
    assert hits
    period = hits[0][1]
    assert abs(period - 2 * math.pi * 4.0) < 1.0
    # detected during the second lap, not before one whole period was retraced
    assert 2 * math.pi * 4.0 / 0.1 < hits[0][0] < 2 * 2 * math.pi * 4.0 / 0.1


def test_a_spiral_that_comes_close_to_itself_is_not_periodic():
    n = 6000
    a = np.arange(n) * 0.02
    r = 3.0 + 0.02 * a  # grows 0.126 m per lap: near, never retraced
    hits = feed_path(PeriodicityDetector(tolerance_m=0.1), np.column_stack([r * np.cos(a), r * np.sin(a)]))
    assert not hits


def test_truncating_forgets_the_path_that_was_never_driven():
    lap = circle(4.0, 1.0)
    later_s = len(lap) * 0.1
    d = PeriodicityDetector(tolerance_m=0.3)
    feed_path(d, lap)
    d.truncate_after(0.0)  # a re-seed at the start: the lap was planned, never driven
    # Driving the circle now is its first time round: there is no whole lap yet to have retraced.
    assert not feed_path(d, circle(4.0, 1.2), t0_s=later_s)
    # Without the truncation the same drive retraces the planned lap.
    kept = PeriodicityDetector(tolerance_m=0.3)
    feed_path(kept, lap)
    assert feed_path(kept, circle(4.0, 1.2), t0_s=later_s)


def test_stopping_in_place_is_not_a_loop():
    d = PeriodicityDetector(tolerance_m=0.3)
    assert not feed_path(d, [(1.0, 1.0)] * 5000)
