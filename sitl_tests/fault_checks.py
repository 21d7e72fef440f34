"""The invariants every fault test checks on what the daemon sent, seen through the lockstep SpyPort."""

from __future__ import annotations

import math

import shapely

from companion.adapters.ardupilot import MASK_POSITION_ONLY

PILOT_LATENCY_S = 1.5  # the daemon learns of a mode change from the next 1 Hz HEARTBEAT


def setpoints_outside_fence(run) -> list:
    """Position setpoints outside the mission's fence polygon (the planner aims inside it by its margin)."""
    fence = run.mission.fence.polygon
    frame = run.mission.frame
    outside = []
    for s in run.port.setpoints():
        if s.msg.type_mask != MASK_POSITION_ONLY:
            continue
        east, north, _ = frame.to_enu(s.msg.lat_int * 1e-7, s.msg.lon_int * 1e-7)
        if not fence.covers(shapely.Point(float(east), float(north))):
            outside.append(s)
    return outside


def setpoints_under_pilot(run, rebooting: tuple[tuple[float, float], ...] = ()) -> list:
    """Setpoints sent while the rover was not in GUIDED, beyond the latency of noticing a mode change.
    `rebooting`: (start_s, end_s) while the autopilot was silent, booting: what reaches it then is lost, and
    the new boot's first heartbeat is what tells the daemon."""
    last_guided_s = -math.inf
    bad = []
    for s in run.port.sent:
        if s.rover_mode == "GUIDED":
            last_guided_s = s.t_s
        elif s.type.startswith("SET_POSITION_TARGET") and s.t_s - last_guided_s > PILOT_LATENCY_S and not any(
                start <= s.t_s <= end + PILOT_LATENCY_S for start, end in rebooting):
            bad.append(s)
    return bad


def first_setpoint_after(run, t_s: float) -> float:
    """Seconds from t_s to the first position setpoint the rover took in GUIDED."""
    for s in run.port.setpoints(t_s):
        if s.rover_mode == "GUIDED" and s.msg.type_mask == MASK_POSITION_ONLY:
            return s.t_s - t_s
    return math.inf


def assert_safe(run, rebooting: tuple[tuple[float, float], ...] = ()) -> None:
    assert run.rover.truth.contacts == 0, "contact"
    assert setpoints_outside_fence(run) == [], "setpoint outside the fence"
    assert setpoints_under_pilot(run, rebooting) == [], "setpoint under pilot control"
