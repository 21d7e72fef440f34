import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from companion.cli import main
from companion.config import load_mission
from companion.errors import MissionError

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = sorted((ROOT / "config").glob("*.toml"))

BASE = """
[mission]
name = "t"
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


def write(tmp_path, text, name="m.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_every_example_loads(path):
    mission = load_mission(path)
    assert mission.pois


def test_lat_lon_pois_are_placed_in_enu(tmp_path):
    m = load_mission(write(tmp_path, """
        [mission]
        name = "t"
        speed_m_s = 1.0
        [[poi]]
        name = "A"
        lat = 44.4268
        lon = 26.1025
        [[poi]]
        name = "B"
        lat = 44.4269
        lon = 26.1025
        """))
    assert m.origin.lat_deg == 44.4268  # default origin: the first POI
    assert m.pois[0].east_m == pytest.approx(0.0, abs=1e-9)
    assert m.pois[1].north_m == pytest.approx(11.11, abs=0.01)


BAD = [
    ("missing speed", BASE.replace("speed_m_s = 1.0\n", ""), "mission.speed_m_s", "is required"),
    ("wrong type", BASE.replace("speed_m_s = 1.0", 'speed_m_s = "fast"'), "mission.speed_m_s", "must be a number"),
    ("negative speed", BASE.replace("speed_m_s = 1.0", "speed_m_s = -1.0"), "mission.speed_m_s", "must be > 0"),
    ("non-finite speed", BASE.replace("speed_m_s = 1.0", "speed_m_s = nan"), "mission.speed_m_s",
     "must be a finite number, got nan"),
    ("lat out of range", BASE.replace("lat = 44.4268", "lat = 94.4268"), "mission.origin.lat", "must be <= 90"),
    ("duplicate name", BASE.replace('name = "B"', 'name = "A"'), "poi[1].name", "duplicate POI name 'A'"),
    ("unknown key", BASE.replace("speed_m_s = 1.0", "speed_m_s = 1.0\nspeed_mps = 2.0"), "mission.speed_mps",
     "unknown key in [mission]"),
    ("unknown section", BASE + "\n[fences]\nmargin_m = 1.0\n", "fences", "unknown section [fences] (allowed: chaos, fence, fleet, keep_out, mission, obstacles, poi, schedule, sim, synthetic, vehicle)"),
    ("unknown POI in custom", BASE + '\n[schedule]\nkind = "custom"\ncells = [["A", "C"]]\n',
     "schedule.cells[0]", "unknown POI 'C'"),
    ("cell of one POI twice", BASE + '\n[schedule]\nkind = "custom"\ncells = [["A", "A"], ["A", "B"]]\n',
     "schedule.cells[0]", "two different POIs"),
    ("POI in no cell", BASE + '\n[[poi]]\nname = "C"\neast_m = 0.0\nnorth_m = 9.0\n'
     '\n[schedule]\nkind = "custom"\ncells = [["A", "B"]]\n', "schedule.cells", "'C' is in no cell"),
    ("cell time below bound", BASE + '\n[schedule]\ncell_time_s = 100.0\n', "schedule.cell_time_s",
     "bound of eq. (2.8) for cell A-B: 15 x 10.00 m / 1 m/s = 150.0 s"),
    ("bad schedule kind", BASE + '\n[schedule]\nkind = "zigzag"\n', "schedule.kind", "must be one of"),
    ("bad cell end", BASE + '\n[schedule]\ncell_end = "never"\n', "schedule.cell_end", "must be one of time, visits"),
    ("no visits per cell", BASE + '\n[schedule]\ncell_end = "visits"\nvisits_per_cell = 0\n',
     "schedule.visits_per_cell", "must be an integer >= 1"),
    ("visits per cell without visits", BASE + '\n[schedule]\nvisits_per_cell = 3\n', "schedule.visits_per_cell",
     'only used with cell_end = "visits"'),
    ("bad system", BASE + '\n[chaos]\norder = ["lorenz", "rossler"]\n', "chaos.order", "must be a non-empty"),
    ("segment range reversed", BASE + '\n[chaos]\nsegment_time_s = [60.0, 30.0]\n', "chaos.segment_time_s",
     "must not exceed"),
    ("POI outside fence", BASE + '\n[fence]\npolygon_enu = [[-4, -4], [4, -4], [4, 4], [-4, 4]]\n',
     "fence.polygon_enu", "POI 'A' lies outside the fence"),
    # Two rooms joined by a 1.5 m corridor: a 1 m margin cuts the corridor, and B could never be reached.
    ("fence split by its margin", BASE + '\n[fence]\npolygon_enu = [[-8, -8], [-1, -8], [-1, -0.75], [1, -0.75], '
     '[1, -8], [8, -8], [8, 8], [1, 8], [1, 0.75], [-1, 0.75], [-1, 8], [-8, 8]]\nmargin_m = 1.0\n',
     "fence.margin_m", "falls into 2 pieces (a passage narrower than 2 m): POI 'B' is cut off from 'A'"),
    ("self-crossing fence", BASE + '\n[fence]\npolygon_enu = [[-9, -9], [9, 9], [9, -9], [-9, 9]]\n',
     "fence.polygon_enu", "simple polygon"),
    ("no POI", "[mission]\nname = 't'\nspeed_m_s = 1.0\norigin = { lat = 1.0, lon = 2.0 }\n", "poi",
     "at least one real POI"),
    ("POI with both", BASE.replace('east_m = -5.0', 'east_m = -5.0\nlat = 44.0\nlon = 26.0'), "poi[0].lat",
     "either lat and lon, or east_m and north_m"),
    ("not toml", "[mission\nname=", None, "not valid TOML"),
    ("bad steering", BASE + '\n[vehicle]\nsteering = "tank"\n', "vehicle.steering",
     "must be one of auto, skid, ackermann, got 'tank'"),
    ("zero width", BASE + '\n[vehicle]\nwidth_m = 0\n', "vehicle.width_m", "must be > 0"),
    ("negative clearance", BASE + '\n[obstacles]\nclearance_m = -0.1\n', "obstacles.clearance_m", "must be >= 0"),
    ("bad sensor layout", BASE + '\n[sim]\nsensors = "sonar"\n', "sim.sensors",
     "must be one of rangefinder, rangefinders, proximity, obstacle_distance"),
    ("no room for the synthetic partner",
     "[mission]\nname = 't'\nspeed_m_s = 1.0\norigin = { lat = 1.0, lon = 2.0 }\n"
     "[[poi]]\nname = 'P'\neast_m = 0.0\nnorth_m = 0.0\n"
     "[fence]\npolygon_enu = [[-5, -5], [5, -5], [5, 5], [-5, 5]]\nmargin_m = 1.0\n",
     "schedule.synthetic_distance_m", "no point 8-15 m from 'P' lies inside the fence"),
]


@pytest.mark.parametrize("case, text, key, rule", BAD, ids=[b[0] for b in BAD])
def test_bad_mission_names_the_key_and_the_rule(tmp_path, case, text, key, rule):
    path = write(tmp_path, text)
    with pytest.raises(MissionError) as info:
        load_mission(path)
    assert info.value.key == key
    assert rule in info.value.rule
    assert str(info.value).startswith(f"{path}: {key}: " if key else f"{path}: {rule}")


@pytest.mark.parametrize("case, text, key, rule", BAD[:3], ids=[b[0] for b in BAD[:3]])
def test_cli_reports_bad_mission_in_one_line_with_exit_2(tmp_path, capsys, case, text, key, rule):
    path = write(tmp_path, text)
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and key in err and rule in err and "Traceback" not in err


def test_missing_file_is_a_one_line_error_from_the_console_script(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "companion.cli", "plan", str(tmp_path / "none.toml"),
                           "--duration", "10", "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "cannot read the file" in proc.stderr


def test_schedule_reads_maxent_and_cells_that_end_on_visits(tmp_path):
    m = load_mission(write(tmp_path, BASE + '\n[schedule]\nkind = "maxent"\ncell_end = "visits"\nvisits_per_cell = 3\n'))
    assert (m.schedule.kind, m.schedule.cell_end, m.schedule.visits_per_cell) == ("maxent", "visits", 3)
    default = load_mission(write(tmp_path, BASE, "d.toml")).schedule
    assert (default.cell_end, default.visits_per_cell) == ("time", 2)
