import csv
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from companion.cli import main

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = sorted((ROOT / "config").glob("*.toml"))


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_check_prints_pois_cells_and_schedule(path, capsys):
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "POI" in out and "cells" in out and "schedule" in out


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_plan_writes_csv_geojson_and_png(path, tmp_path, capsys):
    assert main(["plan", str(path), "--duration", "120", "--seed", "3", "--out", str(tmp_path)]) == 0
    with open(tmp_path / "trajectory.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 1201  # 10 Hz, both ends
    for col in "t_s,lat,lon,east_m,north_m,cell,a,b,system,tau,xhat,yhat,zhat".split(","):
        assert col in rows[0]
    assert {r["system"] for r in rows} <= {"lorenz", "chen"}
    assert float(rows[-1]["t_s"]) == 120.0
    doc = json.loads((tmp_path / "trajectory.geojson").read_text())
    kinds = {f["geometry"]["type"] for f in doc["features"]}
    assert {"LineString", "Point"} <= kinds
    lon, lat = doc["features"][0]["geometry"]["coordinates"][0]
    assert abs(float(rows[0]["lat"]) - lat) < 1e-6 and abs(float(rows[0]["lon"]) - lon) < 1e-6
    png = (tmp_path / "plan.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    out = capsys.readouterr().out
    assert "visits" in out and "longest_gap_s" in out


def test_plan_is_reproducible_with_a_seed(tmp_path):
    for sub in ("a", "b"):
        assert main(["plan", str(ROOT / "config" / "fig9-two-pois.toml"), "--duration", "60", "--seed", "5",
                     "--out", str(tmp_path / sub)]) == 0
    assert (tmp_path / "a" / "trajectory.csv").read_text() == (tmp_path / "b" / "trajectory.csv").read_text()


def test_plan_rejects_a_non_positive_duration(tmp_path, capsys):
    assert main(["plan", str(ROOT / "config" / "fig9-two-pois.toml"), "--duration", "0", "--out", str(tmp_path)]) == 2
    assert "--duration" in capsys.readouterr().err


def run_console(*args, **kw):
    return subprocess.run([sys.executable, "-m", "companion.cli", *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=120, **kw)


def test_version_and_help_name_the_program_and_show_defaults(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.startswith("chaos-patrol ")
    assert main(["run", "--help"]) == 0
    assert "(default: info)" in " ".join(capsys.readouterr().out.split())


def test_the_parser_imports_no_plotting_and_no_vehicle_library():
    code = ("import sys, companion.cli; companion.cli.build_parser(); "
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'matplotlib', 'mavsdk', 'pymavlink', 'tqdm'}))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert proc.stdout.strip() == "[]", proc.stderr


def test_a_binary_mission_file_is_one_line_naming_the_file(tmp_path, capsys):
    path = tmp_path / "photo.toml"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe" + bytes(range(256)))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err and "not UTF-8 text" in err


@pytest.mark.parametrize("out", ["a-file", "a-file/sub"])
def test_out_naming_a_file_or_a_path_under_one_is_refused_before_any_work(tmp_path, capsys, out):
    (tmp_path / "a-file").write_text("keep me\n")
    argv = ["plan", str(ROOT / "config" / "fig9-two-pois.toml"), "--duration", "10", "--out", str(tmp_path / out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--out" in err and "a-file" in err
    assert (tmp_path / "a-file").read_text() == "keep me\n"


def test_plan_and_sim_word_a_bad_duration_the_same_way(tmp_path, capsys):
    mission = str(ROOT / "config" / "fig12-obstacles.toml")
    lines = []
    for command in ("plan", "sim"):
        assert main([command, mission, "--duration", "inf", "--out", str(tmp_path / command)]) == 2
        lines.append(capsys.readouterr().err.split(":", 1)[1])
    assert lines[0] == lines[1] and "--duration" in lines[0] and "finite" in lines[0]
    assert not any(tmp_path.iterdir())  # no directory made, no header-only CSV


def test_a_failed_plan_leaves_no_half_written_csv(tmp_path, monkeypatch):
    import companion.trajectory_files as files

    def broken_write(self, *args):
        raise RuntimeError("disk full")

    monkeypatch.setattr(files.TrajectoryCsv, "write", broken_write)
    with pytest.raises(RuntimeError):
        main(["plan", str(ROOT / "config" / "fig9-two-pois.toml"), "--duration", "10", "--out", str(tmp_path)])
    assert list(tmp_path.iterdir()) == []


def test_a_closed_pipe_ends_check_quietly():
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader (`head`) has gone before anything is written
    try:
        proc = subprocess.run([sys.executable, "-m", "companion.cli", "check",
                               str(ROOT / "config" / "fig10-five-pois.toml")],
                              stdout=write_end, stderr=subprocess.PIPE, text=True, cwd=ROOT, timeout=60)
    finally:
        os.close(write_end)
    assert proc.stderr == "" and proc.returncode == 141


def test_geojson_numbers_carry_no_float_noise(tmp_path):
    assert main(["plan", str(ROOT / "config" / "campus-latlon.toml"), "--duration", "120", "--seed", "2",
                 "--out", str(tmp_path)]) == 0
    text = (tmp_path / "trajectory.geojson").read_text()
    decimals = [len(d) for d in re.findall(r"-?\d+\.(\d+)", text)]
    assert decimals and max(decimals) <= 7
    doc = json.loads(text)
    times = [f["properties"]["t_start_s"] for f in doc["features"] if f["geometry"]["type"] == "LineString"]
    assert all(round(t, 1) == t for t in times)
