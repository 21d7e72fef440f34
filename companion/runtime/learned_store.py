"""The learned yard on disk: one JSON file per mission beside the run logs (`[vehicle] log_dir`), so the next
run of the mission starts with the obstacles the last one learned (companion.learned_yard).

Written as a temporary file, flushed to disk, then renamed over the old one, and the directory synced: a
crash or a power cut mid-write leaves the old file or the new one, never a mix. A file that cannot be read
anyway (torn by another tool, edited by hand) is reported in one line and ignored: the rover learns afresh.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

from companion.learned_yard import cells_from_record, to_record
from geo.enu import LocalFrame

FILE_PREFIX = "learned-yard-"


def file_name(mission_name: str) -> str:
    """The mission's file: its name with anything but letters, digits, '.', '_' and '-' made '-'."""
    return f"{FILE_PREFIX}{re.sub(r'[^A-Za-z0-9._-]+', '-', mission_name).strip('-.') or 'mission'}.json"


class LearnedStore:
    def __init__(self, directory: str | Path, mission_name: str):
        self.path = Path(directory) / file_name(mission_name)
        self._mission_name = mission_name

    def load(self, frame: LocalFrame) -> tuple[frozenset[tuple[int, int]], str | None]:
        """(the learned cells in this frame, None) or, for a file that cannot be used, (no cells, why)."""
        try:
            text = self.path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return frozenset(), None
        except (OSError, UnicodeDecodeError) as exc:
            return frozenset(), f"{self.path}: cannot read it ({getattr(exc, 'strerror', None) or exc}): ignored, learning afresh"
        try:
            return cells_from_record(json.loads(text), frame), None
        except json.JSONDecodeError as exc:
            why = f"not JSON ({exc.msg} at line {exc.lineno} column {exc.colno})"
        except ValueError as exc:
            why = str(exc)
        return frozenset(), f"{self.path}: {why}: ignored, learning afresh"

    def save(self, cells, frame: LocalFrame) -> None:
        """Replace the file with these cells; OSError when the log directory cannot be written."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(self.path.name + ".tmp")
        data = json.dumps(to_record(cells, frame, self._mission_name)).encode("utf-8")
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, self.path)
        directory = os.open(self.path.parent, os.O_RDONLY)
        try:
            os.fsync(directory)  # the rename itself outlives a power cut
        finally:
            os.close(directory)
