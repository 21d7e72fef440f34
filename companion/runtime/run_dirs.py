"""Run directories under `[vehicle] log_dir`: `run-000042-20250601-120000/`, one per start of the daemon.

Most companion computers have no real-time clock, so the time a run starts at is whatever the board booted
with, and two starts can fall in one second. The number in front is what makes a run's name unique and
orders the runs: a counter kept in the log directory (`run-counter`), advanced under an exclusive lock, never
below the highest number already on disk, and the directory is created with mkdir, which fails rather than
reuse a name. The time after it is a hint for a person, in local time.
"""

from __future__ import annotations

import fcntl
import os
import re
import time
from pathlib import Path

COUNTER_FILE = "run-counter"
NUMBER_DIGITS = 6  # names sort by number as text up to a million runs; `latest_run` compares numbers anyway
RUN_NAME = re.compile(r"run-(\d+)-\d{8}-\d{6}")
TIME_FORMAT = "%Y%m%d-%H%M%S"


def claim_run_dir(log_dir: str | Path, local_time=time.localtime) -> Path:
    """Create and return the next run directory; OSError when the log directory cannot be written."""
    log_dir = Path(log_dir)
    log_dir.mkdir(parents=True, exist_ok=True)
    fd = os.open(log_dir / COUNTER_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)  # two daemons starting at once take turns; released when fd closes
        number = max(_counter_value(fd), _highest_number(log_dir)) + 1
        stamp = time.strftime(TIME_FORMAT, local_time())
        while True:
            path = log_dir / f"run-{number:0{NUMBER_DIGITS}d}-{stamp}"
            try:
                path.mkdir()
                break
            except FileExistsError:  # a copied-in or hand-made directory: never write into it
                number += 1
        # The same width every time, written in place: the lock stays on this file (a replaced file would
        # leave a waiting process locking the old one), and a torn write is caught by the directories.
        text = f"{number:020d}\n".encode("ascii")
        os.pwrite(fd, text, 0)
        os.ftruncate(fd, len(text))
        os.fsync(fd)  # boards lose power: the number must outlive the run it names
    finally:
        os.close(fd)
    return path


def run_number(path: str | Path) -> int | None:
    """The number of a run directory's name, None for anything else."""
    match = RUN_NAME.fullmatch(Path(path).name)
    return int(match.group(1)) if match else None


def runs(log_dir: str | Path) -> list[Path]:
    """The run directories in `log_dir`, oldest first (by number: the times in the names may go backwards)."""
    return sorted((p for p in Path(log_dir).iterdir() if p.is_dir() and run_number(p) is not None), key=run_number)


def latest_run(log_dir: str | Path) -> Path | None:
    found = runs(log_dir)
    return found[-1] if found else None


def _counter_value(fd: int) -> int:
    text = os.pread(fd, 64, 0).decode("ascii", errors="replace").strip()
    return int(text) if text.isdigit() else 0


def _highest_number(log_dir: Path) -> int:
    return max((n for n in map(run_number, log_dir.iterdir()) if n is not None), default=0)
