"""systemd's notify protocol and the watchdog's rule for a live daemon, without a vehicle."""

import os
import socket

import pytest

from companion.patrol import State, Status
from companion.runtime.sd_notify import Notifier
from companion.runtime.supervision import CONTROL_LOOP, LINK_READER, Supervision


class FakeClock:
    def __init__(self):
        self.t_s = 0.0

    def now_s(self) -> float:
        return self.t_s


def summary():
    return {"pois": {"A": {"visits": 1}, "B": {"visits": 0}}, "distance_m": 42.0, "avoidance_events": 0}


@pytest.fixture
def abstract_socket():
    s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    name = f"chaos-patrol-test-{os.getpid()}-{id(s)}"
    s.bind("\0" + name)
    s.settimeout(2.0)
    yield "@" + name, s
    s.close()


def test_no_notify_socket_no_notifier():
    assert Notifier.from_environment({}) is None
    assert Notifier.from_environment({"NOTIFY_SOCKET": ""}) is None
    assert Notifier.from_environment({"NOTIFY_SOCKET": "vsock:2:1234"}) is None


def test_the_watchdog_is_for_the_process_it_names():
    env = {"NOTIFY_SOCKET": "/run/systemd/notify", "WATCHDOG_USEC": "10000000"}
    assert Notifier.from_environment(env).watchdog_s == 10.0
    assert Notifier.from_environment({**env, "WATCHDOG_PID": "4242"}, pid=4242).watchdog_s == 10.0
    assert Notifier.from_environment({**env, "WATCHDOG_PID": "4243"}, pid=4242).watchdog_s is None
    assert Notifier.from_environment({"NOTIFY_SOCKET": "/run/systemd/notify"}).watchdog_s is None


def test_one_datagram_of_lines_to_an_abstract_socket(abstract_socket):
    address, receiver = abstract_socket
    Notifier.from_environment({"NOTIFY_SOCKET": address}).send("READY=1", "STATUS=waiting")
    assert receiver.recv(4096) == b"READY=1\nSTATUS=waiting"


def test_a_socket_path(tmp_path):
    path = tmp_path / "notify"
    with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as receiver:
        receiver.bind(str(path))
        Notifier(str(path)).send("WATCHDOG=1")
        assert receiver.recv(4096) == b"WATCHDOG=1"


def test_a_socket_nobody_listens_on_is_logged_once_and_not_raised(tmp_path, caplog):
    notifier = Notifier(str(tmp_path / "gone"))
    notifier.send("WATCHDOG=1")
    notifier.send("WATCHDOG=1")
    assert [r.levelname for r in caplog.records] == ["WARNING"]


def test_a_loop_is_alive_when_it_came_round_or_waits_for_input():
    clock = FakeClock()
    supervision = Supervision(None, clock)
    clock.t_s = 1.0
    supervision.beat(CONTROL_LOOP)
    assert supervision.stalled(0.5) == [LINK_READER]  # has neither read anything nor been waiting
    with supervision.waiting(LINK_READER):
        clock.t_s = 100.0
        assert supervision.stalled(50.0) == [CONTROL_LOOP]  # a silent link is not a hung reader
    clock.t_s = 101.0
    assert supervision.stalled(100.5) == [CONTROL_LOOP, LINK_READER]  # data came at 100 s and it is not back


def test_ready_once_when_the_autopilot_is_heard_and_status_when_it_changes(abstract_socket):
    address, receiver = abstract_socket
    supervision = Supervision(Notifier(address), FakeClock())
    supervision.on_tick(0.0, Status(State.CONNECTING), summary)
    assert receiver.recv(4096) == b"STATUS=waiting for a HEARTBEAT from the autopilot"
    supervision.on_tick(0.1, Status(State.CONNECTING), summary)
    supervision.on_tick(0.2, Status(State.WAITING_FIX), summary)
    assert receiver.recv(4096) == b"STATUS=waiting for a 3-D GPS fix and the EKF origin\nREADY=1"
    supervision.on_tick(0.3, Status(State.PATROLLING, cell="A-B"), summary)
    assert receiver.recv(4096) == b"STATUS=patrolling, cell A-B, 1 of 2 POIs visited, 42 m driven, 0 avoidance(s)"
    supervision.on_tick(0.4, Status(State.LINK_LOST), summary)
    supervision.on_tick(0.5, Status(State.PATROLLING, cell="A-B"), summary)
    supervision.stopping()
    supervision.on_tick(0.6, Status(State.STOPPING, cell="A-B"), summary)
    receiver.settimeout(0.0)
    rest = []
    while True:
        try:
            rest.append(receiver.recv(4096))
        except BlockingIOError:
            break
    assert b"READY=1" not in b"".join(rest)
    assert rest[-1] == b"STOPPING=1\nSTATUS=stopping: handing the rover back"


def test_outside_systemd_no_thread_and_nothing_sent():
    supervision = Supervision(None, FakeClock())
    supervision.start()
    supervision.on_tick(0.0, Status(State.PATROLLING), summary)
    supervision.stopping()
    assert supervision._thread is None


def test_before_there_is_a_patrol_the_status_says_what_the_daemon_does(abstract_socket):
    address, receiver = abstract_socket
    supervision = Supervision(Notifier(address), FakeClock())
    supervision.say("reading the mission and fence from the autopilot")
    supervision.say("reading the mission and fence from the autopilot")  # unchanged: not sent again
    supervision.on_tick(1.0, Status(State.WAITING_FIX), summary)
    assert receiver.recv(4096) == b"STATUS=reading the mission and fence from the autopilot"
    assert receiver.recv(4096) == b"STATUS=waiting for a 3-D GPS fix and the EKF origin\nREADY=1"
