"""Mission files (TOML): loading and validation into frozen dataclasses.

Every rule a user can break is checked here, once, and reported as `MissionError(path, key, rule)`; the
rest of the program trusts a `Mission`. Unknown sections and keys are errors, so a typo never silently
falls back to a default.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import shapely

from companion.adapters import AUTOPILOTS
from companion.cells import build_cells, min_cell_time_s, needs_auto_synthetic
from companion.errors import MissionError
from companion.signing import PX4_CANNOT_SIGN, SigningKeyError, load_key
from geo.enu import GeoPoint, LocalFrame
from geo.fence import Fence, shrink

SYSTEMS = ("lorenz", "chen")
SCHEDULE_KINDS = ("chain", "ring", "random", "maxent", "custom")
CELL_ENDS = ("time", "visits")
ENGAGE_MODES = ("wait", "switch")
STEERINGS = ("auto", "skid", "ackermann")
SENSOR_LAYOUTS = ("rangefinder", "rangefinders", "proximity", "obstacle_distance")


@dataclass(frozen=True)
class Poi:
    name: str
    east_m: float
    north_m: float
    lat_deg: float
    lon_deg: float
    synthetic: bool


@dataclass(frozen=True)
class LorenzParams:
    sigma: float = 10.0
    r: float = 28.0
    b: float = 8.0 / 3.0


@dataclass(frozen=True)
class ChenParams:
    a: float = 35.0
    b: float = 3.0
    c: float = 28.0


@dataclass(frozen=True)
class ChaosSpec:
    order: tuple[str, ...] = SYSTEMS
    segment_time_s: tuple[float, float] = (30.0, 60.0)
    lorenz: LorenzParams = LorenzParams()
    chen: ChenParams = ChenParams()
    lateral_scale: float = 1.0
    equilibrium_jump: float = 0.001
    periodic_tolerance_m: float = 0.3


@dataclass(frozen=True)
class ScheduleSpec:
    kind: str = "ring"
    cells: tuple[tuple[str, str], ...] = ()
    cell_time_s: float | None = None  # None = "auto"
    synthetic_distance_m: tuple[float, float] = (8.0, 15.0)
    cell_end: str = "time"  # "visits": also end a cell once both its POIs were seen visits_per_cell times (a visit
    # going on as the cell begins counts)
    visits_per_cell: int = 2


@dataclass(frozen=True)
class VehicleSpec:
    autopilot: str = "ardupilot"
    connect: str = "udpin:0.0.0.0:14550"
    setpoint_rate_hz: float = 10.0
    arm: bool = False
    engage: str = "wait"
    log_dir: str = "logs"
    # MAVLink 2 signing (companion.signing): the key file (resolved against the mission file), the key it
    # holds, and whether unsigned input is dropped (by default whenever there is a key).
    signing_key_file: str | None = None
    signing_key: bytes | None = field(default=None, repr=False)
    require_signing: bool = False
    steering: str = "auto"  # auto: read from the autopilot's parameters
    width_m: float = 0.6
    turn_radius_m: float = 1.5  # Ackermann: the tightest turn the rover makes


@dataclass(frozen=True)
class ObstacleSpec:
    trigger_distance_m: float = 2.0
    clear_distance_m: float = 4.0
    sector_deg: float = 60.0
    stale_s: float = 1.0
    clearance_m: float = 0.5  # the body keeps at least this far from every return seen
    boxed_in_s: float = 60.0  # the escalation ladder's total time before the rover holds
    memory_s: float = 30.0  # how long a return is remembered
    given: bool = False  # the mission has an [obstacles] section: the rover must not patrol blind


SIM_FRAMES = ("ackermann", "skid")


@dataclass(frozen=True)
class SimSpec:
    """The simulated world: where the mock boots, how it steers, obstacles in ENU about the mission origin."""

    home: GeoPoint
    polygons_enu: tuple[tuple[tuple[float, float], ...], ...] = ()
    circles_enu: tuple[tuple[float, float, float], ...] = ()
    frame: str = "ackermann"  # ArduPilot's SITL rover and most RC-car rovers steer like a car
    sensors: str | None = None  # the mock's range-sensor layout; None = the personality's usual one


@dataclass(frozen=True)
class Mission:
    path: str
    name: str
    speed_m_s: float
    visit_radius_m: float
    seed: int | None
    origin: GeoPoint
    pois: tuple[Poi, ...]
    schedule: ScheduleSpec
    chaos: ChaosSpec
    fence: Fence | None
    vehicle: VehicleSpec
    obstacles: ObstacleSpec
    sim: SimSpec | None

    @property
    def frame(self) -> LocalFrame:
        return LocalFrame(self.origin)

    def poi(self, name: str) -> Poi:
        return next(p for p in self.pois if p.name == name)


class _Table:
    """A TOML table being read: remembers its dotted key and which keys were taken, to reject the rest."""

    def __init__(self, path: str, key: str, data: Any):
        self.path = path
        self.key = key
        if not isinstance(data, dict):
            raise MissionError(path, key, f"must be a table, got {_type_name(data)}")
        self.data = data
        self.known: set[str] = set()  # every key this table's reader asked about

    def sub(self, name: str) -> str:
        return f"{self.key}.{name}" if self.key else name

    def error(self, name: str, rule: str) -> MissionError:
        return MissionError(self.path, self.sub(name), rule)

    def has(self, name: str) -> bool:
        self.known.add(name)
        return name in self.data

    def raw(self, name: str, default: Any = ...) -> Any:
        self.known.add(name)
        if name not in self.data:
            if default is ...:
                raise self.error(name, "is required")
            return default
        return self.data[name]

    def number(self, name: str, default: Any = ..., *, gt: float | None = None, ge: float | None = None,
               le: float | None = None) -> float:
        value = self.raw(name, default)
        if value is default and default is not ...:
            return value
        return _check_number(self, name, value, gt=gt, ge=ge, le=le)

    def string(self, name: str, default: Any = ..., choices: tuple[str, ...] | None = None) -> str:
        value = self.raw(name, default)
        if value is default and default is not ...:
            return value
        if not isinstance(value, str) or not value:
            raise self.error(name, f"must be a non-empty string, got {_type_name(value)}")
        if choices and value not in choices:
            raise self.error(name, f"must be one of {', '.join(choices)}, got {value!r}")
        return value

    def boolean(self, name: str, default: Any = ...) -> bool:
        value = self.raw(name, default)
        if not isinstance(value, bool):
            raise self.error(name, f"must be true or false, got {_type_name(value)}")
        return value

    def table(self, name: str) -> "_Table":
        return _Table(self.path, self.sub(name), self.raw(name))

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.known)
        if unknown:
            allowed = ", ".join(sorted(self.known))
            if self.key:
                raise self.error(unknown[0], f"unknown key in [{self.key}] (allowed: {allowed})")
            raise self.error(unknown[0], f"unknown section [{unknown[0]}] (allowed: {allowed})")


def _type_name(value: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "an array",
            dict: "a table"}.get(type(value), type(value).__name__)


def _check_number(t: _Table, name: str, value: Any, *, gt=None, ge=None, le=None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise t.error(name, f"must be a number, got {_type_name(value)}")
    if gt is not None and not value > gt:
        raise t.error(name, f"must be > {gt:g}, got {value:g}")
    if ge is not None and not value >= ge:
        raise t.error(name, f"must be >= {ge:g}, got {value:g}")
    if le is not None and not value <= le:
        raise t.error(name, f"must be <= {le:g}, got {value:g}")
    return float(value)


def _range_pair(t: _Table, name: str, default: tuple[float, float]) -> tuple[float, float]:
    value = t.raw(name, default)
    if value is default:
        return default
    if not isinstance(value, list) or len(value) != 2:
        raise t.error(name, "must be an array [low, high] of two numbers")
    low, high = (_check_number(t, name, v, gt=0.0) for v in value)
    if low > high:
        raise t.error(name, f"low {low:g} must not exceed high {high:g}")
    return low, high


def _latlon(t: _Table, lat_key: str, lon_key: str) -> tuple[float, float]:
    lat = t.number(lat_key, ge=-90.0, le=90.0)
    lon = t.number(lon_key, ge=-180.0, le=180.0)
    return lat, lon


def _geo_point(t: _Table, default_alt_m: float = 0.0) -> GeoPoint:
    lat, lon = _latlon(t, "lat", "lon")
    alt = t.number("alt_m", default_alt_m)
    t.finish()
    return GeoPoint(lat, lon, alt)


def _read_points(t: _Table, name: str, frame: LocalFrame) -> tuple[tuple[float, float], ...]:
    """A polygon given as [[lat, lon], ...] (`name`) or as [[east_m, north_m], ...] (`name`_enu)."""
    enu_name = f"{name}_enu"
    if t.has(name) and t.has(enu_name):
        raise t.error(name, f"give either {name} or {enu_name}, not both")
    key = enu_name if t.has(enu_name) else name
    raw = t.raw(key)
    if not isinstance(raw, list) or len(raw) < 3:
        raise t.error(key, "must be an array of at least 3 [a, b] pairs")
    points = []
    for i, pair in enumerate(raw):
        if not isinstance(pair, list) or len(pair) != 2:
            raise t.error(f"{key}[{i}]", "must be a pair of two numbers")
        if key == enu_name:
            points.append(tuple(_check_number(t, f"{key}[{i}]", v) for v in pair))
        else:
            lat = _check_number(t, f"{key}[{i}]", pair[0], ge=-90.0, le=90.0)
            lon = _check_number(t, f"{key}[{i}]", pair[1], ge=-180.0, le=180.0)
            east, north, _ = frame.to_enu(lat, lon)
            points.append((float(east), float(north)))
    if not shapely.Polygon(points).is_valid:
        raise t.error(key, "must be a simple polygon (its edges cross or touch)")
    return tuple(points)


def _read_pois(doc: _Table, section: str, synthetic: bool) -> list[dict[str, Any]]:
    entries = doc.raw(section, [])
    if not isinstance(entries, list):
        raise doc.error(section, f"must be an array of tables ([[{section}]]), got {_type_name(entries)}")
    out = []
    for i, entry in enumerate(entries):
        t = _Table(doc.path, f"{section}[{i}]", entry)
        name = t.string("name")
        has_geo = t.has("lat") or t.has("lon")
        has_enu = t.has("east_m") or t.has("north_m")
        if has_geo == has_enu:
            raise t.error("lat", f"POI {name!r} needs either lat and lon, or east_m and north_m")
        if has_geo:
            lat, lon = _latlon(t, "lat", "lon")
            out.append({"name": name, "lat": lat, "lon": lon, "synthetic": synthetic, "key": t.key})
        else:
            out.append({"name": name, "east_m": t.number("east_m"), "north_m": t.number("north_m"),
                        "synthetic": synthetic, "key": t.key})
        t.finish()
    return out


def load_mission(path: str | Path) -> Mission:
    """Read and validate a mission file; raises MissionError with a one-line reason."""
    path_s = str(path)
    return parse_mission(_read_toml(path_s), path_s)


def _read_toml(path: str) -> dict[str, Any]:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as exc:
        raise MissionError(path, None, f"cannot read the file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise MissionError(path, None, "not a TOML mission file (not UTF-8 text)") from None
    except tomllib.TOMLDecodeError as exc:
        raise MissionError(path, None, f"not valid TOML ({exc})") from None


def parse_mission(data: dict[str, Any], path: str = "<mission>") -> Mission:
    doc = _Table(path, "", data)

    m = doc.table("mission")
    name = m.string("name")
    speed_m_s = m.number("speed_m_s", gt=0.0)
    visit_radius_m = m.number("visit_radius_m", 2.0, gt=0.0)
    seed = m.raw("seed", None)
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise m.error("seed", f"must be a non-negative integer, got {_type_name(seed)}")

    raw_pois = _read_pois(doc, "poi", synthetic=False) + _read_pois(doc, "synthetic", synthetic=True)
    if not any(not p["synthetic"] for p in raw_pois):
        raise doc.error("poi", "at least one real POI ([[poi]]) is required")
    seen: set[str] = set()
    for p in raw_pois:
        if p["name"] in seen:
            raise MissionError(path, f"{p['key']}.name", f"duplicate POI name {p['name']!r}")
        seen.add(p["name"])

    if m.has("origin"):
        origin = _geo_point(m.table("origin"))
    else:
        first = next((p for p in raw_pois if "lat" in p), None)
        if first is None:
            raise m.error("origin", "is required when no POI is given by lat/lon")
        origin = GeoPoint(first["lat"], first["lon"], 0.0)
    m.finish()
    frame = LocalFrame(origin)

    pois = []
    for p in raw_pois:
        if "lat" in p:
            east, north, _ = frame.to_enu(p["lat"], p["lon"])
            lat, lon = p["lat"], p["lon"]
        else:
            east, north = p["east_m"], p["north_m"]
            lat, lon, _ = frame.to_geodetic(east, north)
        pois.append(Poi(p["name"], float(east), float(north), float(lat), float(lon), p["synthetic"]))

    schedule = _read_schedule(doc, pois)
    chaos = _read_chaos(doc)
    fence = _read_fence(doc, frame, pois)
    vehicle = _read_vehicle(doc)
    obstacles = _read_obstacles(doc)
    sim = _read_sim(doc, origin)
    doc.finish()

    mission = Mission(path, name, speed_m_s, visit_radius_m, seed, origin, tuple(pois), schedule, chaos,
                      fence, vehicle, obstacles, sim)
    _check_cells(mission)
    return mission


def _read_schedule(doc: _Table, pois: list[Poi]) -> ScheduleSpec:
    if not doc.has("schedule"):
        return ScheduleSpec()
    t = doc.table("schedule")
    kind = t.string("kind", "ring", SCHEDULE_KINDS)
    cells: list[tuple[str, str]] = []
    if kind == "custom":
        raw = t.raw("cells")
        if not isinstance(raw, list) or not raw:
            raise t.error("cells", "must be a non-empty array of [A, B] POI-name pairs")
        names = {p.name for p in pois}
        for i, pair in enumerate(raw):
            key = f"cells[{i}]"
            if not isinstance(pair, list) or len(pair) != 2 or not all(isinstance(n, str) for n in pair):
                raise t.error(key, "must be a pair of two POI names")
            for n in pair:
                if n not in names:
                    raise t.error(key, f"unknown POI {n!r}")
            if pair[0] == pair[1]:
                raise t.error(key, f"a cell needs two different POIs, got {pair[0]!r} twice")
            cells.append((pair[0], pair[1]))
        used = {n for pair in cells for n in pair}
        missing = [p.name for p in pois if p.name not in used]
        if missing:
            raise t.error("cells", f"POI {missing[0]!r} is in no cell (condition 2.4: every POI in some cell)")
    elif t.has("cells"):
        raise t.error("cells", f"only allowed with kind = \"custom\", not {kind!r}")
    cell_time = t.raw("cell_time_s", "auto")
    if isinstance(cell_time, str) and cell_time != "auto":
        raise t.error("cell_time_s", f"must be \"auto\" or a number of seconds, got {cell_time!r}")
    cell_time_s = None if cell_time == "auto" else _check_number(t, "cell_time_s", cell_time, gt=0.0)
    synthetic_distance_m = _range_pair(t, "synthetic_distance_m", ScheduleSpec.synthetic_distance_m)
    cell_end = t.string("cell_end", ScheduleSpec.cell_end, CELL_ENDS)
    visits_per_cell = t.raw("visits_per_cell", ScheduleSpec.visits_per_cell)
    if isinstance(visits_per_cell, bool) or not isinstance(visits_per_cell, int) or visits_per_cell < 1:
        raise t.error("visits_per_cell", f"must be an integer >= 1, got {visits_per_cell!r}")
    if t.has("visits_per_cell") and cell_end != "visits":
        raise t.error("visits_per_cell", f"only used with cell_end = \"visits\", not {cell_end!r}")
    t.finish()
    return ScheduleSpec(kind, tuple(cells), cell_time_s, synthetic_distance_m, cell_end, visits_per_cell)


def _read_chaos(doc: _Table) -> ChaosSpec:
    if not doc.has("chaos"):
        return ChaosSpec()
    t = doc.table("chaos")
    order = t.raw("order", list(SYSTEMS))
    if not isinstance(order, list) or not order or not all(s in SYSTEMS for s in order):
        raise t.error("order", f"must be a non-empty array of {' / '.join(SYSTEMS)}, got {order!r}")
    segment_time_s = _range_pair(t, "segment_time_s", ChaosSpec.segment_time_s)
    lorenz = LorenzParams()
    if t.has("lorenz"):
        lt = t.table("lorenz")
        lorenz = LorenzParams(lt.number("sigma", 10.0, gt=0.0), lt.number("r", 28.0, gt=1.0),
                              lt.number("b", 8.0 / 3.0, gt=0.0))
        lt.finish()
    chen = ChenParams()
    if t.has("chen"):
        ct = t.table("chen")
        chen = ChenParams(ct.number("a", 35.0, gt=0.0), ct.number("b", 3.0, gt=0.0), ct.number("c", 28.0))
        if not 2 * chen.c - chen.a > 0:
            raise ct.error("c", f"Chen needs 2c - a > 0 for its twin equilibria, got 2*{chen.c:g} - {chen.a:g}")
        ct.finish()
    spec = ChaosSpec(tuple(order), segment_time_s, lorenz, chen,
                     t.number("lateral_scale", 1.0, gt=0.0),
                     t.number("equilibrium_jump", 0.001, gt=0.0),
                     t.number("periodic_tolerance_m", ChaosSpec.periodic_tolerance_m, gt=0.0))
    t.finish()
    return spec


def _read_fence(doc: _Table, frame: LocalFrame, pois: list[Poi]) -> Fence | None:
    if not doc.has("fence"):
        return None
    t = doc.table("fence")
    polygon = _read_points(t, "polygon", frame)
    key = "polygon_enu" if t.has("polygon_enu") else "polygon"
    margin_m = t.number("margin_m", 1.0, ge=0.0)
    t.finish()
    pieces = shrink(polygon, margin_m)
    if not pieces:
        raise t.error("margin_m", f"the fence shrunk by {margin_m:g} m leaves no room")
    for p in pois:
        if not any(piece.contains(shapely.Point(p.east_m, p.north_m)) for piece in pieces):
            raise t.error(key, f"POI {p.name!r} lies outside the fence shrunk by margin_m = {margin_m:g}")
    if len(pieces) > 1:
        # A passage narrower than twice the margin: the rover could never get from one piece to another.
        first = next(i for i, piece in enumerate(pieces) if piece.contains(shapely.Point(pois[0].east_m,
                                                                                          pois[0].north_m)))
        cut_off = [p.name for p in pois if not pieces[first].contains(shapely.Point(p.east_m, p.north_m))]
        what = (f"POI {cut_off[0]!r} is cut off from {pois[0].name!r}" if cut_off
                else f"{len(pieces) - 1} part(s) of the fence are cut off from the POIs")
        raise t.error("margin_m", f"the fence shrunk by {margin_m:g} m falls into {len(pieces)} pieces (a passage "
                                  f"narrower than {2 * margin_m:g} m): {what}")
    return Fence(polygon, margin_m)


def _read_vehicle(doc: _Table) -> VehicleSpec:
    if not doc.has("vehicle"):
        return VehicleSpec()
    t = doc.table("vehicle")
    spec = VehicleSpec(
        autopilot=t.string("autopilot", VehicleSpec.autopilot, AUTOPILOTS),
        connect=t.string("connect", VehicleSpec.connect),
        setpoint_rate_hz=t.number("setpoint_rate_hz", VehicleSpec.setpoint_rate_hz, gt=2.0, le=50.0),
        arm=t.boolean("arm", VehicleSpec.arm),
        engage=t.string("engage", VehicleSpec.engage, ENGAGE_MODES),
        log_dir=t.string("log_dir", VehicleSpec.log_dir),
        **_read_signing(t),
        steering=t.string("steering", VehicleSpec.steering, STEERINGS),
        width_m=t.number("width_m", VehicleSpec.width_m, gt=0.0),
        turn_radius_m=t.number("turn_radius_m", VehicleSpec.turn_radius_m, gt=0.0),
    )
    t.finish()
    return spec


def _read_signing(t: _Table) -> dict[str, Any]:
    key_file = t.string("signing_key_file", None)
    if key_file is None:
        if t.boolean("require_signing", False):
            raise t.error("require_signing", "needs vehicle.signing_key_file")
        return {}
    if t.data.get("autopilot") == "px4":
        raise t.error("signing_key_file", PX4_CANNOT_SIGN)
    # A relative key path is relative to the mission file, wherever the daemon is started from.
    path = Path(t.path).parent / key_file
    try:
        key = load_key(path)
    except SigningKeyError as exc:
        raise t.error("signing_key_file", str(exc)) from None
    return {"signing_key_file": str(path), "signing_key": key, "require_signing": t.boolean("require_signing", True)}


def _read_obstacles(doc: _Table) -> ObstacleSpec:
    if not doc.has("obstacles"):
        return ObstacleSpec()
    t = doc.table("obstacles")
    trigger = t.number("trigger_distance_m", ObstacleSpec.trigger_distance_m, gt=0.0)
    clear = t.number("clear_distance_m", ObstacleSpec.clear_distance_m, gt=0.0)
    if clear <= trigger:
        raise t.error("clear_distance_m", f"must exceed trigger_distance_m ({trigger:g}), got {clear:g}")
    spec = ObstacleSpec(trigger, clear, t.number("sector_deg", ObstacleSpec.sector_deg, gt=0.0, le=180.0),
                        t.number("stale_s", ObstacleSpec.stale_s, gt=0.0),
                        t.number("clearance_m", ObstacleSpec.clearance_m, ge=0.0),
                        t.number("boxed_in_s", ObstacleSpec.boxed_in_s, gt=0.0),
                        t.number("memory_s", ObstacleSpec.memory_s, gt=0.0), given=True)
    t.finish()
    return spec


def _read_sim(doc: _Table, origin: GeoPoint) -> SimSpec | None:
    if not doc.has("sim"):
        return None
    return _read_sim_table(doc.table("sim"), origin)


def _read_sim_table(t: _Table, origin: GeoPoint) -> SimSpec:
    home = _geo_point(t.table("home"), origin.alt_m) if t.has("home") else origin
    frame = t.string("frame", SimSpec.frame, choices=SIM_FRAMES)
    polygons, circles = [], []
    raw = t.raw("obstacles", [])
    if not isinstance(raw, list):
        raise t.error("obstacles", "must be an array of { polygon_enu = [...] } or { circle_enu = [e, n, r] }")
    for i, entry in enumerate(raw):
        o = _Table(t.path, t.sub(f"obstacles[{i}]"), entry)
        if o.has("circle_enu"):
            c = o.raw("circle_enu")
            if not isinstance(c, list) or len(c) != 3:
                raise o.error("circle_enu", "must be [east_m, north_m, radius_m]")
            e, n = (_check_number(o, "circle_enu", v) for v in c[:2])
            circles.append((e, n, _check_number(o, "circle_enu", c[2], gt=0.0)))
        elif o.has("polygon_enu"):
            polygons.append(_read_points(o, "polygon", LocalFrame(origin)))
        else:
            raise o.error("polygon_enu", "each obstacle needs polygon_enu or circle_enu")
        o.finish()
    sensors = t.string("sensors", None, SENSOR_LAYOUTS)
    t.finish()
    return SimSpec(home, tuple(polygons), tuple(circles), frame, sensors)


def load_sim_world(path: str | Path, default_home: GeoPoint) -> tuple[SimSpec, GeoPoint]:
    """The world of a mission file (its [sim] section), or of a file holding only a [sim] table or the same
    keys at top level, and the origin its obstacles are ENU about: the mission's, or a bare world's own home
    (default_home without one). Raises MissionError naming the file and the key."""
    path_s = str(path)
    data = _read_toml(path_s)
    if "mission" in data:
        mission = parse_mission(data, path_s)
        if mission.sim is None:
            raise MissionError(path_s, "sim", "the mission has no [sim] section")
        return mission.sim, mission.origin
    t = _Table(path_s, "sim", data.get("sim", data))
    origin = _geo_point(_Table(path_s, t.sub("home"), t.data["home"])) if "home" in t.data else default_home
    return _read_sim_table(t, origin), origin


def _check_cells(mission: Mission) -> None:
    """Cell-time rule of eq. (2.8), checked against the cells the schedule will really use, and room in the
    fence for the synthetic partner of a lone POI."""
    if needs_auto_synthetic(mission) and mission.fence:
        poi = shapely.Point(mission.pois[0].east_m, mission.pois[0].north_m)
        low, high = mission.schedule.synthetic_distance_m
        ring = poi.buffer(high).difference(poi.buffer(low))
        if ring.intersection(mission.fence.inner).area < 1e-6:
            raise MissionError(mission.path, "schedule.synthetic_distance_m",
                               f"no point {low:g}-{high:g} m from {mission.pois[0].name!r} lies inside the fence "
                               f"shrunk by its margin")
    if mission.schedule.cell_time_s is None:
        return
    for a, b in build_cells(mission):
        bound = min_cell_time_s(a, b, mission.speed_m_s)
        if mission.schedule.cell_time_s <= bound:
            dist = math.hypot(b.east_m - a.east_m, b.north_m - a.north_m)
            raise MissionError(
                mission.path, "schedule.cell_time_s",
                f"{mission.schedule.cell_time_s:g} s is not above the bound of eq. (2.8) for cell "
                f"{a.name}-{b.name}: 15 x {dist:.2f} m / {mission.speed_m_s:g} m/s = {bound:.1f} s")


def with_schedule(mission: Mission, **changes: Any) -> Mission:
    """The mission with other schedule settings (kind, cell_end...), checked as a loaded one would be."""
    changed = dataclasses.replace(mission, schedule=dataclasses.replace(mission.schedule, **changes))
    _check_cells(changed)
    return changed
