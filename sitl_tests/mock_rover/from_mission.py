"""The mock rover a mission describes: its [sim] world, home, frame and sensors."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from .config import RoverConfig
from .rover import MockRover
from .world import SharedWorld, World

if TYPE_CHECKING:
    from companion.config import Mission


# The autopilot set up as docs/autopilot-checklist.md says: Rover's own proximity avoidance off, so that it
# does not back the rover away from what the daemon is turning round (simple_avoidance.py).
CHECKLIST_PARAMS = {"ardupilot": (("AVOID_ENABLE", 1),), "px4": ()}


def rover_for(mission: Mission, personality: str, seed: int | None = None, frame: str | None = None) -> MockRover:
    """The mock in the mission's [sim] world, its autopilot set up as the checklist says; seed defaults to the
    mission's (1 without one), frame to the world's."""
    if seed is None:
        seed = 1 if mission.seed is None else mission.seed
    return MockRover(_config(mission, personality, seed, frame), world=World.from_sim(mission.sim, mission.origin))


def fleet_for(mission: Mission, personality: str, seed: int, starts: list[tuple[int, tuple[float, float]]]) \
        -> list[MockRover]:
    """Mock rovers in one [sim] world, each other's bodies in it: one per (system id, start ENU about the
    [sim] home), booting there; each with its own seed (seed + its place in the list)."""
    shared = SharedWorld(World.from_sim(mission.sim, mission.origin))
    rovers = []
    for k, (system_id, (east_m, north_m)) in enumerate(starts):
        config = dataclasses.replace(_config(mission, personality, seed + k, None), system_id=system_id)
        rover = MockRover(config, world=shared.view_for(system_id))
        rover.state.east_m, rover.state.north_m = east_m, north_m  # before the EKF sets its origin there
        shared.add(system_id, rover.state, config.body_radius_m)
        rovers.append(rover)
    return rovers


def _config(mission: Mission, personality: str, seed: int, frame: str | None) -> RoverConfig:
    return RoverConfig(personality=personality, home=mission.sim.home, frame=frame or mission.sim.frame, seed=seed,
                       sensors=mission.sim.sensors, params=CHECKLIST_PARAMS[personality])
