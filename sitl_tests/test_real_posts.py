"""The posts course on real ArduPilot SITL, car and skid, with one forward rangefinder and with a 360 degree
lidar, beside its mock twin (the same mission in `chaos-patrol sim`): what the patrol does among posts that
only the range sensors show. The figures of both are printed side by side (`pytest -s`); the ten-minute
targets are bench/bench_real_posts.py's.
"""

from __future__ import annotations

import pytest

from sitl_tests import twins
from sitl_tests.courses import CONTACT_M

pytestmark = pytest.mark.real_sitl

DURATION_S = 90.0
# SITL's 360 degree lidar (rplidara2, as proximity sectors) comes with Rover's own avoidance switched off
# (real_sitl.LIDAR_360), as the autopilot checklist asks.
SCENARIOS = [pytest.param(twins.Scenario("posts", frame, sensors), id=f"{frame}-{sensors}")
             for frame in ("ackermann", "skid") for sensors in ("rangefinder", "proximity")]


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_the_posts_course(start_sitl, tmp_path, scenario):
    real = twins.run_real(scenario, 1, DURATION_S, tmp_path / "real", start=start_sitl)
    twin = twins.run_twin(scenario, 1, DURATION_S, tmp_path / "mock")
    print(f"\n{twins.table([(scenario, real, twin)])}")
    for problem in twins.disagreements(real, twin):
        print(f"mock twin disagrees: {problem}")
    # The post between A and B is met at once: the patrol goes round it and on, without standing. (How often
    # each POI is watched takes longer than this to judge: bench/bench_real_posts.py, ten minutes a seed.)
    assert real.distance_m > 0.3 * DURATION_S, f"drove {real.distance_m:.0f} m"
    assert real.longest_stall_s < 60.0, f"stood {real.longest_stall_s:.0f} s"
    assert real.share_avoiding < 0.75, f"avoiding {real.share_avoiding:.0%}"
    if scenario.sensors == "proximity":  # a view all round sees the posts beside the body too
        assert real.closest_edge_m >= CONTACT_M, f"passed {real.closest_edge_m:.2f} m from a post's edge"
