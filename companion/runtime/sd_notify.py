"""systemd's notify protocol (sd_notify(3)): KEY=VALUE lines in one datagram to the AF_UNIX socket that
$NOTIFY_SOCKET names, a leading '@' meaning Linux's abstract namespace.

A dozen lines of the documented protocol rather than a binding: the maintained one (systemd-python) is a C
extension built against libsystemd, and the pure-Python ones add nothing to a sendto. Without
$NOTIFY_SOCKET (a terminal, a test, any other supervisor) there is no Notifier and nothing is sent.
"""

from __future__ import annotations

import logging
import os
import socket

from companion.console import LOGGER_NAME

logger = logging.getLogger(LOGGER_NAME)


class Notifier:
    def __init__(self, address: str, watchdog_s: float | None = None):
        """address: as in $NOTIFY_SOCKET; watchdog_s: the watchdog's timeout ($WATCHDOG_USEC), None: no watchdog."""
        self.address = "\0" + address[1:] if address.startswith("@") else address
        self.watchdog_s = watchdog_s
        # Non-blocking: a full socket drops the datagram instead of stalling the daemon's loop.
        self._socket = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_NONBLOCK | socket.SOCK_CLOEXEC)
        self._failed = False

    @classmethod
    def from_environment(cls, environ=os.environ, pid: int | None = None) -> Notifier | None:
        address = environ.get("NOTIFY_SOCKET", "")
        if not address.startswith(("/", "@")):  # unset, or a transport (vsock:) this daemon does not speak
            return None
        watchdog_s = None
        watchdog_pid = environ.get("WATCHDOG_PID", "")
        usec = environ.get("WATCHDOG_USEC", "")
        # WATCHDOG_PID names the process the watchdog is meant for: not a child that inherited the variables.
        if usec.isdigit() and int(usec) > 0 and watchdog_pid in ("", str(os.getpid() if pid is None else pid)):
            watchdog_s = int(usec) / 1e6
        return cls(address, watchdog_s)

    def send(self, *assignments: str) -> None:
        """Best effort: systemd reads a missing ping as a hung daemon, which is the right reading of a daemon
        that cannot reach it; the failure is logged once."""
        try:
            self._socket.sendto("\n".join(assignments).encode("utf-8"), self.address)
        except OSError as exc:
            if not self._failed:
                logger.warning("cannot notify systemd at %s: %s", self.address.replace("\0", "@"), exc.strerror)
            self._failed = True
