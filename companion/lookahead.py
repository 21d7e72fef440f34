"""Where a re-seed would take the rover: the first metres of the chaotic path from a given state, and the
choice of zhat whose path keeps the body clear of the obstacles remembered.

The planner re-seeds from the rover's position with zhat, the coordinate the rover does not show, carried
over. Right after an avoidance that path may head straight back into the obstacle just left behind, so a few
seconds of it are integrated here first (the same adapted system and cell frame, without the planner's
switches, which a few metres do not reach) and, if it runs into a remembered return, another zhat is drawn
(seeded), as the fence steering does. Sans-IO and side-effect free: the planner is only read.
"""

from __future__ import annotations

import math

import numpy as np

from companion.chaos import AdaptedSystem, StandardSystem
from companion.config import Mission
from companion.obstacle_memory import ObstacleMemory

STEP_M = 0.25
MAX_DTAU = 0.005  # the planner's accuracy cap on the model-time step
MAX_STEPS = 2000
CANDIDATES = 16
ZHAT_RANGE = (0.25, 1.75)  # in units of z*: the attractor's usual zhat range
FORWARD_COS = 0.0  # a draw whose path starts more than 90 degrees off the rover's heading is a last choice


def adapted_system(mission: Mission, system: str, mu_m: float) -> AdaptedSystem:
    chaos = mission.chaos
    standard = StandardSystem.lorenz(chaos.lorenz) if system == "lorenz" else StandardSystem.chen(chaos.chen)
    return AdaptedSystem(standard, mu_m, chaos.lateral_scale)


def path_ahead(system: AdaptedSystem, frame, east_m: float, north_m: float, zhat: float,
               length_m: float) -> np.ndarray:
    """ENU points (N x 2) of the path from (east_m, north_m, zhat), every STEP_M, for length_m of path."""
    x, y = frame.to_local(east_m, north_m)
    z = zhat
    k = system.field(x, y, z)
    points = [(east_m, north_m)]
    travelled = 0.0
    for _ in range(MAX_STEPS):
        if travelled >= length_m:
            break
        speed = math.hypot(k[0], k[1])
        h = min(STEP_M / max(speed, 1e-9), MAX_DTAU)
        (x, y, z), mid_speed, k = system.rk4_step(x, y, z, h, k)
        travelled += h * mid_speed
        e, n = frame.to_enu(x, y)
        if math.hypot(e - points[-1][0], n - points[-1][1]) >= STEP_M or travelled >= length_m:
            points.append((float(e), float(n)))
    return np.array(points)


def clear_zhat(mission: Mission, planner, t_s: float, memory: ObstacleMemory, rng: np.random.Generator,
               east_m: float, north_m: float, yaw_rad: float, horizon_m: float,
               margin_m: float = 0.0) -> tuple[float, int]:
    """A zhat to re-seed with and how many draws were rejected: the carried-over one if its path keeps
    clear of the memory, else the first of CANDIDATES seeded draws that does (one heading roughly the
    rover's way first), else the draw whose path comes least close."""
    frame = planner.cell.frame
    system = adapted_system(mission, planner.system, frame.mu_m)
    carried = planner.setpoint_at(t_s).zhat
    draws = rng.uniform(ZHAT_RANGE[0] * system.z_star, ZHAT_RANGE[1] * system.z_star, CANDIDATES)
    fallback: float | None = None
    best: tuple[float, float] | None = None  # (closest approach, zhat)
    for i, zhat in enumerate([carried, *map(float, draws)]):
        path = path_ahead(system, frame, east_m, north_m, zhat, horizon_m)
        if not memory.path_blocked(t_s, path, margin_m):
            d = path[-1] - path[0]
            forward = d[0] * math.cos(yaw_rad) + d[1] * math.sin(yaw_rad) >= FORWARD_COS * np.hypot(*d)
            if forward:
                return zhat, i
            if fallback is None:
                fallback = zhat
            continue
        p = memory.points(t_s)
        if not len(p):
            continue
        closest = float(np.min(np.hypot(path[:, None, 0] - p[None, :, 0], path[:, None, 1] - p[None, :, 1])))
        if best is None or closest > best[0]:
            best = (closest, zhat)
    if fallback is not None:
        return fallback, CANDIDATES
    return (carried if best is None else best[1]), CANDIDATES + 1
