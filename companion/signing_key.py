"""The MAVLink 2 signing key on disk.

The key file holds either the 32 raw key bytes, or a passphrase (one line; a trailing newline is not part of
it) whose SHA-256 is the key, as MAVProxy's `signing setup PASSPHRASE` and the mock's `--signing-passphrase`
derive it. A key readable by anyone but its owner is refused: whoever can read it can command the vehicle.
"""

from __future__ import annotations

import hashlib
import os
import stat
from pathlib import Path

KEY_BYTES = 32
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
