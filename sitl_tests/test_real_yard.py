"""`run` with [mission] source = "autopilot" on real ArduPilot Rover SITL and real PX4 SITL: a ground station
(the watcher link) uploads a mission and a fence, the daemon downloads them, patrols the downloaded POIs,
and reads the yard again when the ground station uploads another mission."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from companion.config import load_mission
from companion.runtime.run_dirs import runs
from geo.enu import GeoPoint, LocalFrame
from sitl_tests import courses, real_sitl
from sitl_tests.daemon_process import DaemonProcess
from sitl_tests.mission_upload import M, fence_polygon, waypoints
from sitl_tests.real_runs import AP_GUIDED, PX4_OFFBOARD

pytestmark = pytest.mark.real_sitl

HOME = GeoPoint(*courses.POSTS_ORIGIN, 0.0)
FRAME = LocalFrame(HOME)
POIS_ENU = [(8.0, 2.0), (2.0, 10.0), (-6.0, -4.0)]
CHANGED_ENU = POIS_ENU + [(10.0, 12.0)]
FENCE_ENU = [(-20.0, -20.0), (20.0, -20.0), (20.0, 20.0), (-20.0, 20.0)]
AUTOPILOTS = {"ardupilot": (real_sitl.start_ardupilot, AP_GUIDED), "px4": (real_sitl.start_px4, PX4_OFFBOARD)}


def latlon(points):
    return [tuple(float(v) for v in FRAME.to_geodetic(e, n)[:2]) for e, n in points]


def put_yard(sitl, pois_enu):
    home = (HOME.lat_deg, HOME.lon_deg) if sitl.personality == "ardupilot" else None  # ArduPilot's item 0
    assert sitl.upload(waypoints(latlon(pois_enu), home), M.MAV_MISSION_TYPE_MISSION) == 0
    assert sitl.upload(fence_polygon(latlon(FENCE_ENU)), M.MAV_MISSION_TYPE_FENCE) == 0


def run_dirs(log_dir: Path) -> list[Path]:
    return [p for p in runs(log_dir) if (p / "mission.toml").exists()]


def pois_enu(run_dir: Path) -> list[tuple[float, float]]:
    mission = load_mission(run_dir / "mission.toml")
    return [tuple(float(v) for v in FRAME.to_enu(p.lat_deg, p.lon_deg)[:2]) for p in mission.pois]


@pytest.mark.parametrize("autopilot", list(AUTOPILOTS))
def test_patrols_the_yard_read_from_the_autopilot_and_reads_it_again(start_sitl, tmp_path, autopilot):
    start, control = AUTOPILOTS[autopilot]
    sitl = start_sitl(start)
    put_yard(sitl, POIS_ENU)
    logs = tmp_path / "logs"
    template = tmp_path / "yard.toml"
    template.write_text(f"""[mission]
name = "sitl-yard"
speed_m_s = 1.0
source = "autopilot"
seed = 5

[vehicle]
autopilot = "{autopilot}"
engage = "switch"
arm = true
log_dir = "{logs}"
""", encoding="utf-8")
    with DaemonProcess(template, sitl.daemon_url, autopilot, logs) as daemon:
        sitl.wait(lambda: sitl.watch.mode == control and sitl.watch.armed, 30.0,
                  f"the daemon taking control:\n{daemon.log()[-1500:]}")
        t_start = time.monotonic()
        sitl.wait(lambda: sitl.driven_m(t_start) > 5.0, 20.0, f"5 m of patrol:\n{daemon.log()[-1500:]}")
        (first,) = run_dirs(logs)
        for got, want in zip(pois_enu(first), POIS_ENU, strict=True):
            assert abs(got[0] - want[0]) < 0.05 and abs(got[1] - want[1]) < 0.05, (got, want)

        put_yard(sitl, CHANGED_ENU)
        sitl.wait(lambda: len(run_dirs(logs)) == 2, 20.0, f"the changed yard read again:\n{daemon.log()[-1500:]}")
        assert len(pois_enu(run_dirs(logs)[1])) == len(CHANGED_ENU)
        t_changed = time.monotonic()
        sitl.wait(lambda: sitl.driven_m(t_changed) > 3.0, 20.0, "the patrol going on with the changed yard")
        assert daemon.stop() == 0, daemon.log()[-2000:]
        log = daemon.log()
    assert "yard: read: 3 POI(s), a fence" in log and "yard: changed: 4 POI(s), a fence" in log
    assert "announced a changed plan (MISSION_CURRENT" in log
