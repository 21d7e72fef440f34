"""Mission files (TOML): loading and validation into frozen dataclasses.

Every rule a user can break is checked here, once, and reported as `MissionError(path, key, rule)`; the
rest of the program trusts a `Mission`. Each key is read through its declaration in
companion.mission_format (type, default, bounds: the same declarations the JSON Schema is made from); the
rules between keys are the code below. Unknown sections and keys are errors, so a typo never silently
falls back to a default. The dataclass defaults are the declared ones.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import shapely

from companion import mission_format as fmt
from companion.cells import Poi, build_cells, min_cell_time_s, needs_auto_synthetic
from companion.errors import MissionError
from companion.mission_format import type_name
from companion.signing_key import PX4_CANNOT_SIGN, SigningKeyError, load_key
from companion.watchfulness import Watchfulness
from geo.enu import GeoPoint, LocalFrame
from geo.fence import Fence, KeepOut, shrink, shrink_area


@dataclass(frozen=True)
class LorenzParams:
    sigma: float = fmt.LORENZ.default_of("sigma")
    r: float = fmt.LORENZ.default_of("r")
    b: float = fmt.LORENZ.default_of("b")


@dataclass(frozen=True)
class ChenParams:
    a: float = fmt.CHEN.default_of("a")
    b: float = fmt.CHEN.default_of("b")
    c: float = fmt.CHEN.default_of("c")


@dataclass(frozen=True)
class ChaosSpec:
    order: tuple[str, ...] = fmt.CHAOS.default_of("order")
    segment_time_s: tuple[float, float] = fmt.CHAOS.default_of("segment_time_s")
    lorenz: LorenzParams = LorenzParams()
    chen: ChenParams = ChenParams()
    lateral_scale: float = fmt.CHAOS.default_of("lateral_scale")
    equilibrium_jump: float = fmt.CHAOS.default_of("equilibrium_jump")
    periodic_tolerance_m: float = fmt.CHAOS.default_of("periodic_tolerance_m")


@dataclass(frozen=True)
class ScheduleSpec:
    kind: str = fmt.SCHEDULE.default_of("kind")
    cells: tuple[tuple[str, str], ...] = ()
    cell_time_s: float | None = None  # None = "auto"
    synthetic_distance_m: tuple[float, float] = fmt.SCHEDULE.default_of("synthetic_distance_m")
    cell_end: str = fmt.SCHEDULE.default_of("cell_end")
    visits_per_cell: int = fmt.SCHEDULE.default_of("visits_per_cell")
    watchfulness: Watchfulness | None = None  # None: not given, the schedule as cell_end says


@dataclass(frozen=True)
class VehicleSpec:
    autopilot: str = fmt.VEHICLE.default_of("autopilot")
    connect: str = fmt.VEHICLE.default_of("connect")
    setpoint_rate_hz: float = fmt.VEHICLE.default_of("setpoint_rate_hz")
    arm: bool = fmt.VEHICLE.default_of("arm")
    engage: str = fmt.VEHICLE.default_of("engage")
    log_dir: str = fmt.VEHICLE.default_of("log_dir")
    # MAVLink 2 signing (companion.signing): the key file (resolved against the mission file), the key it
    # holds, and whether unsigned input is dropped (by default whenever there is a key).
    signing_key_file: str | None = None
    signing_key: bytes | None = field(default=None, repr=False)
    require_signing: bool = False
    steering: str = fmt.VEHICLE.default_of("steering")
    width_m: float = fmt.VEHICLE.default_of("width_m")
    turn_radius_m: float = fmt.VEHICLE.default_of("turn_radius_m")
    system_id: int | None = None  # None: the first ground rover heard is the autopilot


@dataclass(frozen=True)
class FleetSpec:
    """The rovers patrolling this mission together (docs/fleet.md): every member's autopilot system id."""

    system_ids: tuple[int, ...]
    separation_m: float = fmt.FLEET.default_of("separation_m")
    silence_s: float = fmt.FLEET.default_of("silence_s")


@dataclass(frozen=True)
class ObstacleSpec:
    trigger_distance_m: float = fmt.OBSTACLES.default_of("trigger_distance_m")
    clear_distance_m: float = fmt.OBSTACLES.default_of("clear_distance_m")
    sector_deg: float = fmt.OBSTACLES.default_of("sector_deg")
    stale_s: float = fmt.OBSTACLES.default_of("stale_s")
    clearance_m: float = fmt.OBSTACLES.default_of("clearance_m")
    boxed_in_s: float = fmt.OBSTACLES.default_of("boxed_in_s")
    memory_s: float = fmt.OBSTACLES.default_of("memory_s")
    learn: bool = fmt.OBSTACLES.default_of("learn")
    given: bool = False  # the mission has an [obstacles] section: the rover must not patrol blind


@dataclass(frozen=True)
class SimSpec:
    """The simulated world: where the mock boots, how it steers, obstacles in ENU about the mission origin."""

    home: GeoPoint
    polygons_enu: tuple[tuple[tuple[float, float], ...], ...] = ()
    circles_enu: tuple[tuple[float, float, float], ...] = ()
    frame: str = fmt.SIM.default_of("frame")
    sensors: str | None = None  # the mock's range-sensor layout; None = the personality's usual one
    # The kind of each obstacle in the order of the [sim] obstacles list, "polygon" or "circle": the k-th
    # "polygon" is polygons_enu[k], the k-th "circle" circles_enu[k]. Empty: the polygons, then the circles.
    kinds: tuple[str, ...] = ()

    def obstacles(self) -> list[tuple[str, tuple]]:
        """(kind, shape) of every obstacle in the order of the [sim] list, so that its index there names it: the
        polygon's vertices, or the circle's (east_m, north_m, radius_m)."""
        kinds = self.kinds or ("polygon",) * len(self.polygons_enu) + ("circle",) * len(self.circles_enu)
        shapes = {"polygon": iter(self.polygons_enu), "circle": iter(self.circles_enu)}
        return [(kind, next(shapes[kind])) for kind in kinds]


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
    fence: Fence | None  # the fence less the keep-outs; with keep-outs alone, the plane less them
    vehicle: VehicleSpec
    obstacles: ObstacleSpec
    sim: SimSpec | None
    fleet: FleetSpec | None = None  # None: the rover patrols alone, as it always did

    @property
    def frame(self) -> LocalFrame:
        return LocalFrame(self.origin)

    def poi(self, name: str) -> Poi:
        return next(p for p in self.pois if p.name == name)


class _Table:
    """A TOML table read against its declaration (companion.mission_format): a key the declaration lacks is
    refused at once, and every value is checked by its key's declaration."""

    def __init__(self, path: str, key: str, data: Any, spec: fmt.Table):
        self.path = path
        self.key = key
        if not isinstance(data, dict):
            raise MissionError(path, key, f"must be a table, got {type_name(data)}")
        self.data = data
        self.spec = spec
        unknown = sorted(set(data) - set(spec.names))
        if unknown:
            allowed = ", ".join(sorted(spec.names))
            if key:
                raise self.error(unknown[0], f"unknown key in [{key}] (allowed: {allowed})")
            raise self.error(unknown[0], f"unknown section [{unknown[0]}] (allowed: {allowed})")

    def sub(self, name: str) -> str:
        return f"{self.key}.{name}" if self.key else name

    def error(self, name: str, rule: str) -> MissionError:
        return MissionError(self.path, self.sub(name), rule)

    def has(self, name: str) -> bool:
        return name in self.data

    def get(self, name: str) -> Any:
        """The key's checked value; its default when absent (None: not given)."""
        spec = self.spec.key(name)
        if name not in self.data and spec.required:
            raise self.error(name, "is required")
        value = self.data.get(name, spec.default)
        return None if value is None else spec.check(value, self.error)

    def require(self, name: str) -> Any:
        """The key's checked value, where the rules around it make it required."""
        if name not in self.data:
            raise self.error(name, "is required")
        return self.get(name)

    def table(self, name: str) -> _Table:
        """A sub-table; an absent one reads as empty, so its keys read as their defaults."""
        spec = self.spec.key(name)
        if name not in self.data and spec.required:
            raise self.error(name, "is required")
        return _Table(self.path, self.sub(name), self.data.get(name, {}), spec)

    def tables(self, name: str) -> list[_Table]:
        spec = self.spec.key(name)
        entries = self.data.get(name, [])
        if not isinstance(entries, list):
            raise self.error(name, f"must be an array of {spec.what}, got {type_name(entries)}")
        if len(entries) < spec.min_items:
            raise self.error(name, spec.too_few_rule)
        return [_Table(self.path, f"{self.sub(name)}[{i}]", entry, spec.table) for i, entry in enumerate(entries)]

    def alternative(self) -> tuple[str, ...]:
        """The one group of the declaration's alternatives that is given."""
        given = [group for group in self.spec.alternatives if any(k in self.data for k in group)]
        if len(given) != 1:
            raise self.error(self.spec.alternatives[0][0], self.spec.alternatives_rule)
        return given[0]


def _geo_point(t: _Table, default_alt_m: float) -> GeoPoint:
    alt_m = t.get("alt_m")
    return GeoPoint(t.get("lat"), t.get("lon"), default_alt_m if alt_m is None else alt_m)


def _read_points(t: _Table, key: str, frame: LocalFrame) -> tuple[tuple[float, float], ...]:
    """A polygon given as [[lat, lon], ...] (`polygon`) or as [[east_m, north_m], ...] (`polygon_enu`)."""
    points = t.require(key)
    if key == "polygon":
        points = tuple((float(east), float(north)) for east, north, _ in (frame.to_enu(*p) for p in points))
    if not shapely.Polygon(points).is_valid:
        raise t.error(key, "must be a simple polygon (its edges cross or touch)")
    return points


def _read_pois(doc: _Table, section: str, synthetic: bool) -> list[dict[str, Any]]:
    out = []
    for t in doc.tables(section):
        name = t.get("name")
        if t.alternative() == ("lat", "lon"):
            out.append({"name": name, "lat": t.require("lat"), "lon": t.require("lon"), "synthetic": synthetic,
                        "key": t.key})
        else:
            out.append({"name": name, "east_m": t.require("east_m"), "north_m": t.require("north_m"),
                        "synthetic": synthetic, "key": t.key})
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


AUTOPILOT_SOURCED = ("poi", "fence")  # what a mission with source = "autopilot" takes from the autopilot


def parse_mission(data: dict[str, Any], path: str = "<mission>") -> Mission:
    doc = _Table(path, "", data, fmt.MISSION_FILE)

    m = doc.table("mission")
    if m.get("source") == "autopilot":
        raise m.error("source", "is \"autopilot\": only `run` reads this mission (it downloads the POIs and the "
                                "fence); the mission.toml it writes in its run directory is an ordinary one")
    name = m.get("name")
    speed_m_s = m.get("speed_m_s")
    visit_radius_m = m.get("visit_radius_m")
    seed = m.get("seed")

    raw_pois = _read_pois(doc, "poi", synthetic=False) + _read_pois(doc, "synthetic", synthetic=True)
    seen: set[str] = set()
    for p in raw_pois:
        if p["name"] in seen:
            raise MissionError(path, f"{p['key']}.name", f"duplicate POI name {p['name']!r}")
        seen.add(p["name"])

    if m.has("origin"):
        origin = _geo_point(m.table("origin"), 0.0)
    else:
        first = next((p for p in raw_pois if "lat" in p), None)
        if first is None:
            raise m.error("origin", "is required when no POI is given by lat/lon")
        origin = GeoPoint(first["lat"], first["lon"], 0.0)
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

    schedule = _read_schedule(doc.table("schedule"), pois)
    chaos = _read_chaos(doc.table("chaos"))
    fence = _read_fence(doc.table("fence"), frame, pois) if doc.has("fence") else None
    keep_outs = _read_keep_outs(doc, frame, pois, fence.margin_m if fence else fmt.FENCE.default_of("margin_m"))
    if keep_outs:
        fence = _cut_by_keep_outs(doc, fence, keep_outs, pois)
    vehicle = _read_vehicle(doc.table("vehicle"))
    obstacles = _read_obstacles(doc.table("obstacles"), given=doc.has("obstacles"))
    sim = _read_sim_table(doc.table("sim"), origin) if doc.has("sim") else None
    fleet = _read_fleet(doc.table("fleet"), vehicle, fence) if doc.has("fleet") else None

    mission = Mission(path, name, speed_m_s, visit_radius_m, seed, origin, tuple(pois), schedule, chaos,
                      fence, vehicle, obstacles, sim, fleet)
    _check_cells(mission)
    return mission


def read_template(path: str | Path) -> tuple[dict[str, Any], VehicleSpec] | None:
    """A mission file whose POIs and fence come from the autopilot ([mission] source = "autopilot"): its data
    and its [vehicle] settings, the rest checked once the download has filled it in. None for an ordinary
    mission file. Raises MissionError for what is wrong already."""
    path_s = str(path)
    data = _read_toml(path_s)
    doc = _Table(path_s, "", data, fmt.MISSION_FILE)
    if doc.table("mission").get("source") != "autopilot":
        return None
    for section in AUTOPILOT_SOURCED:
        if doc.has(section):
            raise doc.error(section, "comes from the autopilot with source = \"autopilot\": leave it out of the file")
    return data, _read_vehicle(doc.table("vehicle"))


def _read_schedule(t: _Table, pois: list[Poi]) -> ScheduleSpec:
    kind = t.get("kind")
    cells: tuple[tuple[str, str], ...] = ()
    if kind == "custom":
        cells = t.require("cells")
        names = {p.name for p in pois}
        for i, pair in enumerate(cells):
            key = f"cells[{i}]"
            for n in pair:
                if n not in names:
                    raise t.error(key, f"unknown POI {n!r}")
            if pair[0] == pair[1]:
                raise t.error(key, f"a cell needs two different POIs, got {pair[0]!r} twice")
        used = {n for pair in cells for n in pair}
        missing = [p.name for p in pois if p.name not in used]
        if missing:
            raise t.error("cells", f"POI {missing[0]!r} is in no cell (condition 2.4: every POI in some cell)")
    elif t.has("cells"):
        raise t.error("cells", f"only allowed with kind = \"custom\", not {kind!r}")
    cell_time_s = t.get("cell_time_s")
    synthetic_distance_m = t.get("synthetic_distance_m")
    cell_end = t.get("cell_end")
    visits_per_cell = t.get("visits_per_cell")
    if t.has("visits_per_cell") and cell_end != "visits":
        raise t.error("visits_per_cell", f"only used with cell_end = \"visits\", not {cell_end!r}")
    level = t.get("watchfulness")
    if level is not None and kind != "maxent":
        raise t.error("watchfulness", f"only used with kind = \"maxent\", not {kind!r}")
    if level is not None and cell_end != "time":
        raise t.error("watchfulness", f"decides when a cell ends: cell_end must be \"time\", not {cell_end!r}")
    return ScheduleSpec(kind, cells, cell_time_s, synthetic_distance_m, cell_end, visits_per_cell,
                        None if level is None else Watchfulness(level))


def _read_chaos(t: _Table) -> ChaosSpec:
    order = t.get("order")
    segment_time_s = t.get("segment_time_s")
    lt = t.table("lorenz")
    lorenz = LorenzParams(lt.get("sigma"), lt.get("r"), lt.get("b"))
    ct = t.table("chen")
    chen = ChenParams(ct.get("a"), ct.get("b"), ct.get("c"))
    if not 2 * chen.c - chen.a > 0:
        raise ct.error("c", f"Chen needs 2c - a > 0 for its twin equilibria, got 2*{chen.c:g} - {chen.a:g}")
    return ChaosSpec(order, segment_time_s, lorenz, chen, t.get("lateral_scale"), t.get("equilibrium_jump"),
                     t.get("periodic_tolerance_m"))


def _read_fence(t: _Table, frame: LocalFrame, pois: list[Poi]) -> Fence:
    (key,) = t.alternative()
    polygon = _read_points(t, key, frame)
    margin_m = t.get("margin_m")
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


def _read_keep_outs(doc: _Table, frame: LocalFrame, pois: list[Poi], fence_margin_m: float) -> tuple[KeepOut, ...]:
    out = []
    for i, t in enumerate(doc.tables("keep_out")):
        (key,) = t.alternative()
        name = t.get("name") or f"keep_out[{i}]"
        margin_m = t.get("margin_m")
        margin_m = fence_margin_m if margin_m is None else margin_m
        if key == "circle":
            lat, lon, radius_m = t.get("circle")
            east, north, _ = frame.to_enu(lat, lon)
            zone = KeepOut(name, margin_m, circle_enu=(float(east), float(north), radius_m))
        elif key == "circle_enu":
            zone = KeepOut(name, margin_m, circle_enu=t.get("circle_enu"))
        else:
            zone = KeepOut(name, margin_m, polygon_enu=_read_points(t, key, frame))
        grown = zone.zone
        for p in pois:
            if grown.intersects(shapely.Point(p.east_m, p.north_m)):
                raise t.error(key, f"POI {p.name!r} lies inside keep-out {name!r} grown by margin_m = {margin_m:g}")
        out.append(zone)
    return tuple(out)


def _cut_by_keep_outs(doc: _Table, fence: Fence | None, keep_outs: tuple[KeepOut, ...], pois: list[Poi]) -> Fence:
    """The fence less the keep-outs; refused where they cut it into pieces (a POI cut off, or ground the
    rover could never reach), naming the first keep-out that does."""
    polygon, margin_m = (fence.polygon_enu, fence.margin_m) if fence else (None, fmt.FENCE.default_of("margin_m"))
    for n in range(1, len(keep_outs) + 1):
        pieces = shrink(polygon, margin_m, keep_outs[:n])
        if len(pieces) == 1:
            continue
        home = shapely.Point(pois[0].east_m, pois[0].north_m)
        first = next(piece for piece in pieces if piece.contains(home))
        cut_off = [p.name for p in pois if not first.contains(shapely.Point(p.east_m, p.north_m))]
        what = (f"POI {cut_off[0]!r} is cut off from {pois[0].name!r}" if cut_off
                else f"{len(pieces) - 1} part(s) of the fence are cut off from the POIs")
        zone = keep_outs[n - 1]
        raise MissionError(doc.path, f"keep_out[{n - 1}]",
                           f"keep-out {zone.name!r} grown by margin_m = {zone.margin_m:g} cuts the fence into "
                           f"{len(pieces)} pieces: {what}")
    return Fence(polygon, margin_m, keep_outs)


def _read_vehicle(t: _Table) -> VehicleSpec:
    return VehicleSpec(
        autopilot=t.get("autopilot"),
        connect=t.get("connect"),
        setpoint_rate_hz=t.get("setpoint_rate_hz"),
        arm=t.get("arm"),
        engage=t.get("engage"),
        log_dir=t.get("log_dir"),
        **_read_signing(t),
        steering=t.get("steering"),
        width_m=t.get("width_m"),
        turn_radius_m=t.get("turn_radius_m"),
        system_id=t.get("system_id"),
    )


def _read_signing(t: _Table) -> dict[str, Any]:
    key_file = t.get("signing_key_file")
    require_signing = t.get("require_signing")
    if key_file is None:
        if require_signing:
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
    return {"signing_key_file": str(path), "signing_key": key,
            "require_signing": True if require_signing is None else require_signing}


def _read_fleet(t: _Table, vehicle: VehicleSpec, fence: Fence | None) -> FleetSpec:
    ids = t.get("system_ids")
    twice = next((i for n, i in enumerate(ids) if i in ids[:n]), None)
    if twice is not None:
        raise t.error("system_ids", f"system id {twice} is listed twice: every rover needs a system id of its own")
    if vehicle.system_id is not None and vehicle.system_id not in ids:
        raise MissionError(t.path, "vehicle.system_id", f"{vehicle.system_id} is not among fleet.system_ids "
                                                        f"{list(ids)}")
    if vehicle.autopilot == "px4":
        raise MissionError(t.path, "vehicle.autopilot", "a fleet needs \"ardupilot\": mavsdk talks to one system "
                                                        "and hears no other rover")
    separation_m = t.get("separation_m")
    if fence is not None:
        problem = corridor_problem(fence, separation_m)
        if problem:
            raise t.error("separation_m", problem)
    return FleetSpec(ids, separation_m, t.get("silence_s"))


def corridor_problem(fence: Fence, separation_m: float) -> str:
    """Why two rovers separation_m apart cannot pass each other inside the fence (shrunk by its margins, less
    the keep-outs), or "": where the ground left is narrower than separation_m, two rovers meeting there could
    never get by. Like a margin that splits the fence, a separation that splits it is refused."""
    pieces = shrink_area(fence.inner, separation_m / 2)
    if not pieces:
        return (f"{separation_m:g} m is wider than any part of the fence shrunk by its margin: no two rovers "
                f"could keep it")
    if len(pieces) > 1:
        return (f"{separation_m:g} m does not fit through every passage of the fence shrunk by its margin (it "
                f"falls into {len(pieces)} pieces): two rovers meeting there could never pass")
    return ""


def _read_obstacles(t: _Table, given: bool) -> ObstacleSpec:
    trigger = t.get("trigger_distance_m")
    clear = t.get("clear_distance_m")
    if clear <= trigger:
        raise t.error("clear_distance_m", f"must exceed trigger_distance_m ({trigger:g}), got {clear:g}")
    return ObstacleSpec(trigger, clear, t.get("sector_deg"), t.get("stale_s"), t.get("clearance_m"),
                        t.get("boxed_in_s"), t.get("memory_s"), t.get("learn"), given=given)


def _read_sim_table(t: _Table, origin: GeoPoint) -> SimSpec:
    home = _geo_point(t.table("home"), origin.alt_m) if t.has("home") else origin
    frame = t.get("frame")
    polygons, circles, kinds = [], [], []
    for o in t.tables("obstacles"):
        (key,) = o.alternative()
        if key == "circle_enu":
            circles.append(o.get("circle_enu"))
            kinds.append("circle")
        else:
            polygons.append(_read_points(o, key, LocalFrame(origin)))
            kinds.append("polygon")
    sensors = t.get("sensors")
    return SimSpec(home, tuple(polygons), tuple(circles), frame, sensors, tuple(kinds))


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
    t = _Table(path_s, "sim", data.get("sim", data), fmt.SIM)
    origin = _geo_point(t.table("home"), default_home.alt_m) if t.has("home") else default_home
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


def as_simulated(mission: Mission, autopilot: str, log_dir: str | Path) -> Mission:
    """The mission as a simulation flies it: the given autopilot, engaging and arming by itself, logging
    to log_dir."""
    vehicle = dataclasses.replace(mission.vehicle, autopilot=autopilot, engage="switch", arm=True,
                                  log_dir=str(log_dir))
    return dataclasses.replace(mission, vehicle=vehicle)


def with_schedule(mission: Mission, **changes: Any) -> Mission:
    """The mission with other schedule settings (kind, cell_end...), checked as a loaded one would be."""
    changed = dataclasses.replace(mission, schedule=dataclasses.replace(mission.schedule, **changes))
    _check_cells(changed)
    return changed
