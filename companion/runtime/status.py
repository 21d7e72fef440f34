"""The daemon's log lines for a person: every event as `kind: detail` at a level that says how much it
matters, and a periodic one-line status (state, cell, POIs visited, distance driven).

They go to Python's logging under `chaos_patrol`; `chaos-patrol run` sends that to stderr, where journald
or a terminal shows it. Without a handler (tests, the library used on its own) nothing is printed.
"""

from __future__ import annotations

import logging

from companion.patrol import State, Status

logger = logging.getLogger("chaos_patrol")
logger.addHandler(logging.NullHandler())

WAITING_PERIOD_S = 5.0  # while nothing moves, say what the daemon waits for this often
STATUS_PERIOD_S = 60.0  # while patrolling, one status line this often
WAITING = {State.CONNECTING: "waiting for a HEARTBEAT from the autopilot",
           State.WAITING_FIX: "waiting for a 3-D GPS fix and the EKF origin",
           State.ENGAGING: "waiting to take control (GUIDED / Offboard, armed)",
           State.PAUSED: "paused: another mode is selected; waiting for GUIDED / Offboard again",
           State.LINK_LOST: "link lost: waiting for the autopilot's HEARTBEAT again"}
EVENT_LEVELS = {"ack": logging.DEBUG, "plan_segment": logging.DEBUG, "plan_reseed": logging.DEBUG,
                "plan_fence_steer": logging.DEBUG, "range_stale": logging.WARNING, "reboot": logging.WARNING,
                "refused": logging.WARNING, "far_behind": logging.WARNING,
                "autopilot_avoidance": logging.WARNING, "yard_failed": logging.WARNING, "yard_invalid": logging.ERROR}
WORRYING_STATES = (State.LINK_LOST.value,)


def log_event(kind: str, detail: str) -> None:
    level = EVENT_LEVELS.get(kind, logging.INFO)
    if kind == "state" and detail.split(":")[0].split(" -> ")[-1] in WORRYING_STATES:
        level = logging.WARNING
    logger.log(level, "%s: %s", kind, detail)


def describe(status: Status, summary) -> str:
    """What the daemon waits for, or how the patrol is going; summary: as for StatusLine.maybe_log."""
    waiting = WAITING.get(status.state)
    if waiting is not None:
        return waiting
    s = summary()
    visited = sum(1 for p in s["pois"].values() if p["visits"] > 0)
    cell = f", cell {status.cell}" if status.cell else ""
    return (f"{status.state.value}{cell}, {visited} of {len(s['pois'])} POIs visited, {s['distance_m']:.0f} m driven, "
            f"{s['avoidance_events']} avoidance(s)")


class StatusLine:
    """Decides when the periodic line is due and words it."""

    def __init__(self):
        self._next_s: float | None = None
        self._state: State | None = None

    def maybe_log(self, now_s: float, status: Status, summary) -> None:
        """summary: a callable returning the track log's summary (visits, distance), read only when due."""
        if status.state != self._state:
            # A change is logged by itself; the clock restarts only between waiting and driving, so that
            # avoidances every few seconds do not silence the periodic line.
            restart = self._state is None or self._period(status.state) != self._period(self._state)
            self._state = status.state
            if restart:
                self._next_s = now_s + self._period(status.state)
                return
        if now_s < self._next_s:
            return
        self._next_s = now_s + self._period(status.state)
        text = describe(status, summary)
        logger.info("%s", text if status.state in WAITING else f"status: {text}")

    @staticmethod
    def _period(state: State) -> float:
        return WAITING_PERIOD_S if state in WAITING else STATUS_PERIOD_S
