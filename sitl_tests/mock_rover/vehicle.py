"""Rover kinematics (skid-steer or Ackermann) and the guided-mode controller that drives it.

ENU throughout: yaw_rad is measured from east, counter-clockwise. The controller follows the shape of
ArduPilot's AR_PosControl: position error -> desired velocity (with the target's own velocity as
feed-forward), desired velocity -> heading and speed, heading error -> turn rate, with pivot turns for
skid-steer vehicles when the heading error is large (WP_PIVOT_ANGLE / WP_PIVOT_RATE).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from .config import RoverConfig
from .world import World
from geo.angles import wrap_pi




@dataclass(frozen=True)
class Stop:
    """Brake to a standstill and stay there."""


@dataclass(frozen=True)
class PositionTarget:
    east_m: float
    north_m: float
    ff_east_m_s: float = 0.0  # the target's own velocity, estimated from successive targets
    ff_north_m_s: float = 0.0


@dataclass(frozen=True)
class HeadingSpeedTarget:
    yaw_rad: float
    speed_m_s: float


@dataclass(frozen=True)
class TurnRateSpeedTarget:
    yaw_rate_rad_s: float
    speed_m_s: float


Target = Stop | PositionTarget | HeadingSpeedTarget | TurnRateSpeedTarget


@dataclass(frozen=True)
class NavParams:
    speed_max_m_s: float  # WP_SPEED (ArduPilot) / RO_SPEED_LIM (PX4)
    pivot_angle_rad: float = math.radians(60)  # WP_PIVOT_ANGLE; 0 disables pivot turns
    pivot_rate_rad_s: float = math.radians(60)  # WP_PIVOT_RATE
    pos_p_1_s: float = 1.0  # position error -> velocity gain (PSC_POS_P)
    heading_p_1_s: float = 3.0
    arrive_radius_m: float = 0.15


@dataclass
class VehicleState:
    east_m: float
    north_m: float
    yaw_rad: float
    speed_m_s: float = 0.0
    yaw_rate_rad_s: float = 0.0


class Controller:
    """Turns a guided target into (speed, turn rate) demands. Holds only the pivot-turn and arrival latches."""

    PIVOT_DONE_RAD = math.radians(10)  # AR_PivotTurn finishes once the heading error is this small

    CAR_SPEED_FLOOR = 0.3  # a car pointing the wrong way keeps this share of the speed, so it can still turn

    def __init__(self, skid_steer: bool, brake_m_s2: float = 1.0, delay_s: float = 0.0):
        self.skid_steer = skid_steer
        self.brake_m_s2, self.delay_s = brake_m_s2, delay_s  # the vehicle's braking, which the P part respects
        self._pivoting = False
        self._arrived_at: tuple[float, float] | None = None  # the position target reached, if it still stands

    def demand(self, state: VehicleState, target: Target, nav: NavParams) -> tuple[float, float]:
        if isinstance(target, PositionTarget):
            return self._position(state, target, nav)
        if isinstance(target, HeadingSpeedTarget):
            return self._heading(state, target.yaw_rad, target.speed_m_s, nav)
        if isinstance(target, TurnRateSpeedTarget):
            return max(-nav.speed_max_m_s, min(nav.speed_max_m_s, target.speed_m_s)), target.yaw_rate_rad_s
        self._pivoting = False
        return 0.0, 0.0

    def _position(self, state, target, nav):
        err_e = target.east_m - state.east_m
        err_n = target.north_m - state.north_m
        dist = math.hypot(err_e, err_n)
        ff = math.hypot(target.ff_east_m_s, target.ff_north_m_s)
        if dist < nav.arrive_radius_m and ff < 0.05:
            self._arrived_at = (target.east_m, target.north_m)
        if self._arrived_at == (target.east_m, target.north_m):
            # Arrived: Rover stops there and stays stopped (ModeGuided's reached_destination) until another
            # target comes, rather than chasing the point after rolling past it.
            self._pivoting = False
            return 0.0, 0.0
        # Velocity demand: target velocity + P on position, the P part capped by what braking allows once the
        # vehicle answers (v delay + v^2 / 2a = dist).
        a, tau = self.brake_m_s2, self.delay_s
        p_speed = min(nav.pos_p_1_s * dist, a * (math.sqrt(tau * tau + 2 * dist / a) - tau))
        ve = target.ff_east_m_s + (p_speed * err_e / dist if dist > 1e-9 else 0.0)
        vn = target.ff_north_m_s + (p_speed * err_n / dist if dist > 1e-9 else 0.0)
        speed = min(math.hypot(ve, vn), nav.speed_max_m_s)
        if speed < 0.05:
            return 0.0, 0.0
        return self._heading(state, math.atan2(vn, ve), speed, nav)

    def _heading(self, state, yaw_rad, speed_m_s, nav):
        reverse = speed_m_s < 0
        # Driving backwards points the tail at the demanded heading.
        err = wrap_pi(yaw_rad + (math.pi if reverse else 0.0) - state.yaw_rad)
        if self.skid_steer and nav.pivot_angle_rad > 0:
            if abs(err) > nav.pivot_angle_rad:
                self._pivoting = True
            elif abs(err) < self.PIVOT_DONE_RAD:
                self._pivoting = False
            if self._pivoting:
                return 0.0, math.copysign(nav.pivot_rate_rad_s, err)
        yaw_rate = nav.heading_p_1_s * err
        # Slow down while pointing the wrong way.
        scale = max(math.cos(err), 0.0 if self.skid_steer else self.CAR_SPEED_FLOOR)
        return speed_m_s * scale, yaw_rate


class Kinematics:
    """Integrates speed and turn rate under acceleration and turn-rate limits, a car's steering servo (lag,
    slew, wheel lock) or a skid-steer's yaw acceleration; stops at contact."""

    CONTACT_RELEASE_M = 0.05

    def __init__(self, config: RoverConfig, state: VehicleState):
        self.config = config
        self.state = state
        self.in_contact = False
        self.contacts = 0
        self.steer_rad = 0.0  # Ackermann: the front wheels' angle, positive to the left
        self._free_m = 0.0  # distance the rover can travel before it could touch anything
        self._demands: deque[float] = deque()  # speed demands not yet acted on
        self._demand = 0.0  # the one acted on
        self._steer_i = 0.0  # the turn-rate controller's integrator

    def forget_clearance(self) -> None:
        """The world changed: measure the clearance again at the next step."""
        self._free_m = 0.0

    def step(self, dt_s: float, speed_des_m_s: float, yaw_rate_des_rad_s: float, world: World) -> bool:
        """Advance dt_s; returns True when this step started a new contact with an obstacle."""
        c, s = self.config, self.state
        speed_des_m_s = self._delayed(dt_s, speed_des_m_s)
        speed_des = max(-c.speed_max_m_s, min(c.speed_max_m_s, speed_des_m_s))
        # Braking (towards zero) may use the larger deceleration limit.
        braking = abs(speed_des) < abs(s.speed_m_s) or speed_des * s.speed_m_s < 0
        dv_max = (c.decel_max_m_s2 if braking else c.accel_max_m_s2) * dt_s
        s.speed_m_s += max(-dv_max, min(dv_max, speed_des - s.speed_m_s))
        rate_limit = c.turn_rate_max_rad_s
        if abs(s.speed_m_s) > 0.05:
            rate_limit = min(rate_limit, c.lat_accel_max_m_s2 / abs(s.speed_m_s))
        rate_des = max(-rate_limit, min(rate_limit, yaw_rate_des_rad_s))
        if c.frame == "ackermann":
            self._steer(dt_s, rate_des)
        else:
            self._skid_turn(dt_s, rate_des, rate_limit)
        yaw_mid = s.yaw_rad + 0.5 * s.yaw_rate_rad_s * dt_s
        new_e = s.east_m + s.speed_m_s * math.cos(yaw_mid) * dt_s
        new_n = s.north_m + s.speed_m_s * math.sin(yaw_mid) * dt_s
        s.yaw_rad = wrap_pi(s.yaw_rad + s.yaw_rate_rad_s * dt_s)
        started = False
        if world.obstacles and s.speed_m_s != 0.0:
            step_m = math.hypot(new_e - s.east_m, new_n - s.north_m)
            # Clearance is only recomputed once the rover may have used up its free distance.
            self._free_m -= step_m
            if self._free_m <= 0.0:
                new_clear = world.clearance_m(new_e, new_n)
                old_clear = world.clearance_m(s.east_m, s.north_m)
                if new_clear < c.body_radius_m and new_clear < old_clear:
                    # The bumper is against an obstacle: the rover stays put and its wheels stop.
                    started = not self.in_contact
                    if started:
                        self.contacts += 1
                    self.in_contact = True
                    s.speed_m_s = 0.0
                    self._free_m = 0.0
                    return started
                if new_clear > c.body_radius_m + self.CONTACT_RELEASE_M:
                    self.in_contact = False  # clearly backed off: the next touch is a new contact
                self._free_m = new_clear - c.body_radius_m
        s.east_m, s.north_m = new_e, new_n
        return started

    def _delayed(self, dt_s: float, speed_des_m_s: float) -> float:
        """The speed demand of response_delay_s ago: the autopilot's speed controller and the motors answer
        late (the steering answers at once)."""
        if not self.config.response_delay_s:
            return speed_des_m_s
        self._demands.append(speed_des_m_s)
        while len(self._demands) * dt_s > self.config.response_delay_s + 1e-9:
            self._demand = self._demands.popleft()
        return self._demand

    def _steer(self, dt_s: float, rate_des: float) -> None:
        """A car: the steering servo lags and slews towards the wheel angle the turn rate needs, and the
        rover turns only while rolling (yaw rate = v tan(steer) / wheelbase)."""
        c, s = self.config, self.state
        v = s.speed_m_s
        if abs(v) <= 0.05:
            steer_des = self.steer_rad  # nothing to steer by: the wheels stay where they are
        elif c.steer_rate_ff is not None:
            steer_des = math.copysign(1.0, v) * self._rate_controller(dt_s, rate_des) * c.steer_max_rad
        else:
            steer_des = math.atan(rate_des * c.wheelbase_m / v)
        steer_des = max(-c.steer_max_rad, min(c.steer_max_rad, steer_des))
        lagged = self.steer_rad + (steer_des - self.steer_rad) * min(1.0, dt_s / c.steer_lag_s)
        slew = c.steer_slew_rad_s * dt_s
        self.steer_rad += max(-slew, min(slew, lagged - self.steer_rad))
        s.yaw_rate_rad_s = v * math.tan(self.steer_rad) / c.wheelbase_m

    def _rate_controller(self, dt_s: float, rate_des: float) -> float:
        """The steering output (-1..1) of a turn-rate controller: feed-forward plus P and I on the error."""
        c = self.config
        err = rate_des - self.state.yaw_rate_rad_s
        self._steer_i = max(-c.steer_rate_imax, min(c.steer_rate_imax, self._steer_i + c.steer_rate_i * err * dt_s))
        return max(-1.0, min(1.0, c.steer_rate_ff * rate_des + c.steer_rate_p * err + self._steer_i))

    def _skid_turn(self, dt_s: float, rate_des: float, rate_limit: float) -> None:
        c, s = self.config, self.state
        dr_max = c.yaw_accel_max_rad_s2 * dt_s
        s.yaw_rate_rad_s += max(-dr_max, min(dr_max, rate_des - s.yaw_rate_rad_s))
        s.yaw_rate_rad_s = max(-rate_limit, min(rate_limit, s.yaw_rate_rad_s))
