"""A minimal lockstep MAVLink client on a memory port: encode with pymavlink, step the rover, collect.

For tests and benchmarks that drive the mock without sockets; not a model of any real ground station.
"""

from __future__ import annotations

from collections import defaultdict

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from .rover import MockRover


class LockstepClient:
    def __init__(self, rover: MockRover, system_id: int = 255, component_id: int = 190,
                 signing_key: bytes | None = None):
        self.rover = rover
        self.port = rover.open_memory_port(f"client{system_id}.{component_id}")
        self.mav = mavlink2.MAVLink(file=None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        if signing_key is not None:
            self.mav.signing.secret_key = signing_key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = self.port.codec.signing.timestamp
        self.received: dict[str, list] = defaultdict(list)
        self.log: list = []  # (rover.now_s, message) in arrival order

    def send(self, msg) -> None:
        self.port.send(msg.pack(self.mav))
        self.mav.seq = (self.mav.seq + 1) % 256

    def pump(self) -> list:
        new = [m for m in (self.mav.parse_buffer(self.port.receive()) or []) if m.get_type() != "BAD_DATA"]
        for m in new:
            self.received[m.get_type()].append(m)
            self.log.append((self.rover.now_s, m))
        return new

    def run(self, duration_s: float, dt_s: float = 0.1) -> None:
        """Step the rover for duration_s, collecting everything it sends."""
        end = self.rover.now_s + duration_s
        while self.rover.now_s < end - 1e-9:
            self.rover.step(min(dt_s, end - self.rover.now_s))
            self.pump()

    def last(self, kind: str):
        got = self.received.get(kind)
        return got[-1] if got else None

    def goto(self, east_m: float, north_m: float, type_mask: int = 0x0DFC,
             frame: int = mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT) -> None:
        """SET_POSITION_TARGET_GLOBAL_INT at a point in metres east/north of home (position only by default)."""
        lat, lon, _ = self.rover.frame.to_geodetic(east_m, north_m)
        self.send(self.mav.set_position_target_global_int_encode(
            0, self.rover.config.system_id, 1, frame, type_mask, int(round(lat * 1e7)), int(round(lon * 1e7)),
            0, 0, 0, 0, 0, 0, 0, 0, 0))

    def command(self, command: int, *params: float, target_component: int = 1):
        """COMMAND_LONG, step until answered, and return the matching (final) COMMAND_ACK, or None."""
        p = list(params) + [0.0] * (7 - len(params))
        self.send(self.mav.command_long_encode(self.rover.config.system_id, target_component, command, 0, *p))
        return self._await_ack(command)

    def command_int(self, command: int, frame: int, params: tuple = (), x: int = 0, y: int = 0, z: float = 0.0):
        p = list(params) + [0.0] * (4 - len(params))
        self.send(self.mav.command_int_encode(self.rover.config.system_id, 1, frame, command, 0, 0, *p, x, y, z))
        return self._await_ack(command)

    def _await_ack(self, command: int, timeout_s: float = 1.0):
        """The last matching COMMAND_ACK of the first step that brings one: PX4 answers DO_SET_MODE twice,
        ACCEPTED and then the real result."""
        end = self.rover.now_s + timeout_s
        while self.rover.now_s < end:
            self.rover.step(0.02)
            acks = [m for m in self.pump() if m.get_type() == "COMMAND_ACK" and m.command == command]
            if acks:
                return acks[-1]
        return None
