import math

from companion.avoidance import STOP, STUCK_S, TURN_RATE_RAD_S, Avoidance, Heading, Phase, TurnOnSpot
from companion.obstacles import Sector, SectorView

BLOCKED = SectorView(Sector.BLOCKED, 1.5)
NEAR = SectorView(Sector.NEAR, 3.0)
CLEAR = SectorView(Sector.CLEAR, 8.0)
UNKNOWN = SectorView(Sector.UNKNOWN, None)


def test_figure_11_stop_turn_left_until_clear_move_on_then_done():
    a = Avoidance(0.0, speed_m_s=1.0, move_on_m=2.0)
    # Still rolling: brake first.
    assert a.step(0.0, BLOCKED, 0.0, 0.0, 0.0, 0.8) == STOP
    assert a.phase is Phase.STOPPING
    # Stopped: turn left (ENU positive yaw rate) on the spot while the sector ahead is not clear.
    cmd = a.step(0.5, BLOCKED, 0.1, 0.0, 0.0, 0.0)
    assert cmd == TurnOnSpot(TURN_RATE_RAD_S) and TURN_RATE_RAD_S > 0
    assert a.step(1.0, NEAR, 0.1, 0.0, 0.4, 0.0) == TurnOnSpot(TURN_RATE_RAD_S)
    # Clear beyond clear_distance_m: drive straight on along the heading found.
    assert a.step(1.5, CLEAR, 0.1, 0.0, 0.8, 0.0) == Heading(0.8, 1.0)
    assert a.phase is Phase.MOVING_ON
    e, n = 0.1 + 1.0 * math.cos(0.8), 1.0 * math.sin(0.8)
    assert a.step(2.5, CLEAR, e, n, 0.8, 1.0) == Heading(0.8, 1.0)
    e, n = 0.1 + 2.1 * math.cos(0.8), 2.1 * math.sin(0.8)
    assert a.step(3.5, CLEAR, e, n, 0.8, 1.0) is None
    assert a.phase is Phase.DONE
    assert a.turns == 1


def test_new_obstacle_while_moving_on_starts_again():
    a = Avoidance(0.0, 1.0, 2.0)
    a.step(0.0, BLOCKED, 0, 0, 0, 0.0)
    a.step(0.1, CLEAR, 0, 0, 0.5, 0.0)
    assert a.phase is Phase.MOVING_ON
    assert a.step(0.2, BLOCKED, 0.3, 0, 0.5, 1.0) == STOP
    assert a.phase is Phase.STOPPING
    assert a.step(0.5, BLOCKED, 0.3, 0, 0.5, 0.0) == TurnOnSpot(TURN_RATE_RAD_S)
    assert a.turns == 2


def test_unknown_range_data_freezes_the_rover():
    a = Avoidance(0.0, 1.0, 2.0)
    a.step(0.0, BLOCKED, 0, 0, 0, 0.0)
    assert a.phase is Phase.TURNING
    assert a.step(0.1, UNKNOWN, 0, 0, 0.1, 0.0) == STOP
    assert a.phase is Phase.TURNING
    a.step(0.2, CLEAR, 0, 0, 0.2, 0.0)
    assert a.step(0.3, UNKNOWN, 0, 0, 0.2, 0.0) == STOP
    assert a.phase is Phase.MOVING_ON


def test_stop_times_out_for_a_creeping_rover():
    a = Avoidance(0.0, 1.0, 2.0)
    assert a.step(1.0, BLOCKED, 0, 0, 0, 0.3) == STOP
    assert a.step(3.1, BLOCKED, 0, 0, 0, 0.3) == TurnOnSpot(TURN_RATE_RAD_S)


def test_boxed_in_accepts_a_near_opening_after_a_full_turn():
    a = Avoidance(0.0, 1.0, 2.0)
    a.step(0.0, BLOCKED, 0, 0, 0.0, 0.0)
    yaw, t, turned = 0.0, 0.0, 0.0
    for _ in range(20):  # 20 x 0.35 rad = 7 rad > 2 pi, only ever NEAR
        t += 0.5
        yaw = (yaw + 0.35 + math.pi) % (2 * math.pi) - math.pi
        turned += 0.35
        cmd = a.step(t, NEAR, 0, 0, yaw, 0.0)
        if isinstance(cmd, Heading):
            break
    # A near opening is taken only once a whole turn has found nothing clear.
    assert isinstance(cmd, Heading) and turned >= 2 * math.pi


def test_pushing_against_something_unseen_turns_again():
    a = Avoidance(0.0, 1.0, 2.0)
    a.step(0.0, BLOCKED, 0, 0, 0, 0.0)
    a.step(0.1, CLEAR, 0, 0, 0.5, 0.0)
    assert a.step(0.2 + STUCK_S / 2, CLEAR, 0.1, 0, 0.5, 0.0) == Heading(0.5, 1.0)
    assert a.step(0.2 + STUCK_S, CLEAR, 0.1, 0, 0.5, 0.0) == STOP
    assert a.phase is Phase.STOPPING
