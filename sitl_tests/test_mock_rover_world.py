"""World geometry, ray-cast sensors and contact, checked against hand-computed geometry."""

import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from companion.config import load_mission, load_sim_world
from companion.errors import MissionError
from geo.enu import GeoPoint
from sitl_tests.mock_rover import Circle, MockRover, Polygon, RoverConfig, World
from sitl_tests.mock_rover.client import LockstepClient

WALL = Polygon([(-20, 10), (20, 10), (20, 11), (-20, 11)])  # 1 m thick, its face 10 m north of home


def test_raycast_against_polygon_and_circle():
    world = World([WALL, Circle(5.0, 0.0, 1.0)])
    d = world.raycast(0.0, 0.0, [math.pi / 2, 0.0, math.pi, math.pi / 4], 50.0)
    assert d[0] == pytest.approx(10.0)  # north to the wall face
    assert d[1] == pytest.approx(4.0)  # east to the circle's near edge
    assert math.isinf(d[2])  # west: nothing
    assert d[3] == pytest.approx(10.0 * math.sqrt(2))  # 45 degrees to the wall
    assert math.isinf(world.raycast(0.0, 0.0, [math.pi / 2], 9.0)[0])  # beyond max range


def test_clearance_and_inside():
    world = World([WALL, Circle(5.0, 0.0, 1.0)])
    assert world.clearance_m(0.0, 9.0) == pytest.approx(1.0)
    assert world.clearance_m(0.0, 10.5) == 0.0
    assert world.clearance_m(5.0, 2.0) == pytest.approx(1.0)
    assert world.touches(5.0, 1.3, 0.35)


def load_world(path):
    sim, origin = load_sim_world(path, GeoPoint(45.0, 7.0, 0.0))
    return World.from_sim(sim, origin), sim


def test_world_files_and_their_errors(tmp_path):
    cases = [('obstacles = [ { circle_enu = [1, 2] } ]', r"sim.obstacles\[0\].circle_enu"),
             ('obstacles = [ { circle_enu = [1, 2, 3] }, { polygon_enu = [[0, 0], [1, 1]] } ]',
              r"sim.obstacles\[1\].polygon_enu"),
             ('[sim]\nhome = { lat = 1.0 }', r"sim.home.lon"),
             ('obstacles = [ { square = 1 } ]', r"sim.obstacles\[0\]"),
             ('frame = "tank"', r"sim.frame: must be one of ackermann, skid")]
    for text, needle in cases:
        bad = tmp_path / "bad.toml"
        bad.write_text(text + "\n")
        with pytest.raises(MissionError, match=needle):
            load_world(bad)
    world_file = tmp_path / "world.toml"
    world_file.write_text('[sim]\nhome = { lat = 45.0, lon = 7.0 }\nframe = "skid"\n'
                          'obstacles = [ { circle_enu = [3.0, 4.0, 0.5] }, { polygon_enu = [[0, 0], [1, 0], [1, 1]] } ]\n')
    world, sim = load_world(world_file)
    assert world.home.lat_deg == 45.0 and sim.frame == "skid"
    # In the order of the list, so that a contact's obstacle index is its index there.
    assert world.obstacles[0] == Circle(3.0, 4.0, 0.5) and isinstance(world.obstacles[1], Polygon)
    bare = tmp_path / "bare.toml"
    bare.write_text('obstacles = [ { polygon_enu = [[0, 0], [2, 0], [2, 2]] } ]\n')
    world, sim = load_world(bare)
    assert len(world.obstacles) == 1 and sim.frame == "ackermann" and world.home.lat_deg == 45.0


def test_a_mission_world_is_read_by_the_mission_reader_and_moved_about_the_mock_home():
    mission = Path(__file__).resolve().parents[1] / "config" / "fig12-obstacles.toml"
    world, sim = load_world(mission)
    assert sim == load_mission(mission).sim  # one reader for the mock and the mission loader
    assert world.home == sim.home and world.home.alt_m != 0.0
    assert len(world.obstacles) == len(sim.polygons_enu) + len(sim.circles_enu) >= 1


# Rover's own proximity avoidance off, so that the rover drives into the wall (its default: below).
NO_AUTOPILOT_AVOIDANCE = (("AVOID_ENABLE", 1),)


def drive_at_wall(personality="ardupilot", frame="skid", params=NO_AUTOPILOT_AVOIDANCE, steps=1250):
    rover = MockRover(RoverConfig(personality=personality, frame=frame, heading_deg=0.0, range_noise_m=0.01,
                                  gps_bias_sigma_m=0.0, params=params), World([WALL]))
    client = LockstepClient(rover)
    client.run(6.0)
    client.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_DISTANCE_SENSOR, 100_000)
    mode = (M.MAV_CMD_DO_SET_MODE, 1, 15) if personality == "ardupilot" else None
    if mode:
        assert client.command(*mode).result == M.MAV_RESULT_ACCEPTED
    assert client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    readings = []
    for k in range(steps):
        if k % 5 == 0:  # 10 Hz targets; the rover is stepped at its physics rate so truth matches each reading
            client.goto(0.0, 20.0)  # beyond the wall
        rover.step(rover.config.physics_dt_s)
        for msg in client.pump():
            if msg.get_type() == "DISTANCE_SENSOR":
                readings.append((msg, rover.truth))
    return rover, client, readings


def test_driving_at_a_wall_distance_sensor_matches_geometry_and_contact_is_reported():
    rover, client, readings = drive_at_wall()
    forward = [(m, t) for m, t in readings if m.id == 0]
    assert len(forward) > 100
    for msg, truth in forward:
        # SITL's forward rangefinder (RNGFND1_MAX 10), which the ArduPilot personality's simulator copies
        assert msg.orientation == M.MAV_SENSOR_ROTATION_NONE and msg.min_distance == 20 and msg.max_distance == 1000
        assert msg.horizontal_fov == 0  # ArduPilot leaves it unset
        expected_m = 10.0 - truth.north_m  # heading north, perpendicular to the wall face
        if expected_m <= 10.0:
            # cm truncation and 1 cm noise
            assert msg.current_distance / 100 == pytest.approx(max(expected_m, 0.2), abs=0.05)
        else:
            assert msg.current_distance == msg.max_distance + 1
    prox_front = [(m, t) for m, t in readings if m.id == 10]
    assert prox_front and all(m.orientation == 0 for m, _ in prox_front)
    for msg, truth in prox_front:
        assert msg.current_distance / 100 == pytest.approx(min(10.0 - truth.north_m, 10.0), abs=0.05)
    assert not {m.id for m, _ in readings} & {13, 14, 15}  # rear sectors never saw anything: never sent
    t = rover.truth
    assert t.north_m < 10.0 - 0.3 and t.north_m > 9.0  # stopped with the bumper at the face
    assert t.contacts == 1 and t.in_contact and abs(t.speed_m_s) < 1e-9
    assert any("Collision" in m.text for m in client.received["STATUSTEXT"])
    assert not any(m.get_type() == "OBSTACLE_DISTANCE" for _, m in client.log)


@pytest.mark.parametrize("frame", ["skid", "ackermann"])
def test_the_autopilots_own_proximity_avoidance_stops_short_of_the_wall_and_backs_away(frame):
    """Rover's defaults (AVOID_ENABLE 3, AVOID_MARGIN 2 m) with a proximity sensor: a position target beyond the
    wall brings the rover to rest about the margin short of it (AC_Avoid's BEHAVIOR_STOP), with no contact; and
    a turn on the spot asked for closer than the margin backs it away first (as on real SITL with its lidar)."""
    rover, client, _ = drive_at_wall(frame=frame, params=())
    t = rover.truth
    assert t.contacts == 0 and 10.0 - 2.3 < t.north_m < 10.0 - 1.6, t.north_m
    rover.state.north_m = 10.0 - 1.2  # placed inside the margin, facing the wall
    for k in range(100):
        if k % 5 == 0:  # a turn on the spot: yaw rate alone (type_mask 0x05FF), as the daemon sends it
            client.send(M.MAVLink_set_position_target_global_int_message(
                0, 1, 1, M.MAV_FRAME_GLOBAL_INT, 0x05FF, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0.5))
        rover.step(rover.config.physics_dt_s)
        client.pump()
    assert rover.truth.north_m < 10.0 - 1.2 - 0.2, "it did not back away from the wall inside the margin"


def test_ackermann_also_stops_at_the_wall():
    rover, _, _ = drive_at_wall(frame="ackermann")
    assert rover.truth.contacts >= 1 and rover.truth.north_m < 10.0


def test_px4_obstacle_distance_sectors():
    world = World([Circle(0.0, -6.0, 1.0), WALL])  # rover faces north: circle straight behind, wall ahead
    rover = MockRover(RoverConfig(personality="px4", range_noise_m=0.0, gps_bias_sigma_m=0.0), world)
    client = LockstepClient(rover)
    client.run(1.0)
    od = client.last("OBSTACLE_DISTANCE")
    assert od.frame == M.MAV_FRAME_BODY_FRD and od.increment == 5 and od.increment_f == 5.0
    assert od.angle_offset == 0.0 and len(od.distances) == 72
    assert od.distances[0] == 1000  # ahead: 10 m to the wall face
    assert od.distances[36] == 500  # behind: 5 m to the circle's edge
    assert od.distances[18] == od.max_distance + 1  # right: nothing in range
    assert od.distances[9] == min(1001, int(10 * math.sqrt(2) * 100))  # 45 deg right: wall at 14 m > max
    ds = client.last("DISTANCE_SENSOR")
    assert ds.id == 0 and ds.orientation == 0 and ds.current_distance == 1000
    rates = np.diff([m.time_usec * 1e-6 for m in client.received["OBSTACLE_DISTANCE"]])
    assert np.allclose(rates, 0.1, atol=0.021)  # 10 Hz


def test_open_ground_reads_as_a_world_whose_only_obstacle_is_out_of_every_range():
    from sitl_tests.mock_rover.sensors import RangeSensors

    config = MockRover(RoverConfig(range_noise_m=0.05), World()).config  # with the personality's sensor ranges
    open_ground = RangeSensors(config, World(), np.random.default_rng(4))
    far = RangeSensors(config, World([Circle(500.0, 500.0, 1.0)]), np.random.default_rng(4))
    for i in range(20):
        t, yaw, ring = 0.1 * i, 0.3 * i, i % 3 != 0
        a, b = open_ground.sweep(t, 1.0, 2.0, yaw, ring), far.sweep(t, 1.0, 2.0, yaw, ring)
        assert a.forward_m == b.forward_m == math.inf
        assert np.array_equal(a.proximity_m, b.proximity_m)
    assert open_ground.rng.random() == far.rng.random()  # the noise drawn alike
