"""Several daemons and their in-process vehicles on one simulated clock, with a router between them.

Each rover has its own link (its autopilot and its daemon, as a router on the companion joins them) and a
radio to the others. `Router` passes every frame from one endpoint to every other: within a rover at once,
and across the radio to every rover whose radio is up. That is what mavlink-router or MAVProxy do with
broadcast telemetry; a frame with a target goes everywhere too, and every autopilot and daemon drops what is
not addressed to it, as they do behind a real router. No sockets and no wall clock: the same seeds give the
same tracks.
"""

from __future__ import annotations

import math
from typing import Callable

from companion.runtime.lockstep import Lockstep


class _Rover:
    def __init__(self, system_id: int, autopilot_port):
        self.system_id = system_id
        self.autopilot_port = autopilot_port
        self.inbox = bytearray()  # for the daemon
        self.radio_cut_until_s = -math.inf


class DaemonEndpoint:
    """The daemon's side of its rover's link: the port a Lockstep sends to and receives from."""

    def __init__(self, router: Router, rover: _Rover):
        self._router = router
        self._rover = rover

    def send(self, data: bytes) -> None:
        self._router.from_daemon(self._rover, data)

    def receive(self) -> bytes:
        out, self._rover.inbox = bytes(self._rover.inbox), bytearray()
        return out


class Router:
    def __init__(self, now_s: Callable[[], float]):
        self._now_s = now_s
        self._rovers: list[_Rover] = []

    def add(self, system_id: int, autopilot_port) -> DaemonEndpoint:
        rover = _Rover(system_id, autopilot_port)
        self._rovers.append(rover)
        return DaemonEndpoint(self, rover)

    def cut_radio(self, system_id: int, duration_s: float) -> None:
        """The rover hears no other and none hears it for duration_s; its own link goes on."""
        next(r for r in self._rovers if r.system_id == system_id).radio_cut_until_s = self._now_s() + duration_s

    def radio_up(self, system_id: int) -> bool:
        rover = next(r for r in self._rovers if r.system_id == system_id)
        return self._now_s() >= rover.radio_cut_until_s

    def _across(self, rover: _Rover) -> list[_Rover]:
        """The other rovers a frame from this one reaches over the radio."""
        now = self._now_s()
        if now < rover.radio_cut_until_s:
            return []
        return [r for r in self._rovers if r is not rover and now >= r.radio_cut_until_s]

    def pump(self) -> None:
        """Every autopilot's telemetry since the last pump to its own daemon and across the radio."""
        for rover in self._rovers:
            data = rover.autopilot_port.receive()
            if not data:
                continue
            rover.inbox += data
            for other in self._across(rover):
                other.inbox += data
                other.autopilot_port.send(data)

    def from_daemon(self, rover: _Rover, data: bytes) -> None:
        rover.autopilot_port.send(data)
        for other in self._across(rover):
            other.inbox += data
            other.autopilot_port.send(data)


class FleetLockstep:
    """The members' Locksteps advanced together: every vehicle a physics step in a fixed order, the router,
    then each daemon's turn."""

    def __init__(self, members: list[Lockstep], router: Router, step_vehicles: Callable[[float], None],
                 now_s: Callable[[], float]):
        self.members = members
        self.router = router
        self._step = step_vehicles
        self._now_s = now_s
        self.dt_s = members[0].dt_s

    def run_for(self, duration_s: float, until: Callable[[], bool] | None = None) -> None:
        end = self._now_s() + duration_s
        while self._now_s() < end - 1e-9 and not self.all_exited():
            self.advance()
            if until is not None and until():
                return

    def all_exited(self) -> bool:
        return all(m.daemon.exit_code is not None for m in self.members)

    def advance(self) -> None:
        self._step(self.dt_s)
        self.router.pump()
        for member in self.members:
            if member.daemon.exit_code is None:
                member.exchange()

    def shutdown(self) -> None:
        for member in self.members:
            if member.daemon.exit_code is None:
                member.shutdown()
