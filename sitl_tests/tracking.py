"""How closely the mock rover follows a moving position target, measured as on real SITL: the cross-track
distance from the rover's position to the polyline of the setpoints sent.

Shared by the tracking-fidelity tests and bench/bench_mock_tracking.py, which replays the setpoint paths of
tracks recorded on real autopilots.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as M

from sitl_tests.mock_rover import MockRover, RoverConfig
from sitl_tests.mock_rover.client import LockstepClient

GUIDED = 15
PX4_OFFBOARD_MAIN = 6
# A stretch of patrol starts with the rover standing and the target 1.5 s (the daemon's lead) ahead of it:
# until it has driven onto the path (3 s; PX4 overshoots once) the distance to the setpoints sent is the
# lead, not a tracking error.
SETTLE_S = 3.0


@dataclass(frozen=True)
class SetpointPath:
    """Setpoints as sent, (t_s, east_m, north_m) rows on one clock, and where and how the rover started."""

    setpoints: np.ndarray  # (N, 3)
    start_yaw_rad: float = 0.0  # ENU


def cross_track_m(positions: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Distance from each (east, north) position to the polyline through the path's points."""
    a = path[:-1]
    ab = path[1:] - a
    len2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    out = np.empty(len(positions))
    for i, p in enumerate(positions):
        s = np.clip(np.einsum("ij,ij->i", p - a, ab) / len2, 0.0, 1.0)
        out[i] = np.sqrt(((a + s[:, None] * ab - p) ** 2).sum(axis=1)).min()
    return out


def summary(errors_m: np.ndarray) -> tuple[float, float]:
    """(median, p95) in metres."""
    return float(np.median(errors_m)), float(np.percentile(errors_m, 95))


def follow(path: SetpointPath, personality: str, frame: str, seed: int = 1, **config) -> np.ndarray:
    """Drive the mock along the setpoints (each sent at its time, relative to the first) in lockstep; returns
    the rover's true (east, north) at every setpoint time, in the path's coordinates."""
    heading_deg = math.degrees(math.pi / 2 - path.start_yaw_rad)
    rover = MockRover(RoverConfig(personality=personality, frame=frame, heading_deg=heading_deg, seed=seed,
                                  **config))
    client = LockstepClient(rover)
    client.run(6.0)
    e0, n0 = path.setpoints[0, 1:]
    start = np.array([rover.truth.east_m, rover.truth.north_m])  # path (e0, n0) maps to here
    send = _sender(client, rover, personality)
    if personality == "px4":
        for _ in range(15):  # PX4 offers Offboard only once a setpoint stream runs
            send(*start)
            client.run(0.1)
        client.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_OFFBOARD_MAIN, 0)
    else:
        client.command(M.MAV_CMD_DO_SET_MODE, 1, GUIDED)
    client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    positions = []
    t_prev = path.setpoints[0, 0]
    for t_s, east_m, north_m in path.setpoints:
        client.run(t_s - t_prev, dt_s=t_s - t_prev)
        t_prev = t_s
        positions.append((rover.truth.east_m - start[0] + e0, rover.truth.north_m - start[1] + n0))
        send(east_m - e0 + start[0], north_m - n0 + start[1])
    return np.array(positions)


def _sender(client: LockstepClient, rover: MockRover, personality: str):
    """Position-only targets as the daemon sends them (ArduPilot: GLOBAL_INT 0x0DFC; PX4: LOCAL_NED)."""
    if personality == "px4":
        def send(east_m, north_m):
            client.send(client.mav.set_position_target_local_ned_encode(
                0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0x0DF8, north_m, east_m, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    else:
        def send(east_m, north_m):
            lat, lon, _ = rover.frame.to_geodetic(east_m, north_m)
            client.send(client.mav.set_position_target_global_int_encode(
                0, 1, 1, M.MAV_FRAME_GLOBAL_INT, 0x0DFC, int(round(float(lat) * 1e7)), int(round(float(lon) * 1e7)),
                0, 0, 0, 0, 0, 0, 0, 0, 0))
    return send


def patrol_runs(track_csv: str | Path, min_rows: int = 100) -> list[tuple[SetpointPath, np.ndarray]]:
    """The stretches of a daemon's track.csv spent patrolling: the setpoints sent and the rover's positions."""
    runs, current = [], []
    with open(track_csv, newline="", encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            if row["event"]:
                continue
            if row["state"] == "patrolling" and row["sp_east_m"] and row["east_m"]:
                current.append(row)
            elif current:
                runs.append(current)
                current = []
    if current:
        runs.append(current)
    out = []
    for rows in runs:
        if len(rows) < min_rows:
            continue
        sp = np.array([(float(r["t_s"]), float(r["sp_east_m"]), float(r["sp_north_m"])) for r in rows])
        pos = np.array([(float(r["east_m"]), float(r["north_m"])) for r in rows])
        yaw = math.radians(float(rows[0]["yaw_deg"]))
        out.append((SetpointPath(sp, yaw), pos))
    return out


def settled_errors_m(track_csv: str | Path, settle_s: float) -> np.ndarray:
    """Cross-track errors of a daemon's track.csv over every patrol stretch, each stretch's first settle_s
    left out: a stretch starts with the rover standing and the target the daemon's lead ahead of it, which
    is no tracking error. Empty when no stretch is long enough."""
    skip = int(round(settle_s * 10))  # 10 Hz rows
    errors = [cross_track_m(pos[skip:], path.setpoints[:, 1:])
              for path, pos in patrol_runs(track_csv, min_rows=skip + 20)]
    return np.concatenate(errors) if errors else np.zeros(0)


def planned_path(mission_path: str | Path, seed: int, duration_s: float, lead_s: float = 1.5,
                 rate_hz: float = 10.0) -> SetpointPath:
    """A moving target lead_s ahead along the planner's path, as the daemon sends it to a rover that keeps up."""
    from companion.config import load_mission
    from companion.planner import Planner

    planner = Planner(load_mission(mission_path), np.random.default_rng(seed))
    start_yaw_rad = planner.setpoint_at(0.0).yaw_rad
    times = np.arange(0.0, duration_s, 1.0 / rate_hz)
    points = [planner.setpoint_at(t + lead_s) for t in times]
    setpoints = np.array([(t, p.east_m, p.north_m) for t, p in zip(times, points)])
    return SetpointPath(setpoints, start_yaw_rad)
