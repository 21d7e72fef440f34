"""Real `chaos-patrol run` processes on signed UDP links: behind MAVProxy, and kill -9 with a restart.

The mock is keyed as `mock-rover --signing-passphrase` keys it (as MAVProxy's `signing setup` does); the daemon
reads the same passphrase from its key file.
"""

import dataclasses
import hashlib
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from companion.config import as_simulated, load_mission
from companion.runtime.run_dirs import latest_run, runs
from companion.signing import TIMESTAMPS_FILE
from sitl_tests.daemon_harness import events, read_track
from sitl_tests.mock_rover import MockRover, MockRoverServer, rover_for

FIG12 = "config/fig12-obstacles.toml"
PASSPHRASE = "fig12 field day"
LOG_LOSS_S = 1.0


class Daemon:
    """A `chaos-patrol run` process; remembers when its first stderr line (printed as its clock starts) came."""

    def __init__(self, mission_file, port=None, connect=None):
        self.proc = subprocess.Popen([sys.executable, "-m", "companion.cli", "run", str(mission_file), "--connect",
                                      connect or f"udpout:127.0.0.1:{port}"], stderr=subprocess.PIPE, text=True)
        self.started_wall_s = None
        self.lines: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stderr:
            if self.started_wall_s is None:
                self.started_wall_s = time.monotonic()
            self.lines.append(line)

    def stop(self):
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(10.0)


def wait_for(predicate, timeout_s, what):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def signed_setup(tmp_path):
    """A mission file whose key file holds PASSPHRASE, and the mock rover keyed with it."""
    key_file = tmp_path / "link.key"
    key_file.write_text(PASSPHRASE + "\n", encoding="utf-8")
    os.chmod(key_file, 0o600)
    logs = tmp_path / "logs"
    text = open(FIG12, encoding="utf-8").read().replace('log_dir = "logs"', f'log_dir = "{logs}"')
    text = text.replace("[vehicle]\n", f'[vehicle]\nsigning_key_file = "{key_file}"\n')
    mission_file = tmp_path / "mission.toml"
    mission_file.write_text(text, encoding="utf-8")
    mission = as_simulated(load_mission(FIG12), "ardupilot", tmp_path)
    plain = rover_for(mission, "ardupilot")
    rover = MockRover(dataclasses.replace(plain.config, signing_key=hashlib.sha256(PASSPHRASE.encode()).digest()),
                      plain.world)
    return mission_file, logs, rover


def _free_udp_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_signed_frames_pass_through_mavproxy_both_ways(tmp_path):
    """The deployment of the README: MAVProxy routes between the autopilot and the daemon without the key."""
    pytest.importorskip("MAVProxy", reason="MAVProxy is the [gcs] extra")
    mission_file, logs, rover = signed_setup(tmp_path)
    daemon_port = _free_udp_port()
    with MockRoverServer(rover, urls=["udpin:127.0.0.1:0"]) as server:
        port = server.addresses["udpin:127.0.0.1:0"][1]
        exe = Path(sys.executable).with_name("mavproxy.py")
        router = subprocess.Popen([sys.executable, str(exe), f"--master=udpout:127.0.0.1:{port}",
                                   f"--out=udpout:127.0.0.1:{daemon_port}", "--no-state", "--non-interactive",
                                   "--default-modules=link"], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, cwd=tmp_path)
        daemon = Daemon(mission_file, connect=f"udpin:127.0.0.1:{daemon_port}")
        try:
            wait_for(lambda: rover.truth.mode == "GUIDED" and rover.truth.armed and rover.truth.speed_m_s > 0.3,
                     60.0, "the signed daemon behind MAVProxy to take control")
            daemon.proc.terminate()
            daemon.proc.wait(20.0)
        finally:
            daemon.stop()
            router.terminate()
            router.wait(10.0)
    rows = read_track(_newest(logs) / "track.csv")
    assert events(rows, "state: engaging -> patrolling")
    assert daemon.proc.returncode == 0


def test_kill_9_loses_under_a_second_of_log_and_a_restart_resumes_in_guided_only(tmp_path):
    mission_file, logs, rover = signed_setup(tmp_path)

    def truth():
        with server.lock:
            return rover.truth

    with MockRoverServer(rover, urls=["udpin:127.0.0.1:0"]) as server:
        port = server.addresses["udpin:127.0.0.1:0"][1]
        first = Daemon(mission_file, port)
        try:
            wait_for(lambda: truth().mode == "GUIDED" and truth().armed and truth().speed_m_s > 0.3, 40.0,
                     "the signed daemon to take control")
            time.sleep(3.0)
            killed_wall_s = time.monotonic()
            first.proc.kill()
        finally:
            first.stop()
        (run_dir,) = runs(logs)
        rows = read_track(run_dir / "track.csv")
        lost_s = (killed_wall_s - first.started_wall_s) - float(rows[-1]["t_s"])
        assert lost_s <= LOG_LOSS_S, f"{lost_s:.2f} s of log lost"
        assert (logs / TIMESTAMPS_FILE).exists()
        with server.lock:
            refused_before = rover.ports[0].rejected_unsigned

        second = Daemon(mission_file, port)
        try:
            wait_for(lambda: len(runs(logs)) == 2, 20.0, "the restarted daemon's log")
            # Then the pilot takes the rover and gives it back, armed in GUIDED.
            wait_for(lambda: any("autopilot found" in r["event"] for r in read_track(_newest(logs) / "track.csv")),
                     20.0, "the restarted daemon to find the autopilot")
            with server.lock:
                rover.faults.pilot_mode_change("HOLD")
            time.sleep(2.0)
            with server.lock:
                rover.faults.pilot_mode_change("GUIDED")
                assert rover.truth.armed
            given_back_s = time.monotonic()
            wait_for(lambda: truth().speed_m_s > 0.3, 5.0 + 1.0, "the patrol to resume after GUIDED was given back")
            resumed_s = time.monotonic() - given_back_s
            second.proc.terminate()
            second.proc.wait(20.0)
        finally:
            second.stop()
    assert resumed_s <= 5.0
    rows = read_track(_newest(logs) / "track.csv")
    ticks = [r for r in rows if not r["event"]]
    assert {r["mode"] for r in ticks if r["state"] in ("patrolling", "avoiding")} == {"GUIDED"}
    # The rover never left GUIDED across the kill, so the restarted daemon took it on by itself, promptly.
    found = float(events(rows, "state: connecting -> waiting_fix")[0]["t_s"])
    assert float(events(rows, "state: engaging -> patrolling")[0]["t_s"]) - found <= 5.0
    assert events(rows, "failsafe: if this daemon stops")
    with server.lock:
        assert rover.ports[0].rejected_unsigned == refused_before  # the restart's frames were all accepted


def _newest(logs):
    return latest_run(logs)
