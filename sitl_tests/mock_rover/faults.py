"""Fault hooks for reliability tests. Each acts at the rover's current simulated time.

`port=None` means every link; pass a Port to hit one ground station only.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

if TYPE_CHECKING:
    from .link import Port
    from .rover import MockRover

SENSORS = ("rangefinder", "proximity")
ACCEPTED = mavlink2.MAV_RESULT_ACCEPTED


class Faults:
    def __init__(self, rover: "MockRover"):
        self._rover = rover

    def _ports(self, port: "Port | None"):
        return self._rover.ports if port is None else [port]

    # -- links ------------------------------------------------------------------------------------------
    def packet_loss(self, probability: float, port: "Port | None" = None) -> None:
        """Drop each MAVLink message, both directions, with this probability (seeded)."""
        if not 0.0 <= probability <= 1.0:
            raise ValueError("probability must be within [0, 1]")
        for p in self._ports(port):
            p.faults.loss_probability = probability

    def packet_delay(self, delay_s: float, port: "Port | None" = None) -> None:
        """Deliver every message delay_s of simulated time late, both directions."""
        if delay_s < 0:
            raise ValueError("delay_s must be >= 0")
        for p in self._ports(port):
            p.faults.delay_s = delay_s

    def cut_link(self, duration_s: float, port: "Port | None" = None) -> None:
        """Lose everything, both directions, for duration_s from now."""
        for p in self._ports(port):
            p.faults.cut_until_s = self._rover.now_s + duration_s

    def clear_link_faults(self) -> None:
        for p in self._rover.ports:
            p.faults.loss_probability, p.faults.delay_s, p.faults.cut_until_s = 0.0, 0.0, -math.inf

    # -- the vehicle ------------------------------------------------------------------------------------
    def reboot(self, silent_s: float = 2.0) -> None:
        """Autopilot reboot: silent for silent_s, then a fresh boot (time_boot_ms from 0, default mode,
        disarmed, default stream rates, EKF re-settling). Parameters survive, as they live in storage."""
        rover = self._rover
        rover.reboot()
        rover.boot_at_s = rover.now_s + silent_s
        rover.silent_until_s = rover.now_s + silent_s

    def gps_loss(self, duration_s: float = math.inf) -> None:
        """No fix from now for duration_s; the EKF loses its position EKF_GPS_TIMEOUT_S later."""
        gps = self._rover.gps
        gps.lost_until_s = max(gps.lost_until_s, self._rover.now_s + duration_s)

    def gps_restore(self) -> None:
        self._rover.gps.lost_until_s = -math.inf

    def pilot_mode_change(self, mode: str) -> bool:
        """An RC pilot (or another GCS) switches the mode; returns whether the autopilot took it."""
        return self._rover.change_mode(mode)

    def pilot_arm(self, arm: bool) -> bool:
        """An RC pilot arms or disarms (an arming switch or a ground station's force-disarm); returns whether
        the autopilot took it."""
        return self._rover._arm_disarm(arm, force=not arm) == ACCEPTED

    def range_sensor_stuck(self, sensor: str = "rangefinder") -> None:
        """The sensor keeps reporting its last reading."""
        self._rover.range_sensors.stuck[_check(sensor)] = True

    def range_sensor_stuck_at(self, distance_m: float, sensor: str = "rangefinder") -> None:
        """The sensor reports distance_m from now on, whatever is there (0: a blocked or dirty lens; its
        maximum range: a sensor that sees nothing)."""
        sensors = self._rover.range_sensors
        rover = self._rover
        last = sensors.sweep(rover.now_s, rover.truth.east_m, rover.truth.north_m, rover.truth.yaw_rad)
        if _check(sensor) == "rangefinder":
            sensors._last = dataclasses.replace(last, forward_m=distance_m)
        else:
            sensors._last = dataclasses.replace(last, proximity_m=np.full_like(last.proximity_m, distance_m))
        sensors.stuck[sensor] = True

    def range_sensor_dead(self, sensor: str = "rangefinder") -> None:
        """The sensor stops reporting (no messages; its SYS_STATUS health bit clears)."""
        self._rover.range_sensors.dead[_check(sensor)] = True

    def range_sensor_restore(self, sensor: str = "rangefinder") -> None:
        sensors = self._rover.range_sensors
        sensors.stuck[_check(sensor)] = sensors.dead[sensor] = False

    # -- the world ----------------------------------------------------------------------------------------
    def replace_obstacles(self, obstacles) -> None:
        """Obstacles appear or go away (a gate shuts, people box the rover in): the world becomes these."""
        from .world import World

        r = self._rover
        r.world = r.range_sensors.world = World(obstacles, home=r.world.home)
        r.kinematics.forget_clearance()


def _check(sensor: str) -> str:
    if sensor not in SENSORS:
        raise ValueError(f"sensor must be one of {SENSORS}, not {sensor!r}")
    return sensor
