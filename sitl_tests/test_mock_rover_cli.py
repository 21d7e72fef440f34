"""`mock-rover` as a user runs it: a real process, real sockets, SIGTERM/SIGINT end it with status 0."""

import os
import re
import signal
import subprocess
import sys
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from sitl_tests.mock_rover.cli import build_parser  # noqa: E402

M = mavutil.mavlink
CLI = [sys.executable, "-m", "sitl_tests.mock_rover.cli"]


def start(args, tmp_path):
    proc = subprocess.Popen(CLI + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                            env={**os.environ, "PYTHONPATH": os.getcwd()})
    line = proc.stdout.readline()  # the banner names the bound ports
    return proc, line


def stop(proc, sig):
    proc.send_signal(sig)
    try:
        return proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_cli_serves_udp_and_tcp_and_exits_cleanly(tmp_path, sig):
    world = tmp_path / "world.toml"
    world.write_text("[sim]\nhome = { lat = 45.06, lon = 7.66 }\n"
                     "obstacles = [ { circle_enu = [0.0, 6.0, 1.0] } ]\n")
    proc, banner = start(["--personality", "ardupilot", "--world", str(world), "--speedup", "4",
                          "--out", "udpin:127.0.0.1:0", "--out", "tcpin:127.0.0.1:0"], tmp_path)
    try:
        ports = dict(re.findall(r"(udpin|tcpin):127\.0\.0\.1:0 -> 127\.0\.0\.1:(\d+)", banner))
        assert set(ports) == {"udpin", "tcpin"}, banner
        assert "1 obstacles" in banner
        for url in (f"udpout:127.0.0.1:{ports['udpin']}", f"tcp:127.0.0.1:{ports['tcpin']}"):
            m = mavutil.mavlink_connection(url, source_system=255)
            deadline = time.monotonic() + 10
            pos = None
            while pos is None and time.monotonic() < deadline:
                m.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                msg = m.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=1)
                if msg is not None and msg.lat != 0:
                    pos = msg
            m.close()
            assert pos is not None, f"no position on {url}"
            assert abs(pos.lat * 1e-7 - 45.06) < 1e-4 and abs(pos.lon * 1e-7 - 7.66) < 1e-4  # home from the world
    finally:
        rc = stop(proc, sig)
    assert rc == 0, proc.stderr.read()


def test_cli_rejects_a_bad_world_naming_the_key(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("obstacles = [ { circle_enu = [1.0, 2.0] } ]\n")
    proc = subprocess.run(CLI + ["--world", str(bad), "--out", "udpin:127.0.0.1:0"], capture_output=True, text=True,
                          timeout=30, env={**os.environ, "PYTHONPATH": os.getcwd()})
    assert proc.returncode == 2 and "sim.obstacles[0].circle_enu" in proc.stderr


def test_cli_arguments():
    args = build_parser().parse_args(["--home", "45.1,7.6,250,90", "--out", "udpout:127.0.0.1:14550",
                                      "--out", "tcpin:0.0.0.0:5760", "--personality", "px4"])
    home, heading = args.home
    assert (home.lat_deg, home.lon_deg, home.alt_m, heading) == (45.1, 7.6, 250.0, 90.0)
    assert args.out == ["udpout:127.0.0.1:14550", "tcpin:0.0.0.0:5760"]
    for bad in (["--out", "serial:/dev/ttyS0"], ["--out", "udpout:h:1", "--home", "95,0"]):
        with pytest.raises(SystemExit):
            build_parser().parse_args(bad)
