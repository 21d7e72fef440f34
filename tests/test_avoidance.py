import math

import numpy as np

from companion.avoidance import (ARC_SPEED_M_S, LOOK_DWELL_S, LOOK_TURN_RATE_RAD_S, REVERSE_BLIND_M, REVERSE_FAST_M_S, REVERSE_SEEN_MAX_M,
                                 REVERSE_SLOW_M_S, STOP,
                                 TURN_RATE_RAD_S, Avoidance, AvoidanceConfig, Drive, Heading, Phase, Rung,
                                 StatusText, Steering, Surroundings, TurnOnSpot)
from companion.obstacle_memory import ObstacleMemory
from companion.obstacles import Beams, Sector, SectorView
from companion.seen_ground import SeenGround
from geo.fence import Fence

BLOCKED = SectorView(Sector.BLOCKED, 1.5)
NEAR = SectorView(Sector.NEAR, 3.0)
CLEAR = SectorView(Sector.CLEAR, 8.0)
UNKNOWN = SectorView(Sector.UNKNOWN, None)


def config(steering=Steering.SKID, can_reverse=True, boxed_in_s=60.0):
    return AvoidanceConfig(1.0, steering, can_reverse, turn_radius_m=1.5, trigger_distance_m=2.0,
                           clear_distance_m=4.0, move_on_m=2.0, boxed_in_s=boxed_in_s)


def memory_with(points_enu, t_s=0.0):
    """A memory holding returns at these ENU points, seen from the origin facing east."""
    m = ObstacleMemory(15.0, 0.3, 0.5)
    for e, n in points_enu:
        m.record(Beams(t_s, np.array([-math.atan2(n, e)]), np.array([0.0]), np.array([math.hypot(e, n)]),
                       np.array([True])), 0.0, 0.0, 0.0)
    return m


def nose_beam(ahead):
    """The beams a single forward rangefinder reading as the sector ahead does would give."""
    if ahead.nearest_m is None:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    return np.zeros(1), np.array([math.radians(5.0)]), np.array([ahead.nearest_m])


def seen(t_s, ahead, memory, behind=UNKNOWN, longest=None):
    return Surroundings(t_s, ahead, behind, longest, memory, beams=nose_beam(ahead))


def test_skid_figure_11_stop_turn_left_on_the_spot_until_clear_move_on_then_done():
    m = memory_with([(1.6, 0.0)])
    a = Avoidance(0.0, config())
    assert a.step(seen(0.0, BLOCKED, m), 0.0, 0.0, 0.0, 0.8) == STOP  # still rolling: brake first
    cmd = a.step(seen(0.5, BLOCKED, m), 0.0, 0.0, 0.0, 0.0)
    assert cmd == TurnOnSpot(TURN_RATE_RAD_S) and TURN_RATE_RAD_S > 0
    # The sector ahead reads clear but the remembered post is still within the body's reach: keep turning.
    assert a.step(seen(1.0, CLEAR, m), 0.0, 0.0, 0.2, 0.0) == TurnOnSpot(TURN_RATE_RAD_S)
    assert a.step(seen(1.5, CLEAR, m), 0.0, 0.0, 1.0, 0.0) == Heading(1.0, 1.0)
    assert a.phase is Phase.MOVING_ON
    e, n = 2.1 * math.cos(1.0), 2.1 * math.sin(1.0)
    assert a.step(seen(3.5, CLEAR, m), e, n, 1.0, 1.0) is None
    assert a.phase is Phase.DONE


def test_ackermann_never_turns_standing_still_it_drives_a_forward_left_arc_when_free():
    m = memory_with([(1.8, -0.3)])  # a post ahead and slightly right: the left arc is free
    a = Avoidance(0.0, config(Steering.ACKERMANN))
    cmd = a.step(seen(0.0, BLOCKED, m), 0.0, 0.0, 0.0, 0.0)
    assert cmd == Drive(ARC_SPEED_M_S, ARC_SPEED_M_S / 1.5)
    assert a.phase is Phase.ARCING


def test_ackermann_three_point_turn_backs_up_short_and_slow_without_a_rear_sensor():
    m = memory_with([(1.0, 1.0), (1.6, 0.0), (1.0, 1.6)])  # the left arc runs into these
    a = Avoidance(0.0, config(Steering.ACKERMANN))
    cmd = a.step(seen(0.0, BLOCKED, m), 0.0, 0.0, 0.0, 0.0)
    # Backwards with the wheels turned the other way: the nose still swings left.
    assert isinstance(cmd, Drive) and cmd.speed_m_s == -REVERSE_SLOW_M_S and cmd.yaw_rate_rad_s > 0
    assert a.phase is Phase.REVERSING
    # It stops backing up after REVERSE_BLIND_M and goes forward on full lock once the arc is free.
    back = a.step(seen(3.0, BLOCKED, ObstacleMemory(15.0, 0.3, 0.5)), -REVERSE_BLIND_M, 0.0, 0.3, 0.0)
    assert back == Drive(ARC_SPEED_M_S, ARC_SPEED_M_S / 1.5)


def test_blind_reverses_one_after_another_back_up_one_short_reverse_per_step_of_the_ladder():
    # The arc stays blocked wherever the car goes: each time it is refused, the car would back up blind
    # again, and three of those took a car 1.6 m back onto a wall nothing had seen.
    m = memory_with([(1.0, 1.0), (1.6, 0.0), (1.0, 1.6)])
    a = Avoidance(0.0, config(Steering.ACKERMANN))
    east, t, reversed_m = 0.0, 0.0, {}
    while t < 39.9:  # the first two steps of the ladder, 20 s each
        cmd = a.step(seen(t, BLOCKED, m), east, 0.0, 0.0, 0.0)
        if isinstance(cmd, Drive) and cmd.speed_m_s < 0:
            east -= 0.05  # it moves back as it is told; the post ahead stays in the way of the arc
            reversed_m[a.rung] = reversed_m.get(a.rung, 0.0) + 0.05
        t += 0.1
    assert set(reversed_m) == {Rung.MANOEUVRE, Rung.BACK_UP}
    assert all(abs(m - REVERSE_BLIND_M) < 0.051 for m in reversed_m.values())  # one 0.05 m tick of slack


def test_going_forward_gives_back_the_ground_to_back_up_over():
    m = memory_with([(1.0, 1.0), (1.6, 0.0), (1.0, 1.6)])
    a = Avoidance(0.0, config(Steering.ACKERMANN))
    a.step(seen(0.0, BLOCKED, m), 0.0, 0.0, 0.0, 0.0)
    assert a.phase is Phase.REVERSING
    # Backed up all it may, then the arc is free and the car drives it 0.3 m forward before it is blocked.
    empty = ObstacleMemory(15.0, 0.3, 0.5)
    assert isinstance(a.step(seen(3.0, BLOCKED, empty), -REVERSE_BLIND_M, 0.0, 0.0, 0.0), Drive)
    assert a.phase is Phase.ARCING
    a.step(seen(4.0, BLOCKED, memory_with([(-0.2, 1.0), (-0.2, 0.6), (0.2, 0.9)], 4.0)), -0.2, 0.0, 0.3, 0.0)
    assert a.phase is Phase.STOPPING
    cmd = a.step(seen(4.1, BLOCKED, m), -0.2, 0.0, 0.3, 0.0)
    assert isinstance(cmd, Drive) and cmd.speed_m_s == -REVERSE_SLOW_M_S
    a.step(seen(9.0, BLOCKED, m), -0.2 - 0.3 * math.cos(0.3), -0.3 * math.sin(0.3), 0.3, 0.0)
    assert a.phase is not Phase.REVERSING  # 0.3 m forward bought 0.3 m back, no more


def test_a_car_that_sees_only_ahead_backs_up_beyond_its_blind_share_only_over_ground_it_has_seen_free():
    # Backing out of a pocket the way it came in: the ground behind was under its body and in its beam.
    m = memory_with([(1.0, 1.0), (1.6, 0.0), (1.0, 1.6)])

    def backed_up_m(behind_seen: bool) -> float:
        """How far the first reverse goes, the car moving back 0.05 m a tick as told."""
        ground = SeenGround(15.0)
        if behind_seen:
            for east in np.arange(-3.0, 0.01, 0.1):
                ground.occupy(0.0, float(east), 0.0, 2.0)
        else:
            ground.occupy(0.0, 0.0, 0.0, 0.3)
        a = Avoidance(0.0, config(Steering.ACKERMANN))
        east, t = 0.0, 0.0
        while True:
            look = Surroundings(t, BLOCKED, UNKNOWN, None, m, beams=nose_beam(BLOCKED), seen_ground=ground,
                                seen_radius_m=0.5)
            cmd = a.step(look, east, 0.0, 0.0, 0.0)
            if not (isinstance(cmd, Drive) and cmd.speed_m_s < 0):
                return -east
            assert cmd.speed_m_s == -REVERSE_SLOW_M_S  # nothing behind it looks: slowly
            east, t = east - 0.05, t + 0.25

    assert abs(backed_up_m(behind_seen=True) - REVERSE_SEEN_MAX_M) < 0.051
    assert abs(backed_up_m(behind_seen=False) - REVERSE_BLIND_M) < 0.051


def test_a_car_standing_with_the_way_ahead_open_drives_on_though_its_arc_is_blocked():
    # As after a hold that ended because the way ahead opened, with a wall on the left and no room behind.
    m = memory_with([(1.0, 1.2), (0.3, 1.2)])
    a = Avoidance(0.0, config(Steering.ACKERMANN, can_reverse=False))
    assert a.step(seen(0.0, CLEAR, m), 0.0, 0.0, 0.0, 0.0) == Heading(0.0, 1.0)
    assert a.phase is Phase.MOVING_ON


def test_a_car_still_rolling_flows_into_its_first_arc_at_patrol_speed():
    # Braking first costs a real rover about a second and a metre, and as much again to pick up speed.
    m = memory_with([(2.5, -0.3)])
    a = Avoidance(0.0, config(Steering.ACKERMANN))
    cmd = a.step(seen(0.0, BLOCKED, m), 0.0, 0.0, 0.0, 0.9)
    assert cmd == Drive(1.0, 1.0 / 1.5) and a.phase is Phase.ARCING
    # Standing, it arcs at the slow speed as before.
    a = Avoidance(0.0, config(Steering.ACKERMANN))
    assert a.step(seen(0.0, BLOCKED, m), 0.0, 0.0, 0.0, 0.0) == Drive(ARC_SPEED_M_S, ARC_SPEED_M_S / 1.5)


def test_a_car_that_can_neither_arc_nor_back_up_goes_up_the_ladder_at_once():
    # A post on the left: the left arc is blocked, and PX4 cannot back up. Standing out the first step's
    # share of boxed_in_s would change nothing.
    m = memory_with([(0.9, 0.9), (1.2, 0.6), (0.6, 1.2)])
    a = Avoidance(0.0, config(Steering.ACKERMANN, can_reverse=False, boxed_in_s=60.0))
    notes = []
    for i in range(10):
        a.step(seen(i * 0.1, BLOCKED, m, longest=(-1.5, 6.0)), 0.0, 0.0, 0.0, 0.0)
        notes += [k for k, _ in a.drain()[0]]
    assert "avoid_escalate" in notes and a.rung is not Rung.MANOEUVRE


def test_a_car_without_reverse_at_the_last_step_goes_the_long_way_round_when_the_short_arc_is_blocked():
    # Both arcs blocked, and a PX4 car cannot back up: the ladder climbs to its last step, which aims for the
    # way out a right-hand beam sees 12 m along. By then the return on the left has been forgotten, the right
    # arc still runs into the one on the right: it loops left round to the way out rather than stand.
    both, right_only = memory_with([(1.9, -0.3), (1.9, 0.3)]), memory_with([(1.9, -0.3)])
    beams = (np.array([0.0, math.pi / 4]), np.radians([5.0, 5.0]), np.array([1.5, 12.0]))
    a = Avoidance(0.0, config(Steering.ACKERMANN, can_reverse=False, boxed_in_s=6.0))
    t = 0.0
    while a.rung is not Rung.LONGEST_RANGE:
        assert a.step(Surroundings(t, BLOCKED, UNKNOWN, None, both, beams=beams), 0.0, 0.0, 0.0, 0.0) == STOP
        t += 0.1
    cmd = a.step(Surroundings(t, BLOCKED, UNKNOWN, None, right_only, beams=beams), 0.0, 0.0, 0.0, 0.0)
    assert isinstance(cmd, Drive) and cmd.speed_m_s > 0 and cmd.yaw_rate_rad_s > 0, cmd
    assert a.phase is Phase.ARCING


def test_ackermann_backs_up_faster_when_a_rear_sensor_sees_free_space():
    m = memory_with([(1.0, 1.0), (1.6, 0.0), (1.0, 1.6)])
    a = Avoidance(0.0, config(Steering.ACKERMANN))
    cmd = a.step(seen(0.0, BLOCKED, m, behind=SectorView(Sector.CLEAR, 8.0)), 0.0, 0.0, 0.0, 0.0)
    assert cmd.speed_m_s == -REVERSE_FAST_M_S


def test_without_reverse_px4_never_backs_up():
    m = memory_with([(1.0, 1.0), (1.6, 0.0), (1.0, 1.6)])
    a = Avoidance(0.0, config(Steering.ACKERMANN, can_reverse=False))
    for i in range(400):
        cmd = a.step(seen(i * 0.1, BLOCKED, m, longest=(0.0, 1.6)), 0.0, 0.0, 0.0, 0.0)
        assert not (isinstance(cmd, Drive) and cmd.speed_m_s < 0)


def test_escalation_ladder_then_boxed_in_hold_with_status_text_then_resume_when_a_way_opens():
    ring = [(2.0 * math.cos(a), 2.0 * math.sin(a)) for a in np.linspace(0, 2 * math.pi, 72, endpoint=False)]
    a = Avoidance(0.0, config(boxed_in_s=30.0))
    notes, messages = [], []
    t = 0.0
    while t < 31.0:
        a.step(seen(t, BLOCKED, memory_with(ring, t), longest=(0.5, 2.0)), 0.0, 0.0, 0.0, 0.0)
        n, msg = a.drain()
        notes += n
        messages += msg
        t += 0.1
    kinds = [k for k, _ in notes]
    assert kinds.index("avoid_escalate") < kinds.index("boxed_in")
    assert a.rung is Rung.LONGEST_RANGE and a.phase is Phase.HOLDING
    assert messages and messages[0].severity == 4 and "boxed in" in messages[0].text
    assert a.step(seen(t, BLOCKED, memory_with(ring, t)), 0.0, 0.0, 0.0, 0.0) == STOP  # holds, keeps watching
    # The ring goes away: the sector ahead is clear and nothing is remembered ahead.
    a.step(seen(t + 0.1, CLEAR, ObstacleMemory(15.0, 0.3, 0.5)), 0.0, 0.0, 0.0, 0.0)
    n, msg = a.drain()
    assert ("boxed_in_clear" in [k for k, _ in n]) and isinstance(msg[0], StatusText)
    assert a.phase is Phase.STOPPING and a.rung is Rung.MANOEUVRE


def test_stale_range_data_stops_the_rover_in_any_phase():
    a = Avoidance(0.0, config())
    assert a.step(seen(0.0, UNKNOWN, ObstacleMemory(15.0, 0.3, 0.5)), 0.0, 0.0, 0.0, 0.0) == STOP


def test_a_heading_out_of_the_fence_is_no_way_out_the_turn_goes_on_towards_the_inside():
    # Facing the fence 0.5 m inside its margin, nothing seen: the gate would stop a move-on that way, and
    # the ladder ran out pushing against it (wall world, proximity ring, seed 6).
    fence = Fence([[-17.0, -16.0], [27.0, -16.0], [27.0, 16.0], [-17.0, 16.0]], 2.0)
    south = -math.pi / 2
    empty = ObstacleMemory(15.0, 0.3, 0.5)
    a = Avoidance(0.0, config())
    command = a.step(Surroundings(0.0, CLEAR, UNKNOWN, None, empty, fence), 0.0, -13.5, south, 0.0)
    assert command == TurnOnSpot(TURN_RATE_RAD_S)
    yaw = south
    while a.phase is Phase.TURNING:
        yaw += TURN_RATE_RAD_S * 0.1
        command = a.step(Surroundings(0.1, CLEAR, UNKNOWN, None, empty, fence), 0.0, -13.5, yaw, 0.0)
    # Moving on along a heading that stays inside for the whole clear distance.
    assert isinstance(command, Heading)
    assert all(fence.contains(4.0 * k / 4 * math.cos(command.yaw_rad), -13.5 + 4.0 * k / 4 * math.sin(command.yaw_rad))
               for k in range(1, 5))
    # Without the fence it would have gone straight on south.
    b = Avoidance(0.0, config())
    assert b.step(seen(0.0, CLEAR, empty), 0.0, -13.5, south, 0.0) == Heading(south, 1.0)


def _held(ring, beams):
    """An avoidance driven up its ladder into the hold inside a ring of remembered returns."""
    a = Avoidance(0.0, config(boxed_in_s=30.0))
    t = 0.0
    while a.phase is not Phase.HOLDING:
        a.step(Surroundings(t, BLOCKED, UNKNOWN, None, memory_with(ring, t), beams=beams), 0.0, 0.0, 0.0, 0.0)
        t += 0.1
    a.drain()
    return a, t


def _resumes(a, t, ahead, memory, beams) -> bool:
    for _ in range(20):
        a.step(Surroundings(t, ahead, UNKNOWN, None, memory, beams=beams), 0.0, 0.0, 0.0, 0.0)
        t += 0.1
    return a.phase is not Phase.HOLDING and "boxed_in_clear" in [k for k, _ in a.drain()[0]]


RING = [(2.0 * math.cos(a), 2.0 * math.sin(a)) for a in np.linspace(0, 2 * math.pi, 72, endpoint=False)]


def test_a_hold_with_one_forward_beam_looks_again_once_the_sides_it_cannot_see_are_forgotten():
    forward = (np.array([0.0]), np.array([math.radians(5.0)]), np.array([2.0]))
    a, t = _held(RING, forward)
    assert not _resumes(a, t, BLOCKED, memory_with(RING, t), forward)
    # The sides were last seen while the rover turned; the memory forgets them, the beam still sees the wall
    # ahead: only a turn can show whether they are still there.
    ahead_only = [(e, n) for e, n in RING if e > 1.9]
    assert not _resumes(a, t + 2.0, BLOCKED, memory_with(ahead_only, t + 2.0), forward)  # a hold is a hold ...
    assert _resumes(a, t + 31.0, BLOCKED, memory_with(ahead_only, t + 31.0), forward)  # ... for boxed_in_s


def test_a_hold_ends_when_a_beam_sees_further_than_it_did_though_the_longest_range_did_not_grow():
    # A ring of eight sectors, one seeing 10 m already when the hold began (a way the ladder could not take).
    bearings = np.radians(np.arange(8) * 45.0)
    halves = np.full(8, math.radians(22.5))
    before = (bearings, halves, np.array([2.0, 2.0, 10.0, 2.0, 2.0, 2.0, 2.0, 2.0]))
    a, t = _held(RING, before)
    assert not _resumes(a, t, BLOCKED, memory_with(RING, t), before)
    after = (bearings, halves, np.array([2.0, 2.0, 10.0, 2.0, 2.0, 2.0, 3.5, 2.0]))
    assert _resumes(a, t + 2.0, BLOCKED, memory_with(RING, t + 2.0), after)


def test_a_hold_that_began_beside_a_way_out_it_could_not_take_tries_it_again_after_boxed_in_s():
    # A car in a U: the way out north was there all along, its manoeuvres did not get it round.
    gap = [(e, n) for e, n in RING if n < 1.5]
    bearings = np.radians(np.arange(8) * 45.0)
    ranges = (bearings, np.full(8, math.radians(22.5)), np.array([2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 10.0, 2.0]))
    a, t = _held(gap, ranges)
    assert not _resumes(a, t + 2.0, BLOCKED, memory_with(gap, t + 2.0), ranges)  # nothing new: it holds ...
    assert _resumes(a, t + 31.0, BLOCKED, memory_with(gap, t + 31.0), ranges)  # ... then tries again


def test_a_hold_compares_what_the_beams_see_once_the_rover_has_come_to_rest():
    # A skid-steer's turn runs on after the hold's stop (boxed in, skid, proximity, seed 18 turned 11 degrees):
    # the sectors' headings at the start of the hold are no baseline, those of the standing rover are.
    bearings = np.radians(np.arange(8) * 45.0)
    halves = np.full(8, math.radians(22.5))
    walls = (bearings, halves, np.full(8, 1.5))
    a, t = _held(RING, walls)
    memory = memory_with(RING, t)
    yaw = 0.0
    for _ in range(30):  # 3 s still turning, then standing at 0.2 rad
        yaw = min(yaw + 0.02, 0.2)
        a.step(Surroundings(t, BLOCKED, UNKNOWN, None, memory, beams=walls), 0.0, 0.0, yaw, 0.0)
        t += 0.1
    assert a.phase is Phase.HOLDING
    opened = (bearings, halves, np.array([1.5, 1.5, 1.5, 1.5, 1.5, 8.0, 1.5, 1.5]))
    for _ in range(20):
        a.step(Surroundings(t, BLOCKED, UNKNOWN, None, memory, beams=opened), 0.0, 0.0, yaw, 0.0)
        t += 0.1
    assert a.phase is not Phase.HOLDING
    assert any("8.0 m seen" in d for k, d in a.drain()[0] if k == "boxed_in_clear")


def test_a_hold_does_not_end_because_the_memory_forgot_what_it_saw_before_the_hold():
    # A car with rangefinders (boxed in, seed 1): a way to its left was blocked by returns remembered from
    # before the hold; the beam along it sees as far as it ever did. The memory forgetting them is no sign
    # that they have gone: the hold goes on for boxed_in_s.
    beams = (np.radians([-90.0, 0.0, 90.0]), np.full(3, math.radians(5.0)), np.array([4.0, 1.5, 1.5]))
    a, t = _held(RING, beams)
    ahead_and_right = [(e, n) for e, n in RING if e > 1.9 or n < -1.0]  # the left side was seen before
    start = t
    while t < start + 20.0:
        remembered = memory_with(ahead_and_right, t)
        a.step(Surroundings(t, BLOCKED, UNKNOWN, None, remembered, beams=beams), 0.0, 0.0, 0.0, 0.0)
        t += 0.1
    assert a.phase is Phase.HOLDING


def test_a_way_out_between_near_proximity_sectors_is_taken_when_the_body_fits():
    # Boxed in with one side opened (proximity, seed 2): the nose sector sees 10 m, the sectors either side
    # of it 1.9 m. They reach into the sector ahead, but no return they can have seen lies in the body's way.
    bearings = np.radians(np.arange(8) * 45.0)
    halves = np.full(8, math.radians(22.5))
    ranges = (bearings, halves, np.array([10.0, 1.9, 1.5, 1.5, 1.5, 1.5, 1.5, 1.9]))
    a = Avoidance(0.0, config())
    empty = ObstacleMemory(15.0, 0.3, 0.5)
    command = a.step(Surroundings(0.0, SectorView(Sector.BLOCKED, 1.9), UNKNOWN, None, empty, beams=ranges),
                     0.0, 0.0, 0.0, 0.0)
    assert command == Heading(0.0, 1.0)
    # A return that could lie in the way still stops it: the sector 45 degrees right at 1.0 m.
    b = Avoidance(0.0, config())
    close = (bearings, halves, np.array([10.0, 1.0, 1.5, 1.5, 1.5, 1.5, 1.5, 1.9]))
    command = b.step(Surroundings(0.0, SectorView(Sector.BLOCKED, 1.0), UNKNOWN, None, empty, beams=close),
                     0.0, 0.0, 0.0, 0.0)
    assert command == TurnOnSpot(TURN_RATE_RAD_S)


def test_a_hold_without_fresh_range_data_holds_on():
    # Stale sensors give no beams: nothing seen in the way is no sign that the way is open.
    a, t = _held(RING, nose_beam(BLOCKED))
    assert not _resumes(a, t + 2.0, UNKNOWN, ObstacleMemory(15.0, 0.3, 0.5), nose_beam(UNKNOWN))
    assert not _resumes(a, t + 31.0, UNKNOWN, ObstacleMemory(15.0, 0.3, 0.5), nose_beam(UNKNOWN))


def ground_seen_from_the_origin(ground, t_s, bearings_rad):
    """Paint the ground free from the origin along these ENU bearings (a beam of 1 degree each, nothing
    within 8 m)."""
    for b in bearings_rad:
        ground.paint(Beams(t_s, np.array([-b]), np.array([math.radians(0.5)]), np.array([8.0]), np.array([False])),
                     0.0, 0.0, 0.0)


def looking_rover(shown_by_the_look):
    """A skid-steer at the origin whose way out along 1.0 rad is clear of beams and memory, but whose body
    would cross ground 30 degrees right of it that no beam has shown. Returns what it was told at each step
    and its surroundings."""
    m, ground = memory_with([(1.6, 0.0)]), SeenGround(60.0)
    gap = 1.0 - math.radians(30.0)
    ground_seen_from_the_origin(ground, 0.0, [b for b in np.radians(np.arange(-180, 180, 0.5)) if abs(b - gap) > 0.15])
    a = Avoidance(0.0, config())
    s = lambda t, ahead=CLEAR: Surroundings(t, ahead, UNKNOWN, None, m, beams=nose_beam(ahead), seen_ground=ground,
                                            seen_radius_m=0.4)
    told = [a.step(s(0.0, BLOCKED), 0.0, 0.0, 0.0, 0.0), a.step(s(0.5), 0.0, 0.0, 1.0, 0.0)]
    assert a.phase is Phase.LOOKING
    told.append(a.step(s(1.0), 0.0, 0.0, gap, 0.0))  # facing the gap, not shown yet: it stands a moment
    if shown_by_the_look:
        ground_seen_from_the_origin(ground, 1.0, np.linspace(gap - 0.2, gap + 0.2, 41))
    told.append(a.step(s(1.0 + LOOK_DWELL_S), 0.0, 0.0, gap, 0.0))  # the look is done, back to the way out
    told.append(a.step(s(2.0), 0.0, 0.0, 1.0, 0.0))
    return a, m, told


def test_a_skid_steer_seeing_only_ahead_looks_at_unseen_ground_before_moving_on_over_it():
    a, _, told = looking_rover(shown_by_the_look=True)
    assert told[1:] == [TurnOnSpot(-LOOK_TURN_RATE_RAD_S), STOP, TurnOnSpot(LOOK_TURN_RATE_RAD_S), Heading(1.0, 1.0)]
    assert a.phase is Phase.MOVING_ON


def test_ground_a_look_did_not_show_is_an_obstacles_and_the_turn_goes_on():
    a, m, told = looking_rover(shown_by_the_look=False)
    assert told[-1] == TurnOnSpot(TURN_RATE_RAD_S) and a.phase is Phase.TURNING
    gap = 1.0 - math.radians(30.0)
    remembered = m.points(2.0)
    assert (np.abs(np.arctan2(remembered[:, 1], remembered[:, 0]) - gap) < 0.2).any()
    assert [k for k, _ in a.drain()[0]].count("avoid_unseen") == 1


def ground_with_an_unseen_wedge(bearing_rad):
    """Ground seen free all round the origin except a wedge 0.2 rad wide along bearing_rad beyond 0.8 m."""
    ground = SeenGround(60.0)
    ground_seen_from_the_origin(ground, 0.0, [b for b in np.radians(np.arange(-180, 180, 0.5))
                                              if abs(b - bearing_rad) > 0.1])
    ground.occupy(0.0, 0.0, 0.0, 0.8)
    return ground


def test_moving_on_stops_when_the_nose_drifts_towards_ground_no_beam_has_shown():
    m, ground = memory_with([(1.6, 0.0)]), ground_with_an_unseen_wedge(0.3)
    a = Avoidance(0.0, config())
    s = lambda t, ahead=CLEAR: Surroundings(t, ahead, UNKNOWN, None, m, beams=nose_beam(ahead), seen_ground=ground,
                                            seen_radius_m=0.4)
    a.step(s(0.0, BLOCKED), 0.0, 0.0, 0.0, 0.0)
    assert a.step(s(0.5), 0.0, 0.0, 1.0, 0.0) == Heading(1.0, 1.0)  # the way out lies on seen ground
    assert a.step(s(1.0), 0.5 * math.cos(1.0), 0.5 * math.sin(1.0), 1.0, 1.0) == Heading(1.0, 1.0)
    # Half a metre on the nose has drifted towards the wedge: stop (and look before going on).
    assert a.step(s(1.1), 0.5 * math.cos(1.0), 0.5 * math.sin(1.0), 0.4, 1.0) == STOP
    assert a.phase is Phase.STOPPING and "avoid_unseen" in [k for k, _ in a.drain()[0]]


def car_arcing_to(yaw_rad, ground):
    """What a car seeing only ahead is told once its left arc away from a post has brought its nose to
    yaw_rad, on this ground (the post's return painted into it)."""
    m = memory_with([(1.8, -0.3)])
    ground.paint(Beams(0.0, np.array([math.atan2(0.3, 1.8)]), np.array([math.radians(1.0)]),
                       np.array([math.hypot(1.8, 0.3)]), np.array([True])), 0.0, 0.0, 0.0)
    a = Avoidance(0.0, config(Steering.ACKERMANN))
    s = lambda t, ahead=CLEAR: Surroundings(t, ahead, UNKNOWN, None, m, beams=nose_beam(ahead), seen_ground=ground,
                                            seen_radius_m=0.4, near_returns=(2.0, 1800.0))
    assert isinstance(a.step(s(0.0, BLOCKED), 0.0, 0.0, 0.0, 0.0), Drive) and a.phase is Phase.ARCING
    return a.step(s(0.5), 0.0, 0.0, yaw_rad, 0.4)




def test_a_car_in_a_keep_outs_margin_beside_a_wall_end_may_arc_away_though_its_nose_first_swings_in():
    # The wall world's car, 1.7 m east of the wall (inside its 2 m margin), nose south and 4.5 degrees
    # towards the wall: a forward arc to the left takes it away, after 5 mm towards the wall. Refusing those
    # 5 mm left it holding there for 1500 s of a 1800 s run.
    from companion.obstacle_memory import arc_path
    from geo.fence import KeepOut

    wall = KeepOut("wall", 2.0, polygon_enu=((4.8, -9.0), (5.2, -9.0), (5.2, 4.0), (4.8, 4.0)))
    fence = Fence([(-17.0, -16.0), (27.0, -16.0), (27.0, 16.0), (-17.0, 16.0)], 2.0, (wall,))
    s = Surroundings(0.0, CLEAR, CLEAR, None, ObstacleMemory(15.0, 0.3, 0.5), fence)
    yaw = math.radians(-94.5)
    assert not s.blocked(arc_path(6.9, -7.2, yaw, 1.5, 1.0, 1.0, math.radians(45.0)))
    assert s.blocked(arc_path(6.9, -7.2, yaw, 1.5, 1.0, -1.0, math.radians(45.0)))  # into the margin: still no
