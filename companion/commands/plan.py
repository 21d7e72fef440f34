"""`chaos-patrol plan MISSION --duration S --out DIR`: the trajectory the rover would drive, as files."""

from __future__ import annotations

import argparse
import math
from collections import Counter
from pathlib import Path

from companion.commands.arguments import (add_qgc_plan_option, make_out_dir, out_dir, positive_seconds, seed_number,
                                         write_qgc_plan)
from companion.errors import UsageError
from companion.extras import require

SETPOINT_RATE_HZ = 10.0
CHUNK_S = 600.0  # planned and written at a time: long enough to spread numpy's per-call cost


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "plan", help="plan the patrol without a vehicle: trajectory.csv, trajectory.geojson, plan.png",
        description="Plan S seconds of the chaotic patrol as the daemon would drive it, without a vehicle, and "
                    "write DIR/trajectory.csv (10 Hz setpoints), DIR/trajectory.geojson (the path by system, "
                    "the POIs and the fence, for QGIS or geojson.io) and DIR/plan.png; then print the visits "
                    "to each POI and its longest unwatched gap.")
    p.add_argument("mission", help="mission file (TOML)")
    p.add_argument("--duration", type=positive_seconds, required=True, metavar="S", help="seconds of patrol to plan")
    p.add_argument("--seed", type=seed_number, default=None, metavar="N",
                   help="random seed; by default the mission's seed, else fresh entropy (the seed used is printed)")
    p.add_argument("--out", type=out_dir, required=True, metavar="DIR",
                   help="output directory (made if missing; files in it are replaced)")
    p.add_argument("--strategy", default="chaotic", metavar="NAME",
                   help="chaotic (the method) or a straight-line baseline: tour (shortest waypoint loop), "
                        "random (uniform next POI), maxent-walk (maximum-entropy chain over POIs)")
    p.add_argument("--learned", type=Path, metavar="LOG_DIR",
                   help="plan round the obstacles the rover learned, as `run` would start with them: the "
                        "learned-yard file of the mission in LOG_DIR ([vehicle] log_dir, or a `sim --out` DIR)")
    add_qgc_plan_option(p)
    return p


def learned_area(mission, log_dir: Path):
    """The mission's area with the obstacles learned in log_dir (companion.learned_yard.PlanArea); a missing
    or unreadable file is one line."""
    from companion.cells import build_cells
    from companion.learned_yard import plan_area, shapes
    from companion.runtime.learned_store import LearnedStore

    store = LearnedStore(log_dir, mission.name)
    if not store.path.is_file():
        raise UsageError(f"--learned: {store.path}: no learned yard of mission {mission.name!r} there")
    cells, problem = store.load(mission.frame)
    if problem:
        raise UsageError(f"--learned: {problem.removesuffix(', learning afresh')}")
    return plan_area(mission.fence, mission.pois, shapes(cells), build_cells(mission))


def make_planner(mission, strategy: str, rng):
    from companion.baselines import STRATEGIES, WaypointPlanner
    from companion.planner import Planner

    if strategy not in STRATEGIES:
        raise UsageError(f"plan: --strategy: must be one of {', '.join(STRATEGIES)}, got {strategy!r}")
    return Planner(mission, rng) if strategy == "chaotic" else WaypointPlanner(mission, strategy, rng)


def run(args: argparse.Namespace) -> int:
    require("plot", "plan")
    import numpy as np

    from companion.config import load_mission
    from companion.console import Progress
    from companion.seeding import make_rng
    from companion.trajectory_files import PathPieces, TrajectoryCsv, write_geojson

    mission = load_mission(args.mission)
    rng, seed = make_rng(args.seed if args.seed is not None else mission.seed)
    out = make_out_dir(args.out)
    write_qgc_plan(args.qgc_plan, mission)
    print(f"planning {args.duration:g} s of {mission.name!r} with seed {seed}", flush=True)

    planner = make_planner(mission, args.strategy, rng)
    learned = ()
    if args.learned is not None:
        area = learned_area(mission, args.learned)
        for line in area.dropped:
            print(line)
        if args.strategy == "chaotic":  # the baselines' straight lines go where they go
            planner.use_fence(area.fence)
        learned = area.learned
        print(f"planning round {len(learned)} learned obstacle(s) from {args.learned}")
    pieces = PathPieces()
    tally = _Tally(mission)
    n_times = int(np.floor(args.duration * SETPOINT_RATE_HZ + 1e-6)) + 1  # 10 Hz, both ends
    per_chunk = int(round(CHUNK_S * SETPOINT_RATE_HZ))
    with TrajectoryCsv(out / "trajectory.csv") as csv, Progress(args.duration, "planning") as progress:
        for first in range(0, n_times, per_chunk):
            chunk = np.arange(first, min(first + per_chunk, n_times)) / SETPOINT_RATE_HZ
            rows = planner.sample(chunk)
            cells = {int(c): planner.cell_by_index(int(c)) for c in np.unique(rows["cell"])}
            names = {index: (cell.a.name, cell.b.name) for index, cell in cells.items()}
            lat, lon, _ = mission.frame.to_geodetic(rows["east_m"], rows["north_m"])
            csv.write(rows, lat, lon, names)
            pieces.add(rows, names)
            tally.feed(rows, cells.values(), planner.drain_events())
            planner.forget_before(float(chunk[-1]))
            progress.advance_to(float(chunk[-1]))

    from companion.plot import plot_plan

    extra_pois = tally.synthetic_pois()
    write_geojson(out / "trajectory.geojson", mission, pieces, extra_pois, learned)
    plot_plan(out / "plan.png", mission, pieces.pieces, extra_pois,
              f"{mission.name}: {args.duration:g} s planned, seed {seed}", learned)
    _print_summary(mission, tally.visits, tally.events, tally.path_m, tally.turn, args.duration, out)
    return 0


class _Tally:
    """What `plan` reports of the path, fed chunk by chunk: visits, the sharpest turn, length, planner
    events, and the synthetic POIs placed on the way."""

    def __init__(self, mission):
        from companion.metrics import SharpestTurn, VisitCounter

        self._mission = mission
        self.visits = VisitCounter([(p.name, p.east_m, p.north_m) for p in mission.pois], mission.visit_radius_m)
        self.turn = SharpestTurn()
        self.events: Counter[str] = Counter()
        self.path_m = 0.0
        self._last: tuple[float, float] | None = None
        self._synthetic: dict[tuple, object] = {}

    def feed(self, rows: dict, cells, events) -> None:
        import numpy as np

        for cell in cells:
            for poi in (cell.a, cell.b):
                if poi.synthetic and poi not in self._mission.pois:
                    self._synthetic[(poi.name, round(poi.east_m, 2), round(poi.north_m, 2))] = poi
        t, e, n = rows["t_s"], rows["east_m"], rows["north_m"]
        self.visits.feed(t, e, n)
        self.turn.feed(t, e, n)
        if self._last is not None:
            self.path_m += float(np.hypot(e[0] - self._last[0], n[0] - self._last[1]))
        self.path_m += float(np.sum(np.hypot(np.diff(e), np.diff(n))))
        self._last = (e[-1], n[-1])
        self.events.update(ev.kind for ev in events)

    def synthetic_pois(self) -> list:
        return list(self._synthetic.values())


def _radius_m(deg_per_m: float) -> str:
    return "-" if deg_per_m <= 0 else f"{180.0 / (math.pi * deg_per_m):.2f} m"


def _print_summary(mission, visits, events: Counter, path_m: float, turn, duration_s: float,
                   out: Path) -> None:
    print(f"path {path_m:.0f} m in {duration_s:g} s (mean {path_m / duration_s:.2f} m/s)")
    where = "" if turn.at_t_s is None else f" at t = {turn.at_t_s:.1f} s"
    print(f"sharpest turn {turn.deg_per_m:.0f} deg per metre of path{where} "
          f"(a turn radius of {_radius_m(turn.deg_per_m)})")
    from companion.metrics import VISIT_RULE

    print(f"visits: {VISIT_RULE}")
    print(f"{'POI':<14} {'visits':>6} {'first_s':>8} {'longest_gap_s':>14}")
    for s in visits.stats():
        first = "-" if s.first_visit_s is None else f"{s.first_visit_s:.0f}"
        print(f"{s.name:<14} {s.visits:6d} {first:>8} {s.longest_gap_s:14.0f}")
    print("events: " + (", ".join(f"{k} {v}" for k, v in sorted(events.items())) or "none"))
    print(f"wrote {out / 'trajectory.csv'}, {out / 'trajectory.geojson'}, {out / 'plan.png'}")
