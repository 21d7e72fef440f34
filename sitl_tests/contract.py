"""Shared plumbing for the contract suite: a vehicle endpoint that is the mock rover on real sockets or a
real SITL (sitl_tests.real_sitl) started for the test.

`Vehicle.url` is in pymavlink form, the address a client opens: udpout:HOST:PORT (the mock listens),
udpin:HOST:PORT (the vehicle sends there: PX4's offboard link) or tcp:HOST:PORT (ArduPilot's SERIAL0).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from sitl_tests.mock_rover import MockRover, MockRoverServer, RoverConfig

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


class RealVehicle:
    """A real SITL, started when a test first asks for its address: a test that skips on the personality
    starts none. Tests may only look at MAVLink (`rover` is None)."""

    rover: MockRover | None = None
    server: MockRoverServer | None = None
    speedup = 1.0

    def __init__(self, personality: str, start: Callable, available: Callable = lambda: None):
        self._personality = personality
        self._start = start
        self._available = available  # skips the test when the SITL cannot be had
        self.sitl = None

    @property
    def personality(self) -> str:
        self._available()
        return self._personality

    @property
    def url(self) -> str:
        if self.sitl is None:
            self.sitl = self._start()
        if self.personality == "px4":  # PX4's offboard link sends to this port and answers whoever replies
            return f"udpin:127.0.0.1:{14540 + self.sitl.instance}"
        return self.sitl.daemon_url  # ArduPilot's SERIAL0 (tcp)

    @property
    def mavsdk_url(self) -> str:
        return Vehicle.mavsdk_url.fget(self)
