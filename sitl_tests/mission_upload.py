"""A ground station's mission and fence upload (MISSION_COUNT, answering MISSION_REQUEST / _INT, MISSION_ACK),
over a pymavlink link of its own: how the tests put a yard on the mock or on a real autopilot."""

from __future__ import annotations

import os
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

M = mavutil.mavlink
WAYPOINT = M.MAV_CMD_NAV_WAYPOINT
POLYGON_INCLUSION = M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION


def waypoints(points, home=None) -> list[tuple]:
    """(frame, command, params 1-4, lat, lon) rows; ArduPilot's list starts with its home (item 0)."""
    rows = [] if home is None else [(M.MAV_FRAME_GLOBAL, WAYPOINT, (0, 0, 0, 0), *home)]
    return rows + [(M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, WAYPOINT, (0, 0, 0, 0), lat, lon) for lat, lon in points]


def fence_polygon(points) -> list[tuple]:
    return [(M.MAV_FRAME_GLOBAL, POLYGON_INCLUSION, (len(points), 0, 0, 0), lat, lon) for lat, lon in points]


def upload(link, target_system: int, rows: list[tuple], mission_type: int, timeout_s: float = 20.0,
           stop_after: int | None = None) -> int:
    """Upload the rows as one list; returns the MISSION_ACK result. stop_after: answer only that many item
    requests and then fall silent (an upload cut short), returning None."""
    link.mav.mission_count_send(target_system, 1, len(rows), mission_type)
    answered = 0
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = link.recv_match(type=["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"], blocking=True,
                              timeout=0.5)
        if msg is None or msg.get_srcSystem() != target_system or msg.mission_type != mission_type:
            continue
        if msg.get_type() == "MISSION_ACK":
            return msg.type
        if stop_after is not None and answered >= stop_after:
            return None
        frame, command, params, lat, lon = rows[msg.seq]
        link.mav.mission_item_int_send(target_system, 1, msg.seq, frame, command, 0, 1, *params, round(lat * 1e7),
                                       round(lon * 1e7), 0.0, mission_type)
        answered += 1
    raise AssertionError(f"no MISSION_ACK for the upload of {len(rows)} items within {timeout_s:g} s")
