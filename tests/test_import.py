"""`chaos-patrol import`: QGroundControl plans and Mission Planner files into a mission file; `plan
--qgc-plan` back into a plan; bad input one line, exit 2, nothing written."""

import json

import pytest

from companion.cli import main
from companion.config import load_mission
from tests.test_keep_outs import MISSION, write

QGC_PLAN = {  # as QGroundControl 4 saves a rover plan: a takeoff-less mission, a fence, an exclusion circle
    "fileType": "Plan", "groundStation": "QGroundControl", "version": 1,
    "geoFence": {"version": 2, "breachReturn": [44.4268, 26.1025, 80.0],
                 "circles": [{"circle": {"center": [44.42680, 26.102562], "radius": 0.5}, "inclusion": False,
                              "version": 1}],
                 "polygons": [{"inclusion": True, "version": 1, "polygon": [
                     [44.42666, 26.10229], [44.42666, 26.10284], [44.42694, 26.10284], [44.42694, 26.10229]]}]},
    "mission": {"cruiseSpeed": 15, "firmwareType": 3, "globalPlanAltitudeMode": 1, "hoverSpeed": 5,
                "plannedHomePosition": [44.4268, 26.1025, 80.0], "vehicleType": 10, "version": 2,
                "items": [
                    {"autoContinue": True, "command": 178, "doJumpId": 1, "frame": 2,
                     "params": [1, 1.2, -1, 0, 0, 0, 0], "type": "SimpleItem"},
                    {"AMSLAltAboveTerrain": None, "Altitude": 0, "AltitudeMode": 1, "autoContinue": True,
                     "command": 16, "doJumpId": 2, "frame": 3, "params": [0, 0, 0, None, 44.4268, 26.1025, 0],
                     "type": "SimpleItem"},
                    {"AMSLAltAboveTerrain": None, "Altitude": 0, "AltitudeMode": 1, "autoContinue": True,
                     "command": 16, "doJumpId": 3, "frame": 3, "params": [0, 0, 0, None, 44.4268, 26.102625, 0],
                     "type": "SimpleItem"},
                    {"autoContinue": True, "command": 20, "doJumpId": 4, "frame": 2, "params": [0] * 7,
                     "type": "SimpleItem"}]},
    "rallyPoints": {"points": [], "version": 2},
}
WPL = ("QGC WPL 110\n"
       "0\t1\t0\t16\t0\t0\t0\t0\t44.4268\t26.1025\t80.0\t1\n"
       "1\t0\t3\t16\t0\t0\t0\t0\t44.4268\t26.1025\t0\t1\n"
       "2\t0\t3\t16\t0\t0\t0\t0\t44.4268\t26.102625\t0\t1\n")
FEN = ("#saved by Mission Planner\n44.4268 26.1025\n44.42666 26.10229\n44.42666 26.10284\n44.42694 26.10284\n"
       "44.42694 26.10229\n44.42666 26.10229\n")
POLY = "#saved by Mission Planner\n44.42685 26.10260\n44.42685 26.10265\n44.42688 26.10265\n"


def test_a_qgc_plan_becomes_a_mission_that_validates(tmp_path, capsys):
    (tmp_path / "yard.plan").write_text(json.dumps(QGC_PLAN))
    out = tmp_path / "m.toml"
    assert main(["import", str(tmp_path / "yard.plan"), "--out", str(out)]) == 0
    text = out.read_text()
    assert text.startswith("# Imported by `chaos-patrol import` from the QGroundControl plan")
    m = load_mission(out)
    assert [p.name for p in m.pois] == ["wp2", "wp3"] and m.speed_m_s == 1.2 and m.name == "yard"
    assert (m.origin.lat_deg, m.origin.lon_deg, m.origin.alt_m) == (44.4268, 26.1025, 80.0)
    assert m.poi("wp3").east_m == pytest.approx(9.95, abs=0.01)
    assert m.fence.fenced and len(m.fence.polygon_enu) == 4 and m.fence.margin_m == 1.0  # the default
    (zone,) = m.fence.keep_outs
    assert zone.circle_enu[2] == 0.5 and zone.name == "fence4"
    assert m.schedule.kind == "ring" and not m.obstacles.given  # defaults, as documented


def test_mission_planner_waypoints_fence_and_polygon_files(tmp_path):
    for name, text in (("y.waypoints", WPL), ("y.fen", FEN), ("shed.poly", POLY)):
        (tmp_path / name).write_text(text)
    out = tmp_path / "m.toml"
    assert main(["import", str(tmp_path / "y.waypoints"), "--fence", str(tmp_path / "y.fen"), "--keep-out",
                 str(tmp_path / "shed.poly"), "--out", str(out), "--speed", "0.8"]) == 0
    m = load_mission(out)
    assert [p.name for p in m.pois] == ["wp1", "wp2"] and m.speed_m_s == 0.8 and m.origin.alt_m == 80.0
    assert len(m.fence.polygon_enu) == 4  # the return point and the closing vertex are not vertices
    assert len(m.fence.keep_outs[0].polygon_enu) == 3


def test_import_of_an_export_gives_the_same_mission(tmp_path):
    path = write(tmp_path, MISSION + '\n[[keep_out]]\nname = "post"\ncircle_enu = [5.0, 0.0, 0.5]\n'
                                     '\n[[keep_out]]\nname = "shed"\npolygon_enu = [[15, 8], [18, 8], [18, 11]]\n'
                                     'margin_m = 0.5\n')
    plan = tmp_path / "yard.plan"
    assert main(["plan", str(path), "--duration", "5", "--out", str(tmp_path / "p"), "--qgc-plan", str(plan)]) == 0
    assert main(["import", str(plan), "--out", str(tmp_path / "back.toml")]) == 0
    a, b = load_mission(path), load_mission(tmp_path / "back.toml")
    assert (b.name, b.speed_m_s, b.origin) == (a.name, a.speed_m_s, a.origin)
    # The file holds 1e-9 degrees: a tenth of a millimetre.
    assert [p.name for p in b.pois] == [p.name for p in a.pois]
    assert [c for p in b.pois for c in (p.east_m, p.north_m)] == \
        pytest.approx([c for p in a.pois for c in (p.east_m, p.north_m)], abs=1e-3)
    assert b.fence.margin_m == a.fence.margin_m
    assert [c for v in b.fence.polygon_enu for c in v] == pytest.approx([c for v in a.fence.polygon_enu for c in v],
                                                                         abs=1e-3)
    # The area is the union of the keep-outs: QGroundControl lists polygons before circles.
    zones = {z.name: z for z in b.fence.keep_outs}
    for z in a.fence.keep_outs:
        assert zones[z.name].margin_m == z.margin_m
        assert zones[z.name].shape.symmetric_difference(z.shape).area < 1e-2
    doc = json.loads(plan.read_text())
    assert doc["chaosPatrol"]["cells"] == [["A", "B"]]  # two POIs: one cell
    assert [i["command"] for i in doc["mission"]["items"]] == [16, 16]


def _plan_with(**changes):
    plan = json.loads(json.dumps(QGC_PLAN))
    for path, value in changes.items():
        node = plan
        *steps, last = path.split("__")
        for step in steps:
            node = node[int(step)] if step.isdigit() else node[step]
        node[int(last) if last.isdigit() else last] = value
    return json.dumps(plan)


@pytest.mark.parametrize("text, where, rule", [
    ("{not json", "yard.plan", "not a QGroundControl plan (not JSON"),
    (_plan_with(mission__items=[QGC_PLAN["mission"]["items"][0]]), "yard.plan", "no position items"),
    (_plan_with(mission__items__2__frame=1), "mission.items[2]", "frame 1 (MAV_FRAME_LOCAL_NED) cannot be placed"),
    (_plan_with(mission__items__1={"type": "ComplexItem", "complexItemType": "survey"}), "mission.items[1]",
     "a survey is a pattern of passes"),
    (_plan_with(geoFence__polygons__0__polygon=[[44.42666, 26.10229], [44.42666, 26.10284]]),
     "geoFence.polygons[0]", "the polygon does not close"),
    (_plan_with(geoFence__circles__0__circle={"center": [44.4268, 26.102625], "radius": 0.5}),
     "geoFence.circles[0]", "POI 'wp3' lies inside keep-out 'fence4'"),
])
def test_bad_plan_is_one_line_naming_file_item_and_rule_exit_2_nothing_written(tmp_path, capsys, text, where, rule):
    (tmp_path / "yard.plan").write_text(text)
    out = tmp_path / "m.toml"
    assert main(["import", str(tmp_path / "yard.plan"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(tmp_path / "yard.plan") in err and where in err and rule in err, err
    assert not out.exists() and list(tmp_path.iterdir()) == [tmp_path / "yard.plan"]


@pytest.mark.parametrize("name, text, where, rule", [
    ("y.fen", FEN.rsplit("\n", 2)[0] + "\n", "line 6", "the fence does not close"),
    ("y.waypoints", WPL.replace("\t3\t16\t0\t0\t0\t0\t44.4268\t26.102625", "\t3\t16\t0\t0\t0\t0\tx\t26.1"),
     "line 4", "fields must be numbers"),
])
def test_bad_mission_planner_files_are_one_line(tmp_path, capsys, name, text, where, rule):
    (tmp_path / "y.waypoints").write_text(WPL)
    (tmp_path / name).write_text(text)
    args = ["import", str(tmp_path / "y.waypoints"), "--out", str(tmp_path / "m.toml")]
    assert main(args + (["--fence", str(tmp_path / name)] if name.endswith(".fen") else [])) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and name in err and where in err and rule in err, err
    assert not (tmp_path / "m.toml").exists()


def test_qgcs_older_item_form_and_version_1_fence_are_read_as_qgroundcontrol_reads_them(tmp_path):
    plan = json.loads(json.dumps(QGC_PLAN))
    for item in plan["mission"]["items"]:  # params 1-4, and the position as "coordinate"
        item["params"], item["coordinate"] = item["params"][:4], [v or 0 for v in item["params"][4:]]
    plan["geoFence"] = {"polygon": [], "version": 1}  # QGroundControl ignores it
    (tmp_path / "old.plan").write_text(json.dumps(plan))
    assert main(["import", str(tmp_path / "old.plan"), "--out", str(tmp_path / "m.toml")]) == 0
    m = load_mission(tmp_path / "m.toml")
    assert [p.name for p in m.pois] == ["wp2", "wp3"] and m.fence is None
