"""pymavlink's codec with a parser that resynchronises: a corrupted frame costs only itself.

pymavlink, like the C library the autopilots use, trusts a frame's length byte before it has checked the
frame: a frame cut short on a noisy radio, or a byte that only looks like a start of frame, takes the next
bytes as its own, fails its checksum and drops them all, genuine frames among them. A burst of such frames
can swallow every HEARTBEAT for seconds. Here a candidate is a frame only when its message is known and its
checksum good; otherwise scanning resumes at the byte after its start, so the genuine frames it overlapped
are still found. A checksummed frame is whole, and one refused after that (a missing or wrong signature) is
skipped whole.

Ordinary frames (unsigned MAVLink 2 of a known message on a link without signing, nearly all of a rover's
130 messages a second) are decoded straight into the messages pymavlink's decode would make (same fields,
header, buffers); pymavlink's decode re-derives each type's layout per frame, which was most of the
daemon's parsing time. Everything else is decoded by pymavlink.
"""

from __future__ import annotations

import functools
import re

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

V1_MAGIC = mavlink2.PROTOCOL_MARKER_V1
V2_MAGIC = mavlink2.PROTOCOL_MARKER_V2
START = re.compile(b"[\xfd\xfe]")  # the two start-of-frame bytes
V1_HEADER_BYTES = mavlink2.HEADER_LEN_V1
V2_HEADER_BYTES = mavlink2.HEADER_LEN_V2
CRC_BYTES = 2
SIGNATURE_BLOCK_BYTES = mavlink2.MAVLINK_SIGNATURE_BLOCK_LEN
SIGNED = mavlink2.MAVLINK_IFLAG_SIGNED


@functools.cache
def _layout(msg_id: int):
    """(message class, payload size, [(tuple index, length)] in field order, the tuple indices alone when
    every field is a number) of a known message, else None: the fields pymavlink's decode picks out of the
    unpacked payload tuple. A message of numbers only (most of a rover's stream) needs no array or string
    handling."""
    msgtype = mavlink2.mavlink_map.get(msg_id)
    if msgtype is None:
        return None
    lengths = msgtype.lengths
    picks = [(sum(lengths[:order]), lengths[order]) for order in msgtype.orders]
    numbers_only = "char" not in msgtype.fieldtypes and all(length == 1 for _, length in picks)
    return msgtype, msgtype.unpacker.size, picks, tuple(tip for tip, _ in picks) if numbers_only else None


def _frame_bytes(buf: bytearray, i: int) -> int | None:
    """The length of the frame that would start at buf[i]: None while its header is incomplete, 0 if no frame
    can start there (MAVLink 2 incompatibility flags this codec does not know)."""
    if buf[i] == V2_MAGIC:
        if len(buf) < i + 3:
            return None
        flags = buf[i + 2]
        if flags & ~SIGNED:
            return 0
        return buf[i + 1] + V2_HEADER_BYTES + CRC_BYTES + (SIGNATURE_BLOCK_BYTES if flags & SIGNED else 0)
    if len(buf) < i + 2:
        return None
    return buf[i + 1] + V1_HEADER_BYTES + CRC_BYTES


class ResyncingMAVLink(mavlink2.MAVLink):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._pending = bytearray()

    def parse_buffer(self, s) -> list:
        """The messages of the frames that data completes; a partial frame at its end waits for more."""
        buf = self._pending + s
        out, i = [], 0
        while (start := START.search(buf, i)) is not None:
            i = start.start()
            length = _frame_bytes(buf, i)
            if length is None or i + length > len(buf):
                break
            frame = buf[i:i + length]
            if not length or not self._checksum_good(frame):
                i += 1
                continue
            i += length
            msg = self._message(frame)
            if msg is not None:
                out.append(msg)
        else:
            i = len(buf)
        self._pending = buf[i:]
        return out

    @staticmethod
    def _checksum_good(frame: bytearray) -> bool:
        if frame[0] == V2_MAGIC:
            msg_id = frame[7] | frame[8] << 8 | frame[9] << 16
            end = len(frame) - (SIGNATURE_BLOCK_BYTES if frame[2] & SIGNED else 0)
        else:
            msg_id, end = frame[5], len(frame)
        msgtype = mavlink2.mavlink_map.get(msg_id)
        if msgtype is None:
            return False  # no crc_extra to check it by: not known to be a frame
        crcbuf = frame[1:end - CRC_BYTES]
        crcbuf.append(msgtype.crc_extra)
        return mavlink2.x25crc(crcbuf).crc == frame[end - 2] | frame[end - 1] << 8

    def _message(self, frame: bytearray):
        """The message of a checksummed frame, None if it is refused (signature, contents)."""
        if frame[0] == V2_MAGIC and not frame[2] & SIGNED and self.signing.secret_key is None:
            return self._plain(frame)
        try:
            return self.decode(frame)
        except mavlink2.MAVError:
            return None

    @staticmethod
    def _plain(msgbuf: bytearray):
        """The message of a checksummed, unsigned MAVLink 2 frame, as pymavlink's decode makes it."""
        msg_id = msgbuf[7] | msgbuf[8] << 8 | msgbuf[9] << 16
        msgtype, size, picks, number_tips = _layout(msg_id)
        payload = msgbuf[V2_HEADER_BYTES:-CRC_BYTES]
        if len(payload) < size:
            payload.extend(bytes(size - len(payload)))  # MAVLink 2 trims trailing zeros
        t = msgtype.unpacker.unpack(payload[:size])
        if number_tips is not None:
            fields = [t[tip] for tip in number_tips]
        else:
            fields = [t[tip] if length == 1 or isinstance(t[tip], bytes) else list(t[tip:tip + length])
                      for tip, length in picks]
            fields = [f.rstrip(b"\x00") if isinstance(f, bytes) else f for f in fields]
        try:
            m = msgtype(*fields)
        except Exception:  # noqa: BLE001 - pymavlink's decode refuses such a frame too
            return None
        m._signed = False
        m._msgbuf = msgbuf
        m._payload = msgbuf[6:-CRC_BYTES]  # pymavlink's offset, kept for identical messages
        m._crc = msgbuf[-2] | msgbuf[-1] << 8
        m._header = mavlink2.MAVLink_header(msg_id, 0, msgbuf[3], msgbuf[1], msgbuf[4], msgbuf[5], msgbuf[6])
        return m
