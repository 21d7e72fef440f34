"""The byte queue a sans-IO codec fills and the runtime empties, with the companion's own HEARTBEAT."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink2


class Outbox:
    """Frames packed by `self.mav` (set by the codec), in the order they were packed: on a signed link they
    must leave in the order they were signed, or the autopilot refuses the earlier ones as replays."""

    def __init__(self) -> None:
        self._out = bytearray()

    def take_output(self) -> bytes:
        out, self._out = bytes(self._out), bytearray()
        return out

    def _send(self, msg) -> None:
        self._out += msg.pack(self.mav)

    def heartbeat(self) -> None:
        """Queue our HEARTBEAT, as an onboard controller, behind what is queued already."""
        self._send(self.mav.heartbeat_encode(mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_AUTOPILOT_INVALID, 0,
                                             0, mavlink2.MAV_STATE_ACTIVE))
