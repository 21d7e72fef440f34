"""How hard a path is to predict, measured from the path alone (sans-IO): the visit sequence's entropy
rate, each POI's return-time entropy, a nearest-neighbour observer's forecast error, and the largest
Lyapunov exponent (Rosenstein et al. 1993).

Entropy rate: from block entropies H_k of the visit sequence, h = H_2 - H_1, the uncertainty of the next POI
for an observer that knows which POI was visited last (an upper bound of the true rate, which conditions on
the whole past; longer blocks need far more visits than a few hours hold). A fixed tour has 0; a walk that
picks the next POI uniformly among the n - 1 others has log2(n - 1).

Forecast: an observer that has seen the whole past path (resampled at 1 s, embedded as the position now,
2 s and 4 s ago) finds the past moment most like the present and predicts that the path moves on as it did
then; its mean error over `horizon_s`, against that of always guessing the mean past position (no skill).
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
from scipy.spatial import cKDTree

FORECAST_HORIZONS_S = (5.0, 10.0, 30.0, 60.0)
FORECAST_STEP_S = 1.0
FORECAST_DELAYS_S = (0.0, 2.0, 4.0)
FORECAST_EVERY_S = 5.0  # one forecast every this many seconds
FORECAST_WARMUP_S = 300.0  # the observer first watches this long
RETURN_TIME_BIN_S = 10.0


def block_entropy_bits(sequence: list, k: int) -> float:
    """Plug-in Shannon entropy of the length-k blocks of `sequence`, in bits."""
    if len(sequence) < k or k == 0:
        return 0.0
    counts = np.array(list(Counter(tuple(sequence[i:i + k]) for i in range(len(sequence) - k + 1)).values()))
    p = counts / counts.sum()
    return float(-(p * np.log2(p)).sum())


def entropy_rate_bits(sequence: list) -> float:
    return max(0.0, block_entropy_bits(sequence, 2) - block_entropy_bits(sequence, 1))


def return_time_entropy_bits(visit_starts_s: list[float], bin_s: float = RETURN_TIME_BIN_S) -> float:
    """Entropy of a POI's return times (start to start), binned at `bin_s`: how well an observer that knows
    when the POI was last visited can time the next visit."""
    returns = np.diff(np.asarray(visit_starts_s, dtype=float))
    if returns.size == 0:
        return 0.0
    _, counts = np.unique(np.floor(returns / bin_s), return_counts=True)
    p = counts / counts.sum()
    return float(-(p * np.log2(p)).sum())


def resample(t_s: np.ndarray, east_m: np.ndarray, north_m: np.ndarray, step_s: float):
    grid = np.arange(t_s[0], t_s[-1] + 1e-9, step_s)
    return grid, np.interp(grid, t_s, east_m), np.interp(grid, t_s, north_m)


def forecast_errors(t_s: np.ndarray, east_m: np.ndarray, north_m: np.ndarray,
                    horizons_s: tuple[float, ...] = FORECAST_HORIZONS_S) -> dict[float, tuple[float, float]]:
    """For each horizon: (mean error of the nearest-neighbour observer in m, mean error of no skill in m)."""
    _, e, n = resample(np.asarray(t_s, float), np.asarray(east_m, float), np.asarray(north_m, float),
                       FORECAST_STEP_S)
    lags = [int(round(d / FORECAST_STEP_S)) for d in FORECAST_DELAYS_S]
    first = max(lags)
    states = np.column_stack([np.roll(a, lag)[first:] for lag in lags for a in (e, n)])  # row i: time first + i
    pos = np.column_stack([e, n])[first:]
    mean_past = np.cumsum(pos, axis=0) / np.arange(1, len(pos) + 1)[:, None]
    out = {}
    every = int(round(FORECAST_EVERY_S / FORECAST_STEP_S))
    start = int(round(FORECAST_WARMUP_S / FORECAST_STEP_S))
    steps = {h: int(round(h / FORECAST_STEP_S)) for h in horizons_s}
    errors = {h: [] for h in horizons_s}
    baseline = {h: [] for h in horizons_s}
    for i in range(start, len(pos) - max(steps.values()), every):
        d2 = np.sum((states[:i] - states[i]) ** 2, axis=1)
        for h, s in steps.items():
            if i - s < 1:
                continue
            j = int(np.argmin(d2[:i - s]))  # a past moment whose outcome s steps later is already seen
            guess = pos[i] + pos[j + s] - pos[j]
            errors[h].append(math.dist(guess, pos[i + s]))
            baseline[h].append(math.dist(mean_past[i], pos[i + s]))
    for h in horizons_s:
        out[h] = (float(np.mean(errors[h])) if errors[h] else math.nan,
                  float(np.mean(baseline[h])) if baseline[h] else math.nan)
    return out


def lyapunov_exponent_per_s(t_s: np.ndarray, east_m: np.ndarray, north_m: np.ndarray, step_s: float = 0.5,
                            delay_s: float = 2.0, dims: int = 3, exclude_s: float = 60.0,
                            fit_s: tuple[float, float] = (10.0, 60.0)) -> float:
    """The largest Lyapunov exponent of the path in 1/s, Rosenstein's method: every point's nearest neighbour
    in a delay embedding (at least `exclude_s` apart in time), the mean log of their distance as both move
    on, and its slope over `fit_s`."""
    _, e, n = resample(np.asarray(t_s, float), np.asarray(east_m, float), np.asarray(north_m, float), step_s)
    lag = int(round(delay_s / step_s))
    span = (dims - 1) * lag
    emb = np.column_stack([a[span - d * lag:len(a) - d * lag] for d in range(dims) for a in (e, n)])
    horizon = int(round(fit_s[1] / step_s))
    usable = len(emb) - horizon
    if usable < 10:
        return math.nan
    tree = cKDTree(emb)
    exclude = int(round(exclude_s / step_s))
    dist, idx = tree.query(emb[:usable], k=min(64, len(emb)))
    pairs = []
    for i in range(usable):
        for d, j in zip(dist[i], idx[i]):
            if abs(j - i) > exclude and j < usable and d > 0:
                pairs.append((i, j))
                break
    if len(pairs) < 10:
        return math.nan
    a = np.array([p[0] for p in pairs])
    b = np.array([p[1] for p in pairs])
    steps = np.arange(horizon + 1)
    curve = np.array([np.mean(np.log(np.linalg.norm(emb[a + s] - emb[b + s], axis=1) + 1e-12)) for s in steps])
    lo = int(round(fit_s[0] / step_s))
    slope = np.polyfit(steps[lo:] * step_s, curve[lo:], 1)[0]
    return float(slope)
