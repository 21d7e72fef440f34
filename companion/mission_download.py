"""Downloading the autopilot's mission and fence over the MAVLink mission protocol, sans-IO.

    client                         autopilot
    MISSION_REQUEST_LIST (type) ->
                                <- MISSION_COUNT n
    MISSION_REQUEST_INT 0       ->
                                <- MISSION_ITEM_INT 0
    ...                                              (up to n - 1)
    MISSION_ACK ACCEPTED        ->

Messages in (`receive`), messages out, and the time passed in (`poll`): no clock, no socket, no MAVLink
library; the adapters turn these records into frames and back. The timeouts and retries are the protocol
description's own (mavlink.io, Mission Protocol, "Timeouts and Retries"): a request unanswered for
1.5 s (the list) or 0.25 s (an item) is sent again, at most 5 times. Items must come in order: one ahead
of the expected is dropped and the expected one asked for again, one already received (the answer to a
request sent twice) is dropped. A MISSION_ACK with an error, or a MISSION_COUNT that changes mid-transfer,
ends the download; so do the retries running out. Either way the list is never handed over half-read, and
the autopilot is told with MISSION_ACK OPERATION_CANCELLED so that it returns to idle.
"""

from __future__ import annotations

from dataclasses import dataclass

from companion.mission_items import MISSION_TYPE_FENCE, MISSION_TYPE_MISSION, MissionItem

LIST_TIMEOUT_S = 1.5  # the protocol's default timeout: MISSION_REQUEST_LIST -> MISSION_COUNT
ITEM_TIMEOUT_S = 0.25  # its timeout for mission items: MISSION_REQUEST_INT -> MISSION_ITEM_INT
MAX_RETRIES = 5

# MAV_MISSION_RESULT (common.xml)
MAV_MISSION_ACCEPTED = 0
MAV_MISSION_OPERATION_CANCELLED = 15
MISSION_RESULTS = {0: "ACCEPTED", 1: "ERROR", 2: "UNSUPPORTED_FRAME", 3: "UNSUPPORTED", 4: "NO_SPACE", 5: "INVALID",
                   6: "INVALID_PARAM1", 7: "INVALID_PARAM2", 8: "INVALID_PARAM3", 9: "INVALID_PARAM4",
                   10: "INVALID_PARAM5_X", 11: "INVALID_PARAM6_Y", 12: "INVALID_PARAM7", 13: "INVALID_SEQUENCE",
                   14: "DENIED", 15: "OPERATION_CANCELLED"}
LIST_NAMES = {MISSION_TYPE_MISSION: "mission", MISSION_TYPE_FENCE: "fence"}


@dataclass(frozen=True)
class MissionRequestList:
    mission_type: int


@dataclass(frozen=True)
class MissionRequestInt:
    seq: int
    mission_type: int


@dataclass(frozen=True)
class MissionCount:
    count: int
    mission_type: int
    opaque_id: int = 0  # the plan's id where the autopilot keeps one (PX4: a CRC32), else 0


@dataclass(frozen=True)
class MissionAck:
    result: int  # MAV_MISSION_RESULT
    mission_type: int
    opaque_id: int = 0


@dataclass(frozen=True)
class MissionCurrent:
    """What the autopilot streams about its plan: the mission's item count and, where it keeps them, the ids
    of its mission and fence (0: none uploaded, or no ids kept)."""

    total: int
    mission_id: int = 0
    fence_id: int = 0


Outgoing = MissionRequestList | MissionRequestInt | MissionAck
Incoming = MissionCount | MissionItem | MissionAck


def result_name(result: int) -> str:
    return f"MAV_MISSION_{MISSION_RESULTS.get(result, str(result))}"


class ListDownload:
    """One list (MAV_MISSION_TYPE) read from the autopilot. `items` is set once every item has arrived in
    order; `failure` (one line) once the download has given up."""

    def __init__(self, mission_type: int, list_timeout_s: float = LIST_TIMEOUT_S,
                 item_timeout_s: float = ITEM_TIMEOUT_S, max_retries: int = MAX_RETRIES):
        self.mission_type = mission_type
        self.name = LIST_NAMES.get(mission_type, f"list of type {mission_type}")
        self._list_timeout_s = list_timeout_s
        self._item_timeout_s = item_timeout_s
        self._max_retries = max_retries
        self.count: int | None = None
        self.opaque_id = 0
        self.items: tuple[MissionItem, ...] | None = None
        self.failure: str | None = None
        self._received: list[MissionItem] = []
        self._request: Outgoing | None = None
        self._sent_s = 0.0
        self._retries = 0

    @property
    def done(self) -> bool:
        return self.items is not None or self.failure is not None

    def start(self, now_s: float) -> list[Outgoing]:
        return self._ask(MissionRequestList(self.mission_type), now_s)

    def poll(self, now_s: float) -> list[Outgoing]:
        """Resend the request in flight once its timeout has passed; give up after max_retries resends."""
        if self.done or self._request is None:
            return []
        timeout_s = self._list_timeout_s if isinstance(self._request, MissionRequestList) else self._item_timeout_s
        if now_s - self._sent_s < timeout_s:
            return []
        return self._retry(now_s, f"no answer to {self._what()} after {self._max_retries + 1} tries "
                                  f"{timeout_s:g} s apart")

    def receive(self, message: Incoming, now_s: float) -> list[Outgoing]:
        if self.done or getattr(message, "mission_type", None) != self.mission_type:
            return []
        match message:
            case MissionAck(result=result) if result != MAV_MISSION_ACCEPTED:
                return self._fail(f"the autopilot answered {self._what()} with MISSION_ACK {result_name(result)}")
            case MissionCount():
                return self._on_count(message, now_s)
            case MissionItem() if self.count is not None:
                return self._on_item(message, now_s)
        return []

    def _on_count(self, message: MissionCount, now_s: float) -> list[Outgoing]:
        if self.count is not None:
            if message.count == self.count:
                return []  # the answer to a resent MISSION_REQUEST_LIST
            return self._fail(f"the autopilot's {self.name} changed while it was read ({self.count} items, then "
                              f"{message.count})")
        self.count, self.opaque_id = message.count, message.opaque_id
        return self._next(now_s)

    def _on_item(self, item: MissionItem, now_s: float) -> list[Outgoing]:
        expected = len(self._received)
        if item.seq < expected:
            return []  # a duplicate: the answer to a request sent twice
        if item.seq > expected:
            # Out of order: dropped, and the expected item asked for again (it counts as a retry).
            return self._retry(now_s, f"the autopilot kept answering {self._what()} with other items (last: seq "
                                      f"{item.seq})")
        self._received.append(item)
        return self._next(now_s)

    def _next(self, now_s: float) -> list[Outgoing]:
        if len(self._received) == self.count:
            self.items = tuple(self._received)
            self._request = None
            return [MissionAck(MAV_MISSION_ACCEPTED, self.mission_type)]
        return self._ask(MissionRequestInt(len(self._received), self.mission_type), now_s)

    def _ask(self, request: Outgoing, now_s: float) -> list[Outgoing]:
        self._request, self._sent_s, self._retries = request, now_s, 0
        return [request]

    def _retry(self, now_s: float, why: str) -> list[Outgoing]:
        if self._retries >= self._max_retries:
            return self._fail(why)
        self._retries += 1
        self._sent_s = now_s
        return [self._request]

    def _fail(self, why: str) -> list[Outgoing]:
        self.failure = f"{self.name} download: {why}"
        self._request = None
        return [MissionAck(MAV_MISSION_OPERATION_CANCELLED, self.mission_type)]

    def _what(self) -> str:
        if isinstance(self._request, MissionRequestInt):
            return f"MISSION_REQUEST_INT seq {self._request.seq} of {self.count}"
        return "MISSION_REQUEST_LIST"


class YardDownload:
    """The mission, then the fence: the two lists a yard is made of, read one after the other (an autopilot
    serves one transfer at a time)."""

    def __init__(self, **timing):
        self.mission = ListDownload(MISSION_TYPE_MISSION, **timing)
        self.fence = ListDownload(MISSION_TYPE_FENCE, **timing)
        self._current = self.mission

    @property
    def done(self) -> bool:
        return self.failure is not None or self.fence.items is not None

    @property
    def failure(self) -> str | None:
        return self.mission.failure or self.fence.failure

    def start(self, now_s: float) -> list[Outgoing]:
        return self.mission.start(now_s)

    def poll(self, now_s: float) -> list[Outgoing]:
        return self._advance(self._current.poll(now_s), now_s)

    def receive(self, message: Incoming, now_s: float) -> list[Outgoing]:
        return self._advance(self._current.receive(message, now_s), now_s)

    def _advance(self, out: list[Outgoing], now_s: float) -> list[Outgoing]:
        if self._current is self.mission and self.mission.items is not None:
            self._current = self.fence
            out = out + self.fence.start(now_s)
        return out
