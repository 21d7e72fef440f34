"""Soak in lockstep on the Figure 10 mission with obstacles: memory flat, log bounded, no drift, no contact.

Four simulated hours as a slow test; four two-minute "hours" in the default suite. Two minutes are too short
to judge the plan rate by: a rover following a wall (nine avoidances in 50 s, re-seeds often finding no path
clear of it) holds the plan clock for half of one. The short soak judges it over its whole run, the long one
hour by hour.
"""

import pytest

from sitl_tests.soak import soak

LOG_MAX_BYTES_SHORT, LOG_MAX_BYTES_LONG = 40_000, 2_000_000
KEEP = 2  # rotated files beside track.csv (soak's TrackLog)


def check(result, log_max_bytes, hourly=True):
    hours = result.hours
    assert all(h.contacts == 0 for h in hours)
    # Memory flat: live blocks within 5 % of the first hour's, and a traced stretch leaves little behind.
    assert max(h.blocks for h in hours) <= 1.05 * hours[0].blocks
    assert result.retained_bytes < 1_500_000
    # The log is bounded by its rotation: track.csv and KEEP rotated files.
    bound = (KEEP + 1) * (log_max_bytes + 1000)  # a file rotates at the row that takes it past the size
    assert all(h.log_bytes <= bound for h in hours)
    assert hours[0].log_bytes * len(hours) > bound  # without rotation the run would have outgrown it
    # No drift: the daemon needs no more time per hour late in the run than early on, and the plan clock
    # keeps pace with simulated time (it slows only while the rover is held or turning around obstacles).
    if hourly:
        assert hours[-1].cpu_s <= 1.5 * min(h.cpu_s for h in hours[:2])
        assert all(h.plan_rate > 0.6 for h in hours)
        assert hours[-1].plan_rate >= 0.75 * hours[0].plan_rate
    else:
        assert sum(h.plan_rate for h in hours) / len(hours) > 0.6


def test_soak_short(tmp_path):
    # Two-minute windows cost 2-4 s of CPU each, which a busy neighbour moves by half: their CPU time says
    # nothing about drift, nor does the plan rate of one (the module's note), so only the long soak compares
    # them hour by hour (the memory and log checks stand here too).
    check(soak(tmp_path, hours=4, hour_s=120.0, log_max_bytes=LOG_MAX_BYTES_SHORT, trace_s=15.0),
          LOG_MAX_BYTES_SHORT, hourly=False)


@pytest.mark.slow
def test_soak_four_simulated_hours(tmp_path):
    check(soak(tmp_path, hours=4, hour_s=3600.0, log_max_bytes=LOG_MAX_BYTES_LONG, trace_s=120.0),
          LOG_MAX_BYTES_LONG)
