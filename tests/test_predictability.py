import math

import numpy as np
import pytest

from companion.baselines import WaypointPlanner
from companion.commands.compare import sample_path
from companion.planner import Planner
from companion.predictability import (block_entropy_bits, entropy_rate_bits, forecast_errors,
                                      lyapunov_exponent_per_s, return_time_entropy_bits)
from helpers import five_poi_mission, two_poi_mission

LORENZ_EXPONENT = 0.906  # per unit of model time, sigma = 10, r = 28, b = 8/3 (Sprott)


def test_a_fixed_tour_has_no_entropy():
    tour = ["A", "B", "C", "D"] * 100
    assert block_entropy_bits(tour, 1) == pytest.approx(2.0)
    assert entropy_rate_bits(tour) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("n", [3, 5, 8])
def test_uniform_choice_among_the_others_has_entropy_rate_log2_n_minus_1(n):
    rng = np.random.default_rng(n)
    seq = [0]
    for _ in range(20000):
        seq.append(int(rng.choice([j for j in range(n) if j != seq[-1]])))
    assert entropy_rate_bits(seq) == pytest.approx(math.log2(n - 1), abs=0.03)


def test_return_time_entropy_is_zero_for_a_clockwork_and_grows_with_spread():
    assert return_time_entropy_bits(list(np.arange(0.0, 1000.0, 60.0))) == 0.0
    rng = np.random.default_rng(1)
    assert return_time_entropy_bits(list(np.cumsum(rng.uniform(20.0, 180.0, 200)))) > 3.0


def test_the_observer_forecasts_a_fixed_tour_almost_exactly():
    m = five_poi_mission()
    path = sample_path(WaypointPlanner(m, "tour", np.random.default_rng(0)), 1800.0)
    for h, (err, no_skill) in forecast_errors(path.t_s, path.east_m, path.north_m).items():
        assert err / no_skill < 0.05, h


def test_the_observer_cannot_forecast_a_random_walk_30_s_ahead():
    m = five_poi_mission()
    path = sample_path(WaypointPlanner(m, "random", np.random.default_rng(0)), 1800.0)
    err, no_skill = forecast_errors(path.t_s, path.east_m, path.north_m, (30.0,))[30.0]
    assert err / no_skill > 0.8


def test_lorenz_exponent_is_recovered_from_a_planned_path():
    """Arc-length time runs the Lorenz flow at d tau / dt, so the path's exponent in 1/s is Lorenz's per unit of
    model time times the mean of d tau / dt along the path."""
    m = two_poi_mission(schedule={"cell_time_s": 1e6}, chaos={"order": ["lorenz"]})
    planner = Planner(m, np.random.default_rng(0))
    times = np.arange(0.0, 3600.0, 0.1)
    rows = [planner.sample(times[(times >= s) & (times < s + 60.0)]) for s in np.arange(0.0, 3600.0, 60.0)]
    t = np.concatenate([r["t_s"] for r in rows])
    tau = np.concatenate([r["tau"] for r in rows])
    expected = LORENZ_EXPONENT * (tau[-1] - tau[0]) / (t[-1] - t[0])
    got = lyapunov_exponent_per_s(t, np.concatenate([r["east_m"] for r in rows]),
                                  np.concatenate([r["north_m"] for r in rows]))
    assert 0.7 * expected < got < 1.5 * expected
