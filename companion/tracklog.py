"""The track log of one run: a CSV row per control tick and per event, flushed at least every FLUSH_EVERY_S
of the caller's clock, and a JSON summary at exit (companion.run_stats: per-POI visits and longest gap, time
avoiding, events; plus contacts and what the caller reports).

A simulation also tells the log where its body touched an obstacle (`contacts_at`: the mock's record of
each contact): every contact becomes a `contact:` event row, at the first row after it, saying which
obstacle of the [sim] list it was and where the rover stood (mission ENU), and the summary lists them all.

A recorder fed the caller's t_s: it reads no clock. A crash (even kill -9) loses at most the last
FLUSH_EVERY_S of rows: flushed rows are the kernel's, not the process's. The log is bounded: past
`max_bytes` track.csv becomes track.1.csv (track.1 becomes track.2 ..., the oldest beyond `keep` is
deleted) and a fresh track.csv starts with the header, so a daemon left running for weeks cannot fill its
disk. The summary covers the whole run.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Callable, Protocol, Sequence

from companion.config import Mission
from companion.patrol import Position, PositionTarget, State
from companion.run_stats import RunStats

COLUMNS = ("t_s", "lat", "lon", "east_m", "north_m", "yaw_deg", "speed_m_s", "mode", "armed", "state", "cell",
           "system", "sp_lat", "sp_lon", "sp_east_m", "sp_north_m", "contacts", "event")
FLUSH_EVERY_S = 0.5  # seconds of the caller's clock between flushes: what a crash can lose
MAX_BYTES = 64 * 2**20  # about 60 hours of 10 Hz rows per file
KEEP = 3  # rotated files kept beside track.csv


class ContactReport(Protocol):
    """One contact of a simulated body with an obstacle, as the simulation records it."""

    lat_deg: float  # where the rover stood
    lon_deg: float
    obstacle: int  # the obstacle's index in the world's list ([sim] obstacles)
    kind: str  # "polygon" or "circle"


def contact_text(place: dict) -> str:
    """The detail of a contact's event row: `obstacle 2 (polygon) at (4.01, -0.62)`."""
    return f"obstacle {place['obstacle']} ({place['kind']}) at ({place['east_m']:.2f}, {place['north_m']:.2f})"


class TrackLog:
    def __init__(self, directory: str | Path, mission: Mission, contacts: Callable[[], int] | None = None,
                 name: str = "track.csv", max_bytes: int = MAX_BYTES, keep: int = KEEP,
                 contacts_at: Callable[[], Sequence[ContactReport]] | None = None):
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.path = self.directory / name
        self.mission = mission
        self._frame = mission.frame
        self._contacts = contacts
        self._contact_reports = contacts_at
        self.contacts_at: list[dict] = []  # {t_s, east_m, north_m, obstacle, kind} of each contact logged
        self._max_bytes = max_bytes
        self._keep = keep
        self._last_flush_t_s: float | None = None
        self._open()
        self.stats = RunStats(mission)
        self.rows = 0
        self.reports: dict[str, Callable[[], object]] = {}  # more summary entries, read when it is written

    def row(self, t_s: float, pose: Position | None, mode: str, armed: bool, state: State, cell: str, system: str,
            target: PositionTarget | None, event: str = "") -> None:
        if self._contact_reports is not None:
            reports = self._contact_reports()
            while len(self.contacts_at) < len(reports):
                self._log_contact(reports[len(self.contacts_at)], t_s, pose, mode, armed, state, cell, system, target)
        self.stats.feed(t_s, pose, state, event)
        lat = lon = e = n = yaw = speed = ""
        if pose is not None:
            la, lo, _ = self._frame.to_geodetic(pose.east_m, pose.north_m)
            lat, lon = f"{la:.8f}", f"{lo:.8f}"
            e, n = f"{pose.east_m:.3f}", f"{pose.north_m:.3f}"
            yaw, speed = f"{math.degrees(pose.yaw_rad):.1f}", f"{pose.speed_m_s:.2f}"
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
        if self._last_flush_t_s is None or t_s - self._last_flush_t_s >= FLUSH_EVERY_S:
            self.flush()
            self._last_flush_t_s = t_s

    def _place(self, report: ContactReport, t_s: float | None) -> dict:
        e, n, _ = self._frame.to_enu(report.lat_deg, report.lon_deg)
        return {"t_s": None if t_s is None else round(t_s, 2), "east_m": round(float(e), 3),
                "north_m": round(float(n), 3), "obstacle": int(report.obstacle), "kind": str(report.kind)}

    def _log_contact(self, report: ContactReport, t_s: float, *row) -> None:
        place = self._place(report, t_s)
        self.contacts_at.append(place)
        self.stats.count_event("contact")
        self.row(t_s, *row, event=f"contact: {contact_text(place)}")

    def flush(self) -> None:
        self._fh.flush()

    def rotated_paths(self) -> list[Path]:
        """The rotated files that exist, newest first."""
        return [p for p in (self._rotated(k) for k in range(1, self._keep + 1)) if p.exists()]

    def _open(self) -> None:
        self._fh = open(self.path, "w", newline="", encoding="utf-8")
        self._csv = csv.writer(self._fh)
        self._chars = self._csv.writerow(COLUMNS)  # as many bytes, but for a rare non-ASCII event text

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
        self.stats.count_event(kind)

    def count_setpoint(self) -> None:
        self.stats.count_setpoint()

    def summary(self, extra: dict | None = None) -> dict:
        out = self.stats.summary()
        out["contacts"] = None if self._contacts is None else self._contacts()
        if self._contact_reports is not None:
            # A contact after the last row has no row, and no time on this log's clock.
            pending = self._contact_reports()[len(self.contacts_at):]
            out["contacts_at"] = self.contacts_at + [self._place(r, None) for r in pending]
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
