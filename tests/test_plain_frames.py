"""The direct path for plain MAVLink 2 frames gives exactly what pymavlink's own parser gives."""

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as M

from companion.adapters.plain_frames import PlainFramesMAVLink


def _frames() -> list[bytes]:
    tx = M.MAVLink(None, 1, 1)
    msgs = [
        M.MAVLink_heartbeat_message(10, 3, 129, 15, 4, 3),
        M.MAVLink_distance_sensor_message(1000, 20, 1200, 500, 0, 10, 1, 0, 0.17, 0.17, [0, 0, 0, 0], 0),
        M.MAVLink_global_position_int_message(5000, 444268000, 261025000, 80000, 0, 12, -7, 0, 9000),
        M.MAVLink_statustext_message(6, b"EKF3 IMU0 origin set", 0, 0),
        M.MAVLink_param_value_message(b"SERVO1_FUNCTION", 73.0, 9, 900, 5),
        M.MAVLink_obstacle_distance_message(1, 0, list(range(72)), 5, 20, 1000, 5.0, 0.0, 12),
        M.MAVLink_attitude_message(100, 0.0, 0.0, 1.2, 0.0, 0.0, -0.1),
    ]
    out = []
    for m in msgs:
        out.append(m.pack(tx))
        tx.seq = (tx.seq + 1) % 256
    out.append(M.MAVLink_heartbeat_message(10, 3, 129, 15, 4, 3).pack(tx, force_mavlink1=True))  # MAVLink 1
    return out


def _stream(rng: np.random.Generator) -> bytes:
    frames = _frames()
    data = bytearray()
    for _ in range(200):
        f = bytearray(frames[rng.integers(len(frames))])
        roll = rng.random()
        if roll < 0.05:
            f[-1] ^= 0xFF  # bad checksum
        elif roll < 0.08:
            f = bytearray(rng.integers(0, 256, 7).tolist())  # line noise
        elif roll < 0.1:
            f[2] = 0x02  # unknown incompat flag
        data += f
    return bytes(data)


def _seen(mav, msgs):
    return [(m.get_type(), str(m), bytes(m.get_msgbuf()), m._payload and bytes(m._payload), m._crc,
             vars(m._header) if m.get_type() != "BAD_DATA" else None) for m in msgs or ()] + \
        [(mav.total_packets_received, mav.total_bytes_received, mav.total_receive_errors)]


def test_same_messages_and_counters_as_pymavlink_whatever_the_chunking():
    rng = np.random.default_rng(7)
    for _ in range(20):
        data = _stream(rng)
        cuts = sorted(rng.integers(0, len(data), 30).tolist())
        fast, stock = PlainFramesMAVLink(None, 1, 191), M.MAVLink(None, 1, 191)
        fast.robust_parsing = stock.robust_parsing = True
        for a, b in zip([0] + cuts, cuts + [len(data)]):
            assert _seen(fast, fast.parse_buffer(data[a:b])) == _seen(stock, stock.parse_buffer(data[a:b]))


def test_plain_frames_take_the_direct_path():
    fast = PlainFramesMAVLink(None, 1, 191)
    fast.robust_parsing = True
    calls = []
    fast.decode = lambda buf: calls.append(buf)  # pymavlink's decode: not reached by plain frames
    msgs = fast.parse_buffer(b"".join(_frames()[:-1]))
    assert [m.get_type() for m in msgs] == ["HEARTBEAT", "DISTANCE_SENSOR", "GLOBAL_POSITION_INT", "STATUSTEXT",
                                            "PARAM_VALUE", "OBSTACLE_DISTANCE", "ATTITUDE"]
    assert msgs[3].text == "EKF3 IMU0 origin set" and msgs[5].distances[:3] == [0, 1, 2]
    assert not calls
