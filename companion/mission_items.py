"""A MAVLink mission item as every source of a yard gives it: a QGroundControl `.plan`, a Mission Planner
waypoint or fence file, or the autopilot's own mission and fence downloaded over the mission protocol.

The fields are MISSION_ITEM_INT's, with latitude and longitude in degrees rather than 1e7 integers, so a
file and a download turn into a mission by one and the same rule."""

from __future__ import annotations

from dataclasses import dataclass

# MAV_MISSION_TYPE: which of the autopilot's lists an item belongs to.
MISSION_TYPE_MISSION = 0
MISSION_TYPE_FENCE = 1
MISSION_TYPE_RALLY = 2


@dataclass(frozen=True)
class MissionItem:
    seq: int
    frame: int  # MAV_FRAME
    command: int  # MAV_CMD
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    lat_deg: float = 0.0
    lon_deg: float = 0.0
    alt_m: float = 0.0
    mission_type: int = MISSION_TYPE_MISSION
