"""Mission and fence items (as a .plan, a waypoint file or the autopilot's mission protocol give them) into
a mission document: POIs in order, the fence, keep-outs, the home as origin; every bad item one error
naming the source, the item and the rule."""

import pytest

from companion.config import parse_mission
from companion.errors import MissionError
from companion.mission_items import MISSION_TYPE_FENCE, MissionItem
from companion.yard_items import mission_from_items
from geo.enu import GeoPoint, LocalFrame

ORIGIN = GeoPoint(44.4268, 26.1025, 80.0)
FRAME = LocalFrame(ORIGIN)


def at(east_m, north_m):
    lat, lon, _ = FRAME.to_geodetic(float(east_m), float(north_m))
    return lat, lon


def waypoint(seq, east_m, north_m, command=16, frame=3):
    lat, lon = at(east_m, north_m)
    return MissionItem(seq, frame, command, lat_deg=lat, lon_deg=lon, alt_m=0.0)


def polygon(first_seq, command, points):
    return [MissionItem(first_seq + k, 5, command, param1=len(points), lat_deg=at(*p)[0], lon_deg=at(*p)[1],
                        mission_type=MISSION_TYPE_FENCE) for k, p in enumerate(points)]


def circle(seq, command, east_m, north_m, radius_m):
    lat, lon = at(east_m, north_m)
    return MissionItem(seq, 5, command, param1=radius_m, lat_deg=lat, lon_deg=lon, mission_type=MISSION_TYPE_FENCE)


YARD = [(-17, -16), (27, -16), (27, 16), (-17, 16)]
MISSION = [MissionItem(1, 2, 178, param1=1, param2=1.5), waypoint(2, 0, 0), waypoint(3, 10, 0, command=82),
           MissionItem(4, 2, 20), waypoint(5, 0, 0)]


def test_positions_become_pois_in_order_fence_and_keep_outs_and_the_home_the_origin():
    fence = (polygon(0, 5001, YARD) + polygon(4, 5002, [(15, 8), (18, 8), (18, 11)]) +
             [circle(7, 5004, 5, 0, 0.5), MissionItem(8, 5, 5000, lat_deg=at(0, 0)[0], lon_deg=at(0, 0)[1])])
    doc = mission_from_items(MISSION, fence, source="yard.plan", home=ORIGIN)
    assert doc["mission"]["name"] == "yard" and doc["mission"]["speed_m_s"] == 1.5
    assert doc["mission"]["origin"] == {"lat": 44.4268, "lon": 26.1025, "alt_m": 80.0}
    # RTL is no place, and item 5 returns to item 2's spot: the same POI.
    assert [p["name"] for p in doc["poi"]] == ["wp2", "wp3"]
    assert [z["name"] for z in doc["keep_out"]] == ["fence4", "fence7"]
    mission = parse_mission(doc, "yard.plan")
    assert mission.poi("wp3").east_m == pytest.approx(10.0, abs=1e-6)
    assert [round(v, 6) for v in mission.fence.polygon_enu[1]] == [27.0, -16.0]
    assert mission.fence.keep_outs[1].circle_enu == pytest.approx((5.0, 0.0, 0.5), abs=1e-6)


def test_an_inclusion_circle_is_the_fence_and_names_are_kept():
    doc = mission_from_items([waypoint(1, 0, 0), waypoint(2, 10, 0)], [circle(0, 5003, 5, 0, 20)], source="x.plan",
                             names={1: "gate", 2: "shed"}, name="night round")
    mission = parse_mission(doc)
    assert [p.name for p in mission.pois] == ["gate", "shed"] and mission.name == "night round"
    assert mission.fence.contains(5, 17.5) and not mission.fence.contains(5, 19.5)
    assert "origin" not in doc["mission"] and doc["mission"]["speed_m_s"] == 1.0


@pytest.mark.parametrize("mission, fence, key, rule", [
    ([MissionItem(1, 2, 178, param2=2.0)], [], None, "no position items"),
    ([waypoint(1, 0, 0), waypoint(2, 5, 0, frame=1)], [], "item 2", "frame 1 (MAV_FRAME_LOCAL_NED) cannot be placed"),
    ([MissionItem(1, 3, 16)], [], "item 1", "has no position"),
    ([MissionItem(1, 3, 16, lat_deg=95.0, lon_deg=1.0)], [], "item 1", "not a place on Earth"),
    (MISSION, polygon(0, 5001, YARD)[:3], "fence item 0", "the polygon does not close: it declares 4 vertices "
                                                           "(param1) and ends after 3"),
    (MISSION, polygon(0, 5001, YARD[:2]), "fence item 0", "does not close: it declares 2 vertices"),
    (MISSION, polygon(0, 5001, YARD) + [circle(4, 5003, 0, 0, 30)], "fence item 4", "a second inclusion zone"),
    (MISSION, [circle(0, 5004, 10, 0.5, 1.0)], "fence item 0", "POI 'wp3' lies inside keep-out 'fence0'"),
    (MISSION, [circle(0, 5004, 3, 0, -1.0)], "fence item 0", "radius > 0"),
    (MISSION, [MissionItem(0, 5, 16, lat_deg=44.0, lon_deg=26.0)], "fence item 0", "not a fence vertex"),
    (MISSION, polygon(0, 5001, [(-4, -4), (4, -4), (4, 4), (-4, 4)]), "fence", "POI 'wp3' lies outside the fence"),
])
def test_a_bad_item_is_one_error_naming_the_source_the_item_and_the_rule(mission, fence, key, rule):
    with pytest.raises(MissionError) as info:
        mission_from_items(mission, fence, source="yard.plan")
    assert info.value.path == "yard.plan" and info.value.key == key and rule in info.value.rule, info.value
