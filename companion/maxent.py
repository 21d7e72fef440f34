"""Markov chains of maximum entropy per unit of time on a graph whose moves take time (sans-IO).

George, Jafarpour and Bullo ("Markov chains with maximum entropy for robotic surveillance", IEEE TAC 2019)
make a surveillance robot unpredictable by choosing its next location with the Markov chain of largest
entropy rate on the graph. When moves take different times, what an observer faces is the entropy per
second, -sum_i pi_i sum_j P_ij log P_ij / sum_i pi_i sum_j P_ij tau_ij. Its maximum over the chains on the
graph is eta, the root of rho(M(eta)) = 1 for M_ij = A_ij exp(-eta tau_ij), reached by

    P_ij = M_ij v_j / v_i   (v: the Perron eigenvector of M(eta))

(the Parry measure with move times; with equal times it is the maximal-entropy random walk). It spends
the time where the choice is widest: short moves are favoured, and no reachable move is ever excluded.
"""

from __future__ import annotations

import math

import numpy as np


def max_entropy_chain(allowed: np.ndarray, move_s: np.ndarray) -> tuple[np.ndarray, float]:
    """The chain of maximum entropy per second and that entropy (nats/s): `allowed` (n, n) bool, `move_s`
    (n, n) the time each move takes. The graph must be strongly connected."""
    allowed = np.asarray(allowed, dtype=bool)
    move_s = np.where(allowed, np.asarray(move_s, dtype=float), 0.0)

    def perron(eta: float) -> tuple[float, np.ndarray]:
        m = np.where(allowed, np.exp(-eta * move_s), 0.0)
        values, vectors = np.linalg.eig(m)
        k = int(np.argmax(values.real))
        return float(values[k].real), np.abs(vectors[:, k].real)

    # rho(M(eta)) falls from the largest out-degree's order at eta = 0 towards 0: bisect on log rho.
    low, high = 0.0, 1.0
    while perron(high)[0] > 1.0:
        low, high = high, 2.0 * high
    for _ in range(100):
        mid = 0.5 * (low + high)
        if perron(mid)[0] > 1.0:
            low = mid
        else:
            high = mid
    eta = 0.5 * (low + high)
    rho, v = perron(eta)
    m = np.where(allowed, np.exp(-eta * move_s), 0.0)
    p = m * v[None, :] / (rho * v[:, None])
    return p / p.sum(axis=1, keepdims=True), eta


def stationary(p: np.ndarray) -> np.ndarray:
    values, vectors = np.linalg.eig(np.asarray(p, dtype=float).T)
    pi = np.abs(vectors[:, int(np.argmin(np.abs(values - 1.0)))].real)
    return pi / pi.sum()


def entropy_per_s(p: np.ndarray, move_s: np.ndarray) -> float:
    """The entropy per second (nats/s) of chain p with move times move_s."""
    pi = stationary(p)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = -np.nansum(np.where(p > 0, p * np.log(p), 0.0), axis=1)
    return float(pi @ h / (pi @ np.sum(p * np.where(p > 0, move_s, 0.0), axis=1)))


def expected_return_s(p: np.ndarray, hold_s: np.ndarray, member: np.ndarray) -> float:
    """Semi-Markov chain over states held hold_s each: the mean time from one entry into the set `member`
    (bool per state) to the next, counting a run of member states as one stay."""
    pi = stationary(p)
    member = np.asarray(member, dtype=bool)
    entries = float(pi[~member] @ p[np.ix_(~member, member)].sum(axis=1))  # per step
    if entries <= 0.0:
        return math.inf if not member.all() else 0.0
    return float(pi @ hold_s) / entries
