"""The daemon over real loopback sockets against the mock rover's server: `run` as a process (SIGTERM), the
PX4 path through mavsdk, and the `sim` command's files and errors."""

import asyncio
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from companion.cli import main
from companion.config import as_simulated, load_mission
from companion.runtime import serve
from companion.runtime.clock import ScaledClock
from companion.tracklog import COLUMNS, TrackLog
from sitl_tests.contract import SOCKET_OFFBOARD_LOSS_S
from sitl_tests.daemon_harness import events, read_track
from sitl_tests.mock_rover import MockRoverServer, rover_for

FIG10 = "config/fig10-five-pois.toml"
FIG12 = "config/fig12-obstacles.toml"
# These tests check sockets and mavsdk, not failsafe timing (at x5-x10 PX4's 1 s Offboard loss would be
# 100-200 ms of wall time, which a loaded machine can let pass); the patrol logic is tested in lockstep.


def _free_port():
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_sigterm_holds_exits_zero_and_leaves_a_complete_log(tmp_path):
    mission = as_simulated(load_mission(FIG12), "ardupilot", tmp_path)
    mission_file = tmp_path / "mission.toml"
    text = open(FIG12, encoding="utf-8").read().replace('log_dir = "logs"', f'log_dir = "{tmp_path / "logs"}"')
    mission_file.write_text(text, encoding="utf-8")
    rover = rover_for(mission, "ardupilot")
    with MockRoverServer(rover, urls=["udpin:127.0.0.1:0"]) as server:
        port = server.addresses["udpin:127.0.0.1:0"][1]
        proc = subprocess.Popen([sys.executable, "-m", "companion.cli", "run", str(mission_file), "--connect",
                                 f"udpout:127.0.0.1:{port}"], stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.monotonic() + 40.0
            while time.monotonic() < deadline:
                with server.lock:
                    truth = rover.truth
                if truth.mode == "GUIDED" and truth.armed and truth.speed_m_s > 0.3:
                    break
                time.sleep(0.2)
            assert truth.mode == "GUIDED" and truth.armed, "the daemon never took control"
            time.sleep(2.0)
            proc.send_signal(signal.SIGTERM)
            _, err = proc.communicate(timeout=20.0)
        finally:
            if proc.poll() is None:
                proc.kill()
        with server.lock:
            assert rover.truth.mode == "HOLD"
    assert proc.returncode == 0, err
    (run_dir,) = [p for p in (tmp_path / "logs").iterdir() if p.is_dir()]
    # A clean stop ends the patrol: the next start is a new patrol, with nothing latched.
    latch = json.loads((tmp_path / "logs" / "pilot-latch.json").read_text())
    assert latch == {"latched": False, "reason": "", "had_control": False}
    rows = read_track(run_dir / "track.csv")
    assert tuple(rows[0].keys()) == COLUMNS
    assert rows[-1]["state"] == "stopped" and "mode HOLD" in rows[-1]["event"]
    assert events(rows, "state: patrolling -> stopping") or events(rows, "state: avoiding -> stopping")
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["exit_code"] == 0 and summary["setpoints_sent"] > 20


def _px4_run(tmp_path, mission_path, duration_s, speedup, stop_when=None):
    """Serve the PX4 mock on UDP and run the daemon through mavsdk until duration_s, or until stop_when(log)
    is true, when the test sends itself SIGTERM as an operator would."""
    mission = as_simulated(load_mission(mission_path), "px4", tmp_path)
    rover = rover_for(mission, "px4")
    rover.params["COM_OF_LOSS_T"] = SOCKET_OFFBOARD_LOSS_S
    port = _free_port()
    log = TrackLog(tmp_path, mission, contacts=lambda: rover.truth.contacts)

    async def main_task():
        daemon = asyncio.create_task(serve(mission, "px4", f"udpin://127.0.0.1:{port}", log,
                                           np.random.default_rng(1), ScaledClock(speedup), duration_s=duration_s))
        while stop_when is not None and not daemon.done():
            if stop_when(log):
                os.kill(os.getpid(), signal.SIGTERM)
                break
            await asyncio.sleep(0.2)
        return await daemon

    with MockRoverServer(rover, urls=[f"udpout:127.0.0.1:{port}"], speedup=speedup) as server:
        code = asyncio.run(main_task())
        with server.lock:
            mode = rover.truth.mode
    assert server.error is None
    return code, mode, log.close()


def test_px4_through_mavsdk_patrols_and_stops_cleanly(tmp_path):
    code, mode, summary = _px4_run(tmp_path, FIG12, duration_s=90.0, speedup=5.0)
    assert code == 0 and mode == "HOLD"
    assert summary["distance_m"] > 30.0
    assert summary["time_in_state_s"].get("patrolling", 0) > 40.0
    rows = read_track(tmp_path / "track.csv")
    assert events(rows, "state: engaging -> patrolling")
    assert events(rows, "failsafe: if this daemon stops, PX4")  # its Offboard- and RC-loss actions, read at start
    assert rows[-1]["state"] == "stopped"
    assert {r["mode"] for r in rows if r["state"] == "patrolling"} == {"OFFBOARD"}


@pytest.mark.slow  # the same patrol logic runs in lockstep in test_daemon_lockstep.py
def test_figure_10_on_px4_visits_all_five_pois_within_one_cycle(tmp_path):
    cycle_s = 225 + 225 + 239 + 176 + 599

    def all_visited(log):
        return all(p["visits"] > 0 for p in log.summary()["pois"].values())

    code, mode, summary = _px4_run(tmp_path, FIG10, duration_s=cycle_s, speedup=10.0, stop_when=all_visited)
    assert code == 0 and mode == "HOLD"
    for name, poi in summary["pois"].items():
        assert poi["visits"] >= 1, (name, summary["pois"])
    # Still inside the first cycle: the schedule has not come back to POI1-POI2.
    assert not [r for r in events(read_track(tmp_path / "track.csv"), "plan_cell") if "POI1-POI2" in r["event"]]


def test_sim_writes_track_png_and_summary(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["sim", FIG12, "--duration", "60", "--out", str(out)]) == 0
    rows = read_track(out / "track.csv")
    assert set("t_s,lat,lon,east_m,north_m,yaw_deg,mode,state,cell,system,sp_lat,sp_lon,contacts".split(",")) <= set(
        rows[0].keys())
    assert any(r["state"] == "patrolling" and r["sp_lat"] for r in rows)
    assert rows[-1]["state"] == "stopped" and "mode HOLD" in rows[-1]["event"]
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["pois"]) == {"A", "B"} and summary["contacts"] == 0
    assert "longest_gap_s" in summary["pois"]["A"] and "time_avoiding_s" in summary
    assert summary["clock"] == "lockstep" and summary["exit_code"] == 0
    assert (out / "track.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "visits A" in capsys.readouterr().err


def test_sim_same_seed_gives_the_same_track_byte_for_byte(tmp_path):
    tracks = []
    for name in ("a", "b"):
        assert main(["sim", FIG12, "--duration", "45", "--seed", "4", "--out", str(tmp_path / name)]) == 0
        tracks.append((tmp_path / name / "track.csv").read_bytes())
    assert tracks[0] == tracks[1]
    assert main(["sim", FIG12, "--duration", "45", "--seed", "5", "--out", str(tmp_path / "c")]) == 0
    assert (tmp_path / "c" / "track.csv").read_bytes() != tracks[0]


def test_sim_realtime_serves_the_mock_on_sockets(tmp_path):
    out = tmp_path / "out"
    assert main(["sim", FIG12, "--duration", "30", "--realtime", "--speedup", "4", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["speedup"] == 4 and summary["exit_code"] == 0
    driving = summary["time_in_state_s"].get("patrolling", 0) + summary["time_in_state_s"].get("avoiding", 0)
    assert driving > 10.0 and summary["setpoints_sent"] > 100  # Figure 12's box is met within the first 30 s


@pytest.mark.parametrize("argv, needle", [
    (["sim", "config/fig9-two-pois.toml", "--duration", "5", "--out", "X"], "fig9-two-pois.toml: sim:"),
    (["sim", FIG12, "--duration", "0", "--out", "X"], "--duration"),
    (["sim", FIG12, "--duration", "5", "--speedup", "10", "--out", "X"], "--realtime"),
    (["sim", FIG12, "--duration", "5", "--personality", "px4", "--speedup", "20", "--out", "X"], "x10"),
    (["sim", "config/nope.toml", "--duration", "5", "--out", "X"], "nope.toml"),
    (["run", FIG12, "--connect", "udp:nowhere"], "--connect"),
    (["run", FIG12, "--connect", "udpout:127.0.0.1:99999"], "99999"),
    (["run", FIG12, "--autopilot", "px4", "--connect", "udpin:0.0.0.0:14540"], "mavsdk URL"),
])
def test_bad_input_is_one_line_and_exit_2(argv, needle, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "companion.cli", *argv], capture_output=True, text=True,
                          cwd=os.getcwd(), timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in proc.stderr


@pytest.mark.slow
def test_figure_12_on_px4_no_contact_in_30_minutes(tmp_path):
    code, mode, summary = _px4_run(tmp_path, FIG12, duration_s=1800.0, speedup=10.0)
    assert code == 0 and mode == "HOLD"
    assert summary["contacts"] == 0 and summary["avoidance_events"] > 0
    assert summary["pois"]["A"]["visits"] >= 2 and summary["pois"]["B"]["visits"] >= 2


class Relay:
    """A UDP hop between the daemon and the mock rover that decodes what the daemon sends, stamped with the
    rover's simulated time, so the socket tests can see which setpoints left the daemon and when."""

    def __init__(self, rover, rover_port):
        import socket
        import threading

        from pymavlink.dialects.v20 import ardupilotmega as mavlink2

        self.rover = rover
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind(("127.0.0.1", 0))
        self.port = self.front.getsockname()[1]
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.connect(("127.0.0.1", rover_port))
        self.parser = mavlink2.MAVLink(file=None)
        self.parser.robust_parsing = True
        self.setpoints_s: list[float] = []
        self.daemon_addr = None
        self.running = True
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        import selectors

        sel = selectors.DefaultSelector()
        sel.register(self.front, selectors.EVENT_READ, "front")
        sel.register(self.back, selectors.EVENT_READ, "back")
        while self.running:
            for key, _ in sel.select(0.1):
                try:
                    data, addr = key.fileobj.recvfrom(65535)
                except OSError:
                    continue
                if key.data == "front":
                    self.daemon_addr = addr
                    for msg in self.parser.parse_buffer(data) or ():
                        if msg.get_type() == "SET_POSITION_TARGET_GLOBAL_INT":
                            self.setpoints_s.append(self.rover.now_s)
                    self.back.send(data)
                elif self.daemon_addr is not None:
                    self.front.sendto(data, self.daemon_addr)
        sel.close()

    def count(self, start_s, end_s=float("inf")):
        return sum(start_s <= t < end_s for t in self.setpoints_s)

    def close(self):
        self.running = False
        self.thread.join(2.0)
        self.front.close()
        self.back.close()


def test_over_sockets_pilot_takeover_then_link_cut_then_sigterm(tmp_path):
    speedup = 5.0
    mission = as_simulated(load_mission(FIG12), "ardupilot", tmp_path)
    rover = rover_for(mission, "ardupilot")
    log = TrackLog(tmp_path, mission)
    checks = {}

    async def sim_wait(server, seconds):
        with server.lock:
            end = rover.now_s + seconds
        while rover.now_s < end:
            await asyncio.sleep(0.02)

    async def sim_wait_for(server, condition, seconds):
        """Until condition() or `seconds` of simulated time: a loaded machine may take longer to answer."""
        with server.lock:
            end = rover.now_s + seconds
        while rover.now_s < end and not condition():
            await asyncio.sleep(0.02)

    async def choreography(server, relay):
        while not (rover.truth.mode == "GUIDED" and rover.truth.armed and relay.count(rover.now_s - 1.0) > 5):
            await asyncio.sleep(0.05)
        await sim_wait(server, 10.0)
        with server.lock:
            rover.faults.pilot_mode_change("MANUAL")
            switched_s = rover.now_s
        await sim_wait(server, 10.0)
        checks["while_manual"] = relay.count(switched_s + 1.5, rover.now_s)
        with server.lock:
            rover.faults.pilot_mode_change("GUIDED")
            back_s = rover.now_s
        await sim_wait_for(server, lambda: relay.count(back_s) > 20, 30.0)
        checks["after_guided"] = relay.count(back_s)
        with server.lock:
            rover.faults.cut_link(10.0)
            cut_s = rover.now_s
        await sim_wait(server, 10.0)
        await sim_wait_for(server, lambda: relay.count(cut_s + 10.0) > 10, 30.0)
        checks["during_cut"] = relay.count(cut_s + 4.5, cut_s + 10.0)
        checks["after_cut"] = relay.count(cut_s + 10.0)
        os.kill(os.getpid(), signal.SIGTERM)

    with MockRoverServer(rover, urls=["udpin:127.0.0.1:0"], speedup=speedup) as server:
        relay = Relay(rover, server.addresses["udpin:127.0.0.1:0"][1])
        try:
            async def main_task():
                daemon = asyncio.create_task(serve(mission, "ardupilot", f"udpout:127.0.0.1:{relay.port}", log,
                                                   np.random.default_rng(1), ScaledClock(speedup)))
                script = asyncio.create_task(choreography(server, relay))
                await asyncio.wait([daemon, script], timeout=120.0, return_when=asyncio.FIRST_EXCEPTION)
                script.cancel()
                return await asyncio.wait_for(daemon, 30.0)

            code = asyncio.run(main_task())
        finally:
            relay.close()
        with server.lock:
            mode = rover.truth.mode
    summary = log.close()
    assert checks["while_manual"] == 0, "a setpoint left the daemon while the pilot had MANUAL"
    assert checks["during_cut"] == 0, "the daemon kept commanding with the link down"
    assert checks["after_guided"] > 20 and checks["after_cut"] > 10
    assert code == 0 and mode == "HOLD"
    rows = read_track(tmp_path / "track.csv")
    assert events(rows, "state: link_lost -> engaging") and rows[-1]["state"] == "stopped"
    assert summary["setpoints_sent"] > 100
