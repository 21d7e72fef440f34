"""The mission-protocol download state machine (companion.mission_download): an autopilot played message by
message, with losses, duplicates, wrong sequence numbers, errors and silence."""

import pytest

from companion.mission_download import (ITEM_TIMEOUT_S, LIST_TIMEOUT_S, MAV_MISSION_ACCEPTED, MAX_RETRIES,
                                        MAV_MISSION_OPERATION_CANCELLED, ListDownload, MissionAck, MissionCount,
                                        MissionRequestInt, MissionRequestList, YardDownload)
from companion.mission_items import MISSION_TYPE_FENCE, MISSION_TYPE_MISSION, MissionItem

MAV_MISSION_DENIED = 14
MAV_MISSION_INVALID_SEQUENCE = 13


def item(seq, mission_type=MISSION_TYPE_MISSION):
    return MissionItem(seq, 3, 16, lat_deg=51.0 + seq * 1e-4, lon_deg=14.0, mission_type=mission_type)


class Autopilot:
    """Answers a download faithfully, unless told otherwise; `lose` drops the answers to the listed requests
    (by index into the requests it has seen)."""

    def __init__(self, items, mission_type=MISSION_TYPE_MISSION, lose=()):
        self.items, self.mission_type, self.lose = items, mission_type, set(lose)
        self.requests = []

    def answer(self, request):
        self.requests.append(request)
        if len(self.requests) - 1 in self.lose:
            return []
        match request:
            case MissionRequestList():
                return [MissionCount(len(self.items), self.mission_type, opaque_id=77)]
            case MissionRequestInt(seq=seq):
                return [self.items[seq]]
        return []


def run(download, autopilot, until_s=30.0, dt_s=0.05):
    """Drive the download against the autopilot on a simulated clock; returns every message it sent."""
    t = 0.0
    sent = list(download.start(t))
    queue = list(sent)
    while not download.done and t < until_s:
        while queue:
            for answer in autopilot.answer(queue.pop(0)):
                out = download.receive(answer, t)
                sent += out
                queue += out
        t += dt_s
        out = download.poll(t)
        sent += out
        queue += out
    return sent


def test_a_clean_download_reads_every_item_in_order_and_acks():
    items = [item(i) for i in range(4)]
    d = ListDownload(MISSION_TYPE_MISSION)
    sent = run(d, Autopilot(items))
    assert d.items == tuple(items) and d.failure is None
    assert d.opaque_id == 77
    assert [s.seq for s in sent if isinstance(s, MissionRequestInt)] == [0, 1, 2, 3]
    assert sent[-1] == MissionAck(MAV_MISSION_ACCEPTED, MISSION_TYPE_MISSION)


def test_an_empty_list_is_read_at_once():
    d = ListDownload(MISSION_TYPE_FENCE)
    sent = run(d, Autopilot([], MISSION_TYPE_FENCE))
    assert d.items == () and sent == [MissionRequestList(MISSION_TYPE_FENCE), MissionAck(0, MISSION_TYPE_FENCE)]


def test_a_lost_item_is_asked_for_again_after_the_item_timeout():
    items = [item(i) for i in range(3)]
    d = ListDownload(MISSION_TYPE_MISSION)
    d.start(0.0)
    assert d.receive(MissionCount(3, MISSION_TYPE_MISSION), 0.0) == [MissionRequestInt(0, MISSION_TYPE_MISSION)]
    assert d.poll(ITEM_TIMEOUT_S - 0.01) == []
    assert d.poll(ITEM_TIMEOUT_S) == [MissionRequestInt(0, MISSION_TYPE_MISSION)]
    d.receive(items[0], 0.3)
    d.receive(items[1], 0.3)
    d.receive(items[2], 0.3)
    assert d.items == tuple(items)


def test_a_lost_count_is_asked_for_again_after_the_list_timeout():
    d = ListDownload(MISSION_TYPE_MISSION)
    assert d.start(0.0) == [MissionRequestList(MISSION_TYPE_MISSION)]
    assert d.poll(LIST_TIMEOUT_S - 0.01) == []
    assert d.poll(LIST_TIMEOUT_S) == [MissionRequestList(MISSION_TYPE_MISSION)]


def test_losses_within_the_retries_still_give_the_whole_list():
    items = [item(i) for i in range(5)]
    d = ListDownload(MISSION_TYPE_MISSION)
    run(d, Autopilot(items, lose={0, 2, 3, 4, 7}))
    assert d.items == tuple(items)


def test_duplicates_are_dropped_without_asking_again():
    items = [item(i) for i in range(3)]
    d = ListDownload(MISSION_TYPE_MISSION)
    d.start(0.0)
    d.receive(MissionCount(3, MISSION_TYPE_MISSION), 0.0)
    assert d.receive(MissionCount(3, MISSION_TYPE_MISSION), 0.0) == []  # the answer to a resent list request
    d.receive(items[0], 0.1)
    assert d.receive(items[0], 0.1) == []  # the answer to a resent item request
    d.receive(items[1], 0.1)
    d.receive(items[2], 0.1)
    assert d.items == tuple(items)


def test_an_item_out_of_order_is_dropped_and_the_expected_one_asked_for():
    items = [item(i) for i in range(3)]
    d = ListDownload(MISSION_TYPE_MISSION)
    d.start(0.0)
    d.receive(MissionCount(3, MISSION_TYPE_MISSION), 0.0)
    d.receive(items[0], 0.0)
    assert d.receive(items[2], 0.0) == [MissionRequestInt(1, MISSION_TYPE_MISSION)]
    d.receive(items[1], 0.0)
    assert d.items is None  # item 2 came too early and was not kept
    d.receive(items[2], 0.0)
    assert d.items == tuple(items)


def test_an_autopilot_that_always_sends_the_wrong_item_fails_once_the_retries_run_out():
    d = ListDownload(MISSION_TYPE_MISSION)
    d.start(0.0)
    d.receive(MissionCount(3, MISSION_TYPE_MISSION), 0.0)
    for _ in range(MAX_RETRIES):
        assert d.receive(item(2), 0.0) == [MissionRequestInt(0, MISSION_TYPE_MISSION)]
    assert d.receive(item(2), 0.0) == [MissionAck(MAV_MISSION_OPERATION_CANCELLED, MISSION_TYPE_MISSION)]
    assert d.items is None
    assert d.failure == ("mission download: the autopilot kept answering MISSION_REQUEST_INT seq 0 of 3 with other "
                         "items (last: seq 2)")


def test_items_of_another_list_are_ignored():
    d = ListDownload(MISSION_TYPE_MISSION)
    d.start(0.0)
    d.receive(MissionCount(1, MISSION_TYPE_MISSION), 0.0)
    assert d.receive(item(0, MISSION_TYPE_FENCE), 0.0) == []
    assert d.receive(MissionAck(MAV_MISSION_DENIED, MISSION_TYPE_FENCE), 0.0) == []
    assert d.items is None and d.failure is None


@pytest.mark.parametrize("when", ["list", "item"])
def test_an_error_ack_ends_the_download_with_its_name(when):
    d = ListDownload(MISSION_TYPE_MISSION)
    d.start(0.0)
    if when == "item":
        d.receive(MissionCount(4, MISSION_TYPE_MISSION), 0.0)
        d.receive(item(0), 0.0)
    out = d.receive(MissionAck(MAV_MISSION_DENIED if when == "list" else MAV_MISSION_INVALID_SEQUENCE,
                               MISSION_TYPE_MISSION), 0.1)
    assert out == [MissionAck(MAV_MISSION_OPERATION_CANCELLED, MISSION_TYPE_MISSION)]
    assert d.items is None
    expected = ("MISSION_REQUEST_LIST with MISSION_ACK MAV_MISSION_DENIED" if when == "list" else
                "MISSION_REQUEST_INT seq 1 of 4 with MISSION_ACK MAV_MISSION_INVALID_SEQUENCE")
    assert d.failure == f"mission download: the autopilot answered {expected}"
    assert d.poll(100.0) == [] and d.receive(item(1), 100.0) == []  # over: nothing more is sent


def test_a_partial_list_is_never_handed_over():
    """The autopilot announces five items and falls silent after two: the download gives up after the
    retries, 0.25 s apart, and hands over nothing."""
    items = [item(i) for i in range(5)]

    class Partial(Autopilot):
        def answer(self, request):
            if isinstance(request, MissionRequestInt) and request.seq >= 2:
                self.requests.append(request)
                return []
            return super().answer(request)

    d = ListDownload(MISSION_TYPE_MISSION)
    autopilot = Partial(items)
    sent = run(d, autopilot)
    assert d.items is None
    assert d.failure == "mission download: no answer to MISSION_REQUEST_INT seq 2 of 5 after 6 tries 0.25 s apart"
    assert sum(1 for r in autopilot.requests if r == MissionRequestInt(2, MISSION_TYPE_MISSION)) == MAX_RETRIES + 1
    assert sent[-1] == MissionAck(MAV_MISSION_OPERATION_CANCELLED, MISSION_TYPE_MISSION)


def test_no_answer_at_all_gives_up_after_six_list_requests_1_5_s_apart():
    d = ListDownload(MISSION_TYPE_MISSION)
    sent = run(d, Autopilot([], lose=range(100)), until_s=60.0)
    assert [s for s in sent if isinstance(s, MissionRequestList)] == [MissionRequestList(0)] * (MAX_RETRIES + 1)
    assert d.failure == "mission download: no answer to MISSION_REQUEST_LIST after 6 tries 1.5 s apart"


def test_a_count_that_changes_mid_transfer_fails_the_download():
    d = ListDownload(MISSION_TYPE_MISSION)
    d.start(0.0)
    d.receive(MissionCount(3, MISSION_TYPE_MISSION), 0.0)
    d.receive(item(0), 0.0)
    d.receive(MissionCount(4, MISSION_TYPE_MISSION), 0.0)
    assert d.failure == "mission download: the autopilot's mission changed while it was read (3 items, then 4)"


def test_the_yard_is_the_mission_then_the_fence():
    mission_items = [item(i) for i in range(3)]
    fence_items = [item(i, MISSION_TYPE_FENCE) for i in range(4)]

    class Both:
        def __init__(self):
            self.m, self.f = Autopilot(mission_items), Autopilot(fence_items, MISSION_TYPE_FENCE)

        def answer(self, request):
            if isinstance(request, MissionAck):
                return []
            return (self.m if request.mission_type == MISSION_TYPE_MISSION else self.f).answer(request)

    y = YardDownload()
    sent = run(y, Both())
    assert y.done and y.failure is None
    assert y.mission.items == tuple(mission_items) and y.fence.items == tuple(fence_items)
    lists = [s.mission_type for s in sent if isinstance(s, MissionRequestList)]
    assert lists == [MISSION_TYPE_MISSION, MISSION_TYPE_FENCE]


def test_a_fence_that_fails_fails_the_yard():
    y = YardDownload()
    y.start(0.0)
    y.receive(MissionCount(0, MISSION_TYPE_MISSION), 0.0)
    y.receive(MissionAck(MAV_MISSION_DENIED, MISSION_TYPE_FENCE), 0.0)
    assert y.done and y.failure == "fence download: the autopilot answered MISSION_REQUEST_LIST with MISSION_ACK " \
                                   "MAV_MISSION_DENIED"
