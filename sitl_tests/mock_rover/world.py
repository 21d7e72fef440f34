"""The world the mock rover drives in: obstacle polygons and circles in ENU metres about home.

Ray casting and contact are vectorised over all obstacle edges at once, because the sensors cast dozens
of rays many times a simulated second and a one-hour lockstep run must stay fast.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import shapely

from companion.config import SimSpec
from geo.enu import GeoPoint, LocalFrame


@dataclass(frozen=True)
class Polygon:
    vertices_enu: tuple[tuple[float, float], ...]
    kind: ClassVar[str] = "polygon"

    def __init__(self, vertices_enu):
        vertices = tuple((float(e), float(n)) for e, n in vertices_enu)
        if len(vertices) < 3:
            raise ValueError("a polygon needs at least 3 vertices")
        if not shapely.Polygon(vertices).is_valid:
            raise ValueError(f"polygon {vertices} is not a valid simple polygon")
        object.__setattr__(self, "vertices_enu", vertices)


@dataclass(frozen=True)
class Circle:
    east_m: float
    north_m: float
    radius_m: float
    kind: ClassVar[str] = "circle"

    def __post_init__(self):
        if not self.radius_m > 0:
            raise ValueError(f"circle radius must be positive, not {self.radius_m}")


class World:
    """Static obstacles; answers ray casts and 'does a disc of this radius touch anything'."""

    def __init__(self, obstacles=(), home: GeoPoint | None = None):
        self.obstacles = tuple(obstacles)
        self.home = home
        polygons = [o for o in self.obstacles if isinstance(o, Polygon)]
        circles = [o for o in self.obstacles if isinstance(o, Circle)]
        if len(polygons) + len(circles) != len(self.obstacles):
            raise TypeError("obstacles must be Polygon or Circle")
        starts, ends = [], []
        for poly in polygons:
            v = np.asarray(poly.vertices_enu)
            starts.append(v)
            ends.append(np.roll(v, -1, axis=0))
        self._seg_a = np.concatenate(starts) if starts else np.zeros((0, 2))
        self._seg_ab = (np.concatenate(ends) if ends else np.zeros((0, 2))) - self._seg_a
        self._seg_len2 = np.maximum(np.einsum("ij,ij->i", self._seg_ab, self._seg_ab), 1e-12)
        self._circle_c = np.array([(c.east_m, c.north_m) for c in circles]).reshape(-1, 2)
        self._circle_r = np.array([c.radius_m for c in circles])
        self._solid = shapely.union_all([shapely.Polygon(p.vertices_enu) for p in polygons]) if polygons else None
        if self._solid is not None:
            shapely.prepare(self._solid)

    @classmethod
    def from_sim(cls, sim: SimSpec, origin: GeoPoint) -> "World":
        """The world of a mission's [sim] section, whose obstacles are ENU about `origin`, moved to be ENU
        about the mock's home."""
        he, hn, _ = LocalFrame(origin).to_enu(sim.home.lat_deg, sim.home.lon_deg)
        # In the order of the [sim] list, so that an obstacle's index here is its index there.
        return cls([Circle(shape[0] - he, shape[1] - hn, shape[2]) if kind == "circle"
                    else Polygon([(e - he, n - hn) for e, n in shape]) for kind, shape in sim.obstacles()],
                   home=sim.home)

    def raycast(self, east_m: float, north_m: float, angles_rad, max_range_m: float) -> np.ndarray:
        """Distance along each ENU angle (from east, CCW) to the first obstacle; inf beyond max_range_m."""
        angles = np.atleast_1d(np.asarray(angles_rad, dtype=float))
        d = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (N, 2)
        best = np.full(len(angles), np.inf)
        p = np.array([east_m, north_m])
        if len(self._seg_a):
            ap = self._seg_a - p  # (M, 2)
            e = self._seg_ab
            denom = d[:, :1] * e[:, 1] - d[:, 1:] * e[:, 0]  # cross(d, e): (N, M)
            cross_ap_e = ap[:, 0] * e[:, 1] - ap[:, 1] * e[:, 0]  # (M,)
            with np.errstate(divide="ignore", invalid="ignore"):
                t = cross_ap_e / denom
                s = (ap[:, 0] * d[:, 1:] - ap[:, 1] * d[:, :1]) / denom
            hit = (np.abs(denom) > 1e-12) & (t >= 0) & (s >= 0) & (s <= 1)
            best = np.minimum(best, np.where(hit, t, np.inf).min(axis=1))
        if len(self._circle_r):
            cp = self._circle_c - p  # (K, 2)
            b = d @ cp.T  # (N, K)
            c0 = np.einsum("ij,ij->i", cp, cp) - self._circle_r**2  # (K,)
            disc = b**2 - c0
            with np.errstate(invalid="ignore"):
                root = np.sqrt(disc)
            t1 = b - root
            t = np.where(c0 < 0, 0.0, np.where((disc >= 0) & (t1 >= 0), t1, np.inf))
            best = np.minimum(best, t.min(axis=1))
        best[best > max_range_m] = np.inf
        return best

    def clearance_m(self, east_m: float, north_m: float) -> float:
        """Distance from a point to the nearest obstacle surface (0 inside an obstacle)."""
        if self._solid is not None and shapely.contains_xy(self._solid, east_m, north_m):
            return 0.0
        best = np.inf
        p = np.array([east_m, north_m])
        if len(self._seg_a):
            ap = p - self._seg_a
            s = np.clip(np.einsum("ij,ij->i", ap, self._seg_ab) / self._seg_len2, 0.0, 1.0)
            closest = self._seg_a + s[:, None] * self._seg_ab
            best = min(best, float(np.sqrt(((closest - p) ** 2).sum(axis=1)).min()))
        if len(self._circle_r):
            dist = np.sqrt(((self._circle_c - p) ** 2).sum(axis=1)) - self._circle_r
            best = min(best, max(0.0, float(dist.min())))
        return best

    def nearest(self, east_m: float, north_m: float) -> int:
        """The index in `obstacles` of the obstacle nearest to a point (the one a body there touches)."""
        if not self.obstacles:
            raise ValueError("an empty world has no nearest obstacle")
        point = shapely.Point(east_m, north_m)

        def distance(o) -> float:
            if isinstance(o, Circle):
                return max(0.0, float(np.hypot(east_m - o.east_m, north_m - o.north_m)) - o.radius_m)
            return float(shapely.Polygon(o.vertices_enu).distance(point))

        return min(range(len(self.obstacles)), key=lambda i: distance(self.obstacles[i]))

    def touches(self, east_m: float, north_m: float, radius_m: float) -> bool:
        return self.clearance_m(east_m, north_m) < radius_m


@dataclass(frozen=True)
class RoverBody(Circle):
    """Another rover's body, where it is now: a moving circle of its body radius."""

    system_id: int = 0
    kind: ClassVar[str] = "rover"


class SharedWorld:
    """One world for several mock rovers, all ENU about one home: the static obstacles and every rover's body.
    Each rover drives in its own view of it (`view_for`), in which the others' bodies are obstacles its
    sensors see and its body can touch. Bodies are read live from the rovers' states, so the rovers must be
    stepped in a fixed order for a run to repeat."""

    def __init__(self, world: World):
        self.world = world
        self._bodies: dict[int, tuple[object, float]] = {}  # system id -> (its rover's state, body radius)

    def add(self, system_id: int, state, body_radius_m: float) -> None:
        self._bodies[system_id] = (state, body_radius_m)

    def view_for(self, system_id: int) -> "WorldView":
        return WorldView(self, system_id)

    def others(self, system_id: int) -> World:
        """Every other rover's body where it is now."""
        return World([RoverBody(s.east_m, s.north_m, radius, sid)
                      for sid, (s, radius) in self._bodies.items() if sid != system_id])


class WorldView:
    """The shared world as one rover sees it: the World interface its sensors and its body use. A contact's
    obstacle index runs on past the static obstacles into the other rovers' bodies (kind "rover")."""

    def __init__(self, shared: SharedWorld, system_id: int):
        self.shared = shared
        self.system_id = system_id
        self.home = shared.world.home

    @property
    def obstacles(self) -> tuple:
        return self.shared.world.obstacles + self.shared.others(self.system_id).obstacles

    def raycast(self, east_m: float, north_m: float, angles_rad, max_range_m: float) -> np.ndarray:
        return np.minimum(self.shared.world.raycast(east_m, north_m, angles_rad, max_range_m),
                          self.shared.others(self.system_id).raycast(east_m, north_m, angles_rad, max_range_m))

    def clearance_m(self, east_m: float, north_m: float) -> float:
        others = self.shared.others(self.system_id)
        return min(self.shared.world.clearance_m(east_m, north_m), others.clearance_m(east_m, north_m))

    def nearest(self, east_m: float, north_m: float) -> int:
        return World(self.obstacles).nearest(east_m, north_m)

    def touches(self, east_m: float, north_m: float, radius_m: float) -> bool:
        return self.clearance_m(east_m, north_m) < radius_m
