"""One MAVLink channel of the mock rover: a codec of its own, its stream rates, and link faults.

A Port is transport-free: bytes in with `send`, bytes out with `receive`. The socket server feeds ports
from sockets; lockstep tests call `send`/`receive` directly. Loss, delay and cuts are applied per
MAVLink message against the rover's simulated clock.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

if TYPE_CHECKING:
    from .rover import MockRover

# Unsigned messages a signing autopilot still accepts: radio status from a telemetry radio.
UNSIGNED_ALLOWED = frozenset({mavlink2.MAVLINK_MSG_ID_RADIO_STATUS, mavlink2.MAVLINK_MSG_ID_RADIO})


@dataclass
class LinkFaults:
    loss_probability: float = 0.0
    delay_s: float = 0.0
    cut_until_s: float = -math.inf


class Port:
    def __init__(self, rover: "MockRover", name: str):
        self.rover = rover
        self.name = name
        self.faults = LinkFaults()
        self.codec = mavlink2.MAVLink(file=None, srcSystem=rover.config.system_id, srcComponent=1)
        self.codec.robust_parsing = True
        key = rover.config.signing_key
        if key is not None:
            self.codec.signing.secret_key = key
            self.codec.signing.sign_outgoing = True
            self.codec.signing.link_id = 0
            # Signing timestamps are wall-clock (10 us units since 2015-01-01) because receivers
            # reject streams that look older than their own clock, whatever the simulated time.
            self.codec.signing.timestamp = int((time.time() - 1420070400) * 1e5)
            self.codec.signing.allow_unsigned_callback = lambda _mav, msg_id: msg_id in UNSIGNED_ALLOWED
        self.rejected_unsigned = 0
        self._rx_bytes = bytearray()
        self._inbound: deque = deque()  # (deliver_at_s, message)
        self._outbound: deque = deque()  # (deliver_at_s, bytes)
        self.intervals_s: dict[str, float | None] = {}
        self.next_due_s: dict[str, float] = {}

    # -- the client side --------------------------------------------------------------------------
    def send(self, data: bytes) -> None:
        """Bytes from a ground station or companion to the rover; handled on the next rover.step."""
        self._rx_bytes += data

    def receive(self) -> bytes:
        """Everything the rover sent to this port that has arrived by now (after any delay fault)."""
        now = self.rover.now_s
        out = bytearray()
        while self._outbound and self._outbound[0][0] <= now:
            out += self._outbound.popleft()[1]
        return bytes(out)

    # -- the rover side ---------------------------------------------------------------------------
    def _link_drops(self, now_s: float) -> bool:
        f = self.faults
        if now_s < f.cut_until_s:
            return True
        return f.loss_probability > 0 and self.rover.link_rng.random() < f.loss_probability

    def poll(self, now_s: float) -> list:
        """Parse received bytes and return the messages due for handling at now_s."""
        if self._rx_bytes:
            data, self._rx_bytes = bytes(self._rx_bytes), bytearray()
            before = self.codec.signing.reject_count
            for msg in self.codec.parse_buffer(data) or ():
                if msg.get_type() == "BAD_DATA" or self._link_drops(now_s):
                    continue
                self._inbound.append((now_s + self.faults.delay_s, msg))
            self.rejected_unsigned += self.codec.signing.reject_count - before
        due = []
        while self._inbound and self._inbound[0][0] <= now_s:
            due.append(self._inbound.popleft()[1])
        return due

    def emit(self, msg, now_s: float) -> None:
        """Encode and queue one message from the rover (component 1) to this port."""
        buf = msg.pack(self.codec)
        self.codec.seq = (self.codec.seq + 1) % 256
        if self._link_drops(now_s):
            return
        self._outbound.append((now_s + self.faults.delay_s, buf))

    def reset_streams(self, defaults: dict[str, float | None], now_s: float) -> None:
        self.intervals_s = dict(defaults)
        self.next_due_s = {name: now_s for name in defaults}
