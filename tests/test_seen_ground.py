"""The ground a rangefinder has looked across: what a beam proves free, for how long, and the body check."""

import math

import numpy as np

from companion.obstacles import Beams
from companion.seen_ground import CELL_M, HIT_MARGIN_M, RECENTRE_M, WINDOW_M, SeenGround

HALF_FOV_RAD = math.radians(5.0)


def beam(t_s, distance_m, hit, centre_rad=0.0):
    return Beams(t_s, np.array([centre_rad]), np.array([HALF_FOV_RAD]), np.array([distance_m]), np.array([hit]))


def seen(ground, t_s, east_m, north_m):
    return bool(ground.seen(t_s, np.array([[east_m, north_m]]))[0])


def test_a_beam_proves_free_only_the_cone_it_looks_along():
    g = SeenGround(memory_s=30.0)
    g.paint(beam(1.0, 12.0, hit=False), 0.0, 0.0, 0.0)  # looking east, nothing within 12 m
    assert seen(g, 1.0, 3.0, 0.0) and seen(g, 1.0, 7.5, 0.0)
    assert not seen(g, 1.0, 3.0, 1.0)  # 18 degrees off the nose: outside a 10 degree beam
    assert not seen(g, 1.0, -2.0, 0.0)  # behind


def test_a_return_proves_free_only_the_ground_short_of_it():
    g = SeenGround(memory_s=30.0)
    g.paint(beam(1.0, 3.0, hit=True), 0.0, 0.0, 0.0)
    assert seen(g, 1.0, 3.0 - HIT_MARGIN_M - CELL_M, 0.0)
    assert not seen(g, 1.0, 3.0, 0.0) and not seen(g, 1.0, 4.0, 0.0)


def test_the_beam_is_read_in_the_body_frame_clockwise_from_the_nose():
    g = SeenGround(memory_s=30.0)
    g.paint(beam(1.0, 12.0, hit=False, centre_rad=math.pi / 2), 0.0, 0.0, math.pi / 2)  # nose north, beam right
    assert seen(g, 1.0, 4.0, 0.0) and not seen(g, 1.0, 0.0, 4.0)


def test_what_was_seen_is_forgotten_after_memory_s():
    g = SeenGround(memory_s=30.0)
    g.paint(beam(1.0, 12.0, hit=False), 0.0, 0.0, 0.0)
    assert seen(g, 31.0, 3.0, 0.0) and not seen(g, 31.2, 3.0, 0.0)


def test_the_ground_under_the_body_is_free():
    g = SeenGround(memory_s=30.0)
    g.occupy(1.0, 2.0, 2.0, 0.3)
    assert seen(g, 1.0, 2.25, 2.0) and not seen(g, 1.0, 2.5, 2.0)


def test_a_body_standing_on_cell_corners_leaves_no_row_under_it_unseen():
    g = SeenGround(memory_s=30.0)
    for east in np.arange(-3.0, 0.01, CELL_M):  # where the window starts, and then cell by cell
        g.occupy(0.0, float(east), 0.0, 0.9)
    e, n = np.meshgrid(np.arange(-3.0, 0.01, CELL_M / 2), np.arange(-0.8, 0.81, CELL_M / 2))
    assert g.seen(1.0, np.column_stack([e.ravel(), n.ravel()])).all()


def test_the_body_check_finds_the_first_position_whose_disc_leaves_seen_ground():
    g = SeenGround(memory_s=30.0)
    g.paint(beam(1.0, 12.0, hit=False), 0.0, 0.0, 0.0)
    g.occupy(1.0, 0.0, 0.0, 0.3)
    path = np.column_stack([np.arange(0.0, 8.0, 0.1), np.zeros(80)])
    # A thin centre line is seen all the way, but near the rover the beam is narrower than the body.
    assert g.first_unseen(1.0, path, 0.0) is None
    index, spot = g.first_unseen(1.0, path, 0.3)
    assert 0 < index < 20
    assert abs(spot[1]) > 0.1  # on the body's flank, beside the beam
    # Seen from further back, the beam is wide enough for the body there.
    assert g.first_unseen(1.0, path[40:60], 0.3) is None


def test_the_window_moves_with_the_rover_and_keeps_what_it_still_covers():
    g = SeenGround(memory_s=1000.0)
    g.paint(beam(1.0, 12.0, hit=False), 0.0, 0.0, 0.0)
    far = WINDOW_M / 2 - RECENTRE_M + 1.0
    g.occupy(2.0, far, 0.0, 0.3)  # the window recentres on the rover
    assert seen(g, 2.0, 7.5, 0.0) and seen(g, 2.0, far, 0.0)
    g.occupy(3.0, 3 * far, 0.0, 0.3)
    assert not seen(g, 3.0, 7.5, 0.0)  # fell off the window's edge: unseen again


def test_a_return_makes_the_ground_about_it_unseen_again():
    # Seen free from one place, then something there is seen from another (a wall closing in): not free.
    g = SeenGround(memory_s=30.0)
    g.paint(beam(1.0, 12.0, hit=False), 0.0, 0.0, 0.0)
    assert seen(g, 1.0, 3.0, 0.0)
    g.paint(beam(2.0, 3.0, hit=True, centre_rad=-math.pi / 2), 3.0, -3.0, 0.0)  # from the south, looking north
    assert not seen(g, 2.0, 3.0, 0.0) and seen(g, 2.0, 2.0, 0.0)


def test_a_position_jump_further_than_the_window_forgets_everything_seen():
    g = SeenGround(memory_s=30.0)
    g.paint(beam(1.0, 12.0, hit=False), 0.0, 0.0, 0.0)
    g.occupy(2.0, 10.0, -1.5 * WINDOW_M, 0.3)  # a GNSS jump beyond the window
    assert seen(g, 2.0, 10.0, -1.5 * WINDOW_M) and not seen(g, 2.0, 3.0, 0.0)


def test_ground_the_body_is_over_or_moves_away_from_does_not_count():
    # Nothing seen at all: driving east, ground behind and beside the rover's own disc is not in the way;
    # what the disc comes closer to is.
    g = SeenGround(memory_s=30.0)
    g.paint(beam(1.0, 12.0, hit=False), 0.0, 0.0, 0.0)  # a window exists; the ring about the rover unseen
    path = np.column_stack([np.arange(0.0, 2.0, 0.1), np.zeros(20)])
    k, spot = g.first_unseen(1.0, path, 0.5)
    assert k >= 1 and spot[0] > 0.0  # ahead of the rover, not behind it
    assert g.first_unseen(1.0, path[:1], 0.5) is None  # standing: nothing is in the way



