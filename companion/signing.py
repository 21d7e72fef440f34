"""MAVLink 2 signing material on disk: the shared key and the timestamps that make a replay fail.

The key file holds either the 32 raw key bytes, or a passphrase (one line; a trailing newline is not part of
it) whose SHA-256 is the key, as MAVProxy's `signing setup PASSPHRASE` and the mock's `--signing-passphrase`
derive it. A key readable by anyone but its owner is refused: whoever can read it can command the vehicle.

The timestamp file keeps the daemon's own signing timestamp and the last timestamp heard on every signed
stream, so frames recorded before a restart are still refused after it (the autopilots keep theirs in
storage for the same reason).
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
import time
from dataclasses import dataclass, field
from pathlib import Path

KEY_BYTES = 32
SIGNING_EPOCH_UNIX_S = 1420070400  # MAVLink signing timestamps count 10 us units from 2015-01-01 UTC
TIMESTAMPS_FILE = "signing-timestamps.json"
# mavsdk 4.x (the ctypes binding) has no signing API: nothing in this daemon can sign a PX4 link.
PX4_CANNOT_SIGN = ("PX4 links go through mavsdk 4.x, which cannot sign MAVLink 2; sign on a router in front of the "
                   "daemon, or drop the key")


class SigningKeyError(ValueError):
    """A key file that cannot be used, with the rule it breaks."""


def load_key(path: str | Path) -> bytes:
    try:
        mode = os.stat(path).st_mode
        if mode & (stat.S_IRWXG | stat.S_IRWXO):
            raise SigningKeyError(f"{path} is readable or writable by group or others (mode {stat.S_IMODE(mode):o}); "
                                  f"chmod 600 it")
        data = Path(path).read_bytes()
    except OSError as exc:
        raise SigningKeyError(f"cannot read {path} ({exc.strerror})") from None
    if len(data) == KEY_BYTES:
        return data
    passphrase = data.removesuffix(b"\n").removesuffix(b"\r")
    if not passphrase:
        raise SigningKeyError(f"{path} is empty: put 32 raw key bytes or a passphrase in it")
    return hashlib.sha256(passphrase).digest()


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
