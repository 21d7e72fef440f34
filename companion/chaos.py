"""The Lorenz and Chen systems, standard and adapted to a cell (paper section 3).

Both belong to the generalised Lorenz family of Vanecek and Celikovsky (eq. 3.3) with a11 = -a12:

    x' = p (y - x),   y' = q x + s y - x z,   z' = x y - b z

Lorenz (3.1): p = sigma, q = r, s = -1.  Chen (3.2): p = a, q = c - a, s = c.
Their twin equilibria are (+-sqrt(b z*), +-sqrt(b z*), z*) with z* = q + s (r - 1 for Lorenz, 2c - a for Chen).

The adapted system lives in the cell frame. The affine map of (3.5) / (3.7), with the extra lateral scale L
(L = 1 is the paper's transform) and alpha = sqrt(2 b z*) / mu, is

    xhat = (x + y) / (sqrt(2) alpha),   yhat = L (y - x) / sqrt(2),   zhat = z

which puts the twin equilibria on (+-mu, 0, z*), i.e. on the cell's two POIs. Pushing the field forward
through it gives

    xhat' = (q+s)/2 xhat + (2p+s-q)/(2 alpha L) yhat - xhat zhat / 2 + yhat zhat / (2 alpha L)
    yhat' = L alpha (q+s)/2 xhat + (s-q-2p)/2 yhat - L alpha xhat zhat / 2 + yhat zhat / 2
    zhat' = alpha^2 xhat^2 / 2 - yhat^2 / (2 L^2) - b zhat

For Lorenz this is (3.6) except the first term of xhat': the paper prints -(r-1)/2 xhat, but the transform
gives +(r-1)/2 xhat, and only the + sign makes (+-mu, 0, r-1) an equilibrium. Chen's (3.8) is right.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np


@dataclass(frozen=True)
class StandardSystem:
    """x' = p(y - x), y' = q x + s y - x z, z' = x y - b z."""

    name: str
    p: float
    q: float
    s: float
    b: float

    @classmethod
    def lorenz(cls, params) -> "StandardSystem":
        """params: sigma, r and b, as a mission's [chaos.lorenz] holds them."""
        return cls("lorenz", params.sigma, params.r, -1.0, params.b)

    @classmethod
    def chen(cls, params) -> "StandardSystem":
        """params: a, b and c, as a mission's [chaos.chen] holds them."""
        return cls("chen", params.a, params.c - params.a, params.c, params.b)

    @property
    def z_star(self) -> float:
        return self.q + self.s

    def field(self, state: np.ndarray) -> np.ndarray:
        x, y, z = state
        return np.array([self.p * (y - x), self.q * x + self.s * y - x * z, x * y - self.b * z])

    def jacobian(self, state: np.ndarray) -> np.ndarray:
        x, y, z = state
        return np.array([[-self.p, self.p, 0.0], [self.q - z, self.s, -x], [y, x, -self.b]])

    def equilibria(self) -> np.ndarray:
        e = math.sqrt(self.b * self.z_star)
        return np.array([[0.0, 0.0, 0.0], [e, e, self.z_star], [-e, -e, self.z_star]])


class AdaptedSystem:
    """A standard system moved into a cell frame: twin equilibria at (+-mu, 0, z*)."""

    def __init__(self, standard: StandardSystem, mu_m: float, lateral_scale: float = 1.0):
        if standard.z_star <= 0:
            raise ValueError(f"{standard.name}: no twin equilibria (z* = {standard.z_star:g} <= 0)")
        self.standard = standard
        self.name = standard.name
        self.mu_m = mu_m
        self.lateral_scale = lateral_scale
        p, q, s, b, lat = standard.p, standard.q, standard.s, standard.b, lateral_scale
        self.alpha = alpha = math.sqrt(2.0 * b * standard.z_star) / mu_m
        half_zs = 0.5 * (q + s)
        # Coefficients of xhat' = c1 x + c2 y - x z / 2 + c3 y z; yhat' = c4 x + c5 y - c6 x z + y z / 2;
        # zhat' = c7 x^2 - c8 y^2 - b z.
        self.c1 = half_zs
        self.c2 = (2.0 * p + s - q) / (2.0 * alpha * lat)
        self.c3 = 1.0 / (2.0 * alpha * lat)
        self.c4 = lat * alpha * half_zs
        self.c5 = 0.5 * (s - q - 2.0 * p)
        self.c6 = 0.5 * lat * alpha
        self.c7 = 0.5 * alpha * alpha
        self.c8 = 0.5 / (lat * lat)
        self.b = b

    @property
    def z_star(self) -> float:
        return self.standard.z_star

    @cached_property
    def transform(self) -> np.ndarray:
        """The linear map (standard state) -> (cell-frame state) of eq. (3.5)/(3.7), with lateral scale."""
        r2 = math.sqrt(2.0)
        return np.array([[1.0 / (r2 * self.alpha), 1.0 / (r2 * self.alpha), 0.0],
                         [-self.lateral_scale / r2, self.lateral_scale / r2, 0.0],
                         [0.0, 0.0, 1.0]])

    def field(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        return (self.c1 * x + self.c2 * y - 0.5 * x * z + self.c3 * y * z,
                self.c4 * x + self.c5 * y - self.c6 * x * z + 0.5 * y * z,
                self.c7 * x * x - self.c8 * y * y - self.b * z)

    def planar_field_in_z(self, x: float, y: float) -> tuple[float, float, float, float]:
        """(u_x, u_y, w_x, w_y) with (xhat', yhat') = u + zhat * w: the planar velocity is affine in zhat."""
        return (self.c1 * x + self.c2 * y, self.c4 * x + self.c5 * y, -0.5 * x + self.c3 * y, -self.c6 * x + 0.5 * y)

    def equilibria(self) -> tuple[tuple[float, float, float], ...]:
        return (0.0, 0.0, 0.0), (self.mu_m, 0.0, self.z_star), (-self.mu_m, 0.0, self.z_star)

    def rk4_step(self, x: float, y: float, z: float, h: float, k1: tuple[float, float, float]):
        """One classical Runge-Kutta step from a known k1 = field(x, y, z); returns the new state, the
        mid-step planar speed estimate (for the arc length) and the field at the new state."""
        nx, ny, nz, mid_speed, kx, ky, kz = self.rk4(x, y, z, h, k1[0], k1[1], k1[2])
        return (nx, ny, nz), mid_speed, (kx, ky, kz)

    @cached_property
    def rk4(self):
        """rk4_step on flat floats, (x, y, z, h, k1x, k1y, k1z) -> (x, y, z, mid_speed, kx, ky, kz), with the
        field written out and its coefficients bound once: the planner calls it every integration step."""
        c1, c2, c3, c4, c5, c6, c7, c8, b = (self.c1, self.c2, self.c3, self.c4, self.c5, self.c6, self.c7, self.c8,
                                             self.b)
        hypot = math.hypot

        def step(x, y, z, h, k1x, k1y, k1z):
            h2 = 0.5 * h
            px, py, pz = x + h2 * k1x, y + h2 * k1y, z + h2 * k1z
            k2x = c1 * px + c2 * py - 0.5 * px * pz + c3 * py * pz
            k2y = c4 * px + c5 * py - c6 * px * pz + 0.5 * py * pz
            k2z = c7 * px * px - c8 * py * py - b * pz
            px, py, pz = x + h2 * k2x, y + h2 * k2y, z + h2 * k2z
            k3x = c1 * px + c2 * py - 0.5 * px * pz + c3 * py * pz
            k3y = c4 * px + c5 * py - c6 * px * pz + 0.5 * py * pz
            k3z = c7 * px * px - c8 * py * py - b * pz
            px, py, pz = x + h * k3x, y + h * k3y, z + h * k3z
            k4x = c1 * px + c2 * py - 0.5 * px * pz + c3 * py * pz
            k4y = c4 * px + c5 * py - c6 * px * pz + 0.5 * py * pz
            k4z = c7 * px * px - c8 * py * py - b * pz
            h6 = h / 6.0
            nx = x + h6 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
            ny = y + h6 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y)
            nz = z + h6 * (k1z + 2.0 * k2z + 2.0 * k3z + k4z)
            return (nx, ny, nz, 0.5 * (hypot(k2x, k2y) + hypot(k3x, k3y)),
                    c1 * nx + c2 * ny - 0.5 * nx * nz + c3 * ny * nz,
                    c4 * nx + c5 * ny - c6 * nx * nz + 0.5 * ny * nz,
                    c7 * nx * nx - c8 * ny * ny - b * nz)

        return step


def largest_lyapunov_exponent(system: StandardSystem, duration: float = 400.0, dt: float = 0.005,
                              transient: float = 20.0, start=(1.0, 1.0, 20.0)) -> float:
    """Benettin's method: the mean exponential growth rate of a tangent vector along an orbit, per unit of
    model time. Both the orbit and its variational equation are integrated with RK4 and the tangent
    vector is renormalised every step."""
    state = np.array(start, dtype=float)

    def rk4(v):
        def f(u):
            s, d = u[:3], u[3:]
            return np.concatenate([system.field(s), system.jacobian(s) @ d])

        k1 = f(v)
        k2 = f(v + 0.5 * dt * k1)
        k3 = f(v + 0.5 * dt * k2)
        k4 = f(v + dt * k3)
        return v + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)

    v = np.concatenate([state, [1.0, 0.0, 0.0]])
    for _ in range(int(transient / dt)):
        v = rk4(v)
        v[3:] /= np.linalg.norm(v[3:])
    total = 0.0
    steps = int(duration / dt)
    for _ in range(steps):
        v = rk4(v)
        norm = np.linalg.norm(v[3:])
        total += math.log(norm)
        v[3:] /= norm
    return total / (steps * dt)


@dataclass(frozen=True)
class AttractorSpeeds:
    """RMS of (x' + y') / sqrt(2) and (y' - x') / sqrt(2) on the standard attractor: with them the typical
    planar speed of any adapted copy follows without integrating it again."""

    rms_sum: float
    rms_diff: float

    def typical_planar_speed(self, adapted: AdaptedSystem) -> float:
        return math.hypot(self.rms_sum / adapted.alpha, self.rms_diff * adapted.lateral_scale)


@functools.cache
def attractor_speeds(system: StandardSystem) -> AttractorSpeeds:
    """Measured once per parameter set on a deterministic orbit (no randomness involved)."""
    adapted = AdaptedSystem(system, mu_m=1.0)
    # Python floats: arithmetic on numpy scalars is several times slower.
    x, y, z = (adapted.transform @ np.array([1.0, 1.0, system.z_star])).tolist()
    kx, ky, kz = adapted.field(x, y, z)
    # In the standard frame (x' + y') / sqrt(2) = alpha xhat' and (y' - x') / sqrt(2) = yhat' (lateral scale 1).
    sum_sq = diff_sq = 0.0
    step = adapted.rk4
    for _ in range(2000):  # the transient, not measured
        x, y, z, _, kx, ky, kz = step(x, y, z, 0.002, kx, ky, kz)
    for _ in range(10000):
        x, y, z, _, kx, ky, kz = step(x, y, z, 0.002, kx, ky, kz)
        sum_sq += kx * kx
        diff_sq += ky * ky
    return AttractorSpeeds(adapted.alpha * math.sqrt(sum_sq / 10000), math.sqrt(diff_sq / 10000))
