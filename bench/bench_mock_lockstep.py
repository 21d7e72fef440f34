"""Lockstep speed of the mock rover: simulated seconds per wall second for a patrol-like load,
and, as a fidelity check, how closely the rover's true track follows the commanded path.

A client streams SET_POSITION_TARGET_GLOBAL_INT at 10 Hz along a moving figure-eight (1 m/s), with
GLOBAL_POSITION_INT and DISTANCE_SENSOR requested at 10 Hz, in a world with a few obstacles, while the
client parses every byte the rover sends. Usage: python bench/bench_mock_lockstep.py [SIM_SECONDS]
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
import shapely
from pymavlink.dialects.v20 import ardupilotmega as M

from sitl_tests.mock_rover import Circle, MockRover, Polygon, RoverConfig, World
from sitl_tests.mock_rover.client import LockstepClient


def figure_eight(t_s: float, radius_m: float = 12.0) -> tuple[float, float]:
    s = t_s / radius_m  # roughly 1 m/s along the curve
    return radius_m * math.sin(s), radius_m * math.sin(s) * math.cos(s)


def run(sim_s: float, personality: str = "ardupilot") -> tuple[float, float, int, np.ndarray]:
    world = World([Polygon([(30, -5), (32, -5), (32, 5), (30, 5)]), Circle(-25.0, 0.0, 1.5),
                   Circle(0.0, 25.0, 2.0)])
    rover = MockRover(RoverConfig(personality=personality, seed=3), world)
    client = LockstepClient(rover)
    client.run(6.0)
    for msg_id in (M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, M.MAVLINK_MSG_ID_DISTANCE_SENSOR):
        client.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 100_000)
    if personality == "ardupilot":
        client.command(M.MAV_CMD_DO_SET_MODE, 1, 15)
    client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    t0_sim = rover.now_s
    path = shapely.LineString([figure_eight(t) for t in np.arange(0.0, 80.0, 0.05)])  # one lap
    received = 0
    errors = []
    wall0 = time.perf_counter()
    while rover.now_s - t0_sim < sim_s:
        t = rover.now_s - t0_sim
        e, n = figure_eight(t + 1.5)  # the target runs 1.5 s ahead of the path's clock
        lat, lon, _ = rover.frame.to_geodetic(e, n)
        client.send(client.mav.set_position_target_global_int_encode(
            0, 1, 1, M.MAV_FRAME_GLOBAL_INT, 0x0DFC, int(lat * 1e7), int(lon * 1e7), 0, 0, 0, 0, 0, 0, 0, 0, 0))
        if personality == "px4" and rover.mode != "OFFBOARD" and t > 1.5:
            client.send(client.mav.command_long_encode(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0))
        rover.step(0.1)
        received += len(client.mav.parse_buffer(client.port.receive()) or ())
        if t > 10.0:
            errors.append(path.distance(shapely.Point(rover.state.east_m, rover.state.north_m)))
    wall_s = time.perf_counter() - wall0
    return rover.now_s - t0_sim, wall_s, received, np.array(errors)


def main() -> None:
    sim_s = float(sys.argv[1]) if len(sys.argv) > 1 else 3600.0
    for personality in ("ardupilot", "px4"):
        simulated, wall, received, xte = run(sim_s, personality)
        print(f"{personality:9s}: {simulated:7.0f} simulated s in {wall:6.2f} wall s = "
              f"{simulated / wall:7.1f} sim s per wall s ({received} messages parsed by the client); "
              f"cross-track median {np.median(xte):.2f} m, p95 {np.percentile(xte, 95):.2f} m")


if __name__ == "__main__":
    main()
