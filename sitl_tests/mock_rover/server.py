"""Sockets and the wall clock: serves a MockRover on UDP/TCP URLs from one background thread.

All socket and rover work happens on that thread, so the rover needs no locking of its own; callers that
inspect or poke the rover while the server runs hold `server.lock`.
"""

from __future__ import annotations

import selectors
import socket
import threading
import time
from companion.link_url import Endpoint, parse_link_url

from .rover import MockRover

MAX_CHUNK_S = 0.05  # longest simulated slice per loop, so input is handled promptly even when sped up
IDLE_S = 0.002
BUSY_S = 0.02


MOCK_KINDS = ("udpout", "udpin", "tcpin")


def parse_url(url: str) -> Endpoint:
    """udpout:HOST:PORT, udpin:HOST:PORT or tcpin:HOST:PORT (the daemon's grammar, the mock's kinds)."""
    return parse_link_url(url, MOCK_KINDS, listening=("udpin", "tcpin"))


class _Udp:
    def __init__(self, rover: MockRover, ep: Endpoint):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.port = rover.open_memory_port(f"{ep.kind}:{ep.host}:{ep.port}")
        if ep.kind == "udpin":
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.sock.bind((ep.host, ep.port))
            self.peer = None  # replies go to whoever spoke last, as ArduPilot's udpin does
        else:
            self.sock.bind(("0.0.0.0", 0))
            self.peer = (ep.host, ep.port)
        self.sock.setblocking(False)
        self.address = self.sock.getsockname()

    def readable(self):
        while True:
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # ICMP port unreachable from a udpout peer not yet listening
                return
            self.peer = addr
            self.port.send(data)

    def flush(self):
        data = self.port.receive()
        if data and self.peer is not None:
            try:
                self.sock.sendto(data, self.peer)
            except OSError:
                pass  # nobody listening yet: UDP telemetry is fire and forget

    def close(self):
        self.sock.close()


class _TcpClient:
    def __init__(self, rover: MockRover, sock: socket.socket, name: str, sel: selectors.BaseSelector):
        self.rover = rover
        self.sel = sel
        self.sock = sock
        self.sock.setblocking(False)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.port = rover.open_memory_port(name)
        self.closed = False
        self._pending = b""

    def readable(self):
        try:
            data = self.sock.recv(65535)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""
        if not data:
            self.close()
            return
        self.port.send(data)

    def flush(self):
        self._pending += self.port.receive()
        if not self._pending or self.closed:
            return
        try:
            sent = self.sock.send(self._pending)
            self._pending = self._pending[sent:]
        except (BlockingIOError, InterruptedError):
            pass
        except OSError:
            self.close()

    def close(self):
        if not self.closed:
            self.closed = True
            self.rover.close_port(self.port)
            try:
                self.sel.unregister(self.sock)
            except (KeyError, ValueError):
                pass
            self.sock.close()


class MockRoverServer:
    def __init__(self, rover: MockRover, urls: list[str], speedup: float = 1.0):
        if not speedup > 0:
            raise ValueError("speedup must be positive")
        if not urls:
            raise ValueError("at least one URL is needed")
        self.rover = rover
        self.speedup = speedup
        self.endpoints = [parse_url(u) for u in urls]
        self.lock = threading.RLock()
        self.addresses: dict[str, tuple[str, int]] = {}  # url -> bound (host, port), for port 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._sel = selectors.DefaultSelector()
        self._udp: list[_Udp] = []
        self._listeners: list[socket.socket] = []
        self._tcp: list[_TcpClient] = []
        self.error: BaseException | None = None
        for url, ep in zip(urls, self.endpoints):
            if ep.kind == "tcpin":
                s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
                s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                s.bind((ep.host, ep.port))
                s.listen(4)
                s.setblocking(False)
                self._listeners.append(s)
                self._sel.register(s, selectors.EVENT_READ, ("listen", ep))
                self.addresses[url] = s.getsockname()
            else:
                u = _Udp(rover, ep)
                self._udp.append(u)
                self._sel.register(u.sock, selectors.EVENT_READ, ("udp", u))
                self.addresses[url] = u.address

    def start(self) -> "MockRoverServer":
        self._thread = threading.Thread(target=self._run, name="mock-rover", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 5.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
        for c in list(self._tcp):
            c.close()
        for u in self._udp:
            u.close()
        for s in self._listeners:
            s.close()
        self._sel.close()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    def _run(self):
        try:
            wall0 = time.monotonic()
            sim0 = self.rover.now_s
            while not self._stop.is_set():
                for key, _ in self._sel.select(IDLE_S):
                    what, obj = key.data
                    if what == "listen":
                        self._accept(key.fileobj, obj)
                    else:
                        obj.readable()
                with self.lock:
                    started = time.monotonic()
                    target = sim0 + (started - wall0) * self.speedup
                    # Catch up with the wall clock, but go back to the sockets at least every BUSY_S.
                    while self.rover.now_s < target - 1e-6 and time.monotonic() - started < BUSY_S:
                        self.rover.step(min(MAX_CHUNK_S, target - self.rover.now_s))
                        self._flush()
                    self._flush()
        except BaseException as exc:  # surfaced to tests through server.error
            self.error = exc
            raise

    def _accept(self, listener, ep):
        try:
            conn, addr = listener.accept()
        except (BlockingIOError, InterruptedError):
            return
        with self.lock:
            client = _TcpClient(self.rover, conn, f"tcpin:{addr[0]}:{addr[1]}", self._sel)
        self._tcp.append(client)
        self._sel.register(conn, selectors.EVENT_READ, ("tcp", client))

    def _flush(self):
        for u in self._udp:
            u.flush()
        for c in list(self._tcp):
            c.flush()
            if c.closed:
                self._tcp.remove(c)
