"""The JSON Schema of mission files: made from the loader's own key declarations, committed, and refusing
what the loader refuses key by key."""

import copy
import dataclasses
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import jsonschema
import pytest

from companion import mission_format as fmt
from companion.cli import main
from companion.config import parse_mission
from companion.errors import MissionError

ROOT = Path(__file__).resolve().parent.parent
COMMITTED = ROOT / "schema" / "mission.schema.json"
EXAMPLES = sorted((ROOT / "config").glob("*.toml"))
DIRECTIVE = "#:schema "

ORIGIN = {"lat": 44.4268, "lon": 26.1025, "alt_m": 80.0}
POI_ENU = {"name": "A", "east_m": -5.0, "north_m": 0.0}
POI_GEO = {"name": "B", "lat": 44.4268, "lon": 26.10256}  # about 5 m east of the origin
# Two missions that between them give every declared key, each alternative once, and pass every rule.
FULL_ENU = {
    "mission": {"name": "t", "speed_m_s": 1.0, "visit_radius_m": 2.0, "seed": 1, "origin": ORIGIN},
    "poi": [POI_ENU, POI_GEO],
    "synthetic": [{"name": "S", "east_m": 0.0, "north_m": 8.0}],
    "schedule": {"kind": "custom", "cells": [["A", "B"], ["B", "S"]], "cell_time_s": "auto",
                 "synthetic_distance_m": [8.0, 15.0], "cell_end": "visits", "visits_per_cell": 2},
    "chaos": {"order": ["lorenz", "chen"], "segment_time_s": [30.0, 60.0],
              "lorenz": {"sigma": 10.0, "r": 28.0, "b": 8.0 / 3.0}, "chen": {"a": 35.0, "b": 3.0, "c": 28.0},
              "lateral_scale": 1.0, "equilibrium_jump": 0.001, "periodic_tolerance_m": 0.3},
    "fence": {"polygon_enu": [[-30.0, -30.0], [30.0, -30.0], [30.0, 30.0], [-30.0, 30.0]], "margin_m": 1.0},
    "vehicle": {"autopilot": "ardupilot", "connect": "udpin:0.0.0.0:14550", "setpoint_rate_hz": 10.0, "arm": True,
                "engage": "switch", "log_dir": "logs", "steering": "skid", "width_m": 0.6, "turn_radius_m": 1.5,
                "system_id": 2},
    "obstacles": {"trigger_distance_m": 2.0, "clear_distance_m": 4.0, "sector_deg": 60.0, "stale_s": 1.0,
                  "clearance_m": 0.5, "boxed_in_s": 60.0, "memory_s": 30.0},
    "keep_out": [{"name": "pond", "circle_enu": [15.0, -15.0, 2.0], "margin_m": 1.0}],
    "fleet": {"system_ids": [1, 2, 3], "separation_m": 3.0, "silence_s": 5.0},
    "sim": {"home": dict(ORIGIN), "frame": "skid", "obstacles": [{"circle_enu": [0.0, 20.0, 1.0]}],
            "sensors": "proximity"},
}
FULL_GEO = copy.deepcopy(FULL_ENU)
FULL_GEO["poi"] = [POI_GEO, POI_ENU]
FULL_GEO["synthetic"] = [{"name": "S", "lat": 44.426872, "lon": 26.1025}]  # about 8 m north of the origin
FULL_GEO["fence"] = {"polygon": [[44.42653, 26.10212], [44.42653, 26.10288], [44.42707, 26.10288],
                                 [44.42707, 26.10212]], "margin_m": 1.0}
FULL_GEO["sim"]["obstacles"] = [{"polygon_enu": [[10.0, 10.0], [12.0, 10.0], [12.0, 12.0]]}]
FULL_GEO["keep_out"] = [{"polygon": [[44.42692, 26.10230], [44.42692, 26.10234], [44.42695, 26.10232]]}]
# Keep-outs have four shapes: the other two, each in a copy of one of the full missions.
FULL_ENU_POLYGON = copy.deepcopy(FULL_ENU)
FULL_ENU_POLYGON["keep_out"] = [{"polygon_enu": [[15.0, 15.0], [18.0, 15.0], [18.0, 18.0]]}]
FULL_GEO_CIRCLE = copy.deepcopy(FULL_GEO)
FULL_GEO_CIRCLE["keep_out"] = [{"circle": [44.42665, 26.10265, 2.0]}]
BASES = (FULL_ENU, FULL_GEO, FULL_ENU_POLYGON, FULL_GEO_CIRCLE)
BASE_IDS = ("enu", "geo", "enu-keep-out-polygon", "geo-keep-out-circle")

VALIDATOR = jsonschema.Draft7Validator(fmt.json_schema())


def declared(table: fmt.Table, where: tuple = ()):
    """(where, key) for every key under `table`, where = the path of the key's table in a document."""
    for key in table.keys:
        yield where, key
        if isinstance(key, fmt.Table):
            yield from declared(key, where + (key.name,))
        elif isinstance(key, fmt.TableArray):
            yield from declared(key.table, where + (key.name, 0))


def dotted(where: tuple, name: str) -> str:
    out = ""
    for step in where + (name,):
        out += f"[{step}]" if isinstance(step, int) else (f".{step}" if out else step)
    return out


def at(doc: dict, where: tuple):
    for step in where:
        doc = doc[step]
    return doc


def base_with(where: tuple, name: str) -> dict:
    """A copy of the first full mission giving the key, else of the first (for keys no full mission gives)."""
    for base in BASES:
        if name in at(base, where):
            return copy.deepcopy(base)
    return copy.deepcopy(BASES[0])


def outside(number: fmt.Number) -> list[tuple[float, str]]:
    """Values just outside each bound, with the bound as the loader words it."""
    cases = []
    if number.gt is not None:
        cases.append((number.gt, f"> {number.gt:g}"))
    if number.ge is not None:
        cases.append((number.ge - 1.0, f">= {number.ge:g}"))
    if number.le is not None:
        cases.append((number.le + 1.0, f"<= {number.le:g}"))
    return cases


def bad_values(key: fmt.Key, current) -> list[tuple[object, str]]:
    """(value, a part of the loader's rule) for values each key's own declaration refuses."""
    wrong_type = "x" if isinstance(key, (fmt.Table, fmt.TableArray)) else {"zz": 1}
    cases = [(wrong_type, "must be")]
    if isinstance(key, fmt.Range):
        cases += [([v, v], rule) for v, rule in outside(key)]
    elif isinstance(key, fmt.Number):
        cases += outside(key)
    elif isinstance(key, fmt.Integer):
        cases.append((key.ge - 1, f">= {key.ge}"))
        if key.le is not None:
            cases.append((key.le + 1, f"<= {key.le}"))
    elif isinstance(key, fmt.IntegerList):
        cases += [([key.ge - 1], "must be a non-empty array"), ([key.le + 1], "must be a non-empty array")]
    elif isinstance(key, fmt.String):
        cases.append(("", "non-empty"))
        if key.choices:
            cases.append(("zz-no-such-choice", "must be one of"))
    elif isinstance(key, fmt.ChoiceList):
        cases.append((["zz"], "must be a non-empty array"))
    elif isinstance(key, fmt.NamePairs):
        cases.append(([["A"]], "must be a pair"))
    elif isinstance(key, fmt.Tuple):
        for i, member in enumerate(key.members):
            for v, rule in outside(member):
                cases.append((current[:i] + [v] + current[i + 1:], rule))
    elif isinstance(key, fmt.Polygon):
        cases.append((current[:2], "at least 3"))
        for i, member in enumerate(key.vertex.members):
            for v, rule in outside(member):
                vertex = current[0][:i] + [v] + current[0][i + 1:]
                cases.append(([vertex] + current[1:], rule))
    return cases


CASES = [pytest.param(where, key, value, rule, id=f"{dotted(where, key.name)}={value!r}")
         for where, key in declared(fmt.MISSION_FILE)
         for value, rule in bad_values(key, at(base_with(where, key.name), where).get(key.name))]


def test_the_committed_schema_is_the_generated_one(capsys):
    assert main(["schema"]) == 0
    assert capsys.readouterr().out == COMMITTED.read_text(encoding="utf-8"), \
        "schema/mission.schema.json is stale: run `chaos-patrol schema --out schema/mission.schema.json`"


def test_schema_out_writes_the_file_and_a_bad_path_is_one_line(tmp_path, capsys):
    assert main(["schema", "--out", str(tmp_path / "s.json")]) == 0
    assert (tmp_path / "s.json").read_text(encoding="utf-8") == COMMITTED.read_text(encoding="utf-8")
    assert main(["schema", "--out", str(tmp_path / "no-dir" / "s.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--out" in err


def test_the_schema_is_a_valid_draft_07_schema():
    schema = json.loads(COMMITTED.read_text(encoding="utf-8"))
    assert schema["$schema"] == "http://json-schema.org/draft-07/schema#"
    jsonschema.Draft7Validator.check_schema(schema)


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_every_example_names_the_schema_and_validates_against_it(path):
    first = path.read_text(encoding="utf-8").splitlines()[0]
    assert first.startswith(DIRECTIVE)
    assert (path.parent / first[len(DIRECTIVE):]).resolve() == COMMITTED
    VALIDATOR.validate(tomllib.loads(path.read_text(encoding="utf-8")))


@pytest.mark.parametrize("base", BASES, ids=BASE_IDS)
def test_the_full_missions_pass_the_loader_and_the_schema(base):
    parse_mission(copy.deepcopy(base))
    VALIDATOR.validate(base)


def test_every_declared_key_is_in_the_schema_with_its_description_and_default():
    for where, key in declared(fmt.MISSION_FILE):
        node = fmt.json_schema()
        for step in where:
            node = node["properties"][step] if isinstance(step, str) else node["items"]
        prop = node["properties"][key.name]
        assert prop["description"] == key.description
        if key.default is not None:
            assert prop["default"] == json.loads(json.dumps(key.default))
            assert jsonschema.Draft7Validator(prop).is_valid(prop["default"]), dotted(where, key.name)


@pytest.mark.parametrize("where, key, value, rule", CASES)
def test_a_value_the_loader_refuses_the_schema_refuses(where, key, value, rule):
    doc = base_with(where, key.name)
    at(doc, where)[key.name] = value
    with pytest.raises(MissionError) as info:
        parse_mission(copy.deepcopy(doc))
    assert info.value.key.startswith(dotted(where, key.name)) and rule in info.value.rule, info.value
    assert not VALIDATOR.is_valid(doc)


# (where, table) for every table a mission can hold, an array's by its first entry.
TABLES = [pytest.param(where + (key.name,), key, id=dotted(where, key.name))
          for where, key in declared(fmt.MISSION_FILE) if isinstance(key, fmt.Table)]
TABLES += [pytest.param(where + (key.name, 0), key.table, id=dotted(where, key.name) + "[0]")
           for where, key in declared(fmt.MISSION_FILE) if isinstance(key, fmt.TableArray)]
EXCLUSIVE = [case for case in TABLES if case.values[1].alternatives]


@pytest.mark.parametrize("where, table", TABLES)
def test_an_unknown_key_is_refused_by_both_in_every_table(where, table):
    doc = copy.deepcopy(BASES[0])
    at(doc, where)["zz_unknown"] = 1
    with pytest.raises(MissionError, match="unknown key"):
        parse_mission(copy.deepcopy(doc))
    assert not VALIDATOR.is_valid(doc)
    assert not VALIDATOR.is_valid({**BASES[0], "zz_section": {}})


@pytest.mark.parametrize("where, table", EXCLUSIVE)
def test_keys_that_exclude_each_other_are_refused_by_both_together_and_when_none_is_given(where, table):
    for base in BASES:
        given = at(base, where)
        (group,) = [g for g in table.alternatives if g[0] in given]
        full = dict(given)
        for g in table.alternatives:
            if g != group:  # the other group's keys, from a full mission that gives them
                other = next(b for b in BASES if g[0] in at(b, where))
                full.update({k: at(other, where)[k] for k in g})
        for entries in (full, {k: v for k, v in given.items() if k not in group}):
            doc = copy.deepcopy(base)
            at(doc, where[:-1])[where[-1]] = entries
            with pytest.raises(MissionError) as info:
                parse_mission(copy.deepcopy(doc))
            assert info.value.rule == table.alternatives_rule
            assert not VALIDATOR.is_valid(doc)


def test_a_bound_changed_in_the_declaration_changes_the_loader_and_the_schema(monkeypatch):
    def with_width_bound(table: fmt.Table) -> fmt.Table:
        keys = tuple(dataclasses.replace(k, gt=1.0) if (table.name, k.name) == ("vehicle", "width_m")
                     else with_width_bound(k) if isinstance(k, fmt.Table) else k for k in table.keys)
        return dataclasses.replace(table, keys=keys)

    monkeypatch.setattr(fmt, "MISSION_FILE", with_width_bound(fmt.MISSION_FILE))
    doc = copy.deepcopy(FULL_ENU)
    doc["vehicle"]["width_m"] = 0.8
    with pytest.raises(MissionError, match="must be > 1, got 0.8"):
        parse_mission(copy.deepcopy(doc))
    assert fmt.json_schema()["properties"]["vehicle"]["properties"]["width_m"]["exclusiveMinimum"] == 1.0
    assert not jsonschema.Draft7Validator(fmt.json_schema()).is_valid(doc)


def test_the_format_module_imports_nothing_heavy():
    code = ("import sys, companion.mission_format; "
            "print(sorted({m.split('.')[0] for m in sys.modules} & "
            "{'numpy', 'scipy', 'shapely', 'pyproj', 'matplotlib', 'mavsdk', 'pymavlink'}))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert proc.stdout.strip() == "[]", proc.stderr
