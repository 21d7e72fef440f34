"""What the real-autopilot tier reads back from a `chaos-patrol run` against a SITL: the daemon's track.csv
and summary.json, and the cross-track error of its patrol stretches."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from sitl_tests import tracking
from sitl_tests.tracking import SETTLE_S

# ArduPilot Rover custom modes; PX4 custom_mode values (main << 16 | sub << 24) and DO_SET_MODE (main, sub).
AP_MANUAL, AP_HOLD, AP_GUIDED = 0, 4, 15
PX4_OFFBOARD, PX4_HOLD = 6 << 16, (4 << 16) | (3 << 24)
PX4_OFFBOARD_CMD, PX4_HOLD_CMD = (6, 0), (4, 3)


def track(run_dir: Path) -> list[dict]:
    """Every row of track.csv, ticks and events."""
    with open(run_dir / "track.csv", newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def summary(run_dir: Path) -> dict:
    return json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))


def events(rows: list[dict], prefix: str = "") -> list[tuple[float, str]]:
    return [(float(r["t_s"]), r["event"]) for r in rows if r["event"] and r["event"].startswith(prefix)]


def first_event_s(rows: list[dict], prefix: str, after_s: float = -math.inf) -> float:
    found = [t for t, _ in events(rows, prefix) if t > after_s]
    assert found, f"no '{prefix}' event in track.csv; its events: {[e for _, e in events(rows)][-20:]}"
    return found[0]


def ticks(rows: list[dict], start_s: float = -math.inf, end_s: float = math.inf) -> list[dict]:
    return [r for r in rows if not r["event"] and start_s <= float(r["t_s"]) < end_s]


def commanded(rows: list[dict]) -> list[dict]:
    """Tick rows on which the daemon sent a position target."""
    return [r for r in ticks(rows) if r["sp_east_m"]]


def cross_track_p95_m(run_dir: Path, settle_s: float = SETTLE_S) -> float:
    """p95 distance from the rover to the setpoints' polyline over every patrol stretch, each stretch's first
    settle_s left out."""
    errors = tracking.settled_errors_m(run_dir / "track.csv", settle_s)
    assert len(errors), "no patrol stretch long enough to judge tracking"
    return float(np.percentile(errors, 95))
