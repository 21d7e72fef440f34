"""`chaos-patrol doctor` over real sockets: against the mock rover in both personalities, and on links with
nothing to doctor (a port nothing answers on, a link with no autopilot, an autopilot that refuses parameter
reads), each of which ends in one line and exit code 2 within 10 s."""

from __future__ import annotations

import os
import socket
import threading

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as M  # noqa: E402

from sitl_tests import courses  # noqa: E402
from sitl_tests.doctor_process import assert_one_line_exit_2, doctor  # noqa: E402
from sitl_tests.mock_rover import MockRover, MockRoverServer, RoverConfig  # noqa: E402
from sitl_tests.mock_rover.from_mission import CHECKLIST_PARAMS  # noqa: E402
from sitl_tests.real_sitl import POSTS_ORIGIN  # noqa: E402
from geo.enu import GeoPoint  # noqa: E402

HOME = GeoPoint(POSTS_ORIGIN[0], POSTS_ORIGIN[1], 50.0)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


BOOT_S = 6.0  # past the mock's GPS fix and EKF settle time, as a rover that has stood a while


def served(personality: str, url: str, **config) -> MockRoverServer:
    rover = MockRover(RoverConfig(personality=personality, home=HOME, **config))
    while rover.now_s < BOOT_S:
        rover.step(0.1)
    return MockRoverServer(rover, [url])


def test_mock_ardupilot_ready_for_the_posts_course(tmp_path):
    # The mock's ArduPilot carries a proximity sensor; set up as the checklist says (CHECKLIST_PARAMS: its own
    # avoidance off), nothing blocks. Left at the firmware's AVOID_ENABLE 3, that blocks.
    mission = courses.course_mission(tmp_path / "posts.toml", "posts", frame="skid")
    with served("ardupilot", "tcpin:127.0.0.1:0", frame="skid") as server:
        port = server.addresses["tcpin:127.0.0.1:0"][1]
        defaults = doctor(mission, "--connect", f"tcp:127.0.0.1:{port}")
    assert defaults.code == 1 and [b.split(" = ")[0] for b in defaults.blocking()] == ["BLOCKS  AVOID_ENABLE"]
    with served("ardupilot", "tcpin:127.0.0.1:0", frame="skid", params=CHECKLIST_PARAMS["ardupilot"]) as server:
        port = server.addresses["tcpin:127.0.0.1:0"][1]
        run = doctor(mission, "--connect", f"tcp:127.0.0.1:{port}")
    assert run.code == 0, run.out + run.err
    assert run.blocking() == []
    assert run.out.startswith("ardupilot 4.6.0, system 1, on tcp:127.0.0.1:")
    assert "GLOBAL_POSITION_INT 1" in run.out  # about 10 Hz once asked, as the daemon asks
    assert run.lines_about("WP_SPEED")  # the mock's SITL speeds: 3 m/s against a 1 m/s patrol
    assert run.out.rstrip().endswith("nothing blocks a patrol")


def test_mock_px4_blocks_on_what_offboard_loss_does(tmp_path):
    mission = courses.course_mission(tmp_path / "open.toml", "open", autopilot="px4")
    port = free_udp_port()
    with served("px4", f"udpout:127.0.0.1:{port}", frame="ackermann"):
        run = doctor(mission, "--connect", f"udpin://127.0.0.1:{port}")
    assert run.code == 1, run.out + run.err
    assert run.out.startswith("px4")
    assert [line.split(" = ")[0] for line in run.blocking()] == ["BLOCKS  COM_OBL_RC_ACT"], run.out
    assert "5 (Hold)" in run.blocking()[0]


def test_a_udp_port_nothing_answers_on(tmp_path):
    mission = courses.course_mission(tmp_path / "open.toml", "open")
    assert_one_line_exit_2(doctor(mission, "--connect", f"udpout:127.0.0.1:{free_udp_port()}"),
                           "no autopilot HEARTBEAT", "nothing answered")


def test_a_listening_port_nothing_sends_to(tmp_path):
    mission = courses.course_mission(tmp_path / "open.toml", "open")
    assert_one_line_exit_2(doctor(mission, "--connect", f"udpin:127.0.0.1:{free_udp_port()}"), "no autopilot")


def test_a_tcp_port_nothing_listens_on(tmp_path):
    mission = courses.course_mission(tmp_path / "open.toml", "open")
    assert_one_line_exit_2(doctor(mission, "--connect", f"tcp:127.0.0.1:{free_tcp_port()}"), "cannot open")


def test_a_link_with_only_a_ground_station_on_it(tmp_path):
    """A GCS's heartbeats arrive on the port, and nothing else: no autopilot to read."""
    mission = courses.course_mission(tmp_path / "open.toml", "open")
    port = free_udp_port()
    stop = threading.Event()

    def ground_station():
        mav = M.MAVLink(file=None, srcSystem=255, srcComponent=190)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            while not stop.wait(0.2):
                s.sendto(mav.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(mav),
                         ("127.0.0.1", port))

    sender = threading.Thread(target=ground_station, daemon=True)
    sender.start()
    try:
        run = doctor(mission, "--connect", f"udpin:127.0.0.1:{port}")
    finally:
        stop.set()
        sender.join(2.0)
    assert_one_line_exit_2(run, "only system 255 component 190 (MAV_TYPE 6")


@pytest.mark.parametrize("personality", ["ardupilot", "px4"])
def test_an_autopilot_that_refuses_parameter_reads(tmp_path, personality):
    mission = courses.course_mission(tmp_path / "open.toml", "open", autopilot=personality)
    with served(personality, "tcpin:127.0.0.1:0", answers_params=False) as server:
        port = server.addresses["tcpin:127.0.0.1:0"][1]
        url = f"tcp:127.0.0.1:{port}" if personality == "ardupilot" else f"tcp://127.0.0.1:{port}"
        run = doctor(mission, "--connect", url)
    assert_one_line_exit_2(run, "answered no parameter read")


@pytest.mark.parametrize("url", ["bogus:1:2", "udpout:127.0.0.1", "tcp:127.0.0.1:0"])
def test_a_url_that_cannot_work(tmp_path, url):
    mission = courses.course_mission(tmp_path / "open.toml", "open")
    assert_one_line_exit_2(doctor(mission, "--connect", url), "--connect")
