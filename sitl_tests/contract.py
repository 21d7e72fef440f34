"""Shared plumbing for the contract suite: a vehicle endpoint that is the mock rover on real sockets or,
with CHAOS_PATROL_SITL_URL set, a real SITL (CHAOS_PATROL_SITL_PERSONALITY = ardupilot | px4).

`Vehicle.url` is in pymavlink form, the address a client opens: udpout:HOST:PORT (the mock listens),
udpin:HOST:PORT (the vehicle sends there, e.g. a real SITL's --out) or tcp:HOST:PORT.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from sitl_tests.mock_rover import MockRover, MockRoverServer, RoverConfig

SITL_URL_ENV = "CHAOS_PATROL_SITL_URL"
SITL_PERSONALITY_ENV = "CHAOS_PATROL_SITL_PERSONALITY"
MOCK_SPEEDUP = 3.0
SOCKET_OFFBOARD_LOSS_S = 5.0  # simulated seconds: what socket tests give PX4's COM_OF_LOSS_T


@dataclass
class Vehicle:
    personality: str
    url: str
    rover: MockRover | None = None  # None for a real SITL: tests may only look at MAVLink then
    server: MockRoverServer | None = None
    speedup: float = 1.0

    @property
    def mavsdk_url(self) -> str:
        kind, host, port = self.url.split(":")
        return {"udpout": "udpout", "udpin": "udpin", "tcp": "tcpout"}[kind] + f"://{host}:{port}"


def mock_vehicle(personality: str, speedup: float = MOCK_SPEEDUP, **config) -> Vehicle:
    """The mock on UDP; car-like by default, as ArduPilot's SITL rover and PX4's SIH rover the suite met."""
    config = {"frame": "ackermann", **config}
    rover = MockRover(RoverConfig(personality=personality, ekf_settle_s=3.0, gps_fix_delay_s=0.5, **config))
    if personality == "px4":
        # The suite tests clients and sockets, not failsafe timing: at x3 PX4's 1 s Offboard loss would be a
        # third of a wall second, which a loaded machine can let pass between two of mavsdk's setpoints.
        rover.params["COM_OF_LOSS_T"] = SOCKET_OFFBOARD_LOSS_S
    server = MockRoverServer(rover, ["udpin:127.0.0.1:0"], speedup=speedup).start()
    host, port = server.addresses["udpin:127.0.0.1:0"]
    return Vehicle(personality, f"udpout:{host}:{port}", rover, server, speedup)


def real_vehicle() -> Vehicle | None:
    url = os.environ.get(SITL_URL_ENV)
    if not url:
        return None
    return Vehicle(os.environ.get(SITL_PERSONALITY_ENV, "ardupilot"), url)
