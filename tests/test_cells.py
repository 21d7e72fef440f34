import math

import numpy as np
import pytest

from companion.cells import (AUTO_CELL_TIME_MARGIN, MAXENT_CELL_TIME_MARGIN, Handover, Schedule, build_cells,
                             cell_time_s, min_cell_time_s, shares_one_poi)
from helpers import five_poi_mission, two_poi_mission


def names(cells):
    return [(a.name, b.name) for a, b in cells]


def test_chain_is_pseudocode_1():
    assert names(build_cells(five_poi_mission("chain"))) == [("POI1", "POI2"), ("POI2", "POI3"), ("POI3", "POI4"),
                                                            ("POI4", "POI5")]


def test_ring_closes_the_chain_like_figure_10():
    cells = names(build_cells(five_poi_mission("ring")))
    assert cells[-1] == ("POI5", "POI1") and len(cells) == 5


def test_schedule_repeats_the_ring_from_the_first_cell():
    s = Schedule(five_poi_mission("ring"), np.random.default_rng(0))
    labels = [s.current.label] + [s.advance().label for _ in range(6)]
    assert labels == ["POI1-POI2", "POI2-POI3", "POI3-POI4", "POI4-POI5", "POI5-POI1", "POI1-POI2", "POI2-POI3"]
    assert s.cycle_length == 5


def test_random_schedule_hands_over_through_a_shared_poi():
    m = five_poi_mission("random")
    assert len(build_cells(m)) == 10
    s = Schedule(m, np.random.default_rng(4))
    prev = s.current
    seen = set()
    for _ in range(200):
        cell = s.advance()
        assert len({cell.a.name, cell.b.name} & {prev.a.name, prev.b.name}) == 1
        seen.add(cell.label)
        prev = cell
    assert len(seen) == 10  # every pair comes up


def test_custom_schedule_keeps_the_given_order():
    m = two_poi_mission(poi=[{"name": n, "east_m": e, "north_m": 0.0} for n, e in (("A", 0), ("B", 10), ("C", 20))],
                        schedule={"kind": "custom", "cells": [["C", "A"], ["A", "B"]]})
    s = Schedule(m, np.random.default_rng(0))
    assert [s.current.label, s.advance().label, s.advance().label] == ["C-A", "A-B", "C-A"]


def test_auto_cell_time_is_a_margin_above_the_bound_of_2_8():
    m = five_poi_mission()
    for a, b in build_cells(m):
        bound = 15.0 * math.hypot(b.east_m - a.east_m, b.north_m - a.north_m) / m.speed_m_s
        assert min_cell_time_s(a, b, m.speed_m_s) == pytest.approx(bound)
        assert cell_time_s(m, a, b) >= AUTO_CELL_TIME_MARGIN * bound


def test_explicit_cell_time_is_used_for_every_cell():
    s = Schedule(two_poi_mission(schedule={"cell_time_s": 400.0}), np.random.default_rng(0))
    assert s.current.time_s == 400.0


def test_single_poi_gets_a_synthetic_partner_inside_the_fence_that_moves():
    m = two_poi_mission(poi=[{"name": "Gate", "east_m": 0.0, "north_m": 0.0}],
                        schedule={"synthetic_distance_m": [8.0, 15.0]},
                        fence={"polygon_enu": [[-12, -12], [12, -12], [12, 12], [-12, 12]], "margin_m": 1.0})
    s = Schedule(m, np.random.default_rng(8))
    partners = set()
    for _ in range(30):
        cell = s.current
        assert cell.a.name == "Gate" and cell.b.synthetic
        d = math.hypot(cell.b.east_m, cell.b.north_m)
        assert 8.0 - 1e-9 <= d <= 15.0
        assert max(abs(cell.b.east_m), abs(cell.b.north_m)) < 11.0
        partners.add((round(cell.b.east_m, 3), round(cell.b.north_m, 3)))
        s.advance()
    assert len(partners) == 30


def test_detour_brings_in_a_synthetic_poi_and_two_cells():
    s = Schedule(two_poi_mission(), np.random.default_rng(1))
    poi = s.insert_detour()
    first, second, back = s.advance(), s.advance(), s.advance()
    assert (first.a.name, first.b.name) == ("A", poi.name)
    assert (second.a.name, second.b.name) == (poi.name, "B")
    assert back.label == "A-B"


def test_a_detour_while_b_is_overdue_takes_its_cell_first():
    s = Schedule(two_poi_mission(), np.random.default_rng(1))
    poi = s.insert_detour(b_first=True)
    first, second, back = s.advance(), s.advance(), s.advance()
    assert (first.a.name, first.b.name) == (poi.name, "B")
    assert (second.a.name, second.b.name) == ("A", poi.name)
    assert back.label == "A-B"


def test_auto_cell_time_of_maxent_and_of_cells_that_end_on_visits():
    maxent = five_poi_mission("maxent")
    visits = five_poi_mission("ring", schedule={"cell_end": "visits"})
    for a, b in build_cells(maxent):
        bound = min_cell_time_s(a, b, 1.0)
        assert bound * MAXENT_CELL_TIME_MARGIN <= cell_time_s(maxent, a, b) < bound * MAXENT_CELL_TIME_MARGIN + 1
    for a, b in build_cells(visits):
        assert min_cell_time_s(a, b, 1.0) <= cell_time_s(visits, a, b) < min_cell_time_s(a, b, 1.0) + 1


def test_maxent_keeps_the_poi_it_is_handed():
    m = five_poi_mission("maxent")
    s = Schedule(m, np.random.default_rng(3))
    prev = s.current
    for i in range(100):
        kept = prev.a.name if i % 2 else prev.b.name
        cell = s.advance(Handover(kept, {p.name: 10.0 for p in m.pois}))
        assert kept in (cell.a.name, cell.b.name)
        assert shares_one_poi((cell.a, cell.b), (prev.a, prev.b))
        prev = cell


def test_maxent_favours_the_poi_that_has_waited_longest():
    m = five_poi_mission("maxent")
    picks = {"tilted": 0, "flat": 0}
    for label, idle in (("tilted", {"POI3": 10.0, "POI4": 10.0, "POI5": 900.0}), ("flat", {})):
        s = Schedule(m, np.random.default_rng(5))  # starts in POI1-POI2
        for _ in range(300):
            s._position = 0
            cell = s.advance(Handover("POI1", idle))
            picks[label] += "POI5" in (cell.a.name, cell.b.name)
    assert picks["tilted"] > 0.9 * 300
    assert picks["flat"] < 0.5 * 300


def test_maxent_schedule_has_no_cycle():
    assert Schedule(five_poi_mission("maxent"), np.random.default_rng(0)).cycle_length is None
