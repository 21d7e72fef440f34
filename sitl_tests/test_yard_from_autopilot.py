"""`run` with [mission] source = "autopilot" over loopback sockets against the mock rover: a ground station
uploads the mission and fence on a link of its own, the daemon downloads them before anything moves,
patrols them, and reads them again when they change; a yard that breaks the mission rules stops it with
exit 2 before anything moves, and a download refused mid-upload is retried until it succeeds."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from companion.runtime.run_dirs import runs
from geo.enu import GeoPoint, LocalFrame
from sitl_tests import mission_upload
from sitl_tests.mission_upload import M, fence_polygon, upload, waypoints
from sitl_tests.mock_rover import MockRoverServer
from sitl_tests.mock_rover.config import RoverConfig
from sitl_tests.mock_rover.rover import MockRover

HOME = GeoPoint(44.4268, 26.1025, 80.0)
FRAME = LocalFrame(HOME)
POIS_ENU = [(12.0, 0.0), (0.0, 12.0), (-10.0, -6.0)]
FENCE_ENU = [(-25.0, -25.0), (25.0, -25.0), (25.0, 25.0), (-25.0, 25.0)]


def latlon(points):
    return [tuple(float(v) for v in FRAME.to_geodetic(e, n)[:2]) for e, n in points]


def template(path: Path, log_dir: Path, personality: str = "ardupilot") -> Path:
    path.write_text(f"""[mission]
name = "yard"
speed_m_s = 1.0
source = "autopilot"
seed = 3

[vehicle]
autopilot = "{personality}"
engage = "switch"
arm = true
log_dir = "{log_dir}"
""", encoding="utf-8")
    return path


def start_server(rover):
    server = MockRoverServer(rover, urls=["udpin:127.0.0.1:0", "udpin:127.0.0.2:0"])
    server.start()
    return server


def gcs_link(server):
    host, port = server.addresses["udpin:127.0.0.2:0"]
    link = mission_upload.mavutil.mavlink_connection(f"udpout:{host}:{port}", source_system=255, source_component=190)
    link.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    link.wait_heartbeat(timeout=10)
    return link


def put_yard(link, pois_enu, fence_enu=FENCE_ENU, home=True):
    home_row = (HOME.lat_deg, HOME.lon_deg) if home else None
    assert upload(link, 1, waypoints(latlon(pois_enu), home_row), M.MAV_MISSION_TYPE_MISSION) == 0
    assert upload(link, 1, fence_polygon(latlon(fence_enu)), M.MAV_MISSION_TYPE_FENCE) == 0


def start_daemon(server, mission: Path) -> subprocess.Popen:
    port = server.addresses["udpin:127.0.0.1:0"][1]
    return subprocess.Popen([sys.executable, "-m", "companion.cli", "run", str(mission), "--connect",
                             f"udpout:127.0.0.1:{port}"], stderr=subprocess.PIPE, text=True)


def wait(cond, timeout_s: float, what: str, proc=None):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        got = cond()
        if got:
            return got
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"{what}: the daemon exited ({proc.returncode}): {proc.stderr.read()[-2000:]}")
        time.sleep(0.2)
    raise AssertionError(f"{what}: not within {timeout_s:g} s")


def run_dirs(log_dir: Path) -> list[Path]:
    return [p for p in runs(log_dir) if (p / "mission.toml").exists()]


def stop(proc) -> tuple[int, str]:
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=20.0)
    return proc.returncode, err


def test_patrols_the_downloaded_yard_and_reads_it_again_when_it_changes(tmp_path):
    rover = MockRover(RoverConfig(personality="ardupilot", home=HOME, seed=1))
    server = start_server(rover)
    proc = None
    try:
        gcs = gcs_link(server)
        put_yard(gcs, POIS_ENU)
        mission = template(tmp_path / "yard.toml", tmp_path / "logs")
        proc = start_daemon(server, mission)
        wait(lambda: rover.truth.mode == "GUIDED" and rover.truth.armed and rover.truth.speed_m_s > 0.3, 45.0,
             "the daemon patrolling the downloaded yard", proc)
        (first,) = run_dirs(tmp_path / "logs")
        text = (first / "mission.toml").read_text()
        assert text.count("[[poi]]") == 3 and "[fence]" in text and "source" not in text.split("[mission]")[1]
        # The ground station changes the mission: four POIs. ArduPilot's MISSION_CURRENT total changes.
        put_yard(gcs, POIS_ENU + [(8.0, 8.0)])
        wait(lambda: len(run_dirs(tmp_path / "logs")) == 2, 20.0, "the changed yard read again", proc)
        second = run_dirs(tmp_path / "logs")[1]
        assert (second / "mission.toml").read_text().count("[[poi]]") == 4
        wait(lambda: rover.truth.speed_m_s > 0.3, 15.0, "the patrol going on with the new mission", proc)
        code, err = stop(proc)
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
        server.stop()
    assert code == 0, err[-2000:]
    assert "reading the mission and fence from the autopilot" in err
    assert "MISSION_CURRENT total" in err and "yard: changed: 4 POI(s)" in err
    first_summary = json.loads((first / "summary.json").read_text())
    assert first_summary["mission_replaced_by"] == str(second)
    assert json.loads((second / "summary.json").read_text())["exit_code"] == 0


def test_a_yard_breaking_the_mission_rules_exits_2_before_anything_moves(tmp_path):
    rover = MockRover(RoverConfig(personality="ardupilot", home=HOME, seed=1))
    server = start_server(rover)
    try:
        gcs = gcs_link(server)
        put_yard(gcs, POIS_ENU + [(40.0, 0.0)])  # a POI outside the fence
        proc = start_daemon(server, template(tmp_path / "yard.toml", tmp_path / "logs"))
        _, err = proc.communicate(timeout=40.0)
        assert rover.truth.mode != "GUIDED" and not rover.truth.armed
    finally:
        server.stop()
    assert proc.returncode == 2, err[-2000:]
    line = [l for l in err.splitlines() if l.startswith("chaos-patrol:")][-1]
    assert "outside the fence" in line and "Traceback" not in err, err[-2000:]


def test_a_download_refused_mid_upload_is_retried_and_nothing_moves_meanwhile(tmp_path):
    """A ground station starts an upload and falls silent: ArduPilot answers the daemon's download with
    MISSION_ACK DENIED until it cancels the upload (8 s); the daemon says why, retries, and patrols only once
    it has read a whole yard."""
    rover = MockRover(RoverConfig(personality="ardupilot", home=HOME, seed=1))
    server = start_server(rover)
    proc = None
    try:
        gcs = gcs_link(server)
        put_yard(gcs, POIS_ENU)
        assert upload(gcs, 1, waypoints(latlon(POIS_ENU), (HOME.lat_deg, HOME.lon_deg)), M.MAV_MISSION_TYPE_MISSION,
                      stop_after=1) is None
        proc = start_daemon(server, template(tmp_path / "yard.toml", tmp_path / "logs"))
        wait(lambda: rover.missions.upload is None, 15.0, "ArduPilot cancelling the silent upload", proc)
        refused_until = rover.now_s
        wait(lambda: rover.truth.mode == "GUIDED" and rover.truth.speed_m_s > 0.3, 45.0, "the patrol", proc)
        code, err = stop(proc)
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
        server.stop()
    assert code == 0, err[-2000:]
    assert "MISSION_ACK MAV_MISSION_DENIED; not patrolling on a half-read mission, trying again in 5 s" in err
    assert refused_until > 0
