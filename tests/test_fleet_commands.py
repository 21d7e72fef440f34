"""`compare --rovers` and `report` of a fleet's tracks, through the command line."""

import json
import shutil
from pathlib import Path

import pytest

from companion.cli import main

FIG10 = str(Path(__file__).resolve().parents[1] / "config" / "fig10-five-pois.toml")


def test_compare_with_rovers_measures_the_maxent_fleets_against_one_rover(tmp_path, capsys):
    assert main(["compare", FIG10, "--duration", "400", "--seeds", "1", "--workers", "2", "--rovers", "2,1",
                 "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "compare.json").read_text())
    fleets = {"chaotic maxent, 2 rovers", "chaotic maxent + visits, 2 rovers"}
    assert {"tour", "chaotic ring", "chaotic maxent + visits"} | fleets <= set(doc)
    assert not any("ring" in row and "rovers" in row for row in doc)  # only the draws that read the fleet
    for row in fleets:
        stats = doc[row]
        assert stats["worst_idle_ratio"]["mean"] == pytest.approx(
            stats["worst_idle_s"]["mean"] / doc[row.split(",")[0]]["worst_idle_s"]["mean"], abs=1e-3)
        assert {"mean_idle_ratio", "fleet_entropy_rate_bits", "forecast_30"} <= set(stats)
    text = (tmp_path / "compare.md").read_text()
    assert "| chaotic maxent + visits | 2 |" in text and "x one rover" in text
    assert (tmp_path / "compare.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("rovers", ["0", "1,x", "", "1,17"])
def test_compare_refuses_bad_fleet_sizes_in_one_line(rovers, tmp_path, capsys):
    assert main(["compare", FIG10, "--duration", "60", "--rovers", rovers, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--rovers" in err


def test_report_measures_a_fleets_directory_as_one_fleet(tmp_path, capsys):
    fleet = tmp_path / "fleet"
    for seed in (1, 2):
        assert main(["plan", FIG10, "--duration", "400", "--seed", str(seed), "--out", str(tmp_path / f"p{seed}")]) == 0
        (fleet / f"rover-{seed}").mkdir(parents=True)
        shutil.copy(tmp_path / f"p{seed}" / "trajectory.csv", fleet / f"rover-{seed}" / "track.csv")
    assert main(["report", str(fleet), "--mission", FIG10, "--out", str(tmp_path / "rep")]) == 0
    r = json.loads((tmp_path / "rep" / "report.json").read_text())
    assert r["rovers"] == 2 and len(r["per_rover"]) == 2
    for name, poi in r["pois"].items():
        assert poi["worst_idle_s"] <= min(rover["pois"][name]["worst_idle_s"] for rover in r["per_rover"])
    assert r["entropy_rate_bits"] == min(rover["entropy_rate_bits"] for rover in r["per_rover"])
    assert "a fleet of 2" in (tmp_path / "rep" / "report.md").read_text()
    assert (tmp_path / "rep" / "report.png").read_bytes()[:4] == b"\x89PNG"
    tracks = [str(fleet / f"rover-{seed}" / "track.csv") for seed in (1, 2)]
    assert main(["report", *tracks, "--mission", FIG10, "--out", str(tmp_path / "rep2")]) == 0
    assert json.loads((tmp_path / "rep2" / "report.json").read_text())["pois"] == r["pois"]


def test_report_of_a_directory_without_rover_tracks_is_a_one_line_error(tmp_path, capsys):
    assert main(["report", str(tmp_path), "--mission", FIG10, "--out", str(tmp_path / "rep")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "rover-N/track.csv" in err
