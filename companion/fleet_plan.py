"""A fleet planned together without vehicles (sans-IO): K planners in lockstep of plan time, each with its
own FleetPicture, each rover's planned path and announced cell delivered to the others' pictures as the
network would carry its autopilot's position and its daemon's announcement.

Delivery is at the end of every STEP_S of plan time, so a rover hears the others with a fixed delay of at
most STEP_S; nobody falls silent. Bodies are not modelled: the planned paths may cross and meet (keeping
`separation_m` is the daemon's, with real positions).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import numpy as np

from companion.fleet import FleetPicture, PeerIntent, PeerPosition, mission_digest

if TYPE_CHECKING:
    from companion.config import Mission

STEP_S = 1.0
SILENCE_S = 2.0 * STEP_S  # above the delivery period: a planned rover is never silent
FORGET_EVERY_S = 60.0


@dataclass
class RoverPath:
    system_id: int
    t_s: np.ndarray
    east_m: np.ndarray
    north_m: np.ndarray


# (rover index, its fleet picture, start east_m, start north_m) -> a planner (Planner or WaypointPlanner)
PlannerFactory = Callable[[int, FleetPicture, float, float], object]


def start_positions(mission: "Mission", rovers: int) -> list[tuple[float, float]]:
    """Where the rovers start: rover i on POI i (round the POIs again if there are more rovers)."""
    return [(mission.pois[i % len(mission.pois)].east_m, mission.pois[i % len(mission.pois)].north_m)
            for i in range(rovers)]


def plan_fleet(mission: "Mission", rovers: int, make_planner: PlannerFactory, duration_s: float,
               sample_rate_hz: float) -> list[RoverPath]:
    """The paths of `rovers` rovers (system ids 1..rovers) over duration_s, sampled at sample_rate_hz."""
    ids = list(range(1, rovers + 1))
    digest = mission_digest(mission)
    pictures = [FleetPicture(sid, frozenset(ids), mission.pois, mission.visit_radius_m, SILENCE_S, digest)
                for sid in ids]
    times = np.arange(0.0, duration_s + 1e-9, 1.0 / sample_rate_hz)
    planners = []
    for i, (east_m, north_m) in enumerate(start_positions(mission, rovers)):
        planner = make_planner(i, pictures[i], east_m, north_m)
        planners.append(planner)
        first = planner.sample(times[:1])
        _deliver(pictures, i, ids[i], first, _cell_names(planner, first), digest)
    pieces: list[list[dict]] = [[] for _ in ids]
    next_forget_s = FORGET_EVERY_S
    per_step = max(1, int(round(STEP_S * sample_rate_hz)))
    for first_index in range(0, times.size, per_step):
        chunk = times[first_index:first_index + per_step]
        rows = [planner.sample(chunk) for planner in planners]
        for i, r in enumerate(rows):
            _deliver(pictures, i, ids[i], r, _cell_names(planners[i], r), digest,
                     before=pieces[i][-1] if pieces[i] else None)
            pieces[i].append({"t_s": r["t_s"], "east_m": r["east_m"], "north_m": r["north_m"]})
        if chunk[-1] >= next_forget_s:
            next_forget_s += FORGET_EVERY_S
            for planner in planners:
                planner.forget_before(float(chunk[-1]))
    return [RoverPath(sid, *(np.concatenate([p[key] for p in pieces[i]]) for key in ("t_s", "east_m", "north_m")))
            for i, sid in enumerate(ids)]


def _cell_names(planner, rows: dict) -> tuple[str, str]:
    cell = planner.cell_by_index(int(rows["cell"][-1]))
    return cell.a.name, cell.b.name


def _deliver(pictures: list[FleetPicture], sender: int, system_id: int, rows: dict, cell: tuple[str, str],
             digest: int, before: dict | None = None) -> None:
    """What the network carries of one rover to every other one: its autopilot's positions (with heading
    and speed from the path; `before`, the chunk before, gives them for the first point) and its daemon's
    announced cell."""
    t, e, n = rows["t_s"], rows["east_m"], rows["north_m"]
    first = (t[0], e[0], n[0]) if before is None else (before["t_s"][-1], before["east_m"][-1], before["north_m"][-1])
    de, dn, dt = np.diff(e, prepend=first[1]), np.diff(n, prepend=first[2]), np.diff(t, prepend=first[0])
    yaw = np.arctan2(dn, de)
    speed = np.hypot(de, dn) / np.where(dt > 0.0, dt, math.inf)
    positions = [PeerPosition(float(t[k]), system_id, float(e[k]), float(n[k]), float(yaw[k]), float(speed[k]))
                 for k in range(t.size)]
    intent = PeerIntent(float(t[-1]), system_id, cell, digest)
    for j, picture in enumerate(pictures):
        if j == sender:
            continue
        for position in positions:
            picture.on_peer_position(position)
        picture.on_peer_intent(intent)
