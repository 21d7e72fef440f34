"""Who has the vehicle: the pilot latch of safety invariant 1 (companion.safety).

Set when the pilot (or the autopilot's own failsafe) takes the vehicle from the daemon: a mode change away
from GUIDED/Offboard, a disarm, an autopilot reboot during the patrol. Cleared only when the pilot gives it
back: GUIDED/Offboard with the vehicle armed, seen as a change from a heartbeat that was not both. A HOLD
the daemon asked for itself is not a takeover. `had_control` remembers that a patrol has started, so that
arming (allowed only at the start of a patrol) is never repeated. The runtime persists the state so that
it survives daemon restarts.
"""

from __future__ import annotations

from dataclasses import dataclass

HOLD_MODE = "HOLD"  # the name both adapters give the hold mode (ArduPilot HOLD, PX4 AUTO/LOITER)
OWN_HOLD_WAIT_S = 5.0  # a HOLD seen this soon after the daemon asked for it is the daemon's own


@dataclass(frozen=True)
class LatchState:
    latched: bool = False
    reason: str = ""
    had_control: bool = False  # a patrol had started (and not ended with a clean stop)


class PilotLatch:
    def __init__(self, state: LatchState = LatchState()):
        self.latched = state.latched
        self.reason = state.reason
        self.had_control = state.had_control or state.latched
        self._ours = False  # the last heartbeat showed the vehicle in the daemon's hands
        self._seen = False
        self._hold_asked_s: float | None = None
        self._own_hold = False

    @property
    def state(self) -> LatchState:
        return LatchState(self.latched, self.reason, self.had_control)

    def asked_for_hold(self, t_s: float) -> None:
        self._hold_asked_s = t_s

    def patrol_ended(self) -> None:
        """A clean stop: the next start is a new patrol (unless the pilot holds the latch)."""
        if not self.latched:
            self.had_control = False

    def on_heartbeat(self, t_s: float, mode: str, in_control_mode: bool, armed: bool) -> str | None:
        """Update from a heartbeat; returns a line for the log when the latch changes."""
        if mode != HOLD_MODE:
            self._own_hold = False
        elif self._hold_asked_s is not None and t_s - self._hold_asked_s <= OWN_HOLD_WAIT_S:
            self._own_hold = True
        ours = armed and (in_control_mode or self._own_hold)
        was_ours, seen = self._ours, self._seen
        self._ours, self._seen = ours, True
        if self.latched:
            if ours and in_control_mode and seen and not was_ours:
                self.latched, self.reason, self.had_control = False, "", True
                return f"pilot gave control back in {mode}, armed"
            return None
        if ours:
            self.had_control = True
            return None
        if was_ours or (not seen and self.had_control):
            # Taken from us, or taken while the daemon was down after a patrol had started.
            why = "disarmed" if not armed else f"mode {mode}"
            self.latched, self.reason = True, f"pilot took over ({why})"
            return f"{self.reason}: nothing that moves, arms or selects a mode until the pilot gives " \
                   f"GUIDED/Offboard back with the vehicle armed"
        return None

    def on_reboot(self) -> str | None:
        self._ours = False
        if self.had_control and not self.latched:
            self.latched, self.reason = True, "autopilot rebooted during the patrol"
            return f"{self.reason}: waiting for the pilot to give GUIDED/Offboard back with the vehicle armed"
        return None
