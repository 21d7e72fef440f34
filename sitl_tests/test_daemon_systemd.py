"""The daemon under a fake systemd: a notify socket of the test's own, the daemon against the mock rover over
loopback UDP. READY=1 once, watchdog pings every half timeout while the loops are alive, none while one
hangs, STOPPING=1 on SIGTERM."""

import asyncio
import logging
import os
import signal
import socket
import statistics
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from companion.config import as_simulated, load_mission
from companion.runtime import serve
from companion.runtime.clock import WallClock
from companion.runtime.daemon import Daemon
from companion.runtime.sd_notify import Notifier
from companion.runtime.supervision import Supervision
from companion.tracklog import TrackLog
from sitl_tests.mock_rover import MockRoverServer, rover_for

FIG12 = "config/fig12-obstacles.toml"
WATCHDOG_S = 1.0  # pings every 0.5 s: five control ticks at 10 Hz between two looks, as 50 are with WatchdogSec=10
PERIOD_S = WATCHDOG_S / 2


class FakeSystemd:
    """An abstract notify socket read by a thread: every datagram and the monotonic time it came at."""

    def __init__(self):
        self._socket = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.address = f"@chaos-patrol-test-{os.getpid()}-{id(self)}"
        self._socket.bind("\0" + self.address[1:])
        self._socket.settimeout(0.1)
        self.received: list[tuple[float, str]] = []
        self._changed = threading.Condition()
        self._open = True
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self):
        while self._open:
            try:
                data = self._socket.recv(4096)
            except TimeoutError:
                continue
            with self._changed:
                self.received.append((time.monotonic(), data.decode()))
                self._changed.notify_all()

    def wait_for(self, predicate, timeout_s: float, what: str):
        with self._changed:
            if not self._changed.wait_for(lambda: predicate(self.received), timeout_s):
                raise AssertionError(f"timed out waiting for {what}; received {self.received[-5:]}")

    def times_of(self, line: str, since_s: float = 0.0) -> list[float]:
        with self._changed:
            return [t for t, text in self.received if line in text.split("\n") and t >= since_s]

    def lines(self) -> list[str]:
        with self._changed:
            return [line for _, text in self.received for line in text.split("\n")]

    def close(self):
        self._open = False
        self._thread.join()
        self._socket.close()


@pytest.fixture
def systemd():
    fake = FakeSystemd()
    yield fake
    fake.close()


def _mission_file(tmp_path):
    path = tmp_path / "mission.toml"
    text = open(FIG12, encoding="utf-8").read().replace('log_dir = "logs"', f'log_dir = "{tmp_path / "logs"}"')
    path.write_text(text, encoding="utf-8")
    return path


def test_run_under_systemd_is_ready_once_feeds_the_watchdog_and_says_when_it_stops(tmp_path, systemd):
    mission = as_simulated(load_mission(FIG12), "ardupilot", tmp_path)
    rover = rover_for(mission, "ardupilot")
    env = {**os.environ, "NOTIFY_SOCKET": systemd.address, "WATCHDOG_USEC": str(int(WATCHDOG_S * 1e6))}
    with MockRoverServer(rover, urls=["udpin:127.0.0.1:0"]) as server:
        port = server.addresses["udpin:127.0.0.1:0"][1]
        proc = subprocess.Popen([sys.executable, "-m", "companion.cli", "run", str(_mission_file(tmp_path)),
                                 "--connect", f"udpout:127.0.0.1:{port}"], stderr=subprocess.PIPE, text=True,
                                env=env)
        try:
            systemd.wait_for(lambda r: any("READY=1" in text for _, text in r), 30.0, "READY=1")
            ready_s = systemd.times_of("READY=1")[0]
            systemd.wait_for(lambda r: len(systemd.times_of("WATCHDOG=1", ready_s)) >= 8, 10.0, "8 pings")
            proc.send_signal(signal.SIGTERM)
            _, err = proc.communicate(timeout=20.0)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == 0, err
    lines = systemd.lines()
    assert lines.count("READY=1") == 1
    assert lines[0] == "STATUS=waiting for a HEARTBEAT from the autopilot"
    assert "STOPPING=1" in lines
    pings = systemd.times_of("WATCHDOG=1", ready_s)
    gaps = np.diff(pings)
    assert PERIOD_S * 0.8 <= statistics.median(gaps) <= PERIOD_S * 1.3, gaps
    # Before READY=1 each ping also extends the start timeout by two periods, after it none does.
    ready_index = next(i for i, (_, text) in enumerate(systemd.received) if "READY=1" in text)
    after = [text for _, text in systemd.received[ready_index + 1:]]
    assert not any("EXTEND_TIMEOUT_USEC" in text for text in after)
    assert all(f"EXTEND_TIMEOUT_USEC={int(WATCHDOG_S * 1e6)}" in text
               for _, text in systemd.received[:ready_index] if "WATCHDOG=1" in text)


class DaemonThread:
    """`serve` on an event loop of its own, so that the test can watch while that loop hangs."""

    def __init__(self, tmp_path, clock):
        self.mission = as_simulated(load_mission(FIG12), "ardupilot", tmp_path)
        self.rover = rover_for(self.mission, "ardupilot")
        self.clock = clock
        self.tmp_path = tmp_path
        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.loop.run_forever, daemon=True)

    def __enter__(self):
        self.server = MockRoverServer(self.rover, urls=["udpin:127.0.0.1:0"]).__enter__()
        port = self.server.addresses["udpin:127.0.0.1:0"][1]
        self.log = TrackLog(self.tmp_path, self.mission)
        self.thread.start()
        return port

    def serve(self, port, supervision):
        coro = serve(self.mission, "ardupilot", f"udpout:127.0.0.1:{port}", self.log,
                     np.random.default_rng(1), self.clock, handle_signals=False, supervision=supervision)
        self.future = asyncio.run_coroutine_threadsafe(self._until_stopped(coro), self.loop)

    async def _until_stopped(self, coro):
        self.stop_requested = asyncio.Event()
        daemon = asyncio.ensure_future(coro)
        stop = asyncio.ensure_future(self.stop_requested.wait())
        await asyncio.wait([daemon, stop], return_when=asyncio.FIRST_COMPLETED)
        for task in (daemon, stop):
            task.cancel()
        await asyncio.gather(daemon, stop, return_exceptions=True)

    def __exit__(self, *exc):
        self.loop.call_soon_threadsafe(self.stop_requested.set)
        self.future.result(10.0)
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(10.0)
        self.loop.close()
        self.log.close({})
        self.server.__exit__(*exc)


class StallingClock(WallClock):
    """The wall clock, whose sleeps do not end while `stall` is set: the control loop stops coming round
    while the event loop and the link reader go on."""

    def __init__(self):
        super().__init__()
        self.stall = threading.Event()
        self.stalled = threading.Event()

    async def sleep(self, seconds):
        await super().sleep(seconds)
        while self.stall.is_set():
            self.stalled.set()
            await asyncio.sleep(0.01)


def _watch_a_hang(systemd, hung: threading.Event, release, caplog, named: str):
    """Once the hang began: at most the next look pings, the one after logs an error naming the loop and
    none pings until the hang ends; then the pings come back."""
    assert hung.wait(10.0), "the hang never began"
    hung_s = time.monotonic()
    _wait_for(lambda: _errors(caplog), 3 * PERIOD_S, "the watchdog's error line")
    time.sleep(4 * PERIOD_S)  # an absence takes time to see: four more periods without a ping
    release()
    released_s = time.monotonic()
    pings = systemd.times_of("WATCHDOG=1", hung_s)
    assert [t for t in pings if hung_s + PERIOD_S + 0.15 < t < released_s] == [], (hung_s, released_s, pings)
    systemd.wait_for(lambda r: systemd.times_of("WATCHDOG=1", released_s), 3 * PERIOD_S, "pings again")
    errors = _errors(caplog)  # a second line when more loops stall during the same hang
    assert 1 <= len(errors) <= 2 and f"the {named} ha" in errors[-1], errors
    _wait_for(lambda: any("came round again" in r.getMessage() for r in caplog.records), 2 * PERIOD_S,
              "the watchdog saying the loop is back")


def _errors(caplog) -> list[str]:
    return [r.getMessage() for r in list(caplog.records) if r.levelno == logging.ERROR]


def _wait_for(predicate, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


def test_a_stalled_control_loop_stops_the_pings_until_it_comes_round(tmp_path, systemd, caplog):
    caplog.set_level(logging.INFO, logger="chaos_patrol")
    clock = StallingClock()
    run = DaemonThread(tmp_path, clock)
    with run as port:
        run.serve(port, Supervision(Notifier(systemd.address, WATCHDOG_S), clock))
        systemd.wait_for(lambda r: any("READY=1" in text for _, text in r), 30.0, "READY=1")
        clock.stall.set()
        _watch_a_hang(systemd, clock.stalled, clock.stall.clear, caplog, "control loop")


def test_a_link_reader_blocking_the_event_loop_stops_the_pings(tmp_path, systemd, caplog, monkeypatch):
    caplog.set_level(logging.INFO, logger="chaos_patrol")
    hang, hung, release = threading.Event(), threading.Event(), threading.Event()
    on_events = Daemon.on_events

    def hanging_on_events(self, events, now_s):
        if hang.is_set():
            hung.set()
            release.wait(30.0)  # blocks the event loop, as a handler that never returns would
        on_events(self, events, now_s)

    monkeypatch.setattr(Daemon, "on_events", hanging_on_events)
    clock = WallClock()
    run = DaemonThread(tmp_path, clock)
    with run as port:
        run.serve(port, Supervision(Notifier(systemd.address, WATCHDOG_S), clock))
        systemd.wait_for(lambda r: any("READY=1" in text for _, text in r), 30.0, "READY=1")
        hang.set()

        def end_hang():
            hang.clear()
            release.set()

        # The whole event loop stands still, so the control loop is named with the reader.
        _watch_a_hang(systemd, hung, end_hang, caplog, "control loop and the link reader")
