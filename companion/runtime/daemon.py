"""The daemon's plumbing, with no I/O of its own: adapter events to the patrol, intents to the adapter, rows and
events to the track log. The asyncio shell (shell.py) and the lockstep driver (lockstep.py) both drive it,
so tests run exactly the code a rover runs.
"""

from __future__ import annotations

import numpy as np

from companion.adapters import LinkNote
from companion.config import Mission
from companion.patrol import MOTION_INTENTS, Exit, Note, Patrol, PatrolConfig, ShutdownRequested, Tick
from companion.tracklog import TrackLog


class Daemon:
    def __init__(self, mission: Mission, adapter, log: TrackLog, rng: np.random.Generator, prestream: bool):
        self.mission = mission
        self.adapter = adapter
        self.log = log
        log.reports["input_dropped"] = adapter.input_report
        self.patrol = Patrol(mission, rng, PatrolConfig.from_mission(mission, prestream))
        self.exit_code: int | None = None
        self._mode = ""
        self._armed = False

    def on_events(self, events, now_s: float) -> None:
        for event in events:
            if isinstance(event, LinkNote):
                self._log_event(now_s, event.kind, event.detail)
                continue
            mode = getattr(event, "mode", None)
            if mode is not None:
                self._mode, self._armed = mode, event.armed
            self._run(self.patrol.handle(event), now_s)

    def on_tick(self, now_s: float) -> None:
        self._run(self.patrol.handle(Tick(now_s)), now_s)
        self._row(now_s)

    def shutdown(self, now_s: float) -> None:
        self._run(self.patrol.handle(ShutdownRequested(now_s)), now_s)

    def _run(self, intents, now_s: float) -> None:
        for intent in intents:
            if isinstance(intent, Note):
                self._log_event(intent.t_s, intent.kind, intent.detail)
            elif isinstance(intent, Exit):
                self.exit_code = intent.code
            else:
                if isinstance(intent, MOTION_INTENTS):
                    self.log.count_setpoint()
                self.adapter.execute(intent, int(now_s * 1000))

    def _row(self, now_s: float, event: str = "") -> None:
        status = self.patrol.status
        self.log.row(now_s, self.patrol.pose, self._mode, self._armed, status.state, status.cell, status.system,
                     status.target, event)

    def _log_event(self, t_s: float, kind: str, detail: str) -> None:
        self.log.count_event(kind)
        self._row(t_s, f"{kind}: {detail}")
