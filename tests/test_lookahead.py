import math

import numpy as np

from companion.config import parse_mission
from companion.lookahead import adapted_system, clear_zhat, path_ahead
from companion.obstacle_memory import ObstacleMemory
from companion.obstacles import Beams
from companion.planner import Planner

MISSION = {"mission": {"name": "t", "speed_m_s": 1.0, "seed": 3, "origin": {"lat": 44.0, "lon": 26.0}},
           "poi": [{"name": "A", "east_m": -5.0, "north_m": 0.0}, {"name": "B", "east_m": 5.0, "north_m": 0.0}]}


def test_a_re_seed_heading_into_a_remembered_obstacle_draws_another_zhat():
    mission = parse_mission(MISSION)
    planner = Planner(mission, np.random.default_rng(1), 0.0, 2.0)
    sp = planner.setpoint_at(5.0)
    frame = planner.cell.frame
    system = adapted_system(mission, planner.system, frame.mu_m)
    # Put a post where the carried-over zhat would take the rover 2 m on.
    path = path_ahead(system, frame, sp.east_m, sp.north_m, sp.zhat, 5.0)
    memory = ObstacleMemory(15.0, 0.3, 0.5)
    e, n = path[8] - (sp.east_m, sp.north_m)
    memory.record(Beams(4.0, np.array([-math.atan2(n, e)]), np.array([0.0]), np.array([math.hypot(e, n)]),
                        np.array([True])), sp.east_m, sp.north_m, 0.0)
    assert memory.path_blocked(5.0, path)
    zhat, rejected = clear_zhat(mission, planner, 5.0, memory, np.random.default_rng(2), sp.east_m, sp.north_m,
                                sp.yaw_rad, 5.0)
    assert zhat != sp.zhat and rejected >= 1
    assert not memory.path_blocked(5.0, path_ahead(system, frame, sp.east_m, sp.north_m, zhat, 5.0))


def test_a_clear_re_seed_keeps_zhat():
    mission = parse_mission(MISSION)
    planner = Planner(mission, np.random.default_rng(1), 0.0, 2.0)
    carried = planner.setpoint_at(5.0).zhat
    sp = planner.setpoint_at(5.0)
    zhat, rejected = clear_zhat(mission, planner, 5.0, ObstacleMemory(15.0, 0.3, 0.5), np.random.default_rng(2),
                                sp.east_m, sp.north_m, sp.yaw_rad, 5.0)
    assert zhat == carried and rejected == 0
