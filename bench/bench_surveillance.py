"""What measuring surveillance costs, as ratios against planning the same path in the same process.

    python bench/bench_surveillance.py [--hours 2] [--mission config/fig10-five-pois.toml]

- the maxent schedule with cell_end = "visits" (the planner counts visits on every knot) against the ring
  schedule of the paper: target at most 1.3 times as long;
- `report`'s measures of the path (companion.commands.report.evaluate) against planning it: target at most
  1.5 times as long, so that `compare` costs at most about 2.5 plannings per run.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from companion.commands.compare import sample_path
from companion.commands.report import evaluate
from companion.config import load_mission, with_schedule
from companion.planner import Planner

ROOT = Path(__file__).resolve().parent.parent


def timed(fn):
    start = time.perf_counter()
    result = fn()
    return result, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=2.0)
    parser.add_argument("--mission", default=str(ROOT / "config" / "fig10-five-pois.toml"))
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    duration_s = args.hours * 3600.0
    ring = with_schedule(load_mission(args.mission), kind="ring", cell_end="time")
    maxent = with_schedule(ring, kind="maxent", cell_end="visits")
    path, ring_s = timed(lambda: sample_path(Planner(ring, np.random.default_rng(args.seed)), duration_s))
    _, maxent_s = timed(lambda: sample_path(Planner(maxent, np.random.default_rng(args.seed)), duration_s))
    _, evaluate_s = timed(lambda: evaluate(ring, path))
    print(f"{ring.name}: {args.hours:g} h at 10 Hz")
    print(f"plan, ring schedule             {ring_s:6.2f} s (reference)")
    print(f"plan, maxent + visits           {maxent_s:6.2f} s  ratio {maxent_s / ring_s:4.2f} (target <= 1.3)"
          f" -> {'met' if maxent_s <= 1.3 * ring_s else 'MISSED'}")
    print(f"evaluate (report's measures)    {evaluate_s:6.2f} s  ratio {evaluate_s / ring_s:4.2f} (target <= 1.5)"
          f" -> {'met' if evaluate_s <= 1.5 * ring_s else 'MISSED'}")


if __name__ == "__main__":
    main()
