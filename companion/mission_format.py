"""The mission file's keys, declared once: name, type, default, bounds or choices, and a line for users.

companion.config reads and checks every key through these declarations, and `json_schema()` turns the same
declarations into the JSON Schema (draft-07) that editors use to check and complete mission files
(`chaos-patrol schema`). Rules between keys (POI names in cells, a fence its margin splits, cell times
against eq. 2.8, ...) are code in companion.config; the schema holds what each key says on its own, the
required keys, and the keys that exclude each other.

Light on purpose: `chaos-patrol schema` and `--help` import this without numpy, shapely or pyproj.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import KW_ONLY, dataclass
from typing import Any

# Draft-07: what taplo (and so Even Better TOML) validates with, as do VS Code and the jsonschema package.
JSON_SCHEMA_DRAFT = "http://json-schema.org/draft-07/schema#"

AUTOPILOTS = ("ardupilot", "px4")  # the families an adapter exists for (companion.adapters)
SYSTEMS = ("lorenz", "chen")
SCHEDULE_KINDS = ("chain", "ring", "random", "maxent", "custom")
CELL_ENDS = ("time", "visits")
ENGAGE_MODES = ("wait", "switch")
MISSION_SOURCES = ("file", "autopilot")  # where the POIs and the fence come from
STEERINGS = ("auto", "skid", "ackermann")
SIM_FRAMES = ("ackermann", "skid")
SENSOR_LAYOUTS = ("rangefinder", "rangefinders", "proximity", "obstacle_distance")

Fail = Callable[[str, str], Exception]  # (key, rule) -> the error to raise, the key relative to its table
# Array values are TOML's lists, or tuples in the declared defaults (which go through the same checks).


def type_name(value: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "an array",
            dict: "a table"}.get(type(value), type(value).__name__)


@dataclass(frozen=True)
class Key:
    """A key of a table. `default` is what an absent key reads as; None: absent means not given."""

    name: str
    description: str
    _: KW_ONLY
    default: Any = None
    required: bool = False

    def schema(self) -> dict[str, Any]:
        out = {"description": self.description, **self.shape()}
        if self.default is not None:
            out["default"] = list(self.default) if isinstance(self.default, tuple) else self.default
        return out

    def shape(self) -> dict[str, Any]:
        """The JSON Schema of the key's value, without description or default."""
        raise NotImplementedError(type(self).__name__)


@dataclass(frozen=True)
class Number(Key):
    _: KW_ONLY
    gt: float | None = None
    ge: float | None = None
    le: float | None = None

    def check(self, value: Any, fail: Fail) -> float:
        return self.check_at(value, self.name, fail)

    def check_at(self, value: Any, key: str, fail: Fail) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise fail(key, f"must be a number, got {type_name(value)}")
        if not math.isfinite(value):
            raise fail(key, f"must be a finite number, got {value!r}")
        if self.gt is not None and not value > self.gt:
            raise fail(key, f"must be > {self.gt:g}, got {value:g}")
        if self.ge is not None and not value >= self.ge:
            raise fail(key, f"must be >= {self.ge:g}, got {value:g}")
        if self.le is not None and not value <= self.le:
            raise fail(key, f"must be <= {self.le:g}, got {value:g}")
        return float(value)

    def shape(self) -> dict[str, Any]:
        bounds = {"exclusiveMinimum": self.gt, "minimum": self.ge, "maximum": self.le}
        return {"type": "number", **{k: v for k, v in bounds.items() if v is not None}}


@dataclass(frozen=True)
class AutoOrSeconds(Number):
    """"auto" (read as None: the program chooses) or a number of seconds within the bounds."""

    def check(self, value: Any, fail: Fail) -> float | None:
        if value == "auto":
            return None
        if isinstance(value, str):
            raise fail(self.name, f"must be \"auto\" or a number of seconds, got {value!r}")
        return super().check(value, fail)

    def shape(self) -> dict[str, Any]:
        return {"anyOf": [{"type": "string", "enum": ["auto"]}, super().shape()]}


@dataclass(frozen=True)
class Range(Number):
    """[low, high], both within the bounds, low <= high."""

    def check(self, value: Any, fail: Fail) -> tuple[float, float]:
        if not isinstance(value, (list, tuple)) or len(value) != 2:
            raise fail(self.name, "must be an array [low, high] of two numbers")
        low, high = (self.check_at(v, self.name, fail) for v in value)
        if low > high:
            raise fail(self.name, f"low {low:g} must not exceed high {high:g}")
        return low, high

    def shape(self) -> dict[str, Any]:
        return {"type": "array", "items": super().shape(), "minItems": 2, "maxItems": 2}


@dataclass(frozen=True)
class Integer(Key):
    _: KW_ONLY
    ge: int = 0
    le: int | None = None

    def check(self, value: Any, fail: Fail) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < self.ge:
            raise fail(self.name, f"must be an integer >= {self.ge}, got {value!r}")
        if self.le is not None and value > self.le:
            raise fail(self.name, f"must be an integer <= {self.le}, got {value!r}")
        return value

    def shape(self) -> dict[str, Any]:
        return {"type": "integer", "minimum": self.ge, **({"maximum": self.le} if self.le is not None else {})}


@dataclass(frozen=True)
class IntegerList(Key):
    """A non-empty array of integers within [ge, le] (whether repeats are allowed is the loader's rule)."""

    _: KW_ONLY
    ge: int
    le: int

    def check(self, value: Any, fail: Fail) -> tuple[int, ...]:
        if not isinstance(value, (list, tuple)) or not value or not all(
                isinstance(v, int) and not isinstance(v, bool) and self.ge <= v <= self.le for v in value):
            raise fail(self.name, f"must be a non-empty array of integers {self.ge}-{self.le}, got {value!r}")
        return tuple(value)

    def shape(self) -> dict[str, Any]:
        return {"type": "array", "minItems": 1, "items": {"type": "integer", "minimum": self.ge, "maximum": self.le}}


@dataclass(frozen=True)
class String(Key):
    _: KW_ONLY
    choices: tuple[str, ...] = ()

    def check(self, value: Any, fail: Fail) -> str:
        if not isinstance(value, str) or not value:
            raise fail(self.name, f"must be a non-empty string, got {type_name(value)}")
        if self.choices and value not in self.choices:
            raise fail(self.name, f"must be one of {', '.join(self.choices)}, got {value!r}")
        return value

    def shape(self) -> dict[str, Any]:
        return {"type": "string", "minLength": 1, **({"enum": list(self.choices)} if self.choices else {})}


@dataclass(frozen=True)
class Boolean(Key):
    def check(self, value: Any, fail: Fail) -> bool:
        if not isinstance(value, bool):
            raise fail(self.name, f"must be true or false, got {type_name(value)}")
        return value

    def shape(self) -> dict[str, Any]:
        return {"type": "boolean"}


@dataclass(frozen=True)
class ChoiceList(Key):
    """A non-empty array of choices, repeats allowed."""

    _: KW_ONLY
    choices: tuple[str, ...]

    def check(self, value: Any, fail: Fail) -> tuple[str, ...]:
        if not isinstance(value, (list, tuple)) or not value or not all(v in self.choices for v in value):
            raise fail(self.name, f"must be a non-empty array of {' / '.join(self.choices)}, got {value!r}")
        return tuple(value)

    def shape(self) -> dict[str, Any]:
        return {"type": "array", "minItems": 1, "items": {"type": "string", "enum": list(self.choices)}}


@dataclass(frozen=True)
class NamePairs(Key):
    """A non-empty array of [A, B] pairs of names (which names exist is the loader's rule)."""

    def check(self, value: Any, fail: Fail) -> tuple[tuple[str, str], ...]:
        if not isinstance(value, (list, tuple)) or not value:
            raise fail(self.name, "must be a non-empty array of [A, B] POI-name pairs")
        for i, pair in enumerate(value):
            if not isinstance(pair, list) or len(pair) != 2 or not all(isinstance(n, str) for n in pair):
                raise fail(f"{self.name}[{i}]", "must be a pair of two POI names")
        return tuple((a, b) for a, b in value)

    def shape(self) -> dict[str, Any]:
        return {"type": "array", "minItems": 1,
                "items": {"type": "array", "items": {"type": "string"}, "minItems": 2, "maxItems": 2}}


@dataclass(frozen=True)
class Tuple(Key):
    """A fixed-length array of numbers, each with its own bounds; `rule` says the shape when it is wrong."""

    _: KW_ONLY
    members: tuple[Number, ...]
    rule: str

    def check(self, value: Any, fail: Fail) -> tuple[float, ...]:
        return self.check_at(value, self.name, fail)

    def check_at(self, value: Any, key: str, fail: Fail) -> tuple[float, ...]:
        if not isinstance(value, (list, tuple)) or len(value) != len(self.members):
            raise fail(key, self.rule)
        return tuple(m.check_at(v, key, fail) for m, v in zip(self.members, value))

    def shape(self) -> dict[str, Any]:
        n = len(self.members)
        return {"type": "array", "items": [m.schema() for m in self.members], "minItems": n, "maxItems": n}


@dataclass(frozen=True)
class Polygon(Key):
    """At least 3 vertices (whether its edges cross is the loader's rule: it needs shapely)."""

    _: KW_ONLY
    vertex: Tuple

    def check(self, value: Any, fail: Fail) -> tuple[tuple[float, ...], ...]:
        if not isinstance(value, (list, tuple)) or len(value) < 3:
            raise fail(self.name, "must be an array of at least 3 [a, b] pairs")
        return tuple(self.vertex.check_at(v, f"{self.name}[{i}]", fail) for i, v in enumerate(value))

    def shape(self) -> dict[str, Any]:
        return {"type": "array", "minItems": 3, "items": self.vertex.schema()}


@dataclass(frozen=True)
class Table(Key):
    """A table: its keys, none other allowed. `alternatives`: groups of keys of which exactly one is given
    (all of its keys then required), else `alternatives_rule`."""

    keys: tuple[Key, ...]
    _: KW_ONLY
    alternatives: tuple[tuple[str, ...], ...] = ()
    alternatives_rule: str = ""

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(k.name for k in self.keys)

    def key(self, name: str) -> Key:
        return next(k for k in self.keys if k.name == name)

    def default_of(self, name: str) -> Any:
        return self.key(name).default

    def shape(self) -> dict[str, Any]:
        out: dict[str, Any] = {"type": "object", "properties": {k.name: k.schema() for k in self.keys}}
        required = [k.name for k in self.keys if k.required]
        if required:
            out["required"] = required
        out["additionalProperties"] = False
        if self.alternatives:
            out["oneOf"] = [{"required": list(group),
                             "not": {"anyOf": [{"required": [k]} for other in self.alternatives if other != group
                                               for k in other]}}
                            for group in self.alternatives]
        return out


@dataclass(frozen=True)
class TableArray(Key):
    """An array of tables: [[poi]] sections, or inline tables in an array. `what` names the items in the
    rule for a value that is not an array; fewer than `min_items` gives `too_few_rule`."""

    table: Table
    _: KW_ONLY
    what: str
    min_items: int = 0
    too_few_rule: str = ""

    def shape(self) -> dict[str, Any]:
        out = {"type": "array", "items": self.table.schema()}
        if self.min_items:
            out["minItems"] = self.min_items
        return out


def _lat(description: str, **kw) -> Number:
    return Number("lat", description, ge=-90.0, le=90.0, **kw)


def _lon(description: str, **kw) -> Number:
    return Number("lon", description, ge=-180.0, le=180.0, **kw)


_EAST = Number("east_m", "metres east of the mission origin")
_NORTH = Number("north_m", "metres north of the mission origin")


def _enu_polygon(name: str, description: str) -> Polygon:
    return Polygon(name, description, vertex=Tuple("vertex", "[east_m, north_m] from the mission origin",
                                                   members=(_EAST, _NORTH), rule="must be a pair of two numbers"))


def _geo_point(name: str, description: str, alt: Number) -> Table:
    return Table(name, description, (_lat("latitude, degrees (WGS 84)", required=True),
                                     _lon("longitude, degrees (WGS 84)", required=True), alt))


MISSION = Table("mission", "What is patrolled, how fast, and where the local frame is", required=True, keys=(
    String("name", "the mission's name, shown in logs and outputs", required=True),
    Number("speed_m_s", "speed along the path, m/s (v_robot of eq. 2.8)", required=True, gt=0.0),
    Number("visit_radius_m", "a POI counts as visited when the rover comes this close, m", default=2.0, gt=0.0),
    Integer("seed", "makes runs reproducible; left out: fresh OS entropy every run (the seed used is printed)",
            ge=0),
    String("source", "file: the POIs and the fence are this file's; autopilot: `run` downloads them from the "
                     "autopilot's mission and fence (no [[poi]] or [fence] here)", default="file",
           choices=MISSION_SOURCES),
    _geo_point("origin", "the local ENU frame's origin; left out: the first POI given by lat/lon",
               Number("alt_m", "altitude, m", default=0.0)),
))


def _poi(description: str) -> Table:
    return Table("poi", description, (
        String("name", "the POI's name, unique in the mission", required=True),
        _lat("latitude, degrees (WGS 84); with lon"),
        _lon("longitude, degrees (WGS 84); with lat"),
        Number("east_m", "metres east of the mission origin; with north_m"),
        Number("north_m", "metres north of the mission origin; with east_m"),
    ), alternatives=(("lat", "lon"), ("east_m", "north_m")),
        alternatives_rule="needs either lat and lon, or east_m and north_m")


SCHEDULE = Table("schedule", "Which cells (pairs of POIs) the rover patrols, in which order, for how long", (
    String("kind", "chain: P1-P2, P2-P3, ...; ring: chain and Pn-P1; random: a random neighbouring cell; "
                   "maxent: maximum-entropy chain towards the POI waiting longest; custom: the cells given",
           default="ring", choices=SCHEDULE_KINDS),
    NamePairs("cells", "kind = \"custom\" only: the cells as [A, B] pairs of POI names, in order, repeated"),
    AutoOrSeconds("cell_time_s", "seconds per cell, above 15 x dist(A, B) / speed for every cell (eq. 2.8); "
                                 "\"auto\": 1.5 times that bound", default="auto", gt=0.0),
    Range("synthetic_distance_m", "[low, high] m: distance range of the automatic synthetic partner of a lone POI",
          default=(8.0, 15.0), gt=0.0),
    String("cell_end", "time: a cell lasts cell_time_s (the paper's rule); visits: it also ends once both its POIs "
                       "were visited visits_per_cell times", default="time", choices=CELL_ENDS),
    Integer("visits_per_cell", "cell_end = \"visits\" only: visits of each POI that end a cell", default=2, ge=1),
    Number("watchfulness", "kind = \"maxent\" only, with cell_end = \"time\": 0 is the paper's method (cells of "
                           "their time, the maximum-entropy draw untilted), 1 the most watchful patrol (the draw "
                           "tilted to the POI waiting longest, seeks, cells that end once another POI is overdue); "
                           "absent: the schedule as cell_end says", ge=0.0, le=1.0),
))

LORENZ = Table("lorenz", "Lorenz system parameters", (
    Number("sigma", "sigma", default=10.0, gt=0.0),
    Number("r", "r (Rayleigh number), above 1 for the twin equilibria", default=28.0, gt=1.0),
    Number("b", "b", default=8.0 / 3.0, gt=0.0),
))

CHEN = Table("chen", "Chen system parameters (needs 2c - a > 0)", (
    Number("a", "a", default=35.0, gt=0.0),
    Number("b", "b", default=3.0, gt=0.0),
    Number("c", "c", default=28.0),
))

CHAOS = Table("chaos", "The chaotic systems the trajectory is made of", (
    ChoiceList("order", "segments alternate in this order inside every cell", default=SYSTEMS, choices=SYSTEMS),
    Range("segment_time_s", "[low, high] s: each segment lasts a time drawn uniformly from this range",
          default=(30.0, 60.0), gt=0.0),
    LORENZ,
    CHEN,
    Number("lateral_scale", "scale of the local y axis across each cell (1 = the paper's transform)",
           default=1.0, gt=0.0),
    Number("equilibrium_jump", "offset that moves a start on an equilibrium off it (Pseudocode 2)",
           default=0.001, gt=0.0),
    Number("periodic_tolerance_m", "a loop of the driven path retraced this closely, m, counts as periodic",
           default=0.3, gt=0.0),
))

FENCE = Table("fence", "Setpoints stay inside this polygon shrunk by margin_m", (
    Polygon("polygon", "the fence as [lat, lon] pairs, degrees",
            vertex=Tuple("vertex", "[lat, lon], degrees", rule="must be a pair of two numbers",
                         members=(_lat("latitude, degrees"), _lon("longitude, degrees")))),
    _enu_polygon("polygon_enu", "the fence as [east_m, north_m] pairs from the mission origin"),
    Number("margin_m", "distance kept inside the fence, m", default=1.0, ge=0.0),
), alternatives=(("polygon",), ("polygon_enu",)), alternatives_rule="needs either polygon or polygon_enu, not both")

KEEP_OUT = Table("keep_out", "A zone the rover never enters (a pond, a shed, a flower bed): a polygon or a circle", (
    String("name", "the zone's name in messages and plots; left out: keep_out[i]"),
    Polygon("polygon", "the zone as [lat, lon] pairs, degrees",
            vertex=Tuple("vertex", "[lat, lon], degrees", rule="must be a pair of two numbers",
                         members=(_lat("latitude, degrees"), _lon("longitude, degrees")))),
    _enu_polygon("polygon_enu", "the zone as [east_m, north_m] pairs from the mission origin"),
    Tuple("circle", "a round zone: [lat, lon, radius_m]", rule="must be [lat, lon, radius_m]",
          members=(_lat("latitude of the centre, degrees"), _lon("longitude of the centre, degrees"),
                   Number("radius_m", "radius, m", gt=0.0))),
    Tuple("circle_enu", "a round zone: [east_m, north_m, radius_m]", rule="must be [east_m, north_m, radius_m]",
          members=(_EAST, _NORTH, Number("radius_m", "radius, m", gt=0.0))),
    Number("margin_m", "distance setpoints keep from the zone, m; left out: the fence's margin_m", ge=0.0),
), alternatives=(("polygon",), ("polygon_enu",), ("circle",), ("circle_enu",)),
    alternatives_rule="needs one of polygon, polygon_enu, circle or circle_enu")

VEHICLE = Table("vehicle", "The autopilot link for `run` and `sim`, and the rover's body", (
    String("autopilot", "the autopilot family", default="ardupilot", choices=AUTOPILOTS),
    String("connect", "ardupilot: udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or serial:DEVICE:BAUD; "
                      "px4: a mavsdk URL such as udpin://0.0.0.0:14540", default="udpin:0.0.0.0:14550"),
    Number("setpoint_rate_hz", "setpoints sent per second", default=10.0, gt=2.0, le=50.0),
    Boolean("arm", "true: arm by itself once in GUIDED/Offboard; false: wait for the pilot to arm", default=False),
    String("engage", "wait: start once the pilot selects GUIDED/Offboard; switch: select it", default="wait",
           choices=ENGAGE_MODES),
    String("log_dir", "directory of the run logs, one run-NNNNNN-YYYYmmdd-HHMMSS/ per start (track.csv, summary.json)", default="logs"),
    String("signing_key_file", "ArduPilot only: MAVLink 2 signing key file, relative to the mission file"),
    Boolean("require_signing", "drop unsigned or wrongly signed input; default: true when signing_key_file is given"),
    String("steering", "auto: read from the autopilot's parameters; skid: turns on the spot; ackermann: car-like",
           default="auto", choices=STEERINGS),
    Number("width_m", "the body's width, m: it keeps clearance_m from every return on both sides",
           default=0.6, gt=0.0),
    Number("turn_radius_m", "Ackermann: the tightest turn the rover makes, m", default=1.5, gt=0.0),
    Integer("system_id", "the MAVLink system id of this rover's autopilot: only its HEARTBEAT is taken as the "
                         "autopilot's (on a network several vehicles share); left out: the first ground rover "
                         "heard; `run --system-id` overrides it", ge=1, le=255),
))

FLEET = Table("fleet", "Rovers patrolling this mission together over the MAVLink network they share (docs/fleet.md)", (
    IntegerList("system_ids", "the MAVLink system id of every member's autopilot, this rover's included",
                required=True, ge=1, le=255),
    Number("separation_m", "every rover keeps its body at least this far from every other, m", default=3.0, gt=0.0),
    Number("silence_s", "a member not heard for this long leaves the fleet's picture (its POIs return to the "
                        "pool) until it is heard again, s", default=5.0, gt=0.0),
))

OBSTACLES = Table("obstacles", "Avoidance of returns from the autopilot's range sensors (a rover with this section "
                               "must have them)", (
    Number("trigger_distance_m", "a return closer than this in the sector ahead starts an avoidance, m",
           default=2.0, gt=0.0),
    Number("clear_distance_m", "the sector ahead is clear beyond this, m (must exceed trigger_distance_m)",
           default=4.0, gt=0.0),
    Number("sector_deg", "width of the sector ahead, centred on the nose, degrees", default=60.0, gt=0.0, le=180.0),
    Number("stale_s", "range data older than this is unknown: the rover stops and waits, s", default=1.0, gt=0.0),
    Number("clearance_m", "the body keeps at least this far from every return seen, m", default=0.5, ge=0.0),
    Number("boxed_in_s", "the escalation ladder's total time before the rover holds, s", default=60.0, gt=0.0),
    Number("memory_s", "how long a return is remembered (in ENU), s", default=30.0, gt=0.0),
    Boolean("learn", "returns seen at one place on three passes become obstacles the plan keeps off, kept across "
            "runs in log_dir (keep-outs.md); false: the range sensors alone", default=True),
))

SIM_OBSTACLE = Table("obstacle", "An obstacle of the simulated world, in metres from the mission origin", (
    Tuple("circle_enu", "a round obstacle: [east_m, north_m, radius_m]", rule="must be [east_m, north_m, radius_m]",
          members=(_EAST, _NORTH, Number("radius_m", "radius, m", gt=0.0))),
    _enu_polygon("polygon_enu", "a polygonal obstacle: [east_m, north_m] vertices"),
), alternatives=(("polygon_enu",), ("circle_enu",)),
    alternatives_rule="needs either polygon_enu or circle_enu, not both")

SIM = Table("sim", "The simulated world of `sim` and the mock rover", (
    _geo_point("home", "where the mock rover boots; left out: the mission origin",
               Number("alt_m", "altitude, m; left out: the mission origin's")),
    String("frame", "how the mock rover steers: ackermann (ArduPilot's SITL rover, most RC cars) or skid",
           default="ackermann", choices=SIM_FRAMES),
    TableArray("obstacles", "obstacles as { circle_enu = [e, n, r] } or { polygon_enu = [[e, n], ...] }",
               SIM_OBSTACLE, what="{ polygon_enu = [...] } or { circle_enu = [e, n, r] }"),
    String("sensors", "the mock's range sensors; left out: the personality's usual ones", choices=SENSOR_LAYOUTS),
))

MISSION_FILE = Table("", "A chaos-patrol mission: POIs patrolled by a rover on Lorenz/Chen chaotic trajectories", (
    MISSION,
    TableArray("poi", "real POIs, in file order", _poi("A point of interest"), what="tables ([[poi]])",
               min_items=1, too_few_rule="at least one real POI ([[poi]]) is required"),
    TableArray("synthetic", "synthetic POIs: patrolled like real ones, to shape the cells",
               _poi("A synthetic point of interest"), what="tables ([[synthetic]])"),
    SCHEDULE, CHAOS, FENCE,
    TableArray("keep_out", "zones the rover never enters, each a polygon or a circle", KEEP_OUT,
               what="tables ([[keep_out]])"),
    VEHICLE, OBSTACLES, FLEET, SIM,
))


def json_schema() -> dict[str, Any]:
    """The JSON Schema of a mission file, as editors read it (taplo / Even Better TOML)."""
    return {"$schema": JSON_SCHEMA_DRAFT, "title": "chaos-patrol mission", **MISSION_FILE.schema()}
