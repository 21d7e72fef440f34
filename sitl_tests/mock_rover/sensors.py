"""Simulated GPS and range sensors. Pure: they take now_s, the true state and a seeded Generator."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from .config import RoverConfig
from .world import World

PROXIMITY_RAYS = 72  # one ray per 5 degrees; ArduPilot's 8 sectors take the minimum of 9 rays each
RANGEFINDER_RAYS = 5
# "rangefinders": the forward one (id 0) plus three more, as RNGFNDn_ORIENT would place them:
# (id, orientation) = 45 degrees right, 45 degrees left, straight back.
EXTRA_RANGEFINDERS = ((1, 1), (2, 7), (3, 4))
M = mavlink2
_SECTOR_ORDER = (np.arange(PROXIMITY_RAYS) - 4) % PROXIMITY_RAYS  # rays by sector: sector 0 spans rays -4..+4


class Gps:
    """A 5 Hz receiver: Gauss-Markov position error (what the EKF reports) plus white noise on the raw fix.

    Dropouts come from the config (random, seeded) or from faults (`lost_until_s`).
    """

    RATE_HZ = 5.0

    def __init__(self, config: RoverConfig, rng: np.random.Generator):
        self.config = config
        self.rng = rng
        self.bias_e_m = 0.0
        self.bias_n_m = 0.0
        self.raw_noise_e_m = 0.0
        self.raw_noise_n_m = 0.0
        self.lost_until_s = -math.inf
        self._next_sample_s = 0.0
        self._next_dropout_s = self._draw_dropout(0.0)

    def _draw_dropout(self, now_s: float) -> float:
        every = self.config.gps_dropout_every_s
        return math.inf if every is None else now_s + float(self.rng.exponential(every))

    def update(self, now_s: float) -> None:
        if now_s < self._next_sample_s:
            return
        dt = 1.0 / self.RATE_HZ
        self._next_sample_s = now_s + dt
        c = self.config
        if now_s >= self._next_dropout_s:
            self.lost_until_s = max(self.lost_until_s, now_s + c.gps_dropout_duration_s)
            self._next_dropout_s = self._draw_dropout(now_s + c.gps_dropout_duration_s)
        a = math.exp(-dt / c.gps_bias_tau_s)
        q = c.gps_bias_sigma_m * math.sqrt(1 - a * a)
        w = self.rng.normal(0.0, 1.0, 4)
        self.bias_e_m = a * self.bias_e_m + q * w[0]
        self.bias_n_m = a * self.bias_n_m + q * w[1]
        self.raw_noise_e_m = c.gps_raw_noise_m * w[2]
        self.raw_noise_n_m = c.gps_raw_noise_m * w[3]

    def has_fix(self, now_s: float, since_boot_s: float) -> bool:
        return since_boot_s >= self.config.gps_fix_delay_s and now_s >= self.lost_until_s


@dataclass(frozen=True)
class RangeReadings:
    """One sweep. Distances in metres, inf where nothing is within range."""

    forward_m: float
    proximity_m: np.ndarray  # PROXIMITY_RAYS values, ray i at i*5 degrees clockwise from the nose

    def sectors_45_m(self) -> np.ndarray:
        """ArduPilot's 8 proximity sectors (orientation 0..7 = 0, 45, .. 315 deg cw): min over +-22.5 deg."""
        return self.proximity_m[_SECTOR_ORDER].reshape(8, 9).min(axis=1)


class RangeSensors:
    """Forward rangefinder and a 360 degree proximity sensor, ray cast against the world.

    Faults: `stuck` freezes the last sweep, `dead` makes the sensor silent (no messages).
    """

    def __init__(self, config: RoverConfig, world: World, rng: np.random.Generator):
        self.config = config
        self.world = world
        self.rng = rng
        half = math.radians(config.rangefinder_fov_deg) / 2
        self._fwd_offsets = np.linspace(-half, half, RANGEFINDER_RAYS)
        self._prox_offsets = np.radians(np.arange(PROXIMITY_RAYS) * (360.0 / PROXIMITY_RAYS))
        self._all_offsets = np.concatenate([self._fwd_offsets, self._prox_offsets])
        self._last: RangeReadings | None = None
        self._last_t_s = -math.inf
        self._last_has_prox = False
        self.stuck = {"rangefinder": False, "proximity": False}
        self.dead = {"rangefinder": False, "proximity": False}

    def latest_ring(self) -> np.ndarray | None:
        """The 360 degree ring of the last sweep that cast it (what a proximity library holds), or None."""
        return self._last.proximity_m if self._last is not None and self._last_has_prox else None

    def sweep(self, now_s: float, east_m: float, north_m: float, yaw_rad: float,
              proximity: bool = True) -> RangeReadings:
        """Readings at now_s, cached so every link sending in the same instant sees the same sweep.

        proximity=False casts only the rangefinder's rays (the 360 degree ring then repeats its last value).
        """
        if self._last is not None and now_s == self._last_t_s and (self._last_has_prox or not proximity):
            return self._last
        fwd, prox = self._open_ground(proximity) if not self.world.obstacles else \
            self._cast(east_m, north_m, yaw_rad, proximity)
        if prox is None:
            prox = self._last.proximity_m if self._last is not None else np.full(PROXIMITY_RAYS, np.inf)
        new = RangeReadings(float(fwd), prox)
        if self._last is not None:
            new = RangeReadings(
                self._last.forward_m if self.stuck["rangefinder"] else new.forward_m,
                self._last.proximity_m if self.stuck["proximity"] else new.proximity_m,
            )
        self._last, self._last_t_s, self._last_has_prox = new, now_s, proximity
        return new

    def _open_ground(self, proximity: bool) -> tuple[float, np.ndarray | None]:
        """_cast's outcome with no obstacle in the world, at 10 Hz without a ray cast: every ray runs out. The
        ring's noise is drawn all the same, so that the sensors' random stream is where _cast leaves it."""
        if not proximity:
            return math.inf, None
        if self.config.range_noise_m > 0:
            self.rng.normal(0.0, self.config.range_noise_m, PROXIMITY_RAYS)
        return math.inf, np.full(PROXIMITY_RAYS, np.inf)

    def _cast(self, east_m: float, north_m: float, yaw_rad: float, proximity: bool) -> tuple[float, np.ndarray | None]:
        """The rangefinder's reading and, with proximity, the ring's rays, cast against the world's obstacles."""
        c = self.config
        # Body bearings are clockwise from the nose (FRD); ENU angles are counter-clockwise from east. Both
        # sensors' rays go in one cast, each cut at its own range.
        offsets = self._all_offsets if proximity else self._fwd_offsets
        rays = self.world.raycast(east_m, north_m, yaw_rad - offsets, math.inf)
        fwd = _within(rays[:RANGEFINDER_RAYS], c.rangefinder_max_m).min()
        if c.range_noise_m > 0 and math.isfinite(fwd):
            fwd += self.rng.normal(0.0, c.range_noise_m)
        fwd = max(fwd, c.rangefinder_min_m)
        if not proximity:
            return fwd, None
        prox = _within(rays[RANGEFINDER_RAYS:], c.proximity_max_m)
        if c.range_noise_m > 0:
            prox = np.where(np.isfinite(prox), prox + self.rng.normal(0.0, c.range_noise_m, PROXIMITY_RAYS), prox)
        return fwd, np.maximum(prox, c.proximity_min_m)


def _within(distances_m: np.ndarray, max_range_m: float) -> np.ndarray:
    """Ray distances with those beyond max_range_m as inf (nothing seen)."""
    return np.where(distances_m > max_range_m, np.inf, distances_m)


def layout_messages(layout: str, config: RoverConfig, readings: RangeReadings, time_boot_ms: int, time_usec: int,
                    dead: dict[str, bool], sends_fov: bool) -> list:
    """The range messages of one sweep for a chosen sensor layout (RoverConfig.sensors), whoever the
    autopilot: "rangefinder" one forward DISTANCE_SENSOR; "rangefinders" four of them (forward, 45 degrees
    either side, back); "proximity" the 8 sectors as DISTANCE_SENSOR ids 10-17; "obstacle_distance" one
    72 x 5 degree OBSTACLE_DISTANCE in the body frame. Out of range is max_distance + 1, as sent. A
    rangefinder's horizontal_fov is filled in only if the autopilot does (sends_fov: PX4, not ArduPilot)."""
    out = []
    if layout in ("rangefinder", "rangefinders") and not dead["rangefinder"]:
        max_cm = int(config.rangefinder_max_m * 100)
        fov = math.radians(config.rangefinder_fov_deg) if sends_fov else 0.0
        beams = [(0, 0, readings.forward_m)]
        if layout == "rangefinders":
            rays = readings.proximity_m
            for sensor_id, orientation in EXTRA_RANGEFINDERS:
                centre = orientation * PROXIMITY_RAYS // 8
                d = float(np.min(rays[[(centre + k) % PROXIMITY_RAYS for k in (-1, 0, 1)]]))
                beams.append((sensor_id, orientation, d))
        for sensor_id, orientation, d in beams:
            cur = max_cm + 1 if not math.isfinite(d) or d * 100 > max_cm else int(d * 100)
            out.append(M.MAVLink_distance_sensor_message(
                time_boot_ms, int(config.rangefinder_min_m * 100), max_cm, cur, M.MAV_DISTANCE_SENSOR_LASER,
                sensor_id, orientation, 0, fov, fov, [0, 0, 0, 0], 0))
    if layout == "proximity" and not dead["proximity"]:
        min_cm, max_cm = int(config.proximity_min_m * 100), int(config.proximity_max_m * 100)
        for i, d in enumerate(readings.sectors_45_m()):
            cur = int(d * 100) if math.isfinite(d) else max_cm + 1
            out.append(M.MAVLink_distance_sensor_message(
                time_boot_ms, min_cm, max_cm, cur, M.MAV_DISTANCE_SENSOR_LASER, 10 + i, i, 0, 0, 0, [0, 0, 0, 0], 0))
    if layout == "obstacle_distance" and not dead["proximity"]:
        min_cm, max_cm = int(config.proximity_min_m * 100), int(config.proximity_max_m * 100)
        d = readings.proximity_m
        dist = np.where(np.isfinite(d), np.minimum(d * 100, max_cm), max_cm + 1).astype(int)
        step = 360.0 / PROXIMITY_RAYS
        out.append(M.MAVLink_obstacle_distance_message(
            time_usec, M.MAV_DISTANCE_SENSOR_LASER, [int(x) for x in dist], int(step), min_cm, max_cm, step, 0.0,
            M.MAV_FRAME_BODY_FRD))
    return out
