import pytest

from companion.fleet import FleetPicture, PeerIntent, PeerPosition, mission_digest
from helpers import five_poi_mission, two_poi_mission

FENCE = {"polygon_enu": [[-20.0, -10.0], [20.0, -10.0], [20.0, 10.0], [-20.0, 10.0]], "margin_m": 1.0}


def picture(mission=None, own=1, members=(1, 2, 3), silence_s=5.0):
    mission = mission or five_poi_mission("maxent")
    return FleetPicture(own, frozenset(members), mission.pois, mission.visit_radius_m, silence_s,
                        mission_digest(mission))


def at(t_s, sid, east_m, north_m):
    return PeerPosition(t_s, sid, east_m, north_m, 0.0, 1.0)


def drive(pic, sid, points):
    for t_s, east_m, north_m in points:
        pic.on_peer_position(at(t_s, sid, east_m, north_m))


# POI1 is at (-5, 0): a pass from 10 m west through it to 5 m east of it (short of POI2), one point a second.
PASS_POI1 = [(float(i), -15.0 + i, 0.0) for i in range(16)]


def test_digest_is_the_same_for_the_same_ground_and_differs_otherwise():
    a = mission_digest(two_poi_mission(fence=FENCE))
    assert a == mission_digest(two_poi_mission(fence=FENCE))
    assert 0 <= a < 2 ** 32
    moved = two_poi_mission(poi=[{"name": "A", "east_m": -5.0, "north_m": 0.02},
                                 {"name": "B", "east_m": 5.0, "north_m": 0.0}], fence=FENCE)
    renamed = two_poi_mission(poi=[{"name": "A", "east_m": -5.0, "north_m": 0.0},
                                   {"name": "C", "east_m": 5.0, "north_m": 0.0}], fence=FENCE)
    wider = two_poi_mission(fence=FENCE | {"margin_m": 2.0})
    unfenced = two_poi_mission()
    assert len({a, mission_digest(moved), mission_digest(renamed), mission_digest(wider),
                mission_digest(unfenced)}) == 5


def test_digest_ignores_a_sub_centimetre_difference_and_the_rest_of_the_file():
    nudged = two_poi_mission(poi=[{"name": "A", "east_m": -5.0, "north_m": 0.001},
                                  {"name": "B", "east_m": 5.0, "north_m": 0.0}])
    assert mission_digest(nudged) == mission_digest(two_poi_mission())
    assert mission_digest(two_poi_mission(mission={"speed_m_s": 2.0})) == mission_digest(two_poi_mission())


def test_digest_does_not_depend_on_the_origin_the_pois_are_given_about():
    base = two_poi_mission(poi=[{"name": "A", "lat": 44.0001, "lon": 26.0001},
                                {"name": "B", "lat": 44.0002, "lon": 26.0002}])
    shifted = two_poi_mission(mission={"origin": {"lat": 44.0005, "lon": 26.0005}},
                              poi=[{"name": "A", "lat": 44.0001, "lon": 26.0001},
                                   {"name": "B", "lat": 44.0002, "lon": 26.0002}])
    assert mission_digest(base) == mission_digest(shifted)


def test_a_peer_is_live_for_silence_s_after_its_last_position():
    pic = picture()
    pic.on_peer_position(at(10.0, 2, 0.0, 0.0))
    pic.on_peer_position(at(12.0, 3, 1.0, 1.0))
    assert [p.system_id for p in pic.peers(14.0)] == [2, 3]
    assert [p.system_id for p in pic.peers(16.0)] == [3]
    assert pic.peers(17.5) == []
    pic.on_peer_position(at(20.0, 2, 2.0, 0.0))  # heard again: back in the picture
    assert [(p.system_id, p.east_m) for p in pic.peers(20.0)] == [(2, 2.0)]


def test_own_and_stranger_positions_are_ignored():
    pic = picture()
    pic.on_peer_position(at(1.0, 1, 0.0, 0.0))
    pic.on_peer_position(at(1.0, 7, 0.0, 0.0))
    assert pic.peers(1.0) == []


def test_an_older_position_than_the_latest_is_ignored():
    pic = picture()
    pic.on_peer_position(at(5.0, 2, 3.0, 0.0))
    pic.on_peer_position(at(4.0, 2, -5.0, 0.0))
    assert pic.peers(5.0)[0].east_m == 3.0
    assert pic.last_visit_end_s(5.0) == {}


def test_held_pois_are_the_live_peers_announced_cells_on_the_same_mission():
    mission = five_poi_mission("maxent")
    digest = mission_digest(mission)
    pic = picture(mission)
    pic.on_peer_position(at(0.0, 2, 0.0, 0.0))
    pic.on_peer_intent(PeerIntent(0.0, 2, ("POI1", "POI2"), digest))
    pic.on_peer_position(at(0.0, 3, 0.0, 0.0))
    pic.on_peer_intent(PeerIntent(0.0, 3, ("POI2", "POI4"), digest ^ 1))  # another mission
    pic.on_peer_intent(PeerIntent(0.0, 1, ("POI3", "POI5"), digest))  # our own
    pic.on_peer_intent(PeerIntent(0.0, 9, ("POI3", "POI5"), digest))  # not a member
    assert pic.held_pois(1.0) == {"POI1", "POI2"}
    pic.on_peer_intent(PeerIntent(2.0, 2, ("POI2", "S-detour1"), digest))  # a synthetic POI holds nothing
    assert pic.held_pois(2.0) == {"POI2"}


def test_a_silent_peers_cell_returns_to_the_pool():
    mission = five_poi_mission("maxent")
    pic = picture(mission)
    pic.on_peer_intent(PeerIntent(0.0, 2, ("POI1", "POI2"), mission_digest(mission)))
    assert pic.held_pois(0.0) == frozenset()  # announced, but its autopilot was never heard
    pic.on_peer_position(at(0.0, 2, 0.0, 0.0))
    assert pic.held_pois(5.0) == {"POI1", "POI2"}
    assert pic.held_pois(5.5) == frozenset()
    pic.on_peer_position(at(6.0, 2, 0.0, 0.0))  # still driving, but no longer announcing
    assert pic.held_pois(6.0) == frozenset()


def test_last_visit_end_follows_the_visit_rule_of_metrics():
    pic = picture()
    drive(pic, 2, PASS_POI1)
    # Inside 2 m from t = 9 s, out past 4 m (twice the radius) at t = 15 s.
    assert pic.last_visit_end_s(20.0) == {"POI1": 15.0}


def test_a_live_peer_inside_a_visit_watches_the_poi_now():
    pic = picture()
    drive(pic, 2, PASS_POI1[:12])  # stops at (-4, 0), inside
    assert pic.last_visit_end_s(12.0) == {"POI1": 12.0}
    assert pic.last_visit_end_s(30.0) == {"POI1": 11.0}  # fell silent there: left when last heard


def test_the_latest_visit_end_over_all_peers_counts_even_a_silent_ones():
    pic = picture()
    drive(pic, 2, PASS_POI1)
    drive(pic, 3, [(t + 30.0, e, n) for t, e, n in PASS_POI1])
    assert pic.last_visit_end_s(100.0) == {"POI1": 45.0}
    assert pic.peers(100.0) == []


def test_a_peer_starting_on_a_poi_has_not_visited_it():
    pic = picture()
    drive(pic, 2, PASS_POI1[10:])  # starts at (-5, 0)
    assert pic.last_visit_end_s(30.0) == {}


@pytest.mark.parametrize("silence_s", [0.5, 5.0])
def test_silence_is_judged_on_the_callers_clock(silence_s):
    pic = picture(silence_s=silence_s)
    pic.on_peer_position(at(100.0, 2, 0.0, 0.0))
    assert len(pic.peers(100.0 + silence_s)) == 1
    assert pic.peers(100.0 + silence_s + 0.01) == []
