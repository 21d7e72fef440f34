"""The mock tracks a moving target as imperfectly as the real autopilots' SITL builds do.

Measured with `chaos-patrol run` at 1 m/s, a target 1.5 s ahead at 10 Hz (/DESIGN.md, docs/simulation.md's mock
section): ArduPilot Rover SITL's car-like rover 0.15 m median, 0.6-0.8 m p95 cross-track; PX4 SIH's
Ackermann rover 0.04 m median, 0.16 m p95. bench/bench_mock_tracking.py replays those runs' own setpoints.
"""

import numpy as np
import pytest

from sitl_tests.tracking import cross_track_m, follow, planned_path, summary

MISSION = "config/fig10-five-pois.toml"
SEEDS = (1, 2, 3)
BANDS = {"ardupilot": ((0.08, 0.25), (0.4, 1.0)), "px4": ((0.0, 0.08), (0.05, 0.3))}  # (median, p95) ranges


def errors(personality, frame):
    out = []
    for seed in SEEDS:
        path = planned_path(MISSION, seed, 100.0)
        out.append(cross_track_m(follow(path, personality, frame, seed=seed), path.setpoints[:, 1:])[30:])
    return np.concatenate(out)


@pytest.mark.parametrize("personality", ["ardupilot", "px4"])
def test_ackermann_cross_track_is_that_of_the_real_sitl(personality):
    median, p95 = summary(errors(personality, "ackermann"))
    (lo_m, hi_m), (lo_p, hi_p) = BANDS[personality]
    assert lo_m <= median <= hi_m and lo_p <= p95 <= hi_p, (median, p95)
