"""Command-line value types shared by the commands: each turns a bad value into a one-line reason.

argparse reports an `ArgumentTypeError` as `PROG: argument --name: reason`; companion.cli makes that the
only line printed, so every bad command line ends the same way as a bad mission file: one line, exit 2.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from companion.errors import UsageError

MAX_SEED = 2**63 - 1  # the seeds printed by companion.seeding fit here
MAX_SPEEDUP = 1000.0  # beyond this the daemon cannot keep a 10 Hz setpoint stream on simulated time


MAX_ROVERS = 8  # a lockstep fleet's cost grows with the square of its size: every daemon hears every autopilot


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def positive_seconds(text: str) -> float:
    """Seconds of patrol: finite and positive."""
    value = _number(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be a number of seconds > 0, got {text!r}")
    return value


def speedup_factor(text: str) -> float:
    """Simulated seconds per wall second."""
    value = _number(text)
    if not 0 < value <= MAX_SPEEDUP:
        raise argparse.ArgumentTypeError(f"must be > 0 and at most {MAX_SPEEDUP:g}, got {text!r}")
    return value


def seed_number(text: str) -> int:
    """A reproducible seed: the integers companion.seeding prints."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be between 0 and 2**63 - 1, got {text!r}")
    return value


def rover_count(text: str) -> int:
    """How many rovers a simulation runs: 1 to MAX_ROVERS."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number of rovers, got {text!r}") from None
    if not 1 <= value <= MAX_ROVERS:
        raise argparse.ArgumentTypeError(f"must be 1 to {MAX_ROVERS}, got {value}")
    return value


def system_id(text: str) -> int:
    """A MAVLink system id, 1-255."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a system id 1-255, got {text!r}") from None
    if not 1 <= value <= 255:
        raise argparse.ArgumentTypeError(f"must be a system id 1-255, got {value}")
    return value


def out_dir(text: str) -> Path:
    """An output directory that exists or can be made: not a file, and not under one."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a file, not a directory")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise argparse.ArgumentTypeError(f"cannot make {text}: {parent} is a file")
            break
    return path


def make_out_dir(path: Path) -> Path:
    """Create the output directory checked by `out_dir`; a failure (permissions, a full disk) is one line."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out: cannot make {path}: {exc.strerror}") from None
    return path


def add_qgc_plan_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--qgc-plan", metavar="FILE", help="also write the yard as a QGroundControl .plan: the POIs as "
                   "waypoints, the fence, the keep-outs (names, margins and cells under its \"chaosPatrol\" key)")


def write_qgc_plan(path: str | None, mission) -> None:
    """The --qgc-plan file, if asked for; a failure to write it is one line."""
    if path is None:
        return
    from companion.yard_files import plan_text

    try:
        Path(path).write_text(plan_text(mission), encoding="utf-8")
    except OSError as exc:
        raise UsageError(f"--qgc-plan: cannot write {path}: {exc.strerror}") from None
