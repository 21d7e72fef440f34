"""The mock's mission, fence and rally lists, uploaded and downloaded over the MAVLink mission protocol the
way each autopilot serves it, refusals included.

ArduPilot (libraries/GCS_MAVLink/MissionItemProtocol.cpp, measured on Rover SITL 4.7-dev): the mission's
item 0 is home, so an empty mission counts 1; a download while an upload is under way is refused with
MISSION_ACK DENIED, an item beyond the list with INVALID_SEQUENCE; it keeps no state for a download (no
ack awaited); a list type it does not have is answered MISSION_ACK UNSUPPORTED. It asks for uploaded items with MISSION_REQUEST (not _INT) every second until the item comes
and cancels the upload (OPERATION_CANCELLED) after 8 s without one; an item out of turn gets
INVALID_SEQUENCE and the upload goes on; an upload from another system while one runs is DENIED. The
mission is written item by item as it arrives (an upload cut short leaves a mix), the fence only when
complete. MISSION_CURRENT carries the mission's count less home (`total`) and no plan ids.

PX4 (src/modules/mavlink/mavlink_mission.cpp): one transfer at a time with one partner. A download request
while another transfer runs is ignored ("Mission download request ignored, already active"); an item
request other than the expected one or the one before it ends the download with MISSION_ACK ERROR, so does
one beyond the list; an item request with no download is ignored; a list type it does not have counts 0. Uploads ask with MISSION_REQUEST_INT,
again after 0.25 s, and time out after 5 s without a message; an item out of turn is ignored, an upload
from another partner while one runs gets ERROR, a fence polygon of fewer than 3 vertices or a fence item in
the mission ERROR. Lists are replaced only when complete. Every list has a CRC32 id, sent in MISSION_COUNT,
in the final MISSION_ACK and (mission_id, fence_id) in MISSION_CURRENT - fields pymavlink's dialects lack,
so the mock's frames carry them as zero, as firmware that keeps no ids does.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

M = mavlink2
ACCEPTED, ERROR, INVALID_SEQUENCE, DENIED, CANCELLED = 0, 1, 13, 14, 15
UNSUPPORTED, NO_SPACE = 3, 4
FENCE_TYPES = (M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
               M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION)
MISSION_TYPES = (0, 1, 2)
MAX_ITEMS = 700


@dataclass
class _Upload:
    mission_type: int
    count: int
    partner: tuple[int, int]
    items: list = field(default_factory=list)
    last_request_s: float = 0.0
    last_heard_s: float = 0.0


class MissionServer:
    """The lists and the transfer in progress; `handle` answers one message, `update` runs the upload's
    timers. Replies are returned as (message, to everyone) pairs: a plan change is the autopilot's news
    for every link only through MISSION_CURRENT, so every reply goes back on the link it came in on."""

    def __init__(self, flavour: str, home):
        self.flavour = flavour  # "ardupilot" | "px4"
        self.home = home  # () -> (lat_deg, lon_deg, alt_m)
        self.lists: dict[int, list] = {t: [] for t in MISSION_TYPES}  # MISSION_ITEM_INT messages, seq order
        self.ids: dict[int, int] = {t: 0 for t in MISSION_TYPES}
        self.upload: _Upload | None = None
        self.download: tuple[int, tuple[int, int], int] | None = None  # PX4: (type, partner, next seq)
        self.texts: list[str] = []  # STATUSTEXTs the autopilot would send

    # -- what the vehicle reports -----------------------------------------------------------------------
    def count(self, mission_type: int) -> int:
        n = len(self.lists[mission_type])
        return n + 1 if self.flavour == "ardupilot" and mission_type == 0 else n

    def mission_current(self):
        total = self.count(0) - 1 if self.flavour == "ardupilot" else (self.count(0) or 65535)
        state = 1 if not self.lists[0] else 2  # MISSION_STATE_NO_MISSION, NOT_STARTED
        return M.MAVLink_mission_current_message(0, max(total, 0), state, 0)

    def item(self, mission_type: int, seq: int, target: tuple[int, int]):
        if self.flavour == "ardupilot" and mission_type == 0:
            if seq == 0:
                lat, lon, alt = self.home()
                return M.MAVLink_mission_item_int_message(*target, 0, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_WAYPOINT, 0,
                                                          1, 0, 0, 0, 0, round(lat * 1e7), round(lon * 1e7), alt, 0)
            stored = self.lists[0][seq - 1]
        else:
            stored = self.lists[mission_type][seq]
        return M.MAVLink_mission_item_int_message(*target, seq, stored.frame, stored.command, 0, stored.autocontinue,
                                                  stored.param1, stored.param2, stored.param3, stored.param4,
                                                  stored.x, stored.y, stored.z, mission_type)

    # -- messages in ----------------------------------------------------------------------------------
    def handle(self, msg, now_s: float) -> list:
        kind = msg.get_type()
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        mission_type = getattr(msg, "mission_type", 0)
        if mission_type not in MISSION_TYPES:
            # A type neither has (measured): ArduPilot refuses it, PX4 counts it empty.
            if self.flavour == "ardupilot":
                return [self._ack_to(partner, UNSUPPORTED, mission_type)]
            return [M.MAVLink_mission_count_message(*partner, 0, mission_type)] if kind == "MISSION_REQUEST_LIST" \
                else []
        handler = {"MISSION_REQUEST_LIST": self._request_list, "MISSION_REQUEST_INT": self._request_item,
                   "MISSION_REQUEST": self._request_item, "MISSION_COUNT": self._count,
                   "MISSION_ITEM_INT": self._item, "MISSION_ACK": self._ack,
                   "MISSION_CLEAR_ALL": self._clear}.get(kind)
        return [] if handler is None else handler(msg, partner, mission_type, now_s)

    def _ack_to(self, partner, result: int, mission_type: int):
        return M.MAVLink_mission_ack_message(*partner, result, mission_type)

    def _request_list(self, msg, partner, mission_type, now_s) -> list:
        if self.flavour == "ardupilot":
            if self.upload is not None:
                return [self._ack_to(partner, DENIED, mission_type)]
            return [M.MAVLink_mission_count_message(*partner, self.count(mission_type), mission_type)]
        busy = self.upload is not None or (self.download is not None and self.download[:2] != (mission_type, partner))
        if busy:
            self.texts.append("Mission download request ignored, already active")
            return []
        self.download = (mission_type, partner, 0)
        return [M.MAVLink_mission_count_message(*partner, self.count(mission_type), mission_type)]

    def _request_item(self, msg, partner, mission_type, now_s) -> list:
        seq = msg.seq
        if self.flavour == "ardupilot":
            if self.upload is not None:
                return [self._ack_to(partner, DENIED, mission_type)]
            if seq >= self.count(mission_type):
                return [self._ack_to(partner, INVALID_SEQUENCE, mission_type)]
            return [self.item(mission_type, seq, partner)]
        if self.download is None:
            if self.upload is not None:
                self.texts.append("WPM: REJ. CMD: Busy")
            return []  # no download: ignored (PX4 notes that some OSDs send stray requests)
        d_type, d_partner, expected = self.download
        if d_partner != partner or d_type != mission_type:
            return []
        if seq == expected and seq < self.count(mission_type):
            self.download = (d_type, d_partner, expected + 1)
        elif seq != expected - 1 or seq >= self.count(mission_type):
            self.download = None
            self.texts.append("WPM: REJ. CMD: Req. WP was unexpected")
            return [self._ack_to(partner, ERROR, mission_type)]
        return [self.item(mission_type, seq, partner)]

    def _ack(self, msg, partner, mission_type, now_s) -> list:
        if self.flavour == "px4" and self.download is not None and self.download[:2] == (mission_type, partner):
            self.download = None
        return []

    def _count(self, msg, partner, mission_type, now_s) -> list:
        up = self.upload
        if up is not None:
            if self.flavour == "ardupilot":
                if partner != up.partner:
                    return [self._ack_to(partner, DENIED, mission_type)]
            elif partner != up.partner or up.items:
                return [self._ack_to(partner, ERROR, mission_type)]
        elif self.flavour == "px4" and self.download is not None:
            return [self._ack_to(partner, ERROR, self.download[0])]  # PX4 acks with the busy transfer's type
        if msg.count > MAX_ITEMS:
            return [self._ack_to(partner, NO_SPACE, mission_type)]
        if msg.count == 0:
            self.upload = None
            self._store(mission_type, [])
            return [self._ack_to(partner, ACCEPTED, mission_type)]
        self.upload = _Upload(mission_type, msg.count, partner, last_request_s=now_s, last_heard_s=now_s)
        if self.flavour == "ardupilot" and mission_type == 0:
            del self.lists[0][max(msg.count - 1, 0):]  # written in place: the list is cut to the new length
        return [self._request(0)]

    def _request(self, seq: int):
        up = self.upload
        if self.flavour == "ardupilot":
            return M.MAVLink_mission_request_message(*up.partner, seq, up.mission_type)
        return M.MAVLink_mission_request_int_message(*up.partner, seq, up.mission_type)

    def _item(self, msg, partner, mission_type, now_s) -> list:
        up = self.upload
        if up is None:
            return [] if self.flavour == "ardupilot" else [self._ack_to(partner, ERROR, mission_type)]
        if partner != up.partner:
            return [self._ack_to(partner, DENIED if self.flavour == "ardupilot" else ERROR, mission_type)]
        if mission_type != up.mission_type:
            return [self._ack_to(partner, ERROR, mission_type)]
        up.last_heard_s = now_s
        if msg.seq != len(up.items):
            return [self._ack_to(partner, INVALID_SEQUENCE, mission_type)] if self.flavour == "ardupilot" else []
        if self.flavour == "px4" and self._refused(msg, mission_type):
            self.upload = None
            return [self._ack_to(partner, ERROR, mission_type)]
        up.items.append(msg)
        if self.flavour == "ardupilot" and mission_type == 0 and msg.seq > 0:
            stored = self.lists[0]
            if msg.seq - 1 < len(stored):
                stored[msg.seq - 1] = msg
            else:
                stored.append(msg)
        if len(up.items) < up.count:
            up.last_request_s = now_s
            return [self._request(len(up.items))]
        self.upload = None
        if not (self.flavour == "ardupilot" and mission_type == 0):
            self._store(mission_type, up.items)
        else:
            self.ids[0] = _crc(self.lists[0])
        return [self._ack_to(partner, ACCEPTED, mission_type)]

    @staticmethod
    def _refused(msg, mission_type: int) -> bool:
        if mission_type == 0:
            return msg.command in FENCE_TYPES or msg.command == M.MAV_CMD_NAV_RALLY_POINT
        if mission_type == 1 and msg.command in FENCE_TYPES[:2]:
            return msg.param1 < 3
        return False

    def _clear(self, msg, partner, mission_type, now_s) -> list:
        if self.upload is not None:
            return [self._ack_to(partner, ERROR, mission_type)]
        self._store(mission_type, [])
        return [self._ack_to(partner, ACCEPTED, mission_type)]

    def _store(self, mission_type: int, items: list) -> None:
        items = list(items)
        if self.flavour == "ardupilot" and mission_type == 0:
            items = items[1:]  # item 0 is home, kept apart
        self.lists[mission_type] = items
        self.ids[mission_type] = _crc(items)

    # -- timers ---------------------------------------------------------------------------------------
    def update(self, now_s: float) -> list:
        """Requests resent, or the upload given up, as each autopilot's timers say."""
        up = self.upload
        if up is None:
            return []
        if self.flavour == "ardupilot":
            if now_s - up.last_heard_s > 8.0:
                self.upload = None
                return [self._ack_to(up.partner, CANCELLED, up.mission_type)]
            if now_s - up.last_request_s > 1.0:
                up.last_request_s = now_s
                return [self._request(len(up.items))]
            return []
        if now_s - up.last_heard_s > 5.0:
            self.upload = None
            self.texts.append("Operation timeout")
            return []
        if now_s - up.last_request_s > 0.25:
            up.last_request_s = now_s
            return [self._request(len(up.items))]
        return []


def _crc(items: list) -> int:
    """A plan id, as PX4 makes one: a CRC32 over the items' fields (0 for an empty list)."""
    if not items:
        return 0
    text = ";".join(f"{m.command},{m.frame},{m.param1:g},{m.param2:g},{m.param3:g},{m.param4:g},{m.x},{m.y},"
                    f"{m.z:g}" for m in items)
    return zlib.crc32(text.encode()) or 1
