"""What the daemon tells systemd (a `Type=notify` unit with `WatchdogSec=`).

- READY=1, once, when the daemon is ready: the mission file is valid (it was loaded), the link is open, and
  the autopilot has been heard (the patrol has left `connecting`).
- STATUS=, the line `systemctl status` shows: what the daemon waits for, or how the patrol is going.
- STOPPING=1 when it starts handing the rover back.
- WATCHDOG=1 every half watchdog timeout, only while its loops are alive: the control loop (the setpoint
  ticker) has ticked since the last look, and the link reader has handed what arrived to the patrol or is
  waiting for the link. Waiting is not a hang: a silent autopilot is the patrol's `link_lost`, which a
  restart would not mend. Until READY=1 systemd does not watch; the same pings then extend its start
  timeout (EXTEND_TIMEOUT_USEC), so that a daemon waiting for its autopilot is left to wait and a hung
  one is not.

The pings come from a thread of their own: a loop that blocks the event loop (a planner that never
returns, a write to a dying SD card) is then seen and named in the log, instead of silencing the watchdog
and the log together.
"""

from __future__ import annotations

import contextlib
import logging
import threading
from dataclasses import dataclass

from companion.console import LOGGER_NAME
from companion.patrol import State, Status
from companion.runtime.sd_notify import Notifier
from companion.runtime.status import describe

logger = logging.getLogger(LOGGER_NAME)

CONTROL_LOOP = "control loop"
LINK_READER = "link reader"
STATUS_REFRESH_S = 10.0  # the counts in STATUS= (visits, metres) are refreshed this often


@dataclass
class _Loop:
    last_s: float
    waiting: bool = False  # for input from outside, which may take as long as it takes


class Supervision:
    def __init__(self, notifier: Notifier | None, clock):
        """notifier: None outside systemd, and then nothing is sent; clock: the daemon's (now_s)."""
        self._notifier = notifier
        self._clock = clock
        now_s = clock.now_s()
        self._loops = {name: _Loop(now_s) for name in (CONTROL_LOOP, LINK_READER)}
        self._ready = False
        self._stopping = False
        self._status = ""
        self._status_key: tuple | None = None
        self._status_due_s = 0.0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # -- from the daemon's loops ------------------------------------------------------------------------

    def beat(self, loop: str) -> None:
        """`loop` has come round."""
        self._loops[loop].last_s = self._clock.now_s()

    @contextlib.contextmanager
    def waiting(self, loop: str):
        """`loop` waits for input from outside; when it arrives the loop must come round again in time."""
        state = self._loops[loop]
        state.waiting = True
        try:
            yield
        finally:
            state.last_s = self._clock.now_s()
            state.waiting = False

    def on_tick(self, now_s: float, status: Status, summary) -> None:
        """After each control tick: READY=1 once the autopilot is heard, and STATUS= when it changes."""
        if self._notifier is None or self._stopping:
            return  # once stopping, STATUS= keeps saying so
        key = (status.state, status.cell)
        if key == self._status_key and now_s < self._status_due_s:
            return
        self._status_key, self._status_due_s = key, now_s + STATUS_REFRESH_S
        ready = not self._ready and status.state not in (State.CONNECTING, State.STOPPING, State.STOPPED)
        self._ready = self._ready or ready
        self._send_status(describe(status, summary), *(["READY=1"] if ready else []))

    def say(self, text: str) -> None:
        """STATUS= while there is no patrol to describe yet (the mission is still being read)."""
        if self._notifier is not None and not self._stopping:
            self._send_status(text)

    def _send_status(self, text: str, *more: str) -> None:
        lines = [f"STATUS={text}"] if text != self._status else []
        self._status = text
        if lines or more:
            self._notifier.send(*lines, *more)

    def stopping(self) -> None:
        self._stopping = True
        if self._notifier is not None:
            self._notifier.send("STOPPING=1", "STATUS=stopping: handing the rover back")

    # -- the watchdog thread ----------------------------------------------------------------------------

    def start(self) -> None:
        if self._notifier is None or self._notifier.watchdog_s is None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._watch, name="systemd-watchdog", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        if self._thread is not None:
            self._stop.set()
            self._thread.join()
            self._thread = None

    def stalled(self, since_s: float) -> list[str]:
        """The loops that have neither come round since `since_s` nor are waiting for input."""
        return [name for name, loop in self._loops.items() if not loop.waiting and loop.last_s < since_s]

    def _watch(self) -> None:
        period_s = self._notifier.watchdog_s / 2
        extend = f"EXTEND_TIMEOUT_USEC={int(2 * period_s * 1e6)}"
        looked_s = self._clock.now_s()
        silent: list[str] = []
        while not self._stop.wait(period_s):
            now_s = self._clock.now_s()
            stalled = self.stalled(looked_s)
            looked_s = now_s
            if stalled:
                if stalled != silent:
                    logger.error("watchdog: the %s %s not come round for %.1f s: no watchdog ping, systemd will "
                                 "restart the daemon", " and the ".join(stalled), "have" if len(stalled) > 1 else "has",
                                 now_s - min(self._loops[name].last_s for name in stalled))
                silent = stalled
                continue
            if silent:
                logger.warning("watchdog: the %s came round again", " and the ".join(silent))
                silent = []
            self._notifier.send("WATCHDOG=1", *(() if self._ready else (extend,)))
