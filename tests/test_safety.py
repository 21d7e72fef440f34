"""The pilot latch and the last gate, each on its own (the stateful property tests drive them together)."""

import math

import pytest

from companion.avoidance import STOP, Drive, Heading, TurnOnSpot
from companion.config import load_mission
from companion.patrol import (Arm, Heartbeat, NavStatus, Position, PositionDoubted, PositionTarget, Rebooted,
                              RequestControl, RequestHold, SpeedLimit)
from companion.pilot_latch import LatchState, PilotLatch
from companion.runtime.latch_store import LatchStore
from companion.safety import Gate

MISSION = load_mission("config/fig12-obstacles.toml")  # fence [-22, 22] x [-16, 16] shrunk by 2 m


def hb(t, mode="GUIDED", armed=True):
    return Heartbeat(t, mode == "GUIDED", mode, armed)


def latch_after(*beats):
    latch = PilotLatch()
    for b in beats:
        latch.on_heartbeat(b.t_s, b.mode, b.in_control_mode, b.armed)
    return latch


def test_a_disarm_in_guided_latches_and_only_an_armed_guided_clears_it():
    latch = latch_after(hb(0, "MANUAL", False), hb(1, "GUIDED", False), hb(2), hb(3, "GUIDED", False))
    assert latch.latched and "disarmed" in latch.reason
    latch.on_heartbeat(4, "MANUAL", False, True)  # the pilot drives
    assert latch.latched
    latch.on_heartbeat(5, "GUIDED", True, True)
    assert not latch.latched and latch.had_control


def test_the_daemons_own_hold_is_not_a_takeover_but_a_later_mode_change_is():
    latch = latch_after(hb(0), hb(1))
    latch.asked_for_hold(1.5)
    latch.on_heartbeat(2, "HOLD", False, True)
    assert not latch.latched
    latch.on_heartbeat(9, "HOLD", False, True)  # still the daemon's own HOLD
    assert not latch.latched
    latch.on_heartbeat(10, "MANUAL", False, True)
    assert latch.latched


def test_a_hold_nobody_asked_for_is_a_takeover():
    latch = latch_after(hb(0), hb(1), hb(2, "HOLD", True))
    assert latch.latched and "mode HOLD" in latch.reason


def test_a_reboot_during_a_patrol_latches_but_not_before_one():
    fresh = PilotLatch()
    assert fresh.on_reboot() is None and not fresh.latched
    latch = latch_after(hb(0), hb(1))
    assert latch.on_reboot() and latch.latched


def test_a_restart_after_a_patrol_started_latches_when_the_vehicle_is_not_ours():
    latch = PilotLatch(LatchState(False, "", had_control=True))
    latch.on_heartbeat(0, "GUIDED", True, False)  # disarmed while the daemon was down
    assert latch.latched
    resumed = PilotLatch(LatchState(False, "", had_control=True))
    resumed.on_heartbeat(0, "GUIDED", True, True)  # still in our hands: the patrol goes on
    assert not resumed.latched


def test_a_persisted_latch_needs_the_pilot_to_toggle(tmp_path):
    store = LatchStore(tmp_path)
    store.save(LatchState(True, "pilot took over (disarmed)", True))
    latch = PilotLatch(store.load())
    latch.on_heartbeat(0, "GUIDED", True, True)  # armed in GUIDED already: not a hand-back we saw
    assert latch.latched
    latch.on_heartbeat(1, "MANUAL", False, True)
    latch.on_heartbeat(2, "GUIDED", True, True)
    assert not latch.latched


def test_an_unreadable_latch_file_is_read_as_latched(tmp_path):
    (tmp_path / "pilot-latch.json").write_text("{not json")
    assert LatchStore(tmp_path).load().latched


def ready_gate(**kw):
    gate = Gate(MISSION.fence, MISSION.speed_m_s, arm=True, engage="switch", **kw)
    gate.observe(NavStatus(0.0, True, True))
    gate.observe(hb(0.0))
    gate.observe(Position(0.0, 0.0, 0.0, 0.0, 0.5))
    return gate


TARGET = PositionTarget(1.0, 0.0, 1.0, 0.0, 0.0)


def test_a_clean_target_passes_unchanged():
    gate = ready_gate()
    assert gate.check(TARGET, 0.1).intent == TARGET and gate.check(TARGET, 0.1).reason == ""


@pytest.mark.parametrize("intent, why", [
    (PositionTarget(20.5, 0.0, 1.0, 0.0, 0.0), "outside the fence"),
    (PositionTarget(1.0, 0.0, 9.0, 0.0, 0.0), "feed-forward"),
    (PositionTarget(math.nan, 0.0, 1.0, 0.0, 0.0), "non-finite"),
    (Heading(0.0, math.inf), "non-finite"),
    (TurnOnSpot(5.0), "turn rate"),
])
def test_bad_motion_is_replaced_by_a_stop(intent, why):
    verdict = ready_gate().check(intent, 0.1)
    assert verdict.intent == STOP and why in verdict.reason


def test_a_heading_is_checked_against_the_stopping_distance():
    gate = ready_gate()
    gate.observe(Position(1.0, 19.2, 0.0, 0.0, 1.0))  # 0.8 m inside the shrunk fence's east edge
    assert gate.check(Heading(0.0, 1.0), 1.0).intent == STOP  # 1 m to stop: it would leave
    assert gate.check(Heading(math.pi, 1.0), 1.0).intent == Heading(math.pi, 1.0)
    gate.observe(Position(1.5, 20.5, 0.0, 0.0, 0.3))  # in the margin already: only back inside is fine
    assert gate.check(Heading(math.pi, 0.5), 1.5).intent == Heading(math.pi, 0.5)
    assert gate.check(Heading(math.pi / 2, 0.5), 1.5).intent == STOP


def test_no_motion_without_a_fresh_pose_or_a_fix():
    gate = ready_gate()
    assert gate.check(TARGET, 1.01).intent == STOP  # the pose is 1.01 s old
    gate.observe(Position(1.0, 0.0, 0.0, 0.0, 0.5))
    gate.observe(NavStatus(1.0, False, True))
    assert gate.check(TARGET, 1.1).intent == STOP and "fix lost" in gate.check(TARGET, 1.1).reason
    gate.observe(Rebooted(1.2))  # during a patrol: the latch holds it from here
    verdict = gate.check(TARGET, 1.3)
    assert verdict.intent is None and "rebooted" in verdict.reason


def test_no_motion_while_the_position_is_in_doubt():
    # A fix a rover could not have driven to: it may be a glitch, or the rover may really be there. Until a fix
    # is believed again, a reverse judged from the last believed pose could take it out of the fence.
    gate = ready_gate()
    gate.observe(PositionDoubted(0.1))
    assert gate.check(TARGET, 0.2).intent == STOP and "no fresh pose" in gate.check(TARGET, 0.2).reason
    assert gate.check(Drive(-0.2, 0.0), 0.2).intent == STOP
    gate.observe(Position(1.1, 40.0, 0.0, 0.0, 0.0))
    assert gate.check(Heading(math.pi, 0.5), 1.2).intent == Heading(math.pi, 0.5)


def test_a_latched_gate_sends_nothing_that_moves_arms_or_selects_a_mode_but_lets_stops_through():
    gate = ready_gate()
    gate.observe(hb(1.0))
    gate.observe(hb(2.0, "MANUAL", True))
    for intent in (TARGET, Heading(0.0, 1.0), TurnOnSpot(0.5), Arm(), RequestControl(), RequestHold(),
                   SpeedLimit(1.25)):
        verdict = gate.check(intent, 2.1)
        assert verdict.intent is None and "pilot took over" in verdict.reason
    assert gate.check(STOP, 2.1).intent == STOP


def test_a_speed_limit_passes_only_within_the_patrols_speed_range():
    gate = ready_gate()
    assert gate.check(SpeedLimit(1.25), 0.1).intent == SpeedLimit(1.25)
    for bad in (0.0, -1.0, 3.5, math.nan, math.inf):
        verdict = gate.check(SpeedLimit(bad), 0.1)
        assert verdict.intent is None and "speed limit refused" in verdict.reason


def test_a_car_in_the_fences_margin_may_arc_back_in_though_its_nose_points_along_the_fence():
    # Figure 12's shrunk fence ends at east 20: a car 0.1 m beyond it, heading north along it.
    gate = Gate(MISSION.fence, MISSION.speed_m_s, arm=True, engage="switch")
    gate.observe(NavStatus(0.0, True, True))
    gate.observe(hb(0.0))
    gate.observe(Position(0.0, 20.1, 0.0, math.pi / 2, 0.0))
    left, right, straight = Drive(0.4, 0.4 / 1.5), Drive(0.4, -0.4 / 1.5), Drive(0.4, 0.0)
    assert gate.check(left, 0.1).intent == left  # swings west, back in
    assert gate.check(right, 0.1).intent == STOP and gate.check(straight, 0.1).intent == STOP


def test_arming_only_at_the_start_of_a_patrol():
    gate = Gate(MISSION.fence, 1.0, arm=True, engage="switch")
    gate.observe(hb(0.0, "GUIDED", False))
    assert gate.check(Arm(), 0.1).intent == Arm()
    gate.observe(hb(1.0))
    gate.observe(hb(2.0, "GUIDED", False))  # the pilot disarms
    gate.observe(hb(3.0, "MANUAL", False))
    gate.observe(hb(4.0, "GUIDED", False))
    assert gate.check(Arm(), 4.1).intent is None
    assert Gate(None, 1.0, arm=False, engage="switch").check(Arm(), 0.0).intent is None


def test_engage_wait_never_selects_the_mode():
    gate = Gate(None, 1.0, arm=False, engage="wait")
    gate.observe(hb(0.0, "MANUAL", True))
    assert gate.check(RequestControl(), 0.1).intent is None
