"""The track log of one run: a CSV row per control tick and per event, flushed at least once a second, and a
JSON summary at exit (per-POI visits and longest gap, time avoiding, contacts, events).

A crash (even kill -9) loses at most the last FLUSH_EVERY_S of rows: flushed rows are the kernel's, not the
process's. The log is bounded: past `max_bytes` track.csv becomes track.1.csv (track.1 becomes track.2 ...,
the oldest beyond `keep` is deleted) and a fresh track.csv starts with the header, so a daemon left running
for weeks cannot fill its disk. The summary covers the whole run. Its visits come from the rover's reported
positions, counted by the rule every command uses (companion.metrics.VISIT_RULE), not from the
plan.
"""

from __future__ import annotations

import csv
import json
import math
import time
from collections import Counter
from pathlib import Path
from typing import Callable

from companion.config import Mission
from companion.metrics import VISIT_RULE, VisitCounter
from companion.patrol import Position, PositionTarget, State

COLUMNS = ("t_s", "lat", "lon", "east_m", "north_m", "yaw_deg", "speed_m_s", "mode", "armed", "state", "cell",
           "system", "sp_lat", "sp_lon", "sp_east_m", "sp_north_m", "contacts", "event")
FLUSH_EVERY_S = 0.5  # wall-clock seconds between flushes: what a crash can lose
MAX_BYTES = 64 * 2**20  # about 60 hours of 10 Hz rows per file
KEEP = 3  # rotated files kept beside track.csv


class TrackLog:
    def __init__(self, directory: str | Path, mission: Mission, contacts: Callable[[], int] | None = None,
                 name: str = "track.csv", max_bytes: int = MAX_BYTES, keep: int = KEEP):
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.path = self.directory / name
        self.mission = mission
        self._frame = mission.frame
        self._contacts = contacts
        self._max_bytes = max_bytes
        self._keep = keep
        self._open()
        self._visits = VisitCounter([(p.name, p.east_m, p.north_m) for p in mission.pois], mission.visit_radius_m)
        self._events: Counter[str] = Counter()
        self._time_in_state: Counter[str] = Counter()
        self._last_row_t_s: float | None = None
        self._last_state = ""
        self._first_t_s: float | None = None
        self._distance_m = 0.0
        self._last_pose: Position | None = None
        self._setpoints = 0
        self.rows = 0
        self.reports: dict[str, Callable[[], object]] = {}  # more summary entries, read when it is written

    def row(self, t_s: float, pose: Position | None, mode: str, armed: bool, state: State, cell: str, system: str,
            target: PositionTarget | None, event: str = "") -> None:
        if self._first_t_s is None:
            self._first_t_s = t_s
        if self._last_row_t_s is not None and not event:
            self._time_in_state[self._last_state] += t_s - self._last_row_t_s
        if not event:
            self._last_row_t_s, self._last_state = t_s, state.value
        lat = lon = e = n = yaw = speed = ""
        if pose is not None:
            la, lo, _ = self._frame.to_geodetic(pose.east_m, pose.north_m)
            lat, lon = f"{la:.8f}", f"{lo:.8f}"
            e, n = f"{pose.east_m:.3f}", f"{pose.north_m:.3f}"
            yaw, speed = f"{math.degrees(pose.yaw_rad):.1f}", f"{pose.speed_m_s:.2f}"
            if not event:
                if self._last_pose is not None:
                    self._distance_m += math.hypot(pose.east_m - self._last_pose.east_m,
                                                   pose.north_m - self._last_pose.north_m)
                self._last_pose = pose
                self._visits.feed(t_s, pose.east_m, pose.north_m)
        sp_lat = sp_lon = sp_e = sp_n = ""
        if target is not None:
            la, lo, _ = self._frame.to_geodetic(target.east_m, target.north_m)
            sp_lat, sp_lon = f"{la:.8f}", f"{lo:.8f}"
            sp_e, sp_n = f"{target.east_m:.3f}", f"{target.north_m:.3f}"
        contacts = "" if self._contacts is None else str(self._contacts())
        self._chars += self._csv.writerow((f"{t_s:.2f}", lat, lon, e, n, yaw, speed, mode, int(armed), state.value,
                                           cell, system, sp_lat, sp_lon, sp_e, sp_n, contacts, event))
        self.rows += 1
        if self._chars >= self._max_bytes:
            self._rotate()
        elif time.monotonic() - self._last_flush >= FLUSH_EVERY_S:
            self.flush()

    def flush(self) -> None:
        self._fh.flush()
        self._last_flush = time.monotonic()

    def rotated_paths(self) -> list[Path]:
        """The rotated files that exist, newest first."""
        return [p for p in (self._rotated(k) for k in range(1, self._keep + 1)) if p.exists()]

    def _open(self) -> None:
        self._fh = open(self.path, "w", newline="", encoding="utf-8")
        self._csv = csv.writer(self._fh)
        self._chars = self._csv.writerow(COLUMNS)  # as many bytes, but for a rare non-ASCII event text
        self._last_flush = time.monotonic()

    def _rotated(self, k: int) -> Path:
        return self.path.with_name(f"{self.path.stem}.{k}{self.path.suffix}")

    def _rotate(self) -> None:
        self._fh.close()
        self._rotated(self._keep).unlink(missing_ok=True)
        for k in range(self._keep - 1, 0, -1):
            if self._rotated(k).exists():
                self._rotated(k).rename(self._rotated(k + 1))
        self.path.rename(self._rotated(1))
        self._open()

    def count_event(self, kind: str) -> None:
        self._events[kind] += 1

    def count_setpoint(self) -> None:
        self._setpoints += 1

    def summary(self, extra: dict | None = None) -> dict:
        duration = 0.0 if self._first_t_s is None or self._last_row_t_s is None else self._last_row_t_s - self._first_t_s
        out = {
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
            "contacts": None if self._contacts is None else self._contacts(),
        }
        out.update({name: report() for name, report in self.reports.items()})
        if extra:
            out.update(extra)
        return out

    def close(self, extra: dict | None = None) -> dict:
        """Flush and close the CSV, write summary.json next to it; returns the summary."""
        summary = self.summary(extra)
        self._fh.flush()
        self._fh.close()
        (self.directory / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
        return summary
