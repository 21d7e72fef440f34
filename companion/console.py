"""What the commands show a person on stderr: progress bars for long work, and the daemon's log lines.

Both stay out of the way when stderr is not a terminal: no bar in a pipe or a log file, and no timestamp
under systemd, whose journal stamps every line itself.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import threading
from typing import Callable, Iterator

LOGGER_NAME = "chaos_patrol"
LOG_LEVELS = ("debug", "info", "warning", "error")
POLL_PERIOD_S = 0.25


class Progress:
    """A bar over `total` units that callers move forward to an absolute position."""

    def __init__(self, total: float, desc: str, unit: str = "s"):
        from tqdm import tqdm

        self._bar = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, disable=not sys.stderr.isatty(),
                         dynamic_ncols=True, leave=False,
                         bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.0f}/{total:.0f} {unit} "
                                    "[{elapsed}<{remaining}]")
        self._done = 0.0

    def advance_to(self, position: float) -> None:
        position = min(position, self._bar.total)
        if position > self._done:
            self._bar.update(position - self._done)
            self._done = position

    @property
    def position(self) -> float:
        return self._done

    def close(self) -> None:
        self._bar.close()

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@contextlib.contextmanager
def polled_progress(total: float, desc: str, position: Callable[[], float], unit: str = "s") -> Iterator[Progress]:
    """A bar that follows `position()` from a background thread, for work that cannot report its own progress
    (the daemon running on a simulated clock)."""
    with Progress(total, desc, unit) as bar:
        stop = threading.Event()

        def follow() -> None:
            while not stop.wait(POLL_PERIOD_S):
                bar.advance_to(position())

        thread = threading.Thread(target=follow, name="progress", daemon=True)
        thread.start()
        try:
            yield bar
        finally:
            stop.set()
            thread.join()


def under_systemd() -> bool:
    """systemd sets JOURNAL_STREAM when stderr is connected to the journal."""
    return bool(os.environ.get("JOURNAL_STREAM"))


def configure_logging(level: str) -> None:
    """The daemon's log on stderr: `LEVEL event` under systemd, with a local timestamp otherwise."""
    handler = logging.StreamHandler(sys.stderr)
    fmt = "%(levelname)s %(message)s" if under_systemd() else "%(asctime)s %(levelname)s %(message)s"
    handler.setFormatter(logging.Formatter(fmt, datefmt="%H:%M:%S"))
    logger = logging.getLogger(LOGGER_NAME)
    logger.handlers[:] = [handler]
    logger.setLevel(level.upper())
    logger.propagate = False
