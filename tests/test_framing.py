"""The resynchronising parser finds every intact frame, whatever is corrupted round it and however the stream
is chunked, and decodes each exactly as pymavlink does."""

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as M

from companion.adapters.framing import ResyncingMAVLink
from companion.adapters.mavlink_signing import SigningMAVLink, SigningSetup


def _messages():
    return [
        M.MAVLink_heartbeat_message(10, 3, 129, 15, 4, 3),
        M.MAVLink_distance_sensor_message(1000, 20, 1200, 500, 0, 10, 1, 0, 0.17, 0.17, [0, 0, 0, 0], 0),
        M.MAVLink_global_position_int_message(5000, 444268000, 261025000, 80000, 0, 12, -7, 0, 9000),
        M.MAVLink_statustext_message(6, b"EKF3 IMU0 origin set", 0, 0),
        M.MAVLink_param_value_message(b"SERVO1_FUNCTION", 73.0, 9, 900, 5),
        M.MAVLink_obstacle_distance_message(1, 0, list(range(72)), 5, 20, 1000, 5.0, 0.0, 12),
        M.MAVLink_attitude_message(100, 0.0, 0.0, 1.2, 0.0, 0.0, -0.1),
    ]


def _frames(tx=None) -> list[bytes]:
    tx = tx or M.MAVLink(None, 1, 1)
    out = []
    for m in _messages():
        out.append(m.pack(tx))
        tx.seq = (tx.seq + 1) % 256
    out.append(M.MAVLink_heartbeat_message(10, 3, 129, 15, 4, 3).pack(tx, force_mavlink1=True))  # MAVLink 1
    return out


def _corrupted_stream(rng: np.random.Generator) -> tuple[bytes, list[bytes]]:
    """A stream with every kind of damage a radio link does, and the intact frames in it, in order."""
    frames = _frames()
    data, intact = bytearray(), []
    for _ in range(200):
        f = bytearray(frames[rng.integers(len(frames))])
        roll = rng.random()
        if roll < 0.1:
            f = f[:rng.integers(1, len(f))]  # cut short: its length byte claims the next frame's bytes
        elif roll < 0.15:
            f[-1] ^= 0xFF  # bad checksum
        elif roll < 0.2:
            f = bytearray(rng.integers(0, 256, 7).tolist()) + bytes([0xFD, 0xFF])  # noise, a false start
        elif roll < 0.22:
            f[2] = 0x02  # unknown incompat flag
        else:
            intact.append(bytes(f))
        data += f
    # A damaged frame at the end claims bytes yet to come, and the frames after it wait for them: the link
    # carries on (zeros here, which start no frame).
    return bytes(data + bytes(300)), intact


def _seen(msgs):
    return [(m.get_type(), str(m), bytes(m.get_msgbuf()), m._payload and bytes(m._payload), m._crc,
             vars(m._header)) for m in msgs]


def _chunks(data: bytes, rng: np.random.Generator):
    cuts = sorted(rng.integers(0, len(data), 30).tolist())
    return [data[a:b] for a, b in zip([0] + cuts, cuts + [len(data)])]


def test_every_intact_frame_is_found_and_decoded_as_pymavlink_does_whatever_the_chunking():
    rng = np.random.default_rng(7)
    for _ in range(20):
        data, intact = _corrupted_stream(rng)
        ours = ResyncingMAVLink(None, 1, 191)
        found = [m for chunk in _chunks(data, rng) for m in ours.parse_buffer(chunk)]
        assert _seen(found) == _seen(M.MAVLink(None, 1, 191).decode(bytearray(f)) for f in intact)


def test_pymavlink_loses_intact_frames_behind_a_damaged_one():
    # What the parser is for: pymavlink, like the autopilots' C parser, drops the bytes a damaged frame claims.
    data, intact = _corrupted_stream(np.random.default_rng(7))
    stock = M.MAVLink(None, 1, 191)
    stock.robust_parsing = True
    decoded = [m for m in stock.parse_buffer(data) or () if m.get_type() != "BAD_DATA"]
    assert len(decoded) < len(intact) - 5
    assert len(ResyncingMAVLink(None, 1, 191).parse_buffer(data)) == len(intact)


def test_a_partial_frame_waits_for_the_rest():
    frame = _frames()[2]
    ours = ResyncingMAVLink(None, 1, 191)
    assert ours.parse_buffer(frame[:3]) == [] and ours.parse_buffer(frame[3:-1]) == []
    assert [m.get_type() for m in ours.parse_buffer(frame[-1:])] == ["GLOBAL_POSITION_INT"]


def test_plain_frames_take_the_direct_path():
    ours = ResyncingMAVLink(None, 1, 191)
    calls = []
    ours.decode = lambda buf: calls.append(buf)  # pymavlink's decode: not reached by plain frames
    msgs = ours.parse_buffer(b"".join(_frames()[:-1]))
    assert [m.get_type() for m in msgs] == ["HEARTBEAT", "DISTANCE_SENSOR", "GLOBAL_POSITION_INT", "STATUSTEXT",
                                            "PARAM_VALUE", "OBSTACLE_DISTANCE", "ATTITUDE"]
    assert msgs[3].text == "EKF3 IMU0 origin set" and msgs[5].distances[:3] == [0, 1, 2]
    assert not calls


def test_on_a_signed_link_truncated_frames_cost_no_genuine_frame_and_each_unsigned_one_is_refused_once():
    key = bytes(range(32))
    autopilot = M.MAVLink(None, 1, 1)
    autopilot.signing.secret_key, autopilot.signing.sign_outgoing, autopilot.signing.timestamp = key, True, 5000
    attacker = M.MAVLink(None, 1, 1)
    genuine = [f for _ in range(5) for f in _frames(autopilot)[:-1]]  # each signed afresh: no replays
    forged = _frames(attacker)[:-1] * 5
    rng = np.random.default_rng(3)
    data, refused = bytearray(), 0
    for g, f in zip(genuine, forged):
        if rng.random() < 0.5:
            data += f[:rng.integers(1, len(f))]
        else:
            data += f
            refused += 1
        data += g
    daemon = SigningMAVLink(None, 1, 191, signing=SigningSetup(key, True, 1000))
    found = [m for chunk in _chunks(bytes(data), rng) for m in daemon.parse_buffer(chunk)]
    assert [bytes(m.get_msgbuf()) for m in found] == genuine
    assert daemon.rejected == refused
