import csv
import json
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
