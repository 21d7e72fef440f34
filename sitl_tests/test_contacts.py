"""Every contact of the mock's body with an obstacle is recorded: when, where the rover stood and which
obstacle of the [sim] list it touched; the track log writes it as a `contact:` event row and in
summary.json's `contacts_at`, and `sim`'s track.png marks it. The rover is driven into an obstacle on
purpose: its range sensors are dead from the start and the mission has no [obstacles] section, so the
daemon patrols blind."""

import json
import re

import pytest

import sitl_tests.mock_rover as mock
from companion import plot
from companion.cli import main
from companion.config import load_mission
from sitl_tests.daemon_harness import LockstepRun, events, read_track

# A and B 10 m apart, a post on the line between them. The post comes first in the [sim] list and the
# polygon, off the line, second: a world that put polygons first would call the post obstacle 1.
MISSION = """\
[mission]
name = "blind"
speed_m_s = 1.0
visit_radius_m = 2.0
seed = {seed}
origin = {{ lat = 44.4268, lon = 26.1025, alt_m = 80.0 }}

[[poi]]
name = "A"
east_m = 0.0
north_m = 0.0

[[poi]]
name = "B"
east_m = 10.0
north_m = 0.0

[schedule]
kind = "chain"
cell_time_s = "auto"

[fence]
polygon_enu = [[-17.0, -16.0], [27.0, -16.0], [27.0, 16.0], [-17.0, 16.0]]
margin_m = 2.0

[vehicle]
arm = true
engage = "switch"

[sim]
frame = "skid"
obstacles = [{{ circle_enu = [5.0, 0.0, 1.2] }}, {{ polygon_enu = [[-12.0, 9.0], [-10.0, 9.0], [-10.0, 11.0]] }}]
"""
CONTACT_ROW = re.compile(r"contact: obstacle (\d+) \((circle|polygon)\) at \((-?[\d.]+), (-?[\d.]+)\)")


def _mission(tmp_path, seed=1):
    path = tmp_path / "mission.toml"
    path.write_text(MISSION.format(seed=seed), encoding="utf-8")
    return path


def _blind(rover):
    for sensor in ("rangefinder", "proximity"):
        rover.faults.range_sensor_dead(sensor)
    return rover


def test_sim_obstacles_keep_the_order_of_the_list(tmp_path):
    sim = load_mission(_mission(tmp_path)).sim
    assert [kind for kind, _ in sim.obstacles()] == ["circle", "polygon"]
    world = mock.World.from_sim(sim, load_mission(_mission(tmp_path)).origin)
    assert [o.kind for o in world.obstacles] == ["circle", "polygon"]
    assert world.nearest(6.5, 0.3) == 0 and world.nearest(-11.0, 8.0) == 1


def test_a_contact_is_logged_with_where_it_happened_and_what_was_hit(tmp_path, monkeypatch):
    run = LockstepRun(_mission(tmp_path), tmp_path)
    _blind(run.rover)
    run.run(300.0, until=lambda: run.rover.contact_log)
    assert run.rover.contact_log, "the blind rover never touched the post"
    contact = run.rover.contact_log[0]
    assert (contact.obstacle, contact.kind) == (0, "circle")
    # The body (a 0.35 m disc) stands against the post's edge.
    assert abs(((contact.east_m - 5.0) ** 2 + contact.north_m ** 2) ** 0.5 - 1.2 - 0.35) < 0.05
    assert any("Collision: contact 1 with obstacle 0 (circle)" in text for _, _, text in run.rover.statustexts)
    run.run(1.0)
    summary = run.finish()
    rows = read_track(tmp_path / "track.csv")
    (first, *_) = events(rows, "contact:")
    index, kind, east, north = CONTACT_ROW.fullmatch(first["event"]).groups()
    assert (int(index), kind) == (0, "circle")
    # Home is the mission origin, so the mock's ENU is the mission's.
    assert float(east) == pytest.approx(contact.east_m, abs=0.01)
    assert float(north) == pytest.approx(contact.north_m, abs=0.01)
    assert 0.0 <= float(first["t_s"]) - contact.t_s < 0.2  # at the first row after it
    assert first["contacts"] == "1"
    places = summary["contacts_at"]
    assert len(places) == summary["contacts"] == run.rover.truth.contacts == len(events(rows, "contact:"))
    assert places[0]["obstacle"] == 0 and places[0]["kind"] == "circle"
    assert places[0]["east_m"] == pytest.approx(contact.east_m, abs=0.01)
    assert summary["events"]["contact"] == len(places)

    drawn = {}

    def keep_axes(fig, ax, path, title, fontsize):
        drawn["ax"] = ax
        finish(fig, ax, path, title, fontsize)

    finish = plot._finish
    monkeypatch.setattr(plot, "_finish", keep_axes)
    plot.plot_track(tmp_path / "track.png", run.mission, tmp_path / "track.csv", summary)
    ax = drawn["ax"]
    (marks,) = [line for line in ax.get_lines() if line.get_label().startswith("contact:")]
    assert list(marks.get_xdata()) == [p["east_m"] for p in places]
    assert list(marks.get_ydata()) == [p["north_m"] for p in places]
    labels = [t.get_text() for t in ax.texts]
    assert any(t.startswith("obstacle 0 (circle)") for t in labels), labels
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any(t.startswith("contact: the rover where its body touched") for t in legend), legend
    assert (tmp_path / "track.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_sim_marks_contacts_in_its_summary_and_track(tmp_path, monkeypatch):
    rover_for = mock.rover_for
    monkeypatch.setattr(mock, "rover_for", lambda *args, **kwargs: _blind(rover_for(*args, **kwargs)))
    out = tmp_path / "out"
    assert main(["sim", str(_mission(tmp_path)), "--duration", "120", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["contacts"] >= 1 and len(summary["contacts_at"]) == summary["contacts"]
    assert {(p["obstacle"], p["kind"]) for p in summary["contacts_at"]} == {(0, "circle")}
    rows = events(read_track(out / "track.csv"), "contact:")
    assert [CONTACT_ROW.fullmatch(r["event"]).group(1, 2) for r in rows] == [("0", "circle")] * len(rows)
    assert (out / "track.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
