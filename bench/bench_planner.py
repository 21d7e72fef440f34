"""Planner throughput: simulated seconds of patrol planned per wall second (10 Hz setpoints).

    python bench/bench_planner.py [--hours 24] [--mission config/fig10-five-pois.toml]

Target: 24 h of the Figure 10 mission in under 10 s.
"""

from __future__ import annotations

import argparse
import resource
import time
from pathlib import Path

import numpy as np

from companion.config import load_mission
from companion.planner import Planner

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=24.0)
    parser.add_argument("--mission", default=str(ROOT / "config" / "fig10-five-pois.toml"))
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    mission = load_mission(args.mission)
    duration_s = args.hours * 3600.0
    chunk_s = 60.0
    start = time.process_time()
    wall0 = time.perf_counter()
    planner = Planner(mission, np.random.default_rng(args.seed))
    rows = 0
    for t0 in np.arange(0.0, duration_s, chunk_s):
        times = t0 + np.arange(0.0, chunk_s, 0.1)
        rows += planner.sample(times)["t_s"].size
        planner.drain_events()
        planner.forget_before(float(times[-1]))
    wall = time.perf_counter() - wall0
    cpu = time.process_time() - start
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"mission {mission.name}: {args.hours:g} h planned, {rows} setpoints at 10 Hz")
    print(f"wall {wall:.2f} s, cpu {cpu:.2f} s, {duration_s / wall:,.0f} simulated s per wall s, "
          f"peak RSS {rss_mb:.0f} MB")
    target = 10.0 * args.hours / 24.0
    print(f"target: {target:.1f} s for {args.hours:g} h -> {'met' if wall < target else 'MISSED'}")


if __name__ == "__main__":
    main()
