"""Runtime pieces that need no vehicle: connection URLs, the scaled clock, the track log."""

import asyncio
import csv
import importlib.metadata
import json
import os
import time
import tty

import pytest

from companion.config import load_mission
from companion.patrol import Position, PositionTarget, State
from companion.runtime.clock import ScaledClock
from companion.runtime.transport import Endpoint, TransportError, open_transport, parse_url
from companion.tracklog import COLUMNS, TrackLog


@pytest.mark.parametrize("url, endpoint", [
    ("udpin:0.0.0.0:14550", Endpoint("udpin", "0.0.0.0", 14550)),
    ("udpout:192.168.1.10:14550", Endpoint("udpout", "192.168.1.10", 14550)),
    ("tcp:127.0.0.1:5760", Endpoint("tcp", "127.0.0.1", 5760)),
    ("serial:/dev/ttyAMA0:921600", Endpoint("serial", "/dev/ttyAMA0", 921600)),
])
def test_urls(url, endpoint):
    assert parse_url(url) == endpoint


@pytest.mark.parametrize("url", ["udp:1.2.3.4:5", "udpin:14550", "tcp:host:port", "udpin:0.0.0.0:70000", "nothing"])
def test_bad_urls(url):
    with pytest.raises(TransportError):
        parse_url(url)


def test_udp_round_trip_between_udpin_and_udpout():
    async def go():
        server = await open_transport("udpin:127.0.0.1:0")
        port = server._udp.get_extra_info("sockname")[1]
        client = await open_transport(f"udpout:127.0.0.1:{port}")
        client.send(b"ping")
        assert await asyncio.wait_for(server.recv(), 2.0) == b"ping"
        server.send(b"pong")  # to the last sender
        assert await asyncio.wait_for(client.recv(), 2.0) == b"pong"
        await client.close()
        await server.close()

    asyncio.run(go())


def test_scaled_clock_runs_faster_and_sleeps_shorter():
    clock = ScaledClock(50.0)
    t0, w0 = clock.now_s(), time.monotonic()
    asyncio.run(clock.sleep(5.0))
    assert time.monotonic() - w0 < 1.0
    assert clock.now_s() - t0 >= 5.0


def test_track_log_rows_events_and_summary(tmp_path):
    mission = load_mission("config/fig12-obstacles.toml")
    log = TrackLog(tmp_path, mission, contacts=lambda: 0)
    for k in range(50):
        t = k * 0.1
        log.row(t, Position(t, -5.0 + 0.05 * k, 0.0, 0.0, 0.5), "GUIDED", True, State.PATROLLING, "A-B", "lorenz",
                PositionTarget(-4.0 + 0.05 * k, 0.0, 0.5, 0.0, 0.0))
    log.count_event("avoid_start")
    log.row(5.0, None, "GUIDED", True, State.AVOIDING, "A-B", "lorenz", None, "avoid_start: test")
    summary = log.close({"seed": 1})
    rows = list(csv.DictReader(open(tmp_path / "track.csv")))
    assert tuple(rows[0]) == COLUMNS and len(rows) == 51
    assert rows[-1]["event"] == "avoid_start: test"
    assert summary["pois"]["A"]["visits"] == 1 and summary["pois"]["B"]["visits"] == 0
    assert summary["avoidance_events"] == 1 and summary["seed"] == 1
    assert json.loads((tmp_path / "summary.json").read_text()) == summary


def test_serial_links_work_on_a_plain_install():
    # pyserial must come with the package itself, not with a test extra.
    requires = importlib.metadata.requires("chaos-patrol") or []
    assert any(r.split(";")[0].strip().lower().startswith("pyserial") and "extra" not in r for r in requires)
    master, slave = os.openpty()
    tty.setraw(master)

    async def run():
        transport = await open_transport(f"serial:{os.ttyname(slave)}:57600")
        try:
            os.write(master, b"\xfd from the autopilot")
            received = await asyncio.wait_for(transport.recv(), 5.0)
            transport.send(b"to the autopilot")
            await asyncio.sleep(0.1)
            return received, os.read(master, 100)
        finally:
            await transport.close()

    try:
        received, sent = asyncio.run(run())
    finally:
        os.close(master)
        os.close(slave)
    assert received == b"\xfd from the autopilot" and sent == b"to the autopilot"
