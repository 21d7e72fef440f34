"""`chaos-patrol plan MISSION --duration S --out DIR`: the trajectory the rover would drive, as files."""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from companion.baselines import STRATEGIES, WaypointPlanner
from companion.config import Mission, Poi, load_mission
from companion.metrics import VISIT_RULE, VisitCounter
from companion.planner import Planner
from companion.plot import plot_plan
from companion.seeding import make_rng
from companion.trajectory_files import PathPieces, TrajectoryCsv, write_geojson

SETPOINT_RATE_HZ = 10.0
CHUNK_S = 60.0


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("plan", help="plan the chaotic patrol and write trajectory.csv, .geojson and plan.png")
    p.add_argument("mission", help="mission file (TOML)")
    p.add_argument("--duration", type=float, required=True, metavar="S", help="seconds of patrol to plan")
    p.add_argument("--seed", type=int, default=None, metavar="N", help="random seed (default: the mission's, "
                   "else fresh entropy)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--strategy", choices=STRATEGIES, default="chaotic",
                   help="chaotic (the method) or a straight-line baseline: tour (shortest waypoint loop), "
                        "random (uniform next POI), maxent-walk (maximum-entropy chain over POIs); "
                        "default chaotic")
    return p


def make_planner(mission: Mission, strategy: str, rng):
    return Planner(mission, rng) if strategy == "chaotic" else WaypointPlanner(mission, strategy, rng)


def run(args: argparse.Namespace) -> int:
    if not args.duration > 0:
        print("chaos-patrol: plan: --duration: must be > 0 seconds", file=sys.stderr)
        return 2
    mission = load_mission(args.mission)
    rng, seed = make_rng(args.seed if args.seed is not None else mission.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(f"planning {args.duration:g} s of {mission.name!r} with seed {seed}")

    planner = make_planner(mission, args.strategy, rng)
    frame = mission.frame
    csv = TrajectoryCsv(out / "trajectory.csv")
    pieces = PathPieces()
    visits = VisitCounter([(p.name, p.east_m, p.north_m) for p in mission.pois], mission.visit_radius_m)
    extra: dict[tuple, Poi] = {}
    events: Counter[str] = Counter()
    progress = sys.stderr.isatty()
    path_m = 0.0
    last = None
    times = np.arange(0.0, args.duration + 1e-9, 1.0 / SETPOINT_RATE_HZ)
    try:
        for start in np.arange(0.0, args.duration + 1e-9, CHUNK_S):
            chunk = times[(times >= start) & (times < start + CHUNK_S)]
            if chunk.size == 0:
                continue
            rows = planner.sample(chunk)
            cells = {int(c): planner.cell_by_index(int(c)) for c in np.unique(rows["cell"])}
            a = np.array([cells[int(c)].a.name for c in rows["cell"]], dtype=object)
            b = np.array([cells[int(c)].b.name for c in rows["cell"]], dtype=object)
            for cell in cells.values():
                for poi in (cell.a, cell.b):
                    if poi.synthetic and poi not in mission.pois:
                        extra[(poi.name, round(poi.east_m, 2), round(poi.north_m, 2))] = poi
            lat, lon, _ = frame.to_geodetic(rows["east_m"], rows["north_m"])
            csv.write(rows, lat, lon, a, b)
            pieces.add(rows, a, b)
            visits.feed(rows["t_s"], rows["east_m"], rows["north_m"])
            e, n = rows["east_m"], rows["north_m"]
            if last is not None:
                path_m += float(np.hypot(e[0] - last[0], n[0] - last[1]))
            path_m += float(np.sum(np.hypot(np.diff(e), np.diff(n))))
            last = (e[-1], n[-1])
            events.update(ev.kind for ev in planner.drain_events())
            planner.forget_before(float(chunk[-1]))
            if progress:
                print(f"\r  {chunk[-1]:9.0f} / {args.duration:g} s ({100 * chunk[-1] / args.duration:5.1f} %)",
                      end="", file=sys.stderr, flush=True)
    finally:
        csv.close()
        if progress:
            print(file=sys.stderr)

    extra_pois = list(extra.values())
    write_geojson(out / "trajectory.geojson", mission, pieces, extra_pois)
    plot_plan(out / "plan.png", mission, pieces.pieces, extra_pois,
              f"{mission.name}: {args.duration:g} s planned, seed {seed}")
    _print_summary(mission, visits, events, path_m, args.duration, out)
    return 0


def _print_summary(mission: Mission, visits: VisitCounter, events: Counter, path_m: float, duration_s: float,
                   out: Path) -> None:
    print(f"path {path_m:.0f} m in {duration_s:g} s (mean {path_m / duration_s:.2f} m/s)")
    print(f"visits: {VISIT_RULE}")
    print(f"{'POI':<14} {'visits':>6} {'first_s':>8} {'longest_gap_s':>14}")
    for s in visits.stats():
        first = "-" if s.first_visit_s is None else f"{s.first_visit_s:.0f}"
        print(f"{s.name:<14} {s.visits:6d} {first:>8} {s.longest_gap_s:14.0f}")
    print("events: " + (", ".join(f"{k} {v}" for k, v in sorted(events.items())) or "none"))
    print(f"wrote {out / 'trajectory.csv'}, {out / 'trajectory.geojson'}, {out / 'plan.png'}")
