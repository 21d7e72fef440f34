"""The mission protocol's records (companion.mission_download) as MAVLink fields, both ways.

One mapping for both adapters: ArduPilot's codec hands pymavlink messages over as their field dicts, PX4's
mavsdk MavlinkDirect plugin as JSON of the same fields. MISSION_ITEM_INT carries latitude and longitude as
degrees x 1e7 in every global frame (ArduPilot sends its home, item 0, and its fence vertices in
MAV_FRAME_GLOBAL with the same integers); an item in a local frame keeps its frame, which the conversion
into a mission refuses.
"""

from __future__ import annotations

from companion.adapters import COMPANION_COMPONENT_ID
from companion.mission_download import (MissionAck, MissionCount, MissionCurrent, MissionRequestInt,
                                        MissionRequestList)
from companion.mission_items import MissionItem

MISSION_MESSAGES = ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ACK", "MISSION_CURRENT")
MISSION_CURRENT = 42  # message id, for SET_MESSAGE_INTERVAL
MISSION_CURRENT_INTERVAL_US = 1_000_000


def decode(name: str, fields: dict):
    """The record of a message the autopilot sent, or None when it is not one of the download's or is
    addressed to another component (a ground station's transfer on the same link)."""
    if name == "MISSION_CURRENT":
        return MissionCurrent(int(fields["total"]), int(fields.get("mission_id", 0)),
                              int(fields.get("fence_id", 0)))
    if name not in MISSION_MESSAGES or fields.get("target_component") != COMPANION_COMPONENT_ID:
        return None
    mission_type = int(fields.get("mission_type", 0))
    if name == "MISSION_COUNT":
        return MissionCount(int(fields["count"]), mission_type, int(fields.get("opaque_id", 0)))
    if name == "MISSION_ACK":
        return MissionAck(int(fields["type"]), mission_type, int(fields.get("opaque_id", 0)))
    return MissionItem(int(fields["seq"]), int(fields["frame"]), int(fields["command"]), float(fields["param1"]),
                       float(fields["param2"]), float(fields["param3"]), float(fields["param4"]),
                       int(fields["x"]) * 1e-7, int(fields["y"]) * 1e-7, float(fields["z"]), mission_type)


def encode(record, target_system: int, target_component: int) -> tuple[str, dict]:
    """(message name, fields) of a record the download sends."""
    to = {"target_system": target_system, "target_component": target_component}
    match record:
        case MissionRequestList():
            return "MISSION_REQUEST_LIST", {**to, "mission_type": record.mission_type}
        case MissionRequestInt():
            return "MISSION_REQUEST_INT", {**to, "seq": record.seq, "mission_type": record.mission_type}
        case MissionAck():
            return "MISSION_ACK", {**to, "type": record.result, "mission_type": record.mission_type}
    raise TypeError(f"not a mission-protocol request: {record!r}")
