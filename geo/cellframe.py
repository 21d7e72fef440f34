"""The local frame of a cell (paper eq. 2.9): origin at the midpoint of AB, x along AB, mu = |AB| / 2.

The rotation angle comes from atan2, not from eq. (2.10)'s arctan of the slope, which points the x axis
from B to A whenever B lies west of A and divides by zero when B lies due north or south of A.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class CellFrame:
    origin_east_m: float
    origin_north_m: float
    theta_rad: float  # angle of AB from east, counter-clockwise
    mu_m: float  # half the distance AB
    # cos and sin of theta, computed once: the planner converts every integration step with them
    cos_theta: float = field(init=False, repr=False, compare=False)
    sin_theta: float = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "cos_theta", math.cos(self.theta_rad))
        object.__setattr__(self, "sin_theta", math.sin(self.theta_rad))

    @classmethod
    def from_points(cls, a_east_m: float, a_north_m: float, b_east_m: float, b_north_m: float) -> "CellFrame":
        d_east, d_north = b_east_m - a_east_m, b_north_m - a_north_m
        mu_m = 0.5 * math.hypot(d_east, d_north)
        if mu_m == 0.0:
            raise ValueError("a cell needs two distinct points")
        return cls(0.5 * (a_east_m + b_east_m), 0.5 * (a_north_m + b_north_m), math.atan2(d_north, d_east), mu_m)

    def to_enu(self, x_m: float, y_m: float) -> tuple[float, float]:
        c, s = self.cos_theta, self.sin_theta
        return self.origin_east_m + c * x_m - s * y_m, self.origin_north_m + s * x_m + c * y_m

    def to_local(self, east_m: float, north_m: float) -> tuple[float, float]:
        c, s = self.cos_theta, self.sin_theta
        de, dn = east_m - self.origin_east_m, north_m - self.origin_north_m
        return c * de + s * dn, -s * de + c * dn

    def rotate_to_enu(self, x: float, y: float) -> tuple[float, float]:
        """A vector (velocity, direction) from the cell frame to ENU."""
        c, s = self.cos_theta, self.sin_theta
        return c * x - s * y, s * x + c * y

    def rotate_to_local(self, east: float, north: float) -> tuple[float, float]:
        c, s = self.cos_theta, self.sin_theta
        return c * east + s * north, -s * east + c * north
