"""What a run did, from the rows of its track: distance driven, visits, time in each state, events and
setpoints counted. Sans-IO: fed the caller's t_s, it never reads a clock.

Its visits come from the rover's reported positions, counted by the rule every command uses
(companion.metrics.VISIT_RULE), not from the plan.
"""

from __future__ import annotations

import math
from collections import Counter

from companion.config import Mission
from companion.metrics import VISIT_RULE, VisitCounter
from companion.patrol import Position, State


class RunStats:
    def __init__(self, mission: Mission):
        self.mission = mission
        self._visits = VisitCounter([(p.name, p.east_m, p.north_m) for p in mission.pois], mission.visit_radius_m)
        self._events: Counter[str] = Counter()
        self._time_in_state: Counter[str] = Counter()
        self._last_row_t_s: float | None = None
        self._last_state = ""
        self._first_t_s: float | None = None
        self._distance_m = 0.0
        self._last_pose: Position | None = None
        self._setpoints = 0

    def feed(self, t_s: float, pose: Position | None, state: State, event: str = "") -> None:
        """One track row; event rows count for nothing but the run's start."""
        if self._first_t_s is None:
            self._first_t_s = t_s
        if event:
            return
        if self._last_row_t_s is not None:
            self._time_in_state[self._last_state] += t_s - self._last_row_t_s
        self._last_row_t_s, self._last_state = t_s, state.value
        if pose is not None:
            if self._last_pose is not None:
                self._distance_m += math.hypot(pose.east_m - self._last_pose.east_m,
                                               pose.north_m - self._last_pose.north_m)
            self._last_pose = pose
            self._visits.feed(t_s, pose.east_m, pose.north_m)

    def count_event(self, kind: str) -> None:
        self._events[kind] += 1

    def count_setpoint(self) -> None:
        self._setpoints += 1

    def summary(self) -> dict:
        duration = 0.0 if self._first_t_s is None or self._last_row_t_s is None else self._last_row_t_s - self._first_t_s
        return {
            "mission": self.mission.name,
            "duration_s": round(duration, 2),
            "distance_m": round(self._distance_m, 2),
            "visit_rule": VISIT_RULE,
            "pois": {s.name: {"visits": s.visits, "longest_gap_s": round(s.longest_gap_s, 2),
                              "first_visit_s": None if s.first_visit_s is None else round(s.first_visit_s, 2)}
                     for s in self._visits.stats()},
            "time_avoiding_s": round(self._time_in_state.get(State.AVOIDING.value, 0.0), 2),
            "time_in_state_s": {k: round(v, 2) for k, v in sorted(self._time_in_state.items())},
            "avoidance_events": self._events.get("avoid_start", 0),
            "setpoints_sent": self._setpoints,
            "events": dict(sorted(self._events.items())),
        }
