"""A yard's mission items as a mission document: the one rule that turns a QGroundControl `.plan`, a Mission
Planner file and the autopilot's downloaded mission and fence into what `companion.config` reads.

Mission items that visit a place (waypoints, loiters, spline waypoints) become POIs in order, named after
their sequence number unless a name is given; the first DO_CHANGE_SPEED sets the speed. Fence items
(MAV_CMD_NAV_FENCE_*) become the fence (the one inclusion polygon or circle) and keep-out zones (every
exclusion polygon and circle). The planned home becomes the origin. Every other setting is left out, so it
reads as its documented default. A break of a rule is a MissionError naming the source, the item by its
sequence number, and the rule; the document returned has passed the mission loader.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

from companion.config import parse_mission
from companion.errors import MissionError
from companion.mission_items import MissionItem

# MAV_CMD: the mission commands that are a place to go to, as a rover drives them.
POSITION_COMMANDS = {16: "NAV_WAYPOINT", 17: "NAV_LOITER_UNLIM", 18: "NAV_LOITER_TURNS", 19: "NAV_LOITER_TIME",
                     31: "NAV_LOITER_TO_ALT", 82: "NAV_SPLINE_WAYPOINT"}
DO_CHANGE_SPEED = 178
FENCE_RETURN_POINT = 5000
FENCE_POLYGON_INCLUSION = 5001
FENCE_POLYGON_EXCLUSION = 5002
FENCE_CIRCLE_INCLUSION = 5003
FENCE_CIRCLE_EXCLUSION = 5004
# MAV_FRAME: the frames whose x, y are latitude and longitude (the altitude's reference does not matter on
# the ground). A local or body frame is relative to a vehicle state a file does not have.
GLOBAL_FRAMES = {0: "GLOBAL", 3: "GLOBAL_RELATIVE_ALT", 5: "GLOBAL_INT", 6: "GLOBAL_RELATIVE_ALT_INT",
                 10: "GLOBAL_TERRAIN_ALT", 11: "GLOBAL_TERRAIN_ALT_INT"}
FRAME_NAMES = {1: "LOCAL_NED", 2: "MISSION", 4: "LOCAL_ENU", 7: "LOCAL_OFFSET_NED", 8: "BODY_NED",
               9: "BODY_OFFSET_NED", 12: "BODY_FRD", 20: "LOCAL_FRD", 21: "LOCAL_FLU"}
DEFAULT_SPEED_M_S = 1.0  # the example missions' speed, for a mission that sets none
SAME_PLACE_M = 0.1  # a position item this close to an earlier one is the same POI again (a closed loop)
CIRCLE_VERTICES = 64  # an inclusion circle becomes the fence polygon with this many vertices
EARTH_RADIUS_M = 6_371_008.8  # the mean radius: only for telling repeated places apart, and for circles


def mission_from_items(mission_items: Sequence[MissionItem], fence_items: Sequence[MissionItem] = (), *,
                       source: str, home=None, name: str | None = None, names: Mapping[int, str] | None = None,
                       zone_names: Mapping[int, str] | None = None,
                       speed_m_s: float = DEFAULT_SPEED_M_S) -> dict[str, Any]:
    """The mission document (the dict a mission TOML file parses to) of a yard's items.

    source: the file or link the items came from, named in every error. home: the planned home (anything
    with lat_deg, lon_deg and alt_m: a GeoPoint or the autopilot's home item), the mission's origin; None:
    the first POI. name: the mission's name (default: source's stem). names: POI names by item seq (default
    wpSEQ); zone_names: keep-out names by the seq of their first fence item (default fenceSEQ). speed_m_s: the speed when no DO_CHANGE_SPEED item sets one. ArduPilot's home (its mission item 0) is the
    caller's to pass as home, not among mission_items."""
    names = names or {}
    pois: list[dict[str, Any]] = []
    poi_seq: list[int] = []
    speed = None
    for item in mission_items:
        if item.command == DO_CHANGE_SPEED and speed is None and item.param2 > 0 and math.isfinite(item.param2):
            speed = float(item.param2)
        if item.command not in POSITION_COMMANDS:
            continue
        lat, lon = _place(item, source, f"item {item.seq}")
        if any(_distance_m(lat, lon, p["lat"], p["lon"]) < SAME_PLACE_M for p in pois):
            continue
        pois.append({"name": names.get(item.seq, f"wp{item.seq}"), "lat": lat, "lon": lon})
        poi_seq.append(item.seq)
    if not pois:
        raise MissionError(source, None, "no position items (waypoints or loiters): there is nothing to patrol")

    doc: dict[str, Any] = {"mission": {"name": name or _stem(source), "speed_m_s": speed or speed_m_s}}
    if home is not None:
        doc["mission"]["origin"] = {"lat": float(home.lat_deg), "lon": float(home.lon_deg),
                                    "alt_m": float(home.alt_m)}
    doc["poi"] = pois
    fence, keep_outs, zone_seq = _fence_zones(fence_items, source)
    keep_outs = [{"name": (zone_names or {}).get(seq, f"fence{seq}"), **zone} for zone, seq in zip(keep_outs, zone_seq)]
    if fence is not None:
        doc["fence"] = {"polygon": fence}
    if keep_outs:
        doc["keep_out"] = keep_outs
    _validate(doc, source, poi_seq, zone_seq)
    return doc


def _fence_zones(items: Sequence[MissionItem], source: str) -> tuple[list | None, list[dict], list[int]]:
    """The fence polygon ([lat, lon] pairs), the keep-outs, and the seq of the item each keep-out starts at."""
    fence: list | None = None
    fence_seq = -1
    keep_outs: list[dict] = []
    zone_seq: list[int] = []
    i = 0
    while i < len(items):
        item = items[i]
        where = f"fence item {item.seq}"
        if item.command == FENCE_RETURN_POINT:
            i += 1
            continue
        if item.command in (FENCE_CIRCLE_INCLUSION, FENCE_CIRCLE_EXCLUSION):
            lat, lon = _place(item, source, where)
            radius_m = item.param1
            if not (math.isfinite(radius_m) and radius_m > 0):
                raise MissionError(source, where, f"a fence circle needs a radius > 0 m (param1), got {radius_m!r}")
            if item.command == FENCE_CIRCLE_EXCLUSION:
                keep_outs.append({"circle": [lat, lon, float(radius_m)]})
                zone_seq.append(item.seq)
            else:
                fence, fence_seq = _one_fence(fence, fence_seq, _circle_polygon(lat, lon, radius_m), item.seq,
                                              source)
            i += 1
            continue
        if item.command not in (FENCE_POLYGON_INCLUSION, FENCE_POLYGON_EXCLUSION):
            raise MissionError(source, where, f"command {item.command} is not a fence vertex, circle or return "
                                              f"point (MAV_CMD_NAV_FENCE_*)")
        count = item.param1
        if not (count == int(count) and count >= 3):
            raise MissionError(source, where, f"the polygon does not close: it declares {count:g} vertices "
                                              f"(param1), a polygon needs at least 3")
        run = list(items[i:i + int(count)])
        if len(run) < count or any(v.command != item.command or v.param1 != count for v in run):
            got = next((k for k, v in enumerate(run) if v.command != item.command or v.param1 != count), len(run))
            raise MissionError(source, where, f"the polygon does not close: it declares {int(count)} vertices "
                                              f"(param1) and ends after {got}")
        vertices = [list(_place(v, source, f"fence item {v.seq}")) for v in run]
        if item.command == FENCE_POLYGON_EXCLUSION:
            keep_outs.append({"polygon": vertices})
            zone_seq.append(item.seq)
        else:
            fence, fence_seq = _one_fence(fence, fence_seq, vertices, item.seq, source)
        i += int(count)
    return fence, keep_outs, zone_seq


def _one_fence(fence, fence_seq: int, polygon: list, seq: int, source: str) -> tuple[list, int]:
    if fence is not None:
        raise MissionError(source, f"fence item {seq}",
                           f"a second inclusion zone (the first at fence item {fence_seq}): the patrol's fence is "
                           f"one polygon or circle")
    return polygon, seq


def _place(item: MissionItem, source: str, where: str) -> tuple[float, float]:
    """The item's latitude and longitude, refused where the importer cannot place it."""
    if item.frame not in GLOBAL_FRAMES:
        frame = FRAME_NAMES.get(item.frame, "unknown")
        raise MissionError(source, where, f"frame {item.frame} (MAV_FRAME_{frame}) cannot be placed: only global "
                                          f"frames give a latitude and longitude")
    lat, lon = item.lat_deg, item.lon_deg
    if not (math.isfinite(lat) and math.isfinite(lon) and -90 <= lat <= 90 and -180 <= lon <= 180):
        raise MissionError(source, where, f"latitude {lat!r}, longitude {lon!r} is not a place on Earth")
    if lat == 0 and lon == 0:
        raise MissionError(source, where, "has no position (latitude and longitude 0)")
    return float(lat), float(lon)


def _distance_m(lat0: float, lon0: float, lat1: float, lon1: float) -> float:
    d_north = math.radians(lat1 - lat0) * EARTH_RADIUS_M
    d_east = math.radians(lon1 - lon0) * EARTH_RADIUS_M * math.cos(math.radians((lat0 + lat1) / 2))
    return math.hypot(d_east, d_north)


def _circle_polygon(lat: float, lon: float, radius_m: float) -> list[list[float]]:
    """An inclusion circle as a polygon whose edges stay within the circle (vertices on it)."""
    out = []
    for k in range(CIRCLE_VERTICES):
        a = 2 * math.pi * k / CIRCLE_VERTICES
        out.append([lat + math.degrees(radius_m * math.sin(a) / EARTH_RADIUS_M),
                    lon + math.degrees(radius_m * math.cos(a) / (EARTH_RADIUS_M * math.cos(math.radians(lat))))])
    return out


def _stem(source: str) -> str:
    stem = re.split(r"[\\/]", source)[-1]
    return stem.rsplit(".", 1)[0] if "." in stem[1:] else stem or "imported"


def _validate(doc: dict, source: str, poi_seq: list[int], zone_seq: list[int]) -> None:
    """The document through the mission loader; its errors name the item a POI or keep-out came from."""
    try:
        parse_mission(doc, source)
    except MissionError as exc:
        key = exc.key or ""
        found = re.match(r"(poi|keep_out)\[(\d+)\]", key)
        if found:
            seq = (poi_seq if found[1] == "poi" else zone_seq)[int(found[2])]
            key = f"item {seq}" if found[1] == "poi" else f"fence item {seq}"
        elif key.startswith("fence"):
            key = "fence"
        raise MissionError(source, key or None, exc.rule) from None
