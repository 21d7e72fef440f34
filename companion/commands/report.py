"""`chaos-patrol report TRACK.csv --mission MISSION --out DIR`: how well a path watched its POIs and how
predictable it was, for a `plan` trajectory.csv or a `sim`/`run` track.csv. Several tracks, or the
directory `sim --rovers K` writes (its rover-N/track.csv), are measured as one fleet (evaluate_fleet).

Writes DIR/report.json, DIR/report.md and DIR/report.png (heat map of the path over the POIs, idleness of
every POI over time, forecast error against horizon).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from companion.errors import MissionError
from companion.extras import require

if TYPE_CHECKING:  # the measures load when the command runs, so that `chaos-patrol --help` answers at once
    import numpy as np

    from companion.config import Mission

AVOIDING_STATE = "avoiding"


@dataclass
class Path2D:
    t_s: np.ndarray
    east_m: np.ndarray
    north_m: np.ndarray
    time_avoiding_s: float = 0.0
    contacts: int | None = None


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("report", help="measure watching and predictability of a planned or driven path")
    p.add_argument("track", nargs="+", help="trajectory.csv from plan, or track.csv from sim / run; several, or "
                                            "a directory of rover-N/track.csv from sim --rovers, for a fleet")
    p.add_argument("--mission", required=True, help="the mission file (TOML) the path was made for")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    return p


def fleet_tracks(arguments: list[str]) -> list[str]:
    """The track files the arguments name: a file as it is, a directory as its rover-N/track.csv in the
    order of N."""
    tracks = []
    for argument in arguments:
        directory = Path(argument)
        if not directory.is_dir():
            tracks.append(argument)
            continue
        found = [p for p in directory.glob("rover-*/track.csv") if p.parent.name[len("rover-"):].isdigit()]
        if not found:
            raise MissionError(argument, "rover-N/track.csv", "a fleet's directory holds a track per rover "
                                                              "(sim --rovers K writes them); none found")
        tracks += [str(p) for p in sorted(found, key=lambda p: int(p.parent.name[len("rover-"):]))]
    return tracks


def read_path(path: str) -> Path2D:
    import numpy as np

    """The positions of a plan trajectory or a daemon track (event rows and rows without a fix skipped)."""
    try:
        fh = open(path, newline="", encoding="utf-8")
    except OSError as exc:
        raise MissionError(path, "file", f"cannot read the file ({exc.strerror})") from None
    with fh:
        reader = csv.DictReader(fh)
        missing = {"t_s", "east_m", "north_m"} - set(reader.fieldnames or ())
        if missing:
            raise MissionError(path, "columns", f"{', '.join(sorted(missing))} missing (expected a plan "
                                                f"trajectory.csv or a sim/run track.csv)")
        t, e, n, states, contacts = [], [], [], [], []
        for row in reader:
            if row.get("event") or not row["east_m"]:
                continue
            t.append(float(row["t_s"]))
            e.append(float(row["east_m"]))
            n.append(float(row["north_m"]))
            states.append(row.get("state", ""))
            if row.get("contacts"):
                contacts.append(int(row["contacts"]))
    if len(t) < 2:
        raise MissionError(path, "rows", "fewer than two positions")
    t_s = np.array(t)
    dt = np.diff(t_s, append=t_s[-1])
    avoiding = float(np.sum(dt[np.array(states) == AVOIDING_STATE]))
    return Path2D(t_s, np.array(e), np.array(n), avoiding, max(contacts) if contacts else None)


def evaluate(mission: Mission, path: Path2D) -> dict:
    import numpy as np

    from companion.cells import build_cells, distance_m
    from companion.metrics import VISIT_RULE, VisitCounter, coverage, farthest_from_pois_m, path_length_m
    from companion.predictability import (FORECAST_HORIZONS_S, entropy_rate_bits, forecast_errors,
                                          lyapunov_exponent_per_s, return_time_entropy_bits)

    """Every measure of one path, as the JSON of report.json (and one run of compare)."""
    pois = [(p.name, p.east_m, p.north_m) for p in mission.pois]
    counter = VisitCounter(pois, mission.visit_radius_m)
    counter.feed(path.t_s, path.east_m, path.north_m)
    stats = counter.stats()
    forecast = forecast_errors(path.t_s, path.east_m, path.north_m)
    per_poi = {s.name: {"visits": s.visits, "worst_idle_s": round(s.longest_gap_s, 1),
                        "mean_idle_s": round(s.mean_gap_s, 1),
                        "first_visit_s": None if s.first_visit_s is None else round(s.first_visit_s, 1),
                        "return_time_entropy_bits": round(return_time_entropy_bits(counter.starts[k]), 3)}
               for k, s in enumerate(stats)}
    return {
        "visit_rule": VISIT_RULE,
        "duration_s": round(float(path.t_s[-1] - path.t_s[0]), 1),
        "pois": per_poi,
        "all_visited": all(s.visits > 0 for s in stats),
        "worst_idle_s": round(max(s.longest_gap_s for s in stats), 1),
        "mean_idle_s": round(float(np.mean([s.mean_gap_s for s in stats])), 1),
        "entropy_rate_bits": round(entropy_rate_bits(counter.sequence()), 3),
        "forecast_error_m": {f"{h:g}": _round(forecast[h][0]) for h in FORECAST_HORIZONS_S},
        "no_skill_error_m": {f"{h:g}": _round(forecast[h][1]) for h in FORECAST_HORIZONS_S},
        "forecast_error_ratio": {f"{h:g}": _round(forecast[h][0] / forecast[h][1], 3)
                                 for h in FORECAST_HORIZONS_S},
        "lyapunov_per_s": _round(lyapunov_exponent_per_s(path.t_s, path.east_m, path.north_m), 4),
        "coverage": round(coverage(path.east_m, path.north_m, [(p[1], p[2]) for p in pois]), 3),
        "path_m": round(path_length_m(path.east_m, path.north_m), 1),
        "farthest_from_poi_m": round(farthest_from_pois_m(path.east_m, path.north_m,
                                                          [(p[1], p[2]) for p in pois]), 1),
        "largest_cell_m": round(max((distance_m(a, b) for a, b in build_cells(mission)), default=0.0), 1),
        "time_avoiding_s": round(path.time_avoiding_s, 1),
        "contacts": path.contacts,
    }


def evaluate_fleet(mission: Mission, paths: list[Path2D]) -> dict:
    """A fleet's paths measured together, as the JSON of report.json (and one fleet run of compare): the
    POIs' visits and idleness from every rover's visits (a POI is watched while any rover watches it); the
    unpredictability the least of the rovers' (the one an observer would pick on), and the entropy of the
    fleet's visit sequence, every rover's visits in the order they began; every rover's own measures."""
    import numpy as np

    from companion.metrics import VisitCounter, coverage, fleet_visit_stats
    from companion.predictability import entropy_rate_bits

    rovers = [evaluate(mission, path) for path in paths]
    pois = [(p.name, p.east_m, p.north_m) for p in mission.pois]
    counters = []
    for path in paths:
        counter = VisitCounter(pois, mission.visit_radius_m)
        counter.feed(path.t_s, path.east_m, path.north_m)
        counters.append(counter)
    stats = fleet_visit_stats(counters)
    sequence = [name for _, name in sorted((s, name) for c in counters
                                           for k, name in enumerate(c.names) for s in c.starts[k])]
    ratios = [r["forecast_error_ratio"] for r in rovers]
    contacts = [r["contacts"] for r in rovers if r["contacts"] is not None]
    return {
        **{key: rovers[0][key] for key in ("visit_rule", "largest_cell_m")},
        "rovers": len(paths),
        "duration_s": max(r["duration_s"] for r in rovers),
        "pois": {s.name: {"visits": s.visits, "worst_idle_s": round(s.longest_gap_s, 1),
                          "mean_idle_s": round(s.mean_gap_s, 1),
                          "first_visit_s": None if s.first_visit_s is None else round(s.first_visit_s, 1)}
                 for s in stats},
        "all_visited": all(s.visits > 0 for s in stats),
        "worst_idle_s": round(max(s.longest_gap_s for s in stats), 1),
        "mean_idle_s": round(float(np.mean([s.mean_gap_s for s in stats])), 1),
        "entropy_rate_bits": min(r["entropy_rate_bits"] for r in rovers),
        "fleet_entropy_rate_bits": round(entropy_rate_bits(sequence), 3),
        "forecast_error_ratio": {h: _least([r[h] for r in ratios]) for h in ratios[0]},
        "lyapunov_per_s": _least([r["lyapunov_per_s"] for r in rovers]),
        "coverage": round(coverage(np.concatenate([p.east_m for p in paths]),
                                   np.concatenate([p.north_m for p in paths]), [(p[1], p[2]) for p in pois]), 3),
        "path_m": round(sum(r["path_m"] for r in rovers), 1),
        "farthest_from_poi_m": max(r["farthest_from_poi_m"] for r in rovers),
        "time_avoiding_s": round(sum(r["time_avoiding_s"] for r in rovers), 1),
        "contacts": sum(contacts) if contacts else None,
        "per_rover": rovers,
    }


def _least(values: list[float | None]) -> float | None:
    known = [v for v in values if v is not None]
    return min(known) if known else None


def _round(x: float, digits: int = 2) -> float | None:
    return None if x is None or not math.isfinite(x) else round(float(x), digits)


def run(args: argparse.Namespace) -> int:
    require("report", "report")
    from companion.config import load_mission

    mission = load_mission(args.mission)
    tracks = fleet_tracks(args.track)
    paths = [read_path(track) for track in tracks]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if len(paths) == 1:
        result = evaluate(mission, paths[0])
        text = markdown(mission, tracks[0], result)
    else:
        result = evaluate_fleet(mission, paths)
        text = fleet_markdown(mission, tracks, result)
    (out / "report.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    (out / "report.md").write_text(text, encoding="utf-8")
    plot_report(out / "report.png", mission, paths, result)
    least = " (the least of the rovers')" if len(paths) > 1 else ""
    print(f"worst idleness {result['worst_idle_s']:.0f} s, mean {result['mean_idle_s']:.0f} s, visit entropy "
          f"{result['entropy_rate_bits']:.2f} bits, 30 s forecast error {result['forecast_error_ratio']['30']} "
          f"of no skill{least}")
    print(f"wrote {out / 'report.json'}, {out / 'report.md'}, {out / 'report.png'}")
    return 0


def markdown(mission: Mission, track: str, r: dict) -> str:
    lines = [f"# {mission.name}: {track}", "", f"{r['duration_s']:g} s of path, {r['path_m']:g} m. Visits: "
             f"{r['visit_rule']}. Idleness: the time a POI goes unwatched, the time before its first visit "
             f"included.", "", "| POI | visits | worst idle (s) | mean idle (s) | return-time entropy (bits) |",
             "|---|---|---|---|---|"]
    for name, p in r["pois"].items():
        lines.append(f"| {name} | {p['visits']} | {p['worst_idle_s']:.0f} | {p['mean_idle_s']:.0f} | "
                     f"{p['return_time_entropy_bits']:.2f} |")
    ratios = ", ".join(f"{h} s: {v}" for h, v in r["forecast_error_ratio"].items())
    lines += ["", f"- worst idleness {r['worst_idle_s']:.0f} s, mean {r['mean_idle_s']:.0f} s",
              f"- visit sequence entropy rate (H2 - H1) {r['entropy_rate_bits']:.2f} bits",
              f"- forecast error over no skill: {ratios}",
              f"- largest Lyapunov exponent (Rosenstein) {r['lyapunov_per_s']} 1/s",
              f"- coverage of the POIs' region (their hull grown by the mean nearest-POI distance; 1 m grid) "
              f"{r['coverage']}",
              f"- farthest from the nearest POI {r['farthest_from_poi_m']:.0f} m (largest cell "
              f"{r['largest_cell_m']:.0f} m)",
              f"- time avoiding {r['time_avoiding_s']:.0f} s, contacts {r['contacts']}", ""]
    return "\n".join(lines)


def fleet_markdown(mission: Mission, tracks: list[str], r: dict) -> str:
    lines = [f"# {mission.name}: a fleet of {r['rovers']}", "", f"{r['duration_s']:g} s of path, {r['path_m']:g} m "
             f"in all. Visits: {r['visit_rule']}. A POI is watched while any rover visits it; its idleness is the "
             f"time no rover watched it, the time before its first visit included.", "",
             "| POI | fleet's visits | worst idle (s) | mean idle (s) |", "|---|---|---|---|"]
    for name, p in r["pois"].items():
        lines.append(f"| {name} | {p['visits']} | {p['worst_idle_s']:.0f} | {p['mean_idle_s']:.0f} |")
    lines += ["", "| rover's track | worst idle alone (s) | visit entropy (bits) | 30 s forecast error / no skill "
              "| contacts |", "|---|---|---|---|---|"]
    for track, rover in zip(tracks, r["per_rover"]):
        contacts = "-" if rover["contacts"] is None else rover["contacts"]
        lines.append(f"| {track} | {rover['worst_idle_s']:.0f} | {rover['entropy_rate_bits']:.2f} | "
                     f"{rover['forecast_error_ratio']['30']} | {contacts} |")
    lines += ["", f"- the fleet's worst idleness {r['worst_idle_s']:.0f} s, mean {r['mean_idle_s']:.0f} s",
              f"- the least visit entropy of a rover {r['entropy_rate_bits']:.2f} bits; of the fleet's visit sequence "
              f"(every rover's visits in the order they began) {r['fleet_entropy_rate_bits']:.2f} bits",
              f"- the least 30 s forecast error of a rover {r['forecast_error_ratio']['30']} of no skill",
              f"- coverage of the POIs' region by all the rovers {r['coverage']}", ""]
    return "\n".join(lines)


def plot_report(png: Path, mission: Mission, paths: list[Path2D], r: dict) -> None:
    import matplotlib
    import numpy as np

    from companion.metrics import VisitCounter

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from companion.plot import draw_map

    fig, (ax_map, ax_idle, ax_fc) = plt.subplots(1, 3, figsize=(18, 6))
    east, north = np.concatenate([p.east_m for p in paths]), np.concatenate([p.north_m for p in paths])
    span = max(np.ptp(east), np.ptp(north), 1.0)
    bins = int(min(200, max(20, span)))
    h, xe, ye = np.histogram2d(east, north, bins=bins)
    dt = float(np.median(np.diff(paths[0].t_s)))
    mesh = ax_map.pcolormesh(xe, ye, np.ma.masked_equal(h.T * dt, 0.0), cmap="viridis",
                             norm=matplotlib.colors.LogNorm())
    fig.colorbar(mesh, ax=ax_map, label="time spent (s per square)")
    draw_map(ax_map, mission)
    ax_map.set_aspect("equal", adjustable="datalim")
    ax_map.set_xlabel("east (m)")
    ax_map.set_ylabel("north (m)")
    ax_map.set_title("where the rover spent its time" if len(paths) == 1 else "where the rovers spent their time")

    times = np.linspace(min(p.t_s[0] for p in paths), max(p.t_s[-1] for p in paths), 2000)
    # A fleet's POI has waited as long as the rover that saw it last has not seen it.
    idle_by_rover = []
    for path in paths:
        counter = VisitCounter([(p.name, p.east_m, p.north_m) for p in mission.pois], mission.visit_radius_m)
        counter.feed(path.t_s, path.east_m, path.north_m)
        idle_by_rover.append(counter.idle_timeline(times))
    for name, idle in zip(counter.names, np.min(idle_by_rover, axis=0)):
        ax_idle.plot(times / 60.0, idle, lw=0.8, label=f"{name} (worst {r['pois'][name]['worst_idle_s']:.0f} s)")
    ax_idle.set_xlabel("time (min)")
    ax_idle.set_ylabel("idleness (s since last watched)")
    ax_idle.set_title("how long each POI has waited")
    ax_idle.legend(fontsize=8)
    ax_idle.grid(True, lw=0.3)

    for i, rover in enumerate(r.get("per_rover", [r]), start=1):
        which = "" if len(paths) == 1 else f"rover {i}: "
        horizons = [float(h) for h in rover["forecast_error_m"]]
        line, = ax_fc.plot(horizons, [rover["forecast_error_m"][k] for k in rover["forecast_error_m"]], "o-",
                           label=f"{which}observer that saw the whole past")
        ax_fc.plot(horizons, [rover["no_skill_error_m"][k] for k in rover["no_skill_error_m"]], "s--",
                   color=line.get_color(), label=f"{which}no skill (mean past position)")
    ax_fc.set_xlabel("forecast horizon (s)")
    ax_fc.set_ylabel("mean position error (m)")
    ax_fc.set_title("how well the path can be forecast")
    ax_fc.legend(fontsize=8)
    ax_fc.grid(True, lw=0.3)
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)
