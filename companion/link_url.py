"""The grammar of MAVLink link URLs, shared by the daemon's transports and the mock rover's server.

    KIND:HOST:PORT   (serial:DEVICE:BAUD); mavsdk's KIND://HOST:PORT spelling is read the same way.

Each side names the kinds it serves. A listening kind may take port 0 (a free port) and an empty host (every
interface); a kind that connects needs both.
"""

from __future__ import annotations

from dataclasses import dataclass

SERIAL = "serial"


class LinkUrlError(ValueError):
    """A connection URL that cannot work, with the rule it breaks."""


@dataclass(frozen=True)
class Endpoint:
    kind: str
    host: str
    port: int  # the baud rate for serial


def parse_link_url(url: str, kinds: tuple[str, ...], listening: tuple[str, ...]) -> Endpoint:
    """url as an Endpoint of one of `kinds`, of which `listening` are the ones that bind."""
    forms = ", ".join(f"{k}:DEVICE:BAUD" if k == SERIAL else f"{k}:HOST:PORT" for k in kinds)
    kind, sep, rest = url.replace("://", ":", 1).partition(":")
    if not sep:
        raise LinkUrlError(f"{url!r} is not KIND:ADDRESS ({forms})")
    if kind not in kinds:
        raise LinkUrlError(f"unknown link kind {kind!r} in {url!r} ({', '.join(kinds[:-1])} or {kinds[-1]})")
    host, sep, num = rest.rpartition(":")
    listener = kind in listening
    if not sep or not num.isdigit() or not (host or listener):
        what = "DEVICE:BAUD" if kind == SERIAL else "HOST:PORT"
        raise LinkUrlError(f"{url!r} needs {kind}:{what}")
    value = int(num)
    lowest = 0 if listener else 1  # a listener on port 0 takes a free one
    if kind != SERIAL and not lowest <= value < 65536:
        raise LinkUrlError(f"port {value} in {url!r} is not in {lowest}..65535")
    return Endpoint(kind, host or "0.0.0.0", value)
