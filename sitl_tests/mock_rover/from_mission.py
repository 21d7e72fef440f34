"""The mock rover a mission describes: its [sim] world, home, frame and sensors."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .config import RoverConfig
from .rover import MockRover
from .world import World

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
    config = RoverConfig(personality=personality, home=mission.sim.home, frame=frame or mission.sim.frame, seed=seed,
                         sensors=mission.sim.sensors, params=CHECKLIST_PARAMS[personality])
    return MockRover(config, world=World.from_sim(mission.sim, mission.origin))
