"""The yard as ground stations save it: QGroundControl `.plan` files and Mission Planner's waypoint
(`QGC WPL 110`), fence and polygon files read into mission items, and a mission written back as a `.plan`.

Sans-IO: text in, items out, and a document out; the `import` command reads and writes the files. Items go
to companion.yard_items, which turns them into a mission by the same rule as the autopilot's download.

A `.plan`'s items are numbered as QGroundControl numbers them (the first mission item is item 1, home being
0; fence items in the order QGroundControl uploads them: polygons, then circles), and an error about one
names it by its place in the file (`mission.items[2]`, `geoFence.polygons[0]`).

The `.plan` written carries what QGroundControl has no place for (names, margins, the cells, synthetic
POIs) under a top-level "chaosPatrol" key: QGroundControl checks only the keys it reads, so it opens the
file and shows the POIs, the fence and the keep-outs, and the import reads the names and margins back.
Cells are not written as mission items: any item in the mission is uploaded to the autopilot and driven.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from typing import Any

from companion.errors import MissionError
from companion.mission_items import MISSION_TYPE_FENCE, MissionItem
from companion.yard_items import (FENCE_CIRCLE_EXCLUSION, FENCE_CIRCLE_INCLUSION, FENCE_POLYGON_EXCLUSION,
                                  FENCE_POLYGON_INCLUSION, POSITION_COMMANDS, mission_from_items)
from geo.enu import GeoPoint

WPL_HEADER = "QGC WPL 110"
PLAN_KEY = "chaosPatrol"  # the .plan key of what QGroundControl has no place for
FRAME_GLOBAL_RELATIVE_ALT = 3
FRAME_GLOBAL_INT = 5
FIRMWARE = {"ardupilot": 3, "px4": 12}  # MAV_AUTOPILOT
MAV_TYPE_GROUND_ROVER = 10
COORDINATE_DECIMALS = 9  # written to 1e-9 degrees, a tenth of a millimetre: no float noise in the file
COMPLEX_ITEMS = {"survey": "a survey", "CorridorScan": "a corridor scan", "StructureScan": "a structure scan"}


@dataclass
class Yard:
    """What a file gives: items for companion.yard_items, and how its errors name them in the file."""

    source: str
    mission_items: list[MissionItem] = field(default_factory=list)
    fence_items: list[MissionItem] = field(default_factory=list)
    home: GeoPoint | None = None
    name: str | None = None
    names: dict[int, str] = field(default_factory=dict)
    zone_names: dict[int, str] = field(default_factory=dict)
    speed_m_s: float | None = None
    fence_margin_m: float | None = None
    zone_margins: dict[int, float] = field(default_factory=dict)
    labels: dict[str, str] = field(default_factory=dict)  # "item 3" / "fence item 5" -> its place in the file
    zone_starts: list[int] = field(default_factory=list)  # the first fence item of each exclusion zone added

    def add_polygon(self, points: list[tuple[float, float]], inclusion: bool, label: str) -> int:
        """Fence vertex items of a polygon; the seq of its first item."""
        first = len(self.fence_items)
        command = FENCE_POLYGON_INCLUSION if inclusion else FENCE_POLYGON_EXCLUSION
        for k, (lat, lon) in enumerate(points):
            self.fence_items.append(MissionItem(first + k, FRAME_GLOBAL_INT, command, param1=len(points),
                                                lat_deg=lat, lon_deg=lon, mission_type=MISSION_TYPE_FENCE))
            self.labels[f"fence item {first + k}"] = label
        if not inclusion:
            self.zone_starts.append(first)
        return first

    def add_circle(self, lat: float, lon: float, radius_m: float, inclusion: bool, label: str) -> int:
        seq = len(self.fence_items)
        command = FENCE_CIRCLE_INCLUSION if inclusion else FENCE_CIRCLE_EXCLUSION
        self.fence_items.append(MissionItem(seq, FRAME_GLOBAL_INT, command, param1=radius_m, lat_deg=lat,
                                            lon_deg=lon, mission_type=MISSION_TYPE_FENCE))
        self.labels[f"fence item {seq}"] = label
        if not inclusion:
            self.zone_starts.append(seq)
        return seq

    def document(self) -> dict[str, Any]:
        """The mission document, every error naming the item by its place in the file."""
        kwargs = {} if self.speed_m_s is None else {"speed_m_s": self.speed_m_s}
        try:
            doc = mission_from_items(self.mission_items, self.fence_items, source=self.source, home=self.home,
                                     name=self.name, names=self.names, zone_names=self.zone_names, **kwargs)
        except MissionError as exc:
            raise MissionError(self.source, self.labels.get(exc.key or "", exc.key), exc.rule) from None
        if self.fence_margin_m is not None and "fence" in doc:
            doc["fence"]["margin_m"] = self.fence_margin_m
        for zone, seq in zip(doc.get("keep_out", []), self.zone_starts):
            if seq in self.zone_margins:
                zone["margin_m"] = self.zone_margins[seq]
        return doc


def read_plan(text: str, source: str) -> Yard:
    """A QGroundControl .plan (JSON, mission version 2)."""
    try:
        plan = json.loads(text)
    except json.JSONDecodeError as exc:
        raise MissionError(source, None, f"not a QGroundControl plan (not JSON: {exc.msg} at line {exc.lineno})") \
            from None
    if not isinstance(plan, dict) or plan.get("fileType") != "Plan":
        raise MissionError(source, "fileType", "not a QGroundControl plan (fileType is not \"Plan\")")
    yard = Yard(source)
    mission = _object(plan, "mission", source)
    items = mission.get("items")
    if not isinstance(items, list):
        raise MissionError(source, "mission.items", "must be an array of mission items")
    for i, item in enumerate(items):
        yard.mission_items.append(_plan_item(item, i, source))
        yard.labels[f"item {i + 1}"] = f"mission.items[{i}]"
    yard.home = _plan_home(mission.get("plannedHomePosition"), source)
    fence = plan.get("geoFence", {})
    if not isinstance(fence, dict):
        raise MissionError(source, "geoFence", "must be an object")
    if fence.get("version", 1) == 1:
        fence = {}  # QGroundControl ignores a version 1 fence (the old single polygon) too
    extra = plan.get(PLAN_KEY, {})
    extra = extra if isinstance(extra, dict) else {}
    zone_names, zone_margins = extra.get("keepOutNames", []), extra.get("keepOutMargins_m", [])
    zones = 0
    for kind in ("polygons", "circles"):
        shapes = fence.get(kind, [])
        if not isinstance(shapes, list):
            raise MissionError(source, f"geoFence.{kind}", "must be an array")
        for i, shape in enumerate(shapes):
            label = f"geoFence.{kind}[{i}]"
            if not isinstance(shape, dict) or not isinstance(shape.get("inclusion"), bool):
                raise MissionError(source, label, "must be an object with \"inclusion\" true or false")
            if kind == "polygons":
                points = shape.get("polygon")
                if not isinstance(points, list) or not all(_is_pair(p) for p in points):
                    raise MissionError(source, f"{label}.polygon", "must be an array of [lat, lon] pairs")
                seq = yard.add_polygon([(float(a), float(b)) for a, b in points], shape["inclusion"], label)
            else:
                circle = shape.get("circle")
                if not isinstance(circle, dict) or not _is_pair(circle.get("center")) or \
                        not _is_number(circle.get("radius")):
                    raise MissionError(source, f"{label}.circle", "must be {\"center\": [lat, lon], \"radius\": m}")
                (lat, lon), radius = circle["center"], circle["radius"]
                seq = yard.add_circle(float(lat), float(lon), float(radius), shape["inclusion"], label)
            if not shape["inclusion"]:
                if zones < len(zone_names) and isinstance(zone_names[zones], str) and zone_names[zones]:
                    yard.zone_names[seq] = zone_names[zones]
                if zones < len(zone_margins) and _is_number(zone_margins[zones]):
                    yard.zone_margins[seq] = float(zone_margins[zones])
                zones += 1
    names = extra.get("poiNames", [])
    positions = [it.seq for it in yard.mission_items if it.command in POSITION_COMMANDS]
    yard.names = {seq: n for seq, n in zip(positions, names) if isinstance(n, str) and n}
    if isinstance(extra.get("name"), str) and extra["name"]:
        yard.name = extra["name"]
    if _is_number(extra.get("speed_m_s")) and extra["speed_m_s"] > 0:
        yard.speed_m_s = float(extra["speed_m_s"])
    if _is_number(extra.get("fenceMargin_m")) and extra["fenceMargin_m"] >= 0:
        yard.fence_margin_m = float(extra["fenceMargin_m"])
    return yard


def _object(plan: dict, key: str, source: str) -> dict:
    value = plan.get(key)
    if not isinstance(value, dict):
        raise MissionError(source, key, "must be an object")
    return value


def _plan_item(item: Any, i: int, source: str) -> MissionItem:
    where = f"mission.items[{i}]"
    if not isinstance(item, dict):
        raise MissionError(source, where, "must be an object")
    if item.get("type") == "ComplexItem":
        what = COMPLEX_ITEMS.get(item.get("complexItemType"), f"a {item.get('complexItemType')!r} complex item")
        raise MissionError(source, where, f"{what} is a pattern of passes, not points to patrol: give its corners "
                                          f"as waypoints")
    if item.get("type") != "SimpleItem":
        raise MissionError(source, where, f"type must be SimpleItem or ComplexItem, got {item.get('type')!r}")
    params = item.get("params")
    # QGroundControl's older item form (still read by it): four params and the position as "coordinate".
    coordinate = item.get("coordinate")
    count = 4 if coordinate is not None else 7
    if not isinstance(params, list) or len(params) != count or \
            not all(p is None or _is_number(p) for p in params):
        raise MissionError(source, f"{where}.params", f"must be an array of {count} numbers (or null)")
    if coordinate is not None:
        if not isinstance(coordinate, list) or len(coordinate) != 3 or not all(_is_number(v) for v in coordinate):
            raise MissionError(source, f"{where}.coordinate", "must be [lat, lon, alt]")
        params = params + coordinate
    if not (_is_int(item.get("command")) and _is_int(item.get("frame"))):
        raise MissionError(source, where, "needs an integer command and frame")
    p = [math.nan if v is None else float(v) for v in params]
    return MissionItem(i + 1, item["frame"], item["command"], p[0], p[1], p[2], p[3], p[4], p[5], p[6])


def _plan_home(home: Any, source: str) -> GeoPoint | None:
    if home is None:
        return None
    if not isinstance(home, list) or len(home) != 3 or not all(_is_number(v) for v in home):
        raise MissionError(source, "mission.plannedHomePosition", "must be [lat, lon, alt]")
    lat, lon, alt = (float(v) for v in home)
    if lat == 0 and lon == 0:  # QGroundControl's "not set"
        return None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise MissionError(source, "mission.plannedHomePosition", f"latitude {lat!r}, longitude {lon!r} is not a "
                                                                  f"place on Earth")
    return GeoPoint(lat, lon, alt)


def read_waypoints(text: str, source: str, yard: Yard | None = None) -> Yard:
    """A Mission Planner waypoint file (QGC WPL 110): its item 0 is the home, fence commands are fence items
    (Mission Planner saves a fence so too). Items go into `yard` when given (a fence file beside a mission)."""
    lines = text.splitlines()
    if not lines or lines[0].strip() != WPL_HEADER:
        raise MissionError(source, "line 1", f"not a waypoint file (the first line is not {WPL_HEADER!r})")
    yard = yard or Yard(source)
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        fields = line.split("\t") if "\t" in line else line.split()
        if len(fields) != 12:
            raise MissionError(source, f"line {n}", f"must have 12 tab-separated fields, got {len(fields)}")
        try:
            seq, _, frame, command = (int(f) for f in fields[:4])
            values = [float(f) for f in fields[4:11]]
        except ValueError:
            raise MissionError(source, f"line {n}", "fields must be numbers (index, current, frame, command, "
                                                    "4 params, lat, lon, alt, autocontinue)") from None
        if 5000 <= command <= 5004:
            item = MissionItem(len(yard.fence_items), frame, command, *values, mission_type=MISSION_TYPE_FENCE)
            yard.fence_items.append(item)
            yard.labels[f"fence item {item.seq}"] = f"line {n}"
            continue
        if seq == 0 and command in POSITION_COMMANDS and not yard.mission_items and yard.home is None:
            yard.home = GeoPoint(values[4], values[5], values[6])
            continue
        item = MissionItem(seq, frame, command, *values)
        yard.mission_items.append(item)
        yard.labels[f"item {seq}"] = f"line {n}"
    return yard


def read_points(text: str, source: str, yard: Yard, inclusion: bool, fence_file: bool) -> Yard:
    """A Mission Planner polygon or fence file of "lat lon" lines (`#` starts a comment). A fence file
    (fence_file) starts with the return point and closes on its first vertex; a polygon file may close."""
    if text.lstrip().startswith(WPL_HEADER):
        return read_waypoints(text, source, yard)
    points, where = [], []
    for n, line in enumerate(text.splitlines(), start=1):
        body = line.split("#", 1)[0].strip()
        if not body:
            continue
        parts = re.split(r"[\s,]+", body)
        try:
            lat, lon = (float(v) for v in parts)
        except ValueError:
            raise MissionError(source, f"line {n}", "must be a latitude and a longitude") from None
        points.append((lat, lon))
        where.append(f"line {n}")
    if fence_file:
        points, where = points[1:], where[1:]  # the return point
        if len(points) < 4 or points[-1] != points[0]:
            last = where[-1] if where else "line 1"
            raise MissionError(source, last, "the fence does not close: its last point must repeat its first "
                                             "(after the return point)")
    if len(points) > 1 and points[-1] == points[0]:
        points, where = points[:-1], where[:-1]
    if len(points) < 3:
        raise MissionError(source, where[-1] if where else None,
                           f"the polygon does not close: {len(points)} point(s), a polygon needs at least 3")
    first = yard.add_polygon(points, inclusion, source)
    for k, w in enumerate(where):
        yard.labels[f"fence item {first + k}"] = f"{source}: {w}"
    return yard


def plan_text(mission) -> str:
    """The mission's .plan as QGroundControl writes one (JSON, indented by 4)."""
    from companion.cells import build_cells

    cells = [(a.name, b.name) for a, b in build_cells(mission)]
    return json.dumps(plan_document(mission, cells), indent=4) + "\n"


def plan_document(mission, cells: list[tuple[str, str]]) -> dict[str, Any]:
    """A QGroundControl .plan of the mission: real POIs as waypoints in order, the fence as an inclusion
    polygon, keep-outs as exclusion polygons and circles, the origin as planned home; names, margins, cells
    and synthetic POIs under PLAN_KEY."""
    frame = mission.frame
    items = []
    real = [p for p in mission.pois if not p.synthetic]
    for k, poi in enumerate(real, start=1):
        items.append({"AMSLAltAboveTerrain": None, "Altitude": 0, "AltitudeMode": 1, "autoContinue": True,
                      "command": 16, "doJumpId": k, "frame": FRAME_GLOBAL_RELATIVE_ALT,
                      "params": [0, 0, 0, None, poi.lat_deg, poi.lon_deg, 0], "type": "SimpleItem"})
    fence = mission.fence
    polygons, circles = [], []
    if fence is not None and fence.fenced:
        polygons.append({"inclusion": True, "polygon": [_lat_lon(frame, e, n) for e, n in fence.polygon_enu],
                         "version": 1})
    zones = fence.keep_outs if fence is not None else ()
    for zone in zones:  # polygons first, as QGroundControl lists them
        if zone.circle_enu is None:
            polygons.append({"inclusion": False, "polygon": [_lat_lon(frame, e, n) for e, n in zone.polygon_enu],
                             "version": 1})
    for zone in zones:
        if zone.circle_enu is not None:
            e, n, r = zone.circle_enu
            circles.append({"circle": {"center": _lat_lon(frame, e, n), "radius": r}, "inclusion": False,
                            "version": 1})
    ordered = [z for z in zones if z.circle_enu is None] + [z for z in zones if z.circle_enu is not None]
    origin = mission.origin
    return {
        "fileType": "Plan",
        "geoFence": {"circles": circles, "polygons": polygons, "version": 2},
        "groundStation": "QGroundControl",
        "mission": {"cruiseSpeed": mission.speed_m_s, "firmwareType": FIRMWARE[mission.vehicle.autopilot],
                    "globalPlanAltitudeMode": 1, "hoverSpeed": mission.speed_m_s, "items": items,
                    "plannedHomePosition": [origin.lat_deg, origin.lon_deg, origin.alt_m],
                    "vehicleType": MAV_TYPE_GROUND_ROVER, "version": 2},
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
        PLAN_KEY: {"name": mission.name, "speed_m_s": mission.speed_m_s, "poiNames": [p.name for p in real],
                   "fenceMargin_m": fence.margin_m if fence is not None and fence.fenced else None,
                   "keepOutNames": [z.name for z in ordered], "keepOutMargins_m": [z.margin_m for z in ordered],
                   "cells": [list(c) for c in cells],
                   "syntheticPois": [{"name": p.name, "lat": p.lat_deg, "lon": p.lon_deg}
                                     for p in mission.pois if p.synthetic]},
    }


def _lat_lon(frame, east_m: float, north_m: float) -> list[float]:
    lat, lon, _ = frame.to_geodetic(float(east_m), float(north_m))
    return [float(lat), float(lon)]


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_pair(v: Any) -> bool:
    return isinstance(v, list) and len(v) == 2 and all(_is_number(x) for x in v)


def mission_toml(doc: dict[str, Any], comment: list[str]) -> str:
    """The mission document as a TOML mission file, the comment lines first. Only the keys an import writes
    appear: every other setting reads as its documented default."""
    lines = [f"# {c}" for c in comment] + [""]
    m = doc["mission"]
    lines += ["[mission]", f"name = {_toml(m['name'])}", f"speed_m_s = {_toml(m['speed_m_s'])}"]
    if "origin" in m:
        o = m["origin"]
        lines.append(f"origin = {{ lat = {_toml(o['lat'])}, lon = {_toml(o['lon'])}, alt_m = {_toml(o['alt_m'])} }}")
    for poi in doc["poi"]:
        lines += ["", "[[poi]]"] + [f"{k} = {_toml(v)}" for k, v in poi.items()]
    if "fence" in doc:
        lines += ["", "[fence]"] + [f"{k} = {_toml(v)}" for k, v in doc["fence"].items()]
    for zone in doc.get("keep_out", []):
        lines += ["", "[[keep_out]]"] + [f"{k} = {_toml(v)}" for k, v in zone.items()]
    return "\n".join(lines) + "\n"


def _toml(value: Any) -> str:
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a TOML basic string
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(round(float(value), COORDINATE_DECIMALS))
