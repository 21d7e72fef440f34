"""Helpers shared by the lockstep tests of the mock rover."""

from pymavlink.dialects.v20 import ardupilotmega as M

from sitl_tests.mock_rover import MockRover, RoverConfig
from sitl_tests.mock_rover.client import LockstepClient

GUIDED = 15


def booted(personality="ardupilot", world=None, boot_s=6.0, **config):
    """A rover past its EKF settle time, with one client attached."""
    rover = MockRover(RoverConfig(personality=personality, **config), world)
    client = LockstepClient(rover)
    client.run(boot_s)
    return rover, client


def guided_armed(**kw):
    """An ArduPilot rover in GUIDED and armed."""
    rover, client = booted(**kw)
    assert client.command(M.MAV_CMD_DO_SET_MODE, 1, GUIDED).result == M.MAV_RESULT_ACCEPTED
    assert client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    return rover, client


def count(client, kind, since_s):
    """Messages of one kind the client received after since_s (simulated)."""
    return sum(1 for t, m in client.log if t > since_s and m.get_type() == kind)
