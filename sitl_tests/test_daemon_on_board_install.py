"""The on-board install: `run` drives an ArduPilot rover and `doctor` checks either autopilot with no extra
installed (every extra's modules blocked in their process)."""

import signal
import subprocess
import sys
import time

from companion.config import as_simulated, load_mission
from companion.extras import EXTRAS
from sitl_tests import courses
from sitl_tests.mock_rover import MockRover, MockRoverServer, RoverConfig, rover_for
from sitl_tests.test_doctor import BOOT_S, HOME, free_udp_port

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


def _doctor_without_extras(mission, url: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", WITHOUT_EXTRAS.format(blocked=BLOCKED), "doctor", str(mission),
                           "--connect", url], capture_output=True, text=True, timeout=60.0)


def test_doctor_needs_no_extra_for_either_autopilot(tmp_path):
    for autopilot, frame in (("ardupilot", "skid"), ("px4", "ackermann")):
        mission = courses.course_mission(tmp_path / f"{autopilot}.toml", "open", autopilot=autopilot)
        port = free_udp_port()
        rover = MockRover(RoverConfig(personality=autopilot, home=HOME, frame=frame))
        while rover.now_s < BOOT_S:
            rover.step(0.1)
        url = f"udpin://127.0.0.1:{port}" if autopilot == "px4" else f"udpin:127.0.0.1:{port}"
        with MockRoverServer(rover, [f"udpout:127.0.0.1:{port}"]):
            done = _doctor_without_extras(mission, url)
        assert done.returncode in (0, 1), done.stderr  # a verdict on the autopilot, not a missing module
        assert done.stdout.startswith(autopilot) and "Traceback" not in done.stderr, done.stdout + done.stderr
