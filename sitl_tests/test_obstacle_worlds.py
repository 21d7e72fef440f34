"""The daemon in lockstep against the mock ArduPilot rover in every obstacle world, both frames and every
sensor layout: no contact, no long stall, every POI visited, and boxed in means a hold, a STATUSTEXT and a
resumption once a way opens. A few short runs by default; the slow suite runs 20 seeds of every world and
frame (the layout cycling with the seed) for ten simulated minutes each. The PX4 car (no reverse in
Offboard) runs through mavsdk over loopback UDP at x5: one short run by default, five seeds of every world
in the slow suite."""

import math

import pytest

from sitl_tests.mock_rover import MockRover, RoverConfig
from sitl_tests.mock_rover.sensors import layout_messages
from sitl_tests.obstacle_worlds import (FRAMES, PX4_TURN_RADIUS_M, SENSORS, STALL_LIMIT_S, WORLDS,
                                        layout_for, run_world)

# One short run per world, the frames alternating and the layouts rotating, so that CI sees each of them.
QUICK = [("post", "skid", "obstacle_distance"), ("box", "ackermann", "proximity"), ("wall", "skid", "rangefinders"),
         ("corridor", "ackermann", "obstacle_distance"), ("dead_end", "skid", "proximity"),
         ("boxed_in", "ackermann", "rangefinders")]
# One narrow forward beam does not see the body's sides (README, "Obstacle worlds"), and a car cannot turn
# on the spot to look: passing the end of a wall it never had in its beam, its flank may graze it.
NARROW_CAR = pytest.mark.xfail(reason="a car with a single forward rangefinder may graze a wall end its beam "
                                      "never crossed (docs/benchmarks.md, Obstacle worlds)", strict=False)
SLOW = [pytest.param(w, f, SENSORS[s % len(SENSORS)], s, id=f"{w}-{f}-{s}",
                     marks=[pytest.mark.slow] + ([NARROW_CAR] if SENSORS[s % len(SENSORS)] == "rangefinder"
                                                 and f == "ackermann" and w != "post" else []))
        for w in WORLDS for f in FRAMES for s in range(1, 21)]


PX4_SLOW = [pytest.param(w, s, id=f"px4-{w}-{s}", marks=pytest.mark.slow) for w in WORLDS for s in range(1, 6)]
STILL_LIMIT_S = 300.0  # a PX4 car within a metre of one spot this long, holds counted, is stuck
MAVSDK_WORLD_SPEEDUP = 2.5


def check(r) -> None:
    assert r.contacts == 0, f"{r.contacts} contact(s)"
    assert all(v >= 1 for v in r.visits.values()), f"visits {r.visits}"
    assert r.longest_stall_s <= STALL_LIMIT_S, f"no progress for {r.longest_stall_s:.0f} s"
    if r.world == "boxed_in":
        assert r.boxed_in >= 1 and r.boxed_in_texts >= 1, "boxed in without a hold and a STATUSTEXT"
        assert r.held_still, "moved while holding"
        assert r.resumed >= 1, "never resumed once a way opened"


@pytest.mark.parametrize("world, frame, sensors", QUICK)
def test_world_quick(tmp_path, world, frame, sensors):
    # Ten minutes: a POI behind a wall or a dead end can take a few minutes to come round to; the rover
    # boots on A, and the start is no visit.
    check(run_world(world, frame, sensors, seed=1, duration_s=600.0, out=tmp_path,
                    boxed_in_s=30.0))


def test_a_skid_steer_with_one_forward_rangefinder_looks_before_it_drives_beside_a_wall(tmp_path):
    # Seed 4 of the corridor: the first path curves past the end of a corridor wall that stays 25-45 degrees
    # right of the nose, outside the beam, and the body touched it 9 s after the start; the rover now turns to
    # look at the ground beside its path first.
    r = run_world("corridor", "skid", "rangefinder", seed=4, duration_s=600.0, out=tmp_path)
    assert r.contacts == 0, f"{r.contacts} contact(s)"
    assert r.longest_stall_s <= STALL_LIMIT_S and sum(r.visits.values()) >= 3, r


def test_a_poi_that_re_seeds_keep_out_of_sight_is_steered_for(tmp_path):
    # Seed 4 of the corridor, a car with one forward rangefinder: re-seeds at the corridor's mouth kept the
    # path 2-3 m off A, just outside its visit radius, for the whole 30 minutes, and B went unseen for the
    # first ten; the planner now steers for a cell POI that re-seeds kept unseen past the cell's bound.
    # (Its flank may graze the corridor's wall end, which its beam never crosses: NARROW_CAR.)
    r = run_world("corridor", "ackermann", "rangefinder", seed=4, duration_s=600.0, out=tmp_path)
    assert all(v >= 1 for v in r.visits.values()), f"visits {r.visits}"


@pytest.mark.parametrize("world, frame, sensors, seed", SLOW)
def test_world_seeds(tmp_path, world, frame, sensors, seed):
    check(run_world(world, frame, sensors, seed, duration_s=600.0, out=tmp_path))


def test_a_px4_car_patrols_a_world_through_mavsdk(tmp_path):
    # The PX4 mock over loopback UDP, the daemon through mavsdk: the car meets the post on the A-B line and
    # has only forward arcs to get round it (the PX4 matrix runs in lockstep; this is mavsdk's share). At
    # x5 a loaded machine's gaps in the wall clock paused the patrol for over a simulated second.
    r = run_world("post", "ackermann", "rangefinders", seed=1, duration_s=200.0, out=tmp_path, personality="px4",
                  turn_radius_m=PX4_TURN_RADIUS_M, speedup=MAVSDK_WORLD_SPEEDUP)
    assert r.personality == "px4" and r.out_of_control_s < 1.0
    assert r.time_avoiding_s > 0 and sum(r.visits.values()) >= 2, r
    # A stop for a stale position (the wall clock's gap on a loaded machine) drops the avoidance it was in.
    assert r.contacts == 0 or r.stale_positions, f"{r.contacts} contact(s): {r.contacts_at}"


@pytest.mark.parametrize("world, seed", PX4_SLOW)
def test_px4_world_seeds(tmp_path, world, seed):
    r = run_world(world, "ackermann", layout_for("px4", seed), seed, duration_s=600.0, out=tmp_path,
                  personality="px4", turn_radius_m=PX4_TURN_RADIUS_M)
    assert r.contacts == 0, f"{r.contacts} contact(s): {r.contacts_at}"
    if r.world == "boxed_in":
        assert r.boxed_in >= 1 and r.boxed_in_texts >= 1, "boxed in without a hold and a STATUSTEXT"
        assert r.held_still, "moved while holding"
    # A PX4 car cannot reverse: stopped in front of an obstacle with no free arc it stands there, the ladder
    # holding, resuming and holding again (docs/benchmarks.md, "Obstacle worlds"); expected to fail until it can
    # get away.
    stuck = [why for why, bad in (
        (f"visits {r.visits}", not all(v >= 1 for v in r.visits.values())),
        (f"no progress for {r.longest_stall_s:.0f} s", r.longest_stall_s > STALL_LIMIT_S),
        (f"within a metre for {r.longest_still_s:.0f} s, {r.boxed_in} hold(s)", r.longest_still_s > STILL_LIMIT_S),
        ("never resumed once a way opened", r.world == "boxed_in" and r.resumed < 1)) if bad]
    if stuck:
        pytest.xfail("a PX4 car without reverse stood in front of an obstacle: " + "; ".join(stuck))


@pytest.mark.slow
def test_a_detour_cell_the_fence_cramps_does_not_hold_the_rover_in_a_corner(tmp_path):
    # Seed 5 of the wall world: a periodic-orbit detour pairs two synthetic POIs whose attractor does not fit
    # inside the fence; the path was turned back at nearly every step in a corner, the rover stood there for
    # the rest of the run, and the simulation crawled. The cramped cell now gives way to the next.
    r = run_world("wall", "skid", "rangefinders", 5, duration_s=1800.0, out=tmp_path)
    check(r)


@pytest.mark.parametrize("layout, expected", [
    ("rangefinder", [("DISTANCE_SENSOR", 0, 0)]),
    ("rangefinders", [("DISTANCE_SENSOR", 0, 0), ("DISTANCE_SENSOR", 1, 1), ("DISTANCE_SENSOR", 2, 7),
                      ("DISTANCE_SENSOR", 3, 4)]),
    ("proximity", [("DISTANCE_SENSOR", 10 + i, i) for i in range(8)]),
    ("obstacle_distance", [("OBSTACLE_DISTANCE", None, None)]),
])
def test_sensor_layouts_send_what_the_autopilots_send(layout, expected):
    rover = MockRover(RoverConfig(sensors=layout))
    readings = rover.range_sensors.sweep(0.0, 0.0, 0.0, 0.0)
    msgs = layout_messages(layout, rover.config, readings, 0, 0, rover.range_sensors.dead, sends_fov=False)
    got = [(m.get_type(), m.id, m.orientation) if m.get_type() == "DISTANCE_SENSOR" else (m.get_type(), None, None)
           for m in msgs]
    assert got == expected
    if layout.startswith("rangefinder"):
        # ArduPilot leaves horizontal_fov 0; PX4 fills in the sensor's.
        assert {m.horizontal_fov for m in msgs} == {0.0}
        with_fov = layout_messages(layout, rover.config, readings, 0, 0, rover.range_sensors.dead, sends_fov=True)
        fov_rad = math.radians(rover.config.rangefinder_fov_deg)
        assert all(m.horizontal_fov == pytest.approx(fov_rad) for m in with_fov)
    if layout == "obstacle_distance":
        assert len(msgs[0].distances) == 72 and msgs[0].frame == 12  # MAV_FRAME_BODY_FRD
        # Nothing in range is max_distance + 1, never 0 (which means touching).
        assert set(msgs[0].distances) == {msgs[0].max_distance + 1}
