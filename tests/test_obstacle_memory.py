import math

import numpy as np

from companion.obstacle_memory import ObstacleMemory, arc_path, straight_path
from companion.obstacles import ObstacleView


def forward_rangefinder(view, memory, t_s, current_cm, east=0.0, north=0.0, yaw=0.0):
    beams = view.distance_sensor(t_s, 0, 0, current_cm, 20, 1200)
    memory.record(beams, east, north, yaw)


def test_a_post_that_has_left_the_beam_still_counts_while_the_rover_swings_past():
    view, memory = ObstacleView(2.0, 4.0, 60.0, 1.0), ObstacleMemory(15.0, 0.3, 0.5)
    forward_rangefinder(view, memory, 0.0, 180)  # a post 1.8 m east
    # The rover turns 40 degrees left: the beam now sees nothing, the post is no longer in it.
    forward_rangefinder(view, memory, 1.0, 1201, yaw=math.radians(40))
    assert len(memory.points(1.0))
    assert memory.path_blocked(1.0, straight_path(0.0, 0.0, math.radians(20), 2.5))
    assert not memory.path_blocked(1.0, straight_path(0.0, 0.0, math.radians(90), 2.5))
    assert memory.points(16.5).shape == (0, 2)  # short-lived


def test_returns_do_not_age_while_the_rover_stands_still():
    # A post seen, the beam turned away from it, then a two-minute hold: still remembered when the rover
    # moves again, and forgotten memory_s of moving later. A beam seeing through it still erases it.
    view, memory = ObstacleView(2.0, 4.0, 60.0, 1.0), ObstacleMemory(15.0, 0.3, 0.5)
    forward_rangefinder(view, memory, 0.0, 180)
    forward_rangefinder(view, memory, 1.0, 1201, yaw=math.radians(40))
    memory.standing(2.0, True)
    forward_rangefinder(view, memory, 60.0, 1201, yaw=math.radians(40))  # beams while holding
    memory.standing(122.0, False)
    assert len(memory.points(125.0)) and memory.path_blocked(125.0, straight_path(0.0, 0.0, 0.0, 2.5))
    assert not memory.path_blocked(136.5, straight_path(0.0, 0.0, 0.0, 2.5))  # 15 s of moving since it was seen
    memory.standing(140.0, True)
    forward_rangefinder(view, memory, 141.0, 180)
    forward_rangefinder(view, memory, 150.0, 900)  # standing, a beam sees through where the post was
    points = memory.points(150.0)
    in_beam = np.abs(np.arctan2(points[:, 1], points[:, 0])) <= math.radians(5.0)
    assert in_beam.any() and np.all(np.hypot(points[in_beam, 0], points[in_beam, 1]) > 8.0)


def test_a_beam_that_sees_further_erases_what_it_sees_through():
    view, memory = ObstacleView(2.0, 4.0, 60.0, 1.0), ObstacleMemory(15.0, 0.3, 0.5)
    forward_rangefinder(view, memory, 0.0, 180)
    forward_rangefinder(view, memory, 0.5, 900)
    points = memory.points(0.5)
    in_beam = np.abs(np.arctan2(points[:, 1], points[:, 0])) <= math.radians(5.0)
    assert in_beam.any() and np.all(np.hypot(points[in_beam, 0], points[in_beam, 1]) > 8.0)


def test_the_whole_body_keeps_its_clearance_and_may_always_move_away():
    memory = ObstacleMemory(15.0, 0.3, 0.5)
    view = ObstacleView(2.0, 4.0, 60.0, 1.0)
    forward_rangefinder(view, memory, 0.0, 300, yaw=math.radians(15))  # a post 3 m out, 15 degrees left
    # Straight ahead passes the post 0.78 m from the body's centre: closer than half the width + clearance.
    assert memory.path_blocked(0.0, straight_path(0.0, 0.0, 0.0, 4.0))
    # Already near it, backing away is allowed.
    e, n = 3.0 * math.cos(math.radians(15)) - 0.6, 3.0 * math.sin(math.radians(15))
    assert not memory.path_blocked(0.0, straight_path(e, n, 0.0, -1.0))


def test_arc_paths_turn_the_way_asked():
    left = arc_path(0.0, 0.0, 0.0, 1.5, 1.0, 1.0, math.pi / 2)
    assert np.allclose(left[-1], (1.5, 1.5))
    back = arc_path(0.0, 0.0, 0.0, 1.5, -1.0, 1.0, math.pi / 2)  # backing up, nose swinging left
    assert np.allclose(back[-1], (-1.5, -1.5))


def test_a_rover_held_by_something_unseen_remembers_it_ahead():
    memory = ObstacleMemory(15.0, 0.3, 0.5)
    memory.bump(0.0, 1.0, 2.0, math.pi / 2)
    assert memory.path_blocked(0.0, straight_path(1.0, 2.0, math.pi / 2, 1.0))
    assert not memory.path_blocked(0.0, straight_path(1.0, 2.0, -math.pi / 2, 1.0))


def test_ground_supposed_to_hold_an_obstacle_counts_until_a_beam_sees_through_it():
    view, memory = ObstacleView(2.0, 4.0, 60.0, 1.0), ObstacleMemory(15.0, 0.3, 0.5)
    memory.suppose(0.0, np.array([1.5, 0.0]))  # a look did not show this spot free
    assert memory.path_blocked(0.0, straight_path(0.0, 0.0, 0.0, 2.0))
    assert not memory.path_blocked(0.0, straight_path(0.0, 0.0, math.pi / 2, 2.0))
    forward_rangefinder(view, memory, 0.5, 900)  # the beam now sees 9 m along it: nothing there
    assert not memory.path_blocked(0.5, straight_path(0.0, 0.0, 0.0, 2.0))


def test_records_applied_together_leave_the_points_they_leave_one_by_one():
    """The memory applies the range messages that arrive between two reads in one pass; the points must
    be those of applying each message as it comes (proximity sectors, rangefinders, scans and bumps)."""
    rng = np.random.default_rng(11)
    view = ObstacleView(2.0, 4.0, 60.0, 1.0)
    batched, one_by_one = ObstacleMemory(3.0, 0.3, 0.5), ObstacleMemory(3.0, 0.3, 0.5)
    east = north = yaw = 0.0
    for tick in range(300):
        t = tick * 0.1
        east, north, yaw = east + rng.normal(0, 0.05), north + rng.normal(0, 0.05), yaw + rng.normal(0, 0.2)
        for _ in range(int(rng.integers(0, 12))):
            kind = rng.random()
            if kind < 0.6:  # a proximity sector: something 0.5-3 m out, or nothing within 10 m
                beams = view.distance_sensor(t, 10 + int(rng.integers(8)), int(rng.integers(8)),
                                             int(rng.choice([rng.integers(50, 300), 1001])), 20, 1000)
            elif kind < 0.9:
                beams = view.distance_sensor(t, 0, 0, int(rng.integers(30, 1300)), 20, 1200, 0.17)
            else:
                beams = view.obstacle_distance(t, rng.choice([150, 300, 1001, 65535], 72).tolist(), 5, 5.0, 0.0,
                                               20, 1000, 12, 0.0)
            for memory in (batched, one_by_one):
                memory.record(beams, east, north, yaw)
            one_by_one.points(t)  # a read applies what waits
        if rng.random() < 0.05:
            for memory in (batched, one_by_one):
                memory.bump(t, east, north, yaw)
        assert np.array_equal(batched.points(t), one_by_one.points(t)), tick
    assert len(batched.points(t)) > 50


def test_a_proximity_sector_is_remembered_from_half_a_step_inside_the_edges_it_shares():
    # Sector 1 (45 degrees right) sees 1.9 m. Its edge at 22.5 degrees is sector 0's too: a return there
    # would lie 0.73 m from a path straight ahead, inside the body's reach, though sector 0 sees nothing.
    view, memory = ObstacleView(2.0, 4.0, 60.0, 1.0), ObstacleMemory(15.0, 0.3, 0.5)
    memory.record(view.distance_sensor(0.0, 11, 1, 190, 20, 1000), 0.0, 0.0, 0.0)
    points = memory.points(0.0)
    right_of_nose = -np.degrees(np.arctan2(points[:, 1], points[:, 0]))
    assert len(points) and right_of_nose.min() > 22.5 + 2.0 and right_of_nose.max() < 67.5 - 2.0
    assert not memory.path_blocked(0.0, straight_path(0.0, 0.0, 0.0, 4.0))


def test_clear_readings_leave_an_empty_memory_empty_and_a_later_return_is_remembered_and_erased():
    view, memory = ObstacleView(2.0, 4.0, 60.0, 1.0), ObstacleMemory(15.0, 0.3, 0.5)
    for tick in range(20):
        forward_rangefinder(view, memory, tick * 0.1, 1201)
    assert memory.points(2.0).shape == (0, 2)
    forward_rangefinder(view, memory, 2.1, 180)
    assert len(memory.points(2.1))
    forward_rangefinder(view, memory, 2.2, 180)
    forward_rangefinder(view, memory, 2.3, 1201)  # waits with the return, and sees through it
    points = memory.points(2.3)
    in_beam = np.abs(np.arctan2(points[:, 1], points[:, 0])) <= math.radians(5.0)
    assert len(points) and not in_beam.any()
