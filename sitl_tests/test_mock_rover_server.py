"""The socket server with real mavutil clients: several ground stations at once, TCP clients coming and
going, and signing as a signing-enabled autopilot does it."""

import os
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from sitl_tests.mavutil_wait import wait_for  # noqa: E402
from sitl_tests.mock_rover import MockRover, MockRoverServer, RoverConfig  # noqa: E402

M = mavutil.mavlink
URLS = ["udpin:127.0.0.1:0", "tcpin:127.0.0.1:0"]


def client(server, url, sysid, **kw):
    host, port = server.addresses[url]
    kind = "udpout" if url.startswith("udpin") else "tcp"
    return mavutil.mavlink_connection(f"{kind}:{host}:{port}", source_system=sysid, **kw)


def recv(m, kind, timeout_s=5.0, cond=lambda msg: True):
    return wait_for(m, kind, timeout_s, cond)


def count(m, kind, seconds):
    n, end = 0, time.monotonic() + seconds
    while (left := end - time.monotonic()) > 0:
        if m.recv_match(type=kind, blocking=True, timeout=left) is not None:
            n += 1
    return n


def test_a_gcs_and_a_companion_at_once_on_udp_and_tcp():
    rover = MockRover(RoverConfig(ekf_settle_s=1.0))
    with MockRoverServer(rover, URLS, speedup=2.0) as server:
        gcs, companion = client(server, URLS[0], 255), client(server, URLS[1], 254)
        try:
            gcs.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            assert recv(gcs, "HEARTBEAT") and recv(companion, "HEARTBEAT")
            companion.mav.command_long_send(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                            M.MAVLINK_MSG_ID_ATTITUDE, 50_000, 0, 0, 0, 0, 0)
            ack = recv(companion, "COMMAND_ACK", cond=lambda a: a.command == M.MAV_CMD_SET_MESSAGE_INTERVAL)
            assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED
            fast = count(companion, "ATTITUDE", 1.0)
            count(gcs, "ATTITUDE", 0.1)  # drain what queued up meanwhile
            slow = count(gcs, "ATTITUDE", 1.0)
            assert fast >= 25 and slow <= 4  # 20 Hz x2 speedup on the companion's channel, 1 Hz on the GCS's
            assert len(rover.ports) == 2
        finally:
            companion.close()
            gcs.close()
        deadline = time.monotonic() + 5
        while len(rover.ports) > 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert len(rover.ports) == 1  # the TCP client left: its channel is gone
    assert server.error is None


def test_signing_with_a_real_client():
    key = bytes(range(1, 33))
    rover = MockRover(RoverConfig(signing_key=key, ekf_settle_s=1.0))
    with MockRoverServer(rover, URLS[:1], speedup=2.0) as server:
        plain = client(server, URLS[0], 250)
        plain.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        assert recv(plain, "HEARTBEAT") is not None  # signed traffic is readable without the key
        plain.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 21196, 0, 0, 0, 0, 0)
        assert recv(plain, "COMMAND_ACK", 2.0) is None and not rover.truth.armed
        plain.close()
        signed = client(server, URLS[0], 251)
        signed.setup_signing(key, sign_outgoing=True)
        try:
            signed.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 21196, 0, 0, 0, 0, 0)
            ack = recv(signed, "COMMAND_ACK", cond=lambda a: a.command == M.MAV_CMD_COMPONENT_ARM_DISARM)
            assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED
            assert signed.mav.signing.goodsig_count > 0 and signed.mav.signing.badsig_count == 0
            with server.lock:
                assert rover.truth.armed
        finally:
            signed.close()
    assert server.error is None
