"""The daemon's plumbing: adapter events to the patrol, intents through the safety gate to the adapter,
rows and events to the track log. The asyncio shell (shell.py) and the lockstep driver (lockstep.py) both
drive it, so tests run exactly the code a rover runs. Its state on disk is the pilot latch and the learned
yard, through an injected LatchStore and LearnedStore.
"""

from __future__ import annotations

import math

import numpy as np

from companion.adapters import LinkNote
from companion.config import Mission
from companion.avoidance import STOP
from companion.fleet import PeerIntent, mission_digest
from companion.adapters.fleet_link import ANNOUNCE_PERIOD_S
from companion.patrol import (MOTION_INTENTS, Exit, Note, Patrol, PatrolConfig, RequestHold, ShutdownRequested, State,
                              Status, Tick, fleet_picture)
from companion.pilot_latch import LatchState
from companion.runtime.status import StatusLine, log_event
from companion.safety import Gate
from companion.tracklog import TrackLog


class Daemon:
    def __init__(self, mission: Mission, adapter, log: TrackLog, rng: np.random.Generator, prestream: bool,
                 latch_store=None, learned_store=None):
        self.mission = mission
        self.adapter = adapter
        self.log = log
        log.reports["input_dropped"] = adapter.input_report
        self._latch_store = latch_store
        latch = latch_store.load() if latch_store is not None else LatchState()
        self._learned_store = learned_store if mission.obstacles.learn else None
        learned, unreadable = (frozenset(), None) if self._learned_store is None else \
            self._learned_store.load(mission.frame)
        self.patrol = Patrol(mission, rng, PatrolConfig.from_mission(mission, prestream), latch, learned)
        self._saved_learned = self.patrol.learned.revision
        v = mission.vehicle
        fleet = mission.fleet
        self.gate = Gate(mission.fence, mission.speed_m_s, v.arm, v.engage, latch, fleet_picture(mission),
                         fleet.separation_m if fleet else 0.0)
        self._digest = mission_digest(mission) if fleet else 0
        self._announced_s = -math.inf
        self._strangers: dict[int, int] = {}  # member system id -> the other mission digest it last announced
        self._saved_latch = latch
        self.exit_code: int | None = None
        self._mode = ""
        self._armed = False
        self._status_line = StatusLine()
        self._gate_reason = ""
        if unreadable:
            self._log_event(0.0, "learned_unreadable", unreadable)
        elif learned:
            self._log_event(0.0, "learned", f"{len(learned)} cell(s) of obstacles learned in earlier runs, from "
                                            f"{learned_store.path}")
        if latch.latched:
            self._log_event(0.0, "pilot", f"{latch.reason} (from an earlier run): waiting for the pilot to give "
                                          f"GUIDED/Offboard back with the vehicle armed")

    def on_events(self, events, now_s: float) -> None:
        for event in events:
            if isinstance(event, LinkNote):
                self._log_event(now_s, event.kind, event.detail)
                continue
            if isinstance(event, PeerIntent) and event.mission_digest != self._digest:
                self._refuse_intent(event, now_s)
                continue
            mode = getattr(event, "mode", None)
            if mode is not None:
                self._mode, self._armed = mode, event.armed
            change = self.gate.observe(event)
            if change:
                self._log_event(now_s, "gate_latch", change)
            self._run(self.patrol.handle(event), now_s)
        self._save_latch()

    def on_tick(self, now_s: float) -> None:
        if self.exit_code is not None:
            return  # stopped: the shell is winding down, nothing more to command or log
        self._run(self.patrol.handle(Tick(now_s)), now_s)
        self._announce(now_s)
        if (self.patrol.learned_revision or 0) > self._saved_learned:  # revisions only grow
            self._save_learned(now_s)
        status = self.patrol.status  # worked out once: the row and the status line read the same instant
        self._row(now_s, status=status)
        self._status_line.maybe_log(now_s, status, self.log.summary)

    def _announce(self, now_s: float) -> None:
        """Tell the fleet the cell patrolled, about once a second, while patrolling: a rover paused, handed
        back or without a fix claims nothing, and the others see its claim lapse after silence_s."""
        if self.mission.fleet is None or self.patrol.state not in (State.PATROLLING, State.AVOIDING):
            return
        if now_s - self._announced_s < ANNOUNCE_PERIOD_S - 1e-9:
            return
        self._announced_s = now_s
        self.adapter.announce(self._digest, self.patrol.cell)

    def _refuse_intent(self, event: PeerIntent, now_s: float) -> None:
        """A member announcing a cell of another mission: never obeyed, logged once per digest it announces."""
        if self._strangers.get(event.system_id) == event.mission_digest:
            return
        self._strangers[event.system_id] = event.mission_digest
        self._log_event(now_s, "fleet_refused", f"rover {event.system_id} patrols another mission (digest "
                                                f"{event.mission_digest:#010x}, ours {self._digest:#010x}): its "
                                                f"cells are ignored")

    def brake(self, now_s: float) -> None:
        """Stop the rover where it is, as far as the gate allows (another mission is about to take over)."""
        self._send(STOP, now_s)

    def note(self, t_s: float, kind: str, detail: str) -> None:
        """A line for the log and the track log from outside the patrol (the yard read from the autopilot)."""
        self._log_event(t_s, kind, detail)

    def shutdown(self, now_s: float) -> None:
        self._run(self.patrol.handle(ShutdownRequested(now_s)), now_s)
        if self.patrol.learned.revision > self._saved_learned:
            self._save_learned(now_s)  # what was learned since the planner last took it

    def emergency_hold(self, now_s: float) -> None:
        """The daemon itself failed: brake and ask for HOLD once, as far as the gate allows, and log it."""
        self._log_event(now_s, "fault", "daemon error: braking and asking for HOLD")
        for intent in (STOP, RequestHold()):
            try:
                self._send(intent, now_s)
            except Exception:  # noqa: BLE001 - the error that brought us here is what gets reported
                pass

    def _run(self, intents, now_s: float) -> None:
        for intent in intents:
            if isinstance(intent, Note):
                self._log_event(intent.t_s, intent.kind, intent.detail)
            elif isinstance(intent, Exit):
                self.exit_code = intent.code
                if intent.code == 0:
                    self.gate.latch.patrol_ended()
                self._save_latch()
            else:
                self._send(intent, now_s)

    def _send(self, intent, now_s: float) -> None:
        verdict = self.gate.check(intent, now_s)
        if verdict.reason != self._gate_reason:
            # Log when the gate starts or stops changing intents, not at every tick in between.
            if verdict.reason:
                self._log_event(now_s, "gate", verdict.reason)
            self._gate_reason = verdict.reason
        if verdict.intent is None:
            return
        if isinstance(verdict.intent, MOTION_INTENTS):
            self.log.count_setpoint()
        self.adapter.execute(verdict.intent, int(now_s * 1000))

    def _save_latch(self) -> None:
        state = self.gate.latch.state
        if self._latch_store is not None and state != self._saved_latch:
            self._latch_store.save(state)
            self._saved_latch = state

    def _save_learned(self, now_s: float) -> None:
        self._saved_learned = self.patrol.learned.revision
        if self._learned_store is None:
            return
        try:
            self._learned_store.save(self.patrol.learned.learned_cells, self.mission.frame)
        except OSError as exc:
            self._log_event(now_s, "learned_unsaved", f"cannot write {self._learned_store.path}: {exc.strerror}; "
                                                      f"the next run learns afresh")

    def _row(self, now_s: float, event: str = "", status: Status | None = None) -> None:
        status = self.patrol.status if status is None else status
        self.log.row(now_s, self.patrol.pose, self._mode, self._armed, status.state, status.cell, status.system,
                     status.target, event)

    def _log_event(self, t_s: float, kind: str, detail: str) -> None:
        self.log.count_event(kind)
        log_event(kind, detail)
        self._row(t_s, f"{kind}: {detail}")
