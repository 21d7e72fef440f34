import numpy as np
import pytest

from companion.maxent import entropy_per_s, expected_return_s, max_entropy_chain, stationary


def complete(n):
    return ~np.eye(n, dtype=bool)


def test_equal_move_times_give_the_uniform_walk_with_entropy_log_degree():
    p, eta = max_entropy_chain(complete(5), np.full((5, 5), 2.0))
    assert np.allclose(p[~np.eye(5, dtype=bool)], 0.25) and np.allclose(np.diag(p), 0.0)
    assert eta == pytest.approx(np.log(4) / 2.0)


def test_the_chain_reaches_eta_and_no_perturbed_chain_does_better():
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 30, (5, 2))
    move_s = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1]) + 1.0
    p, eta = max_entropy_chain(complete(5), move_s)
    assert entropy_per_s(p, move_s) == pytest.approx(eta, rel=1e-6)
    for _ in range(50):
        q = np.where(complete(5), p * np.exp(rng.normal(0, 0.3, p.shape)), 0.0)
        q /= q.sum(axis=1, keepdims=True)
        assert entropy_per_s(q, move_s) <= eta + 1e-9
    # short moves are favoured, none is excluded
    assert (p[complete(5)] > 0).all()
    i = 0
    assert p[i, np.argmin(np.where(complete(5)[i], move_s[i], np.inf))] == p[i].max()


def test_return_time_of_a_ring_is_its_cycle():
    ring = np.roll(np.eye(4), 1, axis=1)
    hold = np.array([10.0, 20.0, 30.0, 40.0])
    assert np.allclose(stationary(ring), 0.25)
    assert expected_return_s(ring, hold, np.array([True, True, False, False])) == pytest.approx(100.0)
