"""The watchfulness dial of the maxent schedule: its ends, its effect on idleness, its errors, and the
trade-off curve `compare --dial` draws."""

import json
from pathlib import Path

import numpy as np
import pytest

from companion.cells import IDLE_TILT, build_cells, distance_m, idle_tilt, overdue_s
from companion.cli import main
from companion.config import load_mission, with_schedule
from companion.errors import MissionError
from companion.maxent import max_entropy_chain
from companion.metrics import VisitCounter
from companion.planner import SWITCH_SEARCH_S, Planner
from companion.watchfulness import OVERDUE_FRACTION_AT_FULL, Watchfulness
from helpers import five_poi_mission

FIG10 = str(Path(__file__).resolve().parent.parent / "config" / "fig10-five-pois.toml")


def dial_mission(level: float):
    return five_poi_mission("maxent", schedule={"watchfulness": level})


def planned(m, seed: int, duration_s: float):
    """The planner after duration_s of plan, its events, and the visits on its path at 10 Hz."""
    planner = Planner(m, np.random.default_rng(seed))
    counter = VisitCounter([(p.name, p.east_m, p.north_m) for p in m.pois], m.visit_radius_m)
    events = []
    for start in np.arange(0.0, duration_s, 60.0):
        rows = planner.sample(start + np.arange(0.0, 60.0, 0.1))
        counter.feed(rows["t_s"], rows["east_m"], rows["north_m"])
        events += planner.drain_events()
        planner.forget_before(start)
    return planner, events, counter


def worst_idle_s(counter: VisitCounter) -> float:
    return max(s.longest_gap_s for s in counter.stats())


def test_without_the_key_the_schedule_is_as_cell_end_says():
    for cell_end, budget in (("time", None), ("visits", 1.0)):
        m = five_poi_mission("maxent", schedule={"cell_end": cell_end})
        assert m.schedule.watchfulness is None and idle_tilt(m) == IDLE_TILT
        longest_s = max(15.0 * distance_m(a, b) for a, b in build_cells(m))
        assert overdue_s(m) == (None if budget is None else pytest.approx(budget * longest_s))


def test_at_0_the_patrol_is_the_papers_cells_of_their_time_drawn_from_the_untilted_chain():
    m = dial_mission(0.0)
    assert idle_tilt(m) == 0.0 and overdue_s(m) is None
    _, events, _ = planned(m, 1, 3600.0)
    assert not {e.kind for e in events} & {"seek_steer", "due_seek"}  # the flow runs free
    times = {f"{a.name}-{b.name}": float(np.ceil(1.01 * 15.0 * distance_m(a, b))) for a, b in build_cells(m)}
    cells = [e for e in events if e.kind == "cell"]
    detours = [e.t_s for e in events if e.kind == "periodic_detour"]
    judged = 0
    for cell, following in zip(cells, cells[1:]):
        label = cell.detail.split()[0]
        if label not in times or any(cell.t_s < t <= following.t_s for t in detours):
            continue  # a detour's synthetic cell, or a cell a periodic detour cut short (section 5)
        # Every cell lasts its time, but for the wait of a due switch for a heading the rover can follow.
        assert times[label] - 0.5 <= following.t_s - cell.t_s <= times[label] + SWITCH_SEARCH_S + 0.5, cell
        judged += 1
    assert judged >= 8


def test_at_0_the_draw_is_the_maximum_entropy_chain():
    m = dial_mission(0.0)
    planner = Planner(m, np.random.default_rng(2))
    schedule = planner.schedule
    cells = schedule._cells
    allowed = np.array([[len({c[0].name, c[1].name} & {d[0].name, d[1].name}) == 1 for d in cells] for c in cells])
    hold = np.array([float(np.ceil(1.01 * 15.0 * distance_m(*c))) for c in cells])
    chain = max_entropy_chain(allowed, np.broadcast_to(hold, (len(cells), len(cells))))[0]
    counts = np.zeros(len(cells))
    for _ in range(3000):
        schedule._position = 0
        schedule.advance(None)  # no hand-over at 0: the planner tells the schedule nothing
        counts[schedule._position] += 1
    expected = 3000 * chain[0]
    drawn = expected > 0
    assert np.all(counts[~drawn] == 0)
    assert np.all(np.abs(counts[drawn] - expected[drawn]) < 5.0 * np.sqrt(expected[drawn]) + 5.0)


def test_at_1_the_draw_is_fully_tilted_and_a_poi_is_overdue_past_a_quarter_of_the_longest_bound():
    m = dial_mission(1.0)
    longest_s = max(15.0 * distance_m(a, b) for a, b in build_cells(m))
    assert idle_tilt(m) == IDLE_TILT
    assert overdue_s(m) == pytest.approx(OVERDUE_FRACTION_AT_FULL * longest_s)
    assert overdue_s(dial_mission(0.5)) == pytest.approx(2.0 * OVERDUE_FRACTION_AT_FULL * longest_s)


def test_at_1_the_first_cell_steers_for_its_poi():
    _, events, _ = planned(dial_mission(1.0), 3, 600.0)
    first_switch_s = next(e.t_s for e in events if e.kind == "cell")
    assert any(e.kind == "seek_steer" and e.t_s < first_switch_s for e in events)


def test_with_the_dial_a_cell_that_saw_both_pois_hands_over_from_the_one_it_saw_last():
    m = dial_mission(1.0)
    planner = Planner(m, np.random.default_rng(3))
    draws = []
    draw = planner.schedule.advance

    def watched_draw(handover=None):
        a, b = planner.cell.a, planner.cell.b
        if a.name in planner._watch_index and b.name in planner._watch_index:
            k = [planner._watch_index[p.name] for p in (a, b)]
            visits = planner._visits
            seen_both = all(visits.visit_count(i) - visits.watching(i) > before or visits.watching(i)
                            for i, before in zip(k, planner._cell_visits_from))
            if seen_both:
                last = max((a, b), key=lambda p: visits.starts[planner._watch_index[p.name]][-1])
                draws.append((last.name, handover.kept))
        return draw(handover)

    planner.schedule.advance = watched_draw
    planned_for = planner.sample(np.arange(0.0, 1800.0, 0.5))
    assert planned_for["t_s"][-1] > 1799.0
    assert len(draws) >= 10 and all(last == kept for last, kept in draws), draws


def test_the_dial_lowers_the_worst_idleness_step_by_step():
    # An invariant over seeds, not a figure: the mean over three seeds of 30 minutes falls at every step.
    means = []
    for level in (0.0, 0.25, 0.5, 1.0):
        m = dial_mission(level)
        means.append(np.mean([worst_idle_s(planned(m, seed, 1800.0)[2]) for seed in (1, 2, 3)]))
    assert all(later < 0.9 * earlier for earlier, later in zip(means, means[1:])), means


BASE = """[mission]
name = "t"
speed_m_s = 1.0
origin = { lat = 44.0, lon = 26.0 }
[[poi]]
name = "A"
east_m = 0.0
north_m = 0.0
[[poi]]
name = "B"
east_m = 10.0
north_m = 0.0
[[poi]]
name = "C"
east_m = 0.0
north_m = 10.0
[schedule]
"""

BAD = [
    ("above 1", 'kind = "maxent"\nwatchfulness = 1.5\n', "must be <= 1, got 1.5"),
    ("below 0", 'kind = "maxent"\nwatchfulness = -0.1\n', "must be >= 0, got -0.1"),
    ("not a number", 'kind = "maxent"\nwatchfulness = "high"\n', "must be a number, got a string"),
    ("another schedule", 'kind = "ring"\nwatchfulness = 0.5\n', 'only used with kind = "maxent", not \'ring\''),
    ("cells that end on visits", 'kind = "maxent"\ncell_end = "visits"\nwatchfulness = 0.5\n',
     'decides when a cell ends: cell_end must be "time", not \'visits\''),
]


@pytest.mark.parametrize("case, schedule, rule", BAD, ids=[b[0] for b in BAD])
def test_a_bad_watchfulness_is_one_line_naming_the_file_the_key_and_the_rule(tmp_path, capsys, case, schedule,
                                                                             rule):
    path = tmp_path / "m.toml"
    path.write_text(BASE + schedule, encoding="utf-8")
    with pytest.raises(MissionError) as info:
        load_mission(path)
    assert (info.value.key, info.value.rule) == ("schedule.watchfulness", rule)
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert err == f"chaos-patrol: {path}: schedule.watchfulness: {rule}\n"


def test_the_dial_is_read_from_the_mission_file(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text(BASE + 'kind = "maxent"\nwatchfulness = 0.75\n', encoding="utf-8")
    assert load_mission(path).schedule.watchfulness == Watchfulness(0.75)


def test_compare_draws_the_dial_against_the_baselines(tmp_path, capsys):
    assert main(["compare", FIG10, "--duration", "400", "--seeds", "1", "--workers", "2", "--dial", "1,0",
                 "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "compare.json").read_text())
    assert list(doc) == ["maxent, watchfulness 0", "maxent, watchfulness 1", "chaotic maxent + visits", "tour",
                         "random walk", "maxent walk"]
    assert all(doc[v]["worst_idle_s"]["mean"] > 0 for v in doc)
    assert "| maxent, watchfulness 1 |" in (tmp_path / "compare.md").read_text()
    assert (tmp_path / "compare.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("dial, rule", [("0.5,2", "a watchfulness is from 0 to 1, got '2'"),
                                        ("0.5,,1", "must be numbers 0 to 1 separated by commas, got ''")])
def test_a_bad_dial_is_one_line_and_exit_2(tmp_path, capsys, dial, rule):
    assert main(["compare", FIG10, "--duration", "60", "--dial", dial, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--dial" in err and rule in err


def test_compare_measures_a_mission_with_the_dial_under_every_schedule_without_it():
    m = with_schedule(load_mission(FIG10), kind="maxent", watchfulness=Watchfulness(1.0))
    from companion.commands.compare import VARIANTS, variant_mission

    assert all(variant_mission(m, v).schedule.watchfulness is None
               for v, (strategy, _) in VARIANTS.items() if strategy == "chaotic")
