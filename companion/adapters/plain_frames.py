"""pymavlink's MAVLink 2 codec with a direct path for the frames a link carries nearly all the time: whole,
unsigned MAVLink 2 frames of known messages with a good checksum, on a link without signing.

pymavlink parses a buffer one frame per parse_char call and decodes each through a general routine that
re-derives every message type's layout; at a rover's 130 messages a second that is most of the daemon's
parsing time. Here each type's layout is worked out once and such frames become the very messages pymavlink
would make (same fields, header, buffers, counters). At the first frame that is anything else - a partial
frame, a bad prefix or checksum, a signed or unknown message, flags set - the rest of the buffer goes to
pymavlink as it is, so errors and odd input are handled exactly as pymavlink handles them.
"""

from __future__ import annotations

import functools

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

V2_MAGIC = mavlink2.PROTOCOL_MARKER_V2
V2_HEADER_BYTES = mavlink2.HEADER_LEN_V2
CRC_BYTES = 2


@functools.cache
def _layout(msg_id: int):
    """(message class, payload size, [(tuple index, length)] in field order) of a known message, else None:
    the fields pymavlink's decode picks out of the unpacked payload tuple."""
    msgtype = mavlink2.mavlink_map.get(msg_id)
    if msgtype is None:
        return None
    lengths = msgtype.lengths
    picks = [(sum(lengths[:order]), lengths[order]) for order in msgtype.orders]
    return msgtype, msgtype.unpacker.size, picks


class PlainFramesMAVLink(mavlink2.MAVLink):
    def parse_buffer(self, s):
        if (self.buf_len() or not self.robust_parsing or self.signing.secret_key is not None
                or self.callback is not None or mavlink2.MAVLINK_IGNORE_CRC):
            return super().parse_buffer(s)
        out = []
        i, n = 0, len(s)
        while i + 3 <= n and s[i] == V2_MAGIC and s[i + 2] == 0:  # incompat_flags 0: unsigned
            end = i + s[i + 1] + V2_HEADER_BYTES + CRC_BYTES
            if end > n:
                break
            msg = self._plain(bytearray(s[i:end]))
            if msg is None:
                break
            out.append(msg)
            i = end
        if i:
            self.total_bytes_received += i
            self.total_packets_received += len(out)
            self.expected_length = V2_HEADER_BYTES + CRC_BYTES  # where pymavlink leaves it after a v2 frame
        rest = super().parse_buffer(s[i:]) if i < n else None
        return out + rest if rest else (out or None)

    def _plain(self, msgbuf: bytearray):
        """The message of one whole unsigned v2 frame, as pymavlink's decode makes it; None unless the type
        is known and the checksum good."""
        msg_id = msgbuf[7] | msgbuf[8] << 8 | msgbuf[9] << 16
        layout = _layout(msg_id)
        if layout is None:
            return None
        msgtype, size, picks = layout
        crc = msgbuf[-2] | msgbuf[-1] << 8
        crcbuf = msgbuf[1:-CRC_BYTES]
        crcbuf.append(msgtype.crc_extra)
        if mavlink2.x25crc(crcbuf).crc != crc:
            return None
        payload = msgbuf[V2_HEADER_BYTES:-CRC_BYTES]
        if len(payload) < size:
            payload.extend(bytes(size - len(payload)))  # MAVLink 2 trims trailing zeros
        t = msgtype.unpacker.unpack(payload[:size])
        fields = [t[tip] if length == 1 or isinstance(t[tip], bytes) else list(t[tip:tip + length])
                  for tip, length in picks]
        fields = [f.rstrip(b"\x00") if isinstance(f, bytes) else f for f in fields]
        try:
            m = msgtype(*fields)
        except Exception:  # noqa: BLE001 - pymavlink turns this into BAD_DATA; let it
            return None
        m._signed = False
        m._msgbuf = msgbuf
        m._payload = msgbuf[6:-CRC_BYTES]  # pymavlink's offset, kept for identical messages
        m._crc = crc
        m._header = mavlink2.MAVLink_header(msg_id, 0, msgbuf[3], msgbuf[1], msgbuf[4], msgbuf[5], msgbuf[6])
        return m
