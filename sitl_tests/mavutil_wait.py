"""Waiting for a message with a mavutil client, shared by the socket tests."""

from __future__ import annotations

import time


def wait_for(m, kind: str, timeout_s: float, cond=lambda msg: True, poll_s: float = 0.5):
    """The first `kind` message satisfying cond within timeout_s, else None."""
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        msg = m.recv_match(type=kind, blocking=True, timeout=min(left, poll_s))
        if msg is not None and cond(msg):
            return msg
    return None
