"""The obstacle view: every range reading the autopilot reports, as beams in the rover's body frame.

Sources it merges (all reduced to beams: a centre bearing, a half-width, a distance, a freshness time):
- DISTANCE_SENSOR from a forward rangefinder (ArduPilot: id = instance, orientation = rotation) and from
  ArduPilot's proximity library (ids 10-17, orientation 0-7 = 45 degree sectors clockwise from the nose,
  each 45 degrees wide);
- OBSTACLE_DISTANCE from PX4 (72 sectors of `increment`/`increment_f` degrees from `angle_offset`,
  in MAV_FRAME_BODY_FRD or north-aligned, which needs the heading to turn into the body frame).

Body bearings are clockwise from the nose, in radians, as MAVLink gives them (FRD). A reading of "nothing
within range" is a beam at the sensor's maximum range: it proves the sector clear up to there and no
further, and is no return (`hit` False): nothing for the obstacle memory to remember. A beam older than `stale_s` proves nothing: once a sensor has covered the sector ahead, its going
quiet makes the sector unknown, never clear. Sans-IO: times come in as `now_s`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np
from geo.angles import wrap_pi

PROXIMITY_ID_FIRST = 10  # ArduPilot AP_Proximity sends its sectors as DISTANCE_SENSOR ids 10..17
PROXIMITY_SECTOR_RAD = math.radians(45.0)
RANGEFINDER_DEFAULT_FOV_RAD = math.radians(10.0)  # when horizontal_fov is not filled in
UINT16_UNKNOWN = 65535
MAV_FRAME_BODY_FRD = 12
# Orientations 0..7 are yaw rotations in 45 degree steps; others (pitch up/down...) are not horizontal.
HORIZONTAL_ORIENTATIONS = range(8)


class Sector(Enum):
    UNKNOWN = "unknown"  # no fresh data covers the sector ahead
    BLOCKED = "blocked"  # a return closer than the trigger distance
    NEAR = "near"  # nothing closer than the trigger, but not clear beyond the clear distance
    CLEAR = "clear"


@dataclass(frozen=True)
class SectorView:
    state: Sector
    nearest_m: float | None  # closest fresh return (or proven-clear range) in the sector; None if unknown


@dataclass
class Beams:
    t_s: float
    centre_rad: np.ndarray  # body bearing, clockwise from the nose
    half_width_rad: np.ndarray
    distance_m: np.ndarray  # nan = this beam says nothing
    hit: np.ndarray  # True where something was seen at distance_m; False = nothing within range
    # True where the return is a declared keep-out's (companion.patrol marks them): the planner keeps the path
    # off it, so beyond the view's known_floor_m it starts no avoidance. None: nothing marked.
    known: np.ndarray | None = None

    def unexplained(self) -> "Beams":
        """The beams with each known return turned into a reading that proves the way clear up to it, as a
        reading of nothing within range does: what the obstacle memory keeps."""
        if self.known is None or not self.known.any():
            return self
        return Beams(self.t_s, self.centre_rad, self.half_width_rad, self.distance_m, self.hit & ~self.known)




class ObstacleView:
    def __init__(self, trigger_distance_m: float, clear_distance_m: float, sector_deg: float, stale_s: float):
        self.trigger_distance_m = trigger_distance_m
        # A keep-out's return this close still blocks the way: the path was planned a margin off it, so the
        # rover is where it was never sent.
        self.known_floor_m = trigger_distance_m / 2
        self.clear_distance_m = clear_distance_m
        self.half_sector_rad = math.radians(sector_deg) / 2
        self.stale_s = stale_s
        self._sources: dict[tuple, Beams] = {}
        self._looking_aside: set[tuple] = set()  # sources with a beam outside the sector ahead
        self._last_sector: tuple[float, float, SectorView] | None = None  # (now_s, centre_rad, view)

    @classmethod
    def from_spec(cls, spec) -> "ObstacleView":
        return cls(spec.trigger_distance_m, spec.clear_distance_m, spec.sector_deg, spec.stale_s)

    def _store(self, key: tuple, beams: Beams) -> None:
        if key not in self._sources and (np.abs(beams.centre_rad) + beams.half_width_rad > self.half_sector_rad).any():
            self._looking_aside.add(key)
        self._sources[key] = beams
        self._last_sector = None

    @property
    def has_sensors(self) -> bool:
        """True once any horizontal range source has reported; before that the rover runs without avoidance."""
        return bool(self._sources)

    @property
    def sees_ahead_only(self) -> bool:
        """True when every source reported so far looks within the sector ahead (a forward rangefinder or
        two): nothing shows what is beside the rover."""
        return self.has_sensors and not self._looking_aside

    def distance_sensor(self, now_s: float, sensor_id: int, orientation: int, current_cm: int, min_cm: int,
                        max_cm: int, horizontal_fov_rad: float = 0.0, component: int = 1) -> "Beams | None":
        """One DISTANCE_SENSOR; returns the beam it became (None when it is not a horizontal range)."""
        if orientation not in HORIZONTAL_ORIENTATIONS or max_cm <= 0:
            return None
        if not math.isfinite(horizontal_fov_rad):
            horizontal_fov_rad = 0.0
        centre = orientation * PROXIMITY_SECTOR_RAD
        if PROXIMITY_ID_FIRST <= sensor_id < PROXIMITY_ID_FIRST + 8:
            half = PROXIMITY_SECTOR_RAD / 2
        else:
            half = (horizontal_fov_rad if horizontal_fov_rad > 0 else RANGEFINDER_DEFAULT_FOV_RAD) / 2
        # At or beyond max: nothing within range. Below min: too close to measure, so as close as min.
        distance_m = min(max(current_cm, min_cm), max_cm) / 100.0
        beams = Beams(now_s, np.array([wrap_pi(centre)]), np.array([half]), np.array([distance_m]),
                       np.array([current_cm < max_cm]))
        self._store(("ds", component, sensor_id), beams)
        return beams

    def obstacle_distance(self, now_s: float, distances_cm, increment_deg: float, increment_f_deg: float,
                          angle_offset_deg: float, min_cm: int, max_cm: int, frame: int, heading_rad: float,
                          component: int = 1) -> "Beams | None":
        """One OBSTACLE_DISTANCE; heading_rad (compass, clockwise from north) is used for north-aligned frames.

        Per the message definition: 0 is an obstacle touching the sensor, UINT16_MAX unknown (no reading),
        max_distance + 1 (anything above max_distance) no obstacle within range. NaN in the float fields
        (increment_f, angle_offset) means "not given", as an unset float does on the wire."""
        if not math.isfinite(increment_f_deg):
            increment_f_deg = 0.0
        if not math.isfinite(angle_offset_deg):
            angle_offset_deg = 0.0
        step_deg = increment_f_deg if increment_f_deg > 0 else float(increment_deg)
        if step_deg <= 0 or max_cm <= 0:
            return None
        raw = np.asarray(distances_cm, dtype=float)
        bearings = np.radians(angle_offset_deg + step_deg * np.arange(len(raw)))
        if frame != MAV_FRAME_BODY_FRD:
            bearings = bearings - heading_rad  # north-aligned (MAV_FRAME_GLOBAL / LOCAL_NED) to body
        # Touching (0) stays 0: below min_distance is too close to measure, never "nothing there".
        dist = np.where(raw == 0, 0.0, np.clip(raw, min_cm, max_cm)) / 100.0
        dist[raw == UINT16_UNKNOWN] = np.nan
        beams = Beams(now_s, wrap_pi(bearings), np.full(len(raw), math.radians(step_deg) / 2), dist,
                       (raw <= max_cm) & (raw != UINT16_UNKNOWN))
        self._store(("od", component), beams)
        return beams

    def explain(self, beams: Beams, known: np.ndarray) -> None:
        """Mark the returns of beams (as stored) that a declared keep-out explains."""
        beams.known = known
        self._last_sector = None

    def ahead(self, now_s: float) -> SectorView:
        """The sector ahead of the nose, `sector_deg` wide."""
        return self.sector(now_s, 0.0)

    def behind(self, now_s: float) -> SectorView:
        """The sector behind the tail, `sector_deg` wide: what a rover backing up drives into."""
        return self.sector(now_s, math.pi)

    def fresh_beams(self, now_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every fresh beam that says something: (body bearings, half-widths, distances)."""
        fresh = [b for b in self._sources.values() if now_s - b.t_s <= self.stale_s]
        if not fresh:
            return np.zeros(0), np.zeros(0), np.zeros(0)
        centre, half, distance = (np.concatenate([getattr(b, f) for b in fresh])
                                  for f in ("centre_rad", "half_width_rad", "distance_m"))
        known = ~np.isnan(distance)
        return centre[known], half[known], distance[known]

    def longest_range(self, now_s: float) -> tuple[float, float] | None:
        """(body bearing, distance) of the fresh beam that sees furthest; None without fresh data."""
        centre, _, distance = self.fresh_beams(now_s)
        if not len(distance):
            return None
        i = int(np.argmax(distance))
        return float(centre[i]), float(distance[i])

    def sector(self, now_s: float, centre_rad: float) -> SectorView:
        """The sector `sector_deg` wide about body bearing centre_rad (clockwise from the nose)."""
        if not self._sources:
            return SectorView(Sector.UNKNOWN, None)
        last = self._last_sector
        if last is not None and last[0] == now_s and last[1] == centre_rad:
            return last[2]  # a tick asks twice in one instant, with no message in between
        view = self._sector(now_s, centre_rad)
        self._last_sector = (now_s, centre_rad, view)
        return view

    def _sector(self, now_s: float, centre_rad: float) -> SectorView:
        # Any beam reaching into the sector counts: a coarse 45 degree proximity sector that overlaps it may
        # hold the return, and a contact costs more than a needless turn. One source at a time, and a
        # source of one beam (a DISTANCE_SENSOR) in plain floats: a tick asks with a handful of them. A
        # keep-out's return beyond the floor shows the way clear up to the keep-out, which the plan keeps off.
        nearest, covered = math.inf, False
        for b in self._sources.values():
            if len(b.centre_rad) == 1:
                distance = float(b.distance_m[0])
                if not abs(wrap_pi(float(b.centre_rad[0]) - centre_rad)) - float(b.half_width_rad[0]) \
                        < self.half_sector_rad or math.isnan(distance):
                    continue
                if b.known is not None and b.known[0] and distance > self.known_floor_m:
                    distance = math.inf
            else:
                overlap = np.abs(wrap_pi(b.centre_rad - centre_rad)) - b.half_width_rad < self.half_sector_rad
                overlap &= ~np.isnan(b.distance_m)
                if not overlap.any():
                    continue
                distances = b.distance_m[overlap]
                if b.known is not None:
                    distances = np.where(b.known[overlap] & (distances > self.known_floor_m), math.inf, distances)
                distance = float(distances.min())
            if now_s - b.t_s > self.stale_s:
                return SectorView(Sector.UNKNOWN, None)
            nearest, covered = min(nearest, distance), True
        if not covered:
            return SectorView(Sector.UNKNOWN, None)
        if nearest < self.trigger_distance_m:
            return SectorView(Sector.BLOCKED, nearest)
        if nearest <= self.clear_distance_m:
            return SectorView(Sector.NEAR, nearest)
        return SectorView(Sector.CLEAR, nearest)
