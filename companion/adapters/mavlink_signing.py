"""MAVLink 2 signing on pymavlink's codec: outgoing frames signed, incoming ones verified. Sans-IO.

pymavlink advances a stream's timestamp before it compares the signature, so one forged frame with a
timestamp far in the future would make every later genuine frame of that stream look like a replay. Here the
signature is checked first. With `require`, unsigned input is dropped except RADIO_STATUS and RADIO, which a
telemetry radio injects unsigned (ArduPilot and PX4 accept them the same way); a wrong signature is always
dropped.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from companion.adapters.framing import ResyncingMAVLink

UNSIGNED_ALLOWED = frozenset({mavlink2.MAVLINK_MSG_ID_RADIO_STATUS, mavlink2.MAVLINK_MSG_ID_RADIO})
SIGNATURE_BYTES = 6


@dataclass
class SigningSetup:
    key: bytes
    require: bool
    timestamp: int  # the first timestamp to sign with: at least the wall clock and the last one used
    streams: dict[tuple[int, int, int], int] = field(default_factory=dict)  # last accepted, per stream


class SigningMAVLink(ResyncingMAVLink):
    """pymavlink's MAVLink 2 codec that checks a signature before trusting its timestamp."""

    def __init__(self, *args, signing: SigningSetup | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self._signature_failed = False
        if signing is not None:
            s = self.signing
            s.secret_key = signing.key
            s.sign_outgoing = True
            s.timestamp = signing.timestamp
            s.stream_timestamps = dict(signing.streams)
            require = signing.require

            def allow_unsigned(_mav, msg_id: int) -> bool:
                failed, self._signature_failed = self._signature_failed, False
                return msg_id in UNSIGNED_ALLOWED or not (require or failed)

            s.allow_unsigned_callback = allow_unsigned

    def check_signature(self, msgbuf, srcSystem, srcComponent) -> bool:
        digest = hashlib.sha256(self.signing.secret_key + bytes(msgbuf[:-SIGNATURE_BYTES])).digest()
        ok = digest[:SIGNATURE_BYTES] == bytes(msgbuf[-SIGNATURE_BYTES:]) and \
            super().check_signature(msgbuf, srcSystem, srcComponent)
        self._signature_failed = not ok
        return ok

    @property
    def rejected(self) -> int:
        """Input dropped for a missing or wrong signature."""
        return self.signing.reject_count

    def timestamps(self) -> tuple[int, dict[tuple[int, int, int], int]]:
        """What to persist: the next timestamp to sign with and the last one accepted per stream."""
        return self.signing.timestamp, dict(self.signing.stream_timestamps)
