"""Where the rover has looked lately: the ground a rover that sees only through narrow beams may drive on.

A rangefinder's beam is a few degrees wide and proves free only the thin cone it looks along, while the body
is more than half a metre wide: a wall end beside the path, 30 degrees off the nose, is never in the beam
until the body touches it. So a rover that sees only by rangefinders keeps to ground some beam has looked
across within `memory_s`: a raster of CELL_M cells holding when each was last seen free (swept by a beam
short of its return, or out to its maximum range, or under the body itself), asked before driving whether
the body's disc along the next metres lies on seen ground. Rovers with a view all round (proximity sectors,
OBSTACLE_DISTANCE) see their flanks and need none of this.

A return makes the ground about it unseen again (a wall that closes in over ground seen free before).

The raster is a window WINDOW_M across that moves with the rover; what falls off its edge is forgotten.
Sans-IO: times come in as t_s, poses as (east_m, north_m, yaw_rad) in ENU.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from companion.obstacles import Beams

CELL_M = 0.1
WINDOW_M = 64.0
RECENTRE_M = 16.0  # the window moves once the rover comes this close to its edge
HIT_MARGIN_M = 0.2  # a beam proves the ground free only this far short of its return ...
PAINT_REACH_M = 8.0  # ... and no further than this (the patrol asks about the next few metres)
APPROACH_TOLERANCE_M = 0.02  # ground counts only if the body's disc comes this much closer to it than it is


class SeenGround:
    def __init__(self, memory_s: float):
        self.memory_s = memory_s
        n = int(round(WINDOW_M / CELL_M))
        self._seen_t = np.full((n, n), -np.inf)  # [east index, north index] -> when last seen free
        self._corner: tuple[float, float] | None = None  # ENU of the window's south-west corner

    def paint(self, beams: Beams, east_m: float, north_m: float, yaw_rad: float) -> None:
        """Mark what one range message shows free from this pose (the ground about a return is no longer
        free, whatever an earlier look showed)."""
        self._follow(east_m, north_m)
        known = ~np.isnan(beams.distance_m)
        for centre, half, distance, hit in zip(beams.centre_rad[known], beams.half_width_rad[known],
                                               beams.distance_m[known], beams.hit[known]):
            bearing, half, distance = yaw_rad - float(centre), float(half), float(distance)
            reach = distance - HIT_MARGIN_M if hit else distance
            if reach > 0:
                self._paint_cone(self._seen_t, beams.t_s, east_m, north_m, bearing, half, 0.0, reach)
            if hit:
                self._paint_cone(self._seen_t, -np.inf, east_m, north_m, bearing, half, reach + CELL_M,
                                 distance + HIT_MARGIN_M)

    def seen(self, t_s: float, points: np.ndarray) -> np.ndarray:
        """Which points (N x 2) lie on ground seen free within memory_s."""
        if self._corner is None:
            return np.zeros(len(points), dtype=bool)
        return t_s - self._at(self._seen_t, points) <= self.memory_s

    def shown(self, t_s: float, spot: np.ndarray) -> bool:
        """Whether one spot (east, north) lies on ground seen free within memory_s: what a look asks after."""
        return bool(self.seen(t_s, spot[None, :])[0])

    def occupy(self, t_s: float, east_m: float, north_m: float, radius_m: float) -> None:
        """The body stands here: the ground under it is free."""
        self._follow(east_m, north_m)
        # The disc about the centre of the body's cell: offsets a cell apart from an arbitrary point, floored
        # one by one, can skip a row.
        i, j, _ = self._cells(np.array([[east_m, north_m]]))
        centre = np.asarray(self._corner) + (np.array([i[0], j[0]]) + 0.5) * CELL_M
        i, j, inside = self._cells(centre + _disc(radius_m))
        self._seen_t[i[inside], j[inside]] = t_s

    def first_unseen(self, t_s: float, path: np.ndarray, radius_m: float) -> tuple[int, np.ndarray] | None:
        """The first body position along path (M x 2, body centres from where the rover is) whose disc of
        radius_m holds ground not seen free within memory_s, and the nearest such spot (east, north);
        None when the body would stay on seen ground all the way. Ground the body is over already, or moves
        away from, does not count: only what the disc comes closer to than it is now (as the obstacle memory
        lets a rover always move away)."""
        if self._corner is None:
            return None
        spots, closer = _approached(path, radius_m)
        unseen = ~self.seen(t_s, spots.reshape(-1, 2)).reshape(closer.shape) & closer
        bad = np.flatnonzero(unseen.any(axis=1))
        if not len(bad):
            return None
        k = int(bad[0])
        candidates = spots[k][unseen[k]]
        nearest = candidates[np.argmin(np.hypot(*(candidates - path[0]).T))]
        return k, nearest

    # -- the raster ---------------------------------------------------------------------------------

    def _cells(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = self._seen_t.shape[0]
        ij = np.floor((points - np.asarray(self._corner)) / CELL_M).astype(np.int64)
        inside = (ij >= 0).all(axis=1) & (ij < n).all(axis=1)
        return ij[:, 0], ij[:, 1], inside

    def _at(self, grid: np.ndarray, points: np.ndarray) -> np.ndarray:
        """The grid's times at the points (N x 2); -inf off the window."""
        i, j, inside = self._cells(points)
        out = np.full(len(points), -np.inf)
        out[inside] = grid[i[inside], j[inside]]
        return out

    def _follow(self, east_m: float, north_m: float) -> None:
        """Keep the rover well inside the window: start it centred, shift it (forgetting what falls off)."""
        half = WINDOW_M / 2
        if self._corner is None:
            self._corner = (east_m - half, north_m - half)
            return
        ce, cn = self._corner[0] + half, self._corner[1] + half
        if abs(east_m - ce) < half - RECENTRE_M and abs(north_m - cn) < half - RECENTRE_M:
            return
        di = int(round((east_m - ce) / CELL_M))
        dj = int(round((north_m - cn) / CELL_M))
        self._seen_t = _shifted(self._seen_t, di, dj)
        self._corner = (self._corner[0] + di * CELL_M, self._corner[1] + dj * CELL_M)

    def _paint_cone(self, grid: np.ndarray, t_s: float, east_m: float, north_m: float, bearing_rad: float,
                    half_rad: float, from_m: float, to_m: float) -> None:
        """Set to t_s the cells of grid the cone from the pose along bearing_rad (ENU) passes through between
        from_m and to_m from it."""
        x, y = _cone_samples(round(half_rad, 4))
        first = np.searchsorted(x, from_m, side="left")
        last = np.searchsorted(x, min(to_m, PAINT_REACH_M), side="right")
        x, y = x[first:last], y[first:last]
        c, s = math.cos(bearing_rad), math.sin(bearing_rad)
        i, j, inside = self._cells(np.column_stack([east_m + c * x - s * y, north_m + s * x + c * y]))
        grid[i[inside], j[inside]] = t_s


@functools.cache
def _cone_samples(half_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """Points half a cell apart (so that no cell crossed is missed) filling a cone of half-width half_rad
    along +x out to PAINT_REACH_M (its axis included, however narrow the cone), sorted by distance along it."""
    step = CELL_M / 2
    xs, ys = [], []
    for r in np.arange(step, PAINT_REACH_M + step / 2, step):
        across = int(r * math.tan(half_rad) / step)
        offsets = np.arange(-across, across + 1) * step
        xs.append(np.full(len(offsets), r))
        ys.append(offsets)
    return np.concatenate(xs), np.concatenate(ys)


def _approached(path: np.ndarray, radius_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The spots (M x K x 2) a disc of radius_m covers at each body centre along path, and which of them it
    comes closer to than it is from where the rover is (M x K): only those count, so that ground the body
    is over already, or moves away from, never holds it."""
    disc = _disc(radius_m)
    spots = path[:, None, :] + disc[None, :, :]
    from_start = np.hypot(spots[..., 0] - path[0, 0], spots[..., 1] - path[0, 1])
    return spots, np.hypot(disc[:, 0], disc[:, 1])[None, :] < from_start - APPROACH_TOLERANCE_M


@functools.cache
def _disc_cached(radius_cells: int) -> np.ndarray:
    k = np.arange(-radius_cells, radius_cells + 1)
    de, dn = np.meshgrid(k, k, indexing="ij")
    keep = de ** 2 + dn ** 2 <= radius_cells ** 2
    return np.column_stack([de[keep], dn[keep]]) * CELL_M


def _disc(radius_m: float) -> np.ndarray:
    """Offsets (K x 2) one cell apart covering a disc of radius_m."""
    return _disc_cached(max(0, int(math.ceil(radius_m / CELL_M))))


def _shifted(grid: np.ndarray, di: int, dj: int) -> np.ndarray:
    """grid moved so that cell [di, dj] becomes [0, 0]; what comes in is unseen."""
    out = np.full_like(grid, -np.inf)
    n, m = grid.shape
    if abs(di) >= n or abs(dj) >= m:
        return out  # a jump further than the window: nothing seen is kept
    src_i, dst_i = slice(max(di, 0), min(n, n + di)), slice(max(-di, 0), min(n, n - di))
    src_j, dst_j = slice(max(dj, 0), min(m, m + dj)), slice(max(-dj, 0), min(m, m - dj))
    out[dst_i, dst_j] = grid[src_i, src_j]
    return out
