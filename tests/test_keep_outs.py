"""Keep-out zones: read from [[keep_out]], refused where they cover a POI or cut the fence, holes in the area
every setpoint stays in, and drawn by every plot and GeoJSON output."""

import json
import math
import textwrap

import pytest

from companion.cli import main
from companion.config import load_mission
from companion.errors import MissionError
from geo.fence import Fence, KeepOut

MISSION = """
[mission]
name = "yard"
speed_m_s = 1.0
seed = 3
origin = { lat = 44.4268, lon = 26.1025 }

[[poi]]
name = "A"
east_m = 0.0
north_m = 0.0

[[poi]]
name = "B"
east_m = 10.0
north_m = 0.0

[fence]
polygon_enu = [[-17.0, -16.0], [27.0, -16.0], [27.0, 16.0], [-17.0, 16.0]]
margin_m = 2.0
"""


def write(tmp_path, text):
    path = tmp_path / "m.toml"
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def test_keep_outs_are_read_in_every_shape_with_the_fence_margin_by_default(tmp_path):
    m = load_mission(write(tmp_path, MISSION + """
[[keep_out]]
name = "post"
circle_enu = [5.0, 0.0, 0.5]

[[keep_out]]
circle = [44.42689, 26.1025, 1.0]
margin_m = 0.5

[[keep_out]]
polygon_enu = [[15.0, 8.0], [18.0, 8.0], [18.0, 11.0]]

[[keep_out]]
polygon = [[44.42660, 26.10240], [44.42660, 26.10250], [44.42665, 26.10245]]
"""))
    posts = m.fence.keep_outs
    assert [k.name for k in posts] == ["post", "keep_out[1]", "keep_out[2]", "keep_out[3]"]
    assert [k.margin_m for k in posts] == [2.0, 0.5, 2.0, 2.0]
    east, north, radius = posts[1].circle_enu
    assert (east, north, radius) == (pytest.approx(0.0, abs=0.01), pytest.approx(10.0, abs=0.1), 1.0)
    assert not m.fence.contains(5.0, 2.4) and m.fence.contains(5.0, 2.6)  # 0.5 m post + 2 m margin
    assert m.fence.breached(5.0, 0.3) and not m.fence.breached(5.0, 1.0)


@pytest.mark.parametrize("zone, key, rule", [
    ("circle_enu = [9.0, 0.0, 0.5]", "keep_out[0].circle_enu",
     "POI 'B' lies inside keep-out 'k' grown by margin_m = 2"),
    ("polygon_enu = [[5.0, -20.0], [5.5, -20.0], [5.5, 20.0], [5.0, 20.0]]", "keep_out[0]",
     "keep-out 'k' grown by margin_m = 2 cuts the fence into 2 pieces: POI 'B' is cut off from 'A'"),
    ("polygon_enu = [[20.0, -20.0], [21.0, -20.0], [21.0, 20.0], [20.0, 20.0]]", "keep_out[0]",
     "cuts the fence into 2 pieces: 1 part(s) of the fence are cut off from the POIs"),
    ("polygon_enu = [[0, 3], [4, 7], [4, 3], [0, 7]]", "keep_out[0].polygon_enu", "simple polygon"),
    ("circle_enu = [5.0, 0.0, 0.5]\npolygon_enu = [[0, 3], [4, 3], [4, 7]]", "keep_out[0].polygon",
     "needs one of polygon, polygon_enu, circle or circle_enu"),
])
def test_a_keep_out_over_a_poi_or_cutting_the_fence_is_one_line_exit_2(tmp_path, capsys, zone, key, rule):
    path = write(tmp_path, MISSION + f'\n[[keep_out]]\nname = "k"\n{zone}\n')
    with pytest.raises(MissionError) as info:
        load_mission(path)
    assert (info.value.key, rule in info.value.rule) == (key, True), info.value
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err and key in err


def test_keep_outs_without_a_fence_leave_the_plane_less_them(tmp_path):
    m = load_mission(write(tmp_path, MISSION.split("[fence]")[0] + '[[keep_out]]\ncircle_enu = [5.0, 0.0, 1.0]\n'))
    assert not m.fence.fenced and m.fence.margin_m == 1.0
    assert m.fence.contains(500.0, -300.0) and not m.fence.contains(5.0, 1.5)
    assert not m.fence.breached(500.0, -300.0)


def test_the_inward_normal_points_away_from_a_keep_out():
    fence = Fence([(-20, -20), (20, -20), (20, 20), (-20, 20)], 1.0, (KeepOut("post", 1.0, circle_enu=(0, 0, 1)),))
    east, north = fence.inward_normal(0.0, 1.5)  # in the post's margin: out of it, northwards
    assert (east, north) == (pytest.approx(0.0, abs=1e-6), pytest.approx(1.0))
    east, north = fence.inward_normal(2.5, 0.0)  # inside, nearest boundary the post's margin: east
    assert (east, north) == (pytest.approx(1.0), pytest.approx(0.0, abs=1e-6))
    assert fence.clearance_m(4.0, 0.0) == pytest.approx(2.0, abs=0.01)


def test_check_plan_png_and_geojson_show_the_keep_outs(tmp_path, capsys):
    path = write(tmp_path, MISSION + '\n[[keep_out]]\nname = "post"\ncircle_enu = [5.0, 0.0, 0.5]\n'
                                     '\n[[keep_out]]\nname = "shed"\npolygon_enu = [[15, 8], [18, 8], [18, 11]]\n')
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "keep-out 'post': circle of 0.5 m round (5.00, 0.00), margin 2 m" in out
    assert "keep-out 'shed': polygon of 3 vertices, margin 2 m" in out
    assert main(["plan", str(path), "--duration", "60", "--out", str(tmp_path / "out")]) == 0
    doc = json.loads((tmp_path / "out" / "trajectory.geojson").read_text())
    zones = [f for f in doc["features"] if f["properties"].get("kind") == "keep_out"]
    assert [z["properties"]["name"] for z in zones] == ["post", "shed"]
    assert zones[0]["properties"]["radius_m"] == 0.5 and len(zones[0]["geometry"]["coordinates"][0]) == 65
    assert len(zones[1]["geometry"]["coordinates"][0]) == 4
    assert (tmp_path / "out" / "plan.png").stat().st_size > 0


def test_the_gate_refuses_a_target_or_a_heading_into_a_keep_out():
    from companion.avoidance import STOP, Heading
    from companion.patrol import Heartbeat, NavStatus, Position, PositionTarget
    from companion.safety import Gate

    fence = Fence([(-20, -20), (20, -20), (20, 20), (-20, 20)], 1.0, (KeepOut("pond", 1.0, circle_enu=(5, 0, 1)),))
    gate = Gate(fence, 1.0, arm=True, engage="switch")
    gate.observe(Heartbeat(0.0, True, "GUIDED", True))
    gate.observe(NavStatus(0.0, True, True))
    gate.observe(Position(0.0, 2.5, 0.0, 0.0, 1.0))  # 1.5 m west of the pond's margin, heading east
    into = gate.check(PositionTarget(4.5, 0.0, 1.0, 0.0, 0.0), 0.1)
    assert into.intent == STOP and "outside the fence" in into.reason
    assert gate.check(PositionTarget(2.0, 3.0, 0.5, 0.0, 0.0), 0.1).reason == ""
    assert gate.check(Heading(0.0, 2.0), 0.1).intent == STOP  # 2 m/s stops 3 m on: inside the margin
    assert gate.check(Heading(math.pi, 2.0), 0.1).reason == ""  # away from it


def test_a_keep_outs_return_starts_no_avoidance_beyond_the_floor_and_is_not_remembered():
    import numpy as np

    from companion.obstacles import ObstacleView, Sector
    from companion.patrol import _explained

    fence = Fence([(-20, -20), (20, -20), (20, 20), (-20, 20)], 1.0, (KeepOut("post", 2.0, circle_enu=(5, 0, 0.5)),))
    view = ObstacleView(2.0, 4.0, 60.0, 1.0)
    for distance, state in ((1.5, Sector.CLEAR), (0.8, Sector.BLOCKED)):
        # Facing east from distance short of the post's west face: its return, beyond the floor or not.
        beams = view.distance_sensor(0.0, 0, 0, int(distance * 100), 20, 800)
        view.explain(beams, _explained(beams, fence, 4.5 - distance, 0.0, 0.0))
        assert beams.known.tolist() == [True] and view.ahead(0.0).state is state
        assert beams.unexplained().hit.tolist() == [False]  # the memory keeps no return of it
        # The same return far from any keep-out: an undeclared obstacle.
        beams = view.distance_sensor(0.0, 0, 0, int(distance * 100), 20, 800)
        view.explain(beams, _explained(beams, fence, -10.0, 0.0, 0.0))
        assert beams.known.tolist() == [False] and view.ahead(0.0).state is Sector.BLOCKED
    assert np.array_equal(fence.near_keep_out(np.array([[4.3, 0.0], [3.0, 0.0]]), 0.3), [True, False])


def test_the_planner_never_stalls_beside_a_keep_out(tmp_path):
    """Beside a keep-out the area is concave: a re-drawn zhat can turn the path back out within the step, at
    the same instant, for ever (the obstacle worlds' 2 m box, seed 1, at 1383 s). The steering gives up on
    zhat after STEER_RETRIES and switches system, then steps back."""
    import numpy as np

    from companion.planner import Planner

    m = load_mission(write(tmp_path, MISSION + '\n[schedule]\nkind = "chain"\n'
                                                '\n[[keep_out]]\npolygon_enu = [[4, -1], [6, -1], [6, 1], [4, 1]]\n'))
    planner = Planner(m, np.random.default_rng(1))
    rows = planner.sample(np.arange(0.0, 1500.0, 0.1))
    assert m.fence.distances_m(np.column_stack([rows["east_m"], rows["north_m"]])).max() < 0.05
