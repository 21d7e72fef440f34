"""The on-board install: `run` drives an ArduPilot rover with no extra installed (every extra's modules
blocked in the daemon's process), and stops cleanly on SIGTERM."""

import signal
import subprocess
import sys
import time

from companion.config import as_simulated, load_mission
from companion.extras import EXTRAS
from sitl_tests.mock_rover import MockRoverServer, rover_for

FIG12 = "config/fig12-obstacles.toml"
BLOCKED = sorted({name for names in EXTRAS.values() for name in names})
# The daemon's entry point with the extras' modules made unimportable, as in an install without them.
WITHOUT_EXTRAS = ("import sys; sys.modules.update(dict.fromkeys({blocked!r})); from companion.cli import main; "
                  "sys.exit(main(sys.argv[1:]))")


def test_run_for_ardupilot_needs_no_extra(tmp_path):
    mission = as_simulated(load_mission(FIG12), "ardupilot", tmp_path)
    mission_file = tmp_path / "mission.toml"
    text = open(FIG12, encoding="utf-8").read().replace('log_dir = "logs"', f'log_dir = "{tmp_path / "logs"}"')
    mission_file.write_text(text, encoding="utf-8")
    rover = rover_for(mission, "ardupilot")
    with MockRoverServer(rover, urls=["udpin:127.0.0.1:0"]) as server:
        port = server.addresses["udpin:127.0.0.1:0"][1]
        proc = subprocess.Popen([sys.executable, "-c", WITHOUT_EXTRAS.format(blocked=BLOCKED), "run",
                                 str(mission_file), "--connect", f"udpout:127.0.0.1:{port}"],
                                stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.monotonic() + 40.0
            while time.monotonic() < deadline and proc.poll() is None:
                with server.lock:
                    truth = rover.truth
                if truth.mode == "GUIDED" and truth.armed and truth.speed_m_s > 0.3:
                    break
                time.sleep(0.2)
            assert proc.poll() is None, proc.communicate()[1]
            assert truth.mode == "GUIDED" and truth.armed, "the daemon never took control"
            proc.send_signal(signal.SIGTERM)
            _, err = proc.communicate(timeout=20.0)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == 0, err
    assert "Traceback" not in err
