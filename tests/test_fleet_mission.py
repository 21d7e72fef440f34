"""[fleet] in the mission file, `check` of several missions as one fleet, and `run --system-id`."""

import textwrap

import pytest

from companion.cli import main
from companion.config import load_mission
from companion.errors import MissionError

MISSION = """
[mission]
name = "yard"
speed_m_s = 1.0
origin = { lat = 44.4268, lon = 26.1025 }

[[poi]]
name = "A"
east_m = -5.0
north_m = 0.0

[[poi]]
name = "B"
east_m = 5.0
north_m = 0.0
"""
FENCE = """
[fence]
polygon_enu = [[-10.0, -10.0], [10.0, -10.0], [10.0, 10.0], [-10.0, 10.0]]
margin_m = 1.0
"""


def write(tmp_path, text, name="m.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def fleet(system_id=None, ids="[1, 2, 3]", extra=""):
    vehicle = f"\n[vehicle]\nsystem_id = {system_id}\n" if system_id is not None else ""
    return MISSION + FENCE + vehicle + f"\n[fleet]\nsystem_ids = {ids}\n{extra}"


def refusal(path) -> MissionError:
    with pytest.raises(MissionError) as info:
        load_mission(path)
    return info.value


def test_a_mission_without_fleet_has_none(tmp_path):
    m = load_mission(write(tmp_path, MISSION))
    assert m.fleet is None and m.vehicle.system_id is None


def test_fleet_defaults_and_own_system_id(tmp_path):
    m = load_mission(write(tmp_path, fleet(system_id=2)))
    assert m.fleet.system_ids == (1, 2, 3)
    assert (m.fleet.separation_m, m.fleet.silence_s) == (3.0, 5.0)
    assert m.vehicle.system_id == 2


def test_two_members_with_one_system_id_are_refused(tmp_path):
    e = refusal(write(tmp_path, fleet(ids="[1, 2, 1]")))
    assert e.key == "fleet.system_ids" and "system id 1 is listed twice" in e.rule


def test_an_own_system_id_outside_the_fleet_is_refused(tmp_path):
    e = refusal(write(tmp_path, fleet(system_id=7)))
    assert e.key == "vehicle.system_id" and "not among fleet.system_ids" in e.rule


@pytest.mark.parametrize("separation, rule", [("25.0", "wider than any part of the fence"),
                                               ("3.0", "does not fit through every passage")])
def test_a_separation_no_corridor_of_the_fence_holds_is_refused(tmp_path, separation, rule):
    # Two 8 m rooms joined by a 2 m wide passage (1 m of it left once the margin is taken).
    text = MISSION + """
        [fence]
        polygon_enu = [[-9.0, -4.0], [-1.0, -4.0], [-1.0, -1.0], [1.0, -1.0], [1.0, -4.0], [9.0, -4.0],
                       [9.0, 4.0], [1.0, 4.0], [1.0, 1.0], [-1.0, 1.0], [-1.0, 4.0], [-9.0, 4.0]]
        margin_m = 0.5
        """ + f"\n[fleet]\nsystem_ids = [1, 2]\nseparation_m = {separation}\n"
    e = refusal(write(tmp_path, text))
    assert e.key == "fleet.separation_m" and rule in e.rule


def test_a_px4_fleet_is_refused(tmp_path):
    text = MISSION + "\n[vehicle]\nautopilot = \"px4\"\nconnect = \"udpin://0.0.0.0:14540\"\n[fleet]\nsystem_ids = [1, 2]\n"
    e = refusal(write(tmp_path, text))
    assert e.key == "vehicle.autopilot" and "mavsdk" in e.rule


def check(capsys, *paths):
    code = main(["check", *map(str, paths)])
    return code, capsys.readouterr()


def test_check_of_a_fleet_accepts_one_mission_on_rovers_of_their_own(tmp_path, capsys):
    a = write(tmp_path, fleet(system_id=1), "a.toml")
    b = write(tmp_path, fleet(system_id=2), "b.toml")
    code, out = check(capsys, a, b)
    assert code == 0, out.err
    assert out.out.count("fleet: system ids 1, 2, 3") == 2 and "mission digest 0x" in out.out


@pytest.mark.parametrize("b_text, key, rule", [
    (fleet(system_id=1), "vehicle.system_id", "1 is "),
    (fleet(system_id=2).replace("east_m = 5.0", "east_m = 5.5"), "poi", "the POIs or the fence differ"),
    (fleet(system_id=2).replace("margin_m = 1.0", "margin_m = 2.0"), "poi", "the POIs or the fence differ"),
    (fleet(system_id=2, ids="[1, 2]"), "fleet.system_ids", "differ from"),
    (fleet(), "vehicle.system_id", "is required to tell the fleet's rovers apart"),
    (MISSION + FENCE, "fleet", "is required"),
], ids=["one system id", "a POI moved", "another fence margin", "other members", "no own id", "no fleet"])
def test_check_of_a_fleet_whose_missions_disagree_is_one_line_and_exit_2(tmp_path, capsys, b_text, key, rule):
    a = write(tmp_path, fleet(system_id=1), "a.toml")
    b = write(tmp_path, b_text, "b.toml")
    code, out = check(capsys, a, b)
    assert code == 2
    assert out.err.count("\n") == 1 and f"b.toml: {key}: " in out.err and rule in out.err, out.err
    assert out.out == ""


def test_run_refuses_a_fleet_mission_without_its_own_system_id_before_anything_is_written(tmp_path, capsys):
    text = MISSION + FENCE + f'\n[vehicle]\nlog_dir = "{tmp_path / "logs"}"\n\n[fleet]\nsystem_ids = [1, 2, 3]\n'
    path = write(tmp_path, text)
    code = main(["run", str(path)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "vehicle.system_id: is required with [fleet]" in err, err
    assert not (tmp_path / "logs").exists()


def test_run_refuses_a_system_id_outside_the_fleet(tmp_path, capsys):
    code = main(["run", str(write(tmp_path, fleet())), "--system-id", "9"])
    err = capsys.readouterr().err
    assert code == 2 and "--system-id: 9 is not among" in err, err
