"""The pilot latch on disk, so that a daemon restarted by systemd still knows the pilot has the vehicle.

One small JSON file beside the run logs (`[vehicle] log_dir`), replaced atomically on every change.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from companion.pilot_latch import LatchState

FILE_NAME = "pilot-latch.json"


class LatchStore:
    def __init__(self, directory: str | Path):
        self.path = Path(directory) / FILE_NAME

    def load(self) -> LatchState:
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            return LatchState()
        except (OSError, ValueError):
            # Unreadable: the safe reading is that the pilot has the vehicle.
            return LatchState(True, f"unreadable {self.path.name}: assuming the pilot took over", True)
        return LatchState(bool(data.get("latched", True)), str(data.get("reason", "")),
                          bool(data.get("had_control", True)))

    def save(self, state: LatchState) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(json.dumps({"latched": state.latched, "reason": state.reason,
                                   "had_control": state.had_control}), encoding="utf-8")
        os.replace(tmp, self.path)
