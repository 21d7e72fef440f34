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
from companion.link_url import Endpoint, LinkUrlError
from companion.runtime.transport import open_transport, parse_url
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
    with pytest.raises(LinkUrlError):
        parse_url(url)


def test_udp_round_trip_between_udpin_and_udpout():
    async def go():
        server = await open_transport("udpin:127.0.0.1:0")
        port = server._udp.get_extra_info("sockname")[1]
        client = await open_transport(f"udpout:127.0.0.1:{port}")
        client.send(b"ping")
        data, source = await asyncio.wait_for(server.recv(), 2.0)
        assert data == b"ping"
        server.send(b"lost")  # no peer accepted yet: nothing goes out
        server.accept_peer(source)
        stray = await open_transport(f"udpout:127.0.0.1:{port}")
        stray.send(b"hostile")
        assert (await asyncio.wait_for(server.recv(), 2.0))[0] == b"hostile"
        server.send(b"pong")  # still to the accepted peer, not to the last sender
        assert (await asyncio.wait_for(client.recv(), 2.0))[0] == b"pong"
        await asyncio.sleep(0.1)
        assert stray._queue.empty()
        for t in (client, server, stray):
            await t.close()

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
    # The track starts on A: being there at the start is not a visit (the rule every summary states).
    assert summary["pois"]["A"]["visits"] == 0 and summary["pois"]["B"]["visits"] == 0
    assert summary["pois"]["A"]["longest_gap_s"] == 4.9 and "starting inside the radius" in summary["visit_rule"]
    assert summary["avoidance_events"] == 1 and summary["seed"] == 1
    assert json.loads((tmp_path / "summary.json").read_text()) == summary


def _rows(log, n, t0=0.0):
    for k in range(n):
        t = t0 + k * 0.1
        log.row(t, Position(t, 0.01 * k, 0.0, 0.0, 0.5), "GUIDED", True, State.PATROLLING, "A-B", "lorenz", None)


def test_track_log_rotates_past_its_size_and_keeps_a_bounded_number_of_files(tmp_path):
    mission = load_mission("config/fig12-obstacles.toml")
    log = TrackLog(tmp_path, mission, max_bytes=20_000, keep=2)
    for chunk in range(40):
        _rows(log, 100, chunk * 10.0)
    summary = log.close()
    files = sorted(tmp_path.glob("track*.csv"))
    assert [f.name for f in files] == ["track.1.csv", "track.2.csv", "track.csv"]
    for f in files:
        rows = list(csv.DictReader(open(f)))
        assert tuple(rows[0]) == COLUMNS and f.stat().st_size < 20_000 + 200  # rotated at the row past the size
    # The newest rows are in track.csv, the summary still covers the whole run.
    assert float(list(csv.DictReader(open(tmp_path / "track.csv")))[-1]["t_s"]) == pytest.approx(399.9)
    assert summary["duration_s"] == pytest.approx(399.9)


def test_track_log_rows_reach_the_file_within_the_flush_interval_without_a_close(tmp_path):
    from companion.tracklog import FLUSH_EVERY_S

    log = TrackLog(tmp_path, load_mission("config/fig12-obstacles.toml"))
    _rows(log, 20)
    time.sleep(FLUSH_EVERY_S + 0.05)
    _rows(log, 1, 2.0)  # the next row after the interval flushes everything before it
    on_disk = list(csv.DictReader(open(tmp_path / "track.csv")))
    assert len(on_disk) == 21
    log.close()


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
            received, _ = await asyncio.wait_for(transport.recv(), 5.0)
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
