"""MAVLink 2 signing timestamps: the ones that make a replay fail.

The timestamp file keeps the daemon's own signing timestamp and the last timestamp heard on every signed
stream, so frames recorded before a restart are still refused after it (the autopilots keep theirs in
storage for the same reason). The key itself is companion.signing_key.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

SIGNING_EPOCH_UNIX_S = 1420070400  # MAVLink signing timestamps count 10 us units from 2015-01-01 UTC
TIMESTAMPS_FILE = "signing-timestamps.json"


def wall_timestamp() -> int:
    """Now as a MAVLink signing timestamp."""
    return int((time.time() - SIGNING_EPOCH_UNIX_S) * 1e5)


@dataclass
class SigningTimestamps:
    """The daemon's next signing timestamp and the last one accepted per (link id, system, component)."""

    own: int = 0
    streams: dict[tuple[int, int, int], int] = field(default_factory=dict)

    @classmethod
    def load(cls, path: str | Path) -> "SigningTimestamps":
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
            streams = {tuple(int(p) for p in key.split(".")): int(value) for key, value in data["streams"].items()}
            return cls(int(data["own"]), streams)
        except FileNotFoundError:
            return cls()
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            # A torn or foreign file: start from the wall clock, which still refuses anything over a minute old.
            return cls()

    def save(self, path: str | Path) -> None:
        """Atomically: a kill mid-write leaves the previous file, never half of one."""
        path = Path(path)
        tmp = path.with_suffix(".tmp")
        streams = {".".join(str(p) for p in key): value for key, value in self.streams.items()}
        tmp.write_text(json.dumps({"own": self.own, "streams": streams}), encoding="utf-8")
        os.replace(tmp, path)
