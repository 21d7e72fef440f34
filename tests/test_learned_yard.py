import json
import math

import pytest
import shapely

from companion.cells import Poi
from companion.learned_yard import (CELL_M, FORGET_LOOKS, SIGHTING_GAP_S, LearnedYard,
                                    cells_from_record, plan_area, shapes, to_record)
from companion.obstacles import ObstacleView
from companion.runtime import learned_store
from companion.runtime.learned_store import LearnedStore
from geo.enu import GeoPoint, LocalFrame
from geo.fence import Fence

POST = (5.0, 0.0)  # a post 5 m east of the origin
FRAME = LocalFrame(GeoPoint(44.4268, 26.1025, 80.0))


def _look(view, yard, t_s, east_m, north_m, range_cm=None):
    """A forward rangefinder on a rover at (east, north) facing the post: its return, or range_cm."""
    yaw = math.atan2(POST[1] - north_m, POST[0] - east_m)
    distance_cm = round(100 * math.dist(POST, (east_m, north_m))) if range_cm is None else range_cm
    yard.observe(view.distance_sensor(t_s, 0, 0, distance_cm, 20, 1200), east_m, north_m, yaw)


def _poi(name, east_m, north_m):
    return Poi(name, east_m, north_m, 0.0, 0.0, False)


def _learned_post(view):
    """A yard that has seen the post on three passes, each from another place, SIGHTING_GAP_S apart."""
    yard = LearnedYard()
    for k, (east, north) in enumerate([(1.0, 0.0), (5.0, -3.0), (8.0, 1.0)]):
        assert not yard.learned_cells, f"learned after {k} pass(es)"
        _look(view, yard, k * SIGHTING_GAP_S, east, north)
    return yard


def test_one_return_and_one_long_stare_learn_nothing():
    view, yard = ObstacleView(2.0, 4.0, 60.0, 1.0), LearnedYard()
    _look(view, yard, 0.0, 1.0, 0.0)
    assert not yard.learned_cells
    # A minute at 10 Hz from one place: the same look repeated, not the post seen again.
    for k in range(600):
        _look(view, yard, 0.1 * k, 1.0, 0.0)
    assert not yard.learned_cells and yard.revision == 0
    # Seen from elsewhere but too soon after: still one pass.
    _look(view, yard, 61.0, 5.0, -3.0)
    _look(view, yard, 62.0, 8.0, 1.0)
    assert not yard.learned_cells


def test_returns_at_one_place_on_repeated_passes_learn_an_obstacle_there():
    view = ObstacleView(2.0, 4.0, 60.0, 1.0)
    yard = _learned_post(view)
    assert yard.learned_cells and yard.revision == 1
    (outline,) = shapes(yard.learned_cells)
    assert outline.distance(shapely.Point(POST)) < CELL_M  # where the post is ...
    assert outline.area < 4 * CELL_M ** 2  # ... and no wider than the few cells the returns fell in


def test_ground_seen_free_forgets_what_was_learned():
    # The cart moved: the beams now reach 10 m where it stood.
    view = ObstacleView(2.0, 4.0, 60.0, 1.0)
    yard = _learned_post(view)
    for k in range(FORGET_LOOKS - 1):
        _look(view, yard, 100.0 + k, 1.0, 0.0, range_cm=1000)
    assert yard.learned_cells, "forgotten before FORGET_LOOKS clear looks"
    _look(view, yard, 100.0 + FORGET_LOOKS, 1.0, 0.0, range_cm=1000)
    assert not yard.learned_cells and yard.revision == 2


def test_a_return_between_clear_looks_keeps_the_obstacle():
    view = ObstacleView(2.0, 4.0, 60.0, 1.0)
    yard = _learned_post(view)
    for k in range(3 * FORGET_LOOKS):
        _look(view, yard, 100.0 + k, 1.0, 0.0, range_cm=1000 if k % 2 else None)
    assert yard.learned_cells


def test_clear_looks_count_once_a_second_not_per_message():
    view = ObstacleView(2.0, 4.0, 60.0, 1.0)
    yard = _learned_post(view)
    for k in range(50):  # five seconds at 10 Hz would be 50 looks; they are 5
        _look(view, yard, 100.0 + 0.02 * k, 1.0, 0.0, range_cm=1000)
    assert yard.learned_cells


def test_a_learned_obstacle_over_a_poi_or_cutting_the_fence_is_dropped_and_said_so():
    square = [(-10.0, -10.0), (20.0, -10.0), (20.0, 10.0), (-10.0, 10.0)]
    fence = Fence(square, 1.0)
    post = shapely.box(11.9, 2.9, 12.1, 3.1)
    area = plan_area(fence, [_poi("A", 0.0, 0.0), _poi("B", 12.5, 3.0)], [post])
    assert not area.learned and area.fence is fence
    assert "covers POI 'B'" in area.dropped[0]
    wall = shapely.box(4.9, -10.0, 5.1, 10.0)  # across the whole yard
    area = plan_area(fence, [_poi("A", 0.0, 0.0), _poi("B", 10.0, 0.0)], [wall, post])
    assert [z.learned for z in area.learned] == [True]
    assert "cuts the fence into 2 pieces" in area.dropped[0]
    assert not area.fence.contains(12.0, 3.5) and area.fence.contains(12.0, 6.0)  # planned round, with the margin
    # Without a fence the learned obstacles make an area of their own.
    assert plan_area(None, [_poi("A", 0.0, 0.0)], [post]).fence.contains(-100.0, 0.0)


def test_a_learned_obstacle_closing_the_way_between_a_cells_pois_is_left_to_the_range_sensors():
    # The wall world: a wall across the line from A to B, its ends 4 and 9 m off it, seen in two pieces.
    # Planned round, it would turn back every lobe switch of the cell's path: A was never visited again in
    # ten minutes.
    fence = Fence([(-17.0, -16.0), (27.0, -16.0), (27.0, 16.0), (-17.0, 16.0)], 2.0)
    a, b = _poi("A", 0.0, 0.0), _poi("B", 10.0, 0.0)
    pieces = [shapely.box(4.8, -9.0, 5.2, -2.0), shapely.box(4.8, -1.0, 5.2, 4.0)]
    post = shapely.box(14.5, 4.5, 15.5, 5.5)
    area = plan_area(fence, [a, b], pieces + [post], [(a, b)])
    assert [z.name for z in area.learned] == ["learned obstacle at (15.0, 5.0)"]
    assert area.dropped == ("learned obstacle at (5.0, -5.5) and 1 touching it: not planned round, grown by 2 m "
                            "it closes the way between 'A' and 'B'; the range sensors keep to it",)
    # A post on the line leaves a way round it on either side.
    assert plan_area(fence, [a, b], [shapely.box(4.5, -0.5, 5.5, 0.5)], [(a, b)]).learned


def test_the_record_round_trips_and_keeps_cells_in_place_when_the_origin_moves():
    cells = frozenset({(20, 0), (20, -1), (21, 0), (-3, 7)})
    record = json.loads(json.dumps(to_record(cells, FRAME, "yard")))
    assert cells_from_record(record, FRAME) == cells
    moved = LocalFrame(GeoPoint(44.4268, 26.1026, 80.0))  # about 8 m east
    east, _, _ = moved.to_enu(*FRAME.to_geodetic(5.125, 0.125)[:2])
    assert (math.floor(east / CELL_M), 0) in cells_from_record(record, moved)


@pytest.mark.parametrize("text, rule", [('{"version": 1, "cells_lat_lon": [[44.4, 26.1], [44.4', "not JSON"),
                                        ("[1, 2]", "not a JSON object"), ('{"version": 7}', "version"),
                                        ('{"version": 1, "cells_lat_lon": [[44.4, "x"]]}', "cells_lat_lon"),
                                        ('{"version": 1, "cells_lat_lon": [[95.0, 26.1]]}', "out of range"),
                                        (b"\xff\xfe", "cannot read")])
def test_a_torn_or_corrupt_file_is_one_line_and_ignored(tmp_path, text, rule):
    store = LearnedStore(tmp_path, "yard")
    if isinstance(text, bytes):
        store.path.write_bytes(text)
    else:
        store.path.write_text(text, encoding="utf-8")
    cells, problem = store.load(FRAME)
    assert cells == frozenset()
    assert rule in problem and str(store.path) in problem and "\n" not in problem


def test_the_store_round_trips_and_a_crash_mid_write_leaves_the_last_file(tmp_path, monkeypatch):
    store = LearnedStore(tmp_path, "yard 1/a")
    assert store.path.name == "learned-yard-yard-1-a.json"
    assert store.load(FRAME) == (frozenset(), None)  # nothing learned yet
    first = frozenset({(20, 0), (21, 0)})
    store.save(first, FRAME)
    assert store.load(FRAME) == (first, None)

    def power_cut(src, dst):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(learned_store.os, "replace", power_cut)
    with pytest.raises(OSError):
        store.save(frozenset({(1, 1)}), FRAME)
    assert store.load(FRAME) == (first, None)  # the half-done write left the old file whole


