"""The posts course on real ArduPilot SITL: `chaos-patrol run` among SITL's 1 m posts, each frame and seed,
judged against the targets, with the mock twin of every run beside it.

    python bench/bench_real_posts.py [--frames ackermann,skid] [--sensors rangefinder] [--seeds 1,2,3]
                                     [--duration 600] [--jobs 2] [--work DIR]

Each run starts its own SITL (sitl_tests.real_sitl: the bundles in ../shared/sitl or CHAOS_PATROL_SITL_DIR),
patrols for DURATION seconds of wall time and stops the daemon with SIGTERM; JOBS runs go at once (each SITL
and daemon takes a few percent of a core). Prints one line per run, a summary per frame with the targets, and
the real-against-mock table (`python bench/bench_real_posts.py --duration 180 --seeds 8` is the one in docs/benchmarks.md).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from sitl_tests import courses, real_sitl
from sitl_tests.twins import Scenario, disagreements, run_real, run_twin, table

TARGETS = {  # the figures for 10 minutes of the posts course
    "closest_edge_m": ("no pass within 0.3 m of a post's edge", lambda v: v >= courses.CONTACT_M),
    "share_avoiding": ("time avoiding at most 25 %", lambda v: v <= 0.25),
    "visits": ("every POI visited at least 3 times", lambda v: min(v.values()) >= 3),
    "mean_patrol_speed_m_s": ("mean speed while patrolling at least 0.7 m/s", lambda v: v >= 0.7),
    "longest_stall_s": ("no stall over 30 s", lambda v: v <= 30.0),
}


def _one(job):
    """One run and its twin; a SITL that dies or stops answering costs that run only (its first line is
    returned), not the other runs of a 40-minute bench."""
    scenario, seed, duration_s, work = job
    try:
        real = run_real(scenario, seed, duration_s, work / f"{scenario.frame}-{scenario.sensors}-{seed}-real")
    except real_sitl.SitlDied as died:
        return scenario, seed, None, str(died).splitlines()[0]
    twin = run_twin(scenario, seed, duration_s, work / f"{scenario.frame}-{scenario.sensors}-{seed}-mock")
    return scenario, seed, real, twin


def line(scenario: Scenario, seed: int, f: courses.CourseFigures, who: str) -> str:
    return (f"{scenario.label:38s} seed {seed:2d} {who}: avoiding {f.share_avoiding:4.0%}, {f.distance_m:4.0f} m, "
            f"closest {f.closest_edge_m:5.2f} m, visits {f.visits}, {f.mean_patrol_speed_m_s:.2f} m/s, "
            f"stall {f.longest_stall_s:3.0f} s, cross-track {f.cross_track_median_m:.2f}/{f.cross_track_p95_m:.2f} m")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", default="ackermann,skid")
    p.add_argument("--sensors", default="rangefinder", help="rangefinder (one forward) and/or proximity (360 lidar)")
    p.add_argument("--seeds", default="1,2,3")
    p.add_argument("--duration", type=float, default=600.0)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--work", help="keep every run's files here (default: a temporary directory)")
    args = p.parse_args()
    scenarios = [Scenario("posts", f, s) for f in args.frames.split(",") for s in args.sensors.split(",")]
    seeds = [int(s) for s in args.seeds.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(args.work or tmp)
        jobs = [(sc, seed, args.duration, work) for sc in scenarios for seed in seeds]
        results = []
        with ThreadPoolExecutor(args.jobs) as pool:
            for scenario, seed, real, twin in pool.map(_one, jobs):
                if real is None:
                    print(f"{scenario.label:38s} seed {seed:2d} real: not measured, {twin}", flush=True)
                    continue
                print(line(scenario, seed, real, "real"), flush=True)
                print(line(scenario, seed, twin, "mock"), flush=True)
                results.append((scenario, seed, real, twin))
    print()
    for scenario in scenarios:
        runs = [(real, twin) for sc, _, real, twin in results if sc == scenario]
        if not runs:
            print(f"{scenario.label}: no run measured")
            continue
        print(f"{scenario.label}, {len(runs)} seeds of {args.duration:.0f} s:")
        for field, (what, ok) in TARGETS.items():
            values = [getattr(real, field) for real, _ in runs]
            shown = [min(v.values()) if isinstance(v, dict) else v for v in values]
            verdict = "met" if all(ok(v) for v in values) else "MISSED"
            print(f"  {what}: {verdict} ({', '.join(f'{v:.2f}' for v in shown)})")
        for real, twin in runs:
            for d in disagreements(real, twin):
                print(f"  mock twin disagrees: {d}")
    print()
    print(table([(sc, real, twin) for sc, seed, real, twin in results if seed == seeds[0]]))


if __name__ == "__main__":
    main()
