"""MAVLink 2 signing end to end with real ArduPilot Rover SITL.

The daemon's link is ArduPilot's SERIAL2 sending UDP to the daemon's `udpin` port: SERIAL0 (channel 0) is the
one link ArduPilot takes unsigned frames on even once keyed (GCS_Signing.cpp, accept_unsigned_callback), so a
patrol through SERIAL2 runs only if ArduPilot accepts the daemon's signatures. A stranger on the same port
then feeds the daemon unsigned and wrongly signed HEARTBEATs (MANUAL, disarmed) and positions: none may count.
"""

from __future__ import annotations

import os
import re
import socket
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl_tests import courses, real_runs, real_sitl
from sitl_tests.daemon_process import DaemonProcess
from sitl_tests.real_runs import AP_GUIDED, AP_HOLD, AP_MANUAL

pytestmark = pytest.mark.real_sitl

M = mavlink2
SPOOF_HZ = 5.0
SPOOF_S = 6.0
DRIVE_M = 4.0


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def forger(key: bytes | None = None, system: int = 1, component: int = 1) -> M.MAVLink:
    """Frames from the given ids (by default the autopilot's own), signed with `key` if given."""
    mav = M.MAVLink(file=None, srcSystem=system, srcComponent=component)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.link_id = 2
        mav.signing.timestamp = int((time.time() - real_sitl.SIGNING_EPOCH_UNIX_S) * 1e5) + 10**7
    return mav


def only_signed_commands_are_taken(port: int, sitl, key: bytes) -> None:
    """Before the daemon starts: on its port, ArduPilot's frames arrive signed; a ground station's unsigned
    DO_SET_MODE sent back along them gets no answer and changes nothing, the same command signed is acked."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", port))
        s.settimeout(0.5)
        parser = M.MAVLink(file=None)
        parser.robust_parsing = True
        deadline, signed, source = time.monotonic() + 5.0, 0, None
        while time.monotonic() < deadline and signed < 3:
            try:
                data, source = s.recvfrom(4096)
            except socket.timeout:
                continue
            # MAVLink 2 frames with the signed flag (incompat_flags bit 0) set
            signed += sum(1 for i in range(len(data) - 2) if data[i] == 0xFD and data[i + 2] & 0x01)
        assert signed >= 3 and source is not None, "ArduPilot's frames on the daemon's port are not signed"

        def acks_for(mav, mode: int) -> int:
            command = mav.command_long_encode(sitl.system_id, 1, M.MAV_CMD_DO_SET_MODE, 0,
                                              M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode, 0, 0, 0, 0, 0)
            acks, deadline = 0, time.monotonic() + 2.0
            while time.monotonic() < deadline and not acks:
                s.sendto(command.pack(mav), source)
                try:
                    data, _ = s.recvfrom(4096)
                except socket.timeout:
                    continue
                acks += sum(1 for m in parser.parse_buffer(data) or () if m.get_type() == "COMMAND_ACK")
            return acks

        assert acks_for(forger(system=255, component=190), AP_HOLD) == 0 and sitl.watch.mode == AP_MANUAL, (
            "ArduPilot took an unsigned command on a signed link")
        assert acks_for(forger(key, system=255, component=190), AP_MANUAL) > 0, "no ack for the signed command"


def test_signed_patrol_runs_and_unsigned_spoofs_change_nothing(start_sitl, tmp_path):
    port = free_udp_port()
    sitl = start_sitl(real_sitl.start_ardupilot, args=("--serial2", f"udpclient:127.0.0.1:{port}"))
    key = os.urandom(32)
    sitl.setup_signing(key)
    sitl.wait(lambda: sitl.watch.last_heartbeat_s > time.monotonic() - 1.5, 5.0,
              "heartbeats on the signed watcher link")
    only_signed_commands_are_taken(port, sitl, key)

    key_file = tmp_path / "link.key"
    key_file.write_bytes(key)
    key_file.chmod(0o600)
    mission = courses.course_mission(tmp_path / "open.toml", "open", log_dir=tmp_path / "logs",
                                     vehicle_extra=f'signing_key_file = "{key_file}"\nrequire_signing = true')
    with DaemonProcess(mission, f"udpin:127.0.0.1:{port}", "ardupilot", tmp_path / "logs") as daemon:
        sitl.wait(lambda: sitl.watch.mode == AP_GUIDED and sitl.watch.armed, 40.0,
                  f"the signed daemon taking control:\n{daemon.log()[-1500:]}")
        t0 = time.monotonic()
        sitl.wait(lambda: sitl.driven_m(t0) > DRIVE_M, 20.0, f"{DRIVE_M:g} m of signed patrol")

        # The stranger: the autopilot's ids, MANUAL and disarmed, and a position 50 m off; unsigned, and
        # signed with another key.
        frames = []
        for mav in (forger(), forger(os.urandom(32))):
            boot_ms = sitl.watch.track[-1][4]
            lat, lon = sitl.watch.track[-1][1], sitl.watch.track[-1][2]
            frames.append(lambda mav=mav: mav.heartbeat_encode(M.MAV_TYPE_GROUND_ROVER, M.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                               M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, AP_MANUAL,
                                                               M.MAV_STATE_STANDBY).pack(mav))
            frames.append(lambda mav=mav, b=boot_ms, la=lat, lo=lon: mav.global_position_int_encode(
                b + int((time.monotonic() - t0) * 1000), int((la + 4.5e-4) * 1e7), int(lo * 1e7), 50000, 0,
                0, 0, 0, 0).pack(mav))
        sent = 0
        t_spoof = time.monotonic()
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as stranger:
            stranger.settimeout(0.0)
            replies = 0
            while time.monotonic() - t_spoof < SPOOF_S:
                for frame in frames:
                    stranger.sendto(frame(), ("127.0.0.1", port))
                    sent += 1
                time.sleep(1.0 / SPOOF_HZ)
                try:
                    while stranger.recv(4096):
                        replies += 1
                except (BlockingIOError, socket.timeout):
                    pass
        with sitl.lock:
            modes = {(m, a) for t, m, a in sitl.watch.modes if t > t_spoof} | {(sitl.watch.mode, sitl.watch.armed)}
        assert modes == {(AP_GUIDED, True)}, f"the vehicle left GUIDED during the spoofing: {modes}"
        assert sitl.driven_m(t_spoof) > 0.6 * SPOOF_S * 0.8, "the patrol did not go on through the spoofing"
        assert replies == 0, "the daemon answered the stranger"
        log = daemon.log()
        assert not re.search(r"paused|pilot took over|position in doubt|link_lost", log), log[-2000:]
        assert daemon.stop() == 0
        sitl.wait(lambda: sitl.watch.mode == AP_HOLD, 5.0, "HOLD after SIGTERM (signed)")

    summary = real_runs.summary(daemon.run_dir())
    assert summary["input_dropped"].get("unsigned or wrongly signed", 0) >= sent, summary["input_dropped"]
    assert set(summary["time_in_state_s"]) <= {"connecting", "waiting_fix", "engaging", "patrolling", "stopping"}
    assert (tmp_path / "logs" / "signing-timestamps.json").is_file() or any(
        (tmp_path / "logs").rglob("signing-timestamps.json"))
