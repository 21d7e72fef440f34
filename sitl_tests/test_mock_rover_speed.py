"""Lockstep must be fast: a one-hour patrol in well under a minute (the slow variant measures the hour)."""

import pytest

from bench.bench_mock_lockstep import run


def test_lockstep_runs_far_faster_than_real_time():
    simulated_s, wall_s, received, xte = run(120.0)
    assert simulated_s / wall_s > 10.0  # ~150x on an idle core; generous so a busy machine still passes
    assert received > 3000 and xte.max() < 0.5


@pytest.mark.slow
@pytest.mark.parametrize("personality", ["ardupilot", "px4"])
def test_one_hour_patrol_in_well_under_a_minute(personality):
    simulated_s, wall_s, _, _ = run(3600.0, personality)
    assert simulated_s >= 3600.0 and wall_s < 45.0
